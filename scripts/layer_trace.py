"""Follow the arguments of one command through the code: which modules, how many climbs.

    python scripts/layer_trace.py [--shared ../shared/data] [-- COMMAND ARGS...]

Runs one ``gaitangles`` command line in this process under :func:`sys.setprofile` (after
the argument parser is built, so imports do not count) and prints:

* the gaitangles modules whose functions run, command layer (``cli.py``,
  ``commands/``) and library apart;
* the **descents**: how many times control passes from a command-layer function into a
  library function (a call whose caller is in the command layer and whose callee is not);
  every descent after the first is a **climb**: the library returned to the command layer,
  which then called the library again;
* each descent, caller -> callee (module bodies run by an import and lazy module
  attributes, ``__getattr__``, are not calls of the computation and are left out).

The default command line is the model path of ``gaitangles angles`` on pyCGM's
Test_Files (a dynamic trial, its static, the nexus definition, the Plug-in Gait model
forced), written to a temporary CSV.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _is_command(module: str) -> bool:
    return module == "gaitangles.cli" or module.startswith("gaitangles.commands")


def trace(argv: list[str]) -> dict[str, object]:
    """Run ``gaitangles ARGV`` under a profiler; see the module docstring."""
    from gaitangles.cli import _command_of, build_parser

    parser = build_parser(_command_of(argv))
    args = parser.parse_args(argv)
    modules: dict[str, int] = {}
    descents: list[tuple[str, str]] = []

    def profile(frame, event, arg):  # type: ignore[no-untyped-def]
        if event != "call":
            return
        callee = frame.f_globals.get("__name__", "")
        if not callee.startswith("gaitangles"):
            return
        modules[callee] = modules.get(callee, 0) + 1
        caller = frame.f_back
        while caller is not None and not caller.f_globals.get("__name__", "").startswith(
                "gaitangles"):
            caller = caller.f_back  # through the standard library (functools, contextlib)
        if caller is None:
            return
        up = caller.f_globals.get("__name__", "")
        name = frame.f_code.co_name
        if name.startswith("<") or name == "__getattr__":  # an import, a lazy attribute
            return
        if _is_command(up) and not _is_command(callee):
            descents.append((f"{up}.{caller.f_code.co_name}",
                             f"{callee}.{frame.f_code.co_name}"))

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sys.setprofile(profile)
        try:
            code = args._run(args)
        finally:
            sys.setprofile(None)
    return {"code": code, "modules": modules, "descents": descents}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", type=Path, default=HERE.parent.parent / "shared" / "data")
    ap.add_argument("command", nargs=argparse.REMAINDER)
    opts = ap.parse_args()
    argv = [a for a in opts.command if a != "--"]
    with tempfile.TemporaryDirectory() as tmp:
        if not argv:
            files = opts.shared / "pyCGM" / "Test_Files"
            argv = ["angles", str(files / "Movement_trial.c3d"), "--static",
                    str(files / "Static_trial.c3d"), "--definition", "nexus", "--model",
                    "plugingait", "-o", str(Path(tmp) / "angles.csv")]
        got = trace(argv)
    modules: dict[str, int] = got["modules"]  # type: ignore[assignment]
    descents: list[tuple[str, str]] = got["descents"]  # type: ignore[assignment]
    command = sorted(m for m in modules if _is_command(m))
    library = sorted(m for m in modules if not _is_command(m))
    print(f"gaitangles {' '.join(argv[:1])} ...: exit code {got['code']}")
    print(f"modules visited: {len(modules)} ({len(command)} command layer, "
          f"{len(library)} library)")
    print(f"  command layer: {', '.join(command)}")
    print(f"  library: {', '.join(library)}")
    print(f"descents from the command layer into the library: {len(descents)} "
          f"(climbs back up: {max(len(descents) - 1, 0)})")
    for up, down in descents:
        print(f"  {up} -> {down}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
