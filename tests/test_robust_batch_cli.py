"""Robustness of ``batch`` (and the commands around it) on archives as labs keep them:
failing trials among good ones, resumes with other options, links, empty parts.

Each test here failed on main 11a7c2c, but the last (a regression test of a
disagreement seen only on a 289-file archive with --workers 2)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import data_file, shared_file


def _cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gaitangles", *args], capture_output=True,
                          text=True, timeout=timeout)


def _rows(folder: Path) -> dict[str, int]:
    import pyarrow.parquet as pq

    counts: dict[str, int] = {}
    for part in sorted(folder.glob("part-*.parquet")):
        for name in pq.read_table(part, columns=["trial"])["trial"].to_pylist():
            counts[name] = counts.get(name, 0) + 1
    return counts


def test_a_failed_trial_leaves_no_gait_params_and_a_resume_duplicates_none(
        tmp_path: Path) -> None:
    """gait-pig.c3d has gait parameters but no body mass: with --kinetics it fails. Its
    gait parameters were written anyway (a failed trial in the table), and again on every
    run that retried it beside a new trial: 24 rows, then 48."""
    src = tmp_path / "arch"
    src.mkdir()
    shutil.copy(data_file("c3d.org/sample03/gait-pig.c3d"), src / "gait-pig.c3d")
    shutil.copy(data_file("BTKData/PiG/PiG_Motion3_FF.c3d"), src / "motion3.c3d")
    out = tmp_path / "ds"
    args = ("batch", str(src), "-o", str(out), "--workers", "1", "--no-progress",
            "--gait-params", "--kinetics")
    p = _cli(*args)
    assert p.returncode == 1, p.stderr
    assert "gait-pig.c3d,MissingParameterError" in (out / "errors.csv").read_text()
    first = _rows(out / "gait_params")
    assert "gait-pig.c3d" not in first and first["motion3.c3d"] > 0
    # a new trial: the failed one is retried in the same chunk, fails again
    shutil.copy(data_file("biomechZoo/HC039A/Straight/HC039A17.c3d"), src / "walk.c3d")
    p = _cli(*args)
    assert p.returncode == 1, p.stderr
    assert "1 trials written" in p.stderr and "1 already done" in p.stderr
    again = _rows(out / "gait_params")
    assert "gait-pig.c3d" not in again
    assert again["motion3.c3d"] == first["motion3.c3d"] and again["walk.c3d"] > 0
    # the oracle: a fresh dataset of the same archive holds the same rows
    fresh = tmp_path / "fresh"
    assert _cli("batch", str(src), "-o", str(fresh), "--workers", "1", "--no-progress",
                "--gait-params", "--kinetics").returncode == 1
    assert _rows(fresh / "gait_params") == again
    assert _rows(fresh / "frames") == _rows(out / "frames")


def test_a_resume_without_kinetics_is_refused(tmp_path: Path) -> None:
    """A dataset made with --kinetics, resumed without: the new trials had no kinetics
    rows (left out of kinetics/ silently), and the next --kinetics run was refused."""
    src = tmp_path / "arch"
    src.mkdir()
    shutil.copy(data_file("BTKData/PiG/PiG_Motion3_FF.c3d"), src / "a.c3d")
    out = tmp_path / "ds"
    base = ("batch", str(src), "-o", str(out), "--workers", "1", "--no-progress")
    assert _cli(*base, "--kinetics").returncode == 0
    shutil.copy(data_file("biomechZoo/HC039A/Straight/HC039A17.c3d"), src / "b.c3d")
    p = _cli(*base)
    assert p.returncode == 1
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "holds trials processed with --kinetics" in lines[0]
    assert "resume with --kinetics" in lines[0] and "Traceback" not in p.stderr
    assert _rows(out / "frames") == _rows(out / "kinetics") == {"a.c3d": 293}
    p = _cli(*base, "--kinetics")  # the same options: it resumes
    assert p.returncode == 0, p.stderr
    assert set(_rows(out / "kinetics")) == set(_rows(out / "frames")) == {"a.c3d", "b.c3d"}


@pytest.mark.parametrize("first, second, words", [
    ((), ("--fill-gaps", "5"), "asks for --fill-gaps 5"),
    (("--filter", "butterworth:6"), (), "computed with --filter butterworth:6"),
    (("--kinetics", "--body-mass", "70"), ("--kinetics",), "--body-mass 70"),
])
def test_a_resume_with_other_preprocessing_is_refused(
        tmp_path: Path, first: tuple[str, ...], second: tuple[str, ...], words: str) -> None:
    """Gap filling, filtering and the kinetics' body mass change the numbers, but the
    parts did not record them: a resume with other ones mixed two kinds of trial."""
    import pandas as pd

    src = tmp_path / "arch"
    src.mkdir()
    shutil.copy(data_file("BTKData/PiG/PiG_Motion3_FF.c3d"), src / "a.c3d")
    out = tmp_path / "ds"
    base = ("batch", str(src), "-o", str(out), "--workers", "1", "--no-progress")
    p = _cli(*base, *first)
    assert p.returncode == 0, p.stderr
    before = pd.read_parquet(out / "frames")
    shutil.copy(data_file("biomechZoo/HC039A/Straight/HC039A17.c3d"), src / "b.c3d")
    p = _cli(*base, *second)
    assert p.returncode == 1
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], p.stderr
    assert "resume with the options of the first run" in lines[0]
    pd.testing.assert_frame_equal(pd.read_parquet(out / "frames"), before)  # nothing added
    p = _cli(*base, *first)  # the first run's options: it resumes
    assert p.returncode == 0, p.stderr
    assert "1 trials written" in p.stderr and "1 already done" in p.stderr


def test_options_recorded_for_the_library_too(tmp_path: Path) -> None:
    from gaitangles.batch import DatasetMismatchError, run_batch

    walk = data_file("BTKData/PiG/PiG_Motion3_FF.c3d")
    out = tmp_path / "ds"
    run_batch([walk], out, workers=1, fill_gaps=10)
    with pytest.raises(DatasetMismatchError, match=r"fill_gaps=10.*asks for no gap filling"):
        run_batch([walk], out, workers=1)
    with pytest.raises(DatasetMismatchError, match=r"fill_gaps=10.*fill_gaps=3"):
        run_batch([walk], out, workers=1, fill_gaps=3)
    assert run_batch([walk], out, workers=1, fill_gaps=10).skipped == 1


def test_a_part_without_rows_has_the_table_schema(tmp_path: Path) -> None:
    """A chunk none of whose trials has kinetics (a Nexus CSV: no force plates) wrote a
    kinetics part whose ``frame`` column was float64 (every other part: int64), and
    strings as float64: the parts of one table did not share a schema."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from gaitangles.batch import run_batch

    csv = shared_file("pyCGM/ROM/Sample_Static.csv")
    walk = data_file("BTKData/PiG/PiG_Motion3_FF.c3d")
    src = tmp_path / "arch"
    src.mkdir()
    shutil.copy(csv, src / "a_static.csv")
    shutil.copy(walk, src / "b_walk.c3d")
    out = tmp_path / "ds"
    result = run_batch([src], out, workers=1, kinetics=True, chunk_trials=1)
    assert {o.status for o in result.outcomes} == {"ok"}
    parts = sorted((out / "kinetics").glob("part-*.parquet"))
    assert len(parts) == 2
    counts = sorted(pq.read_metadata(p).num_rows for p in parts)
    assert counts[0] == 0 and counts[1] > 0
    schemas = [pq.read_schema(p).remove_metadata() for p in parts]
    assert schemas[0].equals(schemas[1]), (schemas[0], schemas[1])
    assert schemas[0].field("frame").type == pa.int64()
    pa.concat_tables([pq.read_table(p).replace_schema_metadata(None) for p in parts])
    # the same rule for every table's empty columns
    from gaitangles.batch import _to_arrow, cycle_columns

    empty = _to_arrow([], cycle_columns("seed"), "seed", ["x"], True)
    types = {f.name: f.type for f in empty.schema}
    assert types["side"] == pa.string() and types["cycle"] == pa.int64()
    assert types["gaps"] == pa.bool_() and types["percent"] == pa.int64()


