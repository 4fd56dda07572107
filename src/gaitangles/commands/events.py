"""``gaitangles events INPUT [--detect] [-o events.csv]``: list the gait events."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..events import detect_events, events_table, foot_events, trial_events
from ..io import read_trial
from ..io.writers import write_table
from ._shared import add_input, check_files, check_output_suffix, resolve_input, subject_kwargs


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    p = sub.add_parser(
        "events",
        help="list the foot strikes and foot offs (stored or detected)",
        description="List a trial's foot strike and foot off events as CSV with columns "
        "side (L/R), event (Foot Strike/Foot Off), frame (capture frame) and time (s from "
        "the start of the capture). By default the events stored in the file within the "
        "exported frames; --detect finds them from the markers (Zeni et al. 2008, "
        "refined by the heel's vertical velocity).",
    )
    add_input(p)
    p.add_argument("-o", "--output", type=Path, default=None,
                   help="output .csv or .parquet (CSV to stdout when omitted)")
    p.add_argument("--detect", action="store_true",
                   help="detect the events from the heel, toe and pelvis markers")
    p.add_argument("--all", action="store_true", dest="all_events",
                   help="also list stored events outside the exported frames")
    return p


def run(args: argparse.Namespace) -> int:
    path = resolve_input(args, "events")
    check_output_suffix(args.output, (".csv", ".parquet"))
    check_files(args, [("-o", args.output)])
    trial = read_trial(path, **subject_kwargs(args, path))
    if args.detect:
        events = detect_events(trial)
    else:
        events = trial_events(trial, inside=not args.all_events)
        if not events:
            import warnings

            from ..errors import CycleWarning

            outside = 0 if args.all_events else len(foot_events(trial.events))
            what = (f"no foot strike or foot off within the exported frames ({outside} "
                    "outside them: --all lists them)" if outside else
                    "no foot strike or foot off of the left or right foot stored"
                    if trial.events else "no events stored")
            warnings.warn(CycleWarning(
                f"{path}: {what}; pass --detect to find them from the markers"),
                stacklevel=2)
    write_table(events_table(events), args.output)
    return 0
