"""``compare`` and the kinetic outputs a file stores (reviewer's items 6 and 11 on issue 12):
every stored kinetic output, or a note naming why not and the fix; ``--body-mass`` and
``--plates``; each text row in its unit."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import shared_file

from gaitangles.kinetics import KINETIC_OUTPUTS, KINETIC_POWERS

#: Files that store Vicon's kinetics but no PROCESSING:Bodymass.
NO_MASS = ["c3d.org/sample09/PlugInC3D.c3d", "c3d.org/sample23/Vicon_analysis.c3d",
           "c3d.org/sample03/gait-pig.c3d"]


def _run(*args: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gaitangles", *map(str, args)],
                          capture_output=True, text=True, timeout=600)


def _stored(path: object) -> list[str]:
    from gaitangles.io import read_trial
    from gaitangles.kinetics.reference import vicon_kinetics

    return sorted(vicon_kinetics(read_trial(path)))


@pytest.mark.reference
@pytest.mark.parametrize("name", NO_MASS)
def test_no_body_mass_is_a_note_then_every_output(name: str) -> None:
    """Without a mass: exit 0, no kinetic key, a note (JSON ``notes`` and stderr) naming
    the stored outputs left out, the cause and ``--body-mass KG`` (it was ``notes: []``).
    With ``--body-mass``: every stored kinetic output in the angles' shape, powers with
    their Z only, and no note."""
    f = shared_file(name)
    stored = _stored(f)
    assert len(stored) >= 18
    p = _run("compare", f, "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert not set(stored) & set(out)
    notes = [n for n in out["notes"] if "kinetic outputs" in n]
    assert len(notes) == 1, out["notes"]
    assert "no body mass" in notes[0] and "--body-mass KG" in notes[0]
    assert stored[0] in notes[0] and "body_mass" not in notes[0]
    assert "are not compared" in p.stderr
    p = _run("compare", f, "--json", "--body-mass", 65.5)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert not [n for n in out["notes"] if "kinetic outputs" in n]
    for label in stored:
        comps = ("Z",) if label.endswith(KINETIC_POWERS) else ("X", "Y", "Z")
        assert tuple(out[label]) == comps, label
        for c in comps:
            assert {"max_abs", "rms", "n"} <= set(out[label][c])
            assert out[label][c]["n"] > 10, (label, c)


@pytest.mark.reference
def test_body_mass_scales_as_the_mechanics_says() -> None:
    """Vicon_analysis: the stored GRF is Nexus's force / 65.5 kg (GRF in N over N/kg on
    every loaded frame), so ``--body-mass 65.5`` reproduces it to the float32 floor, and
    another mass does not (the flag reaches the kinetics)."""
    f = shared_file(NO_MASS[1])
    good = json.loads(_run("compare", f, "--json", "--body-mass", 65.5).stdout)
    bad = json.loads(_run("compare", f, "--json", "--body-mass", 70).stdout)
    for side in "LR":
        g = good[f"{side}GroundReactionForce"]["Z"]
        assert g["max_abs"] < 1e-3 * g["range"], g
        b = bad[f"{side}GroundReactionForce"]["Z"]  # off by 1 - 65.5/70 = 6.4 % of |GRF|
        assert b["max_abs"] > 100 * g["max_abs"], (g, b)


@pytest.mark.reference
def test_plates_reach_compare(tmp_path: object) -> None:
    """``compare --plates``: a plate set invalid by hand leaves its foot's ground reaction
    out (fewer frames compared); a malformed spec is a usage error (exit 2)."""
    from gaitangles.io import read_trial

    f = shared_file("gaitalytics/test_small.c3d")
    n_plates = len(read_trial(f, analogs=True).force_plates)
    assert n_plates >= 2
    auto = json.loads(_run("compare", f, "--json").stdout)
    p = _run("compare", f, "--json", "--plates",
             ",".join(f"{k}=-" for k in range(1, n_plates + 1)))
    hand = json.loads(p.stdout)
    assert p.returncode == 0, p.stderr
    n_auto = auto["LGroundReactionForce"]["Z"]["n"] + auto["RGroundReactionForce"]["Z"]["n"]
    assert n_auto > 100
    # every plate invalid: no contact, a note says so (nothing swallowed)
    assert "LGroundReactionForce" not in hand
    assert any("no valid foot contact" in n for n in hand["notes"]), hand["notes"]
    p = _run("compare", f, "--plates", "1=Q")
    assert p.returncode == 2 and "--plates" in p.stderr, p.stderr


@pytest.mark.reference
def test_text_rows_in_their_units() -> None:
    """The text table gives every row its unit: deg for the angles, N/kg, %BW, N.mm/kg,
    W/kg for the kinetics (they were printed under "max abs (deg)")."""
    p = _run("compare", shared_file("gaitalytics/test_small.c3d"))
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    header = next(ln for ln in lines if ln.startswith("output"))
    assert "(deg)" not in header and header.rstrip().endswith("unit")
    unit = {ln.split()[0]: ln.split()[-1] for ln in lines
            if ln[:1] in "LR" and len(ln.split()) >= 6}
    assert unit["LKneeAngles"] == "deg"
    expect = {"GroundReactionForce": "N/kg", "NormalisedGRF": "%BW", "AnkleForce": "N/kg",
              "KneeForce": "N/kg", "HipForce": "N/kg", "AnkleMoment": "N.mm/kg",
              "KneeMoment": "N.mm/kg", "HipMoment": "N.mm/kg", "AnklePower": "W/kg",
              "KneePower": "W/kg", "HipPower": "W/kg"}
    assert set(expect) == set(KINETIC_OUTPUTS + KINETIC_POWERS)
    for side in "LR":
        for name, u in expect.items():
            assert unit[side + name] == u, (side + name, unit.get(side + name))