def test_macos_metadata_files_are_left_out(tmp_path: Path) -> None:
    """An archive copied from a Mac to a USB disk or a share: a '._NAME.c3d' AppleDouble
    file beside every trial. Each failed as 'not a C3D file': errors.csv twice the
    archive's length of noise, exit code 1."""
    src = tmp_path / "arch"
    src.mkdir()
    shutil.copy(data_file("BTKData/PiG/PiG_Motion3_FF.c3d"), src / "walk.c3d")
    # the AppleDouble header: magic, version 2, filler 'Mac OS X', entries
    (src / "._walk.c3d").write_bytes(b"\x00\x05\x16\x07\x00\x02\x00\x00Mac OS X        "
                                     + bytes(4000))
    (src / "._notes.c3d").write_bytes(b"not apple double")  # named so, but not one
    out = tmp_path / "ds"
    p = _cli("batch", str(src), "-o", str(out), "--workers", "1", "--no-progress")
    assert p.returncode == 1
    assert (f"1 macOS metadata file(s) left out (AppleDouble '._NAME' files that a copy "
            f"from a Mac leaves beside each file; first: {src / '._walk.c3d'})") in p.stderr
    rows = (out / "errors.csv").read_text().splitlines()
    assert len(rows) == 2 and rows[1].startswith(f"{src / '._notes.c3d'},InvalidFileError")
    assert _rows(out / "frames") == {"walk.c3d": 293}


