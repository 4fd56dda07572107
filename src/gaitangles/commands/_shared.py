"""Argument helpers shared by several commands."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import UnsupportedFormatError

__all__ = ["add_input", "add_definition", "check_output_suffix"]


def add_input(p: argparse.ArgumentParser, *, example: bool = True) -> None:
    p.add_argument("input", nargs="?", type=Path, help="a .c3d or Nexus .csv trial")
    if example:
        p.add_argument(
            "--example",
            action="store_true",
            help="use the real Nexus 2.10 trial shipped with gaitangles",
        )


def resolve_input(args: argparse.Namespace, parser_name: str) -> Path:
    from .. import example_path

    if getattr(args, "example", False):
        return example_path()
    if args.input is None:
        raise UnsupportedFormatError(
            f"gaitangles {parser_name}: no input file given; name a .c3d or .csv trial "
            "or use --example"
        )
    return Path(args.input)


def add_definition(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--definition",
        choices=("seed", "nexus"),
        default="seed",
        help="seed: the assignment's formulas (default); nexus: what Vicon Nexus writes",
    )


def check_output_suffix(path: Path | None, allowed: tuple[str, ...]) -> None:
    if path is not None and path.suffix.lower() not in allowed:
        raise UnsupportedFormatError(
            f"{path}: unsupported output type '{path.suffix}'; use one of {', '.join(allowed)}"
        )
