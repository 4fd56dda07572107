"""A long trial on one core: read + 18 angles + Parquet, each step, Parquet options.

    python benchmarks/bench_long.py [--frames 1000000] [--points 39] [--profile]
                                    [--parquet] [--compare-src DIR] [--rounds 5]

Issue 15 target 4: the whole pipeline of one long trial (what a batch worker does with
it: ``gaitangles.batch.process_chunk`` of one trial, its part staged and renamed) at
>= 1M frames/s on one core. Baseline (1.00x), timed in the same process: the read bound
(the POINT block copied out of a memory map, every point, float32 as stored). Rows: each
step of the pipeline alone, then the pipeline; ``--parquet`` times the Parquet write of
the same frame table with other choices (compression, float32 angles, dictionary
encoding, statistics); ``--profile`` prints the top of a cProfile of the pipeline;
``--compare-angles FILE`` times the seed angles of another version of ``angles.py``
(e.g. ``git show a7bc08f:src/gaitangles/angles.py > /tmp/angles_before.py``) against
this tree's, interleaved in this process, and checks that they are bit for bit equal;
``--compare-src DIR`` imports another checkout's ``src/gaitangles`` as ``gaitangles_base``
(``git archive 1b3b112 src | tar -x -C DIR && mv DIR/src/gaitangles DIR/gaitangles_base``)
and times its read, seed angles, Parquet write and whole pipeline against this tree's,
interleaved over ``--rounds`` rounds, with the trigonometry floor (the 12 ``arctan2`` and
6 ``arcsin`` per frame the seed needs, numpy's, on arrays of the block size) in the same
rounds: ratios of process CPU time (steadier than wall-clock time on a shared machine;
both are printed), paired per round, and the bits of both trees' angles compared.
``--memory K`` prints the traced heap peak of a batch worker computing the trial whole and
computing one of ``K`` frame ranges of it (how batch splits a long trial).
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import _synth  # noqa: E402
from _timing import best_of, row  # noqa: E402
from bench_read import block_copy  # noqa: E402

from gaitangles.batch import (  # noqa: E402
    _commit,
    _compute_chunk,
    _stage_part,
    _to_arrow,
    frame_columns,
    process_chunk,
    tables_from_angles,
)
from gaitangles.io.c3d_fast import read_c3d_fast  # noqa: E402
from gaitangles.pipeline import compute_angles  # noqa: E402


def parquet_variants(table: object, out: Path, n: int, rounds: int) -> None:
    """The same frame table written with other Parquet settings (size and time)."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    from gaitangles.batch import PARQUET_OPTIONS

    assert isinstance(table, pa.Table)
    f32 = pa.table({name: (pc.cast(col, pa.float32()) if pa.types.is_float64(col.type)
                           and name != "time" else col)
                    for name, col in zip(table.column_names, table.columns, strict=True)})
    previous = {"compression": "lz4", "use_dictionary": ["trial"]}
    variants = [
        ("batch's setting (batch.PARQUET_OPTIONS)", table, PARQUET_OPTIONS),
        ("lz4, dictionary: trial (the previous setting)", table, previous),
        ("no compression, dictionary: trial, all statistics", table,
         {"compression": "none", "use_dictionary": ["trial"]}),
        ("snappy, dictionary: trial", table, {"compression": "snappy",
                                             "use_dictionary": ["trial"]}),
        ("zstd (level 1), dictionary: trial", table, {"compression": "zstd",
                                                     "compression_level": 1,
                                                     "use_dictionary": ["trial"]}),
        ("lz4, dictionary on every column", table, {"compression": "lz4"}),
        ("pyarrow defaults (snappy, dictionary)", table, {}),
        ("batch's, float32 angles (changes the values)", f32, PARQUET_OPTIONS),
    ]
    import statistics

    cpu: list[list[float]] = [[] for _ in variants]
    size = [0] * len(variants)
    path = out / "variant.parquet"
    for _ in range(rounds):  # interleaved: paired ratios against batch's setting
        for i, (_, tab, kw) in enumerate(variants):
            c0 = time.process_time()
            pq.write_table(tab, path, **kw)
            cpu[i].append(time.process_time() - c0)
            size[i] = os.path.getsize(path)
            os.unlink(path)
    print(f"\nParquet write of the frame table ({rounds} interleaved rounds, process CPU "
          f"time, load {os.getloadavg()[0]:.1f}):")
    for i, (name, _, _) in enumerate(variants):
        paired = statistics.median(a / b for a, b in zip(cpu[i], cpu[0], strict=True))
        print(f"{name:<50} {min(cpu[i]) * 1e3:8.1f} ms {n / min(cpu[i]) / 1e6:7.2f} "
              f"Mframes/s  {paired:5.2f}x  {size[i] / 1e6:7.1f} MB")