def test_a_symbolic_link_inside_a_folder_is_one_trial(tmp_path: Path) -> None:
    """A symbolic link to a trial inside the archive made the batch write the same
    recording twice under two names (given as two files, the link was already one)."""
    import pandas as pd

    src = tmp_path / "arch"
    (src / "sub").mkdir(parents=True)
    real = src / "walk.c3d"
    shutil.copy(data_file("BTKData/PiG/PiG_Motion3_FF.c3d"), real)
    (src / "sub" / "link.c3d").symlink_to(real)
    (src / "a_link.c3d").symlink_to(real)  # sorts before the file: still not the name kept
    os.link(real, src / "z_hard.c3d")  # a hard link: another name, kept, warned about
    other = tmp_path / "elsewhere.c3d"  # a link to a file outside: one trial, its name
    shutil.copy(data_file("biomechZoo/HC039A/Straight/HC039A17.c3d"), other)
    (src / "outside.c3d").symlink_to(other)
    out = tmp_path / "ds"
    p = _cli("batch", str(src), "-o", str(out), "--workers", "1", "--no-progress")
    assert p.returncode == 0, p.stderr
    assert (f"{src / 'a_link.c3d'}, {src / 'sub' / 'link.c3d'}: a symbolic link to {real}"
            in p.stderr), p.stderr
    assert f"1 file(s) are hard links of other inputs (first: {src / 'z_hard.c3d'} is {real})" \
        in p.stderr
    counts = pd.read_parquet(out / "frames").groupby("trial").size().to_dict()
    assert counts == {"walk.c3d": 293, "z_hard.c3d": 293, "outside.c3d": 192}
    # explicit files: the same file through a link is one trial as well (as before)
    out2 = tmp_path / "ds2"
    p = _cli("batch", str(real), str(src / "sub" / "link.c3d"), "-o", str(out2),
             "--workers", "1", "--no-progress")
    assert p.returncode == 0, p.stderr
    assert pd.read_parquet(out2 / "frames").groupby("trial").size().to_dict() == {
        "walk.c3d": 293}


def test_the_first_failure_named_is_errors_csv_first(tmp_path: Path) -> None:
    """The summary line named the first failure to come back from the workers, which
    changed with --workers; it is now the first row of errors.csv."""
    src = tmp_path / "arch"
    src.mkdir()
    for name in ("z_empty.c3d", "a_text.c3d", "m_text.c3d"):
        (src / name).write_bytes(b"not a c3d\n" if "text" in name else b"")
    shutil.copy(data_file("BTKData/PiG/PiG_Motion3_FF.c3d"), src / "walk.c3d")
    for workers in ("1", "2"):
        out = tmp_path / f"ds{workers}"
        p = _cli("batch", str(src), "-o", str(out), "--workers", workers, "--no-progress")
        assert p.returncode == 1
        rows = (out / "errors.csv").read_text().splitlines()
        assert len(rows) == 4 and rows[1].startswith(str(src / "a_text.c3d"))
        last = p.stderr.strip().splitlines()[-1]
        assert "3 file(s) failed" in last and f"{src / 'a_text.c3d'}: not a C3D" in last


