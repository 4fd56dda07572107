"""Throughput of the 18-angle computation (seed definition), against a plain numpy pass.

Usage::

    python benchmarks/bench_angles.py [--frames 1000 100000 1000000] [--repeat 5]

The input is the shipped real trial (gaitangles.example_path()) tiled to n frames. The
baseline, run in the same process on the same arrays, is one plain numpy pass that reads
every input coordinate once (the sum of the 19 marker arrays): the ratio says how many
such memory passes the angles cost, which is stable on a noisy machine where frames/s is
not.
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import machine, tile_markers
from _timing import best_of

import gaitangles as ga
from gaitangles.angles import SEED_MARKERS, seed_angles


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, nargs="+", default=[1000, 100_000, 1_000_000])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    trial = ga.read_trial(ga.example_path())
    labels = sorted({m for segment in SEED_MARKERS.values() for m in segment})
    print(f"machine: {machine()}")
    print(f"{'frames':>9} {'angles frames/s':>16} {'baseline frames/s':>18} {'ratio':>7}")
    for n in args.frames:
        m = tile_markers(trial.markers, labels, n)

        def baseline(n: int = n, m: dict = m) -> np.ndarray:
            acc = np.zeros((n, 3))
            for k in labels:
                acc += m[k]
            return acc

        t_base = best_of(baseline, args.repeat)
        t_ang = best_of(lambda m=m: seed_angles(m), args.repeat)
        print(f"{n:>9} {n / t_ang:>16,.0f} {n / t_base:>18,.0f} {t_ang / t_base:>7.1f}")


if __name__ == "__main__":
    main()
