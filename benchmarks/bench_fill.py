"""Gap filling and filtering of a long trial, against the angle computation.

Usage::

    python benchmarks/bench_fill.py [--frames 100000 ...] [--missing 0.1] [--repeat 1]
                                    [--fill-only]

The input is the shipped real trial's physical markers (test_small.c3d, 33 markers,
100 Hz) tiled to ``--frames`` frames, with ``--missing`` of the samples of every marker
cut out in gaps of 1 to 20 frames at random places (seeded). Timed in the same process:
``fill_markers`` (auto, max gap 20), ``filter_markers`` with butterworth:6 and with
woltring:10, and the baseline, the Plug-in Gait model and the 30 Nexus angles on the
complete tiled trial (``apply_model`` + ``compute_angles(..., "nexus")``). Each line gives
frames/s and the time as a multiple of the baseline's. With several ``--frames`` (e.g.
``--frames 10000 100000 --fill-only``) the last line gives the fill ratio's growth from the
smallest to the largest: flat means the fill is linear in the number of gaps, as the
angles are in frames (``--fill-only`` leaves the filters out).
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np
from _common import machine, tile_markers
from _timing import best_of, row

import gaitangles as ga
from gaitangles.pipeline import compute_angles
from gaitangles.plugin_gait import apply_model, calibrate_with_sources
from gaitangles.preprocess.fill import fill_markers, physical_labels
from gaitangles.preprocess.filters import FilterSpec, filter_markers


def cut_gaps(markers: dict[str, np.ndarray], fraction: float, seed: int = 14) -> dict:
    rng = np.random.default_rng(seed)
    out = {}
    for k, x in markers.items():
        y = x.copy()
        n = len(y)
        missing = 0
        while missing < fraction * n:
            length = int(rng.integers(1, 21))
            start = int(rng.integers(1, n - length - 1))
            was = np.isnan(y[start : start + length, 0]).sum()
            y[start : start + length] = np.nan
            missing += length - was
        out[k] = y
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, nargs="+", default=[100_000])
    ap.add_argument("--missing", type=float, default=0.1)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--fill-only", action="store_true", help="leave the filters out")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    import scipy.interpolate  # noqa: F401  (imports are not what is timed)
    import scipy.linalg  # noqa: F401
    import scipy.optimize  # noqa: F401
    import scipy.signal  # noqa: F401

    trial = ga.read_trial(ga.example_path())
    labels = physical_labels(trial.markers)
    subject = calibrate_with_sources(dynamic=trial)
    print(f"machine: {machine()}")
    ratios: dict[int, float] = {}
    for n in args.frames:
        full = tile_markers(trial.markers, labels, n)
        gapped = cut_gaps(full, args.missing)
        frac = np.mean([np.isnan(v[:, 0]).mean() for v in gapped.values()])
        long = trial.with_changes(markers=full, n_frames=n, outputs={}, output_types={})
        print(f"{n} frames, {len(labels)} markers, {frac:.1%} of the samples missing")

        t_base = best_of(lambda long=long: compute_angles(apply_model(long, subject), "nexus"),
                         args.repeat, warmup=0)
        print(row("model + 30 Nexus angles (baseline)", t_base, n, t_base))
        t = best_of(lambda g=gapped: fill_markers(g, rate=100.0, max_gap=20, warn=False),
                    args.repeat, warmup=0)
        ratios[n] = t / t_base
        filled, report = fill_markers(gapped, rate=100.0, max_gap=20, warn=False)
        print(row(f"fill auto, max gap 20 ({len(report)} gaps)", t, n, t_base))
        if args.fill_only:
            continue
        for spec in (FilterSpec("butterworth", 6.0), FilterSpec("woltring", 10.0)):
            t = best_of(lambda spec=spec, f=filled: filter_markers(f, spec, rate=100.0),
                        args.repeat, warmup=0)
            print(row(f"filter {spec} (after the fill)", t, n, t_base))
    lo, hi = min(ratios), max(ratios)
    if hi > lo:
        print(f"fill ratio {ratios[lo]:.3g} at {lo} frames, {ratios[hi]:.3g} at {hi}: "
              f"x{ratios[hi] / ratios[lo]:.2f} (1.00 = linear, as the angles)")


if __name__ == "__main__":
    main()
