"""Argument helpers shared by several commands."""

from __future__ import annotations

import argparse
import functools
import os
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..errors import GaitAnglesError
from ..trial import Trial

__all__ = ["add_input", "add_definition", "check_output_suffix", "check_files", "file_identity",
           "UsageError", "warn_seed_torsion", "subject_kwargs", "PARAMETER_FLAGS", "flag_words",
           "exit_code"]


def add_input(p: argparse.ArgumentParser, *, example: bool = True) -> None:
    p.add_argument("input", nargs="?", type=Path, help="a .c3d or Nexus .csv trial")
    if example:
        p.add_argument(
            "--example",
            action="store_true",
            help="use the real Nexus 2.10 trial shipped with gaitangles",
        )
    p.add_argument(
        "--subject-prefix", metavar="NAME", default=None,
        help="in a C3D whose labels carry several subjects (NAME:LKNE), the one to read "
        "(default: the first, with a warning naming the others)",
    )


def subject_kwargs(args: argparse.Namespace, path: Path) -> dict[str, Any]:
    """``read_trial`` keywords for the command line's ``--subject-prefix``: given for a C3D
    input; for a CSV / TRC too (read_trial refuses it, naming it), unless a ``--static``
    C3D is what it applies to."""
    prefix = getattr(args, "subject_prefix", None)
    if prefix is None:
        return {}
    static = getattr(args, "static", None)
    if path.suffix.lower() != ".c3d" and static is not None \
            and Path(static).suffix.lower() == ".c3d":
        return {}
    return {"subject_prefix": prefix}



def resolve_input(args: argparse.Namespace, parser_name: str) -> Path:
    from .. import example_path

    if getattr(args, "example", False):
        if args.input is not None:
            raise UsageError(
                f"gaitangles {parser_name}: give an INPUT file or --example, not both"
            )
        return example_path()
    if args.input is None:
        raise UsageError(
            f"gaitangles {parser_name}: no input file given; name a .c3d or .csv trial "
            "or use --example"
        )
    return Path(args.input)


class UsageError(GaitAnglesError, ValueError):
    """The command line itself is wrong (exit code 2, like argparse's own errors)."""

    exit_code = 2


def exit_code(exc: BaseException) -> int:
    """The exit code of an error: 2 for a wrong command line (a :class:`UsageError`, a
    malformed ``--subject``), else the exception's ``exit_code`` or 1 (bad data)."""
    from ..errors import FilterSpecError, PlateSpecError, SubjectUsageError

    # what the flag said is wrong
    if isinstance(exc, SubjectUsageError | FilterSpecError | PlateSpecError):
        return 2
    return int(getattr(exc, "exit_code", 1))


def add_definition(p: argparse.ArgumentParser, default: str = "seed") -> None:
    """``--definition``: the registered angle definitions (:mod:`gaitangles.registry`)."""
    from ..registry import definitions

    found = definitions()
    p.add_argument(
        "--definition",
        choices=tuple(d.name for d in found),
        default=default,
        help="; ".join(f"{d.name}: {d.summary}" if d.summary else d.name for d in found)
        + f". Default: {default}",
    )


def warn_seed_torsion(trial: Trial, definition: str) -> None:
    """With ``--definition seed``, warn once when a tibial torsion exceeds 1 deg."""
    from ..pipeline import warn_seed_torsion as warn

    warn(trial, definition)


def check_output_suffix(path: Path | None, allowed: tuple[str, ...]) -> None:
    """Refuse an output name no writer handles (a usage error, exit 2), before any work."""
    if path is not None:
        try:
            odd = path.is_dir()
        except OSError:  # a name too long...: let check_output_path name the problem
            odd = True
        if odd:
            from ..io.writers import check_output_path

            check_output_path(path)  # "is a folder", rather than "unsupported type ''"
    if path is not None and path.suffix.lower() not in allowed:
        raise UsageError(
            f"{path}: unsupported output type '{path.suffix}'; use one of {', '.join(allowed)}"
        )


#: Options whose files a command reads (``args`` attribute, flag as the user typed it).
INPUT_OPTIONS: tuple[tuple[str, str], ...] = (
    ("input", "INPUT"),
    ("inputs", "INPUT"),
    ("static", "--static"),
    ("events", "--events"),
    ("vsk", "--vsk"),
    ("mp", "--mp"),
    ("subject_file", "--subject-file"),
    ("normative", "--normative"),
)


