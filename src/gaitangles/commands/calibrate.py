"""``gaitangles calibrate STATIC.c3d -o subject.json``: Plug-in Gait static calibration."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..io import read_trial
from ._model import add_model_options, model_subject
from ._shared import check_files, check_output_suffix


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    p = sub.add_parser(
        "calibrate",
        help="calibrate Plug-in Gait on a static trial (writes subject.json)",
        description="Measure the Plug-in Gait subject values on a static trial (inter-ASIS "
        "distance, ASIS-trochanter distances, static plantarflexion and rotation offsets of "
        "each foot) and write them, with the inputs used, as JSON (lengths mm, angles "
        "radians). Reuse it with --subject-file subject.json.",
    )
    p.add_argument("input", type=Path, help="the static trial (.c3d)")
    p.add_argument("-o", "--output", type=Path, default=None,
                   help="subject JSON to write (default: print to stdout)")
    add_model_options(p, static=False)
    return p


def run(args: argparse.Namespace) -> int:
    from ..subject import write_subject_file

    check_output_suffix(args.output, (".json",))
    check_files(args, [("-o", args.output)])
    from ..plugin_gait.model import upper_case_markers

    static = upper_case_markers(read_trial(args.input))  # 'lasi' read as LASI, warned
    from ..subject import MODEL_PARAMETERS

    values = {k: v for k, v in model_subject(args, static=static).items()
              if k in MODEL_PARAMETERS}
    if args.output is None:
        doc = {"units": "lengths mm, angles radians (Nexus PROCESSING names)",
               "source": str(args.input), "parameters": dict(sorted(values.items()))}
        sys.stdout.write(json.dumps(doc, indent=2) + "\n")
    else:
        write_subject_file(values, args.output, source=str(args.input))
    return 0
