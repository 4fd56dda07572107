"""No silent wrong answer: warnings where a result reads differently from what is meant.

* issue 10 item 10: ``--definition seed`` (default of ``angles``) warns when a tibial
  torsion above 1 deg is in its knee rotation; ``cycles`` and ``report`` default to nexus;
* issue 10 item 12: a moving static, and a static whose stored offsets match the other
  foot-flat option, are said by ``calibrate``;
* issue 16 item 6: integer-storage C3Ds: collinear markers give NaN, not an arbitrary angle;
* issue 16 item 7: POINT:UNITS that does not fit the segment lengths is said.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import data_file, shared_file

import gaitangles as ga
from gaitangles.cli import main
from gaitangles.pipeline import compute_angles, seed_knee_torsion
from gaitangles.trial import Trial


def read(path: Path) -> Trial:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ga.read_trial(path)


def warning_lines(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.startswith("gaitangles: warning:")]


# -- issue 10 item 10: the seed's knee rotation and tibial torsion ----------------------


@pytest.mark.parametrize(("rel", "want_deg"), [
    # PROCESSING's torsion (radians) of the biomechZoo walks, and 42798.mp's (degrees) for
    # PlugInC3D, whose file has no PROCESSING: the bones give it
    ("biomechZoo/HC002D/Straight/HC002D06.c3d", None),
    ("biomechZoo/HC040A/Straight/HC040A14.c3d", None),
    ("c3d.org/sample09/PlugInC3D.c3d", {"L": -19.0, "R": -26.0}),
])
def test_seed_knee_rotation_is_nexus_plus_the_torsion(rel: str, want_deg: dict | None) -> None:
    t = read(shared_file(rel))
    tt = seed_knee_torsion(t)
    if want_deg is None:
        want_deg = {s: np.degrees(t.subject[f"{s}TibialTorsion"]) for s in "LR"}
        tol = 1e-3
    else:
        tol = 0.1  # the .mp file rounds to whole degrees
    for s in "LR":
        assert tt[s][0] == pytest.approx(want_deg[s], abs=tol)
        assert tt[s][1] == "measured from the bones"
    seed, nexus = compute_angles(t, "seed"), compute_angles(t, "nexus")
    for s in "LR":
        d = seed[f"{s}KneeAngles"][:, 2] - nexus[f"{s}KneeAngles"][:, 2]
        assert np.nanmedian(d) == pytest.approx(tt[s][0], abs=0.05)


def test_angles_seed_warns_once_with_the_torsion_and_the_fix(
    capsys: pytest.CaptureFixture[str]
) -> None:
    path = shared_file("biomechZoo/HC040A/Straight/HC040A14.c3d")
    assert main(["angles", str(path)]) == 0  # seed: the default of angles
    lines = [w for w in warning_lines(capsys.readouterr().err) if "torsion" in w]
    assert len(lines) == 1
    assert "left -26.6 deg" in lines[0] and "right -22.6 deg" in lines[0]
    assert "--definition nexus" in lines[0]
    assert main(["angles", str(path), "--definition", "nexus"]) == 0
    assert "torsion" not in capsys.readouterr().err


def test_no_torsion_warning_without_torsion(capsys: pytest.CaptureFixture[str]) -> None:
    # test_small: TibialTorsion 0; KAD-Med static: PROCESSING says -12/-18 deg but its
    # stored tibia already is the torsioned one, so the seed's knee is Nexus's (measured 0)
    for path in (data_file("gaitalytics/test_small.c3d"),
                 shared_file("openma-data/plugingait/PiGKadMed_Calibration.c3d")):
        assert main(["angles", str(path)]) == 0
        assert "torsion" not in capsys.readouterr().err


def test_cycles_and_report_default_to_nexus(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = shared_file("biomechZoo/HC040A/Straight/HC040A14.c3d")
    a, b, c = (tmp_path / f"{k}.csv" for k in "abc")
    assert main(["cycles", str(path), "-o", str(a)]) == 0
    assert "torsion" not in capsys.readouterr().err
    assert main(["cycles", str(path), "-o", str(b), "--definition", "nexus"]) == 0
    assert main(["cycles", str(path), "-o", str(c), "--definition", "seed"]) == 0
    assert "left -26.6 deg" in capsys.readouterr().err
    assert a.read_text() == b.read_text() != c.read_text()
    assert "PelvisTilt" in a.read_text().splitlines()[0]
    out = tmp_path / "r.html"
    assert main(["report", str(path), "-o", str(out)]) == 0
    assert "torsion" not in capsys.readouterr().err


def test_help_says_what_seed_is(capsys: pytest.CaptureFixture[str]) -> None:
    for cmd, default in (("angles", "seed"), ("cycles", "nexus"), ("report", "nexus")):
        with pytest.raises(SystemExit):
            main([cmd, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert "formulas (1)-(39) on Plug-in Gait's virtual markers" in text
        assert f"Default: {default}" in text
        assert "assignment" not in text.lower()


def test_docs_describe_seed_by_what_it_is() -> None:
    repo = Path(__file__).resolve().parent.parent
    for rel in ("README.md", "docs/conventions.md", "docs/cycles.md", "docs/validation.md"):
        assert "assignment" not in (repo / rel).read_text().lower(), rel


# -- issue 16 item 7: POINT:UNITS that does not fit the data --------------------------------


def _param_data_pos(data: bytes, group: str, name: str) -> tuple[int, bytes]:
    """Absolute offset and bytes of a parameter's data in a C3D file."""
    from gaitangles.io.c3d import parameter_lookup, parse_parameter_section

    start = (data[0] - 1) * 512
    section = data[start:]
    processor = section[3] - 83
    rec = parameter_lookup(parse_parameter_section(section, processor))[group][name]
    return start + rec.data_pos, rec.data


