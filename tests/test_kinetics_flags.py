"""The kinetics' parameters on the command line: ``--body-mass`` on cycles / report / batch,
``--plates`` errors in flag words, body-mass messages (issue 11 item 4, issue 12 item 6)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_file

SMALL = "gaitalytics/test_small.c3d"
VICON = "c3d.org/sample23/Vicon_analysis.c3d"  # no PROCESSING:Bodymass
STORED_MASS = 63.599998474121094  # test_small.c3d's PROCESSING:Bodymass (float32)


def _run(*args: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gaitangles", *map(str, args)],
                          capture_output=True, text=True, timeout=600)


def _csv(path: Path) -> dict[str, np.ndarray]:
    import pandas as pd

    t = pd.read_csv(path)
    return {c: t[c].to_numpy() for c in t.columns}


@pytest.mark.reference
def test_cycles_body_mass_flag(tmp_path: Path) -> None:
    """``cycles --kinetics --body-mass KG``: the file's own mass given as the flag gives the
    same table; other masses change the normalised moments and powers as the mechanics
    says: the ground-reaction terms scale with 1/mass and the segments' (Dempster
    fractions of the mass) do not, so the outputs are linear in 1/mass (masses m, m/2,
    m/3: equal steps); a file without Bodymass is computed with the flag (it failed
    naming a library word)."""
    small = shared_file(SMALL)
    tables = []
    for k, extra in enumerate(([], ["--body-mass", STORED_MASS], ["--body-mass", STORED_MASS / 2],
                               ["--body-mass", STORED_MASS / 3])):
        out = tmp_path / f"{k}.csv"
        p = _run("cycles", small, "--kinetics", "-o", out, *extra)
        assert p.returncode == 0, p.stderr
        tables.append(_csv(out))
    a, b, c, d = tables
    np.testing.assert_array_equal(a["KneeMomentX"], b["KneeMomentX"])
    finite = np.isfinite(a["KneeMomentX"])
    assert finite.sum() > 100
    for col in ("KneeMomentX", "HipPower", "AnkleMomentX"):
        step1 = c[col][finite] - b[col][finite]
        step2 = d[col][finite] - c[col][finite]
        assert np.abs(step1).max() > 1.0  # the mass does act
        np.testing.assert_allclose(step2, step1, rtol=1e-6, atol=1e-6 * np.abs(step1).max())
    vicon = shared_file(VICON)
    p = _run("cycles", vicon, "--kinetics", "-o", tmp_path / "v.csv")
    assert p.returncode == 1 and "--body-mass KG" in p.stderr and "body_mass" not in p.stderr
    p = _run("cycles", vicon, "--kinetics", "--body-mass", 70, "-o", tmp_path / "v.csv")
    assert p.returncode == 0, p.stderr
    assert np.isfinite(_csv(tmp_path / "v.csv")["KneeMomentX"]).any()


@pytest.mark.parametrize("command", ["cycles", "report", "batch"])
def test_body_mass_needs_kinetics(tmp_path: Path, command: str) -> None:
    out = tmp_path / ("x.html" if command == "report" else "x.csv")
    p = _run(command, shared_file(VICON), "--body-mass", 70, "-o", out)
    assert p.returncode == 2 and "--body-mass needs --kinetics" in p.stderr, p.stderr


@pytest.mark.reference
def test_batch_and_report_body_mass(tmp_path: Path) -> None:
    import pandas as pd

    vicon = shared_file(VICON)
    out = tmp_path / "ds"
    p = _run("batch", vicon, "--kinetics", "--body-mass", 70, "-o", out, "--no-progress")
    assert p.returncode == 0, p.stderr
    k = pd.read_parquet(out / "kinetics")
    assert np.isfinite(k["RKneeMomentX"]).any()
    p = _run("report", vicon, "--kinetics", "--body-mass", 70, "-o", tmp_path / "r.html")
    assert p.returncode == 0, p.stderr


@pytest.mark.parametrize("value", ["0", "-3", "nan", "heavy"])
def test_body_mass_must_be_positive(value: str) -> None:
    """A wrong --body-mass is the command line's error (exit 2, naming the flag), not a
    'PROCESSING:Bodymass is 0.0' about the file."""
    p = _run("kinetics", shared_file(SMALL), "--body-mass", value)
    assert p.returncode == 2 and "--body-mass" in p.stderr, p.stderr
    assert "PROCESSING" not in p.stderr


def test_library_names_body_mass() -> None:
    from gaitangles.errors import MissingParameterError
    from gaitangles.io import read_trial
    from gaitangles.kinetics import compute_kinetics

    t = read_trial(shared_file(SMALL), analogs=True)
    with pytest.raises(MissingParameterError, match=r"body_mass=0\.0 is not a body mass"):
        compute_kinetics(t, body_mass=0.0)


@pytest.mark.parametrize("command", ["kinetics", "cycles", "report"])
def test_plates_naming_a_missing_plate_is_a_usage_error(tmp_path: Path, command: str) -> None:
    """``--plates 9=L`` on a 4-plate file: the command line is wrong (exit 2), named by its
    flag, not ``plates={9: 'L'}``."""
    out = tmp_path / ("r.html" if command == "report" else "k.csv")
    extra = [] if command == "kinetics" else ["--kinetics"]
    p = _run(command, shared_file(SMALL), *extra, "--plates", "9=L", "-o", out)
    assert p.returncode == 2, p.stderr
    assert "--plates 9=L names plate 9" in p.stderr and "plates=" not in p.stderr
    assert not out.exists()


@pytest.mark.parametrize("command", ["kinetics", "cycles", "report"])
def test_empty_plates_is_refused(tmp_path: Path, command: str) -> None:
    out = tmp_path / ("r.html" if command == "report" else "k.csv")
    extra = [] if command == "kinetics" else ["--kinetics"]
    p = _run(command, shared_file(SMALL), *extra, "--plates", "", "-o", out)
    assert p.returncode == 2 and "--plates" in p.stderr and "empty" in p.stderr, p.stderr
    assert p.stderr.count("\n") == 1 and not out.exists()


def test_library_plates_errors_name_the_parameter() -> None:
    from gaitangles.errors import PlateSpecError
    from gaitangles.io import read_trial
    from gaitangles.kinetics import compute_kinetics

    t = read_trial(shared_file(SMALL), analogs=True)
    with pytest.raises(PlateSpecError, match=r"plates='9=L' names plate 9"):
        compute_kinetics(t, plates={9: "L"})
    with pytest.raises(PlateSpecError, match=r"plates='': plate assignment '' is empty"):
        compute_kinetics(t, plates="")


def _gappy_trc(tmp_path: Path) -> Path:
    from gaitangles.io import read_trial
    from gaitangles.io.opensim import write_trc

    t = read_trial(shared_file(SMALL))
    m = {k: np.array(v) for k, v in t.markers.items()}
    m["LANK"][150:190] = np.nan  # a 40-frame gap
    src = tmp_path / "cut.trc"
    write_trc(src, m, rate=t.rate, first_frame=t.first_frame)
    return src


@pytest.mark.parametrize("command", ["angles", "markers"])
def test_fill_gaps_messages_say_fill_gaps(tmp_path: Path, command: str) -> None:
    """A gap longer than ``--fill-gaps 10`` is said so with the flag the command has (it
    has no --max-gap); the fill command, which has --max-gap, keeps saying --max-gap."""
    src = _gappy_trc(tmp_path)
    p = _run(command, src, "--fill-gaps", 10, "-o", tmp_path / "o.csv")
    # (markers then stops: a TRC carries no subject for its model; the fill came first)
    assert p.returncode == (0 if command == "angles" else 1), p.stderr
    assert "longer than --fill-gaps 10" in p.stderr, p.stderr
    assert "max-gap" not in p.stderr and "max_gap" not in p.stderr
    p = _run("fill", src, "--max-gap", 10, "-o", tmp_path / "f.csv")
    assert p.returncode == 0 and "longer than --max-gap 10" in p.stderr, p.stderr


def test_analyse_names_its_own_fill_parameters() -> None:
    import gaitangles as ga
    from gaitangles.io import read_trial

    t = read_trial(shared_file(SMALL))
    with pytest.raises(ValueError, match=r"^fill_gaps must be"):
        ga.analyse(t, fill_gaps=0)
    with pytest.raises(ValueError, match=r"^fill_method must be one of .*'magic'"):
        ga.analyse(t, fill_gaps=5, fill_method="magic")
    m = {k: np.array(v) for k, v in t.markers.items()}
    m["LANK"][150:190] = np.nan
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = ga.analyse(t.with_changes(markers=m), fill_gaps=10)
    reasons = [r.reason for r in res.fill_report if not r.filled]
    assert reasons and all("max_gap" not in r for r in reasons)
    assert any("longer than fill_gaps=10" in r for r in reasons)


def test_batch_errors_csv_speaks_flags(tmp_path: Path) -> None:
    """errors.csv of ``gaitangles batch`` names --static-glob, as stderr does (the library's
    run_sessions still names static_glob=)."""
    import shutil

    import pandas as pd

    from gaitangles.cli import main

    root = tmp_path / "arch" / "S1"
    root.mkdir(parents=True)
    shutil.copy(shared_file("BTKData/PiG/PiG_Motion3_noFF.c3d"), root)
    out = tmp_path / "ds"
    code = main(["batch", str(tmp_path / "arch"), "-o", str(out), "--static-glob", "HC0*.c3d",
                 "--no-progress", "--workers", "1"])
    assert code == 1
    msg = pd.read_csv(out / "errors.csv")["message"].tolist()
    assert msg and all("--static-glob HC0*.c3d" in m for m in msg), msg
    assert not any("static_glob" in m for m in msg)


# --- kinetics frames lost in silence (issue 12 item 6) --------------------------------------

FLAT = "BTKData/PiG/PiG_Calibration-FlatFoot-{}.c3d"


def test_bones_missing_on_loaded_frames_are_warned() -> None:
    """FlatFoot-Hole: both plates loaded over frames 1-300, the bones missing on 292-300:
    the frames are NaN and a warning names the leg, the plate, the bones and the frames."""
    from gaitangles.io import read_trial
    from gaitangles.kinetics import KineticsWarning, compute_kinetics

    t = read_trial(shared_file(FLAT.format("Hole")), analogs=True)
    with pytest.warns(KineticsWarning) as caught:
        r = compute_kinetics(t, body_mass=70.0)
    lines = [str(w.message) for w in caught if "no joint kinetics" in str(w.message)]
    assert len(lines) == 2, lines
    left = next(x for x in lines if "left foot" in x)
    assert "plate(s) [2]" in left and "LFOO" in left and "LFEP" in left
    assert "missing on frames 292-300" in left
    idx = 292 - t.first_frame
    assert np.isnan(r.outputs["LAnkleMoment"][idx:]).all()
    assert np.isfinite(r.outputs["LAnkleMoment"][100]).all()


def test_no_joint_kinetics_anywhere_is_an_error() -> None:
    """FlatFoot-One: one frame, loaded; no joint kinetics can be computed: exit 1, one
    line naming the file and the cause (it exited 0 with every joint output empty)."""
    p = _run("kinetics", shared_file(FLAT.format("One")), "--body-mass", 70)
    assert p.returncode == 1 and p.stderr.count("\n") == 1, p.stderr
    assert "PiG_Calibration-FlatFoot-One.c3d" in p.stderr
    assert "no joint kinetics on frame(s) 140" in p.stderr and "1 frame(s)" in p.stderr
    assert p.stdout == ""


# --- messages (issue 11 item 4, the reviewer's item 5) ---------------------------------------

def test_missing_option_file_is_an_error_even_when_ignored(tmp_path: Path) -> None:
    """``angles test_small.c3d --static /nope.c3d``: the trial holds Nexus's bones, so the
    static would be ignored, but a missing file is the user's mistake: exit 1 naming it."""
    from gaitangles import example_path

    out = tmp_path / "a.csv"
    p = _run("angles", example_path(), "--static", tmp_path / "nope.c3d", "-o", out)
    assert p.returncode == 1 and p.stderr.count("\n") == 1, p.stderr
    assert "nope.c3d: file not found (given to --static)" in p.stderr
    assert not out.exists()


def test_gait_params_hint_is_said_once() -> None:
    p = _run("gait-params", shared_file("biomechZoo/HC002D/Straight/HC002D06.c3d"))
    assert p.returncode == 1 and p.stderr.count("\n") == 1, p.stderr
    assert p.stderr.count("--detect-events") == 1
    assert "from the markers or from a file" not in p.stderr


@pytest.mark.parametrize("command", ["kinetics", "cycles"])
def test_help_has_no_doubled_percent(command: str) -> None:
    p = _run(command, "--help")
    assert p.returncode == 0 and "%%" not in p.stdout and "%" in p.stdout


def test_info_json_analog_rate_is_null_without_analogs() -> None:
    """Issue 11 item 2's shape: ``analog_rate`` is a number for a file with analog
    channels and null (not 0.0) for one without."""
    import json

    p = _run("info", shared_file("pyCGM/ROM/Sample_Static.csv"), "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["analog_rate"] is None and d["analog_channels"] == []
    p = _run("info", shared_file(SMALL), "--json")
    assert json.loads(p.stdout)["analog_rate"] == 1000.0
