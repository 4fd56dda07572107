"""Gait cycles: split at foot strikes, time-normalise to 0-100 %, tabulate, summarise.

A cycle runs from a foot strike to the next foot strike of the same side. Each angle is
linearly interpolated on the samples' capture times at 101 equally spaced instants from the
first foot strike's time to the second's (0, 1, ..., 100 % of the cycle), so an event
between two frames is honoured exactly. The foot off of a cycle is the first foot off of the
same side after its start and before its end, as a percentage of the cycle. A cycle in
which some angle is missing (NaN: a marker gap) is kept, its missing samples stay NaN and
the cycle is flagged (``gaps``); summaries average the cycles that have a value.

:func:`gait_cycles` (what ``cycles``, ``report`` and ``batch --cycles`` use) also checks
each cycle's events (:func:`cycle_problems`): a cycle that spans two strides (a missed foot
strike) or whose events are incomplete or implausibly timed is left out with a warning.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .events import (
    CYCLE_RATIO_RANGE,
    CYCLE_SECONDS_RANGE,
    EVENT_LABELS,
    foot_events,
    sample_times,
    stride_problems,
)
from .registry import JOINT_ANGLES, KINETICS, PELVIS_FOOT, angle_families
from .trial import Event, Trial

__all__ = [
    "Cycle",
    "JOINT_VARIABLES",
    "EXTRA_VARIABLES",
    "N_POINTS",
    "split_cycles",
    "cycle_problems",
    "gait_cycles",
    "CYCLE_RATIO_RANGE",
    "CYCLE_SECONDS_RANGE",
    "CYCLES_LEFT_OUT",
    "time_normalise",
    "normalised_cycles",
    "cycle_table",
    "concat_tables",
    "summary_table",
]

#: Points per normalised cycle: 0, 1, ..., 100 %.
N_POINTS = 101

#: Columns of the cycle table per side: (output label without side, component, column),
#: from the joint-angle family of :mod:`gaitangles.registry`.
JOINT_VARIABLES: tuple[tuple[str, int, str], ...] = JOINT_ANGLES.cycle_variables()

#: Extra columns when the angles include Nexus's pelvis and foot progression outputs
#: (:data:`gaitangles.registry.PELVIS_FOOT`). Foot progression keeps only its transverse
#: component (the foot progression angle). The cycle table takes the extra columns of
#: every registered family (:func:`gaitangles.registry.angle_families`).
EXTRA_VARIABLES: tuple[tuple[str, int, str], ...] = PELVIS_FOOT.cycle_variables()


@dataclasses.dataclass(frozen=True)
class Cycle:
    """One gait cycle, foot strike to the next foot strike of the same side.

    Attributes
    ----------
    side : str
        ``"L"`` or ``"R"``.
    index : int
        1-based number of the cycle within its side (and trial).
    start, end : float
        Times of the two foot strikes, s from the start of the capture.
    start_frame, end_frame : int
        Their capture frames.
    foot_off : float
        Time of the foot off within the cycle (s), NaN when none was given.
    """

    side: str
    index: int
    start: float
    end: float
    start_frame: int
    end_frame: int
    foot_off: float = float("nan")

    @property
    def duration(self) -> float:
        """Cycle time in s."""
        return self.end - self.start

    @property
    def foot_off_percent(self) -> float:
        """Foot off as % of the cycle (NaN when none)."""
        return (self.foot_off - self.start) / (self.end - self.start) * 100.0


def split_cycles(events: Iterable[Event], side: str | None = None) -> tuple[Cycle, ...]:
    """Cut a trial's events into gait cycles.

    Parameters
    ----------
    events : iterable of Event
        Foot strikes and foot offs (others are ignored), any order.
    side : {"L", "R"}, optional
        Only this side; both by default (left cycles first).

    Returns
    -------
    tuple of Cycle
        One per pair of consecutive foot strikes of a side, so ``n_cycles = n_strikes - 1``
        per side (0 when a side has fewer than two strikes). Two strikes at the same time
        (a duplicated event) give no zero-length cycle.
    """
    evs = foot_events(events)
    out: list[Cycle] = []
    for s in ("L", "R") if side is None else (side,):
        strikes = [e for e in evs if e.side == s and e.label == EVENT_LABELS[0]]
        offs = np.array([e.time for e in evs if e.side == s and e.label == EVENT_LABELS[1]],
                        dtype=np.float64)
        # the first foot off after each strike (time-sorted: a binary search per cycle)
        nxt = np.searchsorted(offs, [e.time for e in strikes[:-1]], side="right")
        first_off = [float(offs[i]) if i < offs.size else float("nan") for i in nxt.tolist()]
        k = 0
        for a, b, fo in zip(strikes[:-1], strikes[1:], first_off, strict=False):
            if not b.time > a.time:
                continue
            k += 1
            out.append(Cycle(side=s, index=k, start=a.time, end=b.time,
                             start_frame=a.frame, end_frame=b.frame,
                             foot_off=fo if fo < b.time else float("nan")))
    return tuple(out)


_SIDE_WORD = {"L": "left", "R": "right"}

#: The words of the :class:`~gaitangles.errors.CycleWarning` message (batch finds it).
CYCLES_LEFT_OUT = "gait cycle(s) left out"


def cycle_problems(cycles: Sequence[Cycle], events: Iterable[Event]) -> dict[int, str]:
    """Why some cycles are not one plausible stride (:func:`gaitangles.events.stride_problems`).

    Parameters
    ----------
    cycles : sequence of Cycle
        From :func:`split_cycles` on ``events``.
    events : iterable of Event

    Returns
    -------
    dict of int to str
        Position in ``cycles`` of each failing cycle -> the reason, in words.
    """
    return stride_problems([(c.side, c.start, c.end) for c in cycles], events)


def gait_cycles(
    events: Iterable[Event], *, name: str = "<trial>", warn: bool = True
) -> tuple[Cycle, ...]:
    """The trial's plausible gait cycles: :func:`split_cycles` less :func:`cycle_problems`.

    Parameters
    ----------
    events : iterable of Event
    name : str
        The trial, for the warning.
    warn : bool
        Warn (:class:`~gaitangles.errors.CycleWarning`) naming each cycle left out.

    Returns
    -------
    tuple of Cycle
        The cycles that pass, renumbered 1, 2, ... within each side.

    Warns
    -----
    CycleWarning
        Once per trial, naming each cycle left out (side, start frame, reason).
    """
    evs = foot_events(events)
    cycles = split_cycles(evs)
    problems = cycle_problems(cycles, evs)
    if problems and warn:
        import warnings

        from .errors import CycleWarning

        parts = [f"{_SIDE_WORD[cycles[k].side]} cycle from frame {cycles[k].start_frame} "
                 f"to {cycles[k].end_frame}: {why}" for k, why in sorted(problems.items())]
        warnings.warn(CycleWarning(
            f"{name}: {len(problems)} {CYCLES_LEFT_OUT}: " + "; ".join(parts)),
            stacklevel=2)
    kept: list[Cycle] = []
    count = {"L": 0, "R": 0}
    for k, c in enumerate(cycles):
        if k in problems:
            continue
        count[c.side] += 1
        kept.append(dataclasses.replace(c, index=count[c.side]))
    return tuple(kept)


def time_normalise(
    values: NDArray[np.float64],
    times: NDArray[np.float64],
    start: float | NDArray[np.float64],
    end: float | NDArray[np.float64],
    n_points: int = N_POINTS,
) -> NDArray[np.float64]:
    """Linearly interpolate samples at ``n_points`` equally spaced instants of each cycle.

    Parameters
    ----------
    values : ndarray, shape (n_samples, ...)
        Time-first samples (angles in degrees, any trailing shape); NaN = missing.
    times : ndarray, shape (n_samples,)
        Strictly increasing sample times (s).
    start, end : float or ndarray, shape (n_cycles,)
        Cycle start and end times (s).
    n_points : int
        Points per cycle, 101 for 0..100 %.

    Returns
    -------
    ndarray, shape (n_points, ...) or (n_cycles, n_points, ...)
        The first and last points equal the signal at ``start`` and ``end``; a point whose
        two neighbouring samples are not both present is NaN (a point exactly on a sample
        needs only that sample). Instants outside ``times`` take the end sample (as
        ``np.interp``).
    """
    values = np.asarray(values, dtype=np.float64)
    times = np.asarray(times, dtype=np.float64)
    if times.ndim != 1 or times.size != values.shape[0] or times.size < 2:
        raise ValueError(
            f"times must have shape ({values.shape[0]},) with at least 2 samples, "
            f"got {times.shape}"
        )
    s = np.asarray(start, dtype=np.float64)
    e = np.asarray(end, dtype=np.float64)
    frac_cycle = np.linspace(0.0, 1.0, n_points)
    t = s[..., None] + (e - s)[..., None] * frac_cycle  # (..., n_points)
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 2)
    w = np.clip((t - times[i]) / (times[i + 1] - times[i]), 0.0, 1.0)
    a = values[i]
    b = values[i + 1]
    w = w.reshape(w.shape + (1,) * (values.ndim - 1))
    with np.errstate(invalid="ignore"):
        out = a + w * (b - a)
    out = np.where(w == 0.0, a, out)
    return np.where(w == 1.0, b, out)


def _side_arrays(
    angles: Mapping[str, NDArray[np.float64]], side: str
) -> tuple[list[str], NDArray[np.float64]]:
    """Column names and the (n_frames, n_columns) block of one side's angles."""
    names: list[str] = []
    cols: list[NDArray[np.float64]] = []
    n = next(iter(angles.values())).shape[0] if angles else 0
    for label, k, col in JOINT_VARIABLES:
        a = angles.get(side + label)
        names.append(col)
        cols.append(a[:, k] if a is not None else np.full(n, np.nan))
    for family in angle_families()[1:]:
        for label, k, col in family.cycle_variables():
            a = angles.get(side + label)
            if a is not None and col not in names:
                names.append(col)
                cols.append(a[:, k])
    return names, np.stack(cols, axis=1) if cols else np.zeros((n, 0))


