"""``gaitangles scores INPUT... --normative FILE [--json] [-o OUT.csv]``: GVS, GPS, GDI*."""

from __future__ import annotations

import argparse
import json
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..trial import Trial
from ._model import add_model_options, model_kwargs
from ._shared import UsageError, check_files, check_output_suffix

#: This command's option for each library parameter an error names (``hint_params``).
FLAG_HINTS = {"events": "use --detect-events or --events FILE",
              "normative": "build one with 'gaitangles normative TRIALS... -o norm.csv'"}


def _constants(text: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected A,B (two numbers, e.g. 1.677,0.263), got {text!r}") from None
    if not b > 0:
        raise argparse.ArgumentTypeError(f"B must be positive, got {b}")
    return a, b


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    from .cycles import add_event_options

    p = sub.add_parser(
        "scores",
        help="gait scores: GVS, GPS (Baker 2009) and GDI* against a normative file",
        description="Gait Variable Scores per variable and side, Gait Profile Score per side "
        "and overall (Baker et al. 2009: 9 variables per side, 15 overall, 51 points, RMS) "
        "and GDI* (100 - 10 (ln GPS - A) / B), each per cycle (nexus definition) and then "
        "averaged over the side's cycles of all trials. See docs/gait-params.md.",
    )
    p.add_argument("inputs", nargs="+", type=Path, metavar="INPUT",
                   help=".c3d or Nexus .csv trials (their cycles are pooled)")
    p.add_argument("--normative", type=Path, required=True, metavar="FILE",
                   help="normative CSV (percent, <Variable>_mean, <Variable>_sd; a "
                   "'cycles --summary' or 'gaitangles normative' file)")
    p.add_argument("--gdi-constants", type=_constants, default=None, metavar="A,B",
                   help="GDI* scaling: mean and SD of ln GPS over the controls (default: "
                   "the normative file's sidecar JSON; Gillette's: 1.677,0.263)")
    p.add_argument("--json", action="store_true", help="print the scores as JSON")
    p.add_argument("-o", "--output", type=Path, default=None,
                   help="long table .csv or .parquet: score, side, variable, value, unit, "
                   "n_cycles (CSV to stdout when neither -o nor --json)")
    add_event_options(p)
    add_model_options(p)
    return p


def run(args: argparse.Namespace) -> int:
    from ..cycles import concat_tables
    from ..errors import GaitParameterWarning
    from ..io import read_trial
    from ..io.writers import TABLE_SUFFIXES, write_table
    from ..plotting import read_normative
    from ..scores import (
        gait_scores,
        normative_means,
        read_normative_meta,
        scores_json,
        scores_table,
    )

    check_output_suffix(args.output, TABLE_SUFFIXES)
    check_files(args, [("-o", args.output)])
    if args.events is not None and len(args.inputs) > 1:
        raise UsageError("gaitangles scores: --events gives the events of one trial; use "
                         "the stored events or --detect-events for several")
    if not args.normative.is_file():
        raise FileNotFoundError(2, "normative file not found", str(args.normative))
    norm = read_normative(args.normative)
    normative_means(norm, str(args.normative))  # fail before any trial is read
    constants = args.gdi_constants
    if constants is None:
        c = read_normative_meta(args.normative).get("gdi_constants") or {}
        if c.get("A") is not None and c.get("B") is not None and c["B"] > 0:
            constants = (float(c["A"]), float(c["B"]))
        else:
            warnings.warn(GaitParameterWarning(
                f"{args.normative}: no GDI* scaling constants (no sidecar "
                f"{args.normative.with_suffix('.json').name} with gdi_constants, or fewer "
                "than 2 control cycles); GDI* is not computed: pass --gdi-constants A,B"),
                stacklevel=1)
    trials = [read_trial(p) for p in args.inputs]
    data, turning, _ = gait_cycle_data(trials, args)
    table = concat_tables([d.table for d in data])
    scores = gait_scores(table, norm, gdi=constants, where=str(args.normative),
                         turning=turning)
    if args.json:
        print(json.dumps(scores_json(scores), indent=2))
    if args.output is not None or not args.json:
        write_table(scores_table(scores), args.output)
    return 0


def gait_cycle_data(trials: Sequence[Trial], args: argparse.Namespace) -> tuple[
        list[Any], dict[str, dict[tuple[str, int], tuple[float, str]]], list[Any]]:
    """The cycle tables (nexus definition) of the trials' complete gait cycles only.

    Only the cycles :func:`gaitangles.gait_params.complete_cycles` accepts (all events, in
    walking order) are kept, the cycle set the spatiotemporal parameters use; a trial
    without one is left out with a warning (an error when none has one). The events are
    found once per trial. Also returns each kept trial's heading changes
    (:func:`gaitangles.gait_params.heading_changes`), for the turning warning.
    """
    from ..errors import EventError, GaitParameterWarning
    from ..events import gait_events
    from ..gait_params import complete_cycles, cycle_headings, heading_changes
    from ..report import kinematics_data
    from ..scores import select_cycles

    kept: list[Trial] = []
    found: list[tuple[tuple[Any, ...], str] | None] = []
    accepted = []
    problems = []
    for t in trials:
        where = str(t.source or t.name)
        events, source = gait_events(t, detect=args.detect_events, events_file=args.events)
        cycles = [c for s in ("L", "R") for c in complete_cycles(events, s, where=where)]
        if not cycles:
            problem = (f"{where}: no complete gait cycle ({source}: {len(events)} foot events; "
                       "a cycle needs two foot strikes of one side with, in this order, the "
                       "opposite foot off, the opposite foot strike and the own foot off "
                       "between them)")
            problems.append(problem)
            if len(trials) > 1:
                warnings.warn(GaitParameterWarning(f"left out: {problem}"), stacklevel=2)
            continue
        kept.append(t)
        found.append((events, source))
        accepted.append(cycles)
    if not kept:
        hint = ("use --events FILE" if args.detect_events else
                "use --detect-events or --events FILE")
        raise EventError(f"{problems[0]}; {hint}" if len(trials) == 1 else
                         f"none of the {len(trials)} trials has a complete gait cycle"
                         + ("" if args.detect_events else "; use --detect-events"))
    data = kinematics_data(kept, definition="nexus", found_events=found,
                           model=model_kwargs(args))
    turning = {}
    for d, t, cycles in zip(data, kept, accepted, strict=True):
        d.table = select_cycles(d.table, [(c.side, c.index) for c in cycles])
        turning[d.name] = heading_changes(cycle_headings(t, cycles))
    return data, turning, [f[0] for f in found if f is not None]
