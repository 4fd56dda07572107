"""Reading options are applied or refused by name, never dropped (issue 11 item 4; the
review of main after b4bb87a): read_trial's keywords per file type, analyse's reading
options with a Trial, --subject-prefix for the static and in every command that has it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import TESTS_DATA, shared_file

import gaitangles as ga
from gaitangles.errors import UnsupportedParameterError

CSV = TESTS_DATA / "Movement_trial.csv"
SUBJECT = ["LLegLength=900", "RLegLength=900", "LKneeWidth=100", "RKneeWidth=100",
           "LAnkleWidth=70", "RAnkleWidth=70", "MarkerDiameter=14"]


@pytest.fixture
def two_subjects(tmp_path: Path) -> dict[str, Path]:
    """A real static's physical markers as subject B, and as subject A (first in the file)
    with the toes 30 mm higher in the static: a static read as A calibrates other feet.
    ``b_*``: subject B alone, unprefixed (the oracle)."""
    from gaitangles.commands.markers import write_markers_c3d
    from gaitangles.plugin_gait.model import PHYSICAL_MARKERS

    t = ga.read_trial(TESTS_DATA / "PiG_Calibration-FlatFoot-One.c3d")
    phys = {k: v for k, v in t.markers.items() if k in PHYSICAL_MARKERS}
    assert len(phys) == 16
    up = np.array([0.0, 0.0, 30.0])
    b = {f"B:{k}": v for k, v in phys.items()}
    out = {name: tmp_path / f"{name}.c3d" for name in ("dyn", "static", "b_dyn", "b_static")}
    write_markers_c3d(t, {**{f"A:{k}": v for k, v in phys.items()}, **b}, out["dyn"])
    write_markers_c3d(t, {**{f"A:{k}": v + up if k.endswith("TOE") else v
                             for k, v in phys.items()}, **b}, out["static"])
    write_markers_c3d(t, dict(phys), out["b_dyn"])
    write_markers_c3d(t, dict(phys), out["b_static"])
    return out


def test_static_is_read_as_the_subject_prefix_names(
    two_subjects: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """angles --subject-prefix B --static S: S's subject B calibrates the model (it read
    subject A, warning 'choose another with --subject-prefix B' that the user had passed);
    the angles equal those of B alone, and differ from A's calibration."""
    from gaitangles.cli import main

    subj = [a for v in SUBJECT for a in ("--subject", v)]
    got, want = tmp_path / "two.csv", tmp_path / "b.csv"
    assert main(["angles", str(two_subjects["dyn"]), "--subject-prefix", "B", "--model",
                 "plugingait", "--static", str(two_subjects["static"]), *subj,
                 "-o", str(got)]) == 0
    assert "subject" not in capsys.readouterr().err  # no "2 subjects ... reading A"
    assert main(["angles", str(two_subjects["b_dyn"]), "--model", "plugingait",
                 "--static", str(two_subjects["b_static"]), *subj, "-o", str(want)]) == 0
    assert got.read_text() == want.read_text()
    # the library: the same, and A's static gives other ankle angles (the test can fail)
    kw = {"model": "plugingait", "subject": SUBJECT}
    res_b = ga.analyse(two_subjects["dyn"], subject_prefix="B",
                       static=two_subjects["static"], **kw)
    ref = ga.analyse(two_subjects["b_dyn"], static=two_subjects["b_static"], **kw)
    for k, v in ref.angles.items():
        np.testing.assert_array_equal(res_b.angles[k], v, err_msg=k)
    with pytest.warns(ga.errors.GaitAnglesWarning, match="2 subjects"):
        static_a = ga.read_trial(two_subjects["static"])
    dyn_b = ga.read_trial(two_subjects["dyn"], subject_prefix="B")
    res_a = ga.analyse(dyn_b, static=static_a, **kw)
    assert np.nanmax(np.abs(res_a.angles["LAnkleAngles"] - ref.angles["LAnkleAngles"])) > 1
    # a Trial as the dynamic, the static a C3D path: the prefix applies to the static
    res_t = ga.analyse(dyn_b, subject_prefix="B", static=two_subjects["static"], **kw)
    np.testing.assert_array_equal(res_t.angles["LAnkleAngles"], ref.angles["LAnkleAngles"])
    prep = ga.analysis.prepare(dyn_b, static=two_subjects["static"], subject_prefix="B",
                               **kw)
    assert prep.static is not None and prep.static.subject_name == "B"