def normalised_cycles(
    trial: Trial,
    angles: Mapping[str, NDArray[np.float64]],
    cycles: Sequence[Cycle],
    side: str,
) -> tuple[list[str], NDArray[np.float64]]:
    """The normalised cycles of one side.

    Parameters
    ----------
    trial : Trial
        Gives the sample times (capture times of its frames).
    angles : mapping of str to ndarray, shape (n_frames, 3)
        ``LHipAngles``... in degrees, as from :func:`gaitangles.pipeline.compute_angles`.
    cycles : sequence of Cycle
        Cycles of any side; only ``side`` is used.
    side : {"L", "R"}

    Returns
    -------
    names : list of str
        Column names (``HipFlexion``...; pelvis / foot progression when present).
    data : ndarray, shape (n_cycles, 101, n_columns)
        Degrees.
    """
    names, block = _side_arrays(angles, side)
    cyc = [c for c in cycles if c.side == side]
    if not cyc:
        return names, np.zeros((0, N_POINTS, len(names)))
    start = np.array([c.start for c in cyc])
    end = np.array([c.end for c in cyc])
    return names, time_normalise(block, sample_times(trial), start, end)


def cycle_table(
    trial: Trial,
    angles: Mapping[str, NDArray[np.float64]],
    cycles: Sequence[Cycle],
) -> dict[str, NDArray[np.generic]]:
    """The long-format cycle table of one trial.

    Parameters
    ----------
    trial : Trial
    angles : mapping of str to ndarray, shape (n_frames, 3)
        Degrees, Nexus labels (``LHipAngles``...; ``LPelvisAngles``,
        ``LFootProgressAngles`` when computed).
    cycles : sequence of Cycle
        From :func:`split_cycles`.

    Returns
    -------
    dict of str to ndarray, each shape (n_cycles * 101,)
        ``side`` (L/R), ``cycle`` (1-based within side), ``percent`` (0..100), then
        ``HipFlexion, HipAdduction, HipRotation, KneeFlexion, KneeAdduction, KneeRotation,
        AnkleFlexion, AnkleAdduction, AnkleRotation`` of that side in degrees, then
        ``PelvisTilt, PelvisObliquity, PelvisRotation, FootProgressRotation`` when those
        outputs are in ``angles``, then per-cycle values repeated on each row:
        ``foot_off`` (% of the cycle, NaN if no foot off), ``start_frame``, ``end_frame``
        (capture frames of the two foot strikes), ``gaps`` (True when a joint angle is
        missing somewhere in the cycle) and ``trial`` (file name).
    """
    sides = [s for s in ("L", "R") if any(c.side == s for c in cycles)]
    parts: list[tuple[list[str], NDArray[np.float64], list[Cycle], str]] = []
    all_names: list[str] = [v[2] for v in JOINT_VARIABLES]
    for s in ("L", "R"):
        names, data = normalised_cycles(trial, angles, cycles, s)
        for nm in names:
            if nm not in all_names:
                all_names.append(nm)
        if s in sides:
            parts.append((names, data, [c for c in cycles if c.side == s], s))
    rows = sum(d.shape[0] for _, d, _, _ in parts) * N_POINTS
    table: dict[str, NDArray[np.generic]] = {
        "side": np.empty(rows, dtype=object),
        "cycle": np.zeros(rows, dtype=np.int64),
        "percent": np.zeros(rows, dtype=np.int64),
    }
    for nm in all_names:
        table[nm] = np.full(rows, np.nan)
    table["foot_off"] = np.full(rows, np.nan)
    table["start_frame"] = np.zeros(rows, dtype=np.int64)
    table["end_frame"] = np.zeros(rows, dtype=np.int64)
    table["gaps"] = np.zeros(rows, dtype=bool)
    table["trial"] = np.full(rows, trial.name, dtype=object)
    pct = np.arange(N_POINTS)
    n_joint = len(JOINT_VARIABLES)
    r = 0
    for names, data, cyc, s in parts:
        nc = data.shape[0]
        sl = slice(r, r + nc * N_POINTS)
        table["side"][sl] = s
        table["cycle"][sl] = np.repeat([c.index for c in cyc], N_POINTS)
        table["percent"][sl] = np.tile(pct, nc)
        for j, nm in enumerate(names):
            table[nm][sl] = data[:, :, j].ravel()
        table["foot_off"][sl] = np.repeat([c.foot_off_percent for c in cyc], N_POINTS)
        table["start_frame"][sl] = np.repeat([c.start_frame for c in cyc], N_POINTS)
        table["end_frame"][sl] = np.repeat([c.end_frame for c in cyc], N_POINTS)
        gaps = np.isnan(data[:, :, :n_joint]).any(axis=(1, 2))
        table["gaps"][sl] = np.repeat(gaps, N_POINTS)
        r += nc * N_POINTS
    return table


