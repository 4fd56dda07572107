"""``gaitangles batch``: both cores against one, Dask against the process pool.

    python benchmarks/bench_batch.py [--copies 5] [--mixed] [--dask] [--unsplit] [--repeat 3]
    python benchmarks/bench_batch.py --typical 400 --long 20 --long-frames 100000

Archives (files in the page cache, hard links so that copies cost no disk):

* ``real``: ``--copies`` copies of every C3D of ``../shared/data`` (issue 15's archive:
  five copies; a lab's archive is mostly short trials with many parameters). Files that
  fail (statics without the seed's markers...) fail the same way in every run.
* ``mixed`` (``--mixed``): the real archive plus four 10^5-frame trials and one
  10^6-frame trial (the example trial tiled, 39 points), so that one long trial is on
  the critical path.
* ``--typical N`` / ``--long N``: the synthetic archives of the earlier figures (copies of
  the shipped 337-frame trial; copies of a 39-point trial tiled to ``--long-frames``),
  also timed against the read bound (every file's POINT block copied out of a memory
  map, one after the other, 1 core).

Every run writes a fresh dataset, pool start-up included (whole ``run_batch`` call).
Configurations are run in turn, ``--repeat`` times, and the median is kept. Printed
ratios: 2 workers over 1 (the issue's target >= 1.7 on a quiet machine) and the Dask
local cluster over the process pool at 2 workers (target <= 1.2). ``--unsplit`` also
runs the pool at 2 workers with long trials kept whole (no frame ranges: the batch
before issue 15 item 2), and prints split over unsplit. ``--running`` also runs the batch
on a running Dask cluster given by its address (``dask scheduler`` and ``dask worker``
processes started by the script, as a user would, before the timing): printed over the
pool with the cluster's start-up excluded (the ``--scheduler tcp://...`` case) and
included. ``--chunks`` computes every chunk of the plans for 1 and 2 workers (with
several minimum chunk sizes) alone in this process and prints their CPU time (robust to
the machine's load) and the 2 / 1 ratio the plan allows once dispatched as the pool
does: the cost of the finer chunks that balance the work, start-up excluded. Each
``bench`` also prints the plan-level bound (total work over the largest of a worker's
share and the largest task), which does not depend on the load.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

import _synth

from gaitangles.batch import run_batch


def real_archive(copies: int) -> Path:
    """``copies`` hard-linked copies of every C3D of ../shared/data (cached)."""
    files = sorted(p for p in _synth.REAL_DATA.rglob("*") if p.suffix.lower() == ".c3d")
    if not files:
        raise SystemExit(f"no C3D under {_synth.REAL_DATA}: ../shared/data is needed")
    folder = _synth.cache_dir() / f"real_{copies}x{len(files)}"
    if folder.exists() and len(list(folder.rglob("*.c3d"))) == copies * len(files):
        return folder
    for k in range(copies):
        for f in files:
            dst = folder / f"copy{k}" / f.relative_to(_synth.REAL_DATA)
            dst.parent.mkdir(parents=True, exist_ok=True)
            if not dst.exists():
                try:
                    os.link(f, dst)
                except OSError:
                    shutil.copy(f, dst)
    return folder


def mixed_archive(copies: int) -> Path:
    """The real archive plus 4 trials of 10^5 frames and one of 10^6 (39 points)."""
    real = real_archive(copies)
    folder = _synth.cache_dir() / f"mixed_{real.name}"
    if not folder.exists() or (folder / "real").is_symlink():
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir()
        for f in real.rglob("*.c3d"):  # hard links: a folder link is not searched
            dst = folder / "real" / f.relative_to(real)
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.link(f, dst)
        long_dir = folder / "long"
        long_dir.mkdir()
        for i in range(4):
            os.link(_synth.tiled_trial(100_000, 39), long_dir / f"long1e5_{i}.c3d")
        os.link(_synth.tiled_trial(1_000_000, 39), long_dir / "long1e6.c3d")
    return folder


CLI = False  # --cli: time whole `gaitangles batch` processes instead of run_batch calls
#: --cli: CPU seconds of each whole process and its children, by (workers, scheduler)
CPU: dict[tuple[int, str | None], list[float]] = {}


#: piece_bytes of the "unsplit" configuration: no trial is that large
UNSPLIT = 2**62


def timed(folder: Path, workers: int, scheduler: str | None,
          piece_bytes: int | None = None) -> tuple[float, int, int]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "ds"
        t0 = time.perf_counter()
        if CLI:
            import subprocess

            cmd = [sys.executable, "-m", "gaitangles", "batch", str(folder), "-o", str(out),
                   "--workers", str(workers), "--no-progress"]
            if scheduler:
                cmd += ["--scheduler", scheduler]
            tree = Path(__file__).with_name("_cputree.py")
            got = subprocess.run([sys.executable, str(tree), *cmd], capture_output=True,
                                 text=True, check=True).stdout.split()
            t = time.perf_counter() - t0
            CPU.setdefault((workers, scheduler), []).append(float(got[3]))
            import pyarrow.parquet as pq

            meta = [pq.read_metadata(p) for p in out.glob("frames/part-*.parquet")]
            return t, sum(len(__import__("json").loads(m.metadata[b"gaitangles.trials"]))
                          for m in meta), sum(m.num_rows for m in meta)
        res = run_batch([folder], out, workers=workers, scheduler=scheduler,
                        piece_bytes=piece_bytes)
        t = time.perf_counter() - t0
    return t, res.n_done, res.n_frames


class RunningCluster:
    """A Dask cluster as a user runs one: ``dask scheduler`` and ``dask worker``
    processes (``workers`` worker processes, one thread each), with the seconds from
    the commands' start to the workers connected (``started``)."""

    def __init__(self, workers: int) -> None:
        import json
        import subprocess

        self.tmp = tempfile.TemporaryDirectory()
        file = Path(self.tmp.name) / "scheduler.json"
        t0 = time.perf_counter()
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        self.procs = [subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--port", "0",
             "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
             "--scheduler-file", str(file)], **quiet)]  # type: ignore[call-overload]
        self.procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", "--nworkers", str(workers),
             "--nthreads", "1", "--no-dashboard", "--scheduler-file", str(file)],
            **quiet))  # type: ignore[call-overload]
        import dask.distributed as dd

        while not file.exists() or not file.read_text().strip():
            time.sleep(0.01)
        self.address = json.loads(file.read_text())["address"]
        with dd.Client(self.address) as client:
            client.wait_for_workers(workers)
        self.started = time.perf_counter() - t0

    def close(self) -> None:
        for proc in reversed(self.procs):
            proc.terminate()
            proc.wait(30)
        self.tmp.cleanup()