@pytest.mark.parametrize("command", ["kinetics", "gait-params"])
def test_subject_prefix_is_not_ignored(command: str, tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    """kinetics and gait-params took --subject-prefix and ignored it (exit 0); like angles,
    cycles, info and events they now refuse a subject the file does not hold."""
    from gaitangles.cli import main

    path = shared_file("gaitalytics/test_small.c3d")
    assert main([command, str(path), "--subject-prefix", "Foo",
                 "-o", str(tmp_path / "out.csv")]) == 1
    assert "no subject prefix 'Foo'" in capsys.readouterr().err


def test_subject_prefix_on_a_csv_is_refused_by_the_cli(
    capsys: pytest.CaptureFixture[str]
) -> None:
    from gaitangles.cli import main

    for command in ("info", "angles"):
        assert main([command, str(CSV), "--subject-prefix", "Foo"]) == 1
        err = capsys.readouterr().err
        assert "--subject-prefix Foo" in err and "Traceback" not in err


@pytest.mark.parametrize("option", [{"subject_prefix": "A"}, {"allow_truncated": True},
                                    {"analogs": True}, {"engine": "fast"},
                                    {"engine": "ezc3d"}])
def test_c3d_options_on_a_csv_are_refused_by_name(option: dict[str, object]) -> None:
    """They were dropped in silence for a .csv / .trc."""
    name = next(iter(option))
    with pytest.raises(UnsupportedParameterError, match=f"{name}=.*a Nexus CSV"):
        ga.read_trial(CSV, **option)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="bogus"):
        ga.read_trial(CSV, bogus=1)  # type: ignore[call-arg]


def test_trc_options_refused(tmp_path: Path) -> None:
    from gaitangles.io.opensim import write_trc

    t = ga.read_trial(TESTS_DATA / "PiG_Calibration-FlatFoot-One.c3d")
    p = tmp_path / "t.trc"
    write_trc(p, dict(t.markers), rate=t.rate)
    with pytest.raises(UnsupportedParameterError, match="subject_prefix='A': a TRC"):
        ga.read_trial(p, subject_prefix="A")
    kept = ga.read_trial(p, labels=["LASI", "RASI", "NOPE"])
    assert sorted(kept.markers) == ["LASI", "RASI"]


def test_labels_restrict_every_reader() -> None:
    full = ga.read_trial(CSV)
    got = ga.read_trial(CSV, labels=["LKneeAngles", "HEDO"])
    assert list(got.markers) == ["HEDO"] and list(got.outputs) == ["LKneeAngles"]
    np.testing.assert_array_equal(got.markers["HEDO"], full.markers["HEDO"])
    c3d = shared_file("gaitalytics/test_small.c3d")
    fast = ga.read_trial(c3d, labels=["LASI", "RKNE"], analogs=True)
    ref = ga.read_trial(c3d, engine="ezc3d", labels=["LASI", "RKNE"], analogs=True)
    assert sorted(fast.markers) == sorted(ref.markers) == ["LASI", "RKNE"]
    for k in fast.markers:
        np.testing.assert_array_equal(fast.markers[k], ref.markers[k])
    assert len(ref.force_plates) == len(fast.force_plates) > 0


def test_fast_engine_reads_the_force_plates() -> None:
    c3d = shared_file("gaitalytics/test_small.c3d")
    fast = ga.read_trial(c3d, engine="fast", analogs=True)
    ref = ga.read_trial(c3d, engine="ezc3d")
    assert len(fast.force_plates) == len(ref.force_plates) == 4
    assert fast.analogs is not None and ref.analogs is not None
    np.testing.assert_array_equal(fast.analogs, ref.analogs)


def test_analyse_refuses_reading_options_with_a_trial() -> None:
    t = ga.read_trial(TESTS_DATA / "PiG_Motion3_FF.c3d")
    for option in ("allow_truncated", "analogs"):
        with pytest.raises(UnsupportedParameterError, match=f"{option}=True: trial is a Trial"):
            ga.analyse(t, **{option: True})  # type: ignore[arg-type]
    with pytest.raises(UnsupportedParameterError, match="subject_prefix='X': no C3D is read"):
        ga.analyse(t, subject_prefix="X")
    with pytest.raises(UnsupportedParameterError, match="subject_prefix='X': prepare"):
        ga.analysis.prepare(t, subject_prefix="X")


