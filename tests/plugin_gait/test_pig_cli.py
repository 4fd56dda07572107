"""CLI: calibrate, markers, and the angle commands' model options on real trials."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from conftest import shared_file
from pairs import VIRTUAL

import gaitangles as ga
from gaitangles.cli import main
from gaitangles.commands.markers import write_markers_c3d
from gaitangles.plugin_gait.nexus import vicon_outputs

STATIC = "pyCGM/Test_Files/Static_trial.c3d"
DYNAMIC = "pyCGM/Test_Files/Movement_trial.c3d"


def _run(argv, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main([str(a) for a in argv])
    return code, capsys.readouterr()


@pytest.fixture
def bare_c3d(tmp_path):
    """Movement_trial with only the physical markers: no bones, no outputs."""
    t = ga.read_trial(shared_file(DYNAMIC)).without(VIRTUAL, outputs=True)
    p = tmp_path / "bare.c3d"
    write_markers_c3d(t, dict(t.markers), p)
    return p


def test_calibrate_writes_subject_json(tmp_path, capsys) -> None:
    out = tmp_path / "subject.json"
    code, _ = _run(["calibrate", shared_file(STATIC), "-o", out], capsys)
    assert code == 0
    doc = json.loads(out.read_text())
    ref = ga.read_trial(shared_file(STATIC)).subject
    for k in ("LStaticPlantFlex", "RStaticPlantFlex", "LStaticRotOff", "RStaticRotOff"):
        assert abs(doc["parameters"][k] - ref[k]) < 1e-4, k
    assert doc["parameters"]["MarkerDiameter"] == 14.0


def test_angles_from_physical_markers_match_vicon(bare_c3d, tmp_path, capsys) -> None:
    out = tmp_path / "angles.csv"
    code, err = _run(["angles", bare_c3d, "--static", shared_file(STATIC), "--definition",
                      "nexus", "-o", out], capsys)
    assert code == 0, err.err
    import pandas as pd

    table = pd.read_csv(out)
    vic = vicon_outputs(ga.read_trial(shared_file(DYNAMIC)))
    np.testing.assert_allclose(table["LKneeFlexion"], vic["LKneeAngles"][:, 0], atol=1e-3)
    np.testing.assert_allclose(table["RAnkleRotation"], vic["RAnkleAngles"][:, 2], atol=1e-3)
    np.testing.assert_allclose(table["LPelvisTilt"], vic["LPelvisAngles"][:, 0], atol=1e-3)


def test_subject_file_reused(bare_c3d, tmp_path, capsys) -> None:
    subj = tmp_path / "s.json"
    assert _run(["calibrate", shared_file(STATIC), "-o", subj], capsys)[0] == 0
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert _run(["angles", bare_c3d, "--static", shared_file(STATIC), "-o", a], capsys)[0] == 0
    assert _run(["angles", bare_c3d, "--subject-file", subj, "-o", b], capsys)[0] == 0
    assert a.read_text() == b.read_text()


def test_markers_c3d_and_csv(bare_c3d, tmp_path, capsys) -> None:
    c3d, csv = tmp_path / "v.c3d", tmp_path / "v.csv"
    code, err = _run(["markers", bare_c3d, "--static", shared_file(STATIC), "-o", c3d], capsys)
    assert code == 0, err.err
    t = ga.read_trial(c3d)
    ref = ga.read_trial(shared_file(DYNAMIC))
    assert t.first_frame == ref.first_frame and t.rate == ref.rate
    np.testing.assert_allclose(t.markers["LFEO"], ref.markers["LFEO"], atol=1e-3)
    np.testing.assert_allclose(t.markers["PELA"], ref.markers["PELA"], atol=1e-3)
    assert "LKNE" in t.markers
    code, _ = _run(["markers", bare_c3d, "--static", shared_file(STATIC), "--only-virtual",
                    "-o", csv], capsys)
    assert code == 0
    header = csv.read_text().splitlines()[0].split(",")
    assert header[:5] == ["frame", "time", "LKNE_X", "LKNE_Y", "LKNE_Z"] and "RFOP_Z" in header


def test_bones_are_used_when_present_and_model_forced(tmp_path, capsys) -> None:
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    dyn = shared_file(DYNAMIC)
    assert _run(["angles", dyn, "-o", a], capsys)[0] == 0
    assert _run(["angles", dyn, "--model", "plugingait", "--static", shared_file(STATIC),
                 "-o", b], capsys)[0] == 0
    import pandas as pd

    ta, tb = pd.read_csv(a), pd.read_csv(b)
    diff = (ta.drop(columns=["frame", "time"]) - tb.drop(columns=["frame", "time"])).abs()
    assert 0 < diff.to_numpy().max() < 1e-3


def test_errors_are_one_line(bare_c3d, tmp_path, capsys) -> None:
    code, err = _run(["markers", bare_c3d, "--static", shared_file(STATIC), "-o",
                      tmp_path / "v.txt"], capsys)
    assert code == 2 and "unsupported output type '.txt'" in err.err  # usage error
    assert not (tmp_path / "v.txt").exists()
    code, err = _run(["angles", bare_c3d, "--subject", "LeftLegLength"], capsys)
    assert code == 2 and "NAME=VALUE" in err.err and err.err.count("\n") == 1
    code, err = _run(["angles", bare_c3d], capsys)  # no static, no subject values
    assert code == 1 and "LLegLength" in err.err and "Traceback" not in err.err
    code, err = _run(["calibrate", shared_file(STATIC), "-o", tmp_path / "s.yaml"], capsys)
    assert code == 2 and ".json" in err.err  # usage error


def test_subject_file_keeps_the_kad_med_ankle_tilt(tmp_path, capsys) -> None:
    """AnkleAbAdd (KAD-Med) survives calibrate -> subject.json -> --subject-file."""
    import json

    static = shared_file("openma-data/plugingait/PiGKadMed_Calibration.c3d")
    out = tmp_path / "s.json"
    code, err = _run(["calibrate", static, "-o", out], capsys)
    assert code == 0, err.err
    params = json.loads(out.read_text())["parameters"]
    assert "LAnkleAbAdd" in params and abs(params["LAnkleAbAdd"]) > 1e-3