def test_an_earlier_dataset_inside_the_archive_is_not_read_as_trials(tmp_path: Path) -> None:
    """``batch arch -o arch/dataset`` and later ``batch arch -o other``: the first
    dataset's errors.csv was read as a trial and failed (exit 1, 'not a Nexus CSV')."""
    src = tmp_path / "arch"
    src.mkdir()
    shutil.copy(data_file("BTKData/PiG/PiG_Motion3_FF.c3d"), src / "walk.c3d")
    (src / "bad.c3d").write_bytes(b"")  # a failure: the inner dataset gets an errors.csv row
    inner = src / "dataset"
    assert _cli("batch", str(src), "-o", str(inner), "--workers", "1",
                "--no-progress").returncode == 1
    assert (inner / "errors.csv").is_file()
    (src / "bad.c3d").unlink()
    own_csv = src / "sub" / "movement.csv"  # a real Nexus CSV beside it is still a trial
    own_csv.parent.mkdir()
    shutil.copy(data_file("pyCGM/ROM/Sample_Static.csv"), own_csv)
    for inputs in ([str(src)], [str(src / "**" / "*.c3d"), str(src / "**" / "*.csv")]):
        out = tmp_path / f"other{len(inputs)}"
        p = _cli("batch", *inputs, "-o", str(out), "--workers", "1", "--no-progress")
        assert p.returncode == 0, p.stderr
        assert (out / "errors.csv").read_text() == "path,error_type,message\n"
        assert set(_rows(out / "frames")) == {"walk.c3d", "sub/movement.csv"}
    # a pattern that matches only a dataset's files says so
    p = _cli("batch", str(inner / "*.csv"), "-o", str(tmp_path / "x"), "--no-progress")
    assert p.returncode == 1 and "matches only files of batch datasets" in p.stderr
    assert not (tmp_path / "x").exists()


def test_the_output_folder_as_the_input_folder_says_so(tmp_path: Path) -> None:
    """``batch arch -o arch``: every file was left out as the output's, and the message
    said that no trial was found in arch."""
    src = tmp_path / "arch"
    src.mkdir()
    shutil.copy(data_file("BTKData/PiG/PiG_Motion3_FF.c3d"), src / "walk.c3d")
    p = _cli("batch", str(src), "-o", str(src), "--no-progress")
    assert p.returncode == 1
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "is the output dataset folder" in lines[0]
    assert "write the dataset to another folder" in lines[0]
    assert sorted(x.name for x in src.iterdir()) == ["walk.c3d"]  # nothing created


def test_file_names_that_are_not_utf8(tmp_path: Path) -> None:
    """An archive unpacked from a Windows zip: Latin-1 bytes in file and folder names.
    batch stopped with 'unexpected UnicodeEncodeError' (nothing written), cycles and
    report too (the trial column, the page title)."""
    import pandas as pd

    from gaitangles.trial import display_text

    src = tmp_path / "arch"
    src.mkdir()
    raw = os.fsencode(src)
    shutil.copy(data_file("BTKData/PiG/PiG_Motion3_FF.c3d"), raw + b"/caf\xe9 walk.c3d")
    os.mkdir(raw + b"/s\xe9ance")
    shutil.copy(data_file("biomechZoo/HC039A/Straight/HC039A17.c3d"), raw + b"/s\xe9ance/w.c3d")
    with open(raw + b"/bad\xe9.c3d", "wb"):
        pass
    # truncated: its message names the path twice, the second time in batch's words
    with open(raw + b"/cut\xe9.c3d", "wb") as fh:
        fh.write(data_file("BTKData/PiG/PiG_Motion3_FF.c3d").read_bytes()[:30000])
    out = tmp_path / "ds"
    p = _cli("batch", str(src), "-o", str(out), "--workers", "1", "--no-progress",
             "--cycles", "--gait-params")
    assert p.returncode == 1 and "unexpected" not in p.stderr, p.stderr
    assert _rows(out / "frames") == {"caf\\xe9 walk.c3d": 293, "s\\xe9ance/w.c3d": 192}
    assert set(_rows(out / "cycles")) == set(_rows(out / "gait_params")) == {
        "caf\\xe9 walk.c3d", "s\\xe9ance/w.c3d"}
    errors = pd.read_csv(out / "errors.csv")
    assert errors["path"].tolist() == [f"{src}/bad\\xe9.c3d", f"{src}/cut\\xe9.c3d"]
    assert errors["error_type"].tolist() == ["InvalidFileError", "TruncatedFileError"]
    assert errors["message"][1].endswith(
        f"gaitangles angles {src}/cut\\xe9.c3d --allow-truncated")
    p = _cli("batch", str(src), "-o", str(out), "--workers", "1", "--no-progress",
             "--cycles", "--gait-params")  # resumes: the names read back are the same
    assert "0 trials written" in p.stderr and "2 already done" in p.stderr, p.stderr
    walk = os.fsdecode(raw + b"/caf\xe9 walk.c3d")
    csv = tmp_path / "cycles.csv"
    p = _cli("cycles", walk, "-o", str(csv))
    assert p.returncode == 0, p.stderr
    assert set(pd.read_csv(csv)["trial"]) == {"caf\\xe9 walk.c3d"}
    for suffix in (".html", ".pdf"):
        report = tmp_path / f"report{suffix}"
        p = _cli("report", walk, "-o", str(report))
        assert p.returncode == 0, p.stderr
        assert report.stat().st_size > 1000
    assert "caf\\xe9 walk.c3d" in (tmp_path / "report.html").read_text(encoding="utf-8")
    assert display_text("café") == "café"  # valid names are left alone
    assert display_text(os.fsdecode(b"a\xe9\xff")) == "a\\xe9\\xff"