def concat_tables(
    tables: Sequence[Mapping[str, NDArray[np.generic]]],
) -> dict[str, NDArray[np.generic]]:
    """Stack cycle tables of several trials (columns missing in one are NaN there)."""
    names: list[str] = []
    for t in tables:
        names += [k for k in t if k not in names]
    out: dict[str, NDArray[np.generic]] = {}
    for k in names:
        cols = []
        for t in tables:
            n = len(next(iter(t.values()))) if t else 0
            cols.append(np.asarray(t[k]) if k in t else np.full(n, np.nan))
        out[k] = np.concatenate(cols) if cols else np.zeros(0)
    return out


def _nanmean_sd(x: NDArray[np.float64], axis: int) -> tuple[NDArray[np.float64], ...]:
    """Mean, sample SD (ddof=1) and count over ``axis`` ignoring NaN, without warnings."""
    ok = np.isfinite(x)
    n = ok.sum(axis=axis)
    s = np.where(ok, x, 0.0).sum(axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n > 0, s / n, np.nan)
        dev = np.where(ok, x - np.expand_dims(mean, axis), 0.0)
        sd = np.where(n > 1, np.sqrt((dev**2).sum(axis=axis) / (n - 1)), np.nan)
    return mean, sd, n


def summary_table(table: Mapping[str, NDArray[np.generic]]) -> dict[str, NDArray[np.generic]]:
    """Mean and SD per percent and side over all cycles (of all trials) of a cycle table.

    Parameters
    ----------
    table : mapping
        A cycle table (:func:`cycle_table` or :func:`concat_tables`), or a DataFrame.

    Returns
    -------
    dict of str to ndarray, each shape (n_sides * 101,)
        ``side``, ``percent``, ``n_cycles`` (cycles of that side), then for each angle
        column ``<Angle>_mean`` and ``<Angle>_sd`` (degrees; sample SD, ddof=1, over the
        cycles that have a value there; NaN with fewer than 2), then ``foot_off_mean`` and
        ``foot_off_sd`` (% of the cycle, the same on every row of a side). A kinetic
        column (``cycles --kinetics``: a cycle off the plates has none on its stance) also
        gets ``<Column>_n``: the cycles its mean and SD at that percent come from.
    """
    side = np.asarray(table["side"]).astype(str)
    angles = [k for k in table if k not in _META]
    kinetic = set(KINETICS.cycle_columns())
    out: dict[str, list[NDArray[np.generic]]] = {"side": [], "percent": [], "n_cycles": []}
    for nm in angles:
        out[f"{nm}_mean"] = []
        out[f"{nm}_sd"] = []
        if nm in kinetic:
            out[f"{nm}_n"] = []
    out["foot_off_mean"] = []
    out["foot_off_sd"] = []
    pct = np.asarray(table["percent"])
    for s in ("L", "R"):
        rows = side == s
        if not rows.any():
            continue
        n = int(rows.sum()) // N_POINTS
        order = np.lexsort((pct[rows],))  # stable: cycles stay in table order per percent
        out["side"].append(np.full(N_POINTS, s, dtype=object))
        out["percent"].append(np.arange(N_POINTS))
        out["n_cycles"].append(np.full(N_POINTS, n, dtype=np.int64))
        for nm in angles:
            x = np.asarray(table[nm], dtype=np.float64)[rows][order].reshape(N_POINTS, n)
            m, sd, count = _nanmean_sd(x, axis=1)
            out[f"{nm}_mean"].append(m)
            out[f"{nm}_sd"].append(sd)
            if nm in kinetic:
                out[f"{nm}_n"].append(count.astype(np.int64))
        fo = np.asarray(table["foot_off"], dtype=np.float64)[rows][order].reshape(N_POINTS, n)[0]
        m, sd, _ = _nanmean_sd(fo[None, :], axis=1)
        out["foot_off_mean"].append(np.full(N_POINTS, m[0]))
        out["foot_off_sd"].append(np.full(N_POINTS, sd[0]))
    return {k: np.concatenate(v) if v else np.zeros(0) for k, v in out.items()}


