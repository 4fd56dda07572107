"""Command-line interface: ``gaitangles <command> ...``.

Every command is a module in :mod:`gaitangles.commands` with ``add_parser(subparsers)``
and ``run(args) -> int``. Errors become one line on stderr and exit code 1 (a traceback
only with ``--debug``); usage errors exit with 2 (argparse).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings
from collections.abc import Sequence

from . import __version__
from .errors import GaitAnglesError

__all__ = ["main", "build_parser", "COMMANDS"]

#: Command modules, in the order ``gaitangles --help`` lists them.
COMMANDS: tuple[str, ...] = (
    "angles",
    "info",
    "compare",
    "events",
    "cycles",
    "report",
    "calibrate",
    "markers",
    "batch",
    "gait_params",
    "scores",
    "normative",
    "kinetics",
    "fill",
)


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The ``gaitangles`` argument parser, one subcommand per module in :data:`COMMANDS`.

    ``only``: build just that command's subparser (and import just its module), so that
    ``gaitangles angles ...`` does not import what the other commands need.
    """
    parser = argparse.ArgumentParser(
        prog="gaitangles",
        description="Lower-limb joint angles (Plug-in Gait) from Vicon C3D and Nexus CSV files.",
    )
    parser.add_argument("--version", action="version", version=f"gaitangles {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show the full traceback when something fails"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS if only is None else (only,):
        module = importlib.import_module(f"gaitangles.commands.{name}")
        p = module.add_parser(sub)
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="show the full traceback when something fails")
        # a command's own option for each library parameter a message names (hint_params)
        p.set_defaults(_run=module.run, _hints=getattr(module, "FLAG_HINTS", {}))
    return parser


def _warning_line(message, category, filename, lineno, file=None, line=None):  # type: ignore[no-untyped-def]
    return f"gaitangles: warning: {message}\n"


def _show_warning(message, category, filename, lineno, file=None, line=None):  # type: ignore[no-untyped-def]
    from .commands._shared import flag_words  # the library names parameters, we say flags

    print(f"gaitangles: warning: {flag_words(' '.join(str(message).split()))}",
          file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (0 ok, 1 data error, 2 usage error)."""
    argv = list(argv) if argv is not None else sys.argv[1:]
    parser = build_parser(_command_of(argv))
    args = parser.parse_args(argv)
    debug = bool(getattr(args, "debug", False))
    old_format = warnings.formatwarning
    warnings.formatwarning = _warning_line  # type: ignore[assignment]
    try:
        with warnings.catch_warnings():
            # the CLI reports every warning as one line on stderr, whatever the caller's
            # warning filters and hooks say (a test run with -W error, an embedding app)
            warnings.simplefilter("always")
            warnings.showwarning = _show_warning
            return int(args._run(args) or 0)
    except KeyboardInterrupt:
        print("gaitangles: interrupted; outputs already written are complete", file=sys.stderr)
        return 130
    except BrokenPipeError:  # ``gaitangles angles ... | head``: the reader has gone; quiet
        _silence_stdout()
        return 0
    except (GaitAnglesError, OSError) as exc:
        if debug:
            raise
        hints = [args._hints[k] for k in getattr(exc, "hint_params", ()) if k in args._hints]
        extra = "; " + "; ".join(hints) if hints else ""
        from .commands._shared import exit_code, flag_words

        print(f"gaitangles: error: {flag_words(_one_line(exc))}{extra}", file=sys.stderr)
        return exit_code(exc)
    except Exception as exc:  # never a traceback for bad input
        if debug:
            raise
        print(
            f"gaitangles: error: unexpected {type(exc).__name__}: {_one_line(exc)} "
            "(run again with --debug for the traceback and report it)",
            file=sys.stderr,
        )
        return 1
    finally:
        warnings.formatwarning = old_format


def _command_of(argv: Sequence[str]) -> str | None:
    """The command a command line runs, when its first word names one (else None: the
    full parser is built, for ``--help``, ``--version`` and usage errors)."""
    for word in argv:
        if word == "--debug":
            continue
        return word if word in COMMANDS else None
    return None


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush does not fail again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # not a real file (tests)
        pass


def _one_line(exc: BaseException) -> str:
    text = str(exc)
    if isinstance(exc, OSError) and not isinstance(exc, GaitAnglesError) and exc.filename:
        text = f"{exc.filename}: {exc.strerror or text}"
    return " ".join(text.split()) or type(exc).__name__


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
