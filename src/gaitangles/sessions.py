"""Sessions in batch: each folder's static trial calibrates the model for its other trials.

``gaitangles batch DIR -o DATASET --static-glob 'PATTERN' [--vsk-glob 'PATTERN']``: the
trials are grouped by folder; in each folder the one trial whose name matches the static
pattern is calibrated (:func:`gaitangles.plugin_gait.calibrate_with_sources`: subject
values from the one VSK matching ``--vsk-glob`` there, then the PROCESSING groups), and the
other trials of the folder are run through the Plug-in Gait model with those values by
:func:`gaitangles.batch.run_batch` (the existing task function, given each trial's session).
A folder without a static, with two, with two VSKs, or whose calibration fails gives one
row per trial in ``errors.csv`` saying so. The calibrated values of each session go to
``DATASET/sessions/sessions.parquet`` (one row per session: folder, static, vsk, the
values).
"""

from __future__ import annotations

import dataclasses
import fnmatch
import os
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from .batch import (
    BatchResult,
    TrialOutcome,
    _one_line,
    _write_errors,
    _write_part,
    collect_trials,
    run_batch,
    trial_name,
)

__all__ = ["Session", "plan_sessions", "run_sessions"]


@dataclasses.dataclass(frozen=True)
class Session:
    """One folder of an archive: its static, VSK, calibrated subject and other trials."""

    folder: Path
    static: Path
    vsk: Path | None
    subject: dict[str, float]
    trials: tuple[Path, ...]


def _matches(path: Path, pattern: str) -> bool:
    return fnmatch.fnmatch(path.name, pattern) or path.match(pattern)


def plan_sessions(
    files: Sequence[Path],
    static_glob: str,
    vsk_glob: str | None = None,
    root: Path | None = None,
) -> tuple[list[Session], list[TrialOutcome]]:
    """Group trial files by folder and calibrate each folder's static.

    Returns
    -------
    sessions : list of Session
    failures : list of TrialOutcome
        One per trial of a folder that cannot be calibrated (no static, two statics, two
        VSKs, a calibration error), with the reason.
    """
    from .io import read_trial
    from .plugin_gait import calibrate_with_sources

    base = root or Path(os.path.commonpath([str(f.parent) for f in files]))
    folders: dict[Path, list[Path]] = {}
    for f in files:
        folders.setdefault(f.parent, []).append(f)
    sessions: list[Session] = []
    failures: list[TrialOutcome] = []

    def fail(trials: Sequence[Path], kind: str, message: str) -> None:
        for t in trials:
            failures.append(TrialOutcome(trial_name(t, base), str(t), "failed",
                                         error_type=kind, message=message))

    for folder, members in sorted(folders.items()):
        statics = [f for f in members if _matches(f, static_glob)]
        dynamic = [f for f in members if f not in statics]
        if not statics:
            fail(members, "NoStaticError",
                 f"{folder}: no trial matches static_glob='{static_glob}'; this folder "
                 "has no static to calibrate the model on (name it, or widen the pattern)")
            continue
        if len(statics) > 1:
            fail(members, "AmbiguousStaticError",
                 f"{folder}: static_glob='{static_glob}' matches {len(statics)} files "
                 f"({', '.join(s.name for s in statics)}); make the pattern match one static")
            continue
        vsk = None
        if vsk_glob:
            vsks = sorted(p for p in folder.iterdir() if p.is_file() and _matches(p, vsk_glob))
            if len(vsks) > 1:
                fail(dynamic, "AmbiguousVskError",
                     f"{folder}: vsk_glob='{vsk_glob}' matches {len(vsks)} files "
                     f"({', '.join(v.name for v in vsks)}); make the pattern match one VSK")
                continue
            vsk = vsks[0] if vsks else None
        if not dynamic:
            continue
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                subject = calibrate_with_sources(vsk=vsk, static=read_trial(statics[0]))
        except Exception as exc:  # one bad session never stops the others
            fail(dynamic, type(exc).__name__,
                 f"static {statics[0].name} could not be calibrated: {_one_line(exc)}")
            continue
        sessions.append(Session(folder, statics[0], vsk,
                                {k: float(v) for k, v in subject.items()}, tuple(dynamic)))
    return sessions, failures


def sessions_table(sessions: Sequence[Session], root: Path) -> Any:
    """The ``sessions/`` table: folder, static, vsk, n_trials, then one column per value."""
    import pyarrow as pa

    names = sorted({k for s in sessions for k in s.subject})
    cols: dict[str, list[Any]] = {
        "folder": [Path(os.path.relpath(s.folder, root)).as_posix() for s in sessions],
        "static": [trial_name(s.static, root) for s in sessions],
        "vsk": [s.vsk.name if s.vsk else "" for s in sessions],
        "n_trials": [len(s.trials) for s in sessions],
    }
    for k in names:
        cols[k] = [s.subject.get(k, float("nan")) for s in sessions]
    return pa.table(cols)


def run_sessions(
    inputs: Sequence[str | os.PathLike[str]],
    out_dir: str | os.PathLike[str],
    *,
    static_glob: str,
    vsk_glob: str | None = None,
    progress: bool | Callable[[int], None] = False,
    **batch_options: Any,
) -> BatchResult:
    """Calibrate each folder's static, then :func:`~gaitangles.batch.run_batch` its trials.

    ``batch_options`` are passed to :func:`~gaitangles.batch.run_batch` (workers,
    definition, cycles, fill_gaps, filter_spec...). ``errors.csv`` lists the trials of the
    folders that could not be calibrated as well as the trials that failed.
    """
    out = Path(out_dir).resolve()
    files, root = collect_trials(inputs, exclude=out)
    sessions, failures = plan_sessions(files, static_glob, vsk_glob, root)
    session_of = {str(t): (s.subject, trial_name(s.static, root))
                  for s in sessions for t in s.trials}
    out.mkdir(parents=True, exist_ok=True)
    if sessions:
        _write_part(sessions_table(sessions, root), out / "sessions" / "sessions.parquet")
        result = run_batch(inputs, out, session_of=session_of, progress=progress,
                           **batch_options)
    else:
        result = BatchResult(out_dir=out, root=root, outcomes=(), skipped=0)
    outcomes = tuple(failures) + result.outcomes
    _write_errors(out, sorted((o for o in outcomes if o.status != "ok"),
                              key=lambda o: o.trial))
    return BatchResult(out_dir=result.out_dir, root=root, outcomes=outcomes,
                       skipped=result.skipped)
