"""Nexus CSV reader: 2.x Model Outputs, 1.x Trajectories, other layouts refused.

Oracle: the C3D of the same trial (pyCGM ships both), read by the C3D reader.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import TESTS_DATA, data_file, shared_file

from gaitangles.errors import GaitAnglesWarning, InvalidFileError, UnsupportedFormatError
from gaitangles.io import read_trial
from gaitangles.io.nexus_csv import bone_points_from_pose, read_nexus_csv

MOVEMENT_CSV = TESTS_DATA / "Movement_trial.csv"

#: CSV precision: 6 significant digits. A bone origin of ~1000 mm is rounded to 5e-3 mm,
#: and a rotation vector to ~5e-4 deg, which moves a point 150 mm away by 1.3e-3 mm.
BONE_ATOL_MM = 0.01
#: Angles of up to ~100 deg with 6 significant digits: 5e-4 deg.
ANGLE_ATOL_DEG = 1e-3


@pytest.fixture(scope="module")
def movement() -> tuple:
    csv_trial = read_nexus_csv(MOVEMENT_CSV)
    c3d_trial = read_trial(data_file("pyCGM/Test_Files/Movement_trial.c3d"))
    return csv_trial, c3d_trial


def test_model_outputs_header(movement: tuple) -> None:
    t, c = movement
    assert t.rate == 120.0 and t.first_frame == 695 == c.first_frame
    assert t.n_frames == 323 == c.n_frames
    assert t.subject_name == "Test"
    assert t.fmt == "csv"


def test_bones_match_the_c3d_points(movement: tuple) -> None:
    """RX..SZ bones -> O, A, L, P points equal the C3D's virtual markers (CSV precision)."""
    t, c = movement
    bones = sorted({k[:-1] for k in t.markers if k.endswith("O") and k[:-1] + "P" in t.markers})
    assert {"PEL", "LFE", "RFE", "LTI", "RTI", "LFO", "RFO"} <= set(bones)
    for bone in bones:
        for suffix in "OALP":
            got, want = t.markers[bone + suffix], c.markers[bone + suffix]
            assert np.array_equal(np.isnan(got[:, 0]), np.isnan(want[:, 0])), bone + suffix
            np.testing.assert_allclose(got, want, atol=BONE_ATOL_MM, rtol=0,
                                       err_msg=bone + suffix)


def test_angles_match_the_c3d(movement: tuple) -> None:
    t, c = movement
    names = [k for k, kind in t.output_types.items() if kind == "angle" and k in c.outputs]
    assert {"LHipAngles", "RKneeAngles", "LAnkleAngles", "RFootProgressAngles"} <= set(names)
    for k in names:
        np.testing.assert_allclose(t.outputs[k], c.outputs[k], atol=ANGLE_ATOL_DEG, rtol=0,
                                   err_msg=k)


def test_kinetics_blank_cells_are_nan(movement: tuple) -> None:
    t, _ = movement
    assert t.output_types["LAnkleMoment"] == "moment"
    assert np.isnan(t.outputs["LAnkleMoment"]).any()


def test_bone_points_from_pose_known_rotation() -> None:
    """A 90 deg turn about z: x -> y, y -> -x; points at origin + scale * axis."""
    pose = np.array([[0.0, 0.0, 90.0, 10.0, 20.0, 30.0, 100.0, 100.0, 100.0]])
    pts = bone_points_from_pose(pose)
    np.testing.assert_allclose(pts["O"], [[10, 20, 30]])
    np.testing.assert_allclose(pts["A"], [[10, 120, 30]], atol=1e-12)
    np.testing.assert_allclose(pts["L"], [[-90, 20, 30]], atol=1e-12)
    np.testing.assert_allclose(pts["P"], [[10, 20, 130]], atol=1e-12)


def test_nexus1_trajectories_match_the_c3d() -> None:
    """pyCGM ROM/Sample_Static.csv (Nexus 1.x): markers, VM and angles as trajectories."""
    path = shared_file("pyCGM/ROM/Sample_Static.csv")
    t = read_trial(path)
    c = read_trial(shared_file("pyCGM/ROM/Sample_Static.c3d"))
    assert t.rate == 100.0 and t.first_frame == 1 and t.n_frames == 275
    assert set(t.markers) == set(c.markers) and set(t.outputs) == set(c.outputs)
    for k in c.markers:  # the 1.x export keeps every digit of the float32 value
        np.testing.assert_allclose(t.markers[k], c.markers[k], atol=1e-6, rtol=0, err_msg=k)
    for k in c.outputs:
        np.testing.assert_allclose(t.outputs[k], c.outputs[k], atol=1e-6, rtol=0, err_msg=k)


