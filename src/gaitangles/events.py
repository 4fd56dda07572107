"""Gait events: foot strike and foot off, from the file, from a CSV, or detected.

Three sources, one result (a tuple of :class:`~gaitangles.Event`, sorted by time):

* :func:`trial_events`: the events Vicon stored in the C3D ``EVENT`` group (the reader has
  already normalised labels and contexts and turned ``EVENT:TIMES`` into seconds), restricted
  to the exported frames;
* :func:`read_events_csv`: a CSV with columns ``side,event,frame[,time]``;
* :func:`detect_events`: kinematic detection after Zeni et al. (2008): foot strike at the
  forward-most excursion of the heel relative to the pelvis, foot off at the rearmost
  excursion of the toe, along the direction the pelvis faces.

Times are seconds from the start of the capture (Vicon's ``EVENT:TIMES``); capture frame
``f`` lies at ``(f - 1) / rate`` s, so sample ``i`` of a trial lies at
``(first_frame - 1 + i) / rate`` s (:func:`sample_times`).
"""

from __future__ import annotations

import csv
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TypedDict

import numpy as np
from numpy.typing import NDArray

from .errors import EventError, MissingMarkerError, NoGaitWarning
from .geometry import frames_cf, rows_finite
from .trial import Event, Trial

__all__ = [
    "detection_accuracy",
    "EVENT_LABELS",
    "sample_times",
    "event_sample",
    "trial_events",
    "read_events_csv",
    "events_table",
    "detect_events",
    "progression_signals",
    "foot_events",
    "gait_events",
    "match_events",
    "check_events",
    "walking_motion",
    "MIN_STEP_MM",
    "stride_problems",
    "CYCLE_RATIO_RANGE",
    "CYCLE_SECONDS_RANGE",
]

#: The two gait events, as Vicon labels them.
EVENT_LABELS: tuple[str, str] = ("Foot Strike", "Foot Off")

_SIDE_CONTEXT = {"L": "Left", "R": "Right"}


def sample_times(trial: Trial) -> NDArray[np.float64]:
    """Capture time of every sample, shape (n_frames,), in s (``(frame - 1) / rate``)."""
    return (trial.frames.astype(np.float64) - 1.0) / trial.rate


def event_sample(trial: Trial, event: Event) -> float:
    """Fractional sample index of an event in the trial's arrays (0 = first exported frame)."""
    return event.time * trial.rate + 1.0 - trial.first_frame


def _inside(trial: Trial, event: Event) -> bool:
    # the same rule as the capture frame: round(time * rate) + 1 within the exported frames
    return trial.first_frame <= event.frame <= trial.first_frame + trial.n_frames - 1


def foot_events(events: Iterable[Event]) -> tuple[Event, ...]:
    """Only the left/right foot strikes and foot offs, sorted by time; an event listed
    twice (the same side and label on the same capture frame: events detected twice, or
    merged from two sources) is kept once."""
    out = [e for e in events if e.label in EVENT_LABELS and e.side is not None]
    out.sort(key=lambda e: (e.time, e.context))
    seen: set[tuple[str | None, str, int]] = set()
    once = []
    for e in out:
        key = (e.side, e.label, e.frame)
        if key not in seen:
            seen.add(key)
            once.append(e)
    return tuple(once)


def _warn_repeated(events: Iterable[Event], kept: Sequence[Event], where: object) -> None:
    """A warning when :func:`foot_events` kept fewer events than ``events`` holds."""
    listed = sorted((e for e in events if e.label in EVENT_LABELS and e.side is not None),
                    key=lambda e: (e.time, e.context))
    if len(listed) == len(kept):
        return
    import warnings

    from .errors import CycleWarning

    seen: set[tuple[str | None, str, int]] = set()
    first = listed[0]
    for e in listed:
        key = (e.side, e.label, e.frame)
        if key in seen:
            first = e
            break
        seen.add(key)
    warnings.warn(CycleWarning(
        f"{where}: {len(listed) - len(kept)} foot event(s) listed twice (the same side, "
        f"event and frame; first: {first.context} {first.label} at frame {first.frame}); "
        "each is used once"), stacklevel=3)


def _warn_sideless(events: Iterable[Event], where: object) -> None:
    """A warning for foot strikes / foot offs whose context names no side (``General``):
    they are left out, and before this nothing said so (``events`` printed a header only)."""
    lost = [e for e in events if e.label in EVENT_LABELS and e.side is None]
    if not lost:
        return
    import warnings

    from .errors import CycleWarning

    contexts = sorted({e.context for e in lost})
    warnings.warn(CycleWarning(
        f"{where}: {len(lost)} {'/'.join(sorted({e.label for e in lost}))} event(s) with "
        f"context {', '.join(repr(c) for c in contexts)} name no foot and are left out; "
        "set their context to Left or Right in Nexus, or detect the events from the "
        "markers instead"), stacklevel=3)


