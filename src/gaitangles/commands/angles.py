"""``gaitangles angles INPUT [-o OUT.csv|.parquet]``."""

from __future__ import annotations

import argparse

from ._model import add_model_options, model_kwargs
from ._output import add_output_options, check_output, write_angles_output
from ._preprocess import add_fill_options, check_fill_flags, fill_kwargs, report_fill
from ._shared import add_definition, add_input, check_files, resolve_input


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    p = sub.add_parser(
        "angles",
        help="compute the 18 lower-limb joint angles",
        description="Compute the 18 lower-limb joint angles of a trial and write them as "
        "CSV (default: to stdout) or Parquet.",
    )
    add_input(p)
    add_output_options(p)
    add_definition(p)
    add_model_options(p)
    add_fill_options(p)
    p.add_argument(
        "--allow-truncated",
        action="store_true",
        help="use the complete frames of a C3D cut short (the rest is reported)",
    )
    return p


def run(args: argparse.Namespace) -> int:
    from ..analysis import analyse

    path = resolve_input(args, "angles")
    check_output(args)
    check_files(args, [("-o", args.output),
                       ("--fill-report", getattr(args, "fill_report", None))])
    check_fill_flags(args)
    res = analyse(path, args.definition, allow_truncated=args.allow_truncated,
                  subject_prefix=getattr(args, "subject_prefix", None),
                  **fill_kwargs(args), **model_kwargs(args))
    report_fill(res.trial, res.fill_report, args)
    write_angles_output(args, res.trial, res.angles, res.table())
    return 0
