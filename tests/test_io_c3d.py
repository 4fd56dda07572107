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
    with pytest.raises(TruncatedFileError, match="only 200 complete frames.*allow_truncated=True"):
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


# ------------------------------------------------------------------ one layout, both readers
# Byte edits of real files that ezc3d crashes on, or that both readers used to read as if
# header and parameters agreed (issue 16 items 1, 3, 4). Both readers share one layout
# check (gaitangles.io.c3d_format) and must refuse each one with the same clean message.
from gaitangles.io.c3d_fast import read_c3d_fast  # noqa: E402

READERS = {"ezc3d": read_c3d, "fast": read_c3d_fast}


def _param_edit(src: Path, group: str, name: str, what: str, value: int | bytes) -> bytearray:
    """``src``'s bytes with one byte of a parameter record changed (type, ndim or data)."""
    raw = bytearray(src.read_bytes())
    rec = parameter_lookup(check_c3d_layout(src).records)[group][name]
    start = (raw[0] - 1) * 512
    body = start + rec.pos + 2 + len(rec.name) + 2
    if what == "type":
        raw[body] = int(value) & 0xFF  # type: ignore[arg-type]
    elif what == "ndim":
        raw[body + 1] = int(value)  # type: ignore[arg-type]
    else:
        assert isinstance(value, bytes)
        pos = start + rec.data_pos
        raw[pos : pos + len(value)] = value
    return raw


CRASHERS = [  # issue 16 item 1: each segfaults ezc3d 1.7.2
    ("POINT", "RATE", "type", -1, "POINT:RATE is stored as characters"),
    ("ANALOG", "GEN_SCALE", "type", -1, "ANALOG:GEN_SCALE is stored as characters"),
    ("EVENT", "USED", "type", -1, "EVENT:USED is stored as characters"),
    ("ANALOG", "RATE", "type", -1, "ANALOG:RATE is stored as characters"),
    ("ANALOG", "LABELS", "ndim", 0, "ANALOG:LABELS is text without dimensions"),
]


@pytest.mark.parametrize("reader", READERS)
@pytest.mark.parametrize(("group", "name", "what", "value", "message"), CRASHERS,
                         ids=[f"{g}:{n}-{w}" for g, n, w, _, _ in CRASHERS])
def test_files_that_crash_ezc3d_are_refused(tmp_path: Path, reader: str, group: str, name: str,
                                            what: str, value: int, message: str) -> None:
    bad = tmp_path / "bad.c3d"
    bad.write_bytes(bytes(_param_edit(TESTS_DATA / "PiG_Motion3_FF.c3d", group, name, what,
                                      value)))
    with pytest.raises(InvalidFileError, match=message):
        READERS[reader](bad)


@pytest.mark.ezc3d_bug
@pytest.mark.skipif(ezc3d.__version__ != "1.7.2", reason="crashes seen with ezc3d 1.7.2")
@pytest.mark.parametrize(("group", "name", "what", "value", "message"), CRASHERS,
                         ids=[f"{g}:{n}-{w}" for g, n, w, _, _ in CRASHERS])
def test_ezc3d_itself_crashes_on_them(tmp_path: Path, group: str, name: str, what: str,
                                      value: int, message: str) -> None:
    """Why the check runs before ezc3d: given the file, ezc3d kills the interpreter."""
    import subprocess
    import sys

    bad = tmp_path / "bad.c3d"
    bad.write_bytes(bytes(_param_edit(TESTS_DATA / "PiG_Motion3_FF.c3d", group, name, what,
                                      value)))
    code = f"import ezc3d; ezc3d.c3d({str(bad)!r}, extract_forceplat_data=False)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=120)
    assert proc.returncode < 0  # killed by a signal (SIGSEGV)


def test_a_crasher_fails_one_trial_not_the_batch(tmp_path: Path) -> None:
    """``batch --engine ezc3d`` with one such file: that trial errors, the others are done."""
    from gaitangles.batch import run_batch

    folder = tmp_path / "in"
    folder.mkdir()
    (folder / "good.c3d").write_bytes((TESTS_DATA / "PiG_Motion3_FF.c3d").read_bytes())
    (folder / "bad.c3d").write_bytes(bytes(_param_edit(
        TESTS_DATA / "PiG_Motion3_FF.c3d", "POINT", "RATE", "type", -1)))
    res = run_batch([folder], tmp_path / "out", workers=1, engine="ezc3d")
    assert res.n_done == 1 and len(res.failed) == 1
    assert res.failed[0].path.endswith("bad.c3d")
    assert "POINT:RATE is stored as characters" in str(res.failed[0].message)


