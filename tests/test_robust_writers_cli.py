"""Robustness of the commands that write files others open (markers, fill).

Each input is built in ``tmp_path`` from a real Nexus file of ../shared/data; the outputs
are read back with ezc3d and with gaitangles and compared with the input.
"""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
from conftest import shared_file

import gaitangles as ga
from gaitangles.io.c3d import check_c3d_layout

SMALL = "gaitalytics/test_small.c3d"  # Nexus 2.10, float storage, 42 analog channels


def _cli(*args: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gaitangles", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def _with_gap(src: Path, dst: Path, label: str, frames: range) -> Path:
    """Copy a float C3D with ``label`` invalid (residual -1, X=Y=Z=0) over ``frames``.

    ``frames`` are 0-based indices into the data section; every other byte is kept.
    """
    import ezc3d

    lay = check_c3d_layout(src)
    assert lay.scale < 0, "a float-storage C3D is needed"
    c = ezc3d.c3d(str(src))
    labels = [s.strip().split(":")[-1] for s in c["parameters"]["POINT"]["LABELS"]["value"]]
    k = labels.index(label)
    data = bytearray(src.read_bytes())
    start = (lay.data_start_block - 1) * 512
    for f in frames:
        o = start + f * lay.frame_bytes + k * 16
        data[o : o + 16] = np.array([0, 0, 0, -1], "<f4").tobytes()
    dst.write_bytes(bytes(data))
    return dst


def _read(path: Path) -> ga.Trial:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ga.read_trial(path)


def test_markers_c3d_copy_holds_the_filled_markers_it_computed_from(tmp_path: Path) -> None:
    """`markers --fill-gaps -o OUT.c3d` writes the filled markers into the copy.

    Before: the copy kept the input's gap in LKNE (10 frames missing) while the .csv of
    the same run and the computed knee centre had values there, computed from samples
    that were not in the file.
    """
    import ezc3d

    src = _with_gap(shared_file(SMALL), tmp_path / "gap.c3d", "LKNE", range(100, 110))
    r = _cli("markers", src, "-o", tmp_path / "v.c3d", "--fill-gaps", 20, "--prefix", "ga")
    assert r.returncode == 0, r.stderr
    r = _cli("markers", src, "-o", tmp_path / "v.csv", "--fill-gaps", 20)
    assert r.returncode == 0, r.stderr
    r = _cli("fill", src, "-o", tmp_path / "f.c3d", "--max-gap", 20)
    assert r.returncode == 0, r.stderr
    raw, copy = _read(src), _read(tmp_path / "v.c3d")
    table, filled = _read(tmp_path / "v.csv"), _read(tmp_path / "f.c3d")
    assert np.isnan(raw.markers["LKNE"][100:110]).all()
    # the copy's LKNE is the fill's, bit for bit (same encoder, same storage)
    np.testing.assert_array_equal(copy.markers["LKNE"], filled.markers["LKNE"])
    assert np.isfinite(copy.markers["LKNE"]).all()
    # and the CSV's (float64 to 9 digits) within 1 float32 ulp of the copy's storage
    np.testing.assert_allclose(copy.markers["LKNE"], table.markers["LKNE"], rtol=1.2e-7)
    # every other marker of the input is unchanged
    for k, v in raw.markers.items():
        if k != "LKNE":
            np.testing.assert_array_equal(copy.markers[k], v, err_msg=k)
    a, b = ezc3d.c3d(str(src)), ezc3d.c3d(str(tmp_path / "v.c3d"))
    np.testing.assert_array_equal(a["data"]["analogs"], b["data"]["analogs"])
    labels = [s.split(":")[-1] for s in a["parameters"]["POINT"]["LABELS"]["value"]]
    k = labels.index("LKNE")
    res_a = a["data"]["meta_points"]["residuals"][0, k]
    res_b = b["data"]["meta_points"]["residuals"][0, k]
    assert (res_b[100:110] == 0).all()  # filled: residual 0, as Nexus marks a fill
    keep = np.r_[0:100, 110:res_a.size]
    np.testing.assert_array_equal(res_b[keep], res_a[keep])  # measured: as stored


def test_markers_c3d_copy_without_fill_keeps_the_gap(tmp_path: Path) -> None:
    """Without --fill-gaps / --filter the copy's markers are the input's, gaps included."""
    src = _with_gap(shared_file(SMALL), tmp_path / "gap.c3d", "LKNE", range(100, 110))
    r = _cli("markers", src, "-o", tmp_path / "v.c3d", "--prefix", "ga")
    assert r.returncode == 0, r.stderr
    raw, copy = _read(src), _read(tmp_path / "v.c3d")
    for k, v in raw.markers.items():
        np.testing.assert_array_equal(copy.markers[k], v, err_msg=k)


def test_markers_c3d_copy_holds_the_filtered_markers(tmp_path: Path) -> None:
    """`markers --filter -o OUT.c3d`: the copy holds the filtered markers, as the .csv."""
    src = shared_file(SMALL)
    out_c3d, out_csv = tmp_path / "v.c3d", tmp_path / "v.csv"
    r = _cli("markers", src, "-o", out_c3d, "--filter", "butterworth:6", "--prefix", "ga")
    assert r.returncode == 0, r.stderr
    r = _cli("markers", src, "-o", out_csv, "--filter", "butterworth:6")
    assert r.returncode == 0, r.stderr
    raw, copy, table = _read(src), _read(out_c3d), _read(out_csv)
    assert not np.allclose(copy.markers["LASI"], raw.markers["LASI"], equal_nan=True)
    # float32 storage against the CSV's 9 significant digits: within 1 float32 ulp
    np.testing.assert_allclose(copy.markers["LASI"], table.markers["LASI"], rtol=1.2e-7)


def test_markers_c3d_copy_of_an_integer_dec_file_holds_the_filled_markers(
    tmp_path: Path,
) -> None:
    """Same on c3d.org's gait-raw.c3d (integer storage, DEC processor, 1 fillable gap)."""
    src = shared_file("c3d.org/sample03/gait-raw.c3d")
    subject = ["--subject", "LeftLegLength=800", "--subject", "RightLegLength=800",
               "--subject", "LeftKneeWidth=100", "--subject", "RightKneeWidth=100",
               "--subject", "LeftAnkleWidth=70", "--subject", "RightAnkleWidth=70",
               "--subject", "InterAsisDistance=250", "--subject", "MarkerDiameter=14"]
    r = _cli("markers", src, "-o", tmp_path / "v.c3d", "--fill-gaps", 60, "--prefix", "ga",
             *subject)
    assert r.returncode == 0, r.stderr
    r = _cli("fill", src, "-o", tmp_path / "f.c3d", "--max-gap", 60)
    assert r.returncode == 0, r.stderr
    raw, copy, filled = _read(src), _read(tmp_path / "v.c3d"), _read(tmp_path / "f.c3d")
    changed = [k for k in raw.markers
               if not np.array_equal(filled.markers[k], raw.markers[k], equal_nan=True)]
    assert changed == ["LTOE"]
    assert np.isnan(copy.markers["LTOE"]).sum() < np.isnan(raw.markers["LTOE"]).sum()
    for k, v in raw.markers.items():
        expected = filled.markers[k] if k in changed else v
        np.testing.assert_array_equal(copy.markers[k], expected, err_msg=k)


def test_fill_names_a_marker_missing_in_every_frame(tmp_path: Path) -> None:
    """A marker with no sample at all is no gap, but the report says it stays missing.

    Before: "0 of 0 gaps filled" and nothing else; the copy is still the input's bytes.
    """
    src = _with_gap(shared_file(SMALL), tmp_path / "absent.c3d", "LTOE", range(337))
    out = tmp_path / "f.c3d"
    r = _cli("fill", src, "-o", out)
    assert r.returncode == 0, r.stderr
    assert f"{src}: not filled LTOE: no sample in any frame" in r.stderr
    assert out.read_bytes() == src.read_bytes()
    r = _cli("fill", shared_file(SMALL), "-o", tmp_path / "g.c3d")
    assert r.returncode == 0 and "no sample in any frame" not in r.stderr