def trial_events(trial: Trial, *, inside: bool = True) -> tuple[Event, ...]:
    """Foot strikes and foot offs stored in the trial.

    Parameters
    ----------
    trial : Trial
    inside : bool
        Drop the events whose capture frame lies outside the exported frames (Vicon keeps
        events of the whole capture, e.g. biomechZoo HC040A14 spans frames 105-592 while
        the file holds 207-399).

    Returns
    -------
    tuple of Event
        Sorted by time; ``General`` events and other labels are left out.
    """
    evs = foot_events(trial.events)
    _warn_repeated(trial.events, evs, trial.source or trial.name)
    _warn_sideless(trial.events, trial.source or trial.name)
    if inside:
        evs = tuple(e for e in evs if _inside(trial, e))
    return evs


def _parse_side(value: str, where: str) -> str:
    v = value.strip().lower()
    if v in ("l", "left"):
        return "L"
    if v in ("r", "right"):
        return "R"
    raise EventError(f"{where}: side must be L or R (or Left/Right), got {value!r}")


def _parse_label(value: str, where: str) -> str:
    from .io._common import normalise_event_label

    lab = normalise_event_label(value)
    if lab not in EVENT_LABELS:
        raise EventError(
            f"{where}: event must be 'Foot Strike' or 'Foot Off' (or FS/FO), got {value!r}"
        )
    return lab