def file_identity(path: Path) -> tuple[object, ...]:
    """What makes two paths the same file: device and inode for an existing file (a hard
    link or symbolic link to it is the same file), the resolved path for a new one."""
    try:
        st = os.stat(path)
    except OSError:
        return ("path", str(Path(os.path.abspath(path)).resolve()))
    return ("inode", st.st_dev, st.st_ino)


def command_inputs(args: argparse.Namespace) -> list[tuple[str, Path]]:
    """Every file a command's arguments name as something to read, with its flag."""
    out: list[tuple[str, Path]] = []
    if getattr(args, "example", False):
        from .. import example_path

        out.append(("--example", example_path()))
    for attr, flag in INPUT_OPTIONS:
        value = getattr(args, attr, None)
        if value is None:
            continue
        for v in value if isinstance(value, list | tuple) else [value]:
            if v is not None and str(v) != "":
                out.append((flag, Path(v)))
    return out


def check_files(
    args: argparse.Namespace,
    outputs: Sequence[tuple[str, Path | None]],
    *,
    inputs: Sequence[tuple[str, Path]] | None = None,
    folders: bool = False,
) -> None:
    """Refuse, before any work, outputs that would write over an input or each other.

    Parameters
    ----------
    args : argparse.Namespace
        The command's arguments; its input files are found by :data:`INPUT_OPTIONS`.
    outputs : sequence of (flag, path or None)
        The files the command will write (``None``: stdout / not asked for).
    inputs : sequence of (flag, path), optional
        Extra input files besides those of ``args``.
    folders : bool
        The outputs are folders (``batch``): only the same-file checks are made.

    Raises
    ------
    UsageError
        An output is the same file as an input (same inode, whatever the spelling: a hard
        link, a symbolic link, ``./x`` and ``x``), or two outputs are the same file.
    OutputError
        An output is a folder, write-protected, or in a folder that cannot be written
        (:func:`gaitangles.io.writers.check_output_path`).
    FileNotFoundError
        A file an option names to be read (``--static``, ``--events``, ``--vsk``...) does
        not exist: an error even where the option would then be ignored.
    """
    from ..io.writers import check_output_path

    name = getattr(args, "command", None) or "gaitangles"
    prog = f"gaitangles {name}" if name != "gaitangles" else name
    ins = command_inputs(args) + list(inputs or [])
    for flag, p in ins:
        if flag not in ("INPUT", "--example") and not p.exists():
            raise FileNotFoundError(
                2, f"file not found (given to {flag}); check the path", str(p))
    if folders:  # a dataset folder may sit among input folders; not on an input file
        ins = [(flag, p) for flag, p in ins if p.is_file()]
    seen_in = [(flag, p, file_identity(p)) for flag, p in ins]
    seen_out: list[tuple[str, Path, tuple[object, ...]]] = []
    for flag, out in outputs:
        if out is None:
            continue
        ident = file_identity(out)
        for in_flag, in_path, in_ident in seen_in:
            if ident == in_ident:
                what = "the input file" if in_flag == "INPUT" else f"the {in_flag} input"
                same = "" if str(in_path) == str(out) else f" ({in_path}, the same file)"
                raise UsageError(
                    f"{prog}: {flag} {out} is {what}{same}; write the result to another "
                    "name (the input is kept as recorded)"
                )
        for o_flag, o_path, o_ident in seen_out:
            if ident == o_ident:
                raise UsageError(
                    f"{prog}: {o_flag} {o_path} and {flag} {out} are the same file; give "
                    f"{flag} another name"
                )
        seen_out.append((flag, out, ident))
    if not folders:
        for _flag, out in outputs:
            if out is not None:
                check_output_path(out)


