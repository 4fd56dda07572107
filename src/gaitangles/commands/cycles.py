"""``gaitangles cycles INPUT -o cycles.csv|.parquet [--summary [FILE]]``."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

from ..analysis import analyse
from ..cycles import add_kinetic_columns, cycle_table, gait_cycles, summary_table
from ..errors import EventError, GapWarning
from ..events import check_events, gait_events
from ..io import read_trial
from ..io.writers import write_table
from ._model import add_model_options, body_mass_of, model_kwargs, static_prefix
from ._shared import (
    add_body_mass,
    add_definition,
    add_input,
    add_plates,
    check_body_mass,
    check_files,
    check_output_suffix,
    plates_arg,
    resolve_input,
    subject_kwargs,
)


def add_event_options(p: argparse.ArgumentParser) -> None:
    """``--detect-events`` and ``--events FILE`` (shared with ``report``)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--detect-events", action="store_true",
                   help="detect the gait events from the markers instead of using the "
                   "file's (Zeni et al. 2008 + heel stop; see docs/cycles.md)")
    g.add_argument("--events", type=Path, default=None, metavar="FILE",
                   help="read the events from a CSV with columns side,event,frame[,time] "
                   "(as written by 'gaitangles events -o')")


def summary_path(output: Path, summary: str | None) -> Path | None:
    """Where ``--summary`` writes: its argument, or ``<output stem>_summary<suffix>``."""
    if summary is None:
        return None
    if summary == "":
        return output.with_name(f"{output.stem}_summary{output.suffix}")
    return Path(summary)


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    p = sub.add_parser(
        "cycles",
        help="time-normalised gait cycles (long table) and their mean/SD",
        description="Split a trial into gait cycles (foot strike to the next foot strike of "
        "the same side), time-normalise each angle to 0..100 % (101 points, linear "
        "interpolation on frame times) and write a long table: side, cycle, percent, the "
        "nine angles of that side (plus pelvis and foot progression with --definition "
        "nexus, the default), foot_off, start_frame, end_frame, gaps, trial. A cycle whose "
        "events are not one plausible stride is left out with a warning.",
    )
    add_input(p)
    p.add_argument("-o", "--output", type=Path, required=True,
                   help="output .csv or .parquet")
    p.add_argument("--summary", nargs="?", const="", default=None, metavar="FILE",
                   help="also write mean and SD per percent and side (default file: "
                   "<output>_summary.csv/.parquet beside the output)")
    add_event_options(p)
    add_definition(p, default="nexus")
    add_model_options(p)
    p.add_argument("--kinetics", action="store_true",
                   help="add the kinetic columns of 'gaitangles kinetics' (without the side "
                   "prefix: GroundReactionForceX ... HipPower) normalised over each cycle")
    add_plates(p, with_kinetics=True)
    add_body_mass(p, with_kinetics=True)
    return p


def run(args: argparse.Namespace) -> int:
    if args.input is None and not args.example and args.summary:
        from ._shared import UsageError

        # ``cycles -o c.csv --summary walk.c3d``: the optional FILE of --summary took it
        raise UsageError(
            f"gaitangles cycles: no input file given: --summary took {args.summary} as its "
            "own output file; put the INPUT before --summary, or give --summary=FILE"
        )
    path = resolve_input(args, "cycles")
    check_body_mass(args, "cycles")
    plates = plates_arg(args, "cycles")
    allowed = (".csv", ".parquet")
    check_output_suffix(args.output, allowed)
    spath = summary_path(args.output, args.summary)
    check_output_suffix(spath, allowed)
    check_files(args, [("-o", args.output), ("--summary", spath)])
    trial = read_trial(path, analogs=bool(getattr(args, "kinetics", False))
                       and path.suffix.lower() == ".c3d",  # a CSV: the kinetics say why not
                       **subject_kwargs(args, path))
    events, source = gait_events(trial, detect=args.detect_events, events_file=args.events)
    check_events(trial, events, source)
    cycles = gait_cycles(events, name=str(path))
    if not cycles:
        raise EventError(
            f"{path}: no plausible gait cycle ({source}): every cycle failed the event "
            "checks (see the warning); correct the events, or give them with --events FILE"
        )
    res = analyse(trial, args.definition, gap_warning=False, **model_kwargs(args),
                  **static_prefix(args))
    body_mass = (body_mass_of(trial, args, res.static)  # the trial as read: its PROCESSING
                 if getattr(args, "kinetics", False) else None)
    trial = res.trial
    table = cycle_table(trial, res.angles, cycles)
    if getattr(args, "kinetics", False):
        add_kinetic_columns(table, trial, cycles, plates, body_mass=body_mass)
    flags = zip(table["side"], table["cycle"], table["gaps"], strict=True)
    gappy = sorted({f"{s}{c}" for s, c, g in flags if g})
    if gappy:
        warnings.warn(GapWarning(
            f"{path}: cycles with missing angle samples (kept, flagged in column 'gaps'): "
            + ", ".join(gappy)), stacklevel=1)
    # everything is computed before the first file is written, so a failure cannot leave
    # a new cycles file beside an old summary
    summary = summary_table(table) if spath is not None else None
    write_table(table, args.output)
    if spath is not None and summary is not None:
        write_table(summary, spath)
    return 0