def bench(folder: Path, label: str, dask: bool, repeat: int, bound: bool = False,
          unsplit: bool = False, running: bool = False) -> None:
    configs: list[tuple[str, int, str | None]] = [("pool", 1, None), ("pool", 2, None)]
    if dask:
        configs.append(("dask local", 2, "local"))
    cluster: RunningCluster | None = None
    if running:  # a user's cluster, already running: its address as the scheduler
        cluster = RunningCluster(2)
        configs.append(("dask running", 2, cluster.address))
    if unsplit:
        configs.append(("pool unsplit", 2, None))
    times: dict[tuple[str, int], list[float]] = {(n, w): [] for n, w, _ in configs}
    trials = frames = 0
    try:
        for _ in range(repeat):
            for name, workers, scheduler in configs:
                t, trials, frames = timed(folder, workers, scheduler,
                                          UNSPLIT if name == "pool unsplit" else None)
                times[name, workers].append(t)
    finally:
        if cluster is not None:
            cluster.close()
    how = "whole processes" if CLI else "run_batch calls in this process"
    print(f"\n{label}: {trials} trials written ({frames} frames), {how}, in {folder}")
    print(f"{'':<26} {'median s':>9} {'runs':>24} {'trials/s':>9} {'Mframes/s':>10}")
    med = {k: statistics.median(v) for k, v in times.items()}
    for (name, workers), t in med.items():
        runs = " ".join(f"{x:.2f}" for x in times[name, workers])
        print(f"{name + f' --workers {workers}':<26} {t:9.2f} {runs:>24} {trials / t:9.0f} "
              f"{frames / t / 1e6:10.3f}")
    if bound:  # the read bound: every file's POINT block copied out of a map, 1 core
        from _timing import best_of
        from bench_read import block_copy

        files = sorted(folder.glob("*.c3d"))
        base = best_of(lambda: [block_copy(f) for f in files], repeat=3)
        print(f"{'read bound (1 core)':<26} {base:9.2f} {'':>24} {trials / base:9.0f} "
              f"{frames / base / 1e6:10.3f}")
        for (name, workers), t in med.items():
            print(f"  {name} --workers {workers}: {t / base:.2f}x the read bound")
    if CLI:  # the CPU time of the process trees: the work, whatever the load
        cpu = {(n, w): statistics.median(CPU[w, s]) for n, w, s in configs}
        CPU.clear()
        print("CPU s of each whole process and its children (median): " + ", ".join(
            f"{n} --workers {w} {c:.2f}" for (n, w), c in cpu.items())
            + (" (dask running: the driver only)" if cluster is not None else ""))
        if dask:
            print(f"Dask local cluster / process pool, CPU time: "
                  f"{cpu['dask local', 2] / cpu['pool', 2]:.2f}")
    print(f"speed-up, 2 workers over 1: {med['pool', 1] / med['pool', 2]:.2f} (target >= 1.7; "
          f"plan: {plan_bound(folder, 2, None)})")
    if dask:
        print(f"Dask local cluster / process pool, 2 workers: "
              f"{med['dask local', 2] / med['pool', 2]:.2f} (target <= 1.2)")
    if cluster is not None:
        started = cluster.started
        run = med["dask running", 2]
        first = times["dask running", 2][0]  # the workers' first tasks import gaitangles
        print(f"running Dask cluster (--scheduler ADDRESS) / process pool, 2 workers, "
              f"cluster start-up excluded: {run / med['pool', 2]:.2f} (median run; "
              f"first run {first / med['pool', 2]:.2f}) (target <= 1.2)")
        print(f"running Dask cluster / process pool, 2 workers, cluster start-up "
              f"({started:.2f} s) included in one run: "
              f"{(started + first) / med['pool', 2]:.2f}")
    if unsplit:
        print(f"2 workers, long trials split / kept whole: "
              f"{med['pool', 2] / med['pool unsplit', 2]:.2f} of the time")
        for how, piece in (("split", None), ("kept whole", UNSPLIT)):
            print(f"plan, long trials {how}: {plan_bound(folder, 2, piece)}")