HEAD = "Trajectories\n100\n,,S:LKNE,,\nFrame,Sub Frame,X,Y,Z\n,,mm,mm,mm\n"


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "x.csv"
    p.write_text(text)
    return p


def test_other_layout_is_a_clear_error(tmp_path: Path) -> None:
    p = _write(tmp_path, "time,LKNE_x,LKNE_y,LKNE_z\n0,1,2,3\n0.01,1,2,3\n")
    with pytest.raises(UnsupportedFormatError, match="not a Nexus CSV export.*File > Export"):
        read_trial(p)


def test_section_without_frame_row(tmp_path: Path) -> None:
    p = _write(tmp_path, "Trajectories\n100\n,,Sub:LKNE,,\nTime,X,Y,Z\n1,2,3,4\n")
    with pytest.raises(UnsupportedFormatError, match="no 'Frame' or 'Field #' header row"):
        read_trial(p)


def test_no_data_rows(tmp_path: Path) -> None:
    p = _write(tmp_path, "Trajectories\n100\n,,S:LKNE,,\nFrame,Sub Frame,X,Y,Z\n,,mm,mm,mm\n")
    with pytest.raises(InvalidFileError, match="holds no data rows"):
        read_trial(p)


@pytest.mark.parametrize(
    ("frames", "match"),
    [(("1", "2", "999999"), "jumps from 1 to 999999"), (("1", "2.5", "3"), "holds 2.5")],
)
def test_absurd_frame_numbers(tmp_path: Path, frames: tuple[str, ...], match: str) -> None:
    rows = "".join(f"{f},0,1,2,3\n" for f in frames)
    p = _write(tmp_path, HEAD + rows)
    with pytest.raises(InvalidFileError, match=match):
        read_trial(p)


def test_bad_rate(tmp_path: Path) -> None:
    p = _write(tmp_path, HEAD.replace("\n100\n", "\n0\n") + "1,0,1,2,3\n")
    with pytest.raises(InvalidFileError, match="frame rate of 0 Hz"):
        read_trial(p)


def test_garbage_cells_are_missing_samples(tmp_path: Path) -> None:
    """Empty, non-numeric, nan and inf cells are NaN; the rest is kept; metres -> mm."""
    text = (
        "Trajectories\n100\n,,S:LKNE,,\nFrame,Sub Frame,X,Y,Z\n,,m,m,m\n"
        "1,0,1,2,3\n2,0,,x,nan\n3,0,inf,1,1\n4,0,0.5,0.5,0.5\n"
    )
    t = read_trial(_write(tmp_path, text))
    got = t.markers["LKNE"]
    assert t.subject_name == "S"
    np.testing.assert_array_equal(got[0], [1000, 2000, 3000])
    assert np.isnan(got[1]).all()
    assert np.isnan(got[2, 0]) and np.isfinite(got[2, 1:]).all()
    np.testing.assert_array_equal(got[3], [500, 500, 500])


def test_cut_mid_line_warns_and_drops_the_partial_row(tmp_path: Path) -> None:
    full = MOVEMENT_CSV.read_bytes()
    cut = tmp_path / "cut.csv"
    cut.write_bytes(full[: len(full) // 2])
    with pytest.warns(GaitAnglesWarning, match="ends in the middle of a line"):
        t = read_nexus_csv(cut)
    ref = read_nexus_csv(MOVEMENT_CSV)
    assert 0 < t.n_frames < ref.n_frames
    for k, v in t.outputs.items():  # every kept row is a complete row of the original
        np.testing.assert_array_equal(v, ref.outputs[k][: t.n_frames], err_msg=k)


def test_fast_block_parser_equals_cell_by_cell():
    """numpy's C parser (empty cells -> NaN) gives what the cell-by-cell parser gives."""
    from pathlib import Path as _P

    from gaitangles.io.nexus_csv import _parse_block, _parse_lines

    lines = ["1,0,1.5,,3", "2,0,,,inf", "3,0,4,5,6", "4,0,,7,"]
    rows = [line.split(",") for line in lines]
    np.testing.assert_array_equal(_parse_lines(lines, 5, _P("x.csv")), _parse_block(rows, 5))
    ragged = ["1,0,1.5", "2,0,abc,4,5"]  # falls back to the cell-by-cell parser
    np.testing.assert_array_equal(_parse_lines(ragged, 5, _P("x.csv")),
                                  _parse_block([r.split(",") for r in ragged], 5))
