"""C3D write-back: ``gaitangles angles IN.c3d -o OUT.c3d``.

Oracles: the input file itself (every original sample, parameter and byte must come back),
re-read by two independent readers (ezc3d, and the pure-Python ``c3d`` package), and the
CSV table of the same run (the new outputs must equal its values as float32).
"""

from __future__ import annotations

import csv
import shutil
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import TESTS_DATA, shared_file

import gaitangles
from gaitangles.cli import main
from gaitangles.errors import OutputExistsError, TruncatedFileError, UnsupportedFormatError
from gaitangles.io.c3d import check_c3d_layout, parameter_lookup
from gaitangles.io.c3d_write import write_c3d_with_outputs

ezc3d = pytest.importorskip("ezc3d")
c3d_pkg = pytest.importorskip("c3d")

#: (file, storage) of the open-licence files the write-back is tested on.
FILES = {
    "test_small": gaitangles.example_path(),  # Nexus 2.10, float, Intel
    "gait-pig": TESTS_DATA / "gait-pig.c3d",  # integer, DEC, subject prefix A22:
    "HC039A17": TESTS_DATA / "HC039A17.c3d",  # 290 points: POINT:LABELS2
    "PiG_Motion3_FF": TESTS_DATA / "PiG_Motion3_FF.c3d",  # Nexus 1.4, outputs with suffix V
}
EDITED = {"USED", "LABELS", "LABELS2", "LABELS3", "DESCRIPTIONS", "DESCRIPTIONS2",
          "DESCRIPTIONS3", "ANGLES", "DATA_START", "ANGLE_UNITS"}


def _run(*argv: str) -> int:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gap warnings of the run itself
        return main(list(argv))


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    head, body = rows[0], rows[1:]
    cols = {}
    for j, name in enumerate(head):
        cols[name] = np.array([float(r[j]) if r[j] else np.nan for r in body])
    return cols


def _labels(ez: object) -> list[str]:
    point = ez["parameters"]["POINT"]  # type: ignore[index]
    labels = list(point["LABELS"]["value"])
    k = 2
    while f"LABELS{k}" in point:
        labels += list(point[f"LABELS{k}"]["value"])
        k += 1
    return [lab.strip() for lab in labels]


@pytest.fixture(scope="module", params=sorted(FILES))
def written(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory):
    """Run the CLI once per file: the C3D copy (prefix ga) and the CSV table."""
    src = FILES[request.param]
    if not src.exists():
        pytest.skip(f"{src} absent")
    tmp = tmp_path_factory.mktemp(request.param)
    out_c3d, out_csv = tmp / "out.c3d", tmp / "out.csv"
    assert _run("angles", str(src), "-o", str(out_c3d), "--prefix", "ga") == 0
    assert _run("angles", str(src), "-o", str(out_csv)) == 0
    return request.param, src, out_c3d, out_csv


def test_original_data_equal_with_ezc3d(written) -> None:
    name, src, out, _ = written
    a, b = ezc3d.c3d(str(src)), ezc3d.c3d(str(out))
    n = a["data"]["points"].shape[1]
    assert b["data"]["points"].shape[1] == n + 6
    np.testing.assert_array_equal(b["data"]["points"][:, :n], a["data"]["points"])
    np.testing.assert_array_equal(
        b["data"]["meta_points"]["residuals"][:, :n], a["data"]["meta_points"]["residuals"]
    )
    np.testing.assert_array_equal(b["data"]["analogs"], a["data"]["analogs"])
    assert b["header"]["points"]["first_frame"] == a["header"]["points"]["first_frame"]
    assert b["header"]["points"]["last_frame"] == a["header"]["points"]["last_frame"]
    assert b["header"]["points"]["frame_rate"] == a["header"]["points"]["frame_rate"]
    assert _labels(b)[:n] == _labels(a)


