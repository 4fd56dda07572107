"""``gaitangles compare INPUT [--definition seed|nexus] [--json]``."""

from __future__ import annotations

import argparse
import json
import warnings
from typing import Any

from ..compare import compare_with_notes, format_comparison
from ..errors import StoredOutputsWarning
from ..io import read_trial
from ..trial import Trial
from ._shared import add_definition, add_input, resolve_input, subject_kwargs


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    p = sub.add_parser(
        "compare",
        help="compare our angles with the outputs Vicon stored in the file",
        description="For every angle output Vicon stored in the file (LHipAngles ...), the "
        "frames compared and the max abs and RMS difference per component, in degrees. "
        "Vicon's own labels (LHipAnglesV, LViconHipAngles) win over a foreign LHipAngles. "
        "Says so (a note, and a warning) when the stored angles do not look like Plug-in "
        "Gait's, or were scaled with the markers by a units rewrite (then compared scaled "
        "back). --json adds the key 'notes' (a list of sentences). "
        "Kinetic outputs Vicon stored (LGroundReactionForce ... RHipPower) are compared "
        "too when the file has force plates and a body mass.",
    )
    add_input(p)
    add_definition(p)
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    return p


def run(args: argparse.Namespace) -> int:
    path = resolve_input(args, "compare")
    # the analogs too (a C3D's; a CSV holds none): the kinetic outputs the file stores are
    # compared
    trial = read_trial(path, analogs=path.suffix.lower() == ".c3d",
                       **subject_kwargs(args, path))
    result, notes = compare_with_notes(trial, args.definition)
    for note in notes:  # the cause, on stderr, in both modes
        warnings.warn(StoredOutputsWarning(note), stacklevel=1)
    params, params_note = _gait_params(trial)
    from ..kinetics.reference import compare_kinetics

    result.update(compare_kinetics(trial))  # the kinetic outputs the file stores
    if args.json:
        out: dict[str, Any] = {**result, "notes": notes}
        if params:
            out["gait_params"] = params
        print(json.dumps(out, indent=2))
    else:
        print(f"{path} ({trial.software or 'unknown software'}), {args.definition} definition")
        print(format_comparison(result))
        for note in notes:
            print(f"note: {note}")
        if params:
            from ..gait_params import format_parameter_comparison

            print("\nGait cycle parameters (ANALYSIS group, first complete cycle per side)")
            print(format_parameter_comparison(params))
        elif params_note:
            print(f"\nGait cycle parameters stored but not compared: {params_note}")
    return 0


def _gait_params(trial: Trial) -> tuple[list[dict[str, Any]], str | None]:
    """The ANALYSIS comparison rows (empty when nothing stored) and why none, if so."""
    from ..errors import GaitAnglesError
    from ..gait_params import compare_parameters

    try:
        return compare_parameters(trial), None
    except GaitAnglesError as exc:
        # the library's message names parameters, not options (compare has none for them)
        return [], " ".join(str(exc).split())