def _header_edit(src: Path, offset: int, fmt: str, value: float) -> bytearray:
    raw = bytearray(src.read_bytes())
    raw[offset : offset + struct.calcsize(fmt)] = struct.pack(fmt, value)
    return raw


DISAGREEMENTS = [  # issue 16 items 3 and 4: (file, edit, message)
    ("BTKData/PiG/PiG_Motion3_FF.c3d", "scale_sign", "scale of 0.1 .integer storage. but "
     "POINT:SCALE says -0.1"),
    ("BTKData/PiG/PiG_Motion3_FF.c3d", "rate_1e9", "100 Hz but POINT:RATE says 1e.09 Hz"),
    ("BTKData/PiG/PiG_Motion3_FF.c3d", "data_start_early", r"data section \(block 18\) does "
     "not start after"),
    ("gaitalytics/test_small.c3d", "points_190", "declares 190 points but POINT:USED says 191"),
    ("gaitalytics/test_small.c3d", "data_start_86", r"data section \(block 86\)"),
    ("gaitalytics/test_small.c3d", "first_250", "declares 336 frames but POINT:FRAMES says 337"),
    ("gaitalytics/test_small.c3d", "data_start_param", "POINT:DATA_START says 88"),
]


def _disagreeing(src: Path, edit: str) -> bytearray:
    layout = check_c3d_layout(src)
    if edit == "scale_sign":
        return _header_edit(src, 12, "<f", -layout.scale)
    if edit == "rate_1e9":
        return _param_edit(src, "POINT", "RATE", "data", struct.pack("<f", 1e9))
    if edit == "data_start_early":
        return _header_edit(src, 16, "<H", layout.data_start_block - 1)
    if edit == "points_190":
        return _header_edit(src, 2, "<H", layout.n_points - 1)
    if edit == "data_start_86":
        return _header_edit(src, 16, "<H", 86)
    if edit == "first_250":
        return _header_edit(src, 6, "<H", layout.first_frame + 1)
    return _param_edit(src, "POINT", "DATA_START", "data", struct.pack("<h", 88))


@pytest.mark.parametrize("reader", READERS)
@pytest.mark.parametrize(("source", "edit", "message"), DISAGREEMENTS,
                         ids=[e for _, e, _ in DISAGREEMENTS])
def test_header_and_parameters_that_disagree_are_refused_by_both_readers(
        tmp_path: Path, reader: str, source: str, edit: str, message: str) -> None:
    src = shared_file(source)
    bad = tmp_path / "bad.c3d"
    bad.write_bytes(bytes(_disagreeing(src, edit)))
    with pytest.raises(InvalidFileError, match=message):
        READERS[reader](bad)


def test_the_cli_refuses_them_on_every_command(tmp_path: Path) -> None:
    from gaitangles.cli import main

    src = shared_file("gaitalytics/test_small.c3d")
    for edit in ("points_190", "data_start_86", "first_250"):
        bad = tmp_path / f"{edit}.c3d"
        bad.write_bytes(bytes(_disagreeing(src, edit)))
        for argv in (["info", str(bad)], ["angles", str(bad), "-o", str(tmp_path / "o.csv")]):
            assert main(argv) == 1, (edit, argv)
        assert not (tmp_path / "o.csv").exists()


# ----------------------------------------------------------------------------- frames
def test_start_field_high_word_65535_does_not_number_frames_from_4e9(tmp_path: Path) -> None:
    """TRIAL:ACTUAL_START_FIELD = (725, 65535): unsigned words say frame 4 294 902 485, but
    ACTUAL_END_FIELD says 1017: the fields disagree, the header's numbering is used."""
    src = TESTS_DATA / "PiG_Motion3_FF.c3d"
    bad = tmp_path / "start.c3d"
    bad.write_bytes(bytes(_param_edit(src, "TRIAL", "ACTUAL_START_FIELD", "data",
                                      struct.pack("<hh", 725, -1))))
    ref = read_c3d(src)
    for reader in READERS.values():
        with pytest.warns(gaitangles.errors.GaitAnglesWarning,
                          match="4294902485 to 1017, which disagree"):
            t = reader(bad)
        assert t.first_frame == 725 == ref.first_frame
        assert t.n_frames == ref.n_frames
        np.testing.assert_array_equal(t.markers["LASI"], ref.markers["LASI"])


