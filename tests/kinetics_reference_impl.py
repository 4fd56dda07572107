"""Frozen copies of the kinetics code as it was before it was made faster (main a7bc08f+).

tests/test_kinetics_speed.py checks that the faster code computes the same figures, bit
for bit, as these copies. Do not "fix" or speed these up: they are the oracle. Helpers
that were not changed by the speed work (plate_wrench, plate_axes, _channels, runs,
_spans, _over, _span) are
imported from the package.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from gaitangles.io.analog import ForcePlate
from gaitangles.kinetics.assign import (
    CONTACT_FORCE,
    STRIKE_FORCE,
    Contact,
    _over,
    _span,
    _spans,
    runs,
)
from gaitangles.kinetics.forceplate import (
    DEFAULT_THRESHOLD,
    PlateReaction,
    _channels,
    plate_axes,
    plate_wrench,
)

Array = NDArray[np.float64]


def old_inside_plate(points: NDArray[np.float64], corners: NDArray[np.float64],
                 margin: float = 0.0) -> NDArray[np.bool_]:
    """Whether points are over the plate, seen from above (lab x-y), shape (n,).

    The plate's corners are taken as a convex quadrilateral; ``margin`` (mm) grows it.
    NaN points are outside.
    """
    p = np.asarray(points, dtype=np.float64)[:, :2]
    c = np.asarray(corners, dtype=np.float64)[:, :2]
    centre = c.mean(axis=0)
    ok = np.ones(p.shape[0], dtype=bool)
    for k in range(4):
        a, b = c[k], c[(k + 1) % 4]
        edge = b - a
        normal = np.array([edge[1], -edge[0]])
        normal /= np.linalg.norm(normal)
        if (centre - a) @ normal > 0:
            normal = -normal  # outward
        with np.errstate(invalid="ignore"):
            ok &= (p - a) @ normal <= margin
    ok &= np.isfinite(p).all(axis=1)
    return ok


def old_runs_touching(mask: NDArray[np.bool_], first: int, last: int,
                   spans: tuple[NDArray[np.int64], NDArray[np.int64]] | None = None,
                   ) -> NDArray[np.bool_]:
    """The runs of ``mask`` that overlap frames ``first..last`` (``spans``: the runs'
    starts and ends, when already known)."""
    if spans is None:
        rr = runs(mask)
        starts = np.array([a for a, _ in rr], dtype=np.int64)
        ends = np.array([b for _, b in rr], dtype=np.int64)
    else:
        starts, ends = spans
    out = np.zeros(mask.shape[0], dtype=bool)
    lo = int(np.searchsorted(ends, first))  # first run ending at or after ``first``
    for k in range(lo, starts.size):
        if starts[k] > last:
            break
        out[starts[k] : ends[k] + 1] = True
    return out


def old_assign_contacts(
    reactions: Sequence[PlateReaction],
    markers: Mapping[str, NDArray[np.float64]],
    ajc: Mapping[str, NDArray[np.float64]],
    manual: Mapping[int, str | None] | None = None,
) -> tuple[list[Contact], dict[str, list[tuple[PlateReaction, NDArray[np.bool_]]]]]:
    """Assign every strike on every plate to a foot (or reject it).

    Parameters
    ----------
    reactions : sequence of PlateReaction
    markers : mapping of str to ndarray, shape (n, 3)
        The trial's markers (the decision uses the ankle centres only).
    ajc : mapping ``{"L": (n, 3), "R": (n, 3)}``
        Ankle joint centres, mm.
    manual : mapping of int to "L" / "R" / None, optional
        Plate number -> foot, from ``--plates``; plates not named are assigned
        automatically.

    Returns
    -------
    contacts : list of Contact
    per_side : dict ``{"L": [(reaction, frames mask)], "R": [...]}``
        The plates each foot stands on and the frames where each counts.
    """
    manual = dict(manual or {})
    contacts: list[Contact] = []
    per_side: dict[str, list[tuple[PlateReaction, NDArray[np.bool_]]]] = {"L": [], "R": []}
    for r in reactions:
        n = r.force.shape[0]
        vertical = np.nan_to_num(r.force[:, 2])
        loaded = np.linalg.norm(np.nan_to_num(r.force), axis=1) > CONTACT_FORCE
        over = {s: _over(ajc[s], r.plate.corners) for s in ("L", "R") if s in ajc}
        spans = {s: _spans(m) for s, m in over.items()}
        only = {s: over[s] & ~over["R" if s == "L" else "L"] for s in over
                if ("R" if s == "L" else "L") in over}
        only_spans = {s: _spans(m) for s, m in only.items()}
        for first, last in runs(vertical > STRIKE_FORCE):
            peak = first + int(np.argmax(vertical[first : last + 1]))
            counts = {s: int(np.count_nonzero(m[first : last + 1])) for s, m in over.items()}
            side: str | None
            if r.plate.number in manual:
                side = manual[r.plate.number]
                reason = "manual" if side else "set invalid by hand"
            else:
                at_peak = [s for s, m in over.items() if m[peak]]
                if len(at_peak) == 1:
                    side, reason = at_peak[0], "auto"
                elif any(counts.values()):
                    side, reason = max(counts, key=lambda k: counts[k]), "auto"
                else:
                    side, reason = None, "no foot over the plate"
            window: tuple[int, int] | tuple[()] = ()
            if side is not None:
                own = over.get(side, np.zeros(n, dtype=bool))
                if r.plate.number in manual and not own[first : last + 1].any():
                    frames = np.zeros(n, dtype=bool)
                    frames[first : last + 1] = True  # by hand: the strike itself
                else:
                    frames = old_runs_touching(own, first, last, spans[side])
                window_mask = frames.copy()
                frames &= loaded
                per_side[side].append((r, frames))
                if frames.any():
                    idx = np.flatnonzero(window_mask)
                    window = (int(idx[0]), int(idx[-1]))
                other = "R" if side == "L" else "L"
                if r.plate.number not in manual and other in over:
                    # the other foot takes the strike's frames where only its ankle is over
                    extra = old_runs_touching(only[other], first, last, only_spans[other])
                    extra &= loaded & ~own
                    extra[: max(first - 1, 0)] = False
                    extra[last + 2 :] = False
                    if extra.any():
                        per_side[other].append((r, extra))
                        reason = f"auto; {other} on frames {_span(extra)} of it"
            contacts.append(Contact(r.plate.number, side, first, last, window, reason))
    return contacts, per_side


def old_frame_means(samples: Array, samples_per_frame: int, n_frames: int) -> Array:
    """Analog samples to video frames as Nexus does: the mean of ``2 * (spf // 2) + 1``
    samples centred on each frame's first sample (truncated at the ends of the trial).

    Parameters
    ----------
    samples : ndarray, shape (n_samples, k)
    samples_per_frame : int
    n_frames : int

    Returns
    -------
    ndarray, shape (n_frames, k)
    """
    spf = max(int(samples_per_frame), 1)
    half = spf // 2
    n = samples.shape[0]
    k = samples.shape[1]
    out = np.full((n_frames, k), np.nan)
    if n_frames == 0 or n == 0:
        return out
    # window i: samples i*spf - half ... i*spf + half (2*half + 1 of them), cut at the ends
    lo = np.arange(n_frames) * spf - half
    hi = lo + 2 * half + 1
    inner = (lo >= 0) & (hi <= n)
    idx = np.flatnonzero(inner)
    if idx.size:
        # sums over the non-overlapping blocks [lo, lo + spf) without copying the samples,
        # plus the block's last sample when the window is one longer than a block
        starts = lo[idx]
        sums = np.add.reduceat(samples, starts, axis=0)
        # reduceat's last block runs to the end of the array: redo the ones that overrun
        ends = np.append(starts[1:], n)
        over = ends - starts != spf
        for j in np.flatnonzero(over):
            sums[j] = samples[starts[j] : starts[j] + spf].sum(axis=0)
        if 2 * half + 1 > spf:
            sums = sums + samples[starts + spf]
        out[idx] = sums / float(2 * half + 1)
    for i in np.flatnonzero(~inner):
        a, b = max(int(lo[i]), 0), min(int(hi[i]), n)
        if b > a:
            out[i] = samples[a:b].mean(axis=0)
    return np.asarray(out, dtype=np.float64)


def old_saturated(ch: Array, spf: int, n_frames: int) -> NDArray[np.bool_]:
    """Frames holding 3+ consecutive samples at a channel's extreme (clipped amplifier).

    Two passes over the samples (per-frame maxima and minima); only the frames that hold a
    channel's extreme are then looked at sample by sample.
    """
    out = np.zeros(n_frames, dtype=bool)
    n = ch.shape[0]
    spf = max(int(spf), 1)
    if n < 3 or n_frames == 0:
        return out
    starts = np.arange(0, min(n, n_frames * spf), spf)
    bmax = np.maximum.reduceat(ch, starts, axis=0)
    bmin = np.minimum.reduceat(ch, starts, axis=0)
    gmax, gmin = bmax.max(axis=0), bmin.min(axis=0)
    for j in range(ch.shape[1]):
        if gmax[j] == gmin[j]:
            continue  # a flat (or empty) channel
        for extreme, blocks in ((gmax[j], bmax[:, j]), (gmin[j], bmin[:, j])):
            if extreme == 0:
                continue
            for f in np.flatnonzero(blocks == extreme):
                lo, hi = max(f * spf - 2, 0), min((f + 1) * spf + 2, n)
                seg = np.asarray(ch[lo:hi, j]) == extreme
                run3 = seg[2:] & seg[1:-1] & seg[:-2]
                if run3.any():
                    first = lo + int(np.flatnonzero(run3)[0])
                    frames = np.arange(first, first + 3) // spf
                    out[frames[frames < n_frames]] = True
    return out


def old_ground_reaction(
    plate: ForcePlate,
    analogs: Array,
    samples_per_frame: int,
    n_frames: int,
    threshold: float = DEFAULT_THRESHOLD,
    limits: Array | None = None,
) -> PlateReaction:
    """One plate's ground reaction at the video frames, in lab coordinates.

    (The saturation rule is not frozen here: it changed on purpose, from a run at the
    channel's own extreme to a run at the converter's rail, and is the current
    ``_saturated``; its own tests are in test_kinetics.py / test_kinetics_flags.py.)

    The channels are zeroed on FORCE_PLATFORM:ZERO when it names frames (a first frame of
    0, or last < first, means no baseline; Nexus writes ``[1, 0]``), averaged to frames
    (:func:`frame_means`) and turned into the lab; the CoP is where the horizontal moment
    about the surface vanishes and the free moment is what is left about the normal.

    Parameters
    ----------
    plate : ForcePlate
    analogs : ndarray, shape (n_samples, n_channels)
    samples_per_frame : int
    n_frames : int
    threshold : float
        Contact threshold on |vertical force|, N.

    Returns
    -------
    PlateReaction
    """
    raw = _channels(plate, analogs)  # a view when the channels are consecutive
    from gaitangles.kinetics.forceplate import _saturated

    lim = None
    if limits is not None and np.shape(limits)[0] >= max(plate.channels):
        lim = np.asarray(limits)[np.asarray(plate.channels) - 1]
    sat = _saturated(raw, lim, samples_per_frame, n_frames)
    z0, z1 = plate.zero
    zero_range = None
    if z0 >= 1 and z1 >= z0:
        lo, hi = (z0 - 1) * samples_per_frame, min(z1 * samples_per_frame, raw.shape[0])
        zero_range = (lo, hi) if hi > lo else None
    if plate.type == 1:
        # type 1 channels are not linear in the wrench (they hold the CoP): per sample
        force, moment, h = plate_wrench(plate, analogs, np.asarray(raw))
        wrench = np.hstack([force, moment])
        if zero_range is not None:
            wrench = wrench - wrench[zero_range[0] : zero_range[1]].mean(axis=0)
        fm = old_frame_means(wrench, samples_per_frame, n_frames)
    else:
        # types 2-4 are linear in the channels: average the channels to frames first
        ch = old_frame_means(raw, samples_per_frame, n_frames)
        if zero_range is not None:
            ch = ch - np.asarray(raw[zero_range[0] : zero_range[1]]).mean(axis=0)
        force, moment, h = plate_wrench(plate, analogs, ch)
        fm = np.hstack([force, moment])
    f, m = fm[:, :3], fm[:, 3:]
    R, centre = plate_axes(plate.corners)
    o = np.asarray(plate.origin, dtype=np.float64)
    if plate.type in (2, 4):
        o_up = o if o[2] <= 0 else -o  # transducer -> surface centre, plate axes
        transducer = centre - R @ o_up
    else:
        transducer = centre.copy()
    fz = f[:, 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        x = (h * f[:, 0] - m[:, 1]) / fz
        y = (m[:, 0] + h * f[:, 1]) / fz
    ok = np.abs(fz) > 1e-9
    x = np.where(ok, x, np.nan)
    y = np.where(ok, y, np.nan)
    tz = m[:, 2] - x * f[:, 1] + y * f[:, 0]
    local = np.stack([x, y, np.full_like(x, h)], axis=1)
    cop = transducer + local @ R.T
    # the CoP lies on the surface plane: project out any numerical offset along the normal
    n_lab = R[:, 2]
    cop = cop - ((cop - centre) @ n_lab)[:, None] * n_lab
    # the channels hold the plate's reaction on the foot (a loaded AMTI plate reads a
    # negative Fz along its downward z): turning them into the lab is all it takes
    reaction = f @ R.T
    free = tz[:, None] * n_lab[None, :]
    vertical = reaction[:, 2]
    loaded = np.abs(vertical) > threshold
    return PlateReaction(plate=plate, force=reaction, cop=cop, free_moment=free,
                         loaded=loaded, saturated=sat)


def old_plate_reactions(plates, analogs, analog_rate, rate, n_frames,  # type: ignore[no-untyped-def]
                        threshold=DEFAULT_THRESHOLD, limits=None):
    from gaitangles.io.analog import CHANNELS_PER_TYPE

    spf = int(round(analog_rate / rate)) if rate > 0 else 1
    return [old_ground_reaction(p, analogs, spf, n_frames, threshold, limits)
            for p in plates if p.type in CHANNELS_PER_TYPE]


def main_nearest_foot(markers: Mapping[str, NDArray[np.float64]],
                      ajc: Mapping[str, NDArray[np.float64]], corners: NDArray[np.float64],
                      lo: int, hi: int) -> tuple[NDArray[np.float64], NDArray[np.str_],
                                                 NDArray[np.str_]]:
    """assign._nearest_foot as main 0d737b7 had it (frames lo..hi - 1, whole range)."""
    from gaitangles.kinetics.assign import ANKLE_HEIGHT, FOOT_MARKERS, outside_distance

    surface = float(np.mean(np.asarray(corners)[:, 2]))
    best = np.full(hi - lo, np.inf)
    name = np.full(hi - lo, "", dtype="<U8")
    side = np.full(hi - lo, "", dtype="<U1")
    for s in ("L", "R"):
        points = [(s + m, markers.get(s + m)) for m in FOOT_MARKERS]
        points.append((s + "AJC", ajc.get(s)))
        for label, p in points:
            if p is None:
                continue
            q = np.asarray(p, dtype=np.float64)[lo:hi]
            d = outside_distance(q, corners)
            with np.errstate(invalid="ignore"):
                d = np.where(q[:, 2] - surface < ANKLE_HEIGHT, d, np.inf)
            d = np.nan_to_num(d, nan=np.inf)
            closer = d < best
            best = np.where(closer, d, best)
            name = np.where(closer, label, name)
            side = np.where(closer, s, side)
    return best, name, side


def main_over(ajc: NDArray[np.float64], corners: NDArray[np.float64]) -> NDArray[np.bool_]:
    """assign._over as main 0d737b7 had it (inside_plate on every frame)."""
    from gaitangles.kinetics.assign import ANKLE_HEIGHT, inside_plate

    surface = float(np.mean(np.asarray(corners)[:, 2]))
    with np.errstate(invalid="ignore"):
        low = (ajc[:, 2] - surface) < ANKLE_HEIGHT
    return inside_plate(ajc, corners) & low


def main_clipped_samples(values: NDArray[np.float64], limits: NDArray[np.float64] | None,
                         min_run: int = 3) -> NDArray[np.bool_]:
    """io.analog.clipped_samples as main 0d737b7 had it."""
    x = np.asarray(values, dtype=np.float64)
    out = np.zeros(x.shape, dtype=bool)
    if limits is None or x.shape[0] < min_run:
        return out
    lim = np.asarray(limits, dtype=np.float64)
    tol = 1e-6 * np.abs(lim[:, 1] - lim[:, 0])
    known = np.isfinite(lim).all(axis=1)
    with np.errstate(invalid="ignore"):
        inside = ~known | ((x.min(axis=0) > lim[:, 0] + tol)
                           & (x.max(axis=0) < lim[:, 1] - tol))
        if inside.all():
            return out
        rails = ((x <= (lim[:, 0] + tol)) & known, (x >= (lim[:, 1] - tol)) & known)
    for at in rails:
        if not at.any():
            continue
        c = np.concatenate([np.zeros((1, x.shape[1]), dtype=np.int64),
                            np.cumsum(at, axis=0, dtype=np.int64)])
        full = (c[min_run:] - c[:-min_run]) == min_run
        for k in range(min_run):
            out[k : k + full.shape[0]] |= full
    return out


def main_plateau_samples(values: NDArray[np.float64], rate: float) -> NDArray[np.bool_]:
    """io.analog.plateau_samples as main 0d737b7 had it."""
    from gaitangles.io.analog import PLATEAU_MIN_S, PLATEAU_MIN_SAMPLES

    x = np.asarray(values, dtype=np.float64)
    out = np.zeros(x.shape, dtype=bool)
    min_run = max(PLATEAU_MIN_SAMPLES, int(np.ceil(PLATEAU_MIN_S * max(rate, 0.0))))
    if x.shape[0] < min_run:
        return out
    with np.errstate(invalid="ignore"):
        hi = np.nanmax(x, axis=0, initial=-np.inf)
        lo = np.nanmin(x, axis=0, initial=np.inf)
    for j in range(x.shape[1]):
        span = hi[j] - lo[j]
        if not np.isfinite(span) or span <= 0:
            continue
        median: float | None = None
        for ext in (hi[j], lo[j]):
            idx = np.flatnonzero(x[:, j] == ext)
            if idx.size < min_run:
                continue
            breaks = np.flatnonzero(np.diff(idx) != 1)
            first = np.r_[0, breaks + 1]
            last = np.r_[breaks, idx.size - 1]
            long = last - first + 1 >= min_run
            if not long.any():
                continue
            if median is None:
                median = float(np.nanmedian(x[:, j]))
            if abs(ext - median) <= 0.1 * span:
                continue
            for a, b in zip(idx[first[long]], idx[last[long]], strict=True):
                out[a : b + 1, j] = True
    return out


def main_saturated_frames(ch: NDArray[np.float64], limits: NDArray[np.float64] | None,
                          spf: int, n_frames: int, rate: float) -> NDArray[np.bool_]:
    """forceplate._saturated as main 0d737b7 had it (from the per-sample mask)."""
    out = np.zeros(n_frames, dtype=bool)
    if ch.shape[0] < 3:
        return out
    clip = (main_clipped_samples(ch, limits) | main_plateau_samples(ch, rate)).any(axis=1)
    if clip.any():
        step = max(int(spf), 1)
        half = step // 2
        s = np.flatnonzero(clip)
        first = -(-(s - half) // step)
        last = (s + half) // step
        for k in range(int((last - first).max()) + 1):
            f = first + k
            f = f[(f <= last) & (f >= 0) & (f < n_frames)]
            out[f] = True
    return out