def chunk_cost(folder: Path, repeat: int, floors_mib: Sequence[float] = (0, 8, 16, 32)) -> None:
    """The cost of the finer chunks that balance 2 workers, in this process's CPU time
    (which other processes' turns on the cores do not inflate).

    Every chunk of each plan is computed alone, in this process, ``repeat`` times (at
    least 5), and its best CPU time kept. The plan for 1 worker costs the sum; the plans
    for 2 workers (``plan_chunks`` with each minimum chunk size of ``floors_mib``) are
    dispatched as the pool does (in the plan's order, each to the first worker free),
    and their makespan is the time 2 workers would take, start-up and driver excluded.
    Printed: each plan's chunks, its CPU over the 1-worker plan's, and 1 worker over 2.
    """
    import heapq
    import warnings

    from gaitangles.batch import _commit, _compute_chunk, collect_trials, plan_chunks

    files, root = collect_trials([folder])
    named = [(f, f.relative_to(root).as_posix()) for f in files]
    plans = {"1 worker": plan_chunks(named, 1, split=True),
             "1 worker, <= 16 trials a chunk": plan_chunks(named, 1, 16, split=True)}
    for mib in floors_mib:
        plans[f"2 workers, min chunk {mib:g} MiB"] = plan_chunks(
            named, 2, split=True, min_chunk_bytes=int(mib * 2**20))

    def cpu(chunk: list[tuple[str, str]], tmp: str) -> float:
        c0 = time.process_time()
        _commit(_compute_chunk(chunk, tmp, piece=getattr(chunk, "piece", None))[1])
        return time.process_time() - c0

    best: dict[str, list[float]] = {k: [float("inf")] * len(v) for k, v in plans.items()}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for r in range(max(repeat, 5) + 1):  # the first round warms (page cache, imports)
            for name, chunks in plans.items():
                with tempfile.TemporaryDirectory() as tmp:
                    for i, c in enumerate(chunks):
                        t = cpu(c, tmp)
                        if r:
                            best[name][i] = min(best[name][i], t)
    one = sum(best["1 worker"])
    print(f"\nchunk plans, {len(named)} trials, best CPU time of each chunk alone "
          f"(of {max(repeat, 5)}), 2 workers dispatched as the pool does:")
    for name, times in best.items():
        free = [0.0] if name.startswith("1 worker") else [0.0, 0.0]
        for t in times:  # each chunk to the worker free first, in the plan's order
            heapq.heappush(free, heapq.heappop(free) + t)
        span = max(free)
        sizes = [len(c) for c in plans[name]]
        print(f"  {name:<28} {len(times):3d} chunks ({min(sizes)}-{max(sizes)} trials): "
              f"CPU {sum(times):.3f} s = {sum(times) / one:.3f}x the 1-worker plan; "
              f"makespan {span:.3f} s; 1 worker / this: {one / span:.2f}")