def test_a_trial_whose_file_changed_is_computed_again(tmp_path: Path) -> None:
    """A trial processed again in Nexus (or replaced) after the batch: the re-run skipped
    it by name and the dataset kept the earlier file's angles, silently."""
    import pandas as pd

    src = tmp_path / "arch"
    src.mkdir()
    walk3 = data_file("BTKData/PiG/PiG_Motion3_FF.c3d")  # 293 frames
    walk17 = data_file("biomechZoo/HC039A/Straight/HC039A17.c3d")  # 192 frames
    shutil.copy(walk3, src / "a.c3d")
    shutil.copy(walk17, src / "b.c3d")
    out = tmp_path / "ds"
    args = ("batch", str(src), "-o", str(out), "--workers", "1", "--no-progress", "--cycles")
    assert _cli(*args).returncode == 0
    assert _rows(out / "frames") == {"a.c3d": 293, "b.c3d": 192}
    p = _cli(*args)  # unchanged: everything skipped, nothing set aside
    assert "0 trials written" in p.stderr and "2 already done" in p.stderr
    assert not (out / "bad-parts").exists()
    shutil.copy(walk3, src / "b.c3d")  # b.c3d is now another recording
    p = _cli(*args)
    assert p.returncode == 0, p.stderr
    assert "the file of its trial b.c3d changed since it was written" in p.stderr
    assert _rows(out / "frames") == {"a.c3d": 293, "b.c3d": 293}
    # the oracle: a fresh dataset of the archive as it is now, value for value
    fresh = tmp_path / "fresh"
    assert _cli("batch", str(src), "-o", str(fresh), "--workers", "1", "--no-progress",
                "--cycles").returncode == 0
    for table in ("frames", "cycles"):
        keys = ["trial", "frame"] if table == "frames" else ["trial", "side", "cycle",
                                                              "percent"]
        a = pd.read_parquet(out / table).sort_values(keys).reset_index(drop=True)
        b = pd.read_parquet(fresh / table).sort_values(keys).reset_index(drop=True)
        pd.testing.assert_frame_equal(a, b)
    p = _cli(*args)  # and then it is done
    assert "0 trials written" in p.stderr and "2 already done" in p.stderr


