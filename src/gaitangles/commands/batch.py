"""``gaitangles batch INPUT... -o DATASET_DIR``: a whole archive to a Parquet dataset."""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from ._shared import add_body_mass, add_definition, check_body_mass, flag_words, positive_int


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:  # type: ignore[type-arg]
    p = sub.add_parser(
        "batch",
        help="compute the angles of many trials into a Parquet dataset",
        description="Compute the 18 joint angles of every trial named (files, folders "
        "searched recursively, glob patterns of .c3d/.csv) in parallel, into a Parquet "
        "dataset: DATASET_DIR/frames/*.parquet (one row per trial and frame: trial, frame, "
        "time, the angles), DATASET_DIR/cycles/*.parquet with --cycles, and "
        "DATASET_DIR/errors.csv (path, error_type, message of each file that failed). "
        "Running it again skips the trials already written (resume after a kill). "
        "Exit code 1 when some file failed.",
        epilog="Read it back: pandas.read_parquet('DATASET_DIR/frames'), or in DuckDB "
        "SELECT trial, avg(LKneeFlexion) FROM 'DATASET_DIR/frames/*.parquet' GROUP BY trial",
    )
    p.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="trial files, folders (recursive) or quoted patterns ('data/**/*.c3d')")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="DATASET_DIR",
                   help="the dataset folder (created; trials already in it are skipped)")
    p.add_argument("--workers", type=positive_int("--workers"), default=None, metavar="N",
                   help="parallel processes (default: all cores)")
    add_definition(p)
    p.add_argument("--cycles", action="store_true",
                   help="also write the time-normalised gait cycles (file events)")
    p.add_argument("--gait-params", action="store_true",
                   help="also write every complete cycle's spatiotemporal parameters "
                   "(DATASET_DIR/gait_params: trial, side, cycle, parameter, value, unit)")
    p.add_argument("--kinetics", action="store_true",
                   help="also write the kinetics (DATASET_DIR/kinetics: trial, frame, time and "
                   "the columns of 'gaitangles kinetics'); a trial without force plates or "
                   "without a valid foot contact has no rows there and a warning (assign its "
                   "plates with 'gaitangles kinetics FILE --plates'); one whose kinetics fail "
                   "otherwise (no body mass, damaged channels) fails, in errors.csv, and is "
                   "computed again on the next run")
    add_body_mass(p, with_kinetics=True)
    p.add_argument("--scheduler", default=None, metavar="ADDRESS|local",
                   help="run on a Dask cluster (tcp://host:8786) or a local Dask cluster "
                   "('local'); needs pip install 'gaitangles[dask]'")
    p.add_argument("--engine", choices=("fast", "ezc3d"), default="fast",
                   help="C3D reader: fast (memory-mapped, default; checked equal to ezc3d) "
                   "or ezc3d")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    from ._preprocess import add_filter_option, gap_frames

    p.add_argument("--fill-gaps", type=gap_frames, default=None, metavar="FRAMES",
                   help="fill marker gaps up to FRAMES long (auto method) before the angles")
    add_filter_option(p)
    g = p.add_argument_group("sessions (an archive Nexus never modelled)")
    g.add_argument("--static-glob", default=None, metavar="PATTERN",
                   help="in each folder, the trial whose name matches PATTERN (e.g. "
                   "'*Static*') calibrates the Plug-in Gait model for the folder's other "
                   "trials; writes DATASET_DIR/sessions/ with the calibrated values")
    g.add_argument("--vsk-glob", default=None, metavar="PATTERN",
                   help="with --static-glob: the subject file of each folder (e.g. '*.vsk')")
    g.add_argument("--model", choices=("plugingait",), default=None,
                   help="with --static-glob: the model run on the trials (plugingait)")
    return p


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    import signal

    # SIGTERM (kill, a job scheduler's time limit) stops the batch like Ctrl-C: the
    # workers end, the parts already committed stay, errors.csv is written
    import threading

    if args.scheduler in (None, "local"):  # the workers' server imports while this does
        from .. import _forkserver

        _forkserver.start(dask=args.scheduler == "local")
    from ..batch import run_batch
    from ._shared import check_files

    check_body_mass(args, "batch")
    # the dataset folder must not be one of the input files (a folder of inputs may hold it)
    check_files(args, [("-o", args.output)], folders=True)

    if args.static_glob is None and (args.vsk_glob is not None or args.model is not None):
        from ._shared import UsageError

        raise UsageError("gaitangles batch: --vsk-glob and --model need --static-glob")
    runner = run_batch
    if args.static_glob is not None:
        import functools

        from ..sessions import run_sessions

        runner = functools.partial(run_sessions, static_glob=args.static_glob,
                                   vsk_glob=args.vsk_glob)  # type: ignore[assignment]
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _interrupt) if main_thread else None
    try:
        result = runner(
            args.inputs,
            args.output,
            workers=args.workers,
            definition=args.definition,
            cycles=args.cycles,
            scheduler=args.scheduler,
            engine=args.engine,
            progress=not args.no_progress,
            gait_params=args.gait_params,
            kinetics=args.kinetics,
            **({"body_mass": args.body_mass} if args.body_mass is not None else {}),
            **({"fill_gaps": args.fill_gaps,
                "filter_spec": str(args.filter) if args.filter is not None else None}
               if args.fill_gaps is not None or args.filter is not None else {}),
        )
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
    _errors_in_flag_words(Path(result.out_dir) / "errors.csv")
    from ..analysis import BODY_MASS_DISAGREE
    from ..cycles import CYCLES_LEFT_OUT

    # cycles left out, trials without kinetics, body masses that disagree: said per trial
    # and, with --kinetics, every warning of the trial's kinetics (plates left out,
    # saturation, frames left empty, stairs): a dataset's numbers must not hide them
    for o in result.outcomes:
        kinetic = set(o.kinetic_warnings) if args.kinetics else set()
        for w in o.warnings:
            if CYCLES_LEFT_OUT in w or w in kinetic or (args.kinetics and (
                    w.startswith("no kinetics rows") or BODY_MASS_DISAGREE in w)):
                line = batch_words(" ".join(w.split()), o.path)
                print(f"gaitangles: warning: {o.trial}: {line}" if not w.startswith(o.trial)
                      else f"gaitangles: warning: {line}", file=sys.stderr)
    from ..pipeline import TORSION_NOTE

    twisted = sum(1 for o in result.outcomes if any(TORSION_NOTE in w for w in o.warnings))
    if twisted:
        print(f"gaitangles: warning: {twisted} trial(s) have a tibial torsion above 1 deg: "
              f"with --definition seed their {TORSION_NOTE}; --definition nexus gives the "
              "knee rotation Nexus writes", file=sys.stderr)
    failed = sorted(result.failed, key=lambda o: o.trial)  # errors.csv's order: the same first
    gappy = sum(1 for o in result.outcomes if o.n_gap_frames)
    print(
        f"gaitangles batch: {result.n_done} trials written ({result.n_frames} frames), "
        f"{result.skipped} already done, {len(failed)} failed"
        + (f", {gappy} with frames where an angle is missing (NaN)" if gappy else "")
        + f" -> {result.out_dir}",
        file=sys.stderr,
    )
    if failed:
        first = failed[0]
        print(
            f"gaitangles: error: {len(failed)} file(s) failed, listed in "
            f"{result.out_dir / 'errors.csv'} (first: {first.error_type}: "
            f"{batch_words(first.message, first.path)})",
            file=sys.stderr,
        )
        return 1
    return 0


