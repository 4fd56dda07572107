"""``gaitangles kinetics INPUT [-o OUT.csv|.parquet|.mot] [--static S] [--plates SPEC]``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..io import read_trial
from ..io.writers import TABLE_SUFFIXES, write_table
from ._model import add_model_options, body_mass_of, model_kwargs, static_prefix
from ._preprocess import add_fill_options, add_force_filter_option, force_filter, preprocess
from ._shared import (
    add_body_mass,
    add_input,
    add_plates,
    check_files,
    check_output_suffix,
    plates_arg,
    resolve_input,
    subject_kwargs,
)


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    p = sub.add_parser(
        "kinetics",
        help="Plug-in Gait kinetics: ground reaction, joint forces, moments and powers",
        description="Ground reaction forces from the force plates and Plug-in Gait's joint "
        "forces, moments and powers (inverse dynamics foot -> shank -> thigh), in Nexus's "
        "units: N/kg, % body weight, N.mm/kg, W/kg. Frames without a valid contact are "
        "empty cells, as Nexus leaves them. The plate chosen for each contact is printed on "
        "stderr.",
    )
    add_input(p)
    p.add_argument("-o", "--output", type=Path, default=None,
                   help="output table, .csv or .parquet, or .mot (OpenSim storage, "
                   "inDegrees=no, Nexus's units); CSV to stdout when omitted")
    add_plates(p)
    add_body_mass(p)
    add_model_options(p)
    add_fill_options(p)
    add_force_filter_option(p)
    return p


def run(args: argparse.Namespace) -> int:
    from ..kinetics import compute_kinetics, kinetic_columns

    path = resolve_input(args, "kinetics")
    check_output_suffix(args.output, TABLE_SUFFIXES + (".mot",))
    check_files(args, [("-o", args.output),
                       ("--fill-report", getattr(args, "fill_report", None))])
    plates = plates_arg(args, "kinetics")
    c3d = path.suffix.lower() == ".c3d"  # a CSV has no plates: compute_kinetics says so
    trial = preprocess(read_trial(path, analogs=c3d, **subject_kwargs(args, path)), args,
                       warn_bones=True)[1]
    trial = force_filter(trial, args)
    from ..analysis import prepare

    prep = prepare(trial, **model_kwargs(args), **static_prefix(args))
    body_mass = body_mass_of(trial, args, prep.static)  # the rule whatever --model is
    trial = prep.trial
    try:
        result = compute_kinetics(trial, plates=plates, body_mass=body_mass)
    except KeyError as exc:  # the library names parameters; the CLI adds the flags
        raise type(exc)(_flag_hints(str(exc))) from None
    for c in result.contacts:
        print(f"gaitangles: {path.name}: {c.describe(trial.first_frame)}", file=sys.stderr)
    table: dict[str, np.ndarray] = {"frame": trial.frames, "time": np.round(trial.times, 9)}
    cols = result.columns()
    for name in kinetic_columns():
        table[name] = cols[name]
    if args.output is not None and args.output.suffix.lower() == ".mot":
        from ..io.opensim import write_mot

        write_mot(args.output, {k: v for k, v in table.items() if k != "frame"},
                  in_degrees=False, metadata=MOT_METADATA)
    else:
        write_table(table, args.output)
    return 0


#: Header lines of ``kinetics -o OUT.mot``: the units of the columns (Nexus's).
MOT_METADATA = {
    "units": "GroundReactionForce AnkleForce KneeForce HipForce N/kg; NormalisedGRF "
    "percent body weight; AnkleMoment KneeMoment HipMoment N.mm/kg; AnklePower KneePower "
    "HipPower W/kg; time s",
    "source": "gaitangles kinetics (Plug-in Gait outputs, not an OpenSim ExternalLoads "
    "file)",
}


def _flag_hints(message: str) -> str:
    return (message.replace("plates='1=L,2=R'", "--plates 1=L,2=R")
            .replace("model='plugingait'", "--model plugingait")
            .replace("or a static trial", "or --static S"))
