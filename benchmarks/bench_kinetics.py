"""Throughput of Plug-in Gait kinetics, as a ratio to the angle computation.

Usage::

    python benchmarks/bench_kinetics.py [--frames 10000 100000] [--repeat 3]

The input is the shipped real trial (gaitangles.example_path(): 4 force plates, 1000 Hz
analogs) with its markers and analog samples tiled to n frames (events dropped, so every
frame is computed). The baseline, in the same process on the same trial, is the nexus
angle computation (``compute_angles(trial, "nexus")``); the ratio is kinetics time over
angle time (issue 12 asks for no more than 3).
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np
from _common import machine
from _timing import best_of

import gaitangles as ga
from gaitangles.kinetics import compute_kinetics
from gaitangles.pipeline import compute_angles


def tiled_trial(n: int) -> ga.Trial:
    t = ga.read_trial(ga.example_path(), analogs=True)
    reps = -(-n // t.n_frames)
    markers = {k: np.ascontiguousarray(np.tile(v, (reps, 1))[:n]) for k, v in t.markers.items()}
    spf = int(round(t.analog_rate / t.rate))
    assert t.analogs is not None
    analogs = np.ascontiguousarray(np.tile(t.analogs, (reps, 1))[: n * spf])
    return t.with_changes(markers=markers, analogs=analogs, n_frames=n, outputs={},
                          output_types={}, events=())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, nargs="+", default=[10_000, 100_000])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"machine: {machine()}")
    print(f"{'frames':>9} {'kinetics frames/s':>18} {'angles frames/s':>16} {'ratio':>7}")
    for n in args.frames:
        trial = tiled_trial(n)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t_kin = best_of(lambda trial=trial: compute_kinetics(trial), args.repeat)
            t_ang = best_of(lambda trial=trial: compute_angles(trial, "nexus"), args.repeat)
        print(f"{n:>9} {n / t_kin:>18,.0f} {n / t_ang:>16,.0f} {t_kin / t_ang:>7.2f}")


if __name__ == "__main__":
    main()