def with_point_units(src: Path, dst: Path, units: bytes) -> Path:
    """Copy ``src`` with the bytes of POINT:UNITS replaced (same length, padded)."""
    data = bytearray(src.read_bytes())
    pos, old = _param_data_pos(bytes(data), "POINT", "UNITS")
    assert old.strip() == b"mm"
    data[pos : pos + len(old)] = units.ljust(len(old))
    dst.write_bytes(bytes(data))
    return dst


@pytest.mark.parametrize("rel", ["BTKData/PiG/PiG_Calibration3_FF.c3d",
                                 "gaitalytics/test_small.c3d"])
@pytest.mark.parametrize("engine", ["ezc3d", "fast"])
def test_metres_declared_on_millimetre_data_warn(
    tmp_path: Path, rel: str, engine: str
) -> None:
    from gaitangles.errors import UnitsWarning

    src = data_file(rel)
    bad = with_point_units(src, tmp_path / "m.c3d", b"m")
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnitsWarning)
        ga.read_trial(src, engine=engine)  # intact: no warning
    with pytest.warns(UnitsWarning, match=r"POINT:UNITS 'm' does not fit the markers: with "
                      r"it, shank \(LKNE-LANK\) [34]\d\d\.?\d* m.*fit 'mm'"):
        t = ga.read_trial(bad, engine=engine)
    assert t.point_units == "m"


def test_the_unit_changes_nexus_angles_that_is_why_it_warns(tmp_path: Path) -> None:
    # the static's 7 mm of pelvis travel become 7 m: the progression axis turns
    src = shared_file("BTKData/PiG/PiG_Calibration3_FF.c3d")
    bad = with_point_units(src, tmp_path / "m.c3d", b"m")
    a = compute_angles(read(src), "nexus")
    b = compute_angles(read(bad), "nexus")
    diff = max(float(np.nanmax(np.abs(a[k] - b[k]))) for k in a)
    assert diff > 45.0


def test_no_units_warning_on_real_files_and_true_metres(tmp_path: Path) -> None:
    from c3d_builders import write_in_metres

    from gaitangles.errors import UnitsWarning

    metres = write_in_metres(data_file("gaitalytics/test_small.c3d"), tmp_path / "m.c3d")
    cm = with_point_units(data_file("gaitalytics/test_small.c3d"), tmp_path / "cm.c3d", b"cm")
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnitsWarning)
        warnings.filterwarnings("ignore", category=UserWarning)
        ga.read_trial(metres)
    with pytest.warns(UnitsWarning, match="fit 'mm'"):
        ga.read_trial(cm)