def _parquet_rows(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    """Columns and rows (as text) of an events Parquet file (``events -o ev.parquet``)."""
    from ._optional import require

    require("pyarrow", f"reading {path.name} (Parquet)")
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except Exception as exc:  # pyarrow's errors are not one family
        raise EventError(
            f"{path}: not a readable Parquet events file ({' '.join(str(exc).split())}); "
            "write it with 'gaitangles events -o ev.parquet' or give a CSV"
        ) from None
    names = list(table.column_names)
    cols = {k: table.column(k).to_pylist() for k in names}
    rows = [{k: "" if cols[k][i] is None else str(cols[k][i]) for k in names}
            for i in range(table.num_rows)]
    return names, rows


def _events_rows(path: Path) -> tuple[list[str], Iterable[dict[str, str]]]:
    """Columns and rows of an events CSV, or of a Parquet events file (by content)."""
    import io

    with open(path, "rb") as fh:
        data = fh.read()
    if data[:4] == b"PAR1" or path.suffix.lower() == ".parquet":
        return _parquet_rows(path)
    try:
        if data[:2] in (b"\xff\xfe", b"\xfe\xff"):  # a spreadsheet's "Unicode text"
            text = data.decode("utf-16")
        else:
            text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise EventError(
            f"{path}: not a text CSV (not UTF-8); give the events as a CSV with columns "
            "side,event,frame[,time] (as 'gaitangles events -o ev.csv' writes) or a "
            ".parquet written by 'gaitangles events'"
        ) from None
    first = text.split("\n", 1)[0]
    delim = max(",;\t", key=first.count)  # a spreadsheet may save with ';' or tabs
    reader = csv.DictReader(io.StringIO(text, newline=""), delimiter=delim)
    return list(reader.fieldnames or []), reader


def read_events_csv(
    path: str | os.PathLike[str], rate: float, *, trial: Trial | None = None
) -> tuple[Event, ...]:
    """Read events from a CSV with columns ``side,event,frame[,time]``.

    Parameters
    ----------
    path : path-like
        ``side`` is L/R (or Left/Right), ``event`` is ``Foot Strike``/``Foot Off`` (any
        case, or FS/FO), ``frame`` is the capture frame (Nexus numbering) and ``time``,
        optional, the seconds from the start of the capture. Without ``time`` an event lies
        exactly on its frame, ``(frame - 1) / rate``. The file written by
        ``gaitangles events -o`` reads back unchanged.
    rate : float
        The trial's frame rate in Hz.
    trial : Trial, optional
        When given, events outside its exported frames are dropped.

    Returns
    -------
    tuple of Event
        Sorted by time.

    Raises
    ------
    EventError
        A missing column or a value that cannot be read; the message names the line.
    """
    p = Path(path)
    fieldnames, reader = _events_rows(p)
    fields = {(f or "").strip().lower(): f for f in fieldnames}
    for need in ("side", "event", "frame"):
        if need not in fields:
            raise EventError(
                f"{p}: events CSV needs the columns side,event,frame[,time]; "
                f"'{need}' is missing (found: {', '.join(fields) or 'nothing'})"
            )
    events = []
    for lineno, row in enumerate(reader, start=2):
        where = f"{p} line {lineno}"
        if not any((v or "").strip() for v in row.values() if isinstance(v, str)):
            continue
        side = _parse_side(row[fields["side"]] or "", where)
        label = _parse_label(row[fields["event"]] or "", where)
        try:
            frame = int(round(float(row[fields["frame"]])))
            t_text = (row.get(fields["time"]) or "").strip() if "time" in fields else ""
            time = float(t_text) if t_text else (frame - 1) / rate
        except (TypeError, ValueError) as exc:
            raise EventError(f"{where}: frame/time must be numbers ({exc})") from None
        events.append(Event(label=label, context=_SIDE_CONTEXT[side], time=time,
                            frame=frame))
    evs = foot_events(events)
    _warn_repeated(events, evs, p)
    if trial is not None:
        evs = tuple(e for e in evs if _inside(trial, e))
    return evs


def events_table(events: Sequence[Event]) -> dict[str, NDArray[np.generic]]:
    """The events as columns ``side`` (L/R), ``event``, ``frame`` (capture), ``time`` (s).

    ``time`` is seconds from the start of the capture, as Vicon stores it (``EVENT:TIMES``),
    rounded to the microsecond: Vicon writes float32, whose last digits are noise
    (7.30999994 -> 7.31). The angle tables' ``time`` counts from the first exported frame.
    """
    evs = foot_events(events)
    return {
        "side": np.array([e.side for e in evs], dtype=object),
        "event": np.array([e.label for e in evs], dtype=object),
        "frame": np.array([e.frame for e in evs], dtype=np.int64),
        "time": np.round(np.array([e.time for e in evs], dtype=np.float64), 6),
    }


# --------------------------------------------------------------------------------------
# Kinematic detection (Zeni, Richards & Higginson 2008, Gait & Posture 27:710-714)
# --------------------------------------------------------------------------------------


def _first(markers: dict[str, NDArray[np.float64]], names: Sequence[str]) -> str | None:
    for n in names:
        a = markers.get(n)
        # the first frame seen decides most trials without a pass over all of them
        if a is not None and len(a) and (bool(np.isfinite(a[0]).all())
                                         or bool(rows_finite(a).any())):
            return n
    return None


def _fill_gaps(x: NDArray[np.float64], max_gap: int) -> NDArray[np.float64]:
    """Linearly fill interior NaN runs of at most ``max_gap`` samples, shape (n, k): a new
    array, or ``x`` itself (as float64) when there is nothing to fill (no row with a NaN,
    or no row without)."""
    x = np.asarray(x, dtype=np.float64)
    n = x.shape[0]
    ok = rows_finite(x)
    if ok.all() or not ok.any():
        return x
    x = x.copy()
    idx = np.arange(n)
    good = idx[ok]
    # length of the gap each missing sample belongs to
    prev_good = np.maximum.accumulate(np.where(ok, idx, -1))
    next_good = np.minimum.accumulate(np.where(ok, idx, n)[::-1])[::-1]
    gap = next_good - prev_good - 1
    fill = ~ok & (prev_good >= 0) & (next_good < n) & (gap <= max_gap)
    for k in range(x.shape[1]):
        x[fill, k] = np.interp(idx[fill], good, x[ok, k])
    return x


def progression_signals(
    trial: Trial, *, max_gap_s: float = 0.1
) -> dict[str, NDArray[np.float64]]:
    """Heel and toe positions relative to the pelvis along the pelvis's forward direction.

    The forward direction is, frame by frame, the horizontal part of (mid-ASIS - SACR)
    (SACR, or the mid-point of LPSI/RPSI), so the signals do not depend on whether the
    subject walks along +X, -X, +Y, turns, or walks on a treadmill. The lab's vertical is Z
    (Vicon). The heel falls back to the ankle marker (LANK/RANK) when LHEE/RHEE are absent
    (pre-2000 marker sets).

    Parameters
    ----------
    trial : Trial
    max_gap_s : float
        Marker gaps up to this long (s) are filled linearly for detection only.

    Returns
    -------
    dict
        ``"LHEE"``, ``"LTOE"``, ``"RHEE"``, ``"RTOE"``: shape (n_frames,), in mm, NaN where
        a marker is missing; ``"heel_markers"``: the labels used (as an object array).

    Raises
    ------
    MissingMarkerError
        When the pelvis or a foot marker is absent.
    """
    m = dict(trial.markers)
    max_gap = max(int(round(max_gap_s * trial.rate)), 0)
    for side in "LR":
        if f"{side}PSI" in m:
            m[f"{side}PSI"] = _fill_gaps(m[f"{side}PSI"], max_gap)
    if _first(m, ("LPSI",)) and _first(m, ("RPSI",)):
        psis = 0.5 * (m["LPSI"] + m["RPSI"])
        m["_MPSI"] = psis
    back = _first(m, ("SACR", "_MPSI"))
    needed = {"LASI": _first(m, ("LASI",)), "RASI": _first(m, ("RASI",)), "SACR/PSIS": back}
    heels = {s: _first(m, (f"{s}HEE", f"{s}ANK")) for s in "LR"}
    toes = {s: _first(m, (f"{s}TOE",)) for s in "LR"}
    missing = [k for k, v in needed.items() if v is None]
    missing += [f"{s}HEE" for s, v in heels.items() if v is None]
    missing += [f"{s}TOE" for s, v in toes.items() if v is None]
    if missing:
        raise MissingMarkerError(
            f"{trial.source or trial.name}: cannot detect gait events: markers "
            f"{', '.join(missing)} are missing; give the events with events_file=FILE "
            "(columns side,event,frame)"
        )
    asis = _fill_gaps(0.5 * (m["LASI"] + m["RASI"]), max_gap)
    sacr = _fill_gaps(m[back], max_gap)  # type: ignore[index]
    centre = 0.5 * (asis + sacr)
    # the pelvis's own progression frame: z = lab up, x = where the pelvis faces (the
    # frame kernel's y axis, computed as frame_from_axes(up, asis - sacr, "zx") computes
    # it, without the other axes' reordering and copies)
    fwd = frames_cf(np.array([[0.0], [0.0], [1.0]]), (asis - sacr).T)[1].T
    out: dict[str, NDArray[np.float64]] = {}
    for s in "LR":
        for key, lab in ((f"{s}HEE", heels[s]), (f"{s}TOE", toes[s])):
            foot = _fill_gaps(m[lab], max_gap)  # type: ignore[index]
            out[key] = np.einsum("ij,ij->i", foot - centre, fwd)
    out["heel_markers"] = np.array([heels["L"], heels["R"]], dtype=object)
    return out


#: A foot steps when its heel or toe moves at least this far (mm) fore-aft relative to the
#: pelvis over the trial (the 5-95 % range of :func:`progression_signals`). Walking moves
#: them 363-796 mm (every walk of ../shared/data; about half the stride length), standing
#: still 0-29 mm (every static there): the limit sits between, far from both.
MIN_STEP_MM = 100.0


class WalkingMotion(TypedDict):
    """What :func:`walking_motion` measures."""

    walking: bool
    excursion_mm: dict[str, float]
    pelvis_travel_mm: float
    pelvis_speed_mm_s: float


def walking_motion(
    trial: Trial, signals: dict[str, NDArray[np.float64]] | None = None
) -> WalkingMotion:
    """How much the subject moves: is this trial a walk?

    A trial is a walk when **both** feet step: the heel or the toe of each foot moves at
    least :data:`MIN_STEP_MM` fore-aft relative to the pelvis (5-95 % range of
    :func:`progression_signals`, so a marker glitch does not count). A foot seen in fewer
    than 0.5 s of samples (markers hidden) is not measured: then the other foot decides
    alone, and with neither measured the trial is no walk. The pelvis's travel
    is measured too but does not decide, so that treadmill walking (a pelvis that stays in
    place, feet that step) is a walk and standing with one foot lifted or a trial on a
    moving platform (feet that do not step) is not.

    Parameters
    ----------
    trial : Trial
    signals : dict, optional
        :func:`progression_signals` of the trial, when already computed.

    Returns
    -------
    dict
        ``walking`` (bool), ``excursion_mm`` ({"L": mm, "R": mm}: the larger of heel and
        toe), ``pelvis_travel_mm`` (horizontal distance between the pelvis centre's first
        and last valid frames, mm) and ``pelvis_speed_mm_s`` (that travel over the time
        between them, mm/s; 0 with fewer than two valid frames).
    """
    sig = progression_signals(trial) if signals is None else signals
    exc: dict[str, float] = {}
    measured: list[str] = []
    enough = max(3, int(round(0.5 * trial.rate)))
    for s in "LR":
        ranges = []
        for key in (f"{s}HEE", f"{s}TOE"):
            x = sig[key]
            seen = int(np.isfinite(x).sum())
            if seen >= 2:
                # np.nanpercentile's figures: the same order statistics of the non-NaN
                # samples, without its copy and reshuffle of the NaN ones
                lo, hi = np.percentile(x[~np.isnan(x)], [5, 95])
                ranges.append(float(hi - lo))
                if seen >= enough and s not in measured:
                    measured.append(s)
        exc[s] = max(ranges) if ranges else 0.0
    m = trial.markers
    pts = [m[k] for k in ("LASI", "RASI") if k in m]
    centre = np.mean(pts, axis=0) if pts else np.full((trial.n_frames, 3), np.nan)
    ok = np.flatnonzero(rows_finite(centre))
    travel = speed = 0.0
    if ok.size >= 2:
        d = centre[ok[-1], :2] - centre[ok[0], :2]
        travel = float(np.hypot(d[0], d[1]))
        speed = travel * trial.rate / float(ok[-1] - ok[0])
    walking = bool(measured) and all(exc[s] >= MIN_STEP_MM for s in measured)
    return {"walking": walking, "excursion_mm": exc,
            "pelvis_travel_mm": travel, "pelvis_speed_mm_s": speed}


def _window_max(z: NDArray[np.float64], half_window: int) -> NDArray[np.float64]:
    """Maximum of ``z[i - half_window : i + half_window + 1]`` (cut at the ends) for each
    ``i``, shape (n,) -> (n,); ``z`` holds no NaN.

    By doubling (the maxima of windows of 1, 2, 4... samples, each from two of the last),
    O(n log w) for a window of w samples instead of the (n, w) matrix of every window; a
    maximum is exact, so the result is the same."""
    n = z.size
    w = 2 * half_window + 1
    zp = np.concatenate((np.full(half_window, -np.inf), z, np.full(half_window, -np.inf)))
    m = zp  # m[j] = max(zp[j : j + width])
    width = 1
    while 2 * width <= w:
        m = np.maximum(m[:-width], m[width:])
        width *= 2
    return np.maximum(m[:n], m[w - width : w - width + n])


def _extrema(
    x: NDArray[np.float64], half_window: int, maxima: bool, guard: int
) -> NDArray[np.int64]:
    """Indices where ``x`` is the extreme of the window of +-half_window around it.

    Vectorised, O(n log half_window). A sample is a peak when it equals the maximum of the
    centred window (cut at the ends of the trial; gaps ignored), the ``guard`` samples
    either side of it are present (so no peak at an edge of the trial or of a gap, where the
    true extreme may be hidden), and it lies on the far side of the middle of the signal's
    5-95 % range (heel in front of the pelvis for a foot strike, toe behind for a foot off).
    """
    y = x if maxima else -x
    n = y.size
    finite = np.isfinite(y)
    if n < 2 * guard + 1 or not finite.any():
        return np.zeros(0, dtype=np.int64)
    wmax = _window_max(np.where(finite, y, -np.inf), half_window)
    # every sample within +-guard present (none at the trial's ends): no missing one in
    # the window, from a running count of the missing samples
    gap = np.concatenate(([0], np.cumsum(~finite)))
    near_ok = np.zeros(n, dtype=bool)
    near_ok[guard : n - guard] = gap[2 * guard + 1 :] == gap[: n - 2 * guard]
    with np.errstate(invalid="ignore"):
        peak = near_ok & (y >= wmax)
    # a plateau gives several equal samples; keep the first of each run
    peak[1:] &= ~(peak[:-1] & (y[1:] == y[:-1]))
    lo, hi = np.percentile(y[~np.isnan(y)], [5, 95])  # np.nanpercentile's figures
    with np.errstate(invalid="ignore"):
        peak &= y > lo + 0.5 * (hi - lo)
    return np.flatnonzero(peak).astype(np.int64)


def detect_events(
    trial: Trial,
    *,
    method: str = "zeni-velocity",
    min_cycle_s: float = 0.5,
    max_gap_s: float = 0.1,
    heel_stop_mm_s: float = 50.0,
) -> tuple[Event, ...]:
    """Detect foot strikes and foot offs from the markers (Zeni et al. 2008).

    Foot strike = the frame where the heel is furthest in front of the pelvis, foot off =
    the frame where the toe is furthest behind it, both measured along the horizontal
    direction the pelvis faces (see :func:`progression_signals`), which makes the method
    independent of the walking direction. A frame counts only when it is the extreme of a
    complete, gap-free window of ``min_cycle_s / 2`` either side and lies beyond the middle
    of the signal's 5-95 % range; extrema at the ends of the trial are never events.

    With ``method="zeni-velocity"`` (the default) each foot strike is then refined: it is
    the first frame, within 0.2 s after Zeni's estimate, where the heel stops descending,
    i.e. its vertical velocity rises above ``-heel_stop_mm_s`` (50 mm/s, the threshold of
    Ghoussayni et al. 2004). Zeni's heel maximum comes before contact, while the heel is
    still decelerating (4-8 frames early at 100-120 Hz on the Vicon files of
    ``docs/cycles.md``); the refinement uses the lab vertical only, so it too does not
    depend on the walking direction. ``method="zeni"`` gives the plain published method.

    Parameters
    ----------
    trial : Trial
        Needs LASI, RASI, SACR (or LPSI+RPSI), L/RHEE (or L/RANK) and L/RTOE.
    method : {"zeni-velocity", "zeni"}
        See above.
    min_cycle_s : float
        Shortest plausible gait cycle (s); events of one kind and side are at least half
        of it apart.
    max_gap_s : float
        Marker gaps up to this long are filled linearly before detection.

    Returns
    -------
    tuple of Event
        Sorted by time; ``time = (frame - 1) / rate`` (on whole frames). Empty when the
        subject does not walk (:func:`walking_motion`) or the trial is shorter than
        ``min_cycle_s``.

    Warns
    -----
    NoGaitWarning
        Once, when no events are returned for either of those reasons.

    References
    ----------
    Zeni JA, Richards JG, Higginson JS (2008). Two simple methods for determining gait
    events during treadmill and overground walking using kinematic data. Gait Posture
    27(4):710-714.

    Ghoussayni S, Stevens C, Durham S, Ewins D (2004). Assessment and validation of a
    simple automated method for the detection of gait events and intervals. Gait Posture
    20(3):266-272.
    """
    if method not in ("zeni-velocity", "zeni"):
        raise ValueError(f"method must be 'zeni-velocity' or 'zeni', got {method!r}")
    import warnings

    name = trial.source or trial.name
    duration = trial.n_frames / trial.rate
    if trial.n_frames < 3 or duration < min_cycle_s:
        warnings.warn(NoGaitWarning(
            f"{name}: no gait events detected: the trial holds {trial.n_frames} frame(s) "
            f"({duration:.2f} s), shorter than one gait cycle ({min_cycle_s:g} s)"),
            stacklevel=2)
        return ()
    sig = progression_signals(trial, max_gap_s=max_gap_s)
    motion = walking_motion(trial, sig)
    if not motion["walking"]:
        exc = motion["excursion_mm"]
        warnings.warn(NoGaitWarning(
            f"{name}: no gait events detected: the subject does not walk in this trial "
            f"(over {duration:.2f} s the pelvis travels {motion['pelvis_travel_mm']:.0f} mm, "
            f"{motion['pelvis_speed_mm_s'] / 1000:.2f} m/s, and the feet move "
            f"{exc['L']:.0f} mm (left) and {exc['R']:.0f} mm (right) fore-aft relative to "
            f"the pelvis; a stepping foot moves at least {MIN_STEP_MM:.0f} mm); "
            "a static or standing trial has no gait cycles"), stacklevel=2)
        return ()
    max_gap = max(int(round(max_gap_s * trial.rate)), 0)
    search = max(int(round(0.2 * trial.rate)), 1)
    guard = max(int(round(0.03 * trial.rate)), 1)
    half = max(int(round(0.5 * min_cycle_s * trial.rate)), 1)
    found: list[tuple[str, str, NDArray[np.int64]]] = []  # (label, context, samples)
    for s in "LR":
        for key, label, maxima in ((f"{s}HEE", "Foot Strike", True),
                                   (f"{s}TOE", "Foot Off", False)):
            idx = _extrema(sig[key], half, maxima, guard)
            if maxima and method == "zeni-velocity":
                heel = _fill_gaps(trial.markers[str(sig["heel_markers"]["LR".index(s)])],
                                  max_gap)
                vz = np.gradient(heel[:, 2]) * trial.rate
                idx = _heel_stop(vz, idx, search, heel_stop_mm_s)
            found.append((label, _SIDE_CONTEXT[s], idx))
    # foot_events' order (by time, then context; stable), sorted as arrays
    frames = trial.first_frame + np.concatenate([idx for _, _, idx in found]).astype(np.int64)
    times = (frames - 1) / trial.rate
    labels = [lab for lab, _, idx in found for _ in range(idx.size)]
    contexts = [ctx for _, ctx, idx in found for _ in range(idx.size)]
    order = np.lexsort((np.array([ctx == "Right" for ctx in contexts], dtype=bool), times))
    return tuple(Event(label=labels[k], context=contexts[k], time=t, frame=f)
                 for k, t, f in zip(order.tolist(), times[order].tolist(),
                                    frames[order].tolist(), strict=True))


def _heel_stop(
    vz: NDArray[np.float64], idx: NDArray[np.int64], search: int, threshold: float
) -> NDArray[np.int64]:
    """First sample in ``[i, i + search)`` with ``vz > -threshold``, for each ``i`` in idx.

    ``vz`` shape (n,) in mm/s; an estimate with no such sample (or only gaps) is kept.
    """
    if idx.size == 0:
        return idx
    n = vz.size
    offs = np.arange(search)
    win = idx[:, None] + offs[None, :]  # (n_events, search)
    valid = win < n
    v = np.where(valid, vz[np.minimum(win, n - 1)], np.nan)
    with np.errstate(invalid="ignore"):
        hit = v > -threshold
    first = np.argmax(hit, axis=1)
    found = hit.any(axis=1)
    return np.where(found, idx + first, idx).astype(np.int64)


def check_events(trial: Trial, events: Sequence[Event], source: str) -> None:
    """Raise :class:`EventError` when no side has two foot strikes (no full cycle)."""
    for s in "LR":
        if sum(1 for e in events if e.side == s and e.label == "Foot Strike") >= 2:
            return
    fix = ("give the events with events_file=FILE (a standing trial has no gait cycle)"
           if source.startswith("detected") else "use detect=True or events_file=FILE")
    raise EventError(
        f"{trial.source or trial.name}: no complete gait cycle ({source}: "
        f"{len(events)} foot events within the exported frames; a cycle needs two foot "
        f"strikes of one side); {fix}"
    )


#: A cycle lasts between these multiples of the median duration of the trial's cycles
#: whose events are complete (both sides pooled).
CYCLE_RATIO_RANGE: tuple[float, float] = (0.6, 1.6)

#: A cycle lasts between these many seconds, whatever the trial's other cycles.
CYCLE_SECONDS_RANGE: tuple[float, float] = (0.4, 3.0)

_SIDE_WORD = {"L": "left", "R": "right"}


def _kind_times(evs: Sequence[Event]) -> dict[tuple[str, str], NDArray[np.float64]]:
    """Sorted times (s) of each (side, label) among foot events: the arrays the per-event
    checks search (``np.searchsorted``) instead of scanning every event per stride."""
    lists: dict[tuple[str, str], list[float]] = {(s, lab): [] for s in "LR"
                                                 for lab in EVENT_LABELS}
    for e in evs:
        key = (e.side, e.label)
        if key in lists:
            lists[key].append(e.time)  # type: ignore[index]
    return {k: np.sort(np.array(v, dtype=np.float64)) for k, v in lists.items()}


def _count_between(
    times: NDArray[np.float64], start: NDArray[np.float64], end: NDArray[np.float64]
) -> NDArray[np.int64]:
    """How many of the sorted ``times`` lie strictly between each ``start`` and ``end``.

    Shapes (n,), (k,), (k,) -> (k,); 0 where ``start < end`` does not hold (NaN included).
    """
    with np.errstate(invalid="ignore"):
        ok = start < end
    n = (np.searchsorted(times, end, side="left")
         - np.searchsorted(times, start, side="right"))
    return np.where(ok, n, 0).astype(np.int64)


def stride_problems(
    strides: Sequence[tuple[str, float, float]], events: Iterable[Event]
) -> dict[int, str]:
    """Why some strides (foot strike to the next of the same side) are not plausible.

    A stride of side S, from one foot strike of S to the next, must hold:

    * exactly one foot off of S (none: an event is missing; two or more: it spans two
      strides, a foot strike of S was missed);
    * exactly one foot strike of the other side;
    * exactly one foot off of the other side, except in a stride that starts before the
      other side's first event (labelling of that side began later: users often leave the
      first opposite foot off unlabelled);
    * (the two checks of the other side are skipped when that side has no event at all in
      the trial: one side labelled only);
    * a duration within :data:`CYCLE_SECONDS_RANGE` (0.4-3 s) and within
      :data:`CYCLE_RATIO_RANGE` (0.6-1.6) times the median duration of the strides that
      pass the event checks above (both sides pooled).

    Parameters
    ----------
    strides : sequence of (side, start, end)
        ``"L"``/``"R"`` and the times (s) of the two foot strikes, e.g. every cycle of
        :func:`gaitangles.cycles.split_cycles` on ``events``.
    events : iterable of Event
        The trial's events.

    Returns
    -------
    dict of int to str
        Position in ``strides`` of each failing stride -> the reason, in words.
    """
    evs = foot_events(events)
    times = _kind_times(evs)
    first = {s: min((float(t[0]) for lab in EVENT_LABELS if (t := times[(s, lab)]).size),
                    default=np.inf) for s in "LR"}
    starts = np.array([st for _, st, _ in strides], dtype=np.float64)
    ends = np.array([en for _, _, en in strides], dtype=np.float64)
    left = np.array([side == "L" for side, _, _ in strides], dtype=bool)
    # the events of each kind strictly inside each stride, by binary search: O((n + k) log n)
    count = {key: _count_between(t, starts, ends) for key, t in times.items()}
    fs, fo = EVENT_LABELS
    own_fos = np.where(left, count[("L", fo)], count[("R", fo)]).tolist()
    opp_fss = np.where(left, count[("R", fs)], count[("L", fs)]).tolist()
    opp_fos = np.where(left, count[("R", fo)], count[("L", fo)]).tolist()
    problems: dict[int, str] = {}
    for k, (side, start_k, _) in enumerate(strides):
        other = "R" if side == "L" else "L"
        own_fo, opp_fs, opp_fo = own_fos[k], opp_fss[k], opp_fos[k]
        sw, ow = _SIDE_WORD[side], _SIDE_WORD[other]
        counts = f"{own_fo} {sw} foot offs, {opp_fs} {ow} foot strikes inside"
        if not np.isfinite(first[other]):  # the other side is not labelled at all
            opp_fs = opp_fo = 1
            counts = f"{own_fo} {sw} foot offs inside"
        if own_fo >= 2 or opp_fs >= 2:
            problems[k] = (f"it spans more than one stride ({counts}; a {sw} foot strike "
                           "missed?)")
        elif own_fo == 0:
            problems[k] = f"no {sw} foot off inside it"
        elif opp_fs == 0:
            problems[k] = f"no {ow} foot strike inside it"
        elif opp_fo >= 2:
            problems[k] = f"{opp_fo} {ow} foot offs inside it"
        elif opp_fo == 0 and first[other] < start_k:
            problems[k] = f"no {ow} foot off inside it"
    ok = [end - start for k, (_, start, end) in enumerate(strides) if k not in problems]
    median = float(np.median(ok)) if ok else float("nan")
    lo_s, hi_s = CYCLE_SECONDS_RANGE
    lo_r, hi_r = CYCLE_RATIO_RANGE
    for k, (_, start, end) in enumerate(strides):
        d = end - start
        if k in problems:
            continue
        if not lo_s <= d <= hi_s:
            problems[k] = f"it lasts {d:.2f} s, outside {lo_s:g}-{hi_s:g} s"
        elif not lo_r * median <= d <= hi_r * median:
            problems[k] = (f"it lasts {d:.2f} s, {d / median:.2f} times the median cycle "
                           f"({median:.2f} s; allowed {lo_r:g}-{hi_r:g})")
    return problems


def match_events(
    reference: Sequence[Event], detected: Sequence[Event], *, max_frames: int
) -> dict[tuple[str, str], NDArray[np.int64]]:
    """Frame differences ``detected - reference`` per (side, label), nearest match.

    Every reference event is paired with the nearest detected event of the same side and
    label; pairs further apart than ``max_frames`` count as missed (left out of the
    differences). Returns ``{("L", "Foot Strike"): array of int frames, ...}``; the number
    of misses is ``len(reference of that kind) - len(differences)``.
    """
    out: dict[tuple[str, str], NDArray[np.int64]] = {}
    for s in "LR":
        for lab in EVENT_LABELS:
            ref = np.array([e.frame for e in reference if e.side == s and e.label == lab])
            det = np.array([e.frame for e in detected if e.side == s and e.label == lab])
            if ref.size == 0 or det.size == 0:
                out[(s, lab)] = np.zeros(0, dtype=np.int64)
                continue
            nearest = _nearest_differences(ref, det)
            out[(s, lab)] = nearest[np.abs(nearest) <= max_frames].astype(np.int64)
    return out


def _nearest_differences(
    ref: NDArray[np.int64], det: NDArray[np.int64]
) -> NDArray[np.int64]:
    """``det[j] - ref[i]`` for each ``i``, ``j`` the nearest (on a tie the first in ``det``).

    By binary search in the sorted distinct values of ``det`` (O((n + m) log m), not the
    (n, m) matrix of every difference). Shapes (n,), (m,) with m >= 1 -> (n,).
    """
    order = np.argsort(det, kind="stable")
    ds = det[order]
    new = np.ones(ds.size, dtype=bool)
    new[1:] = ds[1:] != ds[:-1]
    starts = np.flatnonzero(new)
    values, first = ds[starts], np.minimum.reduceat(order, starts)
    pos = np.searchsorted(values, ref)
    lo = np.clip(pos - 1, 0, values.size - 1)
    hi = np.clip(pos, 0, values.size - 1)
    d_lo, d_hi = values[lo] - ref, values[hi] - ref
    a_lo, a_hi = np.abs(d_lo), np.abs(d_hi)
    pick_hi = (a_hi < a_lo) | ((a_hi == a_lo) & (first[hi] < first[lo]))
    return np.where(pick_hi, d_hi, d_lo)


def gait_events(
    trial: Trial,
    *,
    detect: bool = False,
    events_file: str | os.PathLike[str] | None = None,
) -> tuple[tuple[Event, ...], str]:
    """The foot events to use for a trial, and where they came from.

    Parameters
    ----------
    trial : Trial
    detect : bool
        Detect them from the markers (:func:`detect_events`) instead of the file's.
    events_file : path-like, optional
        Read them from a CSV (:func:`read_events_csv`); wins over ``detect``.

    Returns
    -------
    events : tuple of Event
        Within the exported frames, sorted by time.
    source : str
        ``"events file NAME"``, ``"detected (Zeni et al. 2008 + heel stop)"`` or
        ``"stored in the file"``.
    """
    if events_file is not None:
        return (read_events_csv(events_file, trial.rate, trial=trial),
                f"events file {Path(events_file).name}")
    if detect:
        return detect_events(trial), "detected (Zeni et al. 2008 + heel stop)"
    return trial_events(trial), "stored in the file"


def detection_accuracy(
    trials: Sequence[Trial], method: str = "zeni-velocity"
) -> dict[str, dict[str, float]]:
    """How well :func:`detect_events` finds the events stored in ``trials``.

    Detected and stored events are matched within 0.2 s (:func:`match_events`).

    Returns
    -------
    dict
        Per event type (``"L FS"``, ``"L FO"``, ``"R FS"``, ``"R FO"``): ``n`` stored events,
        ``matched``, ``median`` and ``max`` of |detected - stored| in frames, ``bias`` (median
        signed difference), ``missed``, and ``extra`` (detections between the first and
        last stored event of the same kind that match none; users often leave the first or
        last event of a trial unlabelled, so detections outside that span are not counted).
    """
    diffs: dict[tuple[str, str], list[int]] = {}
    n_ref: dict[tuple[str, str], int] = {}
    extra: dict[tuple[str, str], int] = {}
    for t in trials:
        ref = trial_events(t)
        det = detect_events(t, method=method)
        lim = int(round(0.2 * t.rate))
        for k, v in match_events(ref, det, max_frames=lim).items():
            diffs.setdefault(k, []).extend(v.tolist())
            n_ref[k] = n_ref.get(k, 0) + sum(1 for e in ref if (e.side, e.label) == k)
            rf = np.array([e.frame for e in ref if (e.side, e.label) == k])
            dfr = np.array([e.frame for e in det if (e.side, e.label) == k])
            unmatched = dfr.size
            if rf.size:
                dfr = dfr[(dfr > rf.min()) & (dfr < rf.max())]
                unmatched = int(np.count_nonzero(
                    np.abs(_nearest_differences(dfr, rf)) > lim)) if dfr.size else 0
            extra[k] = extra.get(k, 0) + unmatched
    out: dict[str, dict[str, float]] = {}
    for k, diff in diffs.items():
        a = np.abs(np.array(diff))
        name = f"{k[0]} {'FS' if k[1] == 'Foot Strike' else 'FO'}"
        out[name] = {"n": n_ref[k], "matched": int(a.size),
                     "median": float(np.median(a)) if a.size else float("nan"),
                     "max": float(a.max()) if a.size else float("nan"),
                     "bias": float(np.median(diff)) if a.size else float("nan"),
                     "missed": n_ref[k] - int(a.size), "extra": extra[k]}
    return out
