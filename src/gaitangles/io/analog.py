"""Analog channels and the FORCE_PLATFORM group of a C3D, as the C3D standard defines them.

Analog samples are scaled as the standard says::

    value = (raw - |ANALOG:OFFSET[i]|) * ANALOG:SCALE[i] * ANALOG:GEN_SCALE

``SCALE``/``OFFSET`` continue in ``SCALE2``/``OFFSET2``... past 255 channels, as the labels
do. The offset's magnitude is used: an ``UNSIGNED`` file's offset of 32768 does not fit the
signed 16-bit ``OFFSET`` and is stored as -32768 (BTK's ``FunctionalWalk.c3d``); ezc3d reads
it so too. The subtraction is done in float32 and the products in float64, in this order,
as ezc3d does, so both C3D paths give the same bits (:func:`scale_analogs`; the ezc3d path
lets ezc3d apply it, the fast reader applies it to the words it decodes). Integer words are
signed unless ``ANALOG:FORMAT`` says ``UNSIGNED`` (the standard; ezc3d 1.7.2 ignores
FORMAT, which no real file of ../shared/data combines with integer storage).

The analog rate is ``ANALOG:RATE``; there are ``round(analog rate / point rate)`` samples
per video frame, and sample ``k`` of frame ``i`` (both from 0) is row
``i * samples_per_frame + k``.

The FORCE_PLATFORM group describes each plate: ``TYPE`` (1-4), ``CORNERS`` (4 corners in
lab coordinates, mm, numbered as the standard says: corner 1 in the plate's +x +y
quadrant, 2 in -x +y, 3 in -x -y, 4 in +x -y), ``ORIGIN`` (the vector from the centre of
the plate's surface to the transducer's origin, in plate coordinates, as Vicon and AMTI
write it), ``CHANNEL`` (1-based analog channel numbers), ``CAL_MATRIX`` (TYPE 4) and
``ZERO`` (the analog frame range whose mean is the zero baseline; ``[0, 0]`` or a first
frame of 0 means none).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "ForcePlate",
    "AnalogBlock",
    "scale_analogs",
    "force_plates_from_parameters",
    "analogs_from_ezc3d",
    "analog_block",
    "channel_parameter",
    "CHANNELS_PER_TYPE",
    "converter_limits",
    "channel_scales",
    "declared_channels",
    "clipped_samples",
    "plateau_samples",
    "saturated_samples",
    "saturated_runs",
    "ChannelExtremes",
    "EXTREME_BLOCK",
    "unread_plates",
]

#: Analog channels each plate type uses (C3D standard).
CHANNELS_PER_TYPE: Mapping[int, int] = {1: 6, 2: 6, 3: 8, 4: 6}


@dataclasses.dataclass(frozen=True, eq=False)
class ForcePlate:
    """One force platform as the FORCE_PLATFORM group declares it.

    Attributes
    ----------
    number : int
        1-based plate number, in FORCE_PLATFORM order.
    type : int
        C3D plate type: 1 (Fx Fy Fz X Y Tz), 2 (Fx Fy Fz Mx My Mz, AMTI), 3 (8 Kistler
        channels), 4 (type 2 through a 6 x 6 calibration matrix).
    corners : ndarray, shape (4, 3), mm
        Corners 1-4 in lab coordinates.
    origin : ndarray, shape (3,), mm
        ORIGIN as stored (plate coordinates; for type 3 the sensor offsets a, b, az).
    channels : tuple of int
        1-based analog channel numbers (6 or 8).
    cal_matrix : ndarray, shape (n, n), or None
        The calibration matrix (type 4), applied as ``cal_matrix @ channels``.
    zero : tuple of int
        FORCE_PLATFORM:ZERO, 1-based analog frames (``(0, 0)``: no baseline).
    """

    number: int
    type: int
    corners: NDArray[np.float64]
    origin: NDArray[np.float64]
    channels: tuple[int, ...]
    cal_matrix: NDArray[np.float64] | None = None
    zero: tuple[int, int] = (0, 0)

    def as_dict(self) -> dict[str, Any]:
        """``{"type", "corners" (4 x 3), "origin", "channels"}``: what ``info --json`` prints."""
        return {
            "number": self.number,
            "type": self.type,
            "corners": np.asarray(self.corners, dtype=float).round(6).tolist(),
            "origin": np.asarray(self.origin, dtype=float).round(6).tolist(),
            "channels": list(self.channels),
        }


@dataclasses.dataclass(frozen=True, eq=False)
class AnalogBlock:
    """The analog part of a trial.

    Attributes
    ----------
    values : ndarray, shape (n_samples, n_channels)
        Scaled analog samples (units per channel in ``units``), read-only.
    rate : float
        Analog rate in Hz.
    labels, units : tuple of str
        Per channel (ANALOG:LABELS, ANALOG:UNITS).
    force_plates : tuple of ForcePlate
    limits : ndarray, shape (n_channels, 2), or None
        The scaled values at the converter's rails per channel (:func:`converter_limits`).
    """

    values: NDArray[np.float64]
    rate: float
    labels: tuple[str, ...]
    units: tuple[str, ...]
    force_plates: tuple[ForcePlate, ...]
    limits: NDArray[np.float64] | None = None


def scale_analogs(
    raw: NDArray[Any],
    offset: Sequence[float] | NDArray[Any],
    scale: Sequence[float] | NDArray[Any],
    gen_scale: float,
) -> NDArray[np.float64]:
    """Scale raw analog words as the C3D standard says.

    Parameters
    ----------
    raw : ndarray, shape (n_samples, n_channels)
        Words as stored (integers, or floats in a float C3D).
    offset, scale : sequence of float, length n_channels
        ANALOG:OFFSET and ANALOG:SCALE (a shorter list is padded with 0 and 1).
    gen_scale : float
        ANALOG:GEN_SCALE.

    Returns
    -------
    ndarray, shape (n_samples, n_channels)
        ``((raw - |offset|) * scale) * gen_scale``: the difference in float32, the
        products in float64 (ezc3d's arithmetic, bit for bit).
    """
    raw = np.asarray(raw)
    n = raw.shape[1]
    off = np.abs(_padded(offset, n, 0.0)).astype(np.float32)
    sc = _padded(scale, n, 1.0)
    diff = np.subtract(raw, off, dtype=np.float32)
    out = diff.astype(np.float64)
    out *= sc
    out *= np.float64(gen_scale)
    return out


def _padded(values: Any, n: int, fill: float) -> NDArray[np.float64]:
    v = np.asarray(values if values is not None else [], dtype=np.float64).ravel()[:n]
    return np.concatenate([v, np.full(n - v.size, fill)])


def channel_parameter(analog: Mapping[str, Any], name: str) -> list[Any]:
    """``ANALOG:<name>`` with its continuations ``<name>2``, ``<name>3``... as one list
    (files with more than 255 channels split LABELS, SCALE, OFFSET, UNITS so)."""
    values: list[Any] = []
    key, k = name, 2
    while key in analog:
        v = analog[key]
        values += [v] if isinstance(v, str) else list(np.ravel(v) if isinstance(
            v, np.ndarray) else v)
        key, k = f"{name}{k}", k + 1
    return values


def _first(value: Any, default: float = 0.0) -> float:
    arr = np.asarray(value if value is not None else [], dtype=float).ravel()
    return float(arr[0]) if arr.size else default


def force_plates_from_parameters(
    params: Mapping[str, Mapping[str, Any]],
) -> tuple[ForcePlate, ...]:
    """The plates of a FORCE_PLATFORM group (``{group: {name: value}}``, values as ezc3d
    returns them: CORNERS (3, 4, n), ORIGIN (3, n), CHANNEL (6 or 8, n)).

    CORNERS and ORIGIN are in ``POINT:UNITS`` (the C3D standard): they are converted to
    mm with the markers' factor, so a file in metres gives its plates in mm too. A plate
    whose TYPE is not 1-4 or whose arrays are too short is skipped (:func:`unread_plates`
    says which and why).
    """
    from ._common import UNIT_TO_MM

    fp = params.get("FORCE_PLATFORM", {})
    used = int(_first(fp.get("USED"), 0.0))
    if used <= 0:
        return ()
    types, corners, origin, channel = _plate_arrays(fp)
    cal = np.asarray(fp.get("CAL_MATRIX", []), dtype=float)
    zero_v = np.asarray(fp.get("ZERO", [0, 0]), dtype=float).ravel().astype(int)
    zero = (int(zero_v[0]), int(zero_v[1])) if zero_v.size >= 2 else (0, 0)
    units = params.get("POINT", {}).get("UNITS")
    unit = (str(np.ravel(units)[0]) if units is not None and np.size(units) else "mm")
    to_mm = float(UNIT_TO_MM.get(unit.strip().lower() or "mm", 1.0))
    plates = []
    for j in range(used):
        if _plate_problem(j, types, corners, origin, channel) is not None:
            continue
        kind = int(types[j])
        n_ch = CHANNELS_PER_TYPE[kind]
        orig = origin[:, j]
        matrix = None
        if kind == 4 and cal.ndim == 3 and cal.shape[2] > j and cal.shape[0] >= 6:
            # CAL_MATRIX(6, 6, n) is stored column-major (first index fastest), as ezc3d
            # returns it: element [r, c, j] is row r, column c of plate j's matrix (BTK's
            # reading too)
            matrix = np.array(cal[:6, :6, j], dtype=float)
        plates.append(
            ForcePlate(
                number=j + 1,
                type=kind,
                corners=np.array(corners[:, :, j].T, dtype=float) * to_mm,
                origin=np.array(orig[:3], dtype=float) * to_mm,
                channels=tuple(int(c) for c in channel[:n_ch, j]),
                cal_matrix=matrix,
                zero=zero,
            )
        )
    return tuple(plates)


def _plate_problem(j: int, types: NDArray[np.int64], corners: NDArray[np.float64],
                   origin: NDArray[np.float64], channel: NDArray[np.float64]) -> str | None:
    """Why plate ``j`` (0-based) of the FORCE_PLATFORM arrays (shaped as in
    :func:`force_plates_from_parameters`) cannot be read, or None. Every array must hold
    the plate: ORIGIN too (a missing ORIGIN is no transducer at the surface's centre: it
    would move the centre of pressure by the plate's depth, silently), and the corners
    must span a plate (finite, not coincident nor on one line)."""
    if j >= types.size:
        return "FORCE_PLATFORM:TYPE has no entry for it"
    kind = int(types[j])
    if kind not in CHANNELS_PER_TYPE:
        return (f"TYPE {kind}, which gaitangles does not read (types 1-4 of the C3D "
                "standard)")
    if corners.ndim != 3 or corners.shape[:2] != (3, 4) or corners.shape[2] <= j:
        return "its FORCE_PLATFORM:CORNERS entry is missing (4 corners x 3 coordinates)"
    n_ch = CHANNELS_PER_TYPE[kind]
    if channel.ndim != 2 or channel.shape[1] <= j:
        return "its FORCE_PLATFORM:CHANNEL entry is missing"
    if channel.shape[0] < n_ch:
        return (f"TYPE {kind} reads {n_ch} analog channels, but FORCE_PLATFORM:CHANNEL "
                f"lists {channel.shape[0]} per plate")
    if origin.ndim != 2 or origin.shape[0] < 3 or origin.shape[1] <= j:
        return "its FORCE_PLATFORM:ORIGIN entry is missing"
    if not np.isfinite(origin[:3, j]).all():
        return "its FORCE_PLATFORM:ORIGIN is not a number"
    c = corners[:, :, j].T
    if not np.isfinite(c).all():
        return "its FORCE_PLATFORM:CORNERS are not numbers"
    x = (c[0] - c[1]) + (c[3] - c[2])
    y = (c[0] - c[3]) + (c[1] - c[2])
    area = float(np.linalg.norm(np.cross(x, y)))
    if not area > 0.1 * float(np.linalg.norm(x)) * float(np.linalg.norm(y)) or area == 0:
        return ("its FORCE_PLATFORM:CORNERS span no plate (corners that coincide or lie "
                "on one line)")
    return None


def _plate_arrays(fp: Mapping[str, Any]) -> tuple[NDArray[np.int64], NDArray[np.float64],
                                                   NDArray[np.float64], NDArray[np.float64]]:
    """FORCE_PLATFORM's TYPE (n,), CORNERS (3, 4, n), ORIGIN (3, n) and CHANNEL (k, n),
    with the plate axis added back where a file of one plate stores the arrays without
    it."""
    types = np.asarray(fp.get("TYPE", []), dtype=float).ravel().astype(int)
    corners = np.asarray(fp.get("CORNERS", []), dtype=float)
    origin = np.asarray(fp.get("ORIGIN", []), dtype=float)
    channel = np.asarray(fp.get("CHANNEL", []), dtype=float)
    if corners.ndim == 2:
        corners = corners[:, :, None]
    if origin.ndim == 1:
        origin = origin[:, None]
    if channel.ndim == 1:
        channel = channel[:, None]
    return types, corners, origin, channel


def unread_plates(params: Mapping[str, Mapping[str, Any]]) -> tuple[tuple[int, str], ...]:
    """The plates FORCE_PLATFORM:USED declares that :func:`force_plates_from_parameters`
    cannot read: ``(number, why)`` each (a TYPE other than 1-4, arrays too short, an
    ORIGIN missing, corners that span no plate)."""
    fp = params.get("FORCE_PLATFORM", {})
    used = int(_first(fp.get("USED"), 0.0))
    if used <= 0:
        return ()
    types, corners, origin, channel = _plate_arrays(fp)
    out = []
    for j in range(used):
        why = _plate_problem(j, types, corners, origin, channel)
        if why is not None:
            out.append((j + 1, why))
    return tuple(out)


def analog_block(
    values: NDArray[np.float64],
    params: Mapping[str, Mapping[str, Any]],
    point_rate: float,
    n_frames: int,
    default_rate: float = 0.0,
) -> AnalogBlock:
    """The :class:`AnalogBlock` of scaled samples and the trial's parameters.

    One rule for both C3D paths: only the samples of the ``n_frames`` frames kept are
    kept (a truncated file keeps its complete frames), labels are ``ANALOG:LABELS``
    (then ``LABELS2``...) padded with ``Channel<i>``, units ``ANALOG:UNITS`` padded with
    ``""``, the rate ``ANALOG:RATE`` (``default_rate`` when absent), the plates
    :func:`force_plates_from_parameters`. ``values`` is marked read-only, not copied.
    """
    analog = params.get("ANALOG", {})
    rate = _first(analog.get("RATE"), 0.0) or float(default_rate)
    if point_rate > 0 and rate > 0:
        spf = int(round(rate / point_rate))
        values = values[: n_frames * spf] if spf > 0 else values
    values.flags.writeable = False
    n_ch = values.shape[1]
    labels = [str(v).strip() for v in channel_parameter(analog, "LABELS")]
    labels = (labels + [f"Channel{i + 1}" for i in range(len(labels), n_ch)])[:n_ch]
    units = [str(v).strip() for v in channel_parameter(analog, "UNITS")]
    units = (units + [""] * n_ch)[:n_ch]
    return AnalogBlock(
        values=values,
        rate=float(rate),
        labels=tuple(labels),
        units=tuple(units),
        force_plates=force_plates_from_parameters(params),
        limits=converter_limits(params, values),
    )


def declared_channels(params: Mapping[str, Mapping[str, Any]]) -> int:
    """``ANALOG:USED``: how many analog channels the file declares (0 without the group)."""
    return int(_first(params.get("ANALOG", {}).get("USED"), 0.0))


def channel_scales(params: Mapping[str, Mapping[str, Any]], n_channels: int,
                   ) -> NDArray[np.float64]:
    """``ANALOG:SCALE[i] * ANALOG:GEN_SCALE`` per channel, shape (n_channels,): what a
    channel's words are multiplied by (0: the channel reads 0 whatever was recorded)."""
    analog = params.get("ANALOG", {})
    return _padded(channel_parameter(analog, "SCALE"), n_channels, 1.0) * _first(
        analog.get("GEN_SCALE"), 1.0)


def converter_limits(
    params: Mapping[str, Mapping[str, Any]], values: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The scaled values at each channel's analog-to-digital converter rails.

    The rail is a count, offset removed: ``-2**(BITS-1)`` and ``2**(BITS-1) - 1`` when
    ``ANALOG:BITS`` is stored, else the 16-bit word's limits (signed: -32768 and 32767;
    ``UNSIGNED``: 0 and 65535 before the offset is removed). Scaled as the samples are
    (``count * SCALE * GEN_SCALE``) and sorted, so column 0 is the lower rail whatever the
    scale's sign. A float-stored channel whose samples go past its rails does not store
    converter counts: it has no rail (NaN), as has a channel with a zero scale.

    Parameters
    ----------
    params : mapping
        ``{group: {name: value}}``.
    values : ndarray, shape (n_samples, n_channels)
        The scaled samples (to find float channels that are not counts).

    Returns
    -------
    ndarray, shape (n_channels, 2)
        Lower and upper rail per channel, in the channel's units (NaN: no rail).
    """
    analog = params.get("ANALOG", {})
    n = values.shape[1]
    off = np.abs(_padded(channel_parameter(analog, "OFFSET"), n, 0.0))
    sc = _padded(channel_parameter(analog, "SCALE"), n, 1.0) * _first(
        analog.get("GEN_SCALE"), 1.0)
    bits = int(_first(analog.get("BITS"), 0.0))
    fmt = [str(v).strip().upper() for v in channel_parameter(analog, "FORMAT")]
    if 1 < bits <= 32:
        lo = np.full(n, -(2.0 ** (bits - 1)))
        hi = np.full(n, 2.0 ** (bits - 1) - 1)
    elif fmt[:1] == ["UNSIGNED"]:
        lo, hi = -off, 65535.0 - off
    else:
        lo, hi = np.full(n, -32768.0), np.full(n, 32767.0)
    with np.errstate(invalid="ignore"):
        rails = np.sort(np.stack([lo * sc, hi * sc], axis=1), axis=1)
    rails[sc == 0] = np.nan
    if _first(params.get("POINT", {}).get("SCALE"), 1.0) < 0 and values.shape[0]:
        half = 0.5 * np.abs(sc)
        with np.errstate(invalid="ignore"):
            beyond = (np.nanmin(values, axis=0, initial=np.inf) < rails[:, 0] - half) | (
                np.nanmax(values, axis=0, initial=-np.inf) > rails[:, 1] + half)
        rails[beyond] = np.nan
    return rails


#: Samples per block of :class:`ChannelExtremes` (the blocks' extremes cost about what
#: the channels' do, and say where a channel's extreme can be).
EXTREME_BLOCK = 128


class ChannelExtremes(NamedTuple):
    """Each channel's largest and smallest sample and where to look for them.

    Attributes
    ----------
    hi, lo : ndarray, shape (n_channels,)
        The largest and smallest sample, NaN left out (``-inf`` and ``inf`` for a channel
        of NaN only).
    nan : ndarray of bool, shape (n_channels,)
        The channel holds a NaN.
    bmax, bmin : ndarray, shape (n_samples // EXTREME_BLOCK, n_channels)
        The extremes of each whole block of :data:`EXTREME_BLOCK` samples from the first
        (NaN in a block holding a NaN): the samples at a channel's extreme are looked for
        in the blocks that reach it only (:meth:`at`).
    """

    hi: NDArray[np.float64]
    lo: NDArray[np.float64]
    nan: NDArray[np.bool_]
    bmax: NDArray[np.float64]
    bmin: NDArray[np.float64]

    @classmethod
    def of(cls, x: NDArray[np.float64]) -> ChannelExtremes:
        """The extremes of samples ``x`` (n_samples, n_channels)."""
        nb = x.shape[0] // EXTREME_BLOCK
        blocks = x[: nb * EXTREME_BLOCK].reshape(nb, EXTREME_BLOCK, x.shape[1])  # a view
        return cls.from_blocks(x, blocks.max(axis=1), blocks.min(axis=1))

    @classmethod
    def from_blocks(cls, x: NDArray[np.float64], bmax: NDArray[np.float64],
                    bmin: NDArray[np.float64]) -> ChannelExtremes:
        """The extremes of samples ``x`` from its whole blocks' extremes, already taken
        (``bmax``, ``bmin``); the samples after the last whole block are read here."""
        tail = x[bmax.shape[0] * EXTREME_BLOCK :]
        # the NaN-propagating reductions (fast); the NaN-skipping ones for the columns
        # that hold a NaN only
        hi = np.maximum(bmax.max(axis=0, initial=-np.inf), tail.max(axis=0, initial=-np.inf))
        lo = np.minimum(bmin.min(axis=0, initial=np.inf), tail.min(axis=0, initial=np.inf))
        nan = np.isnan(hi) | np.isnan(lo)
        for j in np.flatnonzero(nan):
            hi[j] = np.nanmax(x[:, j], initial=-np.inf)
            lo[j] = np.nanmin(x[:, j], initial=np.inf)
        return cls(hi, lo, nan, bmax, bmin)

    def columns(self, idx: NDArray[np.int64]) -> ChannelExtremes:
        """The extremes of columns ``idx`` only (in that order)."""
        return ChannelExtremes(self.hi[idx], self.lo[idx], self.nan[idx], self.bmax[:, idx],
                               self.bmin[:, idx])

    def at(self, x: NDArray[np.float64], j: int, high: bool) -> NDArray[np.int64]:
        """Indices of the samples of column ``j`` of ``x`` (the samples these are the
        extremes of) at its maximum (``high``) or minimum, in order."""
        ext = self.hi[j] if high else self.lo[j]
        col = x[:, j]
        if self.nan[j]:
            return np.flatnonzero(col == ext)
        nb, size = self.bmax.shape[0], EXTREME_BLOCK
        reach = np.flatnonzero((self.bmax if high else self.bmin)[:, j] == ext)
        inner = col[: nb * size].reshape(nb, size)[reach] == ext
        idx = (reach[:, None] * size + np.arange(size)[None, :])[inner]
        return np.concatenate([idx, nb * size + np.flatnonzero(col[nb * size :] == ext)])


def _mask_runs(mask: NDArray[np.bool_]) -> NDArray[np.int64]:
    """``(channel, first, last)`` of each run of True samples in a (n, k) mask, shape
    (m, 3), channel by channel."""
    if not mask.any():
        return np.zeros((0, 3), dtype=np.int64)
    pad = np.zeros((1, mask.shape[1]), dtype=np.int8)
    d = np.diff(np.concatenate([pad, mask.astype(np.int8), pad]), axis=0).T
    ch, first = np.nonzero(d == 1)
    _, end = np.nonzero(d == -1)
    return np.stack([ch, first, end - 1], axis=1).astype(np.int64)


def _runs_mask(runs: NDArray[np.int64], shape: tuple[int, ...]) -> NDArray[np.bool_]:
    """The (n, k) mask of ``(channel, first, last)`` runs (which may overlap)."""
    out = np.zeros(shape, dtype=bool)
    if runs.shape[0] <= 64:
        for j, a, b in runs.tolist():
            out[a : b + 1, j] = True
        return out
    # many runs: +1 where each starts, -1 past its end, and a running sum
    d = np.zeros((shape[0] + 1, shape[1]), dtype=np.int32)
    np.add.at(d, (runs[:, 1], runs[:, 0]), 1)
    np.add.at(d, (runs[:, 2] + 1, runs[:, 0]), -1)
    out[:] = np.cumsum(d[:-1], axis=0) > 0
    return out


def _clipped_mask(x: NDArray[np.float64], limits: NDArray[Any] | None, min_run: int,
                  extremes: ChannelExtremes | None = None,
                  ) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """:func:`clipped_samples` of the channels that can hold a clipped sample: their
    columns ``cols`` and the (n, len(cols)) mask (every other channel holds none);
    ``extremes``: the columns' :class:`ChannelExtremes`, when already known."""
    none = (np.zeros(0, dtype=np.int64), np.zeros((x.shape[0], 0), dtype=bool))
    if limits is None or x.shape[0] < min_run:
        return none
    lim = np.asarray(limits, dtype=np.float64)
    tol = 1e-6 * np.abs(lim[:, 1] - lim[:, 0])  # < half a count up to 19-bit converters
    known = np.isfinite(lim).all(axis=1)
    if not known.any():
        return none
    ex = ChannelExtremes.of(x) if extremes is None else extremes
    hi, lo, nan = ex.hi, ex.lo, ex.nan
    with np.errstate(invalid="ignore"):
        # a channel whose samples all stay inside its rails holds no clipped sample: one
        # minimum and one maximum per channel settle most trials without the runs (a
        # channel holding a NaN is looked at sample by sample)
        inside = ~known | ((lo > lim[:, 0] + tol) & (hi < lim[:, 1] - tol) & ~nan)
    cols = np.flatnonzero(~inside)
    if not cols.size:
        return none
    xs, ls, ts = x[:, cols], lim[cols], tol[cols]
    with np.errstate(invalid="ignore"):
        rails = (xs <= (ls[:, 0] + ts), xs >= (ls[:, 1] - ts))
    out = np.zeros(xs.shape, dtype=bool)
    for at in rails:  # a run stays at one rail
        if not at.any():
            continue
        # a sample is clipped when some window of min_run samples holding it is all at it
        c = np.concatenate([np.zeros((1, xs.shape[1]), dtype=np.int64),
                            np.cumsum(at, axis=0, dtype=np.int64)])
        full = (c[min_run:] - c[:-min_run]) == min_run  # windows starting at 0..n-min_run
        for k in range(min_run):
            out[k : k + full.shape[0]] |= full
    return cols, out


def clipped_samples(values: NDArray[Any], limits: NDArray[Any] | None,
                    min_run: int = 3) -> NDArray[np.bool_]:
    """Samples of a clipped converter: runs of ``min_run`` or more consecutive samples at
    one of the channel's rails (:func:`converter_limits`; within 1e-6 of the rail span,
    less than half a count).

    This is the one saturation rule: the kinetics leave frames holding such samples empty
    and the force-plate filter keeps them as recorded. A plateau anywhere else (a
    quantisation step at the trial's own maximum, an unloaded plate) is not clipping.

    Parameters
    ----------
    values : ndarray, shape (n_samples, n_channels)
        Scaled samples.
    limits : ndarray, shape (n_channels, 2), or None
        Lower and upper rail per channel in the same units (NaN or None: no rail).
    min_run : int

    Returns
    -------
    ndarray of bool, shape (n_samples, n_channels)
    """
    x = np.asarray(values, dtype=np.float64)
    out = np.zeros(x.shape, dtype=bool)
    cols, mask = _clipped_mask(x, limits, min_run)
    if cols.size:
        out[:, cols] = mask
    return out


#: A plateau shorter than this many samples is not saturation (:func:`plateau_samples`):
#: quantised peaks of integer files hold 4-6 samples at 800 Hz (c3d.org's gait-pig), no
#: float file of ../shared/data holds more than 1 at a channel's extreme.
PLATEAU_MIN_SAMPLES = 10
#: ... nor shorter than this many seconds.
PLATEAU_MIN_S = 0.005


def _plateau_runs(x: NDArray[np.float64], rate: float,
                  extremes: ChannelExtremes | None = None) -> NDArray[np.int64]:
    """:func:`plateau_samples` as ``(channel, first, last)`` runs; ``extremes``: the
    columns' :class:`ChannelExtremes`, when already known."""
    found: list[tuple[int, int, int]] = []
    min_run = max(PLATEAU_MIN_SAMPLES, int(np.ceil(PLATEAU_MIN_S * max(rate, 0.0))))
    if x.shape[0] < min_run:
        return np.zeros((0, 3), dtype=np.int64)
    ex = ChannelExtremes.of(x) if extremes is None else extremes
    hi, lo = ex.hi, ex.lo
    for j in range(x.shape[1]):
        span = hi[j] - lo[j]
        if not np.isfinite(span) or span <= 0:
            continue
        median: float | None = None
        for ext, high in ((hi[j], True), (lo[j], False)):
            idx = ex.at(x, j, high)
            if idx.size < min_run:
                continue
            # runs of consecutive samples at the extreme, the long ones only
            breaks = np.flatnonzero(np.diff(idx) != 1)
            first = np.r_[0, breaks + 1]
            last = np.r_[breaks, idx.size - 1]
            long = last - first + 1 >= min_run
            if not long.any():
                continue
            if median is None:  # only for a channel that holds a long run
                median = float(np.nanmedian(x[:, j]))
            if abs(ext - median) <= 0.1 * span:
                continue
            found += [(j, int(a), int(b)) for a, b in
                      zip(idx[first[long]], idx[last[long]], strict=True)]
    return np.array(found, dtype=np.int64).reshape(-1, 3)


def plateau_samples(values: NDArray[Any], rate: float) -> NDArray[np.bool_]:
    """Samples of a clipped amplifier whose rail the file does not state: runs of
    identical samples at the channel's own maximum or minimum, at least
    :data:`PLATEAU_MIN_SAMPLES` samples and :data:`PLATEAU_MIN_S` long, where that extreme
    lies more than a tenth of the channel's span from its median (a loaded plate, not the
    flat level of an unloaded one).

    Float files (every Nexus 2 file) store calibrated values, not converter counts, so
    :func:`clipped_samples` finds no rail there; an amplifier that saturates still holds
    one value, bit for bit, for as long as it is clipped.

    Parameters
    ----------
    values : ndarray, shape (n_samples, n_channels)
    rate : float
        Samples per second.

    Returns
    -------
    ndarray of bool, shape (n_samples, n_channels)
    """
    x = np.asarray(values, dtype=np.float64)
    return _runs_mask(_plateau_runs(x, rate), x.shape)


def saturated_runs(values: NDArray[Any], limits: NDArray[Any] | None,
                   rate: float, extremes: ChannelExtremes | None = None,
                   ) -> NDArray[np.int64]:
    """:func:`saturated_samples` as runs: ``(channel, first, last)`` (0-based samples,
    ``last`` included) of each run of clipped samples, shape (m, 3); a run at a rail and
    a plateau may overlap. Each channel's maximum and minimum are taken once for both
    rules (``extremes``: :meth:`ChannelExtremes.of` ``values``, when already taken), and
    no (n_samples, n_channels) mask is built unless a channel reaches a rail.
    """
    x = np.asarray(values, dtype=np.float64)
    if not x.size:
        return np.zeros((0, 3), dtype=np.int64)
    ext = ChannelExtremes.of(x) if extremes is None else extremes
    cols, mask = _clipped_mask(x, limits, 3, ext)
    clipped = _mask_runs(mask)
    clipped[:, 0] = cols[clipped[:, 0]]
    return np.concatenate([clipped, _plateau_runs(x, rate, ext)])


def saturated_samples(values: NDArray[Any], limits: NDArray[Any] | None,
                      rate: float) -> NDArray[np.bool_]:
    """The one saturation rule: a run at a stated converter rail
    (:func:`clipped_samples`) or a long run of one value at the channel's extreme
    (:func:`plateau_samples`)."""
    x = np.asarray(values, dtype=np.float64)
    return _runs_mask(saturated_runs(x, limits, rate), x.shape)


def analogs_from_ezc3d(ez: Any, params: Mapping[str, Mapping[str, Any]], n_frames: int,
                       point_rate: float) -> AnalogBlock | None:
    """The analog channels and plates of an ``ezc3d.c3d`` object (None without analogs).

    ezc3d scales the samples itself (:func:`scale_analogs`'s formula). The samples are
    transposed once to time-first ``(n_samples, n_channels)``; the rest is
    :func:`analog_block`, which the fast reader shares.
    """
    data = np.asarray(ez["data"].get("analogs", np.zeros((1, 0, 0))), dtype=np.float64)
    if data.ndim != 3 or data.shape[1] == 0 or data.shape[2] == 0:
        return None
    values = np.ascontiguousarray(data[0].T)
    return analog_block(values, params, point_rate, n_frames,
                        default_rate=float(ez["header"]["analogs"]["frame_rate"]))