def plan_bound(folder: Path, workers: int, piece_bytes: int | None) -> str:
    """The speed-up the plan allows at most (independent of the machine's load): total
    work over the larger of a worker's share and the largest task (work = file size +
    the per-trial cost, as ``plan_chunks`` estimates it)."""
    from gaitangles.batch import TRIAL_COST_BYTES, _can_split, collect_trials, plan_chunks

    files, root = collect_trials([folder])
    named = [(f, f.relative_to(root).as_posix()) for f in files]
    chunks = plan_chunks(named, workers, split=_can_split("seed", "fast"),
                         piece_bytes=piece_bytes)
    work = []
    for c in chunks:
        size = sum(Path(p).stat().st_size + TRIAL_COST_BYTES for p, _ in c)
        work.append(size / c.piece[1] if hasattr(c, "piece") else size)
    total = sum(work)
    bound = total / max(total / workers, max(work))
    return (f"{len(chunks)} tasks, the largest {max(work) / total:.0%} of the work: "
            f"{workers} workers at most {bound:.2f}x one")


def main() -> None:
    # the archives are hard links of one set of files on purpose (copies that cost no
    # disk): batch's warning that they are is expected here
    warnings.filterwarnings("ignore", message=r".*hard links of other inputs")
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--copies", type=int, default=5, help="copies of ../shared/data (0: none)")
    ap.add_argument("--mixed", action="store_true", help="also the mixed archive")
    ap.add_argument("--dask", action="store_true", help="also the Dask local cluster")
    ap.add_argument("--running", action="store_true",
                    help="also a running Dask cluster given by its address (--scheduler "
                    "tcp://...), its start-up timed apart")
    ap.add_argument("--chunks", action="store_true",
                    help="also the cost of the finer chunks (one process, paired)")
    ap.add_argument("--unsplit", action="store_true",
                    help="also 2 workers with long trials kept whole")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cli", action="store_true",
                    help="time whole `gaitangles batch` processes (start-up included)")
    ap.add_argument("--typical", type=int, default=0)
    ap.add_argument("--long", type=int, default=0)
    ap.add_argument("--long-frames", type=int, default=100_000)
    args = ap.parse_args()
    global CLI
    CLI = args.cli
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    if args.copies:
        bench(real_archive(args.copies), f"real archive ({args.copies} copies of shared/data)",
              args.dask, args.repeat, unsplit=args.unsplit, running=args.running)
        if args.chunks:
            chunk_cost(real_archive(args.copies), args.repeat)
    if args.mixed:
        bench(mixed_archive(args.copies or 1), "mixed archive (real + 4 x 1e5 + 1 x 1e6 frames)",
              args.dask, args.repeat, unsplit=args.unsplit, running=args.running)
    if args.typical:
        bench(_synth.archive(args.typical, 337, None), "typical trials (337 frames)",
              args.dask, args.repeat, bound=True)
    if args.long:
        bench(_synth.archive(args.long, args.long_frames, 39),
              f"long trials ({args.long_frames} frames, 39 points)", args.dask, args.repeat,
              bound=True, unsplit=args.unsplit)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
