"""Spatiotemporal gait parameters, computed as Vicon Nexus computes them.

Nexus writes 11 "Gait Cycle Parameters" per side into the C3D group ``ANALYSIS``. They come
from the first gait cycle of each side that holds all its events and from one foot marker
(``TOE``). For the cycle FS1 -> FS2 of a side (two foot strikes of that side), with inside
it the opposite foot off oFO, the opposite foot strike oFS and this side's foot off FO (the
first of each strictly between FS1 and FS2), and ``T = FS2 - FS1`` (s):

=====================  ==========  ====================================================
parameter              unit        definition
=====================  ==========  ====================================================
Cadence                steps/min   ``120 / T`` (two steps per stride)
Walking Speed          m/s         ``Stride Length / T``
Stride Time            s           ``T``
Step Time              s           ``FS2 - oFS``
Opposite Foot Off      %           ``100 (oFO - FS1) / T``
Opposite Foot Contact  %           ``100 (oFS - FS1) / T``
Foot Off               %           ``100 (FO - FS1) / T``
Single Support         s or %      ``oFS - oFO`` (in % of ``T`` when asked)
Double Support         s or %      ``(oFO - FS1) + (FO - oFS)`` (idem)
Stride Length          m           ``|P(FS2) - P(FS1)|``, 3-D, P this side's foot marker
Step Length            m           ``(P(FS2) - Q(oFS)) . u``, Q the other foot's marker,
                                   ``u`` the unit vector of ``P(FS2) - P(FS1)``
Step Width             m           not written by Nexus; see :func:`step_width`
=====================  ==========  ====================================================

The marker sample of an event is its capture frame minus the trial's first frame
(``round(t * rate) + 1 - first_frame``, 0-based): the sample nearest the event time. Event
times are snapped to the frame grid when within float32 noise (:func:`event_time`).
These definitions reproduce the ANALYSIS values of five Nexus files to <= 4e-7 relative
(docs/validation-gait-params.md).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import EventError, GaitParameterWarning, MissingMarkerError
from .events import EVENT_LABELS, foot_events, stride_problems
from .trial import Event, Trial

__all__ = [
    "NEXUS_PARAMETERS",
    "PARAMETERS",
    "SIDES",
    "GaitCycle",
    "CycleParameters",
    "complete_cycles",
    "cycle_parameters",
    "cycle_headings",
    "event_time",
    "heading_changes",
    "turning_message",
    "TURN_LIMIT_DEG",
    "gait_parameters",
    "step_width",
    "stored_parameters",
    "stored_support_unit",
    "parameters_summary",
    "parameters_table",
    "parameters_json",
    "compare_parameters",
    "format_parameter_comparison",
    "pooled_parameters",
    "trial_parameters_table",
    "BATCH_COLUMNS",
]

#: Nexus's 11 parameters, in the order Nexus writes them, with their units.
NEXUS_PARAMETERS: tuple[tuple[str, str], ...] = (
    ("Cadence", "steps/min"),
    ("Walking Speed", "m/s"),
    ("Stride Time", "s"),
    ("Step Time", "s"),
    ("Opposite Foot Off", "%"),
    ("Opposite Foot Contact", "%"),
    ("Foot Off", "%"),
    ("Single Support", "s"),
    ("Double Support", "s"),
    ("Stride Length", "m"),
    ("Step Length", "m"),
)

#: Everything :func:`cycle_parameters` gives: Nexus's 11, then ``Step Width``.
PARAMETERS: tuple[tuple[str, str], ...] = NEXUS_PARAMETERS + (("Step Width", "m"),)

#: Side letters and the context names Nexus uses.
SIDES: dict[str, str] = {"L": "Left", "R": "Right"}

_SUPPORT = ("Single Support", "Double Support")


@dataclasses.dataclass(frozen=True)
class GaitCycle:
    """A gait cycle with all the events Nexus's parameters need.

    Attributes
    ----------
    side : {"L", "R"}
    index : int
        1-based number of the cycle among the side's strike pairs (the numbering of
        :func:`gaitangles.cycles.split_cycles`).
    start, end : Event
        This side's two foot strikes (FS1, FS2).
    opposite_foot_off, opposite_foot_strike, foot_off : Event
        The first opposite foot off, opposite foot strike and own foot off strictly
        between ``start`` and ``end``.
    """

    side: str
    index: int
    start: Event
    end: Event
    opposite_foot_off: Event
    opposite_foot_strike: Event
    foot_off: Event

    @property
    def duration(self) -> float:
        """Stride time ``T`` in s."""
        return self.end.time - self.start.time


@dataclasses.dataclass(frozen=True)
class CycleParameters:
    """The parameters of one cycle of one side.

    Attributes
    ----------
    side : {"Left", "Right"}
    cycle : int
        :attr:`GaitCycle.index`.
    values : mapping of str to float
        Parameter name (:data:`PARAMETERS`) to value; NaN when a marker sample is missing.
    units : mapping of str to str
        Parameter name to unit.
    """

    side: str
    cycle: int
    values: Mapping[str, float]
    units: Mapping[str, str]


def complete_cycles(
    events: Iterable[Event], side: str, *, where: str | None = None
) -> tuple[GaitCycle, ...]:
    """The cycles of one side that hold all the events the parameters need, in order.

    Parameters
    ----------
    events : iterable of Event
        Any events (only left/right foot strikes and foot offs are used).
    side : {"L", "R"}
    where : str, optional
        Names the trial in warnings.

    Returns
    -------
    tuple of GaitCycle
        In time order; a strike pair without an opposite foot off, an opposite foot strike
        or an own foot off strictly inside it is skipped (its number is still used), and
        so is one that fails :func:`gaitangles.events.stride_problems` (two strides: a
        missed foot strike; an implausible duration), and (with a warning) one whose
        events are not in walking order ``FS1 < oFO < oFS < FO < FS2`` (the first of each
        inside the pair).

    Warns
    -----
    GaitParameterWarning
        A cycle left out for events out of order (names the events and their frames).
    """
    evs = foot_events(events)
    other = "R" if side == "L" else "L"
    pairs = []
    for s in "LR":
        st = [e.time for e in evs if e.side == s and e.label == EVENT_LABELS[0]]
        pairs += [(s, a, b) for a, b in zip(st[:-1], st[1:], strict=False) if b > a]
    implausible = {(pairs[k][0], pairs[k][1]) for k in stride_problems(pairs, evs)}

    def of(s: str, label: str) -> list[Event]:
        return [e for e in evs if e.side == s and e.label == label]

    strikes = of(side, EVENT_LABELS[0])
    a_t = np.array([e.time for e in strikes[:-1]], dtype=np.float64)
    b_t = np.array([e.time for e in strikes[1:]], dtype=np.float64)

    def firsts(items: list[Event]) -> list[Event | None]:
        # per strike pair, the first of ``items`` (time-sorted) strictly inside it: a
        # binary search per pair, not a scan of every event
        t = np.array([e.time for e in items], dtype=np.float64)
        i = np.searchsorted(t, a_t, side="right")
        inside = i < t.size
        with np.errstate(invalid="ignore"):
            inside[inside] = t[i[inside]] < b_t[inside]
        return [items[j] if ok else None for j, ok in zip(i.tolist(), inside.tolist(),
                                                        strict=True)]

    o_offs, o_strikes, offs = (firsts(of(s, lab)) for s, lab in (
        (other, EVENT_LABELS[1]), (other, EVENT_LABELS[0]), (side, EVENT_LABELS[1])))

    out: list[GaitCycle] = []
    k = 0
    for p, (a, b) in enumerate(zip(strikes[:-1], strikes[1:], strict=False)):
        if not b.time > a.time:
            continue
        k += 1
        ofo, ofs, fo = o_offs[p], o_strikes[p], offs[p]
        if ofo is None or ofs is None or fo is None or (side, a.time) in implausible:
            continue
        if not ofo.time < ofs.time < fo.time:
            named = (("FS1", a), ("oFO", ofo), ("oFS", ofs), ("FO", fo), ("FS2", b))
            order = ", ".join(f"{n} {e.frame}" for n, e in sorted(
                named, key=lambda ne: ne[1].time))
            warnings.warn(GaitParameterWarning(
                f"{where + ': ' if where else ''}{SIDES[side]} cycle {k} (frames {a.frame}-"
                f"{b.frame}) left out: its events are out of order ({order}; a gait cycle "
                "needs FS1 < oFO < oFS < FO < FS2, the opposite foot off, opposite foot "
                "strike and own foot off in this order)"), stacklevel=2)
            continue
        out.append(GaitCycle(side, k, a, b, ofo, ofs, fo))
    return tuple(out)


def stored_parameters(trial: Trial) -> dict[str, dict[str, tuple[float, str]]]:
    """The parameters Nexus stored in the trial's ``ANALYSIS`` group.

    Returns
    -------
    dict
        ``{"Left": {"Cadence": (value, unit), ...}, "Right": {...}}`` for the contexts
        ``Left`` / ``Right``, as stored (units as written: ``steps/min``, ``m``...); empty
        when the file has no ANALYSIS group (or it is malformed).
    """
    group = trial.parameters.get("ANALYSIS") if trial.parameters else None
    if not group:
        return {}
    try:
        names = list(group["NAMES"])
        contexts = list(group["CONTEXTS"])
        values = [float(v) for v in np.ravel(group["VALUES"])]
        units = list(group.get("UNITS", [""] * len(names)))
    except (KeyError, TypeError, ValueError):
        return {}
    n = min(len(names), len(contexts), len(values), len(units))
    out: dict[str, dict[str, tuple[float, str]]] = {}
    for name, ctx, val, unit in zip(names[:n], contexts[:n], values[:n], units[:n],
                                    strict=True):
        side = str(ctx).strip()
        if side in SIDES.values():
            out.setdefault(side, {})[str(name).strip()] = (val, str(unit).strip())
    return out


def stored_support_unit(trial: Trial) -> str | None:
    """The unit of the support times in the trial's ANALYSIS group.

    Parameters
    ----------
    trial : Trial

    Returns
    -------
    {"s", "%"} or None
        The unit of the first stored Single / Double Support; None when none is stored.
    """
    for side in stored_parameters(trial).values():
        for name in _SUPPORT:
            if name in side and side[name][1] in ("s", "%"):
                return side[name][1]
    return None


def _sample(trial: Trial, event: Event) -> int:
    """0-based sample of an event: its capture frame minus the first exported frame."""
    return int(event.frame) - int(trial.first_frame)


#: Distance from the frame grid (in frames) under which an event time is float32 noise.
SNAP_FRAMES = 1e-3


def event_time(event: Event, rate: float) -> float:
    """An event's time in s, snapped to the frame grid when it lies within float32 noise.

    C3D files store event times as float32 (``0.2`` is stored as 0.2000000030): a time
    within :data:`SNAP_FRAMES` frames of ``k / rate`` becomes ``k / rate`` exactly; a
    genuine sub-frame event (e.g. gait-pig-nz's at 566.5 frames) is kept as stored.

    Parameters
    ----------
    event : Event
    rate : float
        Point rate, Hz.

    Returns
    -------
    float
        Seconds.
    """
    x = float(event.time) * rate
    k = round(x)
    return k / rate if abs(x - k) <= SNAP_FRAMES else float(event.time)


def _marker(trial: Trial, side: str, foot_marker: str) -> NDArray[np.float64]:
    label = side + foot_marker
    if label not in trial.markers:
        feet = [k for k in ("HEE", "ANK", "TOE", "MT2", "MT5", "MT1")
                if side + k in trial.markers and k != foot_marker]
        hint = f" (this file has {', '.join(side + f for f in feet)})" if feet else ""
        raise MissingMarkerError(
            f"{trial.source or trial.name}: the foot marker {label} is missing (needed for "
            f"the stride and step lengths); another foot_marker is needed{hint}"
        ).with_hint("foot_marker")
    return trial.markers[label]


def step_width(
    this_start: NDArray[np.float64],
    this_end: NDArray[np.float64],
    other: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Step width: the opposite foot's distance from this foot's line of progression.

    The line runs through this foot's marker at its two foot strikes (FS1, FS2); the width
    is the distance of the opposite foot's marker at the opposite foot strike (oFS) from
    that line, in the horizontal plane (lab Z up: the vertical components are dropped).

    Parameters
    ----------
    this_start, this_end, other : ndarray, shape (..., 3)
        Positions (any length unit; the result is in the same unit).

    Returns
    -------
    ndarray, shape (...)
        Unsigned width; NaN when the two strikes coincide horizontally.
    """
    a = np.asarray(this_start, dtype=np.float64)[..., :2]
    b = np.asarray(this_end, dtype=np.float64)[..., :2]
    q = np.asarray(other, dtype=np.float64)[..., :2]
    d = b - a
    r = q - a
    cross = d[..., 0] * r[..., 1] - d[..., 1] * r[..., 0]
    norm = np.hypot(d[..., 0], d[..., 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(norm > 0, np.abs(cross) / norm, np.nan)


#: Heading change (deg) between two cycles of a trial beyond which it is not straight walking.
TURN_LIMIT_DEG = 20.0


def cycle_headings(
    trial: Trial,
    cycles: Iterable[GaitCycle],
    *,
    foot_marker: str = "TOE",
) -> dict[tuple[str, int], float]:
    """The walking direction of each cycle: the heading of its stride vector.

    Parameters
    ----------
    trial : Trial
    cycles : iterable of GaitCycle
    foot_marker : str
        Foot marker without side.

    Returns
    -------
    dict
        ``{(side, cycle index): heading}``, degrees in (-180, 180], the direction of
        ``P(FS2) - P(FS1)`` in the horizontal plane (lab Z up) from the lab X axis; cycles
        whose marker is missing (or outside the frames) at a strike are left out.
    """
    out: dict[tuple[str, int], float] = {}
    for c in cycles:
        label = c.side + foot_marker
        if label not in trial.markers:
            continue
        i, j = _sample(trial, c.start), _sample(trial, c.end)
        if min(i, j) < 0 or max(i, j) >= trial.n_frames:
            continue
        d = trial.markers[label][j, :2] - trial.markers[label][i, :2]
        if np.isfinite(d).all() and np.hypot(*d) > 0:
            out[(c.side, c.index)] = math.degrees(math.atan2(d[1], d[0]))
    return out


def heading_changes(headings: Mapping[tuple[str, int], float]) -> dict[tuple[str, int],
                                                                       tuple[float, str]]:
    """Per cycle, its largest heading difference from another cycle of the trial.

    Parameters
    ----------
    headings : mapping
        :func:`cycle_headings` of every cycle of one trial (both sides).

    Returns
    -------
    dict
        ``{(side, index): (change in deg, 0..180, "<Side> cycle <n>" of the other cycle)}``;
        empty with fewer than two cycles.
    """
    keys = list(headings)
    h = np.array([headings[k] for k in keys], dtype=np.float64)
    out: dict[tuple[str, int], tuple[float, str]] = {}
    if h.size < 2:
        return out
    change, other = _farthest_headings(h)
    for k, c, j in zip(keys, change.tolist(), other.tolist(), strict=True):
        out[k] = (c, f"{SIDES[keys[j][0]]} cycle {keys[j][1]}")
    return out


def _circular_diff(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``|a - b|`` around the circle, degrees in [0, 180] (the formula of the change)."""
    return np.abs((a - b + 180.0) % 360.0 - 180.0)


#: Headings this close (deg) to a cycle's opposite direction are all evaluated exactly.
_ANTIPODE_SLACK_DEG = 1e-6


def _farthest_headings(h: NDArray[np.float64]) -> tuple[NDArray[np.float64],
                                                        NDArray[np.int64]]:
    """For each heading, the largest circular difference to any heading, and whose.

    The same as the row maxima (and first argmax) of the full ``(n, n)`` matrix of
    :func:`_circular_diff`, in O(n log n) time and O(n) memory: the heading farthest from
    ``h[i]`` is the one nearest its opposite direction, so only the distinct headings next
    to the opposite direction in sorted order (and any that tie with them) are evaluated.

    Parameters
    ----------
    h : ndarray, shape (n,)
        Finite headings, degrees.

    Returns
    -------
    change : ndarray, shape (n,)
        Degrees, 0..180.
    other : ndarray of int, shape (n,)
        The first index (in ``h``'s order) of a heading at that difference.
    """
    n = h.size
    # distinct headings on the circle, sorted by their angle in [-180, 180)
    w = (h + 180.0) % 360.0 - 180.0
    order = np.lexsort((h, w))
    ws, hs = w[order], h[order]
    new = np.ones(n, dtype=bool)
    new[1:] = hs[1:] != hs[:-1]
    starts = np.flatnonzero(new)
    u_h, u_w = hs[starts], ws[starts]  # one per distinct heading value
    u_first = np.minimum.reduceat(order, starts)  # its first index in h
    m = u_h.size
    anti = np.where(w >= 0.0, w - 180.0, w + 180.0)
    lo = np.searchsorted(u_w, anti - _ANTIPODE_SLACK_DEG, side="left") - 1
    hi = np.searchsorted(u_w, anti + _ANTIPODE_SLACK_DEG, side="right")
    change = np.full(n, -np.inf)
    # the window lo..hi around each opposite direction (cyclic), evaluated exactly
    width = int((hi - lo).max()) + 1
    for step in range(min(width, m)):
        j = (lo + step) % m
        live = lo + step <= hi
        change = np.where(live, np.maximum(change, _circular_diff(h, u_h[j])), change)
    other = np.full(n, n, dtype=np.int64)
    # every distinct heading at the maximum: the window's, then outward on either side
    # while the difference stays at the maximum (it only falls away from the opposite)
    for direction, edge in ((-1, lo), (1, hi)):
        j = edge.copy()
        steps = np.zeros(n, dtype=np.int64)
        live = np.ones(n, dtype=bool)
        while live.any():
            jm = j % m
            d = _circular_diff(h, u_h[jm])
            live &= (d == change) & (steps < m)
            other = np.where(live, np.minimum(other, u_first[jm]), other)
            j += direction
            steps += 1
    for step in range(min(width, m)):
        j = (lo + step) % m
        tie = (lo + step <= hi) & (_circular_diff(h, u_h[j]) == change)
        other = np.where(tie, np.minimum(other, u_first[j]), other)
    return change, other


def turning_message(
    where: str, changes: Mapping[tuple[str, int], tuple[float, str]],
    keep: Iterable[tuple[str, int]] | None = None, *, limit: float = TURN_LIMIT_DEG,
) -> str | None:
    """The warning for cycles whose heading changes by more than ``limit`` (None if none).

    Parameters
    ----------
    where : str
        Names the trial.
    changes : mapping
        :func:`heading_changes`.
    keep : iterable of (side, index), optional
        Only these cycles are named (the ones used); all by default.
    limit : float
        Degrees.
    """
    wanted = set(changes) if keep is None else set(keep)
    bad = [f"{SIDES[k[0]]} cycle {k[1]} {v[0]:.0f} deg from {v[1]}"
           for k, v in sorted(changes.items()) if k in wanted and v[0] > limit]
    if not bad:
        return None
    return (f"{where}: the walking direction changes by more than {limit:.0f} deg within the "
            f"trial (a turn, not straight walking: {'; '.join(bad)}); the parameters and "
            "scores of these cycles are not those of straight gait")


def cycle_parameters(
    trial: Trial,
    cycle: GaitCycle,
    *,
    foot_marker: str = "TOE",
    support_unit: str = "s",
) -> CycleParameters:
    """Nexus's parameters (and Step Width) of one cycle.

    Parameters
    ----------
    trial : Trial
        Markers in mm (converted to m here).
    cycle : GaitCycle
        From :func:`complete_cycles`.
    foot_marker : str
        The foot marker without side (``"TOE"``, Nexus's choice; ``"HEE"``, ``"ANK"``...).
    support_unit : {"s", "%"}
        Unit of Single Support and Double Support (s, or % of the stride time).

    Returns
    -------
    CycleParameters

    Raises
    ------
    MissingMarkerError
        ``<side><foot_marker>`` of either side is absent.
    EventError
        An event lies outside the trial's frames.
    """
    if support_unit not in ("s", "%"):
        raise ValueError(f"support_unit must be 's' or '%', got {support_unit!r}")
    side, other = cycle.side, ("R" if cycle.side == "L" else "L")
    p = _marker(trial, side, foot_marker)
    q = _marker(trial, other, foot_marker)
    idx = [_sample(trial, e) for e in (cycle.start, cycle.end, cycle.opposite_foot_strike)]
    if min(idx) < 0 or max(idx) >= trial.n_frames:
        raise EventError(
            f"{trial.source or trial.name}: {SIDES[side]} cycle {cycle.index} has an event "
            "outside the exported frames; the parameters need the marker at each strike"
        )
    # only the three samples are scaled to m (the whole trajectory per cycle made the
    # parameters of every cycle cost O(n_frames): quadratic in a long trial)
    p1, p2, qo = p[idx[0]] / 1000.0, p[idx[1]] / 1000.0, q[idx[2]] / 1000.0
    rate = float(trial.rate)
    fs1, fs2 = event_time(cycle.start, rate), event_time(cycle.end, rate)
    ofo, ofs, fo = (event_time(e, rate) for e in (cycle.opposite_foot_off,
                                                  cycle.opposite_foot_strike, cycle.foot_off))
    t = fs2 - fs1
    stride = p2 - p1
    stride_len = float(np.linalg.norm(stride))
    with np.errstate(invalid="ignore", divide="ignore"):
        step_len = float(np.dot(p2 - qo, stride / stride_len)) if stride_len > 0 else math.nan
    single, double = ofs - ofo, (ofo - fs1) + (fo - ofs)
    if support_unit == "%":
        single, double = 100.0 * single / t, 100.0 * double / t
    values = {
        "Cadence": 120.0 / t,
        "Walking Speed": stride_len / t,
        "Stride Time": t,
        "Step Time": fs2 - ofs,
        "Opposite Foot Off": 100.0 * (ofo - fs1) / t,
        "Opposite Foot Contact": 100.0 * (ofs - fs1) / t,
        "Foot Off": 100.0 * (fo - fs1) / t,
        "Single Support": single,
        "Double Support": double,
        "Stride Length": stride_len,
        "Step Length": step_len,
        "Step Width": float(step_width(p1, p2, qo)),
    }
    units = {name: unit for name, unit in PARAMETERS}
    units["Single Support"] = units["Double Support"] = support_unit
    return CycleParameters(SIDES[side], cycle.index, values, units)


def gait_parameters(
    trial: Trial,
    events: Sequence[Event] | None = None,
    *,
    foot_marker: str = "TOE",
    support_unit: str | None = None,
    all_cycles: bool = False,
) -> dict[str, list[CycleParameters]]:
    """Spatiotemporal parameters per side, as Nexus computes them.

    Parameters
    ----------
    trial : Trial
    events : sequence of Event, optional
        The foot events (stored, detected or read from a CSV); the trial's own by default.
    foot_marker : str
        Foot marker without side; ``"TOE"`` is what Nexus uses.
    support_unit : {"s", "%"}, optional
        Unit of the support times; by default the one the trial's ANALYSIS group uses,
        else ``"s"``.
    all_cycles : bool
        Every complete cycle of each side instead of only the first (Nexus).

    Returns
    -------
    dict
        ``{"Left": [CycleParameters, ...], "Right": [...]}``; a side without a complete
        cycle is left out (with a warning).

    Raises
    ------
    EventError
        No foot events, or no side has a complete cycle.
    MissingMarkerError
        The foot marker is absent.

    Warns
    -----
    GaitParameterWarning
        A side has no complete cycle; the marker is missing at an event (values NaN); a
        cycle's events are out of order (:func:`complete_cycles`); the heading of a cycle
        used differs by more than :data:`TURN_LIMIT_DEG` from another complete cycle's
        (:func:`heading_changes`: a turning trial).
    """
    if events is None:
        from .events import trial_events

        events = trial_events(trial)
    where = str(trial.source or trial.name)
    evs = foot_events(events)
    if not evs:
        raise EventError(
            f"{where}: no foot strike / foot off events (the parameters are computed "
            "between events); give the trial's events"
        ).with_hint("events")
    unit = support_unit or stored_support_unit(trial) or "s"
    out: dict[str, list[CycleParameters]] = {}
    missing: list[str] = []
    accepted: dict[str, tuple[GaitCycle, ...]] = {}
    for s in ("L", "R"):
        cycles = complete_cycles(evs, s, where=where)
        if not cycles:
            missing.append(SIDES[s])
            continue
        accepted[s] = cycles
        chosen = cycles if all_cycles else cycles[:1]
        res = [cycle_parameters(trial, c, foot_marker=foot_marker, support_unit=unit)
               for c in chosen]
        gappy = [r.cycle for r in res if not all(np.isfinite(list(r.values.values())))]
        if gappy:
            warnings.warn(GaitParameterWarning(
                f"{where}: {SIDES[s]} cycle(s) {', '.join(map(str, gappy))}: the "
                f"{foot_marker} marker is missing at a foot strike; lengths, speed and step "
                "width are NaN"), stacklevel=2)
        out[SIDES[s]] = res
    need = ("a cycle needs two foot strikes of one side with, between them, a foot off "
            "of each side and a foot strike of the other")
    if not out:
        raise EventError(
            f"{where}: no side has a complete gait cycle ({len(evs)} foot events; {need}); "
            "give other events"
        ).with_hint("events")
    for side in missing:
        warnings.warn(GaitParameterWarning(
            f"{where}: the {side} side has no complete gait cycle ({need}); its parameters "
            "are left out"), stacklevel=2)
    changes = heading_changes(cycle_headings(
        trial, [c for cs in accepted.values() for c in cs], foot_marker=foot_marker))
    used = [(s, r.cycle) for s, name in SIDES.items() for r in out.get(name, [])]
    msg = turning_message(where, changes, used)
    if msg:
        warnings.warn(GaitParameterWarning(msg), stacklevel=2)
    return out


def parameters_summary(cycles: Sequence[CycleParameters]) -> dict[str, dict[str, Any]]:
    """Mean and sample SD (ddof 1) of each parameter over the cycles of one side.

    Returns
    -------
    dict
        ``{name: {"mean": float, "sd": float, "n": int, "unit": str}}``; the SD is NaN with
        fewer than 2 cycles; NaN values are left out.
    """
    out: dict[str, dict[str, Any]] = {}
    if not cycles:
        return out
    for name in cycles[0].values:
        x = np.array([c.values[name] for c in cycles], dtype=np.float64)
        x = x[np.isfinite(x)]
        out[name] = {
            "mean": float(x.mean()) if x.size else math.nan,
            "sd": float(x.std(ddof=1)) if x.size > 1 else math.nan,
            "n": int(x.size),
            "unit": cycles[0].units[name],
        }
    return out


def parameters_table(
    result: Mapping[str, Sequence[CycleParameters]], *, all_cycles: bool = False
) -> dict[str, NDArray[np.generic]]:
    """The long table of :func:`gait_parameters`'s result.

    Parameters
    ----------
    result : mapping
        ``{"Left": [CycleParameters, ...], ...}``.
    all_cycles : bool
        Add a column ``cycle`` (the cycle number, then ``mean`` and ``sd`` rows per side).

    Returns
    -------
    dict of str to ndarray, each shape (n_rows,)
        ``side`` (Left/Right), [``cycle``], ``parameter``, ``value``, ``unit``.
    """
    rows: list[tuple[str, str, str, float, str]] = []
    for side, cycles in result.items():
        if not all_cycles:
            c = cycles[0]
            rows += [(side, "", k, v, c.units[k]) for k, v in c.values.items()]
            continue
        for c in cycles:
            rows += [(side, str(c.cycle), k, v, c.units[k]) for k, v in c.values.items()]
        summ = parameters_summary(cycles)
        for stat in ("mean", "sd"):
            rows += [(side, stat, k, s[stat], s["unit"]) for k, s in summ.items()]
    table: dict[str, NDArray[np.generic]] = {
        "side": np.array([r[0] for r in rows], dtype=object)}
    if all_cycles:
        table["cycle"] = np.array([r[1] for r in rows], dtype=object)
    table["parameter"] = np.array([r[2] for r in rows], dtype=object)
    table["value"] = np.array([r[3] for r in rows], dtype=np.float64)
    table["unit"] = np.array([r[4] for r in rows], dtype=object)
    return table


def parameters_json(
    result: Mapping[str, Sequence[CycleParameters]], *, all_cycles: bool = False
) -> dict[str, dict[str, dict[str, Any]]]:
    """The JSON form of :func:`gait_parameters`'s result.

    Parameters
    ----------
    result : mapping
        ``{"Left": [CycleParameters, ...], ...}``.
    all_cycles : bool
        Summarise every cycle instead of showing the first.

    Returns
    -------
    dict
        ``{"Left": {"Cadence": {"value": .., "unit": ..}, ...}, ...}``. With ``all_cycles``
        each entry's ``value`` is the mean over the side's cycles and it also holds ``sd``,
        ``n`` and ``cycles`` (``{cycle number: value}``). NaN becomes ``None``.
    """
    def num(x: float) -> float | None:
        return float(x) if np.isfinite(x) else None

    out: dict[str, dict[str, dict[str, Any]]] = {}
    for side, cycles in result.items():
        if not all_cycles:
            c = cycles[0]
            out[side] = {k: {"value": num(v), "unit": c.units[k]} for k, v in c.values.items()}
            continue
        summ = parameters_summary(cycles)
        out[side] = {
            k: {"value": num(s["mean"]), "unit": s["unit"], "sd": num(s["sd"]), "n": s["n"],
                "cycles": {str(c.cycle): num(c.values[k]) for c in cycles}}
            for k, s in summ.items()
        }
    return out


def compare_parameters(
    trial: Trial, events: Sequence[Event] | None = None, *, foot_marker: str = "TOE"
) -> list[dict[str, Any]]:
    """Our parameters against those Nexus stored in the trial's ANALYSIS group.

    Parameters
    ----------
    trial : Trial
    events : sequence of Event, optional
        The trial's own by default (the events Nexus computed its values from).
    foot_marker : str

    Returns
    -------
    list of dict
        One per stored value whose name and unit we compute: ``side``, ``parameter``,
        ``unit``, ``stored``, ``ours``, ``diff`` (ours - stored) and ``rel_diff``
        (``|diff| / |stored|``); empty when nothing is stored. Values stored in other units
        (old VCM files: ``mm``, ``1/s``) are left out.

    Raises
    ------
    EventError, MissingMarkerError
        As :func:`gait_parameters`.
    """
    stored = stored_parameters(trial)
    if not stored:
        return []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GaitParameterWarning)
        ours = gait_parameters(trial, events, foot_marker=foot_marker)
    rows: list[dict[str, Any]] = []
    for side, values in stored.items():
        if side not in ours:
            continue
        c = ours[side][0]
        for name, (ref, unit) in values.items():
            if name not in c.values or c.units[name] != unit:
                continue
            v = c.values[name]
            rows.append({"side": side, "parameter": name, "unit": unit, "stored": ref,
                         "ours": v, "diff": v - ref,
                         "rel_diff": abs(v - ref) / abs(ref) if ref else abs(v - ref)})
    return rows


def format_parameter_comparison(rows: Sequence[Mapping[str, Any]]) -> str:
    """A plain-text table of :func:`compare_parameters`'s rows.

    Parameters
    ----------
    rows : sequence of mapping
        ``side``, ``parameter``, ``unit``, ``stored``, ``ours``, ``rel_diff``.

    Returns
    -------
    str
        A header line and one line per row (Nexus's value, ours, relative difference).
    """
    lines = [f"{'side':<7}{'parameter':<23}{'unit':<11}{'Nexus':>12}{'ours':>12}"
             f"{'rel diff':>11}"]
    for r in rows:
        lines.append(f"{r['side']:<7}{r['parameter']:<23}{r['unit']:<11}{r['stored']:>12.6g}"
                     f"{r['ours']:>12.6g}{r['rel_diff']:>11.2e}")
    return "\n".join(lines)


def pooled_parameters(
    results: Sequence[Mapping[str, Sequence[CycleParameters]]],
) -> list[dict[str, Any]]:
    """Mean and SD of each (parameter, unit) over every cycle of every result, sides pooled.

    Parameters
    ----------
    results : sequence of mapping
        :func:`gait_parameters` results (usually ``all_cycles=True``) of several trials.

    Returns
    -------
    list of dict
        ``{"parameter", "unit", "mean", "sd", "n"}`` in :data:`PARAMETERS` order (SD ddof 1,
        NaN with fewer than 2 values; NaN values left out).
    """
    values: dict[tuple[str, str], list[float]] = {}
    for res in results:
        for cycles in res.values():
            for c in cycles:
                for name, v in c.values.items():
                    values.setdefault((name, c.units[name]), []).append(v)
    out = []
    for (name, unit), vs in values.items():
        x = np.array(vs, dtype=np.float64)
        x = x[np.isfinite(x)]
        out.append({"parameter": name, "unit": unit,
                    "mean": float(x.mean()) if x.size else None,
                    "sd": float(x.std(ddof=1)) if x.size > 1 else None, "n": int(x.size)})
    return out


#: Columns of :func:`trial_parameters_table` (``batch --gait-params``).
BATCH_COLUMNS = ("trial", "side", "cycle", "parameter", "value", "unit")


def trial_parameters_table(trial: Trial, name: str) -> dict[str, NDArray[np.generic]]:
    """Every complete cycle's parameters of one trial, as rows of ``batch --gait-params``.

    Parameters
    ----------
    trial : Trial
        With its stored events; support times in s, TOE markers.
    name : str
        The trial's name in the dataset.

    Returns
    -------
    dict of str to ndarray
        Columns :data:`BATCH_COLUMNS`: ``cycle`` is the cycle number (int), ``side``
        ``Left``/``Right``. No rows (and a warning) when nothing can be computed.

    Warns
    -----
    GaitParameterWarning
        Nothing can be computed; and :func:`gait_parameters`'s warnings.
    """
    from .errors import GaitAnglesError

    rows: list[tuple[str, int, str, float, str]] = []
    try:
        # its warnings (a side without a cycle, events out of order, a turn) are the
        # trial's: batch records them in the outcome
        res = gait_parameters(trial, support_unit="s", all_cycles=True)
        for side, cycles in res.items():
            for c in cycles:
                rows += [(side, c.cycle, k, v, c.units[k]) for k, v in c.values.items()]
    except GaitAnglesError as exc:
        warnings.warn(GaitParameterWarning(
            f"no gait parameters: {' '.join(str(exc).split())}"), stacklevel=2)
    return {
        "trial": np.full(len(rows), name, dtype=object),
        "side": np.array([r[0] for r in rows], dtype=object),
        "cycle": np.array([r[1] for r in rows], dtype=np.int64),
        "parameter": np.array([r[2] for r in rows], dtype=object),
        "value": np.array([r[3] for r in rows], dtype=np.float64),
        "unit": np.array([r[4] for r in rows], dtype=object),
    }