def test_start_field_words_are_unsigned(tmp_path: Path) -> None:
    """A capture exported from frame 40 000 (low word 40000 > 32767, stored as -25536)."""
    src = TESTS_DATA / "PiG_Motion3_FF.c3d"
    layout = check_c3d_layout(src)
    raw = _param_edit(src, "TRIAL", "ACTUAL_START_FIELD", "data", struct.pack("<hh", -25536, 0))
    n = layout.n_frames
    end = 40000 + n - 1
    p = tmp_path / "late.c3d"
    p.write_bytes(bytes(raw))
    raw = _param_edit(p, "TRIAL", "ACTUAL_END_FIELD", "data",
                      struct.pack("<hh", end - 65536 if end > 32767 else end, 0))
    raw[6:10] = struct.pack("<HH", 40000, end)
    p.write_bytes(bytes(raw))
    for reader in READERS.values():
        t = reader(p)
        assert t.first_frame == 40000 and t.n_frames == n


def test_event_group_without_used(tmp_path: Path) -> None:
    """EVENT:LABELS/TIMES without EVENT:USED (ezc3d-written files): the arrays' length."""
    src = TESTS_DATA / "PiG_Motion3_FF.c3d"
    raw = bytearray(src.read_bytes())
    rec = parameter_lookup(check_c3d_layout(src).records)["EVENT"]["USED"]
    raw[(raw[0] - 1) * 512 + rec.pos + 2 : (raw[0] - 1) * 512 + rec.pos + 6] = b"USEX"
    p = tmp_path / "no_used.c3d"
    p.write_bytes(bytes(raw))
    ref = read_c3d(src)
    assert len(ref.events) > 0
    for reader in READERS.values():
        assert reader(p).events == ref.events
    from gaitangles.cli import main

    assert main(["info", str(p)]) == 0


# ------------------------------------------------------------- labels: duplicates, subjects
def _relabel(src: Path, changes: dict[int, str]) -> bytearray:
    """``src``'s bytes with POINT:LABELS entries ``{index: new text}`` rewritten in place."""
    raw = bytearray(src.read_bytes())
    rec = parameter_lookup(check_c3d_layout(src).records)["POINT"]["LABELS"]
    width = rec.dims[0]
    base = (raw[0] - 1) * 512 + rec.data_pos
    for i, text in changes.items():
        raw[base + i * width : base + (i + 1) * width] = text.encode().ljust(width)
    return raw


def _label_index(src: Path, label: str) -> tuple[int, str]:
    rec = parameter_lookup(check_c3d_layout(src).records)["POINT"]["LABELS"]
    for i, entry in enumerate(rec.strings()):
        text = entry.decode().strip()
        if text.split(":")[-1] == label:
            return i, text[: -len(label)]
    raise AssertionError(label)


def test_duplicate_label_the_model_needs_is_refused(tmp_path: Path) -> None:
    """Issue 16 item 5: LFHD relabelled LKNE (LFHD comes first, so the 'first wins' rule
    put the head marker in the knee's place: hip and knee far off, exit 0)."""
    from gaitangles.cli import main

    src = shared_file("gaitalytics/test_small.c3d")
    i, prefix = _label_index(src, "LFHD")
    assert i < _label_index(src, "LKNE")[0]
    bad = tmp_path / "dup.c3d"
    bad.write_bytes(bytes(_relabel(src, {i: prefix + "LKNE"})))
    for reader in READERS.values():
        t = reader(bad)
        assert t.duplicate_labels == ("LKNE",)
        assert reader(src).duplicate_labels == ()
    out = tmp_path / "a.csv"
    for extra in ([], ["--model", "plugingait"]):  # the seed and the model both use LKNE
        assert main(["angles", str(bad), *extra, "-o", str(out)]) == 1
        assert not out.exists()
    # a repeated label no angle needs (LFHD relabelled RFHD): the intact file's result
    fine = tmp_path / "dup_head.c3d"
    fine.write_bytes(bytes(_relabel(src, {i: prefix + "RFHD"})))
    assert read_c3d_fast(fine).duplicate_labels == ("RFHD",)
    assert main(["angles", str(fine), "-o", str(out)]) == 0
    ref = tmp_path / "ref.csv"
    assert main(["angles", str(src), "-o", str(ref)]) == 0
    assert out.read_bytes() == ref.read_bytes()


def test_duplicate_label_message_names_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                          ) -> None:
    from gaitangles.cli import main

    src = TESTS_DATA / "PiG_Motion3_FF.c3d"
    i, _ = _label_index(src, "*1")
    bad = tmp_path / "dup.c3d"
    bad.write_bytes(bytes(_relabel(src, {i: "LFEO"})))  # an unlabelled marker named LFEO
    assert main(["angles", str(bad), "-o", str(tmp_path / "a.csv")]) == 1
    err = capsys.readouterr().err
    assert "the label LFEO appears more than once" in err and "unexpected" not in err
    with pytest.raises(InvalidFileError, match="LFEO appears more than once"):
        gaitangles.pipeline.compute_angles(read_c3d_fast(bad), "nexus")