def compare_angles(other: Path, markers: dict, n: int, base: float, rep: int) -> None:
    """This tree's seed angles against another version's, interleaved, bit for bit."""
    import importlib.util

    import numpy as np

    from gaitangles.angles import seed_angles

    spec = importlib.util.spec_from_file_location("gaitangles._angles_other", other)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    a, b = seed_angles(markers), mod.seed_angles(markers)
    same = all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)
    times: dict[str, list[float]] = {"this": [], "other": []}
    for _ in range(rep):
        times["this"].append(best_of(lambda: seed_angles(markers), repeat=1))
        times["other"].append(best_of(lambda: mod.seed_angles(markers), repeat=1))
    t_new, t_old = min(times["this"]), min(times["other"])
    print(f"\nseed angles, {other} vs this tree (interleaved, best of {rep}):")
    print(row(f"{other.name}", t_old, n, base))
    print(row("this tree", t_new, n, base))
    print(f"this tree / {other.name}: {t_new / t_old:.3f}x the time; bit for bit equal: "
          f"{same}")


def trig_floor(n: int, block: int = 4096) -> Callable[[], None]:
    """The seed's trigonometry alone: 12 ``arctan2`` and 6 ``arcsin`` per frame (numpy's,
    float64, blocks of ``block`` frames into a reused buffer), on angles like a trial's."""
    import numpy as np

    rng = np.random.default_rng(1)
    e = rng.uniform(-1.2, 1.2, (3, block))
    y, x, s = np.sin(e[0]), np.cos(e[1]), np.sin(e[2]) * 0.9
    out = np.empty(block)

    def run() -> None:
        for lo in range(0, n, block):
            c = min(block, n - lo)
            for _ in range(6):
                np.arctan2(y[:c], x[:c], out=out[:c])
                np.arctan2(x[:c], y[:c], out=out[:c])
                np.arcsin(s[:c], out=out[:c])

    return run


def compare_src(src: Path, path: Path, trial: object, out: Path, rounds: int) -> None:
    """This tree against ``src``'s ``gaitangles_base``, step by step, interleaved; CPU and
    wall-clock time per round, paired ratios; the trig floor in the same rounds."""
    import importlib
    import statistics

    import numpy as np

    sys.path.insert(0, str(src))
    trees = {"this tree": "gaitangles", "base": "gaitangles_base"}
    mods = {k: (importlib.import_module(f"{m}.batch"),
                importlib.import_module(f"{m}.io.c3d_fast"),
                importlib.import_module(f"{m}.angles")) for k, m in trees.items()}
    n = trial.n_frames  # type: ignore[attr-defined]
    markers = dict(trial.markers)  # type: ignore[attr-defined]
    a = mods["this tree"][2].seed_angles(markers)
    b = mods["base"][2].seed_angles(markers)
    same = all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)
    ra = mods["this tree"][1].read_c3d_fast(path, labels=_synth.SEED).markers
    rb = mods["base"][1].read_c3d_fast(path, labels=_synth.SEED).markers
    same_read = list(ra) == list(rb) and all(
        np.array_equal(ra[k], rb[k], equal_nan=True) for k in ra)
    table = _to_arrow([tables_from_angles(trial, a, "t.c3d", "seed", False)[0]],
                      frame_columns("seed"), "seed", ["t.c3d"], False)
    runs = iter(range(10_000))
    steps: dict[str, Callable[[], object]] = {"trig floor": trig_floor(n)}
    for k, (batch, fast, ang) in mods.items():
        steps[f"read, {k}"] = (lambda fast=fast: fast.read_c3d_fast(path, labels=_synth.SEED))
        steps[f"angles, {k}"] = (lambda ang=ang: ang.seed_angles(markers))
        steps[f"Parquet, {k}"] = (lambda batch=batch: os.unlink(
            batch._stage_part(table, out / "cmp" / "p.parquet")))
        steps[f"pipeline, {k}"] = (lambda batch=batch: batch.process_chunk(
            [(str(path), path.name)], str(out / f"cmp{next(runs)}")))
    for fn in steps.values():  # warm up
        fn()
    cpu: dict[str, list[float]] = {k: [] for k in steps}
    wall: dict[str, list[float]] = {k: [] for k in steps}
    loads = []
    for _ in range(rounds):
        loads.append(os.getloadavg()[0])
        for k, fn in steps.items():
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            cpu[k].append(time.process_time() - c0)
            wall[k].append(time.perf_counter() - t0)
    print(f"\nthis tree vs {src} (gaitangles_base), {rounds} interleaved rounds, load "
          f"{min(loads):.1f}-{max(loads):.1f}; angles bit for bit equal: {same}; "
          f"points equal: {same_read}")
    print(f"{'step':<24} {'CPU ms':>9} {'Mframes/s':>10} {'wall ms':>9} {'/ trig':>7} "
          f"{'this/base':>10}")
    trig = min(cpu["trig floor"])
    for k in steps:
        c = min(cpu[k])
        ratio = ""
        if k.endswith("this tree"):
            base = k.replace("this tree", "base")
            paired = [x / y for x, y in zip(cpu[k], cpu[base], strict=True)]
            ratio = f"{statistics.median(paired):.2f}"
        print(f"{k:<24} {c * 1e3:9.1f} {n / c / 1e6:10.3f} {min(wall[k]) * 1e3:9.1f} "
              f"{c / trig:7.2f} {ratio:>10}")


