"""Force plates to ground reaction: force, centre of pressure and free moment in the lab.

Everything here is measured against the ground reaction forces Nexus stores
(``{L,R}GroundReactionForce``), see ``docs/kinetics.md``:

* plate channels per C3D type (:func:`plate_wrench`): type 1 (force, CoP, Tz), 2 (force and
  moment at the transducer), 3 (Kistler's 8 channels), 4 (type 2 through CAL_MATRIX);
* the plate's axes from its corners (:func:`plate_axes`), ORIGIN taken with its z pointing
  from the transducer up to the surface (a positive stored z, as Nexus writes it, is
  negated, as BTK and ezc3d do);
* analog samples to video frames (:func:`frame_means`): the mean of the
  ``2 * (spf // 2) + 1`` samples centred on the frame's first sample (11 samples for
  1000 Hz analogs at 100 Hz) - matching Nexus's stored GRF to 4e-5 N on every file;
* the frame wrench is turned into the lab, and the centre of pressure and free moment
  computed from the frame-mean wrench (:func:`ground_reaction`).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidFileError, KineticsWarning
from ..io.analog import (
    CHANNELS_PER_TYPE,
    EXTREME_BLOCK,
    ChannelExtremes,
    ForcePlate,
    saturated_runs,
)

__all__ = [
    "PlateReaction",
    "plate_axes",
    "plate_wrench",
    "frame_means",
    "ground_reaction",
    "plate_reactions",
    "moment_scale",
    "check_horizontal",
    "DEFAULT_THRESHOLD",
]

Array = NDArray[np.float64]

#: Contact threshold on the vertical force of a frame, N (see docs/kinetics.md).
DEFAULT_THRESHOLD: float = 2.0


@dataclasses.dataclass(frozen=True, eq=False)
class PlateReaction:
    """The ground reaction of one plate at the video frames, in lab coordinates.

    Attributes
    ----------
    plate : ForcePlate
    force : ndarray, shape (n_frames, 3), N
        Force of the ground on the foot (vertical positive up when loaded).
    cop : ndarray, shape (n_frames, 3), mm
        Centre of pressure on the plate's surface (NaN where the vertical force is 0).
    free_moment : ndarray, shape (n_frames, 3), N.mm
        The moment about the plate's normal at the CoP (ground on foot).
    loaded : ndarray of bool, shape (n_frames,)
        |vertical force| above the contact threshold.
    saturated : ndarray of bool, shape (n_frames,)
        A channel of the frame's samples is clipped: 3 or more consecutive samples at its
        converter's rail, or a long run of one value at the channel's extreme
        (:func:`gaitangles.io.analog.saturated_samples`).
    """

    plate: ForcePlate
    force: Array
    cop: Array
    free_moment: Array
    loaded: NDArray[np.bool_]
    saturated: NDArray[np.bool_]


def plate_axes(corners: Array) -> tuple[Array, Array]:
    """The plate's frame from its corners.

    Parameters
    ----------
    corners : ndarray, shape (4, 3), mm
        Corners 1-4 (C3D numbering: 1 in +x +y, 2 in -x +y, 3 in -x -y, 4 in +x -y).

    Returns
    -------
    R : ndarray, shape (3, 3)
        Columns: the plate's x, y, z axes in lab coordinates (z = x cross y, into the plate
        for Vicon's AMTI and Kistler set-ups).
    centre : ndarray, shape (3,), mm
        Centre of the surface (mean of the corners).
    """
    c = np.asarray(corners, dtype=np.float64)
    x = (c[0] - c[1]) + (c[3] - c[2])
    y = (c[0] - c[3]) + (c[1] - c[2])
    x = x / np.linalg.norm(x)
    z = np.cross(x, y)
    z = z / np.linalg.norm(z)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1), c.mean(axis=0)


def _channels(plate: ForcePlate, analogs: Array) -> Array:
    idx = np.asarray(plate.channels, dtype=np.int64) - 1
    if idx.min() >= 0 and idx.max() < analogs.shape[1] and (np.diff(idx) == 1).all():
        return np.asarray(analogs[:, idx[0] : idx[-1] + 1], dtype=np.float64)  # a view
    if idx.min() < 0 or idx.max() >= analogs.shape[1]:
        raise InvalidFileError(
            f"force plate {plate.number}: FORCE_PLATFORM:CHANNEL names analog channels "
            f"{list(plate.channels)} but the file has {analogs.shape[1]}; the file's force "
            "plate set-up is damaged: re-export it from Nexus"
        )
    return np.asarray(analogs[:, idx], dtype=np.float64)


def plate_wrench(plate: ForcePlate, analogs: Array,
                 channels: Array | None = None) -> tuple[Array, Array, float]:
    """Force and moment of a plate's channels, in plate coordinates, at the transducer.

    Parameters
    ----------
    plate : ForcePlate
    analogs : ndarray, shape (n_samples, n_channels)
        Scaled analog samples (N, N.mm; a channel in N.m is not rescaled here).

    Returns
    -------
    force, moment : ndarray, shape (n_samples, 3)
        As the channels hold them (the plate's reaction on the foot), plate axes; moment
        about the transducer origin
        (type 1: about the surface centre).
    h : float
        Plate-z coordinate of the surface relative to the point the moment is about (mm,
        negative: the surface is above it).
    channels : ndarray, shape (n_samples, 6 or 8), optional
        The plate's channels when already taken out of ``analogs``.
    """
    ch = _channels(plate, analogs) if channels is None else channels
    o = np.asarray(plate.origin, dtype=np.float64)
    if plate.type == 4:
        if plate.cal_matrix is None:
            raise InvalidFileError(
                f"force plate {plate.number}: TYPE 4 needs FORCE_PLATFORM:CAL_MATRIX, which "
                "the file lacks; re-export it with the plate's calibration"
            )
        ch = ch @ np.asarray(plate.cal_matrix, dtype=np.float64).T
    if plate.type in (2, 4):
        oz = o[2] if o[2] <= 0 else -o[2]
        return ch[:, :3], ch[:, 3:6], float(oz)
    if plate.type == 3:
        a, b, az0 = o
        fx12, fx34, fy14, fy23, fz1, fz2, fz3, fz4 = ch.T
        force = np.stack([fx12 + fx34, fy14 + fy23, fz1 + fz2 + fz3 + fz4], axis=1)
        moment = np.stack(
            [
                b * (fz1 + fz2 - fz3 - fz4),
                a * (-fz1 + fz2 + fz3 - fz4),
                b * (-fx12 + fx34) + a * (fy14 - fy23),
            ],
            axis=1,
        )
        return force, moment, float(az0 if az0 <= 0 else -az0)
    # type 1: Fx Fy Fz, CoP x y on the surface (plate axes, from the centre), Tz
    force = ch[:, :3]
    px, py, tz = ch[:, 3], ch[:, 4], ch[:, 5]
    # the moment about the surface centre that puts the CoP at (px, py)
    moment = np.stack([py * force[:, 2], -px * force[:, 2], tz + px * force[:, 1]
                       - py * force[:, 0]], axis=1)
    return force, moment, 0.0


def frame_means(samples: Array, samples_per_frame: int, n_frames: int) -> Array:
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
            # row-major, as a row-major ``samples`` would be summed (a column-major block
            # would be summed pairwise: another rounding)
            sums[j] = np.ascontiguousarray(samples[starts[j] : starts[j] + spf]).sum(axis=0)
        # the inner windows are one run of frames (lo rises), their starts spf apart:
        # slices, not gathers
        i0, i1 = int(idx[0]), int(idx[-1]) + 1
        if 2 * half + 1 > spf:
            s0 = int(starts[0]) + spf
            sums += samples[s0 : s0 + spf * (idx.size - 1) + 1 : spf]
        out[i0:i1] = sums / float(2 * half + 1)
    for i in np.flatnonzero(~inner):
        a, b = max(int(lo[i]), 0), min(int(hi[i]), n)
        if b > a:
            out[i] = np.ascontiguousarray(samples[a:b]).mean(axis=0)
    return np.asarray(out, dtype=np.float64)


def _saturated(ch: Array, limits: Array | None, spf: int,
               n_frames: int, analog_rate: float = 0.0,
               extremes: ChannelExtremes | None = None) -> NDArray[np.bool_]:
    """Frames holding a clipped sample (:func:`gaitangles.io.analog.saturated_samples`;
    ``extremes``: the channels' :class:`~gaitangles.io.analog.ChannelExtremes`, when
    already taken)."""
    out = np.zeros(n_frames, dtype=bool)
    if ch.shape[0] < 3:
        return out
    clip = saturated_runs(ch, limits, analog_rate, extremes)
    if clip.shape[0]:
        # every frame whose averaging window (:func:`frame_means`: the samples within
        # spf // 2 of its first sample) holds a clipped sample: a run of samples
        # a..b reaches the frames from the first whose window ends at or after a to the
        # last whose window starts at or before b
        step = max(int(spf), 1)
        half = step // 2
        first = np.maximum(-(-(clip[:, 1] - half) // step), 0)
        last = np.minimum((clip[:, 2] + half) // step, n_frames - 1)
        keep = first <= last
        edges = np.zeros(n_frames + 1, dtype=np.int64)
        np.add.at(edges, first[keep], 1)
        np.add.at(edges, last[keep] + 1, -1)
        out = np.cumsum(edges[:-1]) > 0
    return out


#: About how many samples :func:`_sample_pass` holds at a time (4 plates' 24 channels:
#: 0.7 MB, in cache).
_CHUNK_SAMPLES: int = 4096


@dataclasses.dataclass(frozen=True)
class _SamplePass:
    """What :func:`_sample_pass` finds in one pass over a plate's channels."""

    means: Array | None  # (n_frames, k): frame_means of the channels
    extremes: ChannelExtremes
    #: per (Fz, Mx, My) columns asked about: (samples loaded, their lever arms not NaN,
    #: those below _MIN_LEVER_MM)
    lever: list[tuple[int, int, int]]

    def columns(self, idx: NDArray[np.int64], lever: int | None) -> _SamplePass:
        """The pass of columns ``idx`` only, with the counts of lever ``lever``."""
        # a run of columns is a view (the same figures as a copy)
        cols: NDArray[np.int64] | slice = idx
        if idx.size and (np.diff(idx) == 1).all():
            cols = slice(int(idx[0]), int(idx[-1]) + 1)
        return _SamplePass(None if self.means is None else self.means[:, cols],
                           self.extremes.columns(idx),
                           [] if lever is None else [self.lever[lever]])


def _sample_pass(rows: Array, spf: int, n_frames: int, means: bool = True,
                 lever_force: float | None = None,
                 levers: Sequence[tuple[int, int, int]] = ((2, 3, 4),)) -> _SamplePass:
    """One pass over channels ``rows`` (n_samples, k; a row-major view of the analog
    block: one plate's, or several plates' at once), a few thousand samples at a time
    laid out column-major in a buffer that stays in cache, for everything the plates'
    reactions read from their samples:

    * their frame means, :func:`frame_means`'s figures bit for bit: each frame's
      ``np.add.reduceat`` block is the same block of the same samples (the last one
      before the trial's end, which :func:`frame_means` sums row by row, is summed so);
    * their extremes (:class:`~gaitangles.io.analog.ChannelExtremes`), block by block;
    * with ``lever_force``, :func:`moment_scale`'s counts for each ``(Fz, Mx, My)``
      triple of columns in ``levers`` (a type 2 plate's third to fifth channels): the
      samples whose |Fz| is above it, their lever arms ``hypot(Mx, My) / |Fz|`` that
      are not NaN and those below :data:`_MIN_LEVER_MM`.

    One read of the samples instead of a column-major copy of them and a pass for each.
    """
    n, k = rows.shape
    spf = max(int(spf), 1)
    half = spf // 2
    width = 2 * half + 1
    size = EXTREME_BLOCK
    nb = n // size
    bmax, bmin = np.empty((nb, k)), np.empty((nb, k))
    out = np.full((n_frames, k), np.nan) if means else None
    # window i: samples i*spf - half ... i*spf + half (2*half + 1 of them), cut at the ends
    lo = np.arange(n_frames) * spf - half
    inner = (lo >= 0) & (lo + width <= n)
    idx = np.flatnonzero(inner)
    i0, i1 = (int(idx[0]), int(idx[-1]) + 1) if idx.size else (0, 0)
    step = math.lcm(size, spf)
    step *= max(1, _CHUNK_SAMPLES // step)  # whole blocks and whole frames per chunk
    buf = np.empty((min(step + width, n), k), order="F")
    counts = np.zeros((len(levers) if lever_force is not None else 0, 3), dtype=np.int64)
    for s0 in range(0, n, step):
        s1 = min(s0 + step, n)
        b0, b1 = max(s0 - half, 0), min(s1 + half + 1, n)
        view = buf[: b1 - b0]
        view[...] = rows[b0:b1]
        off = s0 - b0
        whole = (s1 - s0) // size
        if whole:
            blocks = view[off : off + whole * size].reshape(whole, size, k)  # a view
            blocks.max(axis=1, out=bmax[s0 // size : s0 // size + whole])
            blocks.min(axis=1, out=bmin[s0 // size : s0 // size + whole])
        # the inner frames whose first sample lies in s0..s1 - 1
        f0, f1 = max(s0 // spf, i0), min(-(-s1 // spf), i1)
        if out is not None and f1 > f0:
            st = np.arange(f0, f1) * spf - half - b0
            # every block ends spf samples after it starts (the buffer may run on)
            cuts = st if st[-1] + spf == view.shape[0] else np.append(st, st[-1] + spf)
            sums = np.add.reduceat(view, cuts, axis=0)[: st.size]
            if width > spf:
                sums += view[st + spf]
            out[f0:f1] = sums / float(width)
        for j, (cz, cx, cy) in enumerate(levers if lever_force is not None else ()):
            part = view[off : off + s1 - s0]
            fz = np.abs(part[:, cz])
            with np.errstate(invalid="ignore"):
                on = fz > lever_force
            lever = np.hypot(part[:, cx][on], part[:, cy][on]) / fz[on]
            with np.errstate(invalid="ignore"):
                counts[j] += (lever.size, lever.size - np.count_nonzero(np.isnan(lever)),
                              np.count_nonzero(lever < _MIN_LEVER_MM))
    if out is not None:
        if i1 > i0 and n - int(lo[i1 - 1]) != spf:
            # frame_means' last block ran to the trial's end and was summed row by row
            a = int(lo[i1 - 1])
            last = np.ascontiguousarray(rows[a : a + spf]).sum(axis=0)
            if width > spf:
                last += rows[a + spf]
            out[i1 - 1] = last / float(width)
        for i in np.flatnonzero(~inner):
            a, b = max(int(lo[i]), 0), min(int(lo[i]) + width, n)
            if b > a:
                out[i] = np.ascontiguousarray(rows[a:b]).mean(axis=0)
    return _SamplePass(means=out, extremes=ChannelExtremes.from_blocks(rows, bmax, bmin),
                       lever=[(int(a), int(b), int(c)) for a, b, c in counts])


def _joint_pass(plates: Sequence[ForcePlate], analogs: Array, spf: int, n_frames: int,
                threshold: float) -> list[_SamplePass | None]:
    """:func:`_sample_pass` of every plate's channels in one pass over the analog block
    when the plates' channels are one run of columns (Vicon's 6 or 8 a plate, plate
    after plate): each row of samples is read once for all plates. None for each plate
    when they are not (each then makes its own pass), or for a plate whose channels do
    not exist (:func:`_channels` refuses it in its turn)."""
    n_ch = analogs.shape[1]
    idx = [np.asarray(p.channels, dtype=np.int64) - 1 for p in plates]
    good = [bool(i.size and i.min() >= 0 and i.max() < n_ch) for i in idx]
    cols = sorted({int(c) for i, g in zip(idx, good, strict=True) if g for c in i})
    if not cols or cols[-1] - cols[0] + 1 != len(cols):
        return [None] * len(plates)
    c0 = cols[0]
    levers = [(int(i[2]) - c0, int(i[3]) - c0, int(i[4]) - c0)
              for p, i, g in zip(plates, idx, good, strict=True) if g and p.type == 2]
    sp = _sample_pass(np.asarray(analogs[:, c0 : cols[-1] + 1], dtype=np.float64), spf,
                      n_frames, means=True, lever_force=10.0 * threshold, levers=levers)
    out: list[_SamplePass | None] = []
    k = 0
    for p, i, g in zip(plates, idx, good, strict=True):
        lever = None
        if g and p.type == 2:
            lever, k = k, k + 1
        out.append(sp.columns(i - c0, lever) if g else None)
    return out


def _rows_times(a: Array, m: Array, chunk: int = 4096) -> Array:
    """``a @ m`` for a long (n, 3) ``a`` and a 3x3 ``m``, in blocks of ``chunk`` rows:
    the same products row for row (the same figures, bit for bit), but one matrix
    product over 10^5 rows costs ~0.3 us a row (BLAS's threads on a busy machine) and
    the blocks ~0.01."""
    n = a.shape[0]
    if n <= chunk:
        return np.asarray(a @ m, dtype=np.float64)
    out = np.empty((n, m.shape[1]))
    for i in range(0, n, chunk):
        np.matmul(a[i : i + chunk], m, out=out[i : i + chunk])
    return out


def ground_reaction(
    plate: ForcePlate,
    analogs: Array,
    samples_per_frame: int,
    n_frames: int,
    threshold: float = DEFAULT_THRESHOLD,
    limits: Array | None = None,
    analog_rate: float = 0.0,
    moment_scale: float = 1.0,
) -> PlateReaction:
    """One plate's ground reaction at the video frames, in lab coordinates.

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
    limits : ndarray, shape (n_channels, 2), or None
        Every analog channel's converter rails (``Trial.analog_limits``): a frame with a
        sample clipped at a rail is ``saturated``. None: no rail known, none found.
    analog_rate : float
        Samples per second (the minimum duration of a plateau, :func:`saturated_samples`).
    moment_scale : float
        Factor that takes the moment channels (types 2 and 4) to N.mm
        (:func:`moment_scale`: 1000 for channels in N.m).

    Returns
    -------
    PlateReaction
    """
    return _ground_reaction(plate, analogs, samples_per_frame, n_frames, threshold, limits,
                            analog_rate, moment_scale, None)


def _ground_reaction(plate: ForcePlate, analogs: Array, samples_per_frame: int,
                     n_frames: int, threshold: float, limits: Array | None,
                     analog_rate: float, moment_scale: float,
                     sp: _SamplePass | None) -> PlateReaction:
    """:func:`ground_reaction`, ``sp``: the plate's :func:`_sample_pass` when already
    made (:func:`plate_reactions` makes it once for :func:`moment_scale` and this)."""
    rows = _channels(plate, analogs)  # a view when the channels are consecutive
    if sp is None:
        # one pass over the (row-major, all-channel) analog block, in cache-sized pieces:
        # the frame means and extremes of the channels (a type 1 plate's means are of
        # its wrench, per sample, below)
        sp = _sample_pass(rows, samples_per_frame, n_frames, means=plate.type != 1)
    lim = None
    if limits is not None and np.shape(limits)[0] >= max(plate.channels):
        lim = np.asarray(limits)[np.asarray(plate.channels) - 1]
    sat = _saturated(rows, lim, samples_per_frame, n_frames, analog_rate, sp.extremes)
    z0, z1 = plate.zero
    zero_range = None
    if z0 >= 1 and z1 >= z0:
        lo, hi = (z0 - 1) * samples_per_frame, min(z1 * samples_per_frame, rows.shape[0])
        zero_range = (lo, hi) if hi > lo else None
    if plate.type == 1:
        # type 1 channels are not linear in the wrench (they hold the CoP): per sample
        force, moment, h = plate_wrench(plate, analogs, np.asarray(rows))
        wrench = np.hstack([force, moment])
        if zero_range is not None:
            wrench = wrench - wrench[zero_range[0] : zero_range[1]].mean(axis=0)
        fm = frame_means(wrench, samples_per_frame, n_frames)
        f, m = fm[:, :3], fm[:, 3:]
    else:
        # types 2-4 are linear in the channels: average the channels to frames first
        assert sp.means is not None
        ch = sp.means
        if zero_range is not None:
            ch = ch - np.asarray(rows[zero_range[0] : zero_range[1]]).mean(axis=0)
        force, moment, h = plate_wrench(plate, analogs, ch)
        f, m = force, moment * moment_scale if moment_scale != 1.0 else moment
    R, centre = plate_axes(plate.corners)
    o = np.asarray(plate.origin, dtype=np.float64)
    if plate.type in (2, 4):
        o_up = o if o[2] <= 0 else -o  # transducer -> surface centre, plate axes
        transducer = centre - R @ o_up
    else:
        transducer = centre.copy()
    fz = f[:, 2]
    # the CoP in plate axes, written where it is used (the same operations, in the same
    # order, as the plain expressions in the comments; fewer (n, 3) temporaries)
    local = np.empty((fz.shape[0], 3))
    x, y = local[:, 0], local[:, 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        np.divide(h * f[:, 0] - m[:, 1], fz, out=x)  # x = (h * fx - my) / fz
        np.divide(m[:, 0] + h * f[:, 1], fz, out=y)  # y = (mx + h * fy) / fz
    local[~(np.abs(fz) > 1e-9), :2] = np.nan  # no CoP where no vertical force (or NaN)
    local[:, 2] = h
    tz = m[:, 2] - x * f[:, 1] + y * f[:, 0]
    cop = _rows_times(local, R.T)
    cop += transducer  # cop = transducer + local @ R.T
    # the CoP lies on the surface plane: project out any numerical offset along the normal
    n_lab = R[:, 2]
    off = cop - centre
    np.multiply((off @ n_lab)[:, None], n_lab, out=off)
    cop -= off  # cop = cop - ((cop - centre) @ n_lab)[:, None] * n_lab
    # the channels hold the plate's reaction on the foot (a loaded AMTI plate reads a
    # negative Fz along its downward z): turning them into the lab is all it takes
    reaction = _rows_times(f, R.T)
    free = tz[:, None] * n_lab[None, :]
    vertical = reaction[:, 2]
    loaded = np.abs(vertical) > threshold
    return PlateReaction(plate=plate, force=reaction, cop=cop, free_moment=free,
                         loaded=loaded, saturated=sat)


def plate_reactions(
    plates: Sequence[ForcePlate],
    analogs: Array,
    analog_rate: float,
    rate: float,
    n_frames: int,
    threshold: float = DEFAULT_THRESHOLD,
    limits: Array | None = None,
    units: Sequence[str] = (),
    where: str = "",
) -> list[PlateReaction]:
    """:func:`ground_reaction` of every plate (types 1-4); ``limits``: the channels'
    converter rails (``Trial.analog_limits``); ``units``: ANALOG:UNITS per channel
    (``Trial.analog_units``), weighed against the data by :func:`moment_scale`.

    Raises
    ------
    InvalidFileError
        A plate that does not lie in the lab's horizontal (X-Y) plane
        (:func:`check_horizontal`); two plates naming the same analog channel.
    """
    spf = int(round(analog_rate / rate)) if rate > 0 else 1
    out = []
    used = [p for p in plates if p.type in CHANNELS_PER_TYPE]
    for k, p in enumerate(used):
        for q in used[:k]:
            shared = sorted(set(p.channels) & set(q.channels))
            if shared:
                raise InvalidFileError(
                    f"force plates {q.number} and {p.number} both name analog channel(s) "
                    f"{shared} in FORCE_PLATFORM:CHANNEL: one plate's forces would be "
                    "read as the other's; the file's force plate set-up is damaged: "
                    "re-export it from Nexus")
    # one pass over the samples for every plate's reaction and (type 2) the counts
    # moment_scale decides on (type 4's moments go through the calibration's matrix
    # product: moment_scale takes them from the rows)
    passes = _joint_pass(used, analogs, spf, n_frames, threshold)
    for p, joint in zip(used, passes, strict=True):
        check_horizontal(p)
        sp = joint if joint is not None else _sample_pass(
            _channels(p, analogs), spf, n_frames, means=p.type != 1,
            lever_force=10.0 * threshold if p.type == 2 else None)
        scale = (moment_scale(p, analogs, units, threshold, where,
                              lever_counts=sp.lever[0] if sp.lever else None)
                 if p.type in (2, 4) else 1.0)
        out.append(_ground_reaction(p, analogs, spf, n_frames, threshold, limits,
                                    analog_rate, scale, sp))
    return out


#: Largest angle between a plate's normal and the lab's Z axis, degrees.
MAX_TILT_DEG: float = 20.0


def check_horizontal(plate: ForcePlate) -> None:
    """Refuse a plate whose surface is not in the lab's X-Y plane.

    The kinetics take the lab's Z axis as vertical (gravity along -Z, the vertical force
    its Z component, a foot over a plate in X-Y), as Nexus's labs are set up. A lab with
    another vertical (a Y-up capture: the plates' normal along Y) would give wrong
    moments, so it is refused, naming the axis.

    Raises
    ------
    InvalidFileError
    """
    R, _ = plate_axes(plate.corners)
    normal = R[:, 2]
    axis = int(np.argmax(np.abs(normal)))
    tilt = float(np.degrees(np.arccos(min(abs(float(normal[2])), 1.0))))
    if tilt > MAX_TILT_DEG:
        raise InvalidFileError(
            f"force plate {plate.number} is not level in the lab: its surface's normal "
            f"is {tilt:.0f} deg from the Z axis (along {'XYZ'[axis]}); gaitangles' "
            "kinetics need the lab's Z axis vertical (gravity along -Z): re-export the "
            "trial with Z up, or check FORCE_PLATFORM:CORNERS"
        )


#: Moment-channel unit words that mean N.m (ANALOG:UNITS).
_NM_WORDS = frozenset({"nm", "n.m", "n-m", "n*m", "n m"})
#: A centre of pressure this close to the transducer's axis on every loaded frame is a
#: moment in N.m read as N.mm (mm): no foot walks or stands that still on a plate.
_MIN_LEVER_MM: float = 1.0


def moment_scale(plate: ForcePlate, analogs: Array, units: Sequence[str] = (),
                 threshold: float = DEFAULT_THRESHOLD, where: str = "",
                 lever_counts: tuple[int, int, int] | None = None) -> float:
    """The factor that takes a type 2 or 4 plate's moment channels to N.mm: 1 or 1000.

    The unit words of real files cannot be trusted: Vicon Workstation's files
    (c3d.org's gait-pig, Vicon_analysis) label moment channels ``Nm`` that hold N.mm
    (Vicon's stored moments match them as N.mm, correlation 1.00), BTK's FunctionalWalk
    labels every channel ``V``. The data decide: with the moments taken as N.mm, the
    lever arm ``|M_horizontal| / |Fz|`` at the transducer is the distance of the centre
    of pressure from it, tens to hundreds of mm while a foot is on the plate; a median
    below :data:`_MIN_LEVER_MM` over the loaded frames is N.m (1000 times smaller). A
    plate that is never loaded keeps what its units say.

    ``lever_counts`` (type 2): the samples loaded (|Fz| above ``10 * threshold``), their
    lever arms that are not NaN and those below :data:`_MIN_LEVER_MM`, when already
    counted (:func:`plate_reactions`' one pass over the samples): the median is then
    taken only when the counts do not settle it, or for the warning's figure.

    Warns
    -----
    KineticsWarning
        The data contradict the channels' unit words (``Nmm`` holding N.m).
    """
    n_ch = analogs.shape[1]
    words = {units[c - 1].strip().lower() for c in plate.channels[3:6]
             if 0 < c <= len(units)} if units else set()
    labelled_nm = bool(words) and words <= _NM_WORDS
    ch = _channels(plate, analogs) if max(plate.channels) <= n_ch else None
    if ch is None:
        return 1.0
    if lever_counts is not None and plate.type == 2:
        n_loaded, valid, below = lever_counts
        if n_loaded < 5:
            return 1000.0 if labelled_nm else 1.0
        decided = _median_below_counts(valid, below)
        if decided is not None and (labelled_nm or not decided):
            return 1000.0 if decided else 1.0
    if plate.type == 4 and plate.cal_matrix is not None:
        ch = ch @ np.asarray(plate.cal_matrix, dtype=np.float64).T
    f, m = ch[:, :3], ch[:, 3:6]
    fz = np.abs(f[:, 2])
    with np.errstate(invalid="ignore"):
        loaded = fz > 10.0 * threshold
    if np.count_nonzero(loaded) < 5:
        return 1000.0 if labelled_nm else 1.0
    lever = np.hypot(m[loaded, 0], m[loaded, 1]) / fz[loaded]
    in_nm = _median_below(lever, _MIN_LEVER_MM)
    if in_nm and not labelled_nm:
        warnings.warn(KineticsWarning(
            f"{where + ': ' if where else ''}force plate {plate.number}: the moment "
            "channels say "
            f"'{'/'.join(sorted(words)) or 'no unit'}' but hold N.m (as N.mm the centre of "
            f"pressure would stay within {float(np.nanmedian(lever)):.2f} mm of the "
            "transducer on every loaded frame): they are read as N.m"), stacklevel=3)
    return 1000.0 if in_nm else 1.0


def _median_below(values: Array, limit: float) -> bool:
    """``float(np.nanmedian(values)) < limit``, from two counts where they settle it.

    With ``v`` valid (not NaN) values of which ``b`` are below ``limit``, the median (the
    middle value, or the mean of the two middle ones) is below when ``b > v // 2`` (every
    middle value below) and not below when ``b < (v + 1) // 2`` (a middle value at or
    above); otherwise (an even ``v`` and ``b = v / 2``, or no valid value) the median
    itself decides."""
    v = values.size - int(np.count_nonzero(np.isnan(values)))
    with np.errstate(invalid="ignore"):
        b = int(np.count_nonzero(values < limit))
    decided = _median_below_counts(v, b)
    return float(np.nanmedian(values)) < limit if decided is None else decided


def _median_below_counts(valid: int, below: int) -> bool | None:
    """:func:`_median_below` from its two counts: ``valid`` values, ``below`` of them
    below the limit; None when the median itself must decide."""
    if valid and below > valid // 2:
        return True
    if valid and below < (valid + 1) // 2:
        return False
    return None
