"""One trial end to end (read, 18 angles, write Parquet) vs bare reads, same process.

    python benchmarks/bench_pipeline.py [--frames 100000] [--points 39] [--profile]

Baseline (1.00x): the read bound (the POINT block copied out of a memory map). Rows:
the bare ezc3d read, the fast read of the 19 seed markers, the seed angles, the frame
table, the Parquet write, and the whole pipeline as ``gaitangles batch`` runs it per
trial (``gaitangles.batch.process_chunk`` of one trial). ``--profile`` prints the top of
a cProfile of the pipeline.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import tempfile
from pathlib import Path

import _synth
from _timing import best_of, row
from bench_read import block_copy

from gaitangles.batch import _to_arrow, _write_part, frame_columns, process_chunk
from gaitangles.io.c3d import read_c3d
from gaitangles.io.c3d_fast import read_c3d_fast
from gaitangles.pipeline import angle_table, compute_angles


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=100_000)
    ap.add_argument("--points", type=int, default=39)
    ap.add_argument("--profile", action="store_true")
    args = ap.parse_args()
    path = (_synth.gaitangles.example_path() if args.frames == 337 and args.points == 191
            else _synth.tiled_trial(args.frames, args.points))
    trial = read_c3d_fast(path, labels=_synth.SEED)
    n = trial.n_frames
    print(f"{path.name}: {n} frames, {path.stat().st_size / 1e6:.1f} MB")
    base = best_of(lambda: block_copy(path))
    print(row("bound: copy POINT block (f32, all points)", base, n, base))
    ez_n = read_c3d(path).n_frames
    t = best_of(lambda: read_c3d(path), repeat=2)
    print(row(f"bare ezc3d read ({ez_n} frames)", t, ez_n, base * ez_n / n))
    t_read = best_of(lambda: read_c3d_fast(path, labels=_synth.SEED))
    print(row("fast read (19 seed markers)", t_read, n, base))
    t_ang = best_of(lambda: compute_angles(trial))
    print(row("18 seed angles (compute_angles)", t_ang, n, base))
    angles = compute_angles(trial)
    t_tab = best_of(lambda: angle_table(trial, angles))
    print(row("frame table (angle_table)", t_tab, n, base))
    table = angle_table(trial, angles)
    frames = {"trial": "t.c3d", **{c: table[c] for c in frame_columns("seed")[1:]}}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        t_w = best_of(lambda: _write_part(
            _to_arrow([frames], frame_columns("seed"), "seed", ["t.c3d"], False),
            out / "p.parquet"))
        print(row("Arrow table + Parquet write (lz4)", t_w, n, base))
        chunk = [(str(path), path.name)]
        runs = iter(range(100))  # a fresh dataset each run: replacing a part costs an unlink
        t_all = best_of(lambda: process_chunk(chunk, str(out / f"ds{next(runs)}")), repeat=3)
        print(row("pipeline: read + angles + write (1 trial)", t_all, n, base))
        print(f"sum of the parts: {(t_read + t_ang + t_tab + t_w) / base:.2f}x the bound; "
              f"reading is {t_read / t_all:.0%} of the pipeline, angles "
              f"{t_ang / t_all:.0%}, table + write {(t_tab + t_w) / t_all:.0%}")
        if args.profile:
            prof = cProfile.Profile()
            prof.enable()
            process_chunk(chunk, str(out / "ds2"))
            prof.disable()
            pstats.Stats(prof).sort_stats("tottime").print_stats(15)


if __name__ == "__main__":
    main()