_PLATES = re.compile(r"(?<![\w.\-'\"])plates='([^']*)'")


_STATIC = re.compile(r"(?<![\w.\-'\"])static=STATIC\.c3d")
_TRUNCATED = re.compile(r"(?<![\w.\-'\"])allow_truncated=True")


def batch_words(text: str, path: object) -> str:
    """A library message in batch's words: :func:`flag_words`, and a plate assignment
    (``plates='1=L,2=R'``, a flag batch has not: one spec cannot fit an archive) named as
    the single-file command that takes it, ``gaitangles kinetics PATH --plates 1=L,2=R``;
    likewise ``allow_truncated=True`` (``gaitangles angles PATH --allow-truncated``), and
    ``static=STATIC.c3d`` as batch's own ``--static-glob`` (each folder's static)."""
    text = _PLATES.sub(lambda m: f"gaitangles kinetics {path} --plates {m.group(1)}", text)
    # replacements through functions: a path may hold backslashes (not UTF-8: \xNN)
    text = _TRUNCATED.sub(lambda m: f"gaitangles angles {path} --allow-truncated", text)
    text = _STATIC.sub(lambda m: "--static-glob PATTERN (each folder's static trial, e.g. "
                       "'*Static*')", text)
    return flag_words(text)


def _errors_in_flag_words(path: Path) -> None:
    """errors.csv in the command line's words (``static_glob='*.c3d'`` -> ``--static-glob
    *.c3d``): the people who read it ran the CLI. Left as written when it cannot be read
    or rewritten (a read-only dataset keeps the library's words)."""
    import csv
    import io

    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return
    rows = list(csv.reader(io.StringIO(text)))
    if len(rows) < 2 or rows[0][-1:] != ["message"]:
        return
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(rows[0])
    for row in rows[1:]:
        w.writerow([*row[:-1], batch_words(row[-1], row[0])] if row else row)
    new = buf.getvalue()
    if new == text:
        return
    from ..batch import _write_if_changed
    from ..errors import GaitAnglesError

    try:
        _write_if_changed(path, new)
    except (OSError, GaitAnglesError):
        pass