def test_several_subjects(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 10 item 13: the first subject by default, with a warning naming the others;
    subject_prefix= / --subject-prefix picks another; info lists them all."""
    from gaitangles.cli import main

    src = TESTS_DATA / "gait-pig.c3d"  # every label is A22:...
    rec = parameter_lookup(check_c3d_layout(src).records)["POINT"]["LABELS"]
    names = [e.decode().strip() for e in rec.strings()]
    second = {i: "B77:" + names[i].split(":")[1] for i in range(len(names) - 5, len(names))}
    p = tmp_path / "two.c3d"
    p.write_bytes(bytes(_relabel(src, second)))
    ref = read_c3d(src)
    for reader in READERS.values():
        with pytest.warns(gaitangles.errors.GaitAnglesWarning,
                          match=r"2 subjects \(A22, B77\); reading A22, the first.*"
                                "subject_prefix=.B77."):
            t = reader(p)
        assert t.subject_name == "A22" and t.subjects == ("A22", "B77")
        b = reader(p, subject_prefix="B77")
        assert b.subject_name == "B77" and b.subjects == ("B77", "A22")
        last = names[-1].split(":")[1]
        np.testing.assert_array_equal(b.markers[last], ref.markers[last])
        assert f"A22:{names[0].split(':')[1]}" in b.markers
        with pytest.raises(InvalidFileError, match="no subject prefix 'C'.*A22, B77"):
            reader(p, subject_prefix="C")
    assert main(["info", str(p)]) == 0
    out = capsys.readouterr()
    assert "the labels carry 2 subjects: A22, B77" in out.out and "B77" in out.err
    assert main(["info", str(p), "--subject-prefix", "B77"]) == 0
    out = capsys.readouterr()
    assert "subject:       B77" in out.out and "warning" not in out.err
    assert main(["info", str(p), "--subject-prefix", "C"]) == 1


# ------------------------------------------- found by the fuzzer's reader differential
def test_records_must_end_where_the_next_begins(tmp_path: Path) -> None:
    """A parameter's dimension count changed (1 -> 0): its data shrinks, the record ends
    before the next one. ezc3d refuses it ("not standard"); so must the fast reader."""
    src = TESTS_DATA / "PiG_Motion3_FF.c3d"
    bad = tmp_path / "ndim.c3d"
    bad.write_bytes(bytes(_param_edit(src, "PROCESSING", "LTHIGHROTATION", "ndim", 0)))
    for reader in READERS.values():
        with pytest.raises(InvalidFileError, match="ends 1 bytes before the next record"):
            reader(bad)


def test_negative_record_offset_is_refused(tmp_path: Path) -> None:
    src = TESTS_DATA / "PiG_Motion3_FF.c3d"
    raw = bytearray(src.read_bytes())
    rec = parameter_lookup(check_c3d_layout(src).records)["PROCESSING"]["LLEGLENGTH"]
    pos = (raw[0] - 1) * 512 + rec.pos + 2 + len(rec.name)
    raw[pos : pos + 2] = struct.pack("<h", -32768)
    bad = tmp_path / "neg.c3d"
    bad.write_bytes(bytes(raw))
    for reader in READERS.values():
        with pytest.raises(InvalidFileError, match="negative offset"):
            reader(bad)


def test_nul_bytes_inside_a_label_are_dropped_as_ezc3d_does(tmp_path: Path) -> None:
    src = TESTS_DATA / "PiG_Motion3_FF.c3d"
    i, _ = _label_index(src, "RFOL")
    p = tmp_path / "nul.c3d"
    p.write_bytes(bytes(_relabel(src, {i: "RF\x00OL"})))
    fast, ez = read_c3d_fast(p), read_c3d(p)
    assert list(fast.markers) == list(ez.markers)
    np.testing.assert_array_equal(fast.markers["RFOL"], read_c3d(src).markers["RFOL"])


def test_a_scalar_ezc3d_reads_must_hold_a_value(tmp_path: Path) -> None:
    """POINT:RATE's dimension count 0 -> 4: its 4 bytes become dimensions (0, 0, 200, 66),
    so it holds no value and ezc3d segfaults reading its first (found by the fuzzer)."""
    src = TESTS_DATA / "PiG_Motion3_FF.c3d"
    bad = tmp_path / "rate.c3d"
    bad.write_bytes(bytes(_param_edit(src, "POINT", "RATE", "ndim", 4)))
    for reader in READERS.values():
        with pytest.raises(InvalidFileError, match="POINT:RATE holds no value"):
            reader(bad)