def test_fill_on_stored_bones_warns_and_names_the_fix(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A processed trial keeps Nexus's bones (model auto): filling RASI 292-300 left the
    bones' gaps, the angles NaN there, while the report said 'filled RASI frames 292-300'.
    Now a FillWarning names the frames and model='plugingait', which recomputes the bones
    from the filled markers and gives those frames a value."""
    import warnings

    from gaitangles.cli import main
    from gaitangles.errors import FillWarning

    path = shared_file("BTKData/PiG/PiG_Calibration-FlatFoot-Hole.c3d")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = ga.analyse(path, fill_gaps=20)
    fills = [w.message for w in caught if isinstance(w.message, FillWarning)]
    assert len(fills) == 1
    assert "frames 292-300" in str(fills[0]) and "model='plugingait'" in str(fills[0])
    assert [(r.marker, r.first_frame, r.last_frame) for r in res.fill_report if r.filled] \
        == [("RASI", 292, 300)]
    hole = slice(292 - res.trial.first_frame, 301 - res.trial.first_frame)
    assert np.isnan(res.angles["LHipAngles"][hole]).all()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fixed = ga.analyse(path, fill_gaps=20, model="plugingait",
                           subject=[*SUBJECT, "InterAsisDistance=250"])
    assert not any(isinstance(w.message, FillWarning) for w in caught)
    assert np.isfinite(fixed.angles["LHipAngles"][hole]).all()
    with warnings.catch_warnings(record=True) as caught:  # nothing filled: no warning
        warnings.simplefilter("always")
        ga.analyse(path)
    assert not any(isinstance(w.message, FillWarning) for w in caught)
    assert main(["angles", str(path), "--fill-gaps", "20",
                 "-o", str(tmp_path / "a.csv")]) == 0
    err = capsys.readouterr().err
    assert "gaps in frames 292-300" in err and "--model plugingait" in err


def test_kinetics_fill_on_stored_bones_warns(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    """The kinetics use the stored bones too (model auto): the same warning."""
    from gaitangles.cli import main

    path = shared_file("BTKData/PiG/PiG_Calibration-FlatFoot-Hole.c3d")
    assert main(["kinetics", str(path), "--fill-gaps", "20", "--body-mass", "70",
                 "-o", str(tmp_path / "k.csv")]) == 0
    err = capsys.readouterr().err
    assert "gaps in frames 292-300" in err and "--model plugingait" in err
    assert main(["kinetics", str(path), "--body-mass", "70",
                 "-o", str(tmp_path / "k2.csv")]) == 0
    assert "stored bones" not in capsys.readouterr().err


def test_report_kinetics_of_a_csv_is_left_out_not_refused(tmp_path: Path) -> None:
    """A CSV among the report's trials is read without analogs (it holds no plates): the
    kinetics leave it out as before, not read_trial's refusal of analogs=True."""
    from gaitangles.kinetics import NoForcePlatesError
    from gaitangles.report import kinematics_data

    events = tmp_path / "events.csv"
    events.write_text("side,event,frame\nL,FS,720\nL,FO,800\nL,FS,850\n")
    with pytest.warns(ga.errors.GaitAnglesWarning), \
            pytest.raises(NoForcePlatesError, match="no kinetics to report"):
        kinematics_data([CSV], definition="nexus", kinetics=True, events_files=[events])


def test_commands_read_a_csv_without_analogs(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    """compare, kinetics and cycles --kinetics ask for the analogs of a C3D only: on a CSV
    compare runs, and the kinetics give their own message (a CSV carries no analog
    channels), in the command line's words."""
    from gaitangles.cli import main

    assert main(["compare", str(CSV), "--definition", "nexus"]) == 0
    capsys.readouterr()
    events = tmp_path / "events.csv"
    events.write_text("side,event,frame\nL,FS,720\nL,FO,800\nL,FS,850\n")
    for argv in (["kinetics", str(CSV)],
                 ["cycles", str(CSV), "--kinetics", "--definition", "nexus",
                  "--events", str(events)]):
        assert main([*argv, "-o", str(tmp_path / "out.csv")]) == 1
        err = capsys.readouterr().err
        assert "a CSV file carries no analog channels" in err and "analogs=" not in err