_META = ("side", "cycle", "percent", "foot_off", "start_frame", "end_frame", "gaps", "trial")


def add_kinetic_columns(table: dict[str, NDArray[np.generic]], trial: Trial,
                        cycles: Sequence[Cycle], plates: Any = None,
                        body_mass: float | None = None) -> Any:
    """Insert the cycle-normalised kinetic columns before ``foot_off`` (issue 12 item 5).

    ``plates`` and ``body_mass`` are passed to :func:`gaitangles.kinetics.compute_kinetics`; the
    :class:`~gaitangles.kinetics.KineticsResult` is returned (its contacts tell which side
    had a valid one).

    Each side's rows get that side's outputs (``LKneeMomentX`` -> ``KneeMomentX``), time-
    normalised as the angles are; cells without a value (no valid contact) stay NaN.
    """
    from .kinetics import compute_kinetics

    result = compute_kinetics(trial, plates=plates, body_mass=body_mass)
    cols = result.columns()
    names = KINETICS.cycle_columns()
    rows = len(table["side"])
    extra = {nm: np.full(rows, np.nan) for nm in names}
    times = sample_times(trial)
    r = 0
    for side in ("L", "R"):
        cyc = [c for c in cycles if c.side == side]
        if not cyc:
            continue
        block = np.stack([cols[side + nm] for nm in names], axis=1)
        data = time_normalise(block, times, np.array([c.start for c in cyc]),
                              np.array([c.end for c in cyc]))
        sl = slice(r, r + len(cyc) * N_POINTS)
        for j, nm in enumerate(names):
            extra[nm][sl] = data[:, :, j].ravel()
        r += len(cyc) * N_POINTS
    keys = list(table)
    at = keys.index("foot_off")
    merged = {k: table[k] for k in keys[:at]}
    merged.update(extra)
    merged.update({k: table[k] for k in keys[at:]})
    table.clear()
    table.update(merged)
    return result