def test_an_interrupted_resume_keeps_the_earlier_failures_listed(tmp_path: Path) -> None:
    """Ctrl-C / SIGTERM during a resume rewrote errors.csv with this run's failures only:
    a file that failed before and was not retried yet vanished from the list, although
    it is still not in the dataset."""
    from gaitangles.batch import run_batch

    src = tmp_path / "arch"
    src.mkdir()
    (src / "bad.c3d").write_bytes(b"")
    shutil.copy(data_file("BTKData/PiG/PiG_Motion3_FF.c3d"), src / "a.c3d")
    out = tmp_path / "ds"
    assert len(run_batch([src], out, workers=1).failed) == 1
    before = (out / "errors.csv").read_text()
    assert f"{src / 'bad.c3d'},InvalidFileError" in before
    shutil.copy(data_file("biomechZoo/HC039A/Straight/HC039A17.c3d"), src / "b.c3d")
    shutil.copy(data_file("gaitalytics/test_small.c3d"), src / "c.c3d")

    def stop(n: int) -> None:  # after the first chunk (the largest trial; bad.c3d is last)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_batch([src], out, workers=1, chunk_trials=1, progress=stop)
    assert (out / "errors.csv").read_text() == before
    # a complete run: the list is this run's failures, as before
    result = run_batch([src], out, workers=1)
    assert [o.trial for o in result.failed] == ["bad.c3d"] and result.skipped == 2
    assert (out / "errors.csv").read_text() == before
    (src / "bad.c3d").unlink()
    run_batch([src], out, workers=1)
    assert (out / "errors.csv").read_text() == "path,error_type,message\n"


def test_events_listed_twice_are_used_once(tmp_path: Path) -> None:
    """Every foot event listed twice (events detected twice, or merged from two
    sources): every cycle was refused as 'spans more than one stride' and cycles,
    report and gait-params failed; now each event is used once, with a warning."""
    import dataclasses

    from gaitangles.errors import CycleWarning
    from gaitangles.events import trial_events
    from gaitangles.io import read_trial

    walk = data_file("biomechZoo/HC039A/Straight/HC039A17.c3d")
    once = tmp_path / "events.csv"
    assert _cli("events", str(walk), "-o", str(once)).returncode == 0
    lines = once.read_text().splitlines()
    twice = tmp_path / "twice.csv"
    twice.write_text("\n".join([lines[0], *lines[1:], *lines[1:]]) + "\n")
    for cmd, ext in (("cycles", ".csv"), ("gait-params", ".csv"), ("report", ".html")):
        outs = []
        for ev in (once, twice):
            out = tmp_path / f"{cmd}-{ev.stem}{ext}"
            p = _cli(cmd, str(walk), "--events", str(ev), "-o", str(out))
            assert p.returncode == 0, p.stderr
            outs.append(out)
            assert ("foot event(s) listed twice" in p.stderr) == (ev is twice), p.stderr
        assert f"{len(lines) - 1} foot event(s) listed twice" in p.stderr
        if ext == ".csv":  # the same table, byte for byte
            assert outs[0].read_bytes() == outs[1].read_bytes()
    # the file's own events, stored twice
    trial = read_trial(walk)
    doubled = dataclasses.replace(trial, events=trial.events + trial.events)
    with pytest.warns(CycleWarning, match="listed twice"):
        assert trial_events(doubled) == trial_events(trial)


def test_a_normative_file_saved_by_excel_or_binary(tmp_path: Path) -> None:
    """report --normative of a CSV re-saved by Excel (Windows code page, or 'Unicode
    text' UTF-16) or of a binary file named as one: 'unexpected UnicodeDecodeError'."""
    import numpy as np

    from gaitangles.errors import InvalidFileError
    from gaitangles.plotting import read_normative

    walk = data_file("BTKData/PiG/PiG_Motion3_FF.c3d")
    summary = tmp_path / "norm.csv"
    assert _cli("cycles", str(walk), "-o", str(tmp_path / "c.csv"), "--summary",
                str(summary)).returncode == 0
    lines = summary.read_text(encoding="utf-8").splitlines()
    noted = [lines[0] + ",note", *(line + ",Hüfte °" for line in lines[1:])]
    variants = {"cp1252.csv": "\r\n".join(noted).encode("cp1252"),
                "utf16.csv": "\r\n".join(noted).encode("utf-16")}
    ref = read_normative(summary)
    for name, data in variants.items():
        path = tmp_path / name
        path.write_bytes(data)
        got = read_normative(path)
        assert got.keys() == ref.keys()
        for k in ref:
            np.testing.assert_array_equal(got[k][0], ref[k][0])
            np.testing.assert_array_equal(got[k][1], ref[k][1])
        p = _cli("report", str(walk), "-o", str(tmp_path / f"{name}.html"), "--normative",
                 str(path))
        assert p.returncode == 0, p.stderr
    for bad in (walk, tmp_path / "nul.csv"):
        if bad.name == "nul.csv":
            bad.write_bytes(b"percent,HipFlexion_mean\x00\n1,2\n")
        with pytest.raises(InvalidFileError):
            read_normative(bad)
        p = _cli("report", str(walk), "-o", str(tmp_path / "r.html"), "--normative", str(bad))
        assert p.returncode == 1 and "unexpected" not in p.stderr, p.stderr
        assert len(p.stderr.strip().splitlines()) == 1 and str(bad) in p.stderr


