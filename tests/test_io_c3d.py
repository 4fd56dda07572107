"""C3D reader: storage formats, labels, units, gaps, events, frame numbering, bad files.

Oracle: the independent pure-Python ``c3d`` package reading the same bytes (it applies
the scale of integer files and reports residual -1 for invalid samples), and ezc3d's raw
arrays.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from conftest import TESTS_DATA, data_file, shared_file

import gaitangles
from gaitangles.errors import InvalidFileError, TruncatedFileError, UnsupportedFormatError
from gaitangles.io._common import split_prefix
from gaitangles.io.c3d import _events, check_c3d_layout, parameter_lookup, read_c3d

ezc3d = pytest.importorskip("ezc3d")
c3d_pkg = pytest.importorskip("c3d")


def _c3d_pkg_points(path: Path) -> tuple[list[str], np.ndarray]:
    """Labels and (n_frames, n_points, 5) points as the ``c3d`` package reads them."""
    with open(path, "rb") as fh:
        r = c3d_pkg.Reader(fh)
        labels = [s.strip() for s in r.get("POINT:LABELS").string_array]
        if r.get("POINT:LABELS2") is not None:
            labels += [s.strip() for s in r.get("POINT:LABELS2").string_array]
        pts = np.stack([p for _, p, _ in r.read_frames(copy=True)])
    return labels[: pts.shape[1]], pts


def _compare_with_c3d_pkg(path: Path, rtol: float) -> gaitangles.Trial:
    trial = read_c3d(path)
    labels, pts = _c3d_pkg_points(path)
    names, _ = split_prefix(labels)
    seen = set()
    for i, name in enumerate(names):
        if name in seen:
            continue
        seen.add(name)
        arr = trial.markers.get(name, trial.outputs.get(name))
        assert arr is not None, name
        want = pts[:, i, :3].astype(np.float64)
        invalid = (pts[:, i, 3] < 0) | np.all(want == 0, axis=1)
        assert np.array_equal(np.isnan(arr).all(axis=1), invalid), name
        np.testing.assert_allclose(arr[~invalid], want[~invalid], rtol=rtol, atol=0,
                                   err_msg=name)
    return trial


def test_float_storage_matches_independent_reader() -> None:
    """Float C3D (Nexus 1.4): every point equals the c3d package's float32 values."""
    t = _compare_with_c3d_pkg(TESTS_DATA / "PiG_Motion3_FF.c3d", rtol=0.0)
    assert t.storage == "float" and t.n_frames == 293 and t.rate == 100.0
    assert "LHipAnglesV" in t.outputs and t.output_types["LHipAnglesV"] == "angle"


def test_integer_storage_dec_and_subject_prefix() -> None:
    """gait-pig.c3d: integer storage (SCALE +0.109), DEC processor, labels ``A22:...``."""
    path = TESTS_DATA / "gait-pig.c3d"
    layout = check_c3d_layout(path)
    assert layout.processor == 85 and layout.scale > 0
    # both readers apply the scale; the c3d package rounds the product to float32
    t = _compare_with_c3d_pkg(path, rtol=2.0**-23)
    assert t.storage == "integer" and t.rate == 50.0 and t.n_frames == 142
    assert t.subject_name == "A22"
    assert "LKNE" in t.markers and "A22:LKNE" not in t.markers
    assert "LHipAngles" in t.outputs and "LHipAngles" not in t.markers
    # quantised: every stored value is a multiple of the scale
    q = t.markers["LKNE"][~np.isnan(t.markers["LKNE"][:, 0])] / layout.scale
    np.testing.assert_allclose(q, np.round(q), atol=1e-3)


def test_labels2_past_255_points() -> None:
    """HC039A17 (biomechZoo): 290 points, 35 of them named in POINT:LABELS2."""
    path = TESTS_DATA / "HC039A17.c3d"
    point = parameter_lookup(check_c3d_layout(path).records)["POINT"]
    assert point["LABELS"].dims[1] == 255 and point["LABELS2"].dims[1] == 35
    t = _compare_with_c3d_pkg(path, rtol=0.0)
    in_labels2 = [s.decode() for s in point["LABELS2"].strings()]
    assert all(lab in t.markers or lab in t.outputs for lab in in_labels2)
    assert not any(k.startswith("unnamed_") for k in list(t.markers) + list(t.outputs))
    assert t.subject["LTibialTorsion"] != 0  # the file with tibial torsion


