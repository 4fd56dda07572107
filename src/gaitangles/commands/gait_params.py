"""``gaitangles gait-params INPUT [--events FILE | --detect-events] [--all-cycles] [--json]``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ._shared import add_input, check_files, check_output_suffix, resolve_input, subject_kwargs

#: This command's option for each library parameter an error names (``hint_params``).
FLAG_HINTS = {"events": "use --detect-events or --events FILE",
              "foot_marker": "choose it with --foot-marker NAME"}


def add_foot_marker_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--foot-marker", default="TOE", metavar="NAME",
                   help="foot marker without side for the stride and step lengths (default "
                   "TOE, as Nexus; e.g. HEE)")


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    from .cycles import add_event_options

    p = sub.add_parser(
        "gait-params",
        help="spatiotemporal parameters per side, as Nexus computes them",
        description="Nexus's 11 gait cycle parameters per side (Cadence, Walking Speed, "
        "Stride Time, Step Time, Opposite Foot Off, Opposite Foot Contact, Foot Off, Single "
        "Support, Double Support, Stride Length, Step Length) and Step Width, from the first "
        "complete cycle of each side (every cycle with --all-cycles) and the TOE markers. "
        "Long CSV (side, parameter, value, unit) to stdout or -o; --json prints "
        "{side: {parameter: {value, unit}}}. See docs/gait-params.md.",
    )
    add_input(p)
    p.add_argument("-o", "--output", type=Path, default=None,
                   help="output .csv or .parquet (CSV to stdout when omitted)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--all-cycles", action="store_true",
                   help="every complete cycle of each side, with mean and SD rows (column "
                   "'cycle'); Nexus uses only the first")
    p.add_argument("--support-unit", choices=("s", "%"), default=None,
                   help="unit of Single Support and Double Support: s, or %% of the stride "
                   "time (default: the unit of the file's ANALYSIS group, else s)")
    add_foot_marker_option(p)
    add_event_options(p)
    return p


def run(args: argparse.Namespace) -> int:
    from ..events import gait_events
    from ..gait_params import gait_parameters, parameters_json, parameters_table
    from ..io import read_trial
    from ..io.writers import TABLE_SUFFIXES, write_table

    path = resolve_input(args, "gait-params")
    check_output_suffix(args.output, TABLE_SUFFIXES)
    check_files(args, [("-o", args.output)])
    trial = read_trial(path, **subject_kwargs(args, path))
    events, _ = gait_events(trial, detect=args.detect_events, events_file=args.events)
    result = gait_parameters(trial, events, foot_marker=args.foot_marker,
                             support_unit=args.support_unit, all_cycles=args.all_cycles)
    if args.json:
        print(json.dumps(parameters_json(result, all_cycles=args.all_cycles), indent=2))
    if args.output is not None or not args.json:
        write_table(parameters_table(result, all_cycles=args.all_cycles), args.output)
    return 0
