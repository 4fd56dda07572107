"""``gaitangles batch`` throughput at 1 and 2 workers, against the read bound.

    python benchmarks/bench_batch.py [--typical 400] [--long 20] [--long-frames 100000]

Two archives (files in the page cache): ``--typical`` copies of the real Nexus trial
shipped with gaitangles (337 frames, 191 points: a typical gait trial), and ``--long``
copies of a 39-point trial tiled to ``--long-frames`` frames. Each run writes a fresh
dataset. Baseline (1.00x) is the read bound over the same archive in this process: the
POINT block of every file copied out of a memory map, one after the other (1 core).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import _synth  # noqa: E402
from _timing import best_of  # noqa: E402
from bench_read import block_copy  # noqa: E402

from gaitangles.batch import run_batch  # noqa: E402


def bench(folder: Path, label: str, engines: tuple[str, ...] = ("fast",)) -> None:
    files = sorted(folder.glob("*.c3d"))
    base = best_of(lambda: [block_copy(f) for f in files], repeat=3)
    print(f"\n{label}: {len(files)} trials in {folder}")
    frames = None
    print(f"{'':<34} {'s':>8} {'trials/s':>10} {'Mframes/s':>10} {'vs bound':>9}")
    rows = []
    for engine in engines:
        for workers in (1, 2):
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                res = run_batch([folder], Path(tmp) / "ds", workers=workers, engine=engine)
                t = time.perf_counter() - t0
                shutil.rmtree(Path(tmp) / "ds")
            assert not res.failed, res.failed[:1]
            frames = res.n_frames
            rows.append((engine, workers, t))
            print(f"batch --engine {engine} --workers {workers:<5} {t:8.2f} "
                  f"{len(files) / t:10.1f} {frames / t / 1e6:10.3f} {t / base:8.2f}x")
    assert frames is not None
    print(f"{'read bound (1 core, same files)':<34} {base:8.2f} {len(files) / base:10.1f} "
          f"{frames / base / 1e6:10.3f} {1.0:8.2f}x")
    for engine in engines:
        t1 = next(t for e, w, t in rows if e == engine and w == 1)
        t2 = next(t for e, w, t in rows if e == engine and w == 2)
        print(f"speed-up 2 workers / 1 worker ({engine}): {t1 / t2:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--typical", type=int, default=400)
    ap.add_argument("--long", type=int, default=20)
    ap.add_argument("--long-frames", type=int, default=100_000)
    ap.add_argument("--ezc3d", action="store_true", help="also time the ezc3d engine")
    args = ap.parse_args()
    engines = ("fast", "ezc3d") if args.ezc3d else ("fast",)
    if args.typical:
        bench(_synth.archive(args.typical, 337, None), "typical trials (337 frames)", engines)
    if args.long:
        bench(_synth.archive(args.long, args.long_frames, 39),
              f"long trials ({args.long_frames} frames, 39 points)", ("fast",))


if __name__ == "__main__":
    main()
