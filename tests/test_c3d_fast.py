"""The memory-mapped C3D reader against ezc3d (the reference), value for value.

Oracles: ezc3d's decoding of the same bytes (every C3D of ../shared/data, and synthetic
files of both storage formats and the three processor types), and the arrays written
into the synthetic files. The Intel float files are written by ezc3d; the integer, DEC
and SGI variants are built here byte by byte from them and ezc3d must read them the same.
"""

from __future__ import annotations

import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED_DATA, shared_file

from gaitangles.errors import (
    GaitAnglesWarning,
    InvalidFileError,
    TruncatedFileError,
    UnsupportedFormatError,
)
from gaitangles.io import read_trial
from gaitangles.io.c3d import read_c3d
from gaitangles.io.c3d_fast import read_c3d_fast

ezc3d = pytest.importorskip("ezc3d")

REAL_C3D = sorted(SHARED_DATA.glob("**/*.c3d")) if SHARED_DATA.exists() else []


# --------------------------------------------------------------------------- comparison
def _same_value(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        x, y = np.asarray(a), np.asarray(b)
        return x.shape == y.shape and np.array_equal(x, y, equal_nan=x.dtype.kind == "f")
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same_value(p, q) for p, q in zip(a, b, strict=True))
    return a == b


def assert_same_analogs(ref, fast) -> None:  # type: ignore[no-untyped-def]
    """Analog samples bit for bit, rate, labels, units, and every field of every plate."""
    assert (ref.analogs is None) == (fast.analogs is None)
    if ref.analogs is not None:
        assert ref.analogs.shape == fast.analogs.shape
        np.testing.assert_array_equal(ref.analogs, fast.analogs)
        assert not fast.analogs.flags.writeable
    assert ref.analog_rate == fast.analog_rate
    assert ref.analog_labels == fast.analog_labels
    assert ref.analog_units == fast.analog_units
    assert len(ref.force_plates) == len(fast.force_plates)
    for a, b in zip(ref.force_plates, fast.force_plates, strict=True):
        assert (a.number, a.type, a.channels, a.zero) == (b.number, b.type, b.channels, b.zero)
        np.testing.assert_array_equal(a.corners, b.corners)
        np.testing.assert_array_equal(a.origin, b.origin)
        assert (a.cal_matrix is None) == (b.cal_matrix is None)
        if a.cal_matrix is not None:
            np.testing.assert_array_equal(a.cal_matrix, b.cal_matrix)


def assert_same_trial(ref, fast, analogs: bool = False) -> None:  # type: ignore[no-untyped-def]
    """Every field of two trials equal; arrays bit for bit (NaN where NaN); with
    ``analogs``, the analog fields too (:func:`assert_same_analogs`)."""
    if analogs:
        assert_same_analogs(ref, fast)
    for attr in ("rate", "first_frame", "n_frames", "events", "point_units", "subject_name",
                 "software", "storage"):
        assert getattr(ref, attr) == getattr(fast, attr), attr
    assert dict(ref.subject) == dict(fast.subject)
    assert dict(ref.output_types) == dict(fast.output_types)
    for field in ("markers", "outputs"):
        a, b = getattr(ref, field), getattr(fast, field)
        assert list(a) == list(b), field
        for k in a:
            np.testing.assert_array_equal(a[k], b[k], err_msg=f"{field} {k}")
    p, q = ref.parameters, fast.parameters
    # ezc3d invents an unnamed empty group for unused group ids and empty mandatory
    # parameters (ANALOG:FORMAT, BITS, FORCE_PLATFORM:CAL_MATRIX) absent from the file.
    assert [g for g in p if g or p[g]] == list(q)
    for g in q:
        for name, value in p[g].items():
            if name not in q[g]:
                assert len(value) == 0, f"{g}:{name} missing"
                continue
            assert _same_value(value, q[g][name]), f"{g}:{name}: {value!r} != {q[g][name]!r}"
        assert set(q[g]) <= set(p[g]), g


@pytest.mark.reference
@pytest.mark.parametrize("path", REAL_C3D, ids=lambda p: str(p.relative_to(SHARED_DATA)))
def test_every_real_file_matches_ezc3d(path: Path) -> None:
    ref = read_c3d(path)
    assert_same_trial(ref, read_c3d_fast(path, analogs=True), analogs=True)
    plain = read_c3d_fast(path)  # without analogs=True: the analog fields stay empty
    assert plain.analogs is None and plain.force_plates == () and plain.analog_labels == ()
    assert_same_trial(ref, plain)


@pytest.mark.reference
@pytest.mark.parametrize("path", REAL_C3D, ids=lambda p: str(p.relative_to(SHARED_DATA)))
def test_every_real_file_plates_match_ezc3d_extraction(path: Path) -> None:
    """The plates against ezc3d's own force-platform extraction (``extract_forceplat_data``):
    corners, ORIGIN (ezc3d turns it to point up, z <= 0: BTK's rule; we keep it as stored),
    the type-4 calibration matrix, and the channels against FORCE_PLATFORM:CHANNEL."""
    fast = read_trial(path, analogs=True)
    ez = ezc3d.c3d(str(path), extract_forceplat_data=True)
    plates = ez["data"]["platform"]
    assert len(fast.force_plates) == len(plates)
    for p, ref in zip(fast.force_plates, plates, strict=True):
        np.testing.assert_array_equal(p.corners, np.asarray(ref["corners"]).T)
        origin = np.asarray(ref["origin"])
        np.testing.assert_array_equal(p.origin if p.origin[2] <= 0 else -p.origin, origin)
        if p.type == 4:
            np.testing.assert_array_equal(p.cal_matrix, ref["cal_matrix"])
        else:
            assert p.cal_matrix is None
        channel = np.asarray(ez["parameters"]["FORCE_PLATFORM"]["CHANNEL"]["value"])
        assert p.channels == tuple(int(c) for c in channel[: len(p.channels), p.number - 1])
        # the samples of each plate are the analog columns its channels name
        assert fast.analogs is not None
        assert all(1 <= c <= fast.analogs.shape[1] for c in p.channels)