def test_parameters_unchanged_apart_from_the_additions(written) -> None:
    name, src, out, _ = written
    a, b = ezc3d.c3d(str(src)), ezc3d.c3d(str(out))
    pa, pb = a["parameters"], b["parameters"]
    assert list(pb) == list(pa)  # same groups, same order (ezc3d #162, #296, #366)
    for group in pa:
        added = set(pb[group]) - set(pa[group])
        allowed = {"LABELS2", "DESCRIPTIONS2", "ANGLE_UNITS"} if group == "POINT" else set()
        assert added <= allowed
        assert set(pa[group]) <= set(pb[group])
        for param in pa[group]:
            if param == "__METADATA__" or (group == "POINT" and param in EDITED):
                continue
            va, vb = pa[group][param]["value"], pb[group][param]["value"]
            if isinstance(va, np.ndarray):
                np.testing.assert_array_equal(vb, va, err_msg=f"{group}:{param}")
            else:
                assert vb == va, f"{group}:{param}"
    # the edited ones carry the old content plus the new points
    n_old = len(_labels(a))
    assert int(pb["POINT"]["USED"]["value"][0]) == n_old + 6
    old_angles = [s.strip() for s in pa["POINT"]["ANGLES"]["value"]]
    new_angles = [s.strip() for s in pb["POINT"]["ANGLES"]["value"]]
    assert new_angles[: len(old_angles)] == old_angles
    assert new_angles[len(old_angles):] == _labels(b)[n_old:]
    assert [s.strip() for s in pb["POINT"]["ANGLE_UNITS"]["value"]] == ["deg"]


def test_parameter_records_byte_identical(written) -> None:
    """Records not edited come back byte for byte (lock flags, odd bytes, descriptions)."""
    _, src, out, _ = written
    ra = check_c3d_layout(src).records
    rb = check_c3d_layout(out).records
    la, lb = parameter_lookup(ra), parameter_lookup(rb)
    assert [r.key for r in ra if r.is_group] == [r.key for r in rb if r.is_group]
    for group, params in la.items():
        for key, rec in params.items():
            if group == "POINT" and key in EDITED:
                continue
            assert lb[group][key].raw == rec.raw, f"{group}:{key}"
    # SUBJECTS group and EVENT group unchanged as bytes
    assert src.read_bytes()[512 * 0 + 300 : 512] == out.read_bytes()[300:512]  # header events


def test_new_outputs_equal_the_csv_values(written) -> None:
    name, src, out, out_csv = written
    b = ezc3d.c3d(str(out))
    labels = _labels(b)
    table = _read_csv(out_csv)
    layout = check_c3d_layout(src)
    cols = {"Hip": ("Flexion", "Adduction", "Rotation"), "Knee": ("Flexion", "Adduction",
            "Rotation"), "Ankle": ("Flexion", "Adduction", "Rotation")}
    subject = "A22:" if name == "gait-pig" else ""
    for side in "LR":
        for joint, comps in cols.items():
            i = labels.index(f"{subject}ga{side}{joint}Angles")
            got = b["data"]["points"][:3, i, :].T
            want = np.stack([table[f"{side}{joint}{c}"] for c in comps], axis=1)
            assert np.array_equal(np.isnan(got), np.isnan(want))
            ok = ~np.isnan(want)
            if layout.scale < 0:  # float storage: float32 of the CSV value, within 1 ulp
                # (the CSV's 9 significant digits can round to the neighbouring float32)
                np.testing.assert_array_max_ulp(
                    got[ok].astype(np.float32), want[ok].astype(np.float32), maxulp=1
                )
            else:  # integer storage: quantised at the file's scale
                np.testing.assert_allclose(got[ok], want[ok], atol=layout.scale / 2 + 1e-6)


def test_independent_reader_c3d_package(written) -> None:
    """The pure-Python ``c3d`` package reads the copy and finds the original samples."""
    name, src, out, out_csv = written
    with open(src, "rb") as fa, open(out, "rb") as fb:
        ra, rb = c3d_pkg.Reader(fa), c3d_pkg.Reader(fb)
        assert rb.point_used == ra.point_used + 6
        assert rb.first_frame == ra.first_frame and rb.last_frame == ra.last_frame
        assert rb.analog_used == ra.analog_used
        n = ra.point_used
        frames_a = list(ra.read_frames(copy=True))
        frames_b = list(rb.read_frames(copy=True))
        labels_b = [s.strip() for s in rb.get("POINT:LABELS").string_array]
        if rb.get("POINT:LABELS2") is not None:
            labels_b += [s.strip() for s in rb.get("POINT:LABELS2").string_array]
    assert len(frames_a) == len(frames_b)
    pa = np.stack([f[1] for f in frames_a])
    pb = np.stack([f[1] for f in frames_b])
    np.testing.assert_array_equal(pb[:, :n], pa)
    np.testing.assert_array_equal(np.stack([f[2] for f in frames_b]),
                                  np.stack([f[2] for f in frames_a]))
    table = _read_csv(out_csv)
    subject = "A22:" if name == "gait-pig" else ""
    i = labels_b.index(f"{subject}gaLKneeAngles")
    want = table["LKneeFlexion"]
    ok = ~np.isnan(want)
    assert np.all(pb[~ok, i, 3] == -1)  # NaN written as invalid (residual -1)
    tol = 1e-5 * np.abs(want[ok]).max() if check_c3d_layout(src).scale < 0 else 0.06
    np.testing.assert_allclose(pb[ok, i, 0], want[ok], atol=tol)