# -- issue 16 item 6: collinear markers in integer storage ---------------------------------


@pytest.mark.parametrize(("target", "a", "b", "definition", "hidden"), [
    # the seed's femur: LKNE on the line LFEO-LFEP
    ("LKNE", "LFEO", "LFEP", "seed", ("LHipAngles", "LKneeAngles")),
    # the nexus femur bones: LFEL on the line LFEO-LFEP
    ("LFEL", "LFEO", "LFEP", "nexus", ("LHipAngles", "LKneeAngles")),
])
@pytest.mark.parametrize("engine", ["ezc3d", "fast"])
def test_collinear_markers_in_an_integer_file_give_nan(
    tmp_path: Path, target: str, a: str, b: str, definition: str, hidden: tuple[str, ...],
    engine: str,
) -> None:
    from c3d_builders import with_collinear_marker

    src = shared_file("c3d.org/sample03/gait-pig.c3d")  # integer, POINT:SCALE 0.109 mm
    bad = with_collinear_marker(src, tmp_path / "col.c3d", target, a, b)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t = ga.read_trial(bad, engine=engine)
        intact = ga.read_trial(src, engine=engine)
    assert t.storage == "integer" and t.resolution == pytest.approx(0.10916, abs=1e-5)
    # quantisation left them off the line by a fraction of a millimetre
    from gaitangles.geometry import cross, unit

    perp = np.linalg.norm(cross(t.markers[target] - t.markers[a],
                                unit(t.markers[b] - t.markers[a])), axis=1)
    assert 0.0 < np.nanmax(perp) < t.resolution
    got = compute_angles(t, definition)  # type: ignore[arg-type]
    ref = compute_angles(intact, definition)  # type: ignore[arg-type]
    for k in got:
        if k in hidden:
            assert np.isnan(got[k]).all(), k  # was finite, up to 179 deg
        else:
            np.testing.assert_array_equal(got[k], ref[k])
    # without the resolution (as before) the same frames give arbitrary finite angles
    before = compute_angles(t.with_changes(resolution=0.0), definition)  # type: ignore[arg-type]
    assert np.isfinite(before[hidden[0]]).any()


def test_resolution_changes_nothing_on_real_integer_files() -> None:
    for rel in ("c3d.org/sample03/gait-pig.c3d", "c3d.org/sample03/gait-raw.c3d",
                "c3d.org/sample09/PlugInC3D.c3d"):
        t = read(shared_file(rel))
        assert t.resolution > 0
        for d in ("seed", "nexus"):
            a = compute_angles(t, d, strict=False)  # type: ignore[arg-type]
            b = compute_angles(t.with_changes(resolution=0.0), d, strict=False)  # type: ignore[arg-type]
            for k in a:
                np.testing.assert_array_equal(a[k], b[k])
    assert read(data_file("gaitalytics/test_small.c3d")).resolution == 0.0  # float storage


def test_resolution_threshold_on_synthetic_frames(rng: np.random.Generator) -> None:
    from gaitangles.geometry import frame_from_zy

    n, res = 1000, 0.1
    z = rng.normal(size=(n, 3)) * 200.0
    along = z * rng.uniform(0.2, 0.8, size=(n, 1))
    noisy = along + rng.uniform(-res, res, size=(n, 3))  # collinear up to quantisation
    assert np.isfinite(frame_from_zy(z, noisy)).all()  # the float threshold misses them
    assert np.isnan(frame_from_zy(z, noisy, resolution=res)).all()
    # a real segment: y 20 mm off the z line is kept
    side = np.cross(z, rng.normal(size=(n, 3)))
    side *= 20.0 / np.linalg.norm(side, axis=1, keepdims=True)
    assert np.isfinite(frame_from_zy(z, along + side, resolution=res)).all()


# -- issue 10 item 12: calibration on a moving static, foot-flat option -------------------


def calibration_warnings(static: Trial, **subject: float) -> list[str]:
    from gaitangles.errors import CalibrationWarning
    from gaitangles.plugin_gait import calibrate_with_sources

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        calibrate_with_sources(cli=dict(subject), static=static)
    return [str(w.message) for w in caught if issubclass(w.category, CalibrationWarning)]