def body_mass_kg(text: str) -> float:
    """An argparse type for ``--body-mass``: a finite number of kg > 0 (else exit 2)."""
    try:
        kg = float(text)
    except ValueError:
        kg = float("nan")
    if not (kg > 0 and kg < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a body mass in kg > 0, got {text!r}")
    return kg


def add_body_mass(p: argparse._ActionsContainer, *, with_kinetics: bool = False,
                  subject_files: bool = True) -> None:
    """``--body-mass KG`` (the kinetics' ``body_mass``; ``with_kinetics``: only with
    ``--kinetics``, checked by :func:`check_body_mass`; ``subject_files``: the command has
    the model options, whose files may give the mass too)."""
    default = ("default: --subject Bodymass=, the trial's PROCESSING:Bodymass, then "
               "--subject-file/--vsk/--mp, then the static's PROCESSING, whatever --model; "
               "a warning when two differ; docs/kinetics.md" if subject_files
               else "default: the file's PROCESSING:Bodymass")
    p.add_argument("--body-mass", type=body_mass_kg, default=None, metavar="KG",
                   help=("with --kinetics: " if with_kinetics else "")
                   + f"body mass in kg ({default})")


def add_plates(p: argparse._ActionsContainer, *, with_kinetics: bool = False) -> None:
    """``--plates SPEC``: the kinetics' ``plates`` (``with_kinetics``: only with
    ``--kinetics``, checked by :func:`plates_arg`)."""
    p.add_argument(
        "--plates", default=None, metavar="SPEC",
        help=("with --kinetics: " if with_kinetics else "")
        + "assign plates by hand: 1=L,2=R,3=- (- = invalid); plates not named are "
        "assigned automatically (the foot whose ankle is over the plate)")


def plates_arg(args: argparse.Namespace, command: str) -> dict[int, str | None] | None:
    """``--plates`` parsed (None when not given); a malformed spec, or ``--plates`` without
    the ``--kinetics`` the command asks for, is a usage error (exit 2)."""
    spec = getattr(args, "plates", None)
    if spec is None:
        return None
    if hasattr(args, "kinetics") and not args.kinetics:
        raise UsageError(f"gaitangles {command}: --plates needs --kinetics")
    from ..kinetics import parse_plates

    try:
        return parse_plates(spec)
    except ValueError as exc:
        raise UsageError(f"--plates: {exc}") from None


def check_body_mass(args: argparse.Namespace, command: str) -> None:
    """Refuse ``--body-mass`` without ``--kinetics`` (a usage error, exit 2)."""
    if getattr(args, "body_mass", None) is not None and not getattr(args, "kinetics", False):
        raise UsageError(f"gaitangles {command}: --body-mass needs --kinetics")


def positive_int(what: str) -> Callable[[str], int]:
    """An argparse type: a whole number >= 1, else a usage error naming ``what``."""

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            n = 0
        if n < 1:
            raise argparse.ArgumentTypeError(f"{what} must be a whole number >= 1, got {text!r}")
        return n

    return parse


#: The command-line option of each library parameter a message may name (``name=VALUE``).
PARAMETER_FLAGS: dict[str, str] = {
    "allow_truncated": "--allow-truncated",
    "model": "--model",
    "static": "--static",
    "vsk": "--vsk",
    "mp": "--mp",
    "subject_file": "--subject-file",
    "definition": "--definition",
    "subject_prefix": "--subject-prefix",
    "engine": "--engine",
    "prefix": "--prefix",
    "overwrite": "--overwrite-outputs",
    "events_file": "--events",
    "detect": "--detect-events",
    "fill_gaps": "--fill-gaps",
    "max_gap": "--max-gap",
    "cycles": "--cycles",
    "gait_params": "--gait-params",
    "kinetics": "--kinetics",
    "body_mass": "--body-mass",
    "plates": "--plates",
    "static_glob": "--static-glob",
    "vsk_glob": "--vsk-glob",
    "scheduler": "--scheduler",
    "filter_spec": "--filter",
}

@functools.lru_cache(maxsize=1)
def _param_pattern() -> re.Pattern[str]:
    names = "|".join(sorted(PARAMETER_FLAGS, key=len, reverse=True))
    return re.compile(
        rf"(?<![\w.\-'\"])({names}|subject)=(\{{[^}}]*\}}|True|'[^']*'|\w+(?:\.\w+)*)?")


def flag_words(text: str) -> str:
    """A library message in the command line's words: ``allow_truncated=True`` becomes
    ``--allow-truncated``, ``static=STATIC.c3d`` ``--static STATIC.c3d``, ``model='nexus'``
    ``--model nexus``, ``subject={'LFootFlat': 1}`` ``--subject LFootFlat=1``."""
    def one(m: re.Match[str]) -> str:
        name, value = m.group(1), m.group(2)
        if name == "subject":
            if value and value.startswith("{"):
                pairs = re.findall(r"'([^']+)':\s*([^,}]+)", value)
                return " ".join(f"--subject {k}={v.strip()}" for k, v in pairs)
            return "--subject" + (f" {value.strip(chr(39))}" if value else "")
        flag = PARAMETER_FLAGS[name]
        if not value or value == "True" or not value.strip(chr(39)):
            return flag
        return f"{flag} {value.strip(chr(39))}"

    return _param_pattern().sub(one, text)
