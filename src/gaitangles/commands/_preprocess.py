"""Preprocessing options shared by ``fill``, ``angles``, ``markers``, ``kinetics`` and ``batch``.

``--fill-gaps FRAMES`` fills gaps up to that long (``--fill-method``, default ``auto``) and
``--filter woltring:MSE|butterworth:HZ`` smooths the markers, in that order (Nexus's
pipeline order: fill, then filter), before the model or the angles. What was filled goes
to stderr, one line per gap, and to ``--fill-report FILE.csv``.

``kinetics`` also filters the force plates' analog channels (:func:`force_filter`): with
``--filter butterworth:HZ`` at the same cut-off, with ``--filter-forces butterworth:HZ`` at
its own (``none``: not at all); ``--filter woltring:MSE`` smooths the markers only (its
MSE is a marker noise in mm^2, which says nothing of a force channel).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..trial import Trial
from ._shared import flag_words, positive_int

if TYPE_CHECKING:
    from ..preprocess.fill import FillRecord

__all__ = ["add_fill_options", "add_filter_option", "filter_type", "gap_frames",
           "preprocess", "check_filter_rate", "add_force_filter_option", "force_filter",
           "check_fill_flags", "fill_kwargs", "report_fill"]


def filter_type(text: str):  # type: ignore[no-untyped-def]
    """argparse type of ``--filter``: a bad specification is a usage error (exit 2)."""
    from ..preprocess.filters import FilterSpecError, parse_filter

    try:
        return parse_filter(text)
    except FilterSpecError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


#: argparse type of a gap length in frames (a whole number >= 1).
gap_frames = positive_int("a gap length in frames")


def add_filter_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--filter", type=filter_type, default=None, metavar="woltring:MSE|butterworth:HZ",
        help="smooth the markers: Woltring quintic spline with noise variance MSE mm^2 "
        "(as Nexus's Filter Trajectories - Woltring) or a zero-lag 4th-order Butterworth "
        "with cut-off HZ; nothing is filtered unless asked",
    )


def add_fill_options(p: argparse.ArgumentParser, *, flag: bool = True) -> None:
    """``--fill-gaps FRAMES`` and ``--fill-method`` (when ``flag``), ``--fill-report``,
    ``--filter``."""
    g = p.add_argument_group("gap filling and filtering (before the model)")
    if flag:
        g.add_argument("--fill-gaps", type=gap_frames, default=None, metavar="FRAMES",
                       help="fill marker gaps up to FRAMES long (longer ones stay missing)")
        g.add_argument("--fill-method", choices=("auto", "spline", "pattern", "rigid"),
                       default="auto", help="with --fill-gaps: how to fill (default auto)")
    g.add_argument("--fill-report", type=Path, default=None, metavar="FILE.csv",
                   help="write what was filled (marker, frames, method, donors) as CSV")
    add_filter_option(g)  # type: ignore[arg-type]


def force_filter_type(text: str):  # type: ignore[no-untyped-def]
    """argparse type of ``--filter-forces``: ``butterworth:HZ`` or ``none``."""
    if text.strip().lower() == "none":
        return None
    spec = filter_type(text)
    if spec.kind != "butterworth":
        raise argparse.ArgumentTypeError(
            f"{text!r}: the forces take butterworth:HZ (or none); Woltring's MSE is a "
            "marker noise in mm^2 and has no meaning for a force channel"
        )
    return spec


def add_force_filter_option(p: argparse.ArgumentParser) -> None:
    """``--filter-forces butterworth:HZ|none`` (``kinetics``)."""
    p.add_argument(
        "--filter-forces", type=force_filter_type, default=False, metavar="butterworth:HZ",
        help="filter the force plates' analog channels (zero-lag 4th-order Butterworth at "
        "the analog rate); default: the --filter cut-off when it is butterworth:HZ, else "
        "none (woltring:MSE smooths the markers only); 'none' turns it off",
    )


def force_filter(trial: Trial, args: argparse.Namespace) -> Trial:
    """``trial`` with its force-plate channels filtered as ``--filter-forces`` /
    ``--filter`` ask (see the module's docstring); a cut-off at or above the analog
    Nyquist frequency is a usage error."""
    spec = getattr(args, "filter_forces", False)
    if spec is False:  # not given: follow --filter when it is a Butterworth
        from ..preprocess.filters import force_filter_of

        marker_spec = getattr(args, "filter", None)
        spec = force_filter_of(marker_spec)
        if marker_spec is not None and spec is None and trial.force_plates:
            print(f"gaitangles: {trial.source or trial.name}: --filter {marker_spec} smooths "
                  "the markers only; the force plates are not filtered (add "
                  "--filter-forces butterworth:HZ to filter them)", file=sys.stderr)
    if spec is None or isinstance(spec, bool):
        return trial
    from ..preprocess.filters import FilterSpecError, filter_force_plates
    from ._shared import UsageError

    try:
        return filter_force_plates(trial, spec.value)
    except FilterSpecError as exc:
        raise UsageError(str(exc)) from None


def check_filter_rate(trial: Trial, args: argparse.Namespace) -> None:
    """A Butterworth cut-off at or above the trial's Nyquist frequency is a usage error."""
    spec = getattr(args, "filter", None)
    if spec is None:
        return
    from ..preprocess.filters import FilterSpecError
    from ._shared import UsageError

    try:
        spec.check_rate(trial.rate, trial.source or trial.name)
    except FilterSpecError as exc:
        raise UsageError(str(exc)) from None


def check_fill_flags(args: argparse.Namespace) -> None:
    """``--fill-report`` without ``--fill-gaps`` is a usage error (before any work)."""
    if getattr(args, "fill_report", None) is not None and getattr(args, "fill_gaps", None) is None:
        from ._shared import UsageError

        raise UsageError("--fill-report needs --fill-gaps FRAMES (there is nothing to report)")


def fill_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The gap-filling and filter keywords of :func:`gaitangles.analysis.analyse`."""
    return {"fill_gaps": getattr(args, "fill_gaps", None),
            "fill_method": getattr(args, "fill_method", "auto") or "auto",
            "filter": getattr(args, "filter", None)}


def report_fill(trial: Trial, report: Sequence[FillRecord], args: argparse.Namespace) -> None:
    """Say what was filled (one stderr line per gap) and write ``--fill-report``."""
    if getattr(args, "fill_gaps", None) is None:
        return
    name = trial.source or trial.name
    for rec in report:
        print(f"gaitangles: fill: {name}: {flag_words(rec.line())}", file=sys.stderr)
    n_ok = sum(r.filled for r in report)
    print(f"gaitangles: fill: {name}: {n_ok} of {len(report)} gaps filled", file=sys.stderr)
    report_path = getattr(args, "fill_report", None)
    if report_path is not None:
        from ..io.writers import write_table
        from ..preprocess.fill import report_table

        write_table(report_table(report), report_path)


def _report_absent(trial: Trial, name: object) -> None:
    """Name the markers to fill that have no sample in any frame (nothing to fill from).

    They are no gap (the fill leaves them as they are); without this line the summary
    said "0 of 0 gaps filled" of a trial whose LTOE was missing throughout.
    """
    import numpy as np

    from ..preprocess.fill import physical_labels

    absent = [k for k in physical_labels(trial.markers)
              if not np.isfinite(np.asarray(trial.markers[k])).all(axis=1).any()]
    if absent:
        print(f"gaitangles: fill: {name}: not filled {', '.join(absent)}: no sample in any "
              "frame (nothing to fill from)", file=sys.stderr)


def preprocess(
    trial: Trial,
    args: argparse.Namespace,
    *,
    max_gap: int | None = None,
    method: str | None = None,
    warn_bones: bool = False,
) -> tuple[Trial, Trial]:
    """Fill (when asked) then filter (when asked) ``trial``'s markers.

    ``warn_bones``: the command computes from the trial's bones when the model does not
    run (kinetics): warn when the fill leaves the stored bones with gaps
    (:func:`gaitangles.analysis.warn_unfilled_bones`).

    Returns
    -------
    (filled, result) : Trial, Trial
        The trial after filling only, and after filling and filtering.
    """
    check_filter_rate(trial, args)
    gaps = max_gap if max_gap is not None else getattr(args, "fill_gaps", None)
    how = method or getattr(args, "fill_method", "auto") or "auto"
    report_path = getattr(args, "fill_report", None)
    if report_path is not None and gaps is None:
        from ._shared import UsageError

        raise UsageError("--fill-report needs --fill-gaps FRAMES (there is nothing to report)")
    filled = trial
    if gaps is not None:
        from ..preprocess.fill import fill_trial, report_table

        if max_gap is None:  # --fill-gaps: the messages say fill_gaps= (then --fill-gaps)
            from ..analysis import fill_as_fill_gaps

            filled, report = fill_as_fill_gaps(trial, gaps, how)
        else:  # the fill command's --max-gap
            filled, report = fill_trial(trial, max_gap=gaps, method=how)
        name = trial.source or trial.name
        for rec in report:
            print(f"gaitangles: fill: {name}: {flag_words(rec.line())}", file=sys.stderr)
        _report_absent(trial, name)
        if warn_bones:
            from ..analysis import warn_unfilled_bones
            from ._model import needs_model

            if not needs_model(filled, args):
                warn_unfilled_bones(filled, report)
        n_ok = sum(r.filled for r in report)
        print(f"gaitangles: fill: {name}: {n_ok} of {len(report)} gaps filled",
              file=sys.stderr)
        if report_path is not None:
            from ..io.writers import write_table

            write_table(report_table(report), report_path)
    result = filled
    spec = getattr(args, "filter", None)
    if spec is not None:
        from ..analysis import filter_labels
        from ..preprocess.filters import filter_trial
        from ._model import needs_model

        result = filter_trial(filled, spec,
                              labels=filter_labels(filled, needs_model(filled, args)))
    return filled, result
