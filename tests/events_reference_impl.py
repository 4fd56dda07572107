"""Frozen copies of the event detection and the kinetics' stance masks as they were before
they were made faster (main 0d737b7).

tests/test_events_speed.py checks that the faster code gives the same results, exactly, as
these copies. Do not "fix" or speed these up: they are the oracle. Helpers that were not
changed by the speed work (foot_events, frame_from_axes, DETECTED_MARGIN, _frame_ranges,
_BONES) are imported from the package.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from gaitangles.errors import KineticsWarning, MissingMarkerError, NoGaitWarning, NoKineticsError
from gaitangles.events import _SIDE_CONTEXT, MIN_STEP_MM, foot_events
from gaitangles.geometry import frame_from_axes
from gaitangles.kinetics import _BONES, DETECTED_MARGIN, _frame_ranges
from gaitangles.kinetics.assign import Contact
from gaitangles.kinetics.forceplate import PlateReaction
from gaitangles.trial import Event, Trial


def old_first(markers: dict[str, NDArray[np.float64]], names: Sequence[str]) -> str | None:
    for n in names:
        a = markers.get(n)
        if a is not None and np.isfinite(a).all(axis=1).any():
            return n
    return None


def old_fill_gaps(x: NDArray[np.float64], max_gap: int) -> NDArray[np.float64]:
    """Linearly fill interior NaN runs of at most ``max_gap`` samples, shape (n, k)."""
    x = np.array(x, dtype=np.float64, copy=True)
    n = x.shape[0]
    ok = np.isfinite(x).all(axis=1)
    if ok.all() or not ok.any():
        return x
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


def old_progression_signals(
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
            m[f"{side}PSI"] = old_fill_gaps(m[f"{side}PSI"], max_gap)
    if old_first(m, ("LPSI",)) and old_first(m, ("RPSI",)):
        psis = 0.5 * (m["LPSI"] + m["RPSI"])
        m["_MPSI"] = psis
    back = old_first(m, ("SACR", "_MPSI"))
    needed = {"LASI": old_first(m, ("LASI",)), "RASI": old_first(m, ("RASI",)), "SACR/PSIS": back}
    heels = {s: old_first(m, (f"{s}HEE", f"{s}ANK")) for s in "LR"}
    toes = {s: old_first(m, (f"{s}TOE",)) for s in "LR"}
    missing = [k for k, v in needed.items() if v is None]
    missing += [f"{s}HEE" for s, v in heels.items() if v is None]
    missing += [f"{s}TOE" for s, v in toes.items() if v is None]
    if missing:
        raise MissingMarkerError(
            f"{trial.source or trial.name}: cannot detect gait events: markers "
            f"{', '.join(missing)} are missing; give the events with events_file=FILE "
            "(columns side,event,frame)"
        )
    asis = old_fill_gaps(0.5 * (m["LASI"] + m["RASI"]), max_gap)
    sacr = old_fill_gaps(m[back], max_gap)  # type: ignore[index]
    centre = 0.5 * (asis + sacr)
    # the pelvis's own progression frame: z = lab up, x = where the pelvis faces
    up = np.broadcast_to(np.array([0.0, 0.0, 1.0]), asis.shape)
    fwd = frame_from_axes(up, asis - sacr, "zx")[:, :, 0]
    out: dict[str, NDArray[np.float64]] = {}
    for s in "LR":
        for key, lab in ((f"{s}HEE", heels[s]), (f"{s}TOE", toes[s])):
            foot = old_fill_gaps(m[lab], max_gap)  # type: ignore[index]
            out[key] = np.einsum("ij,ij->i", foot - centre, fwd)
    out["heel_markers"] = np.array([heels["L"], heels["R"]], dtype=object)
    return out


def old_extrema(
    x: NDArray[np.float64], half_window: int, maxima: bool, guard: int
) -> NDArray[np.int64]:
    """Indices where ``x`` is the extreme of the window of +-half_window around it.

    Vectorised. A sample is a peak when it equals the maximum of the centred window (cut
    at the ends of the trial; gaps ignored), the ``guard`` samples either side of it are
    present (so no peak at an edge of the trial or of a gap, where the true extreme may be
    hidden), and it lies on the far side of the middle of the signal's 5-95 % range (heel
    in front of the pelvis for a foot strike, toe behind for a foot off).
    """
    from numpy.lib.stride_tricks import sliding_window_view

    y = x if maxima else -x
    n = y.size
    if n < 2 * guard + 1 or not np.isfinite(y).any():
        return np.zeros(0, dtype=np.int64)
    pad = np.full(half_window, np.nan)
    yp = np.concatenate((pad, y, pad))
    win = sliding_window_view(yp, 2 * half_window + 1)  # (n, w), row i centred on y[i]
    wmax = np.max(np.where(np.isfinite(win), win, -np.inf), axis=1)
    gp = np.concatenate((np.full(guard, np.nan), y, np.full(guard, np.nan)))
    near_ok = np.isfinite(sliding_window_view(gp, 2 * guard + 1)).all(axis=1)
    with np.errstate(invalid="ignore"):
        peak = near_ok & (y >= wmax)
    # a plateau gives several equal samples; keep the first of each run
    peak[1:] &= ~(peak[:-1] & (y[1:] == y[:-1]))
    lo, hi = np.nanpercentile(y, [5, 95])
    with np.errstate(invalid="ignore"):
        peak &= y > lo + 0.5 * (hi - lo)
    return np.flatnonzero(peak).astype(np.int64)


def old_detect_events(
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
    sig = old_progression_signals(trial, max_gap_s=max_gap_s)
    motion = old_walking_motion(trial, sig)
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
    events: list[Event] = []
    for s in "LR":
        for key, label, maxima in ((f"{s}HEE", "Foot Strike", True),
                                   (f"{s}TOE", "Foot Off", False)):
            idx = old_extrema(sig[key], half, maxima, guard)
            if maxima and method == "zeni-velocity":
                heel = old_fill_gaps(trial.markers[str(sig["heel_markers"]["LR".index(s)])],
                                  max_gap)
                vz = np.gradient(heel[:, 2]) * trial.rate
                idx = old_heel_stop(vz, idx, search, heel_stop_mm_s)
            for i in idx:
                frame = int(trial.first_frame + i)
                events.append(Event(label=label, context=_SIDE_CONTEXT[s],
                                    time=(frame - 1) / trial.rate, frame=frame))
    return foot_events(events)


def old_heel_stop(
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


def old_stances(trial: Trial, side: str, events: tuple[Event, ...] | list[Event],
             ) -> list[tuple[int, int]]:
    """(foot strike, next foot off) as 0-based frames, both inside the trial."""
    n = trial.n_frames
    context = "Left" if side == "L" else "Right"
    strikes = sorted(e.frame - trial.first_frame for e in events
                     if e.context == context and e.label == "Foot Strike")
    offs = sorted(e.frame - trial.first_frame for e in events
                  if e.context == context and e.label == "Foot Off")
    out = []
    for fs in strikes:
        later = [fo for fo in offs if fo > fs]
        if not 0 <= fs < n or not later or later[0] >= n:
            continue  # a stance the events do not bracket inside the trial
        out.append((fs, later[0]))
    return out


def old_stance_without_plate(trial: Trial, side: str, defined: NDArray[np.bool_],
                          detected: tuple[Event, ...] | None = None,
                          ) -> NDArray[np.bool_]:
    """Frames whose ground reaction is unknown: in a stance of ``side`` where no plate
    window gives the foot's force. Nexus leaves the joint kinetics of those frames empty.

    A stance runs from a foot strike to the next foot off. On a stance with a plate window
    the strike's frame is computed and the frames up to the window are empty (as Nexus
    does on 38 of the 39 such stances of ../shared/data: not PiGKadMed_Motion2's right
    strike at frame 166; and HC002D25's at 207, whose frame before Nexus leaves empty). On a
    stance off the plates the strike's frame is empty too: Nexus leaves it empty on 5 of
    the 21 such stances of ../shared/data and computes it on the others, PiG_Motion3_FF and
    _FF_N18 differing with the same event times, so no rule of the file decides; it is
    left empty rather than computed on a foot assumed off the ground.

    The stances are the file's events where they reach; before the side's first event and
    after its last, the stances detected from the
    markers (Zeni et al., :func:`gaitangles.events.detect_events`), widened by
    :data:`DETECTED_MARGIN` at each end, that no plate window touches (Nexus had events
    there that the biomechZoo files no longer hold: HC030A05 frames 407-469). A stance
    neither brackets inside the trial is computed, as Nexus does."""
    n = trial.n_frames
    stance = np.zeros(n, dtype=bool)
    own = [e for e in trial.events if e.context == ("Left" if side == "L" else "Right")
           and e.label in ("Foot Strike", "Foot Off")]
    for fs, fo in old_stances(trial, side, own):
        # a stance on a plate: from the frame after the strike (Nexus computes the
        # strike's frame there); on none: from the strike's frame
        on_plate = bool(defined[fs : fo + 1].any())
        stance[fs + on_plate : fo + 1] = True
    stance |= old_detected_stances(trial, side, defined, detected)
    return stance & ~defined


def old_detected_stances(trial: Trial, side: str, defined: NDArray[np.bool_],
                      detected: tuple[Event, ...] | None = None) -> NDArray[np.bool_]:
    """The part of :func:`_stance_without_plate` that comes from the stances detected
    from the markers (outside the reach of the file's events, on no plate)."""
    n = trial.n_frames
    out = np.zeros(n, dtype=bool)
    frames = [e.frame - trial.first_frame for e in trial.events
              if e.context == ("Left" if side == "L" else "Right")
              and e.label in ("Foot Strike", "Foot Off")]
    lo, hi = (min(frames), max(frames)) if frames else (n, -1)
    if frames and lo <= 0 and hi >= n - 1:
        return out  # the file's events reach over the whole trial
    if detected is None:
        detected = old_detected_events(trial)
    pad = int(round(DETECTED_MARGIN * trial.rate))
    for fs, fo in old_stances(trial, side, detected):
        if lo <= fo and fs <= hi:
            continue  # where the file's events reach, they decide
        a, b = max(fs - pad, 0), min(fo + pad, n - 1)
        if defined[a : b + 1].any():
            continue  # a stance on a plate
        out[a : b + 1] = True
    return out & ~defined


def old_detected_events(trial: Trial) -> tuple[Event, ...]:
    import warnings

    from gaitangles.errors import GaitAnglesError

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return old_detect_events(trial)
    except (GaitAnglesError, ValueError, KeyError):
        return ()


def old_walking_motion(
    trial: Trial, signals: dict[str, NDArray[np.float64]] | None = None
) -> dict:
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
    sig = old_progression_signals(trial) if signals is None else signals
    exc: dict[str, float] = {}
    measured: list[str] = []
    enough = max(3, int(round(0.5 * trial.rate)))
    for s in "LR":
        ranges = []
        for key in (f"{s}HEE", f"{s}TOE"):
            x = sig[key]
            if np.isfinite(x).sum() >= 2:
                lo, hi = np.nanpercentile(x, [5, 95])
                ranges.append(float(hi - lo))
                if np.isfinite(x).sum() >= enough and s not in measured:
                    measured.append(s)
        exc[s] = max(ranges) if ranges else 0.0
    m = trial.markers
    pts = [m[k] for k in ("LASI", "RASI") if k in m]
    centre = np.mean(pts, axis=0) if pts else np.full((trial.n_frames, 3), np.nan)
    ok = np.flatnonzero(np.isfinite(centre).all(axis=1))
    travel = speed = 0.0
    if ok.size >= 2:
        d = centre[ok[-1], :2] - centre[ok[0], :2]
        travel = float(np.hypot(d[0], d[1]))
        speed = travel * trial.rate / float(ok[-1] - ok[0])
    walking = bool(measured) and all(exc[s] >= MIN_STEP_MM for s in measured)
    return {"walking": walking, "excursion_mm": exc,
            "pelvis_travel_mm": travel, "pelvis_speed_mm_s": speed}


def old_check_lost_frames(where: object, trial: Trial, sides: list[str],
                       contacts: list[Contact], reactions: list[PlateReaction],
                       outputs: dict[str, NDArray[np.float64]],
                       ajc: Mapping[str, NDArray[np.float64]] | None = None) -> None:
    """Frames of a foot's plate window (its ground reaction is there) whose joint kinetics
    are not: warn naming the bones missing on which frames, or the derivatives' need of
    neighbouring frames (at the trial's ends, or at a gap of the bones); and frames of a
    strike the foot was given whose force is not the foot's (its ankle centre off the
    plate there) and whose joint kinetics are empty: warn naming the ankle's distance
    past the plate's edge. Raise when no joint kinetics exist on any frame of any window.

    Raises
    ------
    NoKineticsError
        Every frame of every valid contact's window is without joint kinetics.
    """
    from gaitangles.kinetics.assign import ANKLE_HEIGHT, outside_distance

    first = trial.first_frame
    n = trial.n_frames
    by_plate = {r.plate.number: r for r in reactions}
    any_loaded = False
    any_kinetics = False
    lost_lines: list[str] = []
    off_lines: list[str] = []
    # the derivatives need this many frames with every bone either side (docs/kinetics.md:
    # Nexus's kinetics start at the fifth frame)
    reach = 4
    for side in sides:
        mine = [c for c in contacts if c.side == side]
        if not mine:
            continue
        leg = "left" if side == "L" else "right"
        have = np.asarray(np.isfinite(outputs[side + "AnkleMoment"]).all(axis=1))
        window = np.asarray(np.isfinite(outputs[side + "GroundReactionForce"]).all(axis=1))
        other = "R" if side == "L" else "L"
        theirs = np.asarray(np.isfinite(outputs[other + "GroundReactionForce"]).all(axis=1))
        # strike frames the foot was given whose force is not the foot's: with the ankle
        # centre missing they are lost frames (the bones named below), else it is off
        # the plate
        missing = np.zeros(n, dtype=bool)
        for c in mine:
            r = by_plate.get(c.plate)
            if r is None or ajc is None or side not in ajc:
                continue
            seg = slice(c.first, c.last + 1)
            # the strike's own frames only (a whole-trial mask per strike made this
            # quadratic in the trial's length)
            with np.errstate(invalid="ignore"):
                off: NDArray[np.bool_] = np.asarray(
                    (np.linalg.norm(np.nan_to_num(r.force[seg]), axis=1) > 5.0)
                    & ~r.saturated[seg], dtype=bool)
            off &= ~window[seg] & ~theirs[seg] & ~have[seg]
            gap = off & np.isnan(ajc[side][seg]).any(axis=1)
            missing[seg] |= gap
            off &= ~gap
            if not off.any():
                continue
            idx = np.flatnonzero(off) + c.first
            past = outside_distance(ajc[side][idx], r.plate.corners)
            surface = float(np.mean(r.plate.corners[:, 2]))
            high = ajc[side][idx, 2] - surface
            why = []
            fin = past[np.isfinite(past)]
            if fin.size and fin.max() > 0:
                why.append(f"its ankle joint centre is past the plate's edge by up to "
                           f"{float(fin.max()):.1f} mm")
            with np.errstate(invalid="ignore"):
                if (high >= ANKLE_HEIGHT).any():
                    why.append(f"its ankle joint centre is {ANKLE_HEIGHT:.0f} mm or more "
                               "above the plate")
            off_lines.append(
                f"the {leg} foot is given plate {c.plate}'s strike of frames "
                f"{c.first + first}-{c.last + first} but not its force on frame(s) "
                f"{_frame_ranges(idx, first)}: "
                f"{' and '.join(why) or 'the foot is not over the plate'} there (a "
                "frame's force is the foot's only while its ankle centre is over the plate, "
                "as Nexus decides); its ground reaction and joint kinetics are empty there")
        if not (window | missing).any():
            continue
        any_loaded = True
        any_kinetics |= bool((have & window).any())
        lost = np.flatnonzero((window | missing) & ~have)
        if lost.size == 0:
            continue
        gone = []
        for b in _BONES:
            arr = trial.markers.get(side + b)
            if arr is None:
                continue
            bad = np.flatnonzero(np.isnan(np.asarray(arr)[lost]).any(axis=1))
            if bad.size:
                gone.append((side + b, lost[bad]))
        plates = sorted({c.plate for c in mine})
        head = (f"the {leg} foot's contact on plate(s) {plates} has no joint "
                f"kinetics on frame(s) {_frame_ranges(lost, first)}")
        named = (np.unique(np.concatenate([f for _, f in gone])) if gone
                 else np.zeros(0, dtype=np.int64))
        rest = np.setdiff1d(lost, named)
        causes = []
        if gone:
            names = ", ".join(nm for nm, _ in gone)
            causes.append(f"bones {names} missing on frames {_frame_ranges(named, first)}")
        if rest.size:
            ends = rest[(rest < reach) | (rest >= n - reach)]
            inner = np.setdiff1d(rest, ends)
            if ends.size:
                causes.append(
                    f"frames {_frame_ranges(ends, first)} lie within {reach} frames of the "
                    f"trial's ends (it has {n} frame(s)), and the derivatives of the "
                    "segments' motion need neighbouring frames with every bone")
            if inner.size:
                near = []
                for b in _BONES:
                    arr = trial.markers.get(side + b)
                    if arr is None:
                        continue
                    nan = np.isnan(np.asarray(arr)).any(axis=1)
                    lo = np.maximum(inner - reach, 0)
                    hi = np.minimum(inner + reach, n - 1)
                    cum = np.concatenate([[0], np.cumsum(nan)])
                    if (cum[hi + 1] - cum[lo] > 0).any():
                        near.append(side + b)
                causes.append(
                    f"frames {_frame_ranges(inner, first)}: the derivatives of the segments' "
                    f"motion need {reach} neighbouring frames with every bone either side"
                    + (f", and bones {', '.join(near)} have a gap there" if near else ""))
        lost_lines.append(head + ": " + "; ".join(causes))
    if any_loaded and not any_kinetics:
        raise NoKineticsError(
            f"{where}: " + "; ".join(lost_lines) + "; nothing to compute: give a trial "
            "whose bones cover the contacts and the frames around them")
    for line in lost_lines:
        warnings.warn(KineticsWarning(f"{where}: {line}; those frames are left empty"),
                      stacklevel=3)
    for line in off_lines:
        warnings.warn(KineticsWarning(f"{where}: {line}"), stacklevel=3)
