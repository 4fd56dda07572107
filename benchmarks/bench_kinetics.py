"""Throughput of Plug-in Gait kinetics and of the gait parameters, as ratios to the angles.

Usage::

    python benchmarks/bench_kinetics.py [--frames real 10000 100000] [--repeat 5] [--cpu]
        [--no-kinetics] [--parts] [--accelerations]

The input is the shipped real trial (gaitangles.example_path(): 4 force plates, 1000 Hz
analogs) with its markers and analog samples tiled to n frames (``real``: the trial's own
length, 337 frames, untiled). Kinetics get the trial
without events (so every frame is computed); the gait parameters get the events tiled
with the markers and ``all_cycles=True`` (every cycle of the tiled trial). The baseline,
in the same process on the same trial, is the nexus angle computation
(``compute_angles(trial, "nexus")``). The three are timed in turn, ``--repeat`` rounds,
best of each; the ratio is the time over the angles' time (issue 12 asks for kinetics
<= 3; issue 15 item 5 for kinetics, gait parameters and gap filling to keep the figures:
gap filling's ratio is ``bench_fill.py``'s). The gait cycles of the tiled events
(``gait_cycles``: the split and the stride checks that ``cycles`` and ``report`` run) are
timed too. The last lines give each ratio's growth from the smallest to the largest
``--frames``: a ratio that stays flat grows as the angles do, linearly (the per-event steps
were O(n_events^2) until issue 15 item 5: 0.73 at 10^4 frames, 3.95 at 10^5).
``--no-kinetics`` leaves the kinetics out (the slowest row). ``--parts`` adds two of the
kinetics' steps as rows of their own: the force plates' ground reactions
(``plate_reactions``) and the plate assignment (``assign_contacts``, on those reactions and
the ankle centres, computed once beforehand). ``--accelerations`` adds kinetics with the
two other ways of differentiating the centres of mass (``acceleration="five-point"`` and
``"quintic-spline"``): faster at length, but off Nexus by up to 0.9 and 3.9 of an output's
range on the validation files (docs/validation-kinetics.md), so not an option of the
commands; their difference from the default row is the cost of the GCV searches.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
from _common import machine

import gaitangles as ga
from gaitangles.cycles import gait_cycles
from gaitangles.events import trial_events
from gaitangles.gait_params import gait_parameters
from gaitangles.kinetics import _model_foot_scale, compute_kinetics
from gaitangles.kinetics.assign import assign_contacts
from gaitangles.kinetics.dynamics import leg_geometry
from gaitangles.kinetics.forceplate import plate_reactions
from gaitangles.pipeline import compute_angles


def tiled_trial(n: int, events: bool = False) -> ga.Trial:
    t = ga.read_trial(ga.example_path(), analogs=True)
    reps = -(-n // t.n_frames)
    markers = {k: np.ascontiguousarray(np.tile(v, (reps, 1))[:n]) for k, v in t.markers.items()}
    spf = int(round(t.analog_rate / t.rate))
    assert t.analogs is not None
    analogs = np.ascontiguousarray(np.tile(t.analogs, (reps, 1))[: n * spf])
    tiled = ()
    if events:
        tiled = tuple(
            dataclasses.replace(e, frame=e.frame + k * t.n_frames,
                                time=e.time + k * t.n_frames / t.rate)
            for k in range(reps) for e in t.events
            if e.frame + k * t.n_frames < t.first_frame + n)
    return t.with_changes(markers=markers, analogs=analogs, n_frames=n, outputs={},
                          output_types={}, events=tiled)


def interleaved(fns: dict[str, Callable[[], Any]], repeat: int,
                cpu: bool = False) -> dict[str, float]:
    """Best wall-clock seconds of each function, timed in turn ``repeat`` rounds (after
    one warm-up round), so that a busy machine slows all of them alike. ``cpu``: the
    median of the rounds' process CPU seconds instead (steadier on a loaded machine,
    whose waits for a core it does not count)."""
    clock = time.process_time if cpu else time.perf_counter
    times: dict[str, list[float]] = {name: [] for name in fns}
    for k in range(repeat + 1):
        for name, fn in fns.items():
            t0 = clock()
            fn()
            if k:
                times[name].append(clock() - t0)
    pick = np.median if cpu else min
    return {name: float(pick(v)) for name, v in times.items()}


def _parts(t: ga.Trial) -> dict[str, Callable[[], Any]]:
    """plate_reactions and assign_contacts on the trial, as compute_kinetics calls them
    (the assignment's inputs computed once here)."""
    assert t.analogs is not None

    def reactions() -> Any:
        return plate_reactions(t.force_plates, t.analogs, t.analog_rate, t.rate,
                               t.n_frames, limits=t.analog_limits, units=t.analog_units)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        done = reactions()
    ajc = {s: leg_geometry(t.markers, s, _model_foot_scale(t, s))["ajc"] for s in "LR"}
    return {"  plate reactions": reactions,
            "  plate assignment": lambda: assign_contacts(done, t.markers, ajc)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", nargs="+", default=["real", "10000", "100000"],
                    help="frame counts, or 'real' for the shipped trial's own length")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-kinetics", action="store_true", help="leave the kinetics out")
    ap.add_argument("--parts", action="store_true",
                    help="time plate_reactions and assign_contacts as rows of their own")
    ap.add_argument("--accelerations", action="store_true",
                    help="also time kinetics with acceleration='five-point' and "
                    "'quintic-spline' (what the default's GCV searches cost)")
    ap.add_argument("--cpu", action="store_true",
                    help="median process CPU time of the rounds instead of the best wall time")
    args = ap.parse_args()
    print(f"machine: {machine()}")
    print(f"{'frames':>9} {'computation':<28} {'ms':>9} {'frames/s':>11} {'ratio':>7}")
    ratios: dict[int, dict[str, float]] = {}
    own = ga.read_trial(ga.example_path()).n_frames
    for item in args.frames:
        n = own if item == "real" else int(item)
        trial = tiled_trial(n)
        walked = tiled_trial(n, events=True)
        fns: dict[str, Callable[[], Any]] = {
            "angles (nexus, baseline)": lambda t=trial: compute_angles(t, "nexus"),
            "kinetics": lambda t=trial: compute_kinetics(t),
            "gait parameters (all cycles)": lambda t=walked: gait_parameters(
                t, all_cycles=True),
            "gait cycles (split, checks)": lambda t=walked: gait_cycles(
                trial_events(t), warn=False),
        }
        if args.no_kinetics:
            del fns["kinetics"]
        if args.accelerations and not args.no_kinetics:
            for acc in ("five-point", "quintic-spline"):
                fns[f"kinetics, {acc}"] = (
                    lambda t=trial, a=acc: compute_kinetics(t, acceleration=a))
        if args.parts:
            fns.update(_parts(trial))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            best = interleaved(fns, args.repeat, cpu=args.cpu)
        base = best["angles (nexus, baseline)"]
        ratios[n] = {name: sec / base for name, sec in best.items()}
        for name, sec in best.items():
            print(f"{n:>9} {name:<28} {sec * 1e3:>9.1f} {n / sec:>11,.0f} "
                  f"{sec / base:>7.2f}")
    lo, hi = min(ratios), max(ratios)
    if hi > lo:
        print(f"growth of each ratio from {lo} to {hi} frames (1.00 = linear, as the angles):")
        for name in ratios[lo]:
            if name != "angles (nexus, baseline)":
                print(f"  {name:<28} {ratios[lo][name]:.2f} -> {ratios[hi][name]:.2f}: "
                      f"x{ratios[hi][name] / ratios[lo][name]:.2f}")


if __name__ == "__main__":
    main()