def heap_peaks(path: Path, pieces: int) -> None:
    """Traced heap peak of ``_compute_chunk`` on the whole trial and on one range."""
    import tracemalloc

    from gaitangles.batch import _compute_chunk

    print()
    for piece in (None, (0, pieces)):
        with tempfile.TemporaryDirectory() as tmp:
            tracemalloc.start()
            outcomes, _ = _compute_chunk([(str(path), path.name)], tmp, piece=piece)
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
        what = "whole trial" if piece is None else f"frame range 1 of {pieces}"
        print(f"batch worker, {what} ({outcomes[0].n_frames} frames): heap peak "
              f"{peak / 1e6:.0f} MB")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=1_000_000)
    ap.add_argument("--points", type=int, default=39)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--parquet", action="store_true")
    ap.add_argument("--compare-angles", type=Path, metavar="FILE")
    ap.add_argument("--memory", type=int, metavar="K", default=0)
    ap.add_argument("--compare-src", type=Path, metavar="DIR")
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    path = _synth.tiled_trial(args.frames, args.points)
    rep = args.repeat
    trial = read_c3d_fast(path, labels=_synth.SEED)
    n = trial.n_frames
    print(f"{path.name}: {n} frames, {args.points} points, "
          f"{path.stat().st_size / 1e6:.1f} MB; load average {os.getloadavg()[0]:.1f}")
    base = best_of(lambda: block_copy(path), repeat=rep)
    print(row("bound: copy POINT block (f32, all points)", base, n, base))
    t_read = best_of(lambda: read_c3d_fast(path, labels=_synth.SEED), repeat=rep)
    print(row("fast read (19 seed markers)", t_read, n, base))
    t_ang = best_of(lambda: compute_angles(trial), repeat=rep)
    print(row("18 seed angles (compute_angles)", t_ang, n, base))
    angles = compute_angles(trial)
    t_tab = best_of(lambda: tables_from_angles(trial, angles, "t.c3d", "seed", False),
                    repeat=rep)
    print(row("frame table (tables_from_angles)", t_tab, n, base))
    frames, _ = tables_from_angles(trial, angles, "t.c3d", "seed", False)
    cols = frame_columns("seed")
    t_arrow = best_of(lambda: _to_arrow([frames], cols, "seed", ["t.c3d"], False),
                      repeat=rep)
    print(row("Arrow table (_to_arrow)", t_arrow, n, base))
    table = _to_arrow([frames], cols, "seed", ["t.c3d"], False)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)

        def write() -> None:
            os.unlink(_stage_part(table, out / "frames" / "p.parquet"))

        t_w = best_of(write, repeat=rep)
        print(row("Parquet write (batch's settings)", t_w, n, base))
        chunk = [(str(path), path.name)]
        runs = iter(range(1000))  # a fresh dataset each run
        k = max(1, -(-n // 100_000))  # ranges of about 10^5 frames, as batch splits it

        def whole() -> None:
            process_chunk(chunk, str(out / f"ds{next(runs)}"))

        def ranges() -> None:
            ds = out / f"ds{next(runs)}"
            for i in range(k):
                _, staged = _compute_chunk(chunk, str(ds), piece=(i, k))
                _commit(staged)

        pairs = [(best_of(whole, repeat=1, warmup=0), best_of(ranges, repeat=1, warmup=0))
                 for _ in range(rep)]  # interleaved: paired ratios
        t_all, t_split = min(p[0] for p in pairs), min(p[1] for p in pairs)
        print(row("pipeline: read + angles + Parquet (1 trial)", t_all, n, base))
        print(row(f"pipeline in {k} frame ranges, one after the other", t_split, n, base))
        paired = sorted(b / a for a, b in pairs)
        parts = t_read + t_ang + t_tab + t_arrow + t_w
        print(f"frame ranges / whole: {t_split / t_all:.3f} of the time (best of each); "
              f"paired runs {', '.join(f'{r:.2f}' for r in paired)}")
        print(f"pipeline {n / t_all / 1e6:.3f} Mframes/s whole, {n / t_split / 1e6:.3f} in "
              f"ranges (target 1.0); of the sum of the "
              f"steps: read {t_read / parts:.0%}, angles {t_ang / parts:.0%}, table + "
              f"Arrow {(t_tab + t_arrow) / parts:.0%}, Parquet {t_w / parts:.0%}")
        if args.compare_angles:
            compare_angles(args.compare_angles, dict(trial.markers), n, base, max(rep, 5))
        if args.compare_src:
            compare_src(args.compare_src, path, trial, out, args.rounds)
        if args.memory:
            heap_peaks(path, args.memory)
        if args.parquet:
            parquet_variants(table, out, n, args.rounds)
        if args.profile:
            prof = cProfile.Profile(time.process_time)  # CPU time: a shared machine
            prof.enable()
            process_chunk(chunk, str(out / "dsprof"))
            prof.disable()
            pstats.Stats(prof).sort_stats("tottime").print_stats(18)


if __name__ == "__main__":
    main()
