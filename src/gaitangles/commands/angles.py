"""``gaitangles angles INPUT [-o OUT.csv|.parquet]``."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np

from ..errors import GapWarning
from ..io import read_trial
from ..io.writers import TABLE_SUFFIXES, write_table
from ..pipeline import angle_table, compute_angles
from ._shared import add_definition, add_input, check_output_suffix, resolve_input


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    p = sub.add_parser(
        "angles",
        help="compute the 18 lower-limb joint angles",
        description="Compute the 18 lower-limb joint angles of a trial and write them as "
        "CSV (default: to stdout) or Parquet.",
    )
    add_input(p)
    p.add_argument("-o", "--output", type=Path, default=None,
                   help="output file (.csv or .parquet); CSV to stdout when omitted")
    add_definition(p)
    p.add_argument("--allow-truncated", action="store_true",
                   help="use the complete frames of a C3D cut short")
    return p


def run(args: argparse.Namespace) -> int:
    path = resolve_input(args, "angles")
    check_output_suffix(args.output, TABLE_SUFFIXES)
    kwargs = {"allow_truncated": True} if args.allow_truncated else {}
    trial = read_trial(path, **kwargs)
    angles = compute_angles(trial, args.definition)
    table = angle_table(trial, angles)
    bad = {k: int(np.isnan(v).any(axis=1).sum()) for k, v in angles.items()}
    bad = {k: v for k, v in bad.items() if v}
    if bad:
        warnings.warn(
            GapWarning(
                f"{path}: frames without a value (missing markers): "
                + ", ".join(f"{k} {v}/{trial.n_frames}" for k, v in bad.items())
            ),
            stacklevel=1,
        )
    write_table(table, args.output)
    return 0
