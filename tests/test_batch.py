"""Batch processing to a Parquet dataset: rows, errors.csv, resume, Dask = process pool.

Oracle for the rows: the single-trial pipeline (ezc3d reader, compute_angles,
angle_table) on each file.
"""

from __future__ import annotations

import csv
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gaitangles.angles import ANGLE_COLUMNS
from gaitangles.batch import (
    DatasetMismatchError,
    collect_trials,
    frame_columns,
    process_chunk,
    run_batch,
)
from gaitangles.cli import main
from gaitangles.io import read_trial
from gaitangles.pipeline import angle_table, compute_angles

pd = pytest.importorskip("pandas")
pq = pytest.importorskip("pyarrow.parquet")


def _write_no_vm(path: Path) -> None:
    """A valid C3D with two physical markers only (the seed's markers are missing)."""
    import ezc3d

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ["LASI", "RASI"]
    c["data"]["points"] = np.ones((4, 2, 10))
    c.write(str(path))


@pytest.fixture
def archive(tmp_path: Path, example_c3d: Path) -> Path:
    """good: 3 copies of a real trial in subfolders; bad: truncated, not a C3D, no VM."""
    root = tmp_path / "archive"
    (root / "s1" / "day1").mkdir(parents=True)
    (root / "s2").mkdir()
    shutil.copy(example_c3d, root / "s1" / "day1" / "walk01.c3d")
    shutil.copy(example_c3d, root / "s1" / "walk02.C3D")
    shutil.copy(example_c3d, root / "s2" / "walk03.c3d")
    raw = example_c3d.read_bytes()
    (root / "s2" / "cut.c3d").write_bytes(raw[: len(raw) // 2])
    (root / "s2" / "text.c3d").write_text("not a c3d file\n" * 100)
    _write_no_vm(root / "s1" / "static.c3d")
    (root / "s1" / "notes.txt").write_text("ignored: not a trial")
    return root


GOOD = ["s1/day1/walk01.c3d", "s1/walk02.C3D", "s2/walk03.c3d"]
BAD = {"s2/cut.c3d": "TruncatedFileError", "s2/text.c3d": "InvalidFileError",
       "s1/static.c3d": "MissingMarkerError"}


def _read_frames(out: Path) -> pd.DataFrame:
    return (pd.read_parquet(out / "frames").sort_values(["trial", "frame"])
            .reset_index(drop=True))


def _errors(out: Path) -> dict[str, str]:
    with open(out / "errors.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert all(set(r) == {"path", "error_type", "message"} for r in rows)
    return {r["path"]: r["error_type"] for r in rows}


def test_good_rows_and_errors_csv(archive: Path, tmp_path: Path) -> None:
    out = tmp_path / "ds"
    result = run_batch([archive], out, workers=1)
    assert result.n_done == 3 and len(result.failed) == 3
    df = _read_frames(out)
    assert list(df.columns) == frame_columns("seed")
    assert sorted(df["trial"].unique()) == sorted(GOOD)
    for name in GOOD:
        trial = read_trial(archive / name)  # the reference reader, ezc3d
        ref = angle_table(trial, compute_angles(trial))
        got = df[df["trial"] == name]
        assert len(got) == trial.n_frames
        np.testing.assert_array_equal(got["frame"], ref["frame"])
        np.testing.assert_allclose(got["time"], ref["time"], rtol=0, atol=0)
        for col in ANGLE_COLUMNS:
            np.testing.assert_array_equal(got[col], ref[col], err_msg=col)  # bit for bit
    errors = _errors(out)
    assert {Path(p).relative_to(archive).as_posix(): t for p, t in errors.items()} == BAD
    assert not list((out / "frames").glob(".*"))  # no temporary file left


def test_cli_exit_codes_progress_and_duckdb(archive: Path, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "ds"
    assert main(["batch", str(archive), "-o", str(out), "--workers", "1"]) == 1
    err = capsys.readouterr().err
    assert "3 trials written" in err and "3 file(s) failed" in err and "errors.csv" in err
    assert "6/6" in err and "100%" in err  # the tqdm bar reached all 6 files
    # only good files: exit 0, errors.csv with a header only
    good = tmp_path / "good"
    good.mkdir()
    for name in GOOD:
        shutil.copy(archive / name, good / Path(name).name)
    out2 = tmp_path / "ds2"
    pattern = str(good / "*.c3d")
    assert main(["batch", pattern, str(good / "walk02.C3D"), "-o", str(out2),
                 "--no-progress"]) == 0
    assert _errors(out2) == {}
    duckdb = pytest.importorskip("duckdb")
    rows = duckdb.sql(
        f"SELECT trial, count(*) AS n, avg(LKneeFlexion) AS knee "
        f"FROM '{out2}/frames/*.parquet' GROUP BY trial ORDER BY trial").fetchall()
    df = _read_frames(out2)
    assert [r[0] for r in rows] == ["walk01.c3d", "walk02.C3D", "walk03.c3d"]
    for name, n, knee in rows:
        sel = df[df["trial"] == name]
        assert n == len(sel)
        assert knee == pytest.approx(sel["LKneeFlexion"].mean(), abs=1e-9)


def test_bad_inputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["batch", str(tmp_path / "nope"), "-o", str(tmp_path / "ds")]) == 1
    assert "no such file or folder" in capsys.readouterr().err
    assert main(["batch", str(tmp_path / "*.c3d"), "-o", str(tmp_path / "ds")]) == 1
    assert "no file matches this pattern" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["batch", str(tmp_path / "empty"), "-o", str(tmp_path / "ds")]) == 1
    assert "no .c3d, .csv or .trc trial found" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["batch", str(tmp_path), "-o", str(tmp_path / "ds"), "--workers", "0"])
    assert exc.value.code == 2


def test_collect_trials_root_and_exclusion(archive: Path) -> None:
    out = archive / "s2" / "dataset"
    out.mkdir()
    (out / "old.c3d").write_bytes(b"")
    files, root = collect_trials([archive / "s1", archive / "s2" / "walk03.c3d"], exclude=out)
    assert root == archive.resolve()
    names = [f.relative_to(root).as_posix() for f in files]
    assert names == ["s1/day1/walk01.c3d", "s1/static.c3d", "s1/walk02.C3D", "s2/walk03.c3d"]


def test_resume_after_simulated_kill(archive: Path, tmp_path: Path) -> None:
    out = tmp_path / "ds"
    # a first run was killed after one chunk: one complete part, one temporary file,
    # and a cycles part whose frames part was never renamed into place
    process_chunk([(str(archive / GOOD[0]), GOOD[0])], str(out), cycles=True)
    (out / "frames" / ".part-0123456789abcdef.parquet.999.tmp").write_bytes(b"PAR1 half")
    orphan = process_chunk([(str(archive / GOOD[1]), GOOD[1])], str(tmp_path / "x"),
                           cycles=True)
    assert orphan[0].status == "ok"
    for part in (tmp_path / "x" / "cycles").glob("*.parquet"):
        shutil.copy(part, out / "cycles" / part.name)
    assert len(_read_frames(out)) == read_trial(archive / GOOD[0]).n_frames
    result = run_batch([archive], out, workers=1, cycles=True)
    assert result.skipped == 1 and result.n_done == 2
    assert not list((out / "frames").glob(".*"))
    df = _read_frames(out)
    assert not df.duplicated(["trial", "frame"]).any()
    assert sorted(df["trial"].unique()) == sorted(GOOD)
    assert len(df) == sum(read_trial(archive / g).n_frames for g in GOOD)
    cyc = pd.read_parquet(out / "cycles")
    assert not cyc.duplicated(["trial", "side", "cycle", "percent"]).any()
    assert sorted(cyc["trial"].unique()) == sorted(GOOD)
    # a third run does nothing and changes nothing
    before = sorted(p.name for p in (out / "frames").iterdir())
    again = run_batch([archive], out, workers=1, cycles=True)
    assert again.n_done == 0 and again.skipped == 3 and len(again.failed) == 3
    assert sorted(p.name for p in (out / "frames").iterdir()) == before


def test_resume_after_a_real_kill(tmp_path: Path, example_c3d: Path) -> None:
    src = tmp_path / "many"
    src.mkdir()
    for i in range(40):
        shutil.copy(example_c3d, src / f"t{i:02d}.c3d")
    out = tmp_path / "ds"
    code = (f"from gaitangles.batch import run_batch; import sys; "
            f"r = run_batch([{str(src)!r}], {str(out)!r}, workers=1, engine='ezc3d', "
            f"chunk_trials=2); sys.exit(1 if r.failed else 0)")
    cmd = [sys.executable, "-c", code]
    proc = subprocess.Popen(cmd, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(out.glob("frames/part-*.parquet"))) < 2:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    parts = list(out.glob("frames/part-*.parquet"))
    assert 2 <= len(parts) < 20, "the run should have been killed part-way"
    partial = pd.read_parquet(out / "frames")  # what is there is complete and readable
    assert len(partial) % 337 == 0
    assert subprocess.run(cmd, stderr=subprocess.DEVNULL).returncode == 0
    df = _read_frames(out)
    assert not df.duplicated(["trial", "frame"]).any()
    assert df["trial"].nunique() == 40 and len(df) == 40 * 337


def test_definition_mismatch(archive: Path, tmp_path: Path) -> None:
    out = tmp_path / "ds"
    run_batch([archive / GOOD[0]], out, workers=1)
    with pytest.raises(DatasetMismatchError, match="definition=.seed."):
        run_batch([archive / GOOD[0]], out, workers=1, definition="nexus")
    with pytest.raises(DatasetMismatchError, match="without cycles=True"):
        run_batch([archive / GOOD[0]], out, workers=1, cycles=True)
    # a dataset made with cycles is not resumed without them (new trials would lack them)
    with_cycles = tmp_path / "dsc"
    run_batch([archive / GOOD[0]], with_cycles, workers=1, cycles=True)
    with pytest.raises(DatasetMismatchError, match="processed with cycles=True"):
        run_batch([archive / GOOD[0]], with_cycles, workers=1)


def test_cycles_table_matches_the_cycles_module(archive: Path, tmp_path: Path) -> None:
    from gaitangles.cycles import cycle_table, split_cycles
    from gaitangles.events import trial_events

    out = tmp_path / "ds"
    run_batch([archive / GOOD[0]], out, workers=1, cycles=True)
    cyc = pd.read_parquet(out / "cycles")
    trial = read_trial(archive / GOOD[0])
    ref = cycle_table(trial, compute_angles(trial), split_cycles(trial_events(trial)))
    assert len(cyc) == len(ref["cycle"]) > 0
    np.testing.assert_array_equal(cyc["percent"], ref["percent"])
    np.testing.assert_allclose(cyc["KneeFlexion"], ref["KneeFlexion"], atol=1e-12)
    assert set(cyc["trial"]) == {"walk01.c3d"}


def test_process_pool_two_workers(archive: Path, tmp_path: Path) -> None:
    one = run_batch([archive], tmp_path / "one", workers=1)
    two = run_batch([archive], tmp_path / "two", workers=2)
    assert one.n_done == two.n_done == 3
    pd.testing.assert_frame_equal(_read_frames(tmp_path / "one"), _read_frames(tmp_path / "two"))
    assert _errors(tmp_path / "one").keys() == _errors(tmp_path / "two").keys()


@pytest.mark.slow
def test_dask_local_cluster_equals_process_pool(archive: Path, tmp_path: Path) -> None:
    pytest.importorskip("dask.distributed")
    pool = run_batch([archive], tmp_path / "pool", workers=2)
    dask = run_batch([archive], tmp_path / "dask", workers=2, scheduler="local")
    assert pool.n_done == dask.n_done == 3
    pd.testing.assert_frame_equal(_read_frames(tmp_path / "pool"),
                                  _read_frames(tmp_path / "dask"))
    assert _errors(tmp_path / "pool") == _errors(tmp_path / "dask")
    # --scheduler ADDRESS: an existing cluster
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address="127.0.0.1:0") as cluster:  # 8787 may be taken
        remote = run_batch([archive], tmp_path / "remote", scheduler=cluster.scheduler_address)
    assert remote.n_done == 3
    pd.testing.assert_frame_equal(_read_frames(tmp_path / "pool"),
                                  _read_frames(tmp_path / "remote"))


