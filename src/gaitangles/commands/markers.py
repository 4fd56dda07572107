"""``gaitangles markers DYNAMIC --static STATIC -o virtual.c3d|.csv``: export virtual markers."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..io import read_trial
from ..trial import Trial
from ._model import add_model_options, any_physical_marker, model_subject, virtual_only_error
from ._output import check_prefix
from ._preprocess import add_fill_options, preprocess
from ._shared import check_files, check_output_suffix

SUFFIXES = (".c3d", ".csv", ".trc")


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    p = sub.add_parser(
        "markers",
        help="compute the Plug-in Gait virtual markers (PELO ... RFOP) from physical markers",
        description="Run the Plug-in Gait model on a dynamic trial and write its markers "
        "with the computed virtual markers (Nexus labels PELO/PELA/PELL/PELP, LFEO..., "
        "LTIO..., LFOO..., joint centres LHJC/LKJC/LAJC...). A .c3d output of a C3D input "
        "is a copy of the input (events, subject, PROCESSING, analogs and Vicon's outputs "
        "kept byte for byte) with the computed markers added; a .csv holds frame, time, "
        "LABEL_X, LABEL_Y, LABEL_Z in mm and is read back by gaitangles itself.",
    )
    p.add_argument("input", type=Path, help="the dynamic trial (.c3d)")
    p.add_argument("-o", "--output", type=Path, required=True,
                   help="virtual.c3d, virtual.csv or virtual.trc (OpenSim, mm)")
    p.add_argument("--only-virtual", action="store_true",
                   help="write only the computed markers and LKNE/RKNE/LANK/RANK "
                   "(default: all markers; with a .c3d output a new C3D of those only "
                   "instead of a copy of the input)")
    p.add_argument("--prefix", default="",
                   help="with -o OUT.c3d: put this before each computed marker's label "
                   "(--prefix ga writes gaPELO ...) so markers of those labels already in "
                   "the file are kept")
    p.add_argument("--overwrite-outputs", action="store_true",
                   help="with -o OUT.c3d: replace the samples of markers of the same label "
                   "already in the file (refused by default)")
    add_model_options(p)
    add_fill_options(p)
    return p


def _selected(trial: Trial, virtual: dict[str, np.ndarray], only: bool) -> dict[str, np.ndarray]:
    if only:  # the seed's reduced set also needs the lateral knee and ankle markers
        out = {k: np.asarray(trial.markers[k]) for k in ("LKNE", "RKNE", "LANK", "RANK")
               if k in trial.markers}
        out.update(virtual)
        return out
    out = {k: np.asarray(v) for k, v in trial.markers.items() if k not in virtual}
    out.update(virtual)
    return out


def write_markers_c3d(trial: Trial, markers: dict[str, np.ndarray], path: Path) -> None:
    """Write markers (n, 3) mm to a new float C3D (ezc3d), gaps as NaN with residual -1."""
    import ezc3d

    from ..io.writers import atomic_path

    labels = list(markers)
    n = trial.n_frames
    pts = np.ones((4, len(labels), n))
    for i, lab in enumerate(labels):
        pts[:3, i, :] = np.asarray(markers[lab], dtype=np.float64).T
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = np.array([float(trial.rate)])
    c["parameters"]["POINT"]["LABELS"]["value"] = labels
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c["data"]["points"] = pts
    c["header"]["points"]["first_frame"] = int(trial.first_frame) - 1
    start = int(trial.first_frame)
    c.add_parameter("TRIAL", "ACTUAL_START_FIELD", [start & 0xFFFF, start >> 16])
    with atomic_path(path, suffix=".c3d") as tmp:  # ezc3d wants the extension
        c.write(str(tmp))


def run(args: argparse.Namespace) -> int:
    from ..io.writers import write_table
    from ..plugin_gait import virtual_markers

    check_output_suffix(args.output, tuple(SUFFIXES))
    check_files(args, [("-o", args.output),
                       ("--fill-report", getattr(args, "fill_report", None))])
    check_prefix(args.prefix)
    suffix = args.output.suffix.lower()
    trial = read_trial(args.input)
    if not any_physical_marker(trial):
        raise virtual_only_error(trial)
    raw = trial
    filled, trial = preprocess(trial, args)
    static = read_trial(args.static) if args.static is not None else None
    subject = model_subject(args, dynamic=trial, static=static)
    vm = virtual_markers(trial.markers, subject)
    markers = _selected(trial, vm, args.only_virtual)
    if suffix == ".c3d" and args.input.suffix.lower() == ".c3d" and not args.only_virtual:
        from ..io.c3d_write import write_c3d_with_markers

        # the markers the fill / filter changed go into the copy too: the computed
        # markers come from them (before, the copy kept the raw gaps and noise)
        changed = {k: v for k, v in trial.markers.items()
                   if k in raw.markers and k not in vm
                   and not np.array_equal(v, raw.markers[k], equal_nan=True)}
        computed = {k: ~np.all(np.isfinite(raw.markers[k]), axis=1)
                    & np.all(np.isfinite(filled.markers[k]), axis=1) for k in changed}
        write_c3d_with_markers(args.input, args.output, vm, prefix=args.prefix,
                               overwrite=args.overwrite_outputs, replace=changed,
                               computed=computed)
    elif suffix == ".c3d":
        write_markers_c3d(trial, markers, args.output)
    elif suffix == ".trc":
        from ..io.opensim import write_trc

        write_trc(args.output, markers, rate=trial.rate, first_frame=trial.first_frame)
    else:
        table: dict[str, np.ndarray] = {"frame": trial.frames, "time": np.round(trial.times, 9)}
        for lab, xyz in markers.items():
            for k, comp in enumerate("XYZ"):
                table[f"{lab}_{comp}"] = np.asarray(xyz)[:, k]
        write_table(table, args.output)
    return 0
