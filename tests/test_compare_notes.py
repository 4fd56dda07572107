"""compare says when the stored angles are not Plug-in Gait's, or were rescaled with the
markers by a units rewrite (issue 10, item 9)."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_file

import gaitangles as ga
from gaitangles.compare import compare_trial, compare_with_notes
from gaitangles.errors import StoredOutputsWarning


def _rewrite(src: Path, dst: Path, *, angles=None, units_m: bool = False) -> Path:
    """Copy a C3D, rewriting the stored angle outputs (``angles(label, xyz) -> xyz``)
    and/or every POINT entry to metres (markers and angles / 1000, POINT:UNITS m)."""
    import ezc3d

    c = ezc3d.c3d(str(src))
    point = c["parameters"]["POINT"]
    labels = [s.strip() for s in point["LABELS"]["value"]]
    angle_labels = {s.strip() for s in point["ANGLES"]["value"]}
    pts = c["data"]["points"]
    for i, lab in enumerate(labels):
        if angles is not None and lab in angle_labels:
            pts[:3, i, :] = angles(lab, pts[:3, i, :])
    if units_m:
        pts[:3] /= 1000.0
        point["UNITS"]["value"] = ["m"]
    c["data"]["points"] = pts
    del c["data"]["meta_points"]
    c.write(str(dst))
    return dst


def _cgm_like(label: str, xyz: np.ndarray) -> np.ndarray:
    """Other angles under Plug-in Gait's labels: another model's axes and offsets."""
    return np.stack([xyz[1] + 10.0, -xyz[0], xyz[2] - 87.0])


def _cli(*argv):
    return subprocess.run([sys.executable, "-m", "gaitangles", *map(str, argv)],
                          capture_output=True, text=True)


def test_foreign_angles_are_said_not_plugin_gait(example_c3d, tmp_path):
    f = _rewrite(example_c3d, tmp_path / "cgm.c3d", angles=_cgm_like)
    r = _cli("compare", f, "--definition", "nexus")
    assert r.returncode == 0, r.stderr
    assert "do not look like Plug-in Gait's" in r.stdout  # the note line
    assert "do not look like Plug-in Gait's" in r.stderr  # and the warning
    assert "Vicon Nexus" in r.stdout  # the file still says Nexus
    r = _cli("compare", f, "--json")
    res = json.loads(r.stdout)
    assert len(res["notes"]) == 1 and "do not look like Plug-in Gait's" in res["notes"][0]
    # the real Nexus file: no note
    r = _cli("compare", example_c3d, "--json", "--definition", "nexus")
    assert json.loads(r.stdout)["notes"] == []


def test_real_foreign_outputs_beside_vicons_are_recognised():
    """PiG_Motion4: plain LHipAngles... from another tool, Vicon's as LViconHipAngles."""
    t = ga.read_trial(shared_file("openma-data/plugingait/PiG_Motion4_noFF_noHO.c3d"))
    _res, notes = compare_with_notes(t, "nexus")
    assert notes == []  # Vicon's labels win
    foreign = t.with_changes(outputs={k: v for k, v in t.outputs.items() if "Vicon" not in k})
    _res, notes = compare_with_notes(foreign, "nexus")
    assert len(notes) == 1 and "do not look like Plug-in Gait's" in notes[0]
    with pytest.warns(StoredOutputsWarning, match="do not look like"):
        compare_trial(foreign, "seed")


def test_angles_scaled_with_markers_are_detected_and_scaled_back(example_c3d, tmp_path):
    f = _rewrite(example_c3d, tmp_path / "metres.c3d", units_m=True)
    t = ga.read_trial(f)
    assert t.point_units == "m"
    assert np.nanmax(np.abs(t.outputs["LKneeAngles"])) < 0.1  # degrees / 1000 as stored
    res, notes = compare_with_notes(t, "nexus")
    assert len(notes) == 1 and "scaled with the markers by a units rewrite" in notes[0]
    assert "1/1000" in notes[0]
    # compared multiplied back: the agreement of the original file (float32 floor)
    worst = max(c["max_abs"] for comps in res.values() for c in comps.values())
    assert worst <= 5e-4
    r = _cli("compare", f, "--json", "--definition", "nexus")
    assert r.returncode == 0 and "units rewrite" in json.loads(r.stdout)["notes"][0]
    # markers in metres but angles left in degrees (a correct rewrite): no note
    import ezc3d  # noqa: F401

    g = tmp_path / "metres_ok.c3d"
    from c3d_builders import write_in_metres

    write_in_metres(example_c3d, g)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _res, notes = compare_with_notes(ga.read_trial(g), "nexus")
    assert notes == []