def test_units_in_metres_are_converted(tmp_path: Path) -> None:
    """A copy in metres (built with ezc3d): markers back in mm, outputs not scaled."""
    from c3d_builders import write_in_metres

    src = TESTS_DATA / "PiG_Motion3_FF.c3d"
    metres = write_in_metres(src, tmp_path / "metres.c3d")
    t0, t = read_c3d(src), read_c3d(metres)
    assert t.point_units == "m"
    for k, v in t0.markers.items():
        # float32 metres: 1 ulp at 2 m is 1.2e-4 mm
        np.testing.assert_allclose(t.markers[k], v, atol=2.5e-4, rtol=0, err_msg=k)
    for k, v in t0.outputs.items():
        np.testing.assert_array_equal(t.outputs[k], v)


def test_gaps_residual_minus_one_are_nan() -> None:
    """Vicon gaps (residual -1) are NaN, exactly where the c3d package reports them."""
    path = TESTS_DATA / "PiG_Motion3_FF.c3d"
    labels, pts = _c3d_pkg_points(path)
    t = read_c3d(path)
    invalid = pts[:, :, 3] < 0
    assert invalid.any()
    for i, lab in enumerate(labels):
        if lab in t.markers:
            assert np.array_equal(np.isnan(t.markers[lab][:, 0]), invalid[:, i]), lab


def test_gaps_exact_zero_with_residual_zero_are_nan() -> None:
    """Vicon_analysis.c3d (MLS rewrite): gaps stored as 0,0,0 with residual 0."""
    path = shared_file("c3d.org/sample23/Vicon_analysis.c3d")
    labels, pts = _c3d_pkg_points(path)
    t = read_c3d(path)
    zero = np.all(pts[:, :, :3] == 0, axis=2)
    assert zero.any() and not (pts[:, :, 3] < 0)[zero].any()  # residual is not -1 there
    checked = 0
    for i, lab in enumerate(labels):
        arr = t.markers.get(lab, t.outputs.get(lab))
        if arr is not None and zero[:, i].any():
            assert np.isnan(arr[zero[:, i]]).all(), lab
            assert not np.isnan(arr[~zero[:, i] & (pts[:, i, 3] >= 0)]).any(), lab
            checked += 1
    assert checked > 10
    assert {e.label for e in t.events} <= {"Foot Strike", "Foot Off"}  # lower case stored


@pytest.mark.parametrize("layout", ["rows", "columns", "flat"])
def test_event_times_layouts(layout: str) -> None:
    """EVENT:TIMES as (2, N) [min; sec], (N, 2), or flat interleaved: same events."""
    minutes = np.array([0.0, 0.0, 1.0])
    seconds = np.array([1.25, 2.5, 0.5])
    times = {"rows": np.stack([minutes, seconds]),
             "columns": np.stack([minutes, seconds], axis=1),
             "flat": np.stack([minutes, seconds], axis=1).ravel()}[layout]
    params = {"EVENT": {"LABELS": ["Foot Strike", "foot off", "Foot Strike"],
                        "CONTEXTS": ["Left", "Right", "Left"], "TIMES": times, "USED": [3]}}
    ev = _events(params, 100.0)
    assert [(e.label, e.context, e.time, e.frame) for e in ev] == [
        ("Foot Strike", "Left", 1.25, 126),
        ("Foot Off", "Right", 2.5, 251),
        ("Foot Strike", "Left", 60.5, 6051),
    ]


def test_events_of_a_real_file_match_the_c3d_package() -> None:
    path = TESTS_DATA / "PiG_Motion3_FF.c3d"
    t = read_c3d(path)
    with open(path, "rb") as fh:
        r = c3d_pkg.Reader(fh)
        times = np.asarray(r.get("EVENT:TIMES").float_array).reshape(-1, 2)
        labels = [s.strip() for s in r.get("EVENT:LABELS").string_array]
    secs = np.sort(times[:, 0] * 60 + times[:, 1])
    assert len(t.events) == len(labels) == 12
    np.testing.assert_allclose([e.time for e in t.events], secs, rtol=0, atol=0)
    assert all(e.frame == round(e.time * 100) + 1 for e in t.events)


def test_first_frame_from_header_and_actual_start_field() -> None:
    assert read_c3d(gaitangles.example_path()).first_frame == 249
    assert read_c3d(TESTS_DATA / "PiG_Motion3_FF.c3d").first_frame == 725
    assert read_c3d(data_file("pyCGM/Test_Files/Movement_trial.c3d")).first_frame == 695


# ----------------------------------------------------------------------------- bad files
def _mutated(tmp_path: Path, edit, name: str = "bad.c3d") -> Path:  # type: ignore[no-untyped-def]
    raw = bytearray((TESTS_DATA / "PiG_Motion3_FF.c3d").read_bytes())
    edit(raw)
    p = tmp_path / name
    p.write_bytes(bytes(raw))
    return p