@pytest.mark.slow
def test_dask_local_workers_fork_from_the_preloaded_server(tmp_path: Path,
                                                           example_c3d: Path) -> None:
    """Issue 15 item 2: the local cluster's workers are forked from the batch's forkserver
    (distributed, gaitangles and pyarrow imported once, no pandas), not spawned."""
    pytest.importorskip("dask.distributed")
    code = (
        "import os, sys\n"
        "from multiprocessing import forkserver\n"
        "from gaitangles import _forkserver\n"
        "from gaitangles.batch import _Dask\n"
        "if __name__ == '__main__':\n"
        "    _forkserver.start(dask=True)\n"
        "    d = _Dask('local', 2)\n"
        "    try:\n"
        "        d._ready()\n"
        "        got = d.client.run(lambda: (os.getppid(), 'gaitangles.pipeline' in "
        "sys.modules, 'pyarrow.parquet' in sys.modules, 'pandas' in sys.modules))\n"
        "    finally:\n"
        "        d.close()\n"
        "    server = forkserver._forkserver._forkserver_pid\n"
        "    print(sorted(set((p == server, *rest) for p, *rest in got.values())))\n")
    script = tmp_path / "run.py"
    script.write_text(code)
    res = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                         check=True, timeout=300)
    assert res.stdout.strip() == "[(True, True, True, False)]", res.stdout + res.stderr


