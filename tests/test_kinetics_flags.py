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
