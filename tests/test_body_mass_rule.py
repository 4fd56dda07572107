"""One body-mass rule for every command of the kinetics, and batch's kinetic failures
(reviewer's items 5 and 8 on issue 12).

The rule (:func:`gaitangles.analysis.resolve_body_mass`): ``body_mass`` / ``--body-mass``,
then ``subject Bodymass``, then the trial's own PROCESSING:Bodymass, then the subject files
(``--subject-file``, ``--vsk``, ``--mp``), then the static's PROCESSING; a warning when two
disagree by more than 0.1 kg. It does not depend on ``--model``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_file

SAMPLE09 = "c3d.org/sample09/PlugInC3D.c3d"  # no PROCESSING:Bodymass; stores kinetics
MP09 = "c3d.org/sample09/42798.mp"  # $Bodymass = 66.2
HOLE = "BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d"  # PROCESSING:Bodymass 66.5
FULL_STATIC = "BTKData/PiG/PiG_Calibration-FlatFoot-Full.c3d"  # PROCESSING:Bodymass 47.5


def _run(*args: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gaitangles", *map(str, args)],
                          capture_output=True, text=True, timeout=600)


def _csv(path: Path) -> dict[str, np.ndarray]:
    import pandas as pd

    t = pd.read_csv(path)
    return {c: t[c].to_numpy(dtype=float) for c in t.columns}


# --------------------------------------------------------------------------- the library rule
def _trial(mass: float | None) -> object:
    from gaitangles.trial import Trial

    subject = {} if mass is None else {"Bodymass": mass}
    return Trial(markers={}, rate=100.0, first_frame=1, n_frames=0, subject=subject)


def test_precedence(tmp_path: Path) -> None:
    """Each source wins over every one after it; zero / absent means "not set"."""
    from gaitangles.analysis import resolve_body_mass
    from gaitangles.errors import BodyMassWarning

    mp = tmp_path / "s.mp"
    mp.write_text("$Bodymass = 61\n$LLegLength = 900\n")
    vsk = tmp_path / "s.vsk"
    vsk.write_text('<KinematicModel><Parameters><StaticParameter NAME="Bodymass" '
                   'VALUE="62"/></Parameters></KinematicModel>')
    sj = tmp_path / "s.json"
    sj.write_text(json.dumps({"Bodymass": 63}))
    static = _trial(60.0)
    full = {"subject_file": sj, "vsk": vsk, "mp": mp, "static": static}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BodyMassWarning)
        assert resolve_body_mass(_trial(64.0), body_mass=66.0, subject=["Bodymass=65"],
                                 **full).kg == 66.0
        assert resolve_body_mass(_trial(64.0), subject=["Bodymass=65"], **full).kg == 65.0
        assert resolve_body_mass(_trial(64.0), **full).kg == 64.0
        r = resolve_body_mass(_trial(0.0), **full)  # Nexus's zero: not set
        assert r.kg == 63.0 and r.source == f"subject_file='{sj}'"
        assert resolve_body_mass(_trial(None), vsk=vsk, mp=mp, static=static).kg == 62.0
        assert resolve_body_mass(_trial(None), mp=mp, static=static).kg == 61.0
        assert resolve_body_mass(_trial(None), static=static).kg == 60.0
    # the model choice plays no part
    assert resolve_body_mass(_trial(None), mp=mp, model="bones").kg == 61.0
    assert resolve_body_mass(_trial(None), required=False).kg is None


def test_disagreement_warns_naming_both() -> None:
    from gaitangles.analysis import resolve_body_mass
    from gaitangles.errors import BodyMassWarning

    with pytest.warns(BodyMassWarning) as caught:
        r = resolve_body_mass(_trial(66.5), static=_trial(47.5))
    assert r.kg == 66.5
    msg = str(caught[0].message)
    assert "66.5 kg from the trial's PROCESSING:Bodymass is used" in msg and "47.5 kg" in msg
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # within 0.1 kg: agreement, no warning
        assert resolve_body_mass(_trial(66.5), static=_trial(66.45)).kg == 66.5


def test_no_source_names_every_parameter() -> None:
    from gaitangles.analysis import resolve_body_mass
    from gaitangles.errors import MissingParameterError

    with pytest.raises(MissingParameterError, match=r"body_mass=KG.*subject=\{'Bodymass'"):
        resolve_body_mass(_trial(None), subject=["LLegLength=900"])


# --------------------------------------------------------------------------- the commands
@pytest.mark.reference
def test_mp_gives_the_mass_without_the_model(tmp_path: Path) -> None:
    """``kinetics PlugInC3D.c3d --mp 42798.mp`` ($Bodymass 66.2): the MP's mass with the
    trial's bones, the same table as ``--body-mass 66.2`` (it printed "--mp ignored" and
    failed "no body mass"); the same with ``--subject Bodymass=50`` against ``--body-mass
    50``."""
    f, mp = shared_file(SAMPLE09), shared_file(MP09)
    p = _run("kinetics", f, "--mp", mp, "-o", tmp_path / "mp.csv")
    assert p.returncode == 0, p.stderr
    assert _run("kinetics", f, "--body-mass", 66.2, "-o", tmp_path / "bm.csv").returncode == 0
    a, b = _csv(tmp_path / "mp.csv"), _csv(tmp_path / "bm.csv")
    assert np.isfinite(a["LKneeMomentX"]).sum() > 30
    for col in a:
        np.testing.assert_array_equal(a[col], b[col], err_msg=col)
    p = _run("kinetics", f, "--subject", "Bodymass=50", "-o", tmp_path / "s.csv")
    assert p.returncode == 0, p.stderr
    assert _run("kinetics", f, "--body-mass", 50, "-o", tmp_path / "b50.csv").returncode == 0
    np.testing.assert_array_equal(_csv(tmp_path / "s.csv")["LHipPower"],
                                  _csv(tmp_path / "b50.csv")["LHipPower"])
    # cycles --kinetics and report --kinetics take the same rule
    p = _run("cycles", f, "--kinetics", "--mp", mp, "-o", tmp_path / "c.csv")
    assert p.returncode == 0, p.stderr
    p = _run("report", f, "--kinetics", "--mp", mp, "-o", tmp_path / "r.html")
    assert p.returncode == 0, p.stderr


@pytest.mark.reference
def test_model_does_not_change_the_mass(tmp_path: Path) -> None:
    """FlatFoot-Hole (PROCESSING:Bodymass 66.5) with ``--static`` FlatFoot-Full (47.5) and
    ``--model plugingait``: the GRF in N/kg is Vicon's stored one (Nexus divided by 66.5),
    as without the model; it was 66.5/47.5 = 1.4 times it, silently. A warning names both
    masses and the one used."""
    from gaitangles.io import read_trial

    f = shared_file(HOLE)
    p = _run("kinetics", f, "--static", shared_file(FULL_STATIC), "--model", "plugingait",
             "-o", tmp_path / "k.csv")
    assert p.returncode == 0, p.stderr
    warned = [ln for ln in p.stderr.splitlines() if "body mass sources disagree" in ln]
    assert len(warned) == 1 and "66.5 kg" in warned[0] and "47.5 kg" in warned[0], p.stderr
    assert "trial's PROCESSING:Bodymass is used" in warned[0]
    ours = _csv(tmp_path / "k.csv")
    stored = read_trial(f).outputs
    compared = 0
    for side in "LR":  # the left foot on 95 frames, the right on 3
        ref = np.asarray(stored[f"{side}GroundReactionForce"], dtype=float)[:, 2]
        mine = ours[f"{side}GroundReactionForceZ"]
        both = np.isfinite(ref) & np.isfinite(mine)
        compared += int(both.sum())
        # float32 storage of values up to 8 N/kg; a 47.5 kg mass gives 1.4x
        assert np.abs(mine[both] - ref[both]).max() < 1e-4 * np.abs(ref[both]).max()
    assert compared > 90


# --------------------------------------------------------------------------- batch (item 8)
@pytest.mark.reference
def test_batch_kinetics_failure_is_an_error_and_retried(tmp_path: Path) -> None:
    """sample09 has no Bodymass: ``batch --kinetics`` lists it in errors.csv (its error
    type and message, in flag words) and exits 1; the next run with ``--body-mass 70``
    computes it (it counted as done with kinetics/ empty)."""
    import pandas as pd

    f = shared_file(SAMPLE09)
    out = tmp_path / "ds"
    p = _run("batch", f, "-o", out, "--kinetics", "--no-progress", "--workers", 1)
    assert p.returncode == 1, p.stderr
    err = pd.read_csv(out / "errors.csv")
    assert list(err["error_type"]) == ["MissingParameterError"]
    assert "no body mass" in err["message"][0] and "--body-mass KG" in err["message"][0]
    p = _run("batch", f, "-o", out, "--kinetics", "--body-mass", 70, "--no-progress",
             "--workers", 1)
    assert p.returncode == 0, p.stderr
    assert "1 trials written" in p.stderr and "0 already done" in p.stderr
    kin = pd.read_parquet(out / "kinetics")
    assert len(kin) == 281 and np.isfinite(kin["LKneeMomentX"]).sum() > 30
    assert pd.read_csv(out / "errors.csv").empty


@pytest.mark.reference
def test_batch_says_when_the_masses_disagree(tmp_path: Path) -> None:
    """``batch --kinetics --body-mass 70`` on test_small (PROCESSING:Bodymass 63.6): the
    flag's mass is used and stderr names both (the warning stayed in the outcome)."""
    import pandas as pd

    f = shared_file("gaitalytics/test_small.c3d")
    p = _run("batch", f, "-o", tmp_path / "ds", "--kinetics", "--body-mass", 70,
             "--no-progress", "--workers", 1)
    assert p.returncode == 0, p.stderr
    line = next(ln for ln in p.stderr.splitlines() if "body mass sources disagree" in ln)
    assert "70 kg from --body-mass 70 is used" in line and "63.6 kg" in line, line
    kin = pd.read_parquet(tmp_path / "ds" / "kinetics")
    assert np.isfinite(kin["LKneeMomentX"]).sum() > 100


def test_batch_names_the_single_file_command_for_plates() -> None:
    """batch has no --plates: its message for a trial without a valid contact names the
    command that takes one, ``gaitangles kinetics FILE --plates 1=L,2=R``."""
    from gaitangles.commands.batch import batch_words
    from gaitangles.io import read_trial
    from gaitangles.kinetics import NoContactError, compute_kinetics

    f = shared_file("gaitalytics/test_small.c3d")
    t = read_trial(f, analogs=True)
    assert t.analogs is not None
    quiet = t.with_changes(analogs=np.zeros_like(t.analogs))
    with pytest.raises(NoContactError) as exc:
        compute_kinetics(quiet)
    line = batch_words(f"no kinetics rows: {exc.value}", f)
    assert f"gaitangles kinetics {f} --plates 1=L,2=R" in line, line
    assert "with --plates" not in line and "plates=" not in line
