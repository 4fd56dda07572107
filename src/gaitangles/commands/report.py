"""``gaitangles report INPUT... -o report.html|.pdf|.png``: the kinematics page."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

from ..errors import GapWarning
from ..report import REPORT_SUFFIXES, kinematics_data, kinetics_png_path, write_report
from ._model import add_model_options, model_kwargs
from ._shared import (
    UsageError,
    add_body_mass,
    add_definition,
    add_plates,
    check_body_mass,
    check_files,
    check_output_suffix,
    plates_arg,
)
from .cycles import add_event_options

#: Resolutions ``--dpi`` accepts: 600 dpi is a 5000 x 5100 pixel page (about 6 MB).
DPI_RANGE = (30, 600)


def _dpi(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not DPI_RANGE[0] <= value <= DPI_RANGE[1]:
        raise argparse.ArgumentTypeError(
            f"--dpi must be a whole number from {DPI_RANGE[0]} to {DPI_RANGE[1]} (150 is "
            f"the default, 300 print quality), got {text!r}"
        )
    return value


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    p = sub.add_parser(
        "report",
        help="the standard kinematics page (HTML, PDF or PNG)",
        description="Draw the standard kinematics page of one or more trials: rows pelvis "
        "(with --definition nexus, the default), hip, knee, ankle, foot progression "
        "(nexus); columns sagittal, frontal, transverse; mean +- 1 SD over all cycles of "
        "all trials, left red and right green (Vicon's colours), a vertical line at the "
        "mean foot off. The .html is one self-contained file that opens offline.",
    )
    p.add_argument("inputs", nargs="*", type=Path, metavar="INPUT",
                   help=".c3d or Nexus .csv trials (their cycles are pooled)")
    p.add_argument("--example", action="store_true",
                   help="use the real Nexus 2.10 trial shipped with gaitangles")
    p.add_argument("-o", "--output", type=Path, required=True,
                   help="report.html, report.pdf or report.png")
    p.add_argument("--normative", type=Path, default=None, metavar="FILE",
                   help="normative band CSV: percent, <Angle>_mean, <Angle>_sd "
                   "(e.g. a 'cycles --summary' file); see docs/cycles.md")
    p.add_argument("--title", default="Lower-limb kinematics (Plug-in Gait)",
                   help="page title")
    p.add_argument("--dpi", type=_dpi, default=150,
                   help=f"resolution of a .png, {DPI_RANGE[0]}..{DPI_RANGE[1]} (default 150)")
    p.add_argument("--kinetics", action="store_true",
                   help="add the kinetics page: hip, knee, ankle moments and powers, vertical "
                   "and fore-aft ground reaction (PDF page 2, HTML second section, PNG "
                   "<output>_kinetics.png); see docs/kinetics.md")
    add_plates(p, with_kinetics=True)
    add_body_mass(p, with_kinetics=True)
    add_event_options(p)
    add_definition(p, default="nexus")
    add_model_options(p)
    return p


def _once(inputs: list[Path]) -> list[Path]:
    """Each file once (same inode: a second spelling, a link), with a warning."""
    from ..errors import GaitAnglesWarning
    from ._shared import file_identity

    seen: dict[tuple[object, ...], Path] = {}
    out = []
    for p in inputs:
        ident = file_identity(p)
        if ident in seen:
            warnings.warn(GaitAnglesWarning(
                f"{p}: given twice (the same file as {seen[ident]}); its cycles are "
                "counted once"), stacklevel=2)
            continue
        seen[ident] = p
        out.append(p)
    return out


def run(args: argparse.Namespace) -> int:
    from .. import example_path

    inputs = list(args.inputs) + ([example_path()] if args.example else [])
    if not inputs:
        raise UsageError(
            "gaitangles report: no input file given; name one or more .c3d/.csv trials "
            "or use --example"
        )
    check_output_suffix(args.output, REPORT_SUFFIXES)
    check_body_mass(args, "report")
    plates = plates_arg(args, "report")  # every trial's
    kpng = (kinetics_png_path(args.output)
            if args.kinetics and args.output.suffix.lower() == ".png" else None)
    check_files(args, [("-o", args.output), ("-o (kinetics page)", kpng)])
    inputs = _once(inputs)
    if args.events is not None and len(inputs) > 1:
        raise UsageError(
            f"gaitangles report: --events {args.events} gives the events of one trial but "
            f"{len(inputs)} inputs were given; report one trial with --events, or use the "
            "stored events / --detect-events"
        )
    if args.normative is not None and not args.normative.is_file():
        raise FileNotFoundError(2, "normative file not found", str(args.normative))
    data = kinematics_data(
        inputs,
        definition=args.definition,
        detect_events=args.detect_events,
        events_files=[args.events] * len(inputs) if args.events is not None else None,
        model=model_kwargs(args),
        skip_without_cycles=len(inputs) > 1,
        gait_params=True,
        kinetics=args.kinetics,
        plates=plates,
        body_mass=args.body_mass,
    )
    for d in data:
        if d.gappy():
            warnings.warn(GapWarning(
                f"{d.name}: cycles with missing angle samples (kept; the mean uses the "
                f"cycles that have a value): {', '.join(d.gappy())}"), stacklevel=1)
    write_report(data, args.output, normative=args.normative, definition=args.definition,
                 title=args.title, dpi=args.dpi, kinetics=args.kinetics)
    return 0