@pytest.mark.slow
def test_dask_local_cluster_closed_when_the_inputs_fail(tmp_path: Path) -> None:
    """The local cluster starts while the inputs are listed: an input error stops it."""
    pytest.importorskip("dask.distributed")
    import threading

    with pytest.raises(FileNotFoundError):
        run_batch([tmp_path / "missing.c3d"], tmp_path / "ds", scheduler="local")
    assert not (tmp_path / "ds").exists()
    assert not [t for t in threading.enumerate() if t.name == "gaitangles-dask-start"]
    from distributed.deploy.spec import SpecCluster

    assert all(c.status.name == "closed" for c in SpecCluster._instances)


def test_dask_missing_message(archive: Path, tmp_path: Path,
                              monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    with pytest.raises(ImportError, match=r"pip install 'gaitangles\[dask\]'"):
        run_batch([archive / GOOD[0]], tmp_path / "ds", scheduler="local")


@pytest.mark.reference
def test_different_real_trials_in_one_chunk_bit_for_bit(tmp_path: Path) -> None:
    """Trials of different lengths, gaps (NaN) and a 1-frame trial, batched together."""
    from conftest import shared_file

    names = ["BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d",
             "BTKData/PiG/PiG_Calibration-FlatFoot-One.c3d",
             "biomechZoo/HC040A/Straight/HC040A14.c3d", "c3d.org/sample23/Vicon_analysis.c3d"]
    src = tmp_path / "in"
    for n in names:
        dst = src / n
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(shared_file(n), dst)
    out = tmp_path / "ds"
    result = run_batch([src], out, workers=1)
    assert not result.failed and result.n_done == len(names)
    df = _read_frames(out)
    for n in names:
        trial = read_trial(src / n)
        ref = angle_table(trial, compute_angles(trial))
        got = df[df["trial"] == n]
        assert len(got) == trial.n_frames
        for col in ANGLE_COLUMNS:
            np.testing.assert_array_equal(got[col], ref[col], err_msg=f"{n} {col}")
    assert df["LKneeFlexion"].isna().any()  # the gaps came through as NaN
    # ... stored as Parquet nulls, so that SQL aggregates skip them
    duckdb = pytest.importorskip("duckdb")
    hole = df.groupby("trial")["LKneeFlexion"].apply(lambda c: c.isna().sum()).idxmax()
    peak, nulls = duckdb.sql(
        f"SELECT max(LKneeFlexion), count(*) - count(LKneeFlexion) FROM '{out}/frames/*.parquet' "
        f"WHERE trial = '{hole}'").fetchall()[0]
    sel = df[df["trial"] == hole]["LKneeFlexion"]
    assert nulls == sel.isna().sum() > 0
    assert peak == sel.max()


@pytest.mark.reference
def test_chunk_angles_join_trials_of_different_storage_resolutions() -> None:
    """Integer files of two scales and float files in one chunk: one joined seed call per
    resolution (none falls back trial by trial), each trial's angles bit for bit those of
    its own call."""
    from conftest import shared_file

    from gaitangles.pipeline import seed_angles_together, seed_trial_angles

    names = ["c3d.org/sample03/gait-pig.c3d", "biomechZoo/HC040A/Straight/HC040A14.c3d",
             "c3d.org/sample09/PlugInC3D.c3d", "BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d",
             "c3d.org/sample03/gait-pig.c3d"]
    trials = [read_trial(shared_file(n)) for n in names]
    assert len({t.resolution for t in trials}) == 3  # two integer scales and float (0)
    together = seed_angles_together(trials)
    assert together is not None
    for n, t, got in zip(names, trials, together, strict=True):
        ref = seed_trial_angles(t)
        assert sorted(got) == sorted(ref)
        for k in ref:
            assert got[k].shape == (t.n_frames, 3)
            np.testing.assert_array_equal(got[k], ref[k], err_msg=f"{n} {k}")


def test_worker_of_a_killed_run_writes_nothing(archive: Path, tmp_path: Path) -> None:
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out = tmp_path / "ds"
    res = process_chunk([(str(archive / GOOD[0]), GOOD[0])], str(out), driver_pid=dead.pid)
    assert res[0].status == "ok"
    assert not list(out.glob("frames/*"))
    process_chunk([(str(archive / GOOD[0]), GOOD[0])], str(out), driver_pid=os.getpid())
    assert len(list(out.glob("frames/*.parquet"))) == 1


# --------------------------------------------------------------------------- faults
# Issue 16: workers that die, damaged parts, concurrent and killed runs, changed roots,
# full and read-only disks. Every fault is real: a real signal, real bytes, a real mount.

#: gaitangles.batch.TEST_HOOK_ENV: workers crash on / stall at files marked @crash-SIGNAL,
#: @sleep (spelled out here so that a run without the hook fails on its results)
TEST_HOOK_ENV = "GAITANGLES_BATCH_TEST_HOOK"

def _set_type_byte(src: Path, dst: Path, group: str, name: str, value: int = -1) -> None:
    """Copy a C3D with the data-type byte of parameter GROUP:NAME set to ``value``."""
    import struct

    raw = bytearray(src.read_bytes())
    pos = (raw[0] - 1) * 512 + 4
    groups: dict[int, str] = {}
    records: list[tuple[int, str, int]] = []
    while True:
        nchar, gid = struct.unpack_from("bb", raw, pos)
        if nchar == 0 or gid == 0:
            break
        nlen = abs(nchar)
        label = raw[pos + 2: pos + 2 + nlen].decode()
        offset = struct.unpack_from("<h", raw, pos + 2 + nlen)[0]
        if gid < 0:
            groups[-gid] = label
        else:
            records.append((gid, label, pos + 2 + nlen + 2))
        if offset == 0:
            break
        pos += 2 + nlen + offset
    (type_pos,) = [t for g, n, t in records if groups.get(g) == group and n == name]
    raw[type_pos] = value & 0xFF
    dst.write_bytes(bytes(raw))


def _cli(args: list[str], env: dict[str, str] | None = None,
         timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gaitangles", *args], capture_output=True,
                          text=True, timeout=timeout, env={**os.environ, **(env or {})})


def _errors_full(out: Path) -> list[dict[str, str]]:
    with open(out / "errors.csv", newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.parametrize("workers", ["1", "2"])
def test_ezc3d_segfault_fails_that_file_only(tmp_path: Path, example_c3d: Path,
                                             workers: str) -> None:
    """A file that segfaults ezc3d (POINT:RATE's data type -1) fails alone, named."""
    src = tmp_path / "in"
    src.mkdir()
    for name in ("a.c3d", "b.c3d"):
        shutil.copy(example_c3d, src / name)
    _set_type_byte(example_c3d, src / "rate.c3d", "POINT", "RATE")
    out = tmp_path / "ds"
    res = _cli(["batch", str(src), "-o", str(out), "--engine", "ezc3d", "--workers",
                workers, "--no-progress"])
    assert res.returncode == 1, res.stderr
    assert "unexpected" not in res.stderr and "rate.c3d" in res.stderr
    rows = _errors_full(out)
    assert [Path(r["path"]).name for r in rows] == ["rate.c3d"]
    # today ezc3d segfaults (the worker dies); once the pre-check refuses the file it is a
    # clean InvalidFileError: either way the file is named and the others are written
    assert rows[0]["error_type"] in ("WorkerDiedError", "InvalidFileError")
    assert sorted(_read_frames(out)["trial"].unique()) == ["a.c3d", "b.c3d"]


@pytest.mark.parametrize(("sig", "workers"), [("SIGBUS", "1"), ("SIGSEGV", "2"),
                                              ("SIGKILL", "2")])
def test_a_dying_worker_fails_its_trial_and_the_batch_goes_on(
        tmp_path: Path, example_c3d: Path, sig: str, workers: str) -> None:
    src = tmp_path / "in"
    src.mkdir()
    names = ["a.c3d", f"b@crash-{sig}.c3d", "c.c3d", "d.c3d"]
    for name in names:
        shutil.copy(example_c3d, src / name)
    out = tmp_path / "ds"
    res = _cli(["batch", str(src), "-o", str(out), "--workers", workers, "--no-progress"],
               env={TEST_HOOK_ENV: "1"})  # the worker sends itself the signal
    assert res.returncode == 1, res.stderr
    assert "unexpected" not in res.stderr and "BrokenProcessPool" not in res.stderr
    assert "3 trials written" in res.stderr and "1 failed" in res.stderr
    (row,) = _errors_full(out)
    assert Path(row["path"]).name == names[1]
    assert row["error_type"] == "WorkerDiedError" and sig in row["message"]
    df = _read_frames(out)
    assert sorted(df["trial"].unique()) == ["a.c3d", "c.c3d", "d.c3d"]
    assert not df.duplicated(["trial", "frame"]).any()


def test_after_death_names_the_trial_or_splits() -> None:
    from gaitangles.batch import _after_death

    chunk = [(f"/x/{i}.c3d", f"{i}.c3d") for i in range(5)]
    failed, again = _after_death(chunk, 2, "SIGSEGV")
    assert [o.trial for o in failed] == ["2.c3d"] and again == [chunk[:2] + chunk[3:]]
    failed, again = _after_death(chunk, -1, "SIGBUS")  # while the chunk was computed
    assert failed == [] and again == [chunk[:2], chunk[2:]]
    failed, again = _after_death(chunk[:1], -1, "SIGBUS")
    assert [o.trial for o in failed] == ["0.c3d"] and again == []
    assert _after_death(chunk, -2, "SIGKILL") == ([], [chunk])  # before it began
    from gaitangles import batch

    assert batch.TEST_HOOK_ENV == TEST_HOOK_ENV


def test_bad_parts_are_set_aside_and_redone(archive: Path, tmp_path: Path) -> None:
    out = tmp_path / "ds"
    run_batch([archive], out, workers=1, chunk_trials=1)
    parts = sorted((out / "frames").glob("part-*.parquet"))
    assert len(parts) == 3
    half, empty, zero = parts
    raw = half.read_bytes()
    half.write_bytes(raw[: len(raw) // 2])  # a copy interrupted
    empty.write_bytes(b"")  # a disk full elsewhere
    # a part whose footer lists its trial but holds no row
    table = pq.read_table(zero)
    pq.write_table(table.slice(0, 0), zero)
    assert pq.read_metadata(zero).num_rows == 0
    with pytest.warns(Warning) as caught:
        result = run_batch([archive], out, workers=1, chunk_trials=1)
    texts = [str(w.message) for w in caught]
    from gaitangles.errors import BadPartWarning

    assert all(w.category is BadPartWarning for w in caught)
    for part in (half, empty, zero):
        assert any(t.startswith(str(part)) for t in texts), texts
        assert (out / "bad-parts" / "frames" / part.name).exists()
    assert result.n_done == 3 and result.skipped == 0
    df = _read_frames(out)
    assert sorted(df["trial"].unique()) == sorted(GOOD)
    assert len(df) == 3 * read_trial(archive / GOOD[0]).n_frames


def test_cli_names_a_bad_part(archive: Path, tmp_path: Path) -> None:
    out = tmp_path / "ds"
    run_batch([archive / GOOD[0]], out, workers=1)
    (part,) = (out / "frames").glob("part-*.parquet")
    part.write_bytes(part.read_bytes()[:100])
    res = _cli(["batch", str(archive / GOOD[0]), "-o", str(out), "--no-progress"])
    assert res.returncode == 0, res.stderr
    assert f"gaitangles: warning: {part}: not a complete Parquet file" in res.stderr
    assert "unexpected" not in res.stderr
    assert len(_read_frames(out)) == read_trial(archive / GOOD[0]).n_frames


def test_duplicate_parts_are_removed_at_resume(archive: Path, tmp_path: Path) -> None:
    """Parts that overlap (a late rename of an old run's worker) are not read twice."""
    out = tmp_path / "ds"
    names = {n: (str(archive / n), n) for n in GOOD}
    process_chunk([names[GOOD[0]], names[GOOD[1]]], str(out))
    process_chunk([names[GOOD[1]], names[GOOD[2]]], str(tmp_path / "other"))
    for part in (tmp_path / "other" / "frames").glob("part-*.parquet"):
        shutil.copy(part, out / "frames" / part.name)
    assert _read_frames(out).duplicated(["trial", "frame"]).any()
    with pytest.warns(UserWarning, match="another part holds"):
        result = run_batch([archive], out, workers=1)
    assert result.skipped == 2 and result.n_done == 1
    df = _read_frames(out)
    assert not df.duplicated(["trial", "frame"]).any()
    assert sorted(df["trial"].unique()) == sorted(GOOD)


def _hook_env() -> dict[str, str]:
    return {**os.environ, TEST_HOOK_ENV: "1"}


def test_a_second_concurrent_run_is_refused(archive: Path, tmp_path: Path) -> None:
    from gaitangles.errors import GaitAnglesError

    slow = tmp_path / "slow"
    slow.mkdir()
    shutil.copy(archive / GOOD[0], slow / "walk@sleep.c3d")
    shutil.copy(archive / GOOD[0], slow / "walk.c3d")
    out = tmp_path / "ds"
    first = subprocess.Popen([sys.executable, "-m", "gaitangles", "batch", str(slow), "-o",
                              str(out), "--workers", "1", "--no-progress"],
                             env=_hook_env(), stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not (out / "dataset.json").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)
        assert first.poll() is None
        with pytest.raises(GaitAnglesError, match="another gaitangles batch is writing"):
            run_batch([slow], out, workers=1)
        assert main(["batch", str(slow), "-o", str(out), "--no-progress"]) == 1
    finally:
        first.kill()
        first.wait()
    # the lock went with the killed run: a new one completes, exactly once
    assert not run_batch([slow / "walk.c3d"], out, workers=1).failed
    df = _read_frames(out)
    assert list(df["trial"].unique()) == ["walk.c3d"]
    assert not df.duplicated(["trial", "frame"]).any()


def _group_alive(pgid: int) -> list[int]:
    alive = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[2]) == pgid and fields[0] != "Z":
            alive.append(int(d.name))
    return alive


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_workers_end_with_a_killed_driver(tmp_path: Path, example_c3d: Path,
                                          sig: signal.Signals) -> None:
    """kill -9 / SIGTERM of the driver: no process stays behind holding stdout/stderr."""
    src = tmp_path / "many"
    src.mkdir()
    for i in range(400):  # hard links: 400 trials, one file's worth of disk
        os.link(example_c3d, src / f"t{i:03d}.c3d")
    out = tmp_path / "ds"
    # two chunks of 200 trials read by ezc3d: each takes its worker 8-20 s
    code = ("import sys; from gaitangles.cli import main; from gaitangles import batch; "
            "batch.plan_chunks = lambda todo, n, m, **kw: "
            "[[(str(p), t) for p, t in todo[i:i + 200]] for i in (0, 200)]; "
            f"sys.exit(main(['batch', {str(src)!r}, '-o', {str(out)!r}, '--workers', '2', "
            f"'--engine', 'ezc3d', '--no-progress']))")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 4
        while not (out / "dataset.json").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.5)  # the workers are computing their chunks
        assert proc.poll() is None, "the batch should still be running"
        assert len(_group_alive(proc.pid)) >= 3  # driver, forkserver, workers
        proc.send_signal(sig)
        t0 = time.monotonic()
        _, err = proc.communicate(timeout=60)  # returns when every holder closed the pipes
        held = time.monotonic() - t0
        left = _group_alive(proc.pid)
        deadline = time.monotonic() + 5
        while left and time.monotonic() < deadline:
            time.sleep(0.1)
            left = _group_alive(proc.pid)
        assert held < 5 and not left, (held, left)
        if sig == signal.SIGTERM:
            assert proc.returncode == 130
            assert b"interrupted" in err and b"unexpected" not in err
        else:
            assert proc.returncode == -signal.SIGKILL
        assert not list(out.glob("frames/part-*.parquet"))  # no chunk had finished
        time.sleep(1)
        assert not list(out.glob("frames/*"))  # and no worker adds a part later
    finally:
        for pid in _group_alive(proc.pid):
            os.kill(pid, signal.SIGKILL)


def test_a_narrower_input_keeps_the_trial_names(archive: Path, tmp_path: Path) -> None:
    """``batch arch`` then ``batch arch/s1``: the same trials, the same names, no rewrite."""
    out = tmp_path / "ds"
    run_batch([archive], out, workers=1)
    before = _read_frames(out)
    again = run_batch([archive / "s1"], out, workers=1)
    assert again.n_done == 0 and again.skipped == 2  # s1/day1/walk01, s1/walk02
    assert [o.trial for o in again.failed] == ["s1/static.c3d"]
    pd.testing.assert_frame_equal(_read_frames(out), before)
    # the other way round: names under the narrower root cannot take in a wider input
    out2 = tmp_path / "ds2"
    run_batch([archive / "s1"], out2, workers=1)
    with pytest.raises(ValueError, match=r"relative to .*s1, and .*s2.* is outside"):
        run_batch([archive], out2, workers=1)
    assert sorted(_read_frames(out2)["trial"].unique()) == ["day1/walk01.c3d",
                                                            "walk02.C3D"]


def test_stale_temporary_files_are_removed(archive: Path, tmp_path: Path) -> None:
    """What a SIGKILLed write leaves (a part, errors.csv) goes at the next run."""
    out = tmp_path / "ds"
    run_batch([archive / GOOD[0]], out, workers=1)
    stale = [out / ".errors.csv.k2j3h4.part", out / "frames" / ".part-0123.parquet.77.tmp",
             out / "frames" / ".part-0123.parquet.77.k2j3h4ab.part",
             out / ".dataset.json.abcd.part"]
    for p in stale:
        p.write_bytes(b"x" * 1000)
    run_batch([archive / GOOD[0]], out, workers=1)
    assert not [p for p in stale if p.exists()]


def _mount(*args: str) -> bool:
    return subprocess.run(["mount", *args], capture_output=True).returncode == 0


@pytest.fixture
def small_disk(tmp_path: Path):  # type: ignore[no-untyped-def]
    """A real 100 kB tmpfs (needs the right to mount: root in a container)."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    if shutil.which("mount") is None or not _mount("-t", "tmpfs", "-o", "size=100k", "tmpfs",
                                                     str(mnt)):
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_disk_full_names_the_file_and_a_fix(tmp_path: Path, small_disk: Path,
                                            example_c3d: Path) -> None:
    src = tmp_path / "in"
    src.mkdir()
    for i in range(40):  # 4 parts of 10 trials, 60 kB each: the disk holds one
        os.link(example_c3d, src / f"t{i:02d}.c3d")
    out = small_disk / "ds"
    res = _cli(["batch", str(src), "-o", str(out), "--workers", "1", "--no-progress"])
    assert res.returncode == 1
    (line,) = [ln for ln in res.stderr.splitlines() if ln.startswith("gaitangles: error:")]
    assert "unexpected" not in line and "Errno" not in line, line
    assert f"{out}/frames/part-" in line and ".parquet: cannot write (the disk is full)" in line
    assert "free space on that disk" in line and ".tmp" not in line
    assert not list(out.glob("frames/.*"))  # no temporary file left
    if list(out.glob("frames/*.parquet")):  # what was written is complete
        assert _read_frames(out)["trial"].nunique() < 40


def test_a_complete_dataset_on_a_read_only_disk(archive: Path, tmp_path: Path) -> None:
    out = tmp_path / "ro" / "ds"
    run_batch([archive], out, workers=1)
    errors_before = (out / "errors.csv").read_bytes()
    if shutil.which("mount") is None or not _mount("--bind", str(out.parent), str(out.parent)):
        pytest.skip("cannot bind-mount here (needs root)")
    try:
        assert _mount("-o", "remount,bind,ro", str(out.parent))
        with pytest.raises(OSError):
            (out / "probe").write_bytes(b"")
        res = _cli(["batch", str(archive), "-o", str(out), "--workers", "1", "--no-progress"])
        assert res.returncode == 1, res.stderr  # the 3 bad files, as before
        assert "0 trials written" in res.stderr and "3 already done" in res.stderr
        assert "unexpected" not in res.stderr and "Read-only" not in res.stderr
        assert (out / "errors.csv").read_bytes() == errors_before
        # with something left to do, the message names the file and the fix
        (archive / "new").mkdir()
        shutil.copy(archive / GOOD[0], archive / "new" / "n.c3d")
        res = _cli(["batch", str(archive / "new"), "-o", str(out), "--no-progress"])
        assert res.returncode == 1
        assert "cannot write (the folder is read-only)" in res.stderr, res.stderr
        assert "unexpected" not in res.stderr
    finally:
        subprocess.run(["umount", "-l", str(out.parent)], capture_output=True)


def test_unreachable_scheduler_fails_fast_and_creates_nothing(archive: Path,
                                                              tmp_path: Path) -> None:
    pytest.importorskip("dask.distributed")
    out = tmp_path / "ds"
    t0 = time.monotonic()
    res = _cli(["batch", str(archive), "-o", str(out), "--scheduler", "tcp://127.0.0.1:9",
                "--no-progress"], timeout=120)
    took = time.monotonic() - t0
    assert res.returncode == 1
    assert "tcp://127.0.0.1:9: no Dask scheduler answers at this address" in res.stderr
    assert "unexpected" not in res.stderr
    assert not out.exists()
    assert took < 25, took  # the old behaviour waited for distributed's 30 s timeout


@pytest.mark.slow
def test_dask_local_cluster_binds_no_fixed_port(archive: Path, tmp_path: Path) -> None:
    """Issue 11 item 9: port 8787 (Dask's default dashboard) taken: no warning, no failure."""
    pytest.importorskip("dask.distributed")
    import socket

    taken = socket.socket()
    taken.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        taken.bind(("", 8787))
        taken.listen()
    except OSError:
        pass  # taken already by someone else: the same situation
    try:
        res = run_batch([archive / GOOD[0]], tmp_path / "ds", workers=1, scheduler="local")
    finally:
        taken.close()
    assert res.n_done == 1  # and, pytest turning warnings into errors, no "Port 8787" one


def test_arrow_columns_equal_pyarrow_conversion() -> None:
    """The buffer-built columns equal pyarrow's own conversion (NaN -> null)."""
    import pyarrow as pa

    from gaitangles.batch import _arrow_column

    rng = np.random.default_rng(3)
    x = rng.normal(size=50)
    x[[0, 7, 8, 49]] = np.nan
    cols = [x, x.astype(np.float32), np.arange(50), np.arange(50, dtype=np.int32),
            rng.random(50) > 0.5, np.array(["L", "R"] * 25, dtype=object),
            np.array(["é", "", "xyz"], dtype=object), x[::2]]
    for col in cols:
        got = _arrow_column(col)
        ref = pa.array(col.tolist() if col.dtype == object else col, from_pandas=True)
        assert got.equals(ref), col
    assert _arrow_column(x).null_count == 4


def test_workers_do_not_import_pandas(tmp_path: Path, example_c3d: Path) -> None:
    """pyarrow imports pandas (0.2-0.3 s) for pa.array(ndarray); a worker never needs it."""
    code = ("import sys; from gaitangles.batch import _compute_chunk; "
            f"_compute_chunk([({str(example_c3d)!r}, 'a')], {str(tmp_path)!r}, cycles=True); "
            "print('pandas' in sys.modules)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert res.stdout.strip() == "False"


@pytest.mark.slow
def test_dask_cluster_keeps_what_the_pool_keeps(tmp_path: Path, example_c3d: Path) -> None:
    """--scheduler local: a dying worker fails its trial alone; resume; no duplicates."""
    pytest.importorskip("dask.distributed")
    src = tmp_path / "in"
    src.mkdir()
    for name in ("a.c3d", "b@crash-SIGSEGV.c3d", "c.c3d", "d.c3d"):
        shutil.copy(example_c3d, src / name)
    out = tmp_path / "ds"
    args = ["batch", str(src), "-o", str(out), "--scheduler", "local", "--workers", "2",
            "--no-progress"]
    res = _cli(args, env={TEST_HOOK_ENV: "1"})
    assert res.returncode == 1, res.stderr
    assert "3 trials written" in res.stderr and "unexpected" not in res.stderr
    (row,) = _errors_full(out)
    assert Path(row["path"]).name == "b@crash-SIGSEGV.c3d"
    assert row["error_type"] == "WorkerDiedError"
    shutil.copy(example_c3d, src / "e.c3d")
    res = _cli(args)  # without the hook: b is retried and written, e is new, a c d skipped
    assert res.returncode == 0, res.stderr
    assert "2 trials written" in res.stderr and "3 already done" in res.stderr
    df = _read_frames(out)
    assert df["trial"].nunique() == 5 and not df.duplicated(["trial", "frame"]).any()
    assert _errors_full(out) == []


def test_plan_chunks_balances_and_puts_the_largest_first(tmp_path: Path) -> None:
    from gaitangles.batch import TRIAL_COST_BYTES, plan_chunks

    files = []
    for i, size in enumerate([1000] * 30 + [40 * TRIAL_COST_BYTES] + [1000] * 30):
        p = tmp_path / f"t{i:02d}.c3d"
        with open(p, "wb") as fh:
            fh.truncate(size)
        files.append((p, p.name))
    chunks = plan_chunks(files, n_workers=2, min_chunk_bytes=0)
    assert chunks[0] == [(str(files[30][0]), "t30.c3d")]  # the long trial, alone, first
    flat = sorted(n for c in chunks for _, n in c)
    assert flat == sorted(n for _, n in files)  # every trial exactly once
    for c in chunks:  # in their order inside a chunk
        assert [n for _, n in c] == sorted(n for _, n in c)
    assert len(chunks) >= 8  # the short trials spread over both workers
    assert len(plan_chunks(files, n_workers=1)) <= 3


def test_plan_chunks_has_a_minimum_chunk_size(tmp_path: Path) -> None:
    """Chunks are not cut below MIN_CHUNK_BYTES of work to spread short trials over the
    workers, unless a worker would get fewer than 2 chunks."""
    from gaitangles.batch import MIN_CHUNK_BYTES, TRIAL_COST_BYTES, plan_chunks

    def trials(n: int) -> list[tuple[Path, str]]:
        out = []
        for i in range(n):
            p = tmp_path / f"n{n}_{i:03d}.c3d"
            with open(p, "wb") as fh:
                fh.truncate(1000)
            out.append((p, p.name))
        return out

    per_chunk = MIN_CHUNK_BYTES // (TRIAL_COST_BYTES + 1000)  # trials of this work
    files = trials(100)
    chunks = plan_chunks(files, n_workers=2)
    assert sorted(n for c in chunks for _, n in c) == [n for _, n in files]
    assert all(len(c) >= per_chunk for c in chunks[:-1])  # only the rest may be smaller
    assert len(chunks) < len(plan_chunks(files, n_workers=2, min_chunk_bytes=0))
    few = trials(20)  # 20 MiB of work: 4 chunks, 2 a worker, below the minimum
    assert len(plan_chunks(few, n_workers=2)) == 4
    assert len(plan_chunks(few, n_workers=1)) == 1


def test_forkserver_preload_holds_what_a_chunk_imports(tmp_path: Path) -> None:
    """A worker forked from the server imports nothing more for its first chunk of an
    angle batch (cycles and gait parameters included): every module it needs is in
    ``_forkserver.PRELOAD`` (a module left out is imported again by every worker of every
    run: pyarrow.compute alone is 45 ms; a fresh worker's first chunk took 88-117 ms
    against 6-9 ms for its second). Run in a fresh interpreter, as the server is."""
    import gaitangles as ga

    code = (
        "import importlib, sys\n"
        "from gaitangles import _forkserver\n"
        "for m in _forkserver.PRELOAD: importlib.import_module(m)\n"
        "before = set(sys.modules)\n"
        "from gaitangles.batch import process_chunk\n"
        f"process_chunk([({str(ga.example_path())!r}, 'a')], {str(tmp_path)!r}, cycles=True,"
        " gait_params=True)\n"
        "print(sorted(m for m in set(sys.modules) - before))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]", out.stdout