def test_gaitangles_reads_the_copy_back(written) -> None:
    name, src, out, _ = written
    t0, t1 = gaitangles.read_trial(src), gaitangles.read_trial(out)
    assert t1.first_frame == t0.first_frame and t1.n_frames == t0.n_frames
    assert t1.events == t0.events
    assert t1.subject_name == t0.subject_name
    assert dict(t1.subject) == dict(t0.subject)
    assert list(t1.markers) == list(t0.markers)
    for k in t0.markers:
        np.testing.assert_array_equal(t1.markers[k], t0.markers[k])
    for k in ("gaLHipAngles", "gaRAnkleAngles"):
        assert t1.output_types[k] == "angle"


def test_vicon_outputs_never_overwritten_by_default(tmp_path: Path) -> None:
    src = FILES["test_small"]
    out = tmp_path / "out.c3d"
    out.write_bytes(b"keep me")
    angles = {"LHipAngles": np.zeros((337, 3))}
    with pytest.raises(OutputExistsError, match="never overwritten.*prefix=.*overwrite=True"):
        write_c3d_with_outputs(src, out, angles)
    assert out.read_bytes() == b"keep me"
    assert _run("angles", str(src), "-o", str(out)) == 1
    assert out.read_bytes() == b"keep me"
    assert [p.name for p in tmp_path.iterdir()] == ["out.c3d"]  # no temp file left


def test_overwrite_outputs_replaces_only_those_samples(tmp_path: Path) -> None:
    src = FILES["test_small"]
    out = tmp_path / "out.c3d"
    values = np.tile(np.array([1.5, -2.25, 3.0]), (337, 1))
    values[10] = np.nan
    labels = write_c3d_with_outputs(src, out, {"LHipAngles": values}, overwrite=True)
    assert labels == ["LHipAngles"]
    a, b = ezc3d.c3d(str(src)), ezc3d.c3d(str(out))
    assert _labels(a) == _labels(b)
    i = _labels(a).index("LHipAngles")
    got = b["data"]["points"][:3, i, :].T
    np.testing.assert_array_equal(got[:10], values[:10])
    assert np.isnan(got[10]).all()
    keep = np.ones(a["data"]["points"].shape[1], bool)
    keep[i] = False
    np.testing.assert_array_equal(b["data"]["points"][:, keep], a["data"]["points"][:, keep])


def test_output_naming_the_input_is_refused(tmp_path: Path) -> None:
    """``-o`` naming the input itself: refused (usage error), the recording kept as it was."""
    src = tmp_path / "trial.c3d"
    shutil.copy(FILES["gait-pig"], src)
    before = src.read_bytes()
    assert _run("angles", str(src), "-o", str(src), "--prefix", "x") == 2
    assert src.read_bytes() == before


def test_odd_label_bytes_kept(tmp_path: Path) -> None:
    """A label holding a non-ASCII byte (ezc3d #262) is copied as it was."""
    raw = bytearray(FILES["PiG_Motion3_FF"].read_bytes())
    layout = check_c3d_layout(FILES["PiG_Motion3_FF"])
    rec = parameter_lookup(layout.records)["POINT"]["LABELS"]
    pstart = (raw[0] - 1) * 512
    pos = pstart + rec.data_pos + 3  # 4th byte of the first label 'LASI' -> 'LAS\xe9'
    raw[pos] = 0xE9
    src = tmp_path / "odd.c3d"
    src.write_bytes(bytes(raw))
    out = tmp_path / "out.c3d"
    n = layout.n_frames
    write_c3d_with_outputs(src, out, {"LHipAngles": np.ones((n, 3))}, prefix="ga")
    rec2 = parameter_lookup(check_c3d_layout(out).records)["POINT"]["LABELS"]
    assert rec2.strings()[0] == b"LAS\xe9"
    assert rec2.strings()[-1] == b"gaLHipAngles"


