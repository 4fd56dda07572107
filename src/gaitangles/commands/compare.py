"""``gaitangles compare INPUT [--definition D] [--json] [--body-mass KG] [--plates SPEC]``."""

from __future__ import annotations

import argparse
import json
import warnings
from typing import Any

from ..compare import compare_with_notes, format_comparison
from ..errors import StoredOutputsWarning
from ..io import read_trial
from ..trial import Trial
from ._shared import (
    add_body_mass,
    add_definition,
    add_input,
    add_plates,
    flag_words,
    plates_arg,
    resolve_input,
    subject_kwargs,
)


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
        "too (in their units: N/kg, % body weight, N.mm/kg, W/kg); when they cannot be "
        "(no body mass, no force plates, no contact) a note says why and the fix.",
    )
    add_input(p)
    add_definition(p)
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    g = p.add_argument_group("kinetics (the stored kinetic outputs)")
    add_body_mass(g, subject_files=False)
    add_plates(g)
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
    from ..analysis import resolve_body_mass
    from ..kinetics.reference import compare_kinetics_with_notes

    # the kinetic outputs the file stores; why not, when they cannot be computed (a note,
    # warned on stderr like the angles'); the kinetics' own warnings pass through
    plates = plates_arg(args, "compare")
    mass = resolve_body_mass(trial, body_mass=args.body_mass, required=False).kg
    kin, kin_notes = compare_kinetics_with_notes(trial, plates=plates, body_mass=mass)
    result.update(kin)
    kin_notes = [flag_words(n) for n in kin_notes]
    for note in kin_notes:
        warnings.warn(StoredOutputsWarning(note), stacklevel=1)
    notes = [*notes, *kin_notes]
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
