"""Read speed: the mmap bound vs gaitangles' fast reader vs ezc3d, same process.

    python benchmarks/bench_read.py [--frames 100000] [--points 39] [--real]

Baseline (1.00x) is the read bound: map the file and copy its POINT block (every point,
float32 as stored) into memory -- the bytes must be touched by any reader. Times are the
best of 5 runs on a file in the page cache. ``--real`` adds every C3D of ../shared/data.
"""

from __future__ import annotations

import argparse
import glob
from pathlib import Path

import _synth
import numpy as np
from _timing import best_of, row

from gaitangles.io.c3d import read_c3d
from gaitangles.io.c3d_fast import read_c3d_fast


def block_copy(path: Path) -> np.ndarray:
    """The bound: the POINT block copied out of a memory map (float32, all points)."""
    import struct

    with open(path, "rb") as fh:
        head = fh.read(512)
    n_points, n_analog = struct.unpack("<2H", head[2:6])
    offset = (struct.unpack("<H", head[16:18])[0] - 1) * 512
    stride = 4 * n_points + n_analog
    n = (path.stat().st_size - offset) // (4 * stride)
    mm = np.memmap(path, dtype="<f4", mode="r", offset=offset, shape=(n, stride))
    return np.array(mm[:, : 4 * n_points])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=100_000)
    ap.add_argument("--points", type=int, default=39)
    ap.add_argument("--real", action="store_true")
    args = ap.parse_args()
    path = _synth.tiled_trial(args.frames, args.points)
    n = read_c3d_fast(path, labels=()).n_frames
    print(f"{path.name}: {n} frames, {args.points} points, "
          f"{path.stat().st_size / 1e6:.1f} MB")
    base = best_of(lambda: block_copy(path))
    print(row("bound: copy POINT block (f32, all points)", base, n, base))
    t = best_of(lambda: _synth.mmap_bound(path))
    print(row("bound + x,y,z to float64 (all points)", t, n, base))
    t = best_of(lambda: read_c3d_fast(path, labels=_synth.SEED))
    print(row("fast reader, the 19 seed markers", t, n, base))
    t = best_of(lambda: read_c3d_fast(path))
    print(row(f"fast reader, all {args.points} points", t, n, base))
    ez_n = read_c3d(path).n_frames
    t = best_of(lambda: read_c3d(path), repeat=2)
    print(row(f"ezc3d read_c3d (reads {ez_n} frames)", t, ez_n, base * ez_n / n))
    if args.real:
        files = sorted(glob.glob(str(_synth.REAL_DATA / "**" / "*.c3d"), recursive=True))
        frames = sum(read_c3d_fast(f, labels=()).n_frames for f in files)
        tb = best_of(lambda: [block_copy(Path(f)) for f in files], repeat=3)
        tf = best_of(lambda: [read_c3d_fast(f, labels=_synth.SEED) for f in files], repeat=3)
        ta = best_of(lambda: [read_c3d_fast(f) for f in files], repeat=3)
        te = best_of(lambda: [read_c3d(f) for f in files], repeat=1)
        print(f"\n{len(files)} real C3D files of ../shared/data, {frames} frames")
        print(row("bound: copy POINT block", tb, frames, tb))
        print(row("fast reader, the 19 seed markers", tf, frames, tb))
        print(row("fast reader, all points", ta, frames, tb))
        print(row("ezc3d read_c3d", te, frames, tb))


if __name__ == "__main__":
    main()
