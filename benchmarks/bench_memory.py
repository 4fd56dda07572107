"""Peak memory for one long trial (default 1e6 frames, 39 points), each step in a fresh
process, against the baseline of the same process's imports.

    python benchmarks/bench_memory.py [--frames 1000000]

Rows: peak resident memory (ru_maxrss) after importing gaitangles, numpy, pyarrow
(the baseline); after the fast read of the 19 seed markers; after the whole batch
pipeline of the trial (read, angles, Parquet part); after an ezc3d read of the 100 000-frame
file (ezc3d 1.7 reads at most 65535 frames, so it cannot read the long one). "Data" is
the size of what is kept: 19 seed markers x n x 3 float64.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import _synth

CHILD = r"""
import resource, sys, tempfile, tracemalloc
sys.path.insert(0, {bench!r})
import numpy, pyarrow.parquet, gaitangles.batch, gaitangles.io.c3d_fast, gaitangles.io.c3d
step, path = sys.argv[1], sys.argv[2]
tracemalloc.start()
if step == "read":
    from gaitangles.io.c3d_fast import read_c3d_fast
    import _synth
    t = read_c3d_fast(path, labels=_synth.SEED)
elif step == "pipeline":
    from gaitangles.batch import process_chunk
    with tempfile.TemporaryDirectory() as d:
        process_chunk([(path, "t.c3d")], d)
elif step == "ezc3d":
    from gaitangles.io.c3d import read_c3d
    t = read_c3d(path)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
      tracemalloc.get_traced_memory()[1])
"""


def peak(step: str, path: Path) -> tuple[int, int]:
    """(peak RSS, peak of the traced heap: numpy arrays and Python objects) in bytes."""
    code = CHILD.format(bench=str(Path(__file__).parent))
    out = subprocess.run([sys.executable, "-c", code, step, str(path)], check=True,
                         capture_output=True, text=True).stdout
    rss, heap = out.split()[-2:]
    return int(rss), int(heap)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=1_000_000)
    args = ap.parse_args()
    path = _synth.tiled_trial(args.frames, 39)
    mid = _synth.tiled_trial(100_000, 39)
    data = len(_synth.SEED) * args.frames * 3 * 8
    base, _ = peak("none", path)
    print(f"{path.name}: {args.frames} frames, {path.stat().st_size / 1e6:.0f} MB; "
          f"data kept (19 markers, float64): {data / 1e6:.0f} MB")
    print("RSS counts the pages of the memory-mapped file the reader touched (page cache, "
          "shared and reclaimable); heap is what numpy and Python allocated (tracemalloc).")
    print(f"{'step':<46} {'RSS MB':>8} {'-base':>7} {'heap MB':>8} {'heap/data':>10}")
    print(f"{'baseline: imports':<46} {base / 1e6:8.0f} {0:7.0f}")
    for step, label in (("read", "fast read, 19 seed markers"),
                        ("pipeline", "batch pipeline: read + angles + Parquet")):
        m, heap = peak(step, path)
        print(f"{label:<46} {m / 1e6:8.0f} {(m - base) / 1e6:7.0f} {heap / 1e6:8.0f} "
              f"{heap / data:10.2f}")
    m, heap = peak("ezc3d", mid)
    mid_data = len(_synth.SEED) * 65535 * 3 * 8
    print(f"{'ezc3d read_c3d, 100k-frame file (65535 read)':<46} {m / 1e6:8.0f} "
          f"{(m - base) / 1e6:7.0f} {heap / 1e6:8.0f} {heap / mid_data:10.2f}")
    print("(ezc3d's own C++ copy of the file is outside the traced heap: see RSS)")


if __name__ == "__main__":
    main()