def test_calibrate_says_the_stored_offsets_match_foot_flat(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = shared_file("BTKData/PiG/PiG_Calibration3_FF.c3d")
    out = tmp_path / "s.json"
    assert main(["calibrate", str(path), "-o", str(out)]) == 0
    lines = [w for w in warning_lines(capsys.readouterr().err) if "foot-flat" in w]
    assert len(lines) == 1
    assert "left: with foot flat 0.0000 deg apart, without (as asked) 0.60 deg" in lines[0]
    assert "right: with foot flat 0.0000 deg apart, without (as asked) 3.28 deg" in lines[0]
    assert "--subject LFootFlat=1 --subject RFootFlat=1" in lines[0]
    assert main(["calibrate", str(path), "-o", str(out), "--subject", "LFootFlat=1",
                 "--subject", "RFootFlat=1"]) == 0
    assert "foot-flat" not in capsys.readouterr().err


def test_calibrate_says_the_reverse_too() -> None:
    t = read(shared_file("BTKData/PiG/PiG_Calibration3_noFF.c3d"))
    said = calibration_warnings(t, LFootFlat=1.0, RFootFlat=1.0)
    assert len(said) == 1 and "LFootFlat=0, RFootFlat=0" in said[0]
    assert calibration_warnings(t) == []


@pytest.mark.parametrize("rel", ["biomechZoo/HC002D/Static/HC002D02.c3d",
                                 "biomechZoo/HC030A/Static/HC030A01.c3d",
                                 "biomechZoo/HC039A/Static/HC039A01.c3d"])
def test_biomechzoo_statics_were_calibrated_with_foot_flat(rel: str) -> None:
    # their PROCESSING holds no foot-flat flag, but the offsets are the foot-flat ones
    t = read(shared_file(rel))
    said = calibration_warnings(t)
    assert len(said) == 1 and "LFootFlat=1, RFootFlat=1" in said[0]
    assert calibration_warnings(t, LFootFlat=1.0, RFootFlat=1.0) == []


def test_no_foot_flat_warning_when_neither_option_matches() -> None:
    # HC040A04's stored offsets are 2.4 deg from either option (docs/validation.md)
    t = read(shared_file("biomechZoo/HC040A/Static/HC040A04.c3d"))
    assert calibration_warnings(t) == calibration_warnings(t, LFootFlat=1.0,
                                                           RFootFlat=1.0) == []


def test_a_walking_trial_given_as_static_is_said(capsys: pytest.CaptureFixture[str],
                                                  tmp_path: Path) -> None:
    walk = shared_file("BTKData/PiG/PiG_Motion3_FF.c3d")
    assert main(["calibrate", str(walk), "-o", str(tmp_path / "s.json")]) == 0
    lines = [w for w in warning_lines(capsys.readouterr().err) if "moves" in w]
    assert len(lines) == 1 and "LTOE covers 3964 mm over 2.93 s" in lines[0]


def test_no_static_of_the_shared_data_moves() -> None:
    import test_plausibility

    from gaitangles.plugin_gait.calibration import STATIC_MOTION_MM, static_motion

    moved = [static_motion(read(shared_file(r)))[0] for r in test_plausibility.STATICS]
    walked = [static_motion(read(shared_file(r)))[0] for r in test_plausibility.WALKS]
    assert max(moved) < 0.35 * STATIC_MOTION_MM < 10 * STATIC_MOTION_MM < min(walked)


def test_batch_seed_says_how_many_trials_have_a_torsion(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    twisted = shared_file("biomechZoo/HC002D/Straight/HC002D06.c3d")
    straight = data_file("gaitalytics/test_small.c3d")
    assert main(["batch", str(twisted), str(straight), "-o", str(tmp_path / "ds"),
                 "--workers", "1", "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "1 trial(s) have a tibial torsion above 1 deg" in err
    assert main(["batch", str(twisted), "-o", str(tmp_path / "nx"), "--workers", "1",
                 "--no-progress", "--definition", "nexus"]) == 0
    assert "torsion" not in capsys.readouterr().err
