"""Defects a review of the merged main found across features (each failed before its fix)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from conftest import shared_file

from gaitangles.cli import main


def test_plates_that_the_file_does_not_have_are_refused(tmp_path: Path, capsys) -> None:
    src = shared_file("BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d")
    # the command line's error (exit 2), named by its flag
    assert main(["kinetics", str(src), "--plates", "9=L", "-o", str(tmp_path / "k.csv")]) == 2
    err = capsys.readouterr().err
    assert "--plates 9=L names plate 9, but the file has 2 force plate(s)" in err, err
    # a plate given twice: a usage error
    assert main(["kinetics", str(src), "--plates", "1=L,1=R", "-o", str(tmp_path / "k.csv")]) == 2
    assert "plate 1 is given twice" in capsys.readouterr().err
    assert not (tmp_path / "k.csv").exists()


def test_batch_names_the_subject_and_says_why_a_trial_has_no_kinetics(
    tmp_path: Path, capsys
) -> None:
    import pyarrow.parquet as pq

    static = shared_file("BTKData/PiG/PiG_Calibration3_FF.c3d")  # no force plates
    code = main(["batch", str(static), "-o", str(tmp_path / "ds"), "--kinetics",
                 "--no-progress", "--workers", "1"])
    err = capsys.readouterr().err
    assert code == 0
    assert "PiG_Calibration3_FF.c3d: no kinetics rows" in err and "no force plates" in err
    trials = pq.read_table(tmp_path / "ds" / "trials").to_pylist()
    assert trials[0]["subject"] == "flatFoot"  # SUBJECTS:NAMES, as the report shows it


def test_batch_finds_trc_files_in_folders(tmp_path: Path, capsys, example_c3d: Path) -> None:
    src = tmp_path / "in"
    src.mkdir()
    assert main(["markers", str(example_c3d), "-o", str(src / "t.trc")]) == 0
    shutil.copy(example_c3d, src / "w.c3d")
    code = main(["batch", str(src), "-o", str(tmp_path / "ds"), "--no-progress",
                 "--workers", "1"])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "2 trials written" in err


def test_a_long_ezc3d_file_ending_on_a_block_boundary_is_read(tmp_path: Path) -> None:
    """32 float markers: every frame is 512 bytes, so the data ends on a block boundary and
    ezc3d's writer adds a whole padding block; that is no undeclared frame (was refused)."""
    import ezc3d
    import numpy as np

    from gaitangles.io import read_trial

    n, m = 70_000, 32
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = [f"M{i:02d}" for i in range(m)]
    pts = np.ones((4, m, n))
    pts[0] = np.arange(n)[None, :] * 1e-2
    c["data"]["points"] = pts
    c.add_parameter("TRIAL", "ACTUAL_START_FIELD", [1, 0])
    c.add_parameter("TRIAL", "ACTUAL_END_FIELD", [n % 65536, n // 65536])
    path = tmp_path / "long32.c3d"
    c.write(str(path))
    trial = read_trial(path)
    assert trial.n_frames == n
    np.testing.assert_allclose(trial.markers["M05"][-1, 0], (n - 1) * 1e-2, rtol=1e-6)


def test_batch_refuses_a_repeated_seed_label_in_a_chunk(tmp_path: Path, capsys) -> None:
    """The chunk's joint seed computation skipped the duplicate-label refusal: LFHD
    relabelled LKNE gave the left hip and knee 54-87 deg off, exit 0."""
    import csv

    src = shared_file("biomechZoo/HC039A/Straight/HC039A17.c3d")
    data = bytearray(src.read_bytes())
    at = data.find(b"LFHD")
    assert at > 0
    data[at:at + 4] = b"LKNE"
    folder = tmp_path / "in"
    folder.mkdir()
    (folder / "dup.c3d").write_bytes(bytes(data))
    shutil.copy(shared_file("gaitalytics/test_small.c3d"), folder / "ok.c3d")
    code = main(["batch", str(folder), "-o", str(tmp_path / "ds"), "--no-progress",
                 "--workers", "1"])
    assert code == 1
    with open(tmp_path / "ds" / "errors.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [Path(r["path"]).name for r in rows] == ["dup.c3d"]
    assert "LKNE" in rows[0]["message"]


@pytest.mark.parametrize("command", ["gait-params", "scores"])
def test_gait_params_and_scores_never_write_over_their_inputs(
    command: str, tmp_path: Path, capsys
) -> None:
    small = shared_file("gaitalytics/test_small.c3d")
    ev = tmp_path / "ev.csv"
    assert main(["events", str(small), "-o", str(ev)]) == 0
    before = ev.read_bytes()
    argv = [command, str(small), "--events", str(ev), "-o", str(ev)]
    if command == "scores":
        norm = tmp_path / "norm.csv"
        assert main(["normative", str(small), "-o", str(norm)]) == 0
        argv += ["--normative", str(norm)]
        n_before = norm.read_bytes()
        assert main([command, str(small), "--normative", str(norm), "-o", str(norm)]) == 2
        assert norm.read_bytes() == n_before
    assert main(argv) == 2
    assert ev.read_bytes() == before
    assert "is the --events input" in capsys.readouterr().err