def test_read_trial_analogs_use_the_fast_reader(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """``read_trial(path, analogs=True)`` (engine "auto") no longer goes through ezc3d."""
    import gaitangles.io as io

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("read through ezc3d")

    monkeypatch.setattr(io, "read_c3d", refuse)
    path = shared_file("gaitalytics/test_small.c3d")
    t = read_trial(path, analogs=True)
    assert t.analogs is not None and len(t.force_plates) == 4
    with pytest.raises(AssertionError, match="ezc3d"):
        read_trial(path, analogs=True, engine="ezc3d")


def test_real_files_present() -> None:
    if not REAL_C3D:
        pytest.skip("../shared/data is absent on this machine")
    assert len(REAL_C3D) >= 40


def test_example_matches_and_engine_keyword(example_c3d: Path) -> None:
    ref = read_c3d(example_c3d)
    assert_same_trial(ref, read_trial(example_c3d))  # the default: the fast reader
    assert_same_trial(ref, read_trial(example_c3d, engine="fast"))
    assert_same_trial(ref, read_trial(example_c3d, engine="ezc3d"))
    with pytest.raises(ValueError, match="engine"):
        read_trial(example_c3d, engine="btk")


def test_label_subset_is_the_full_read_restricted(example_c3d: Path) -> None:
    full = read_c3d(example_c3d)
    some = read_c3d_fast(example_c3d, labels={"LFEO", "RKNE", "LHipAngles", "NOPE"})
    assert set(some.markers) == {"RKNE", "LFEO"} and set(some.outputs) == {"LHipAngles"}
    for k, v in some.markers.items():
        np.testing.assert_array_equal(v, full.markers[k])
    np.testing.assert_array_equal(some.outputs["LHipAngles"], full.outputs["LHipAngles"])
    assert some.n_frames == full.n_frames and some.events == full.events


# --------------------------------------------------------------------------- synthetic files
N_FRAMES = 120
N_POINTS = 300  # > 255: ezc3d writes POINT:LABELS2


def _synthetic_points(rng: np.random.Generator) -> np.ndarray:
    """(3, N_POINTS, N_FRAMES) in metres (POINT:UNITS m), with NaN gaps."""
    pts = rng.uniform(-2.0, 2.0, size=(3, N_POINTS, N_FRAMES)).round(3)
    pts[:, 5, 10:20] = np.nan
    pts[:, 7, :] = np.nan
    pts[:, 299, 0] = np.nan
    return pts


def _label(i: int) -> str:
    return "LHipAngles" if i == 3 else "RKneeAngles" if i == 4 else f"M{i:03d}"


def _write_intel(path: Path, pts: np.ndarray, start: int = 1001, fields: str = "int16",
                 analog_format: str | None = None) -> None:
    """Write an Intel float C3D with ezc3d: prefixed labels, angles, events, analogs.

    ``fields``: TRIAL:ACTUAL_START_FIELD / END_FIELD as the standard's two int16 words,
    as two reals (what ezc3d's writer stores when they are set from Python), or absent.
    """
    n = pts.shape[2]
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [120.0]
    labels = [f"Sub1:{_label(i)}" for i in range(pts.shape[1])]
    c["parameters"]["POINT"]["LABELS"]["value"] = labels
    c["parameters"]["POINT"]["UNITS"]["value"] = ["m"]
    c["parameters"]["ANALOG"]["RATE"]["value"] = [240.0]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ["EMG1", "EMG2"]
    c["parameters"]["ANALOG"]["USED"]["value"] = [2]
    if analog_format is not None:
        c["parameters"]["ANALOG"]["FORMAT"]["value"] = [analog_format]
    c.add_parameter("POINT", "ANGLES", ["Sub1:LHipAngles", "Sub1:RKneeAngles"])
    c.add_parameter("EVENT", "USED", [2])
    c.add_parameter("EVENT", "LABELS", ["Foot Strike", "foot off"])
    c.add_parameter("EVENT", "CONTEXTS", ["Left", "Right"])
    c.add_parameter("EVENT", "TIMES", np.array([[0.0, 0.0], [0.5, 0.75]]))
    c.add_parameter("PROCESSING", "LLegLength", [870.0])
    c.add_parameter("PROCESSING", "Bodymass", [61.5])
    end = start + n - 1
    for name, value in (("ACTUAL_START_FIELD", start), ("ACTUAL_END_FIELD", end)):
        if fields == "none":
            break
        lo = value & 0xFFFF
        p = ezc3d.ezc3d.Parameter(name, "")
        if fields == "float":
            p.set([float(lo), float(value >> 16)], [2])
        else:
            p.set([lo - 65536 if lo > 32767 else lo, value >> 16], [2])  # int16 words
        c._storage["parameters"].add_parameter("TRIAL", p)
    c["header"]["points"]["first_frame"] = start - 1  # 0-based in ezc3d's header
    data = np.ones((4, pts.shape[1], n))
    data[:3] = pts
    c["data"]["points"] = data
    t = np.arange(2 * n) / 240.0
    c["data"]["analogs"] = np.stack([np.sin(t), np.cos(3 * t)])[None].round(4)
    c.write(str(path))


def _walk_parameters(buf: bytearray, start: int):  # type: ignore[no-untyped-def]
    """Yield (kind, offset_pos, entry) over an Intel parameter section."""
    pos = start + 4
    while True:
        nchar = struct.unpack_from("b", buf, pos)[0]
        gid = struct.unpack_from("b", buf, pos + 1)[0]
        if nchar == 0:
            return
        name = bytes(buf[pos + 2 : pos + 2 + abs(nchar)]).decode()
        off_pos = pos + 2 + abs(nchar)
        offset = struct.unpack_from("<h", buf, off_pos)[0]
        entry = {"gid": gid, "name": name, "off_pos": off_pos}
        if gid > 0:
            body = off_pos + 2
            entry["type"] = struct.unpack_from("b", buf, body)[0]
            ndim = buf[body + 1]
            dims = tuple(buf[body + 2 : body + 2 + ndim])
            entry["data"] = body + 2 + ndim
            entry["count"] = int(np.prod(dims)) if dims else 1
        yield entry
        if offset == 0:
            return
        pos = off_pos + offset


def _to_dec(values: np.ndarray) -> bytes:
    """IEEE float32 to DEC F-float bytes (times 4, 16-bit words swapped)."""
    vals = np.asarray(values, dtype="<f4")
    vals = np.where(vals == 0, np.float32(0.0), vals)  # DEC has no -0 (a reserved operand)
    words = (vals * np.float32(4.0)).view("<u2").reshape(-1, 2)
    return np.ascontiguousarray(words[:, ::-1]).tobytes()


def _floats(values: np.ndarray, processor: int) -> bytes:
    if processor == 85:
        return _to_dec(values)
    return np.asarray(values, dtype=">f4" if processor == 86 else "<f4").tobytes()


def _ints(values: np.ndarray, processor: int) -> bytes:
    """16-bit words, two's complement (a value of 32768-65535 is an unsigned word)."""
    words = np.asarray(values).astype(np.int64) & 0xFFFF
    return words.astype(">u2" if processor == 86 else "<u2").tobytes()


#: Analog storage of the integer variants: word = round(value / ANALOG_SCALE) + offset.
ANALOG_SCALE = 0.001


def transcode(intel: bytes, processor: int, integer_scale: float | None = None,
              analog_offset: int = 2048) -> bytes:
    """Rebuild an Intel float C3D for another processor type and/or integer storage.

    Header words, parameter offsets and values, and the data section are re-encoded;
    gaps become 0, 0, 0 with residual -1 (ezc3d writes NaN, which DEC floats cannot hold);
    with ``integer_scale`` the points are stored as int16 multiples of it (residual word
    -1 for a gap, 0 otherwise) and the analogs as 16-bit words
    ``round(value / ANALOG_SCALE) + analog_offset``, with ANALOG:SCALE = ANALOG_SCALE and
    ANALOG:OFFSET = ``analog_offset`` (-32768 stands for 32768, as Vicon stores it).
    """
    src = bytearray(intel)
    param_start = (src[0] - 1) * 512
    data_block = struct.unpack_from("<H", src, 16)[0]
    n_points, n_analog = struct.unpack_from("<2H", src, 2)
    out = bytearray(src[: (data_block - 1) * 512])
    # header: int16 words except the scale (12-15) and rate (20-23) floats
    for off in list(range(2, 12, 2)) + [16, 18] + list(range(24, 308, 2)):
        out[off : off + 2] = _ints(np.frombuffer(src, "<i2", 1, off), processor)
    scale = np.frombuffer(src, "<f4", 1, 12)
    if integer_scale is not None:
        scale = np.array([integer_scale], dtype="<f4")
    out[12:16] = _floats(scale, processor)
    out[20:24] = _floats(np.frombuffer(src, "<f4", 1, 20), processor)
    out[param_start + 3] = processor
    groups = {}
    for e in _walk_parameters(src, param_start):
        out[e["off_pos"] : e["off_pos"] + 2] = _ints(np.frombuffer(src, "<i2", 1, e["off_pos"]),
                                                     processor)
        if e["gid"] < 0:
            groups[-e["gid"]] = e["name"]
            continue
        a, n = e["data"], e["count"]
        group = groups.get(e["gid"])
        if e["type"] == 2:
            ivals = np.frombuffer(src, "<i2", n, a)
            if group == "ANALOG" and e["name"] == "OFFSET" and integer_scale:
                ivals = np.full(n, analog_offset)
            out[a : a + 2 * n] = _ints(ivals, processor)
        elif e["type"] == 4:
            vals = np.frombuffer(src, "<f4", n, a)
            if group == "POINT" and e["name"] == "SCALE" and integer_scale:
                vals = np.array([integer_scale], dtype="<f4")
            if group == "ANALOG" and e["name"] == "SCALE" and integer_scale:
                vals = np.full(n, ANALOG_SCALE, dtype="<f4")
            out[a : a + 4 * n] = _floats(vals, processor)
    words = np.frombuffer(src, "<f4", offset=(data_block - 1) * 512)
    stride = 4 * n_points + n_analog
    n_frames = words.size // stride
    frames = words[: n_frames * stride].reshape(n_frames, stride)
    pts = frames[:, : 4 * n_points].reshape(n_frames, n_points, 4).astype(np.float64)
    gap = (pts[..., 3] < 0) | np.isnan(pts[..., :3]).any(axis=-1)
    if integer_scale is None:  # gaps as Vicon writes them: 0, 0, 0 and residual -1
        pts[gap] = (0.0, 0.0, 0.0, -1.0)
        block = np.concatenate([pts.reshape(n_frames, -1), frames[:, 4 * n_points :]], axis=1)
        out += _floats(block.ravel(), processor)
    else:
        ints = np.round(np.nan_to_num(pts) / integer_scale)
        ints[..., 3] = 0
        ints[gap] = (0, 0, 0, -1)
        ana = np.round(frames[:, 4 * n_points :] / ANALOG_SCALE) + abs(analog_offset)
        block = np.concatenate([ints.reshape(n_frames, -1), ana], axis=1)
        out += _ints(block.ravel(), processor)
    out += bytes(-len(out) % 512)
    return bytes(out)


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(7)
    folder = tmp_path_factory.mktemp("c3d_fast")
    pts = _synthetic_points(rng)
    intel = folder / "intel_float.c3d"
    _write_intel(intel, pts)
    return folder, intel, pts


VARIANTS = [(p, s) for p in (84, 85, 86) for s in (None, 0.001)]


@pytest.mark.parametrize(("processor", "iscale"), VARIANTS,
                         ids=[f"{p}-{'int' if s else 'float'}" for p, s in VARIANTS])
def test_synthetic_formats_match_ezc3d_and_the_written_values(synthetic, processor, iscale,  # type: ignore[no-untyped-def]
                                                              monkeypatch):
    folder, intel, pts = synthetic
    path = folder / f"p{processor}_{'int' if iscale else 'float'}.c3d"
    path.write_bytes(transcode(intel.read_bytes(), processor, iscale))
    fast = read_c3d_fast(path, analogs=True)
    # the block-by-block decoding of long trials gives the same trial, blocks of one
    # frame and blocks that do not divide the frames
    import gaitangles.io.c3d_fast as c3d_fast

    monkeypatch.setattr(c3d_fast, "_SMALL", 0)
    for block in (1, 7 * N_POINTS):
        monkeypatch.setattr(c3d_fast, "_BLOCK", block)
        assert_same_trial(fast, read_c3d_fast(path, analogs=True), analogs=True)
    monkeypatch.undo()
    if processor == 86:
        # ezc3d 1.7 refuses MIPS files ("not supported yet"): the reference is the same
        # content as an Intel file, read by ezc3d
        intel_twin = folder / f"p84_{'int' if iscale else 'float'}_twin.c3d"
        intel_twin.write_bytes(transcode(intel.read_bytes(), 84, iscale))
        assert_same_trial(read_c3d(intel_twin), fast.with_changes(source=intel_twin),
                          analogs=True)
        with pytest.raises(RuntimeError, match="MIPS"):
            ezc3d.c3d(str(path))
        path = intel_twin
    else:
        assert_same_trial(read_c3d(path), fast, analogs=True)
    # the analog values written: (word - offset) * SCALE * GEN_SCALE recovers them
    t = np.arange(2 * N_FRAMES) / 240.0
    written = np.stack([np.sin(t), np.cos(3 * t)], 1).round(4)
    assert fast.analogs is not None and fast.analogs.shape == (2 * N_FRAMES, 2)
    assert fast.analog_rate == 240.0 and fast.analog_labels == ("EMG1", "EMG2")
    np.testing.assert_allclose(fast.analogs, written, rtol=0,
                               atol=0.5 * ANALOG_SCALE * 1.0001 if iscale else 1e-6)
    # ezc3d reads the transcoded file as it reads the ezc3d-written original
    ez_new = ezc3d.c3d(str(path))
    ez_old = ezc3d.c3d(str(intel))
    assert ez_new["parameters"]["POINT"]["LABELS2"]["value"] == ez_old["parameters"]["POINT"][
        "LABELS2"]["value"]
    np.testing.assert_array_equal(np.isnan(ez_new["data"]["points"]),
                                  np.isnan(ez_old["data"]["points"]))
    atol = 0.5 * iscale if iscale else 0.0
    np.testing.assert_allclose(ez_new["data"]["points"][:3], ez_old["data"]["points"][:3],
                               atol=atol * 1.0001, rtol=0 if iscale else 1e-7)
    # the values written: metres -> mm for markers, angles unscaled, NaN gaps
    assert fast.storage == ("integer" if iscale else "float")
    assert fast.subject_name == "Sub1" and fast.point_units == "m"
    assert fast.first_frame == 1001 and fast.n_frames == N_FRAMES and fast.rate == 120.0
    assert set(fast.outputs) == {"LHipAngles", "RKneeAngles"}
    assert len(fast.markers) == N_POINTS - 2
    tol = 0.5 * iscale * 1.0001 if iscale else 1e-6  # float32 storage of 3-decimal values
    for i in (0, 5, 7, 150, 256, 299):
        lab = _label(i)
        np.testing.assert_allclose(fast.markers[lab], pts[:, i, :].T * 1000.0,
                                   atol=tol * 1000.0, rtol=0, err_msg=lab)
    np.testing.assert_allclose(fast.outputs["LHipAngles"], pts[:, 3, :].T, atol=tol, rtol=0)
    assert np.isnan(fast.markers["M007"]).all()
    assert np.isnan(fast.markers["M005"][10:20]).all()
    assert not np.isnan(fast.markers["M005"][20:]).any()
    assert [(e.label, e.context, e.frame) for e in fast.events] == [
        ("Foot Strike", "Left", 61), ("Foot Off", "Right", 91)]
    assert dict(fast.subject) == pytest.approx({"LLegLength": 870.0, "Bodymass": 61.5})


def _long_points(n: int) -> np.ndarray:
    pts = np.zeros((3, 2, n))
    pts[0] = np.arange(n) * 1e-3
    pts[1] = 1.0
    pts[2, 1] = -np.arange(n) * 1e-3
    return pts


@pytest.mark.parametrize("fields", ["int16", "float"])
def test_more_than_65535_frames_from_the_trial_fields(tmp_path: Path, fields: str) -> None:
    """Issue 10 item 19, 16 item 9: every reader returns all 70 000 frames or refuses."""
    n = 70_000
    pts = _long_points(n)
    path = tmp_path / "long.c3d"
    _write_intel(path, pts, start=1, fields=fields)  # header: frames 1-65535, TRIAL: 1-70000
    raw = path.read_bytes()
    assert struct.unpack("<HH", raw[6:10]) == (1, 65535)
    t = read_trial(path)  # the default (the commands' reader)
    assert t.n_frames == n and t.first_frame == 1
    fast = read_c3d_fast(path)
    assert fast.n_frames == n and fast.first_frame == 1
    expected = np.arange(n, dtype=np.float32) * np.float32(1e-3) * 1000
    np.testing.assert_allclose(fast.markers["M000"][:, 0], expected, rtol=1e-6)
    np.testing.assert_allclose(fast.markers["M001"][:, 2], -np.arange(n) * 1.0, rtol=1e-6)
    # the ezc3d path refuses the trial instead of returning 65535 of its 70000 frames
    # (issue 10 item 19; test_ezc3d_stops_at_65535_frames)
    with pytest.raises(UnsupportedFormatError, match="holds 70000 frames.*engine='fast'"):
        read_c3d(path)


@pytest.mark.ezc3d_bug
@pytest.mark.parametrize("fields", ["float", "none"])
def test_ezc3d_stops_at_65535_frames(tmp_path: Path, fields: str) -> None:
    """Why the ezc3d path refuses long trials: ezc3d 1.7 returns the 16-bit header's 65535
    frames of 70 000, silently, whether the TRIAL fields give the count or nothing does."""
    path = tmp_path / "long.c3d"
    _write_intel(path, _long_points(70_000), start=1, fields=fields)
    ez = ezc3d.c3d(str(path), extract_forceplat_data=False)
    assert ez["data"]["points"].shape[2] == 65535
    if fields != "none":
        np.testing.assert_array_equal(read_c3d_fast(path).markers["M000"][:65535, 0],
                                      ez["data"]["points"][0, 0, :] * 1000)


def test_long_trial_cli_and_write_back_keep_every_frame(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``info`` says 70 000 frames; the write-back copy holds all 70 000 (with the new
    points, as float32) and every reader of the copy agrees."""
    from gaitangles.cli import main
    from gaitangles.io.c3d_write import write_c3d_with_outputs

    n = 70_000
    path = tmp_path / "long.c3d"
    _write_intel(path, _long_points(n), start=1, fields="float")
    assert main(["info", str(path)]) == 0
    assert "frames:        70000 (capture frames 1-70000" in capsys.readouterr().out
    angles = np.stack([np.arange(n) * 0.01, -np.arange(n) * 0.02, np.full(n, 7.5)], axis=1)
    angles[123] = np.nan
    out = tmp_path / "copy.c3d"
    write_c3d_with_outputs(path, out, {"LKneeAngles": angles}, prefix="ga")
    copy = read_trial(out)
    src = read_trial(path)
    assert copy.n_frames == n and copy.first_frame == 1
    np.testing.assert_array_equal(copy.markers["M000"], src.markers["M000"])
    np.testing.assert_array_equal(copy.outputs["gaLKneeAngles"],
                                  angles.astype(np.float32).astype(np.float64))
    assert read_c3d_fast(out).n_frames == n
    with pytest.raises(UnsupportedFormatError, match="holds 70000 frames"):
        read_c3d(out)


def test_long_data_without_a_declared_count_is_an_error(tmp_path: Path) -> None:
    """ezc3d's writer stores no TRIAL fields: header and POINT:FRAMES stop at 65535 while
    the data holds 70 000 frames. Refused (ezc3d itself returns 65535 frames silently)."""
    path = tmp_path / "long.c3d"
    _write_intel(path, _long_points(70_000), start=1, fields="none")
    for reader in (read_trial, read_c3d, read_c3d_fast):
        with pytest.raises(InvalidFileError, match=r"holds about 700[0-9][0-9];"):
            reader(path)


def test_errors(tmp_path: Path, example_c3d: Path) -> None:
    bad = tmp_path / "notc3d.c3d"
    bad.write_bytes(b"hello" * 200)
    with pytest.raises(InvalidFileError, match="not a C3D"):
        read_c3d_fast(bad)
    raw = example_c3d.read_bytes()
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(raw[: len(raw) - 20_000])
    with pytest.raises(TruncatedFileError, match="truncated"):
        read_c3d_fast(cut)
    with pytest.warns(GaitAnglesWarning, match="truncated C3D: using the"):
        part = read_c3d_fast(cut, allow_truncated=True)
    full = read_c3d(example_c3d)
    assert 0 < part.n_frames < full.n_frames
    np.testing.assert_array_equal(part.markers["LFEO"], full.markers["LFEO"][: part.n_frames])
    proc = bytearray(raw)
    proc[(raw[0] - 1) * 512 + 3] = 99
    odd = tmp_path / "odd.c3d"
    odd.write_bytes(bytes(proc))
    with pytest.raises(InvalidFileError, match="processor type 99"):
        read_c3d_fast(odd)


def _first_parameter(raw: bytes) -> tuple[int, int]:
    """(position of the first parameter record, its name length) of an Intel C3D."""
    start = (raw[0] - 1) * 512
    for e in _walk_parameters(bytearray(raw), start):
        if e["gid"] > 0:
            return e["off_pos"] - len(e["name"]) - 2, len(e["name"])
    raise AssertionError("no parameter")


@pytest.mark.parametrize(("change", "message"), [
    ("type", "data type -22"), ("dims", "declares 9 dimensions"), ("overlap", "overlaps"),
])
def test_damaged_parameter_records_are_refused(tmp_path: Path, example_c3d: Path,
                                               change: str, message: str) -> None:
    """Records the reference reader also refuses; the fast reader must not read on."""
    raw = bytearray(example_c3d.read_bytes())
    pos, nlen = _first_parameter(raw)
    body = pos + 2 + nlen + 2
    if change == "type":
        raw[body] = 256 - 22
    elif change == "dims":
        raw[body + 1] = 9
    else:  # the data runs past the next record: a larger first dimension
        raw[body + 2] = 255
    bad = tmp_path / f"{change}.c3d"
    bad.write_bytes(bytes(raw))
    with pytest.raises(InvalidFileError, match=message):
        read_c3d_fast(bad)
    with pytest.raises(InvalidFileError):
        read_c3d(bad)


def test_analog_layout_contradiction_is_refused(tmp_path: Path, example_c3d: Path) -> None:
    """A renamed ANALOG group: ezc3d lays the frames out without the analogs and returns
    wrong points without a word; the fast reader refuses the file."""
    raw = example_c3d.read_bytes()
    start = (raw[0] - 1) * 512
    at = raw.index(b"ANALOG", start)
    bad = tmp_path / "renamed_analog.c3d"
    bad.write_bytes(raw[:at] + b"ANA3OG" + raw[at + 6 :])
    with pytest.raises(InvalidFileError, match="ANALOG:USED is missing"):
        read_c3d_fast(bad)
    # the ezc3d-based reader refuses it too now (ezc3d alone returned shifted points)
    with pytest.raises(InvalidFileError, match="ANALOG:USED is missing"):
        read_c3d(bad)


def test_single_file_commands_read_through_the_fast_reader(tmp_path: Path) -> None:
    """Issue 10 item 18 / 15 item 3: ``angles`` and ``info`` read a C3D without loading
    ezc3d, and import neither pandas nor what other commands use."""
    import subprocess
    import sys

    src = SHARED_DATA / "pyCGM" / "Test_Files" / "Movement_trial.c3d"
    if not src.exists():
        pytest.skip("../shared/data is absent")
    unwanted = ["ezc3d", "pandas", "pyarrow", "matplotlib", "gaitangles.report",
                "gaitangles.compare", "gaitangles.cycles", "gaitangles.events",
                "gaitangles.batch", "gaitangles.plugin_gait.calibration", "numpy.char"]
    for argv in (["angles", str(src), "-o", str(tmp_path / "a.csv")], ["info", str(src)]):
        # info lists the analog channels and force plates, which come through ezc3d
        skip = ["ezc3d"] if argv[0] == "info" else []
        code = ("import sys; from gaitangles.cli import main; rc = main(sys.argv[1:]); "
                f"print([m for m in {unwanted!r} if m in sys.modules and m not in {skip!r}]); "
                "sys.exit(rc)")
        proc = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True,
                              text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout.strip().splitlines()[-1] == "[]", (argv, proc.stdout[-300:])


def test_a_minimal_ezc3d_written_file_is_read(tmp_path: Path) -> None:
    """ezc3d's writer leaves ANALOG:BITS and FORMAT empty and stores no TRIAL group: the
    layout checks accept what it writes, and both readers agree."""
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ["A", "B"]
    pts = np.ones((4, 2, 10))
    pts[:3] = np.arange(60).reshape(3, 2, 10)
    c["data"]["points"] = pts
    path = tmp_path / "ez.c3d"
    c.write(str(path))
    assert_same_trial(read_c3d(path), read_trial(path))
    np.testing.assert_array_equal(read_trial(path).markers["B"][:, 2], pts[2, 1] * 1.0)


def test_unsigned_integer_analogs_follow_the_standard(tmp_path: Path) -> None:
    """ANALOG:FORMAT UNSIGNED: 16-bit words 0-65535, offset 32768 stored as -32768 (as Vicon
    does). The words written are recovered by the standard's formula; ezc3d 1.7.2 ignores
    FORMAT and reads the words of 32768 and above as negative (65536 words lower)."""
    rng = np.random.default_rng(3)
    intel = tmp_path / "unsigned_src.c3d"
    _write_intel(intel, _synthetic_points(rng), analog_format="UNSIGNED")
    path = tmp_path / "unsigned_int.c3d"
    path.write_bytes(transcode(intel.read_bytes(), 84, 0.001, analog_offset=-32768))
    fast = read_c3d_fast(path, analogs=True)
    t = np.arange(2 * N_FRAMES) / 240.0
    written = np.stack([np.sin(t), np.cos(3 * t)], 1).round(4)
    assert fast.analogs is not None
    np.testing.assert_allclose(fast.analogs, written, rtol=0, atol=0.5 * ANALOG_SCALE * 1.0001)
    ref = read_c3d(path)
    assert ref.analogs is not None
    high = np.round(written / ANALOG_SCALE) + 32768 >= 32768
    assert high.any() and (~high).any()
    np.testing.assert_array_equal(ref.analogs[~high], fast.analogs[~high])
    step = 65536 * np.float64(np.float32(ANALOG_SCALE))  # ANALOG:SCALE is stored as float32
    np.testing.assert_allclose(ref.analogs[high], fast.analogs[high] - step,
                               rtol=0, atol=1e-9)


@pytest.mark.parametrize("kind", [1, 2, 3, 4])
def test_every_plate_type_matches_ezc3d(tmp_path: Path, kind: int) -> None:
    """FORCE_PLATFORM TYPE 1-4 (CORNERS, ORIGIN, CHANNEL, CAL_MATRIX, ZERO) and the plates'
    analog channels: the fast reader and the ezc3d path value for value."""
    from kinetics_builders import write_plate_c3d

    path = tmp_path / f"type{kind}.c3d"
    write_plate_c3d(path, kind)
    fast = read_c3d_fast(path, analogs=True)
    assert_same_trial(read_c3d(path), fast, analogs=True)
    (plate,) = fast.force_plates
    assert plate.type == kind and len(plate.channels) == (8 if kind == 3 else 6)
    assert (plate.cal_matrix is not None) == (kind == 4)
    assert plate.zero == (1, 0)


@pytest.mark.reference
@pytest.mark.parametrize("rel", ["biomechZoo/HC002D/Straight/HC002D06.c3d",
                                 "openma-data/plugingait/PiGKad_Motion_FootFlat.c3d",
                                 "BTKData/others/FunctionalWalk.c3d"])
def test_kinetics_equal_through_both_readers(rel: str) -> None:
    """The kinetics of a trial read by the fast reader are those of the ezc3d path, bit for
    bit (what moved the commands' kinetics onto the fast reader may not change them)."""
    import warnings

    from gaitangles.kinetics import compute_kinetics

    path = shared_file(rel)
    results = []
    for engine in ("ezc3d", "fast"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            results.append(compute_kinetics(read_trial(path, engine=engine, analogs=True)))
    ref, fast = results
    assert list(ref.outputs) == list(fast.outputs) and ref.outputs
    for name in ref.outputs:
        np.testing.assert_array_equal(ref.outputs[name], fast.outputs[name], err_msg=name)


def test_segment_medians_equal_numpy_median(rng: np.random.Generator) -> None:
    """The readers' unit check takes every segment's median in one sort: equal to
    ``np.median`` of each length with gaps (NaN) and zero lengths left out, odd and even
    counts, a segment with no valid frame left out."""
    from gaitangles.io._common import _UNIT_SEGMENTS, _median_lengths

    for n in (1, 2, 7, 8, 337):
        markers = {m: rng.normal(0.0, 200.0, (n, 3)) for _, a, b in _UNIT_SEGMENTS
                   for m in (a, b)}
        markers["LANK"][: n // 3] = np.nan
        markers["RASI"][n // 2 :] = markers["LASI"][n // 2 :]  # zero lengths
        markers["RTIO"][:] = np.nan
        del markers["RANK"]
        expected = {}
        for name, a, b in _UNIT_SEGMENTS:
            if a in markers and b in markers:
                d = np.linalg.norm(markers[a] - markers[b], axis=1)
                d = d[np.isfinite(d) & (d > 0)]
                if d.size:
                    expected[name] = float(np.median(d))
        got = _median_lengths(markers)
        assert list(got) == list(expected)
        for k, v in expected.items():
            assert got[k] == pytest.approx(v, rel=1e-12), (n, k)


def _unit_decision(problem: str | None) -> str | None:
    """What the unit check decided: None (the unit fits) or the unit it suggests."""
    if problem is None:
        return None
    import re

    found = re.search(r"fit '(\w+)'", problem)
    return found.group(1) if found else "none fits"


#: (factor applied to markers in mm, declared unit): the unit right, and off by 10, 100,
#: 1000 either way (what a file declaring the wrong POINT:UNITS gives the reader)
MIS_SCALED = ((1.0, "mm"), (1000.0, "m"), (10.0, "cm"), (0.001, "mm"), (0.1, "mm"),
              (100.0, "dm"))


@pytest.mark.reference
def test_unit_check_on_a_sample_decides_as_on_every_frame(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """The readers' unit check measures a long trial on evenly spaced frames: on every
    real file, samples of 16, 64 and 200 frames (the sample itself, not the every-frame
    fallback) decide what every frame decides, the right unit and every mis-scaling, and
    give segment medians within 3 % of every frame's."""
    import gaitangles.io._common as common

    if not REAL_C3D:
        pytest.skip("../shared/data is absent on this machine")
    monkeypatch.setattr(common, "UNIT_CHECK_MIN_VALID", 1)  # never fall back
    sampled = 0
    for path in REAL_C3D:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            markers = dict(read_c3d_fast(path).markers)
        full = common._median_lengths(markers)
        n = next(iter(markers.values())).shape[0]
        for sample in (16, 64, 200):
            if n <= sample:
                continue
            sampled += 1
            part = common._median_lengths(markers, sample)
            assert list(part) == list(full), (path, sample)
            for k, v in full.items():
                assert part[k] == pytest.approx(v, rel=0.03), (path, sample, k)
            for factor, unit in MIS_SCALED:
                scaled = {k: v * factor for k, v in markers.items()}
                assert _unit_decision(common.segment_length_problem(scaled, unit, sample)) \
                    == _unit_decision(common.segment_length_problem(scaled, unit, None)), (
                        path, sample, factor, unit)
    assert sampled >= 90  # most files are sampled at all three sizes


def test_unit_check_sample_on_long_synthetic_trials(rng: np.random.Generator) -> None:
    """A 200 000-frame trial (segment lengths varying +-20 % over the trial, gaps): the
    4096-frame sample decides as every frame for the right unit and each mis-scaling; a
    marker present in 0.5 % of the frames makes the check measure every frame (the
    sample would hold too few of its lengths), so the answers are identical."""
    from gaitangles.io._common import (
        _UNIT_SEGMENTS,
        UNIT_CHECK_FRAMES,
        _median_lengths,
        segment_length_problem,
    )

    n = 200_000
    t = np.arange(n) / 100.0
    markers: dict[str, np.ndarray] = {}
    for i, (_, a, b) in enumerate(_UNIT_SEGMENTS):
        length = (250.0 + 60 * i) * (1.0 + 0.2 * np.sin(2 * np.pi * t / (7.0 + i)))
        base = rng.normal(0.0, 500.0, (n, 3))
        direction = rng.normal(0.0, 1.0, (n, 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        markers[a], markers[b] = base, base + length[:, None] * direction
    markers["LANK"][rng.random(n) < 0.3] = np.nan
    for factor, unit in MIS_SCALED:
        scaled = {k: v * factor for k, v in markers.items()}
        assert _unit_decision(segment_length_problem(scaled, unit)) == _unit_decision(
            segment_length_problem(scaled, unit, None)), (factor, unit)
    full, part = _median_lengths(markers), _median_lengths(markers, UNIT_CHECK_FRAMES)
    assert part != full  # the sample was measured, not every frame
    for k, v in full.items():
        assert part[k] == pytest.approx(v, rel=0.03), k
    rare = dict(markers)
    rare["RTIO"] = np.where((rng.random(n) < 0.005)[:, None], markers["RTIO"], np.nan)
    assert _median_lengths(rare, UNIT_CHECK_FRAMES) == _median_lengths(rare)


def test_a_long_mis_scaled_c3d_warns(tmp_path: Path) -> None:
    """A 30 000-frame C3D (a real trial's segment markers tiled) declaring metres for
    millimetre numbers: both readers warn and suggest 'mm' (the check measures a sample
    of the frames); the same file declaring mm does not warn."""
    from gaitangles.errors import UnitsWarning
    from gaitangles.io._common import _UNIT_SEGMENTS

    src = read_c3d_fast(shared_file("gaitalytics/test_small.c3d"))
    labels = sorted({m for _, a, b in _UNIT_SEGMENTS for m in (a, b)})
    n = 30_000
    reps = -(-n // src.n_frames)
    data = np.zeros((4, len(labels), n))
    for j, lab in enumerate(labels):
        data[:3, j] = np.tile(src.markers[lab].T, (1, reps))[:, :n]
    gap = np.isnan(data[0])
    data[:3][:, gap] = 0.0
    data[3] = np.where(gap, -1.0, 0.0)
    for unit, warns in (("m", True), ("mm", False)):
        c = ezc3d.c3d()
        c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
        c["parameters"]["POINT"]["LABELS"]["value"] = labels
        c["parameters"]["POINT"]["UNITS"]["value"] = [unit]
        c["data"]["points"] = data
        path = tmp_path / f"long_{unit}.c3d"
        c.write(str(path))
        for engine in ("fast", "ezc3d"):
            with warnings.catch_warnings(record=True) as got:
                warnings.simplefilter("always")
                t = read_trial(path, engine=engine)
            assert t.n_frames == n
            units = [str(w.message) for w in got if issubclass(w.category, UnitsWarning)]
            if warns:
                assert len(units) == 1 and "POINT:UNITS 'm' does not fit" in units[0], units
                assert _unit_decision(units[0]) == "mm"
            else:
                assert units == []


@pytest.mark.reference
def test_lazy_lookup_is_the_record_lookup() -> None:
    """The layout's lazy ``{GROUP: {PARAM: record}}`` (what the checks read) is
    ``parameter_lookup`` over every record, record for record, on every real file."""
    from gaitangles.io.c3d_format import check_c3d_layout, parameter_lookup

    if not REAL_C3D:
        pytest.skip("../shared/data is absent on this machine")
    for path in REAL_C3D:
        layout = check_c3d_layout(path, big_endian=True)
        full = parameter_lookup(layout.records)
        lazy = layout.lookup
        assert list(lazy) == list(full), path
        for g in full:
            assert list(lazy[g]) == list(full[g]), (path, g)
            for name, rec in full[g].items():
                mine = lazy[g][name]
                assert (mine.raw, mine.dtype, mine.dims, mine.data, mine.desc, mine.pos,
                        mine.slack, mine.last) == (rec.raw, rec.dtype, rec.dims, rec.data,
                                                   rec.desc, rec.pos, rec.slack, rec.last)


def test_values_kept_per_process_are_not_shared(example_c3d: Path) -> None:
    """Labels decoded once per process: every trial still gets lists of its own."""
    a = read_c3d_fast(example_c3d)
    b = read_c3d_fast(example_c3d)
    la, lb = a.parameters["POINT"]["LABELS"], b.parameters["POINT"]["LABELS"]
    assert la == lb and la is not lb
    la.append("changed")
    c = read_c3d_fast(example_c3d)
    assert c.parameters["POINT"]["LABELS"] == lb
    assert_same_trial(read_c3d(example_c3d), c)