def test_not_a_c3d(tmp_path: Path) -> None:
    p = tmp_path / "x.c3d"
    p.write_bytes(b"Frame,X\n1,2\n" * 100)
    with pytest.raises(InvalidFileError, match="not a C3D file"):
        read_c3d(p)


def test_shorter_than_header(tmp_path: Path) -> None:
    p = _mutated(tmp_path, lambda r: r.__delitem__(slice(300, None)))
    with pytest.raises(TruncatedFileError, match="shorter than its 512-byte header"):
        read_c3d(p)


def test_cut_inside_parameters(tmp_path: Path) -> None:
    p = _mutated(tmp_path, lambda r: r.__delitem__(slice(2048, None)))
    with pytest.raises(TruncatedFileError, match="ends inside its parameter section"):
        read_c3d(p)


def test_mips_is_unsupported(tmp_path: Path) -> None:
    p = _mutated(tmp_path, lambda r: r.__setitem__(512 + 3, 86))
    with pytest.raises(UnsupportedFormatError, match="big-endian"):
        read_c3d(p)


def test_unknown_processor(tmp_path: Path) -> None:
    p = _mutated(tmp_path, lambda r: r.__setitem__(512 + 3, 0))
    with pytest.raises(InvalidFileError, match="unknown processor type 0"):
        read_c3d(p)


def test_header_and_point_used_disagree(tmp_path: Path) -> None:
    p = _mutated(tmp_path, lambda r: r.__setitem__(slice(2, 4), struct.pack("<H", 500)))
    with pytest.raises(InvalidFileError, match="declares 500 points but POINT:USED says 97"):
        read_c3d(p)


def test_no_frames(tmp_path: Path) -> None:
    def edit(r: bytearray) -> None:
        r[6:8] = struct.pack("<H", 10)
        r[8:10] = struct.pack("<H", 5)

    with pytest.raises(InvalidFileError, match="frames 10 to 5: no frames"):
        read_c3d(_mutated(tmp_path, edit))


def test_non_finite_rate(tmp_path: Path) -> None:
    layout = check_c3d_layout(TESTS_DATA / "PiG_Motion3_FF.c3d")
    rate = parameter_lookup(layout.records)["POINT"]["RATE"]

    def edit(r: bytearray) -> None:
        r[20:24] = struct.pack("<f", float("nan"))
        pos = 512 + rate.data_pos
        r[pos : pos + 4] = struct.pack("<f", float("inf"))

    with pytest.raises(InvalidFileError, match="point rate of nan Hz"):
        read_c3d(_mutated(tmp_path, edit))


def test_analog_count_disagrees(tmp_path: Path) -> None:
    p = _mutated(tmp_path, lambda r: r.__setitem__(slice(4, 6), struct.pack("<H", 341)))
    with pytest.raises(InvalidFileError, match="341 analog samples per frame but ANALOG"):
        read_c3d(p)


def test_record_pointing_past_the_section(tmp_path: Path) -> None:
    layout = check_c3d_layout(TESTS_DATA / "PiG_Motion3_FF.c3d")
    rec = parameter_lookup(layout.records)["POINT"]["USED"]
    pos = 512 + rec.pos + 2 + len(rec.name)
    p = _mutated(tmp_path, lambda r: r.__setitem__(slice(pos, pos + 2), struct.pack("<h", 32000)))
    with pytest.raises(InvalidFileError, match="damaged C3D parameter section"):
        read_c3d(p)


def test_truncated_data_refused_then_allowed(tmp_path: Path) -> None:
    src = TESTS_DATA / "PiG_Motion3_FF.c3d"
    layout = check_c3d_layout(src)
    keep = (layout.data_start_block - 1) * 512 + 200 * layout.frame_bytes + 100
    p = _mutated(tmp_path, lambda r: r.__delitem__(slice(keep, None)))
    with pytest.raises(TruncatedFileError, match="only 200 complete frames.*--allow-truncated"):
        read_c3d(p)
    with pytest.warns(gaitangles.errors.GaitAnglesWarning, match="frames 925-1017 are missing"):
        t = read_c3d(p, allow_truncated=True)
    t0 = read_c3d(src)
    assert t.n_frames == 200 and t.first_frame == t0.first_frame
    for k in t0.markers:
        np.testing.assert_array_equal(t.markers[k], t0.markers[k][:200])


def test_truncated_before_first_frame_even_when_allowed(tmp_path: Path) -> None:
    layout = check_c3d_layout(TESTS_DATA / "PiG_Motion3_FF.c3d")
    keep = (layout.data_start_block - 1) * 512 + 10
    p = _mutated(tmp_path, lambda r: r.__delitem__(slice(keep, None)))
    with pytest.raises(TruncatedFileError, match="not one complete frame"):
        read_c3d(p, allow_truncated=True)