def test_no_analog_file_keeps_analog_group(tmp_path: Path) -> None:
    """A Vicon file without analogs (ezc3d #38: ANALOG:LABELS absent or empty) is copied
    with its ANALOG group as it was."""
    src = shared_file("BTKData/PiG/PiG_Calibration3_FF.c3d")
    out = tmp_path / "out.c3d"
    assert _run("angles", str(src), "-o", str(out), "--prefix", "ga") == 0
    la = parameter_lookup(check_c3d_layout(src).records)["ANALOG"]
    lb = parameter_lookup(check_c3d_layout(out).records)["ANALOG"]
    assert {k: r.raw for k, r in la.items()} == {k: r.raw for k, r in lb.items()}
    b = ezc3d.c3d(str(out))
    assert b["data"]["analogs"].size == 0


def test_labels2_grows_past_255(tmp_path: Path) -> None:
    """290 points + 6 new = 296: LABELS stays at 255 entries, LABELS2 takes the rest."""
    out = tmp_path / "out.c3d"
    n = check_c3d_layout(FILES["HC039A17"]).n_frames
    write_c3d_with_outputs(FILES["HC039A17"], out,
                           {f"A{i}Angles": np.zeros((n, 3)) for i in range(6)}, prefix="ga")
    point = parameter_lookup(check_c3d_layout(out).records)["POINT"]
    assert point["LABELS"].dims[1] == 255
    assert point["LABELS2"].dims[1] == 290 + 6 - 255
    assert point["DESCRIPTIONS2"].dims[1] == 290 + 6 - 255
    assert point["LABELS2"].strings()[-1] == b"gaA5Angles"


def test_parameter_section_growth_moves_data(tmp_path: Path) -> None:
    """Enough new labels to need another parameter block: the data start moves, header
    and POINT:DATA_START agree, and the data still reads back."""
    src = FILES["PiG_Motion3_FF"]
    n = check_c3d_layout(src).n_frames
    many = {f"Extra{i:03d}LongLabelAngles": np.full((n, 3), float(i)) for i in range(40)}
    out = tmp_path / "out.c3d"
    write_c3d_with_outputs(src, out, many, prefix="ga")
    la, lb = check_c3d_layout(src), check_c3d_layout(out)
    assert lb.data_start_block > la.data_start_block
    point = parameter_lookup(lb.records)["POINT"]
    assert point["DATA_START"].numbers(lb.processor)[0] == lb.data_start_block
    b = ezc3d.c3d(str(out))
    labels = _labels(b)
    i = labels.index("gaExtra039LongLabelAngles")
    np.testing.assert_array_equal(b["data"]["points"][:3, i, :], 39.0)


def test_truncated_input_written_with_complete_frames(tmp_path: Path) -> None:
    src = FILES["PiG_Motion3_FF"]
    layout = check_c3d_layout(src)
    cut = tmp_path / "cut.c3d"
    keep = (layout.data_start_block - 1) * 512 + 100 * layout.frame_bytes + 7
    cut.write_bytes(src.read_bytes()[:keep])
    out = tmp_path / "out.c3d"
    assert _run("angles", str(cut), "-o", str(out), "--prefix", "ga") == 1
    assert not out.exists()
    with pytest.warns(gaitangles.errors.GaitAnglesWarning, match="100 complete frames"):
        trial = gaitangles.read_trial(cut, allow_truncated=True)
    angles = gaitangles.pipeline.compute_angles(trial)
    write_c3d_with_outputs(cut, out, angles, prefix="ga")
    b = ezc3d.c3d(str(out))
    assert b["data"]["points"].shape[2] == 100
    assert b["header"]["points"]["last_frame"] - b["header"]["points"]["first_frame"] == 99
    a = ezc3d.c3d(str(src))
    n = a["data"]["points"].shape[1]
    np.testing.assert_array_equal(b["data"]["points"][:, :n], a["data"]["points"][:, :, :100])
    with pytest.raises(TruncatedFileError):
        gaitangles.read_trial(cut)


def test_c3d_output_needs_c3d_input(tmp_path: Path) -> None:
    out = tmp_path / "out.c3d"
    with pytest.raises(UnsupportedFormatError, match="needs a C3D input"):
        write_c3d_with_outputs(TESTS_DATA / "Movement_trial.csv", out, {"A": np.zeros((1, 3))})
    assert _run("angles", str(TESTS_DATA / "Movement_trial.csv"), "-o", str(out)) == 1
    assert not out.exists()


def test_dec_float_encoding_round_trip() -> None:
    """DEC F-float encoding used for DEC float files inverts the reader's decoding."""
    from gaitangles.io.c3d import C3DLayout, _dec_float
    from gaitangles.io.c3d_write import _encode_points

    layout = C3DLayout(1, 0, 1, 1, -0.1, 3, 85, 100.0)
    vals = np.array([[[1.5, -20.09658432, 1234.5]]])
    enc = _encode_points(vals, layout).tobytes()
    dec = [_dec_float(enc[4 * i : 4 * i + 4]) for i in range(4)]
    np.testing.assert_allclose(dec[:3], vals[0, 0].astype(np.float32), rtol=0)
    assert dec[3] == 0.0
    assert struct.unpack("<f", enc[0:4])[0] != 1.5  # really not IEEE


