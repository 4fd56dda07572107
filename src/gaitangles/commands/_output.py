"""Output options of ``angles`` (and other commands that write an angle table)."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..io.writers import TABLE_SUFFIXES, write_table
from ..trial import Trial
from ._shared import check_output_suffix

OUTPUT_SUFFIXES = TABLE_SUFFIXES


def add_output_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        default=None,
        help="output file (.csv or .parquet); CSV to stdout when omitted",
    )


def check_output(args: argparse.Namespace) -> None:
    """Fail on a bad output name before any work is done."""
    check_output_suffix(args.output, OUTPUT_SUFFIXES)


def write_angles_output(
    args: argparse.Namespace,
    trial: Trial,
    angles: Mapping[str, NDArray[np.float64]],
    table: Mapping[str, NDArray[np.generic]],
) -> None:
    """Write the angle table where ``args.output`` says (atomic)."""
    write_table(table, args.output)