def test_summary_swallowing_the_input_says_so(tmp_path: Path) -> None:
    """``cycles -o c.csv --summary walk.c3d``: --summary's optional FILE took the input,
    and the message said 'no input file given' to someone who gave one."""
    walk = data_file("BTKData/PiG/PiG_Motion3_FF.c3d")
    p = _cli("cycles", "-o", str(tmp_path / "c.csv"), "--summary", str(walk))
    assert p.returncode == 2
    assert f"--summary took {walk} as its own output file" in p.stderr
    assert "put the INPUT before --summary" in p.stderr and not list(tmp_path.iterdir())
    p = _cli("cycles", str(walk), "-o", str(tmp_path / "c.csv"), "--summary")
    assert p.returncode == 0 and (tmp_path / "c_summary.csv").is_file()


def test_trials_inside_the_output_folder_are_not_dropped_silently(tmp_path: Path) -> None:
    """``batch data -o data/session2`` where data/session2 holds trials: they were left
    out as the dataset's own files, silently (2 trials, 1 written, exit 0)."""
    src = tmp_path / "data"
    (src / "session2").mkdir(parents=True)
    walk = data_file("BTKData/PiG/PiG_Motion3_FF.c3d")
    shutil.copy(walk, src / "a.c3d")
    shutil.copy(walk, src / "session2" / "b.c3d")
    for inputs in ([str(src)], [str(src / "**" / "*.c3d")]):
        p = _cli("batch", *inputs, "-o", str(src / "session2"), "--no-progress",
                 "--workers", "1")
        assert p.returncode == 1
        assert (f"{src / 'session2' / 'b.c3d'}: a trial file inside the output folder"
                in p.stderr), p.stderr
        assert sorted(x.name for x in (src / "session2").iterdir()) == ["b.c3d"]
    # a dataset's own files inside an input folder are still left out quietly
    out = src / "ds"
    assert _cli("batch", str(src), "-o", str(out), "--workers", "1",
                "--no-progress").returncode == 0
    p = _cli("batch", str(src), "-o", str(out), "--workers", "1", "--no-progress")
    assert p.returncode == 0 and "2 already done" in p.stderr, p.stderr


def test_errors_csv_names_fixes_that_exist(tmp_path: Path) -> None:
    """errors.csv told a batch user to pass --allow-truncated and --static STATIC.c3d,
    options batch does not have."""
    import pandas as pd

    src = tmp_path / "arch"
    src.mkdir()
    walk = data_file("BTKData/PiG/PiG_Motion3_FF.c3d")
    (src / "cut.c3d").write_bytes(walk.read_bytes()[:30000])
    shutil.copy(data_file("BTKData/PiG/PiG_Calibration-FlatFoot-One.c3d"), src / "one.c3d")
    raw = shared_file("c3d.org/sample03/gait-raw.c3d")  # physical markers only
    shutil.copy(raw, src / "raw.c3d")
    out = tmp_path / "ds"
    p = _cli("batch", str(src), "-o", str(out), "--workers", "1", "--no-progress")
    assert p.returncode == 1
    errors = pd.read_csv(out / "errors.csv").set_index("path")["message"]
    cut = errors[str(src / "cut.c3d")]
    assert cut.endswith(f"gaitangles angles {src / 'cut.c3d'} --allow-truncated"), cut
    assert "--static-glob PATTERN" in errors[str(src / "raw.c3d")]
    assert "--static " not in " ".join(errors)
    assert f"gaitangles angles {src / 'cut.c3d'} --allow-truncated)" in p.stderr  # first:
    assert _cli("batch", "--allow-truncated").returncode == 2  # indeed not batch's