def _shared_c3ds() -> list[str]:
    from conftest import SHARED_DATA

    return sorted(str(p.relative_to(SHARED_DATA)) for p in SHARED_DATA.rglob("*.c3d"))


@pytest.mark.parametrize("relative", _shared_c3ds() or ["(no ../shared/data)"])
def test_write_back_on_every_real_file(relative: str, tmp_path: Path) -> None:
    """Every real C3D of ../shared/data (Nexus 1.4-2.10, Workstation, VCM, MLS rewrites):
    original points and analogs equal after write-back, new samples as written."""
    src = shared_file(relative)
    n = check_c3d_layout(src).n_frames
    scale = check_c3d_layout(src).scale
    out = tmp_path / "out.c3d"
    write_c3d_with_outputs(src, out, {"LHipAngles": np.full((n, 3), 1.25),
                                      "RKneeAngles": np.full((n, 3), np.nan)}, prefix="ga")
    a, b = ezc3d.c3d(str(src)), ezc3d.c3d(str(out))
    k = a["data"]["points"].shape[1]
    np.testing.assert_array_equal(b["data"]["points"][:, :k], a["data"]["points"])
    np.testing.assert_array_equal(b["data"]["analogs"], a["data"]["analogs"])
    atol = 0.0 if scale < 0 else scale / 2
    np.testing.assert_allclose(b["data"]["points"][:3, k], 1.25, atol=atol, rtol=0)
    assert np.isnan(b["data"]["points"][:3, k + 1]).all()
    assert list(b["parameters"]) == list(a["parameters"])


@pytest.mark.ezc3d_bug
@pytest.mark.skipif(ezc3d.__version__ != "1.7.2", reason="behaviour seen with ezc3d 1.7.2")
def test_why_not_ezc3d_writer(tmp_path: Path) -> None:
    """ezc3d's own writer (read + write, no change) moves SUBJECTS after POINT/ANALOG and
    turns SUBJECTS:NAMES from (32, 1) into (9,) -- the changes Nexus trips on (ezc3d
    #162, #296, #366); the byte-level copy keeps both."""
    src = FILES["test_small"]
    ez_out, ours = tmp_path / "ezc3d.c3d", tmp_path / "ours.c3d"
    ezc3d.c3d(str(src)).write(str(ez_out))
    write_c3d_with_outputs(src, ours, {"LHipAngles": np.zeros((337, 3))}, prefix="ga")
    groups = {p: [r.key for r in check_c3d_layout(p).records if r.is_group]
              for p in (src, ez_out, ours)}
    names = {p: parameter_lookup(check_c3d_layout(p).records)["SUBJECTS"]["NAMES"].dims
             for p in (src, ez_out, ours)}
    assert groups[src][:3] == ["TRIAL", "SUBJECTS", "POINT"]
    assert groups[ez_out][:3] == ["POINT", "ANALOG", "FORCE_PLATFORM"]
    assert groups[ours] == groups[src]
    assert names[src] == (32, 1) and names[ours] == (32, 1) and names[ez_out] == (9,)


def test_nexus_definition_writes_its_ten_outputs(tmp_path: Path) -> None:
    """``--definition nexus``: pelvis and foot progression too, equal to the CSV columns."""
    src = FILES["test_small"]
    out_c3d, out_csv = tmp_path / "n.c3d", tmp_path / "n.csv"
    assert _run("angles", str(src), "--definition", "nexus", "-o", str(out_c3d),
                "--prefix", "ga") == 0
    assert _run("angles", str(src), "--definition", "nexus", "-o", str(out_csv)) == 0
    t = gaitangles.read_trial(out_c3d)
    new = [k for k in t.outputs if k.startswith("ga")]
    assert len(new) == 10 and all(t.output_types[k] == "angle" for k in new)
    table = _read_csv(out_csv)
    want = np.stack([table[c] for c in ("LPelvisTilt", "LPelvisObliquity", "LPelvisRotation")],
                    axis=1)
    got = t.outputs["gaLPelvisAngles"]
    ok = ~np.isnan(want)
    np.testing.assert_array_max_ulp(got[ok].astype(np.float32), want[ok].astype(np.float32),
                                    maxulp=1)
