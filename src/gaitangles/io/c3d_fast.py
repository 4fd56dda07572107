"""A vectorised, memory-mapped C3D point and analog reader (``read_trial(path, engine="fast")``).

ezc3d (the reference reader and the writer, :mod:`gaitangles.io.c3d`) decodes every
point, analog sample and parameter into C++ then Python objects; for a batch job that
only needs some markers this costs 30-100 times the time of reading the bytes
(``docs/performance.md``). This reader instead

* parses the header and the parameter section in Python (a few kB),
* maps the data section with :func:`numpy.memmap` and decodes only the points asked for,
  all frames at once: float32 or int16 storage (``POINT:SCALE`` sign), Intel, DEC
  (VAX F-float) and SGI/MIPS (big-endian) processor types (parameter-section byte 4:
  84, 85, 86),
* applies the same rules as the ezc3d path: ``POINT:LABELS2...`` merged, the subject
  prefix stripped, residual < 0 and exact 0,0,0 are gaps (NaN), markers scaled from
  ``POINT:UNITS`` to mm, model outputs (``POINT:ANGLES``, ``FORCES``...) kept apart and
  unscaled, ``EVENT`` and ``PROCESSING`` read, and the capture frame numbering taken from
  ``TRIAL:ACTUAL_START_FIELD`` / ``ACTUAL_END_FIELD``, which also carry the frame count of
  captures longer than 65535 frames (the 16-bit header cannot; ezc3d 1.7 stops at 65535),
* with ``analogs=True``, decodes the analog words out of the same map and scales them as
  the C3D standard says (:mod:`gaitangles.io.analog`: ANALOG:SCALE, OFFSET, GEN_SCALE,
  FORMAT, rate and samples per frame), and reads the FORCE_PLATFORM group, filling the
  same ``Trial`` fields as the ezc3d path, value for value.

It is checked value for value against ezc3d on every C3D of ``../shared/data`` and on
synthetic files of every storage format and processor type (``tests/test_c3d_fast.py``).
"""

from __future__ import annotations

import math
import mmap
import os
import struct
from collections.abc import Collection, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..trial import Trial
from ._common import duplicates, split_subjects
from .analog import AnalogBlock, analog_block, channel_parameter, scale_analogs
from .c3d import (
    _point_labels,
    _texts,
    assemble_trial,
)
from .c3d_format import (
    PROCESSOR_DEC,
    PROCESSOR_INTEL,
    PROCESSOR_SGI,
    C3DLayout,
    Entry,
    check_c3d_layout,
    dec_float,
    dec_to_ieee,
    frames_to_read,
)

__all__ = ["read_c3d_fast", "parameter_groups", "PROCESSOR_INTEL", "PROCESSOR_DEC",
           "PROCESSOR_SGI"]


def _param_value(
    kind: int, dims: tuple[int, ...], data: bytes, processor: int
) -> Any:
    """Decode a parameter's data the way ezc3d's Python binding presents it.

    Characters: a list of strings (one per column of a 2-D array, trailing blanks
    removed). Numbers: an ndarray of shape ``dims`` (Fortran order), ``(1,)`` for a scalar;
    int8 / int16 as int, float32 as float64.
    """
    if kind == -1:
        return list(_text_tuple(dims, data))  # each caller its own list
    n = math.prod(dims)
    big = processor == PROCESSOR_SGI
    if kind == 1:
        arr: NDArray[Any] = np.frombuffer(data, dtype=np.int8, count=n).astype(np.int64)
    elif kind == 2:
        arr = np.frombuffer(data, dtype=">i2" if big else "<i2", count=n).astype(np.int64)
    elif kind == 4:
        if processor == PROCESSOR_DEC:
            arr = dec_to_ieee(np.frombuffer(data, dtype="<u2", count=2 * n)).astype(np.float64)
        else:
            arr = np.frombuffer(data, dtype=">f4" if big else "<f4", count=n).astype(np.float64)
    else:
        raise ValueError(f"unknown parameter type {kind}")
    if len(dims) > 1:
        return arr.reshape(dims, order="F")
    return arr


#: Decoded text parameters by (dims, bytes), shared by the reads of one process.
_TEXTS: dict[tuple[tuple[int, ...], bytes], tuple[str, ...]] = {}


def _text_tuple(dims: tuple[int, ...], data: bytes) -> tuple[str, ...]:
    """:func:`_text_value`, converted once per process: the same labels, units and
    descriptions come back file after file (a lab's marker set)."""
    cached = _TEXTS.get((dims, data))
    if cached is None:
        if len(_TEXTS) > 1024:
            _TEXTS.clear()
        cached = _TEXTS[dims, data] = _text_value(dims, data)
    return cached


def _text_value(dims: tuple[int, ...], data: bytes) -> tuple[str, ...]:
    """A text parameter as ezc3d presents it: one string per column of a 2-D array,
    NUL bytes dropped wherever they are, trailing blanks removed."""
    text = data.decode("utf-8", "surrogateescape")  # as ezc3d (bytes >= 128 kept)
    if len(dims) == 0:
        return (text.replace("\x00", "").rstrip(" "),)
    width = dims[0]
    if len(dims) == 1 and width == 0:
        return ()  # as ezc3d: a one-dimensional text of width 0 holds no entry
    count = math.prod(dims[1:])
    if "\x00" in text:
        return tuple(text[i * width : (i + 1) * width].replace("\x00", "").rstrip(" ")
                     for i in range(count))
    if width == 0:
        return ("",) * count
    return tuple([text[i : i + width].rstrip(" ") for i in range(0, count * width, width)])


class _LazyGroup(Mapping[str, Any]):
    """One parameter group; each value is decoded on first access (batch jobs read a
    handful of the hundreds of parameters a Nexus file holds), straight from the
    parameter section's bytes (no record objects, no copies until then). The names are
    decoded when the group is first used."""

    __slots__ = ("_entries", "_by_name", "_done", "_processor", "_section")

    def __init__(self, processor: int, section: bytes = b"") -> None:
        self._entries: list[Entry] = []
        self._by_name: dict[str, Entry] | None = None
        self._done: dict[str, Any] = {}
        self._processor = processor
        self._section = section

    @property
    def _raw(self) -> dict[str, Entry]:
        raw = self._by_name
        if raw is None:
            stored = _NAMES
            raw = self._by_name = {stored.get(e[1]) or _name(e[1]): e for e in self._entries}
        return raw

    def __getitem__(self, name: str) -> Any:
        try:
            return self._done[name]
        except KeyError:
            e = self._raw[name]
            value = self._done[name] = _param_value(e[7], e[8], self._section[e[3] : e[4]],
                                                    self._processor)
            return value

    def get(self, name: str, default: Any = None) -> Any:
        """``group[name]``, or ``default`` when the group has no such parameter (without
        the KeyError :meth:`Mapping.get` goes through: readers ask for many absent ones)."""
        done = self._done.get(name)
        if done is not None:
            return done
        return self[name] if name in self._raw else default

    def text(self, name: str) -> tuple[str, ...] | None:
        """A text parameter's entries (the per-process tuple: no copy), or None when the
        group has no such parameter or it is not text."""
        e = self._raw.get(name)
        if e is None or e[7] != -1:
            return None
        return _text_tuple(e[8], self._section[e[3] : e[4]])

    def scalar(self, name: str) -> float | None:
        """The first value of a numeric parameter as a float, decoded alone (what
        ``float(np.ravel(group[name])[0])`` gives); None when it has none or is text."""
        return _first_value(self._raw[name], self._section, self._processor)

    def scalars(self) -> dict[str, float | None]:
        """:meth:`scalar` of every parameter, in order."""
        sec, proc = self._section, self._processor
        if proc != PROCESSOR_INTEL:
            return {name: _first_value(e, sec, proc) for name, e in self._raw.items()}
        # Intel reals (a Nexus PROCESSING group: about a hundred), decoded in the loop
        f32 = _F32_LE.unpack_from
        return {name: f32(sec, e[3])[0] if e[7] == 4 and e[4] != e[3]
                else _first_value(e, sec, proc) for name, e in self._raw.items()}

    def __iter__(self) -> Iterator[str]:
        return iter(self._raw)

    def __len__(self) -> int:
        return len(self._raw)

    def __contains__(self, name: object) -> bool:
        return name in self._raw

    def __repr__(self) -> str:
        return f"<C3D parameter group: {', '.join(self._raw)}>"


def _first_value(e: Entry, sec: bytes, proc: int) -> float | None:
    """The first number of a numeric parameter's entry (None: text or no value)."""
    kind, start = e[7], e[3]
    if kind == -1 or e[4] == start:
        return None
    if kind == 4:
        if proc == PROCESSOR_DEC:
            return dec_float(sec[start : start + 4])
        return float(_F32_BE.unpack_from(sec, start)[0] if proc == PROCESSOR_SGI
                     else _F32_LE.unpack_from(sec, start)[0])
    if kind == 2:
        return float(_I16_BE.unpack_from(sec, start)[0] if proc == PROCESSOR_SGI
                     else _I16_LE.unpack_from(sec, start)[0])
    v = sec[start]
    return float(v - 256 if v > 127 else v)


_F32_LE, _F32_BE = struct.Struct("<f"), struct.Struct(">f")
_I16_LE, _I16_BE = struct.Struct("<h"), struct.Struct(">h")


def parameter_groups(layout: C3DLayout) -> dict[str, Mapping[str, Any]]:
    """The parameters of a checked layout as ``{group: {name: value}}``, values decoded
    on first access (see :func:`_param_value`), groups in group-id order.

    Names are as stored; a name repeated in a group keeps its last value, as in ezc3d.
    """
    entries = layout.entries
    index = layout.index
    heads = getattr(index, "heads", None)
    by_gid = getattr(index, "by_gid", None)
    names: dict[int, str] = {}
    for e in (entries if heads is None else [entries[k] for k in heads]):
        if e[0] < 0:
            names.setdefault(-e[0], _name(e[1]))
    out: dict[str, _LazyGroup] = {}
    for _, gname in sorted(names.items()):
        out.setdefault(gname, _LazyGroup(layout.processor, layout.section))
    if by_gid is not None and len(out) == len(names):  # the layout's index grouped them
        for gid, gname in names.items():
            out[gname]._entries = [entries[k] for k in by_gid.get(gid, ())]
        return dict(out)
    by_id = {gid: out[gname]._entries for gid, gname in names.items()}
    for e in entries:
        group = by_id.get(e[0])
        if group is not None:
            group.append(e)
    return dict(out)


def _name(raw: bytes) -> str:
    """A parameter's name as stored, decoded as ezc3d does (once per process and name)."""
    name = _NAMES.get(raw)
    if name is None:
        if len(_NAMES) > 100_000:
            _NAMES.clear()
        name = _NAMES[raw] = raw.decode("utf-8", "surrogateescape")
    return name


_NAMES: dict[bytes, str] = {}


def read_c3d_fast(
    path: str | os.PathLike[str],
    *,
    labels: Collection[str] | None = None,
    allow_truncated: bool = False,
    subject_prefix: str | None = None,
    analogs: bool = False,
) -> Trial:
    """Read a C3D file into a :class:`~gaitangles.Trial`, decoding only some points.

    Parameters
    ----------
    path : path-like
        The ``.c3d`` file.
    labels : collection of str, optional
        Point labels (subject prefix removed) to decode; others are skipped (they are not
        in the trial). ``None`` decodes every point.
    allow_truncated : bool
        Read a file shorter than its header declares, keeping the complete frames.
    subject_prefix : str, optional
        The subject to read in a trial of several; default: the first (with a warning).
    analogs : bool
        Also decode the analog channels and the FORCE_PLATFORM group (``Trial.analogs``,
        ``analog_rate``, ``analog_labels``, ``analog_units``, ``force_plates``), scaled as
        :mod:`gaitangles.io.analog` says; the ezc3d path fills them the same, value for
        value.

    Returns
    -------
    Trial
        As :func:`gaitangles.io.c3d.read_c3d` would return it (restricted to ``labels``):
        markers (n_frames, 3) in mm, model outputs unscaled, NaN gaps, events, PROCESSING.

    Raises
    ------
    InvalidFileError, TruncatedFileError
        Not a C3D, a damaged parameter section, or cut short.
    """
    path = path if isinstance(path, Path) else Path(path)
    layout = check_c3d_layout(path, big_endian=True)
    layout.warn()
    params = parameter_groups(layout)
    n_frames = frames_to_read(path, layout, allow_truncated)
    point = params.get("POINT", {})
    plan = _label_plan(tuple(_point_labels(point, layout.n_points)), subject_prefix,
                       None if labels is None else frozenset(labels), path)
    index, prefix, subjects, duplicate_labels = plan
    channels = _analog_channels(params, layout) if analogs else None
    points, raw_analogs = _decode_data(path, layout, n_frames, list(index.values()), channels)
    analog = None
    if raw_analogs is not None:
        analog = _scaled_analogs(raw_analogs, params, layout, n_frames)
    return assemble_trial(path, dict(zip(index, points, strict=True)), params,
                          rate=float(layout.rate), first_frame=layout.capture_first,
                          n_frames=n_frames, units=_point_units(point), prefix=prefix,
                          storage="float" if layout.is_float else "integer", analog=analog,
                          subjects=subjects, duplicate_labels=duplicate_labels,
                          chosen=subject_prefix is not None)


_Plan = tuple[dict[str, int], "str | None", tuple[str, ...], tuple[str, ...]]


def _label_plan(
    stored: tuple[str, ...], subject_prefix: str | None, wanted: frozenset[str] | None,
    path: Path,
) -> _Plan:
    """From the stored point labels: the columns to decode (label -> column,
    :func:`_columns`), the subject prefix stripped, every subject, the repeated labels.

    A pure function of its arguments but ``path`` (named in an error only), and the
    files of an archive carry the same labels: the answer is kept per process (the
    caller does not change it).
    """
    key = (stored, subject_prefix, wanted)
    plan = _PLANS.get(key)
    if plan is None:
        all_labels, prefix, subjects = split_subjects(stored, subject_prefix, path)
        plan = (_columns(all_labels, wanted), prefix, subjects, duplicates(all_labels))
        if len(_PLANS) > 256:
            _PLANS.clear()
        _PLANS[key] = plan
    return plan


_PLANS: dict[tuple[tuple[str, ...], str | None, frozenset[str] | None], _Plan] = {}


def _point_units(point: Mapping[str, Any]) -> str:
    """``POINT:UNITS`` (``"mm"`` when absent or blank)."""
    return (_texts(point, "UNITS") or ("mm",))[0].strip() or "mm"


def _columns(all_labels: list[str], wanted: Collection[str] | None) -> dict[str, int]:
    """Label -> point column to decode: the first column of each label in ``wanted``
    (every label when ``wanted`` is None), in file order."""
    keep = None if wanted is None else set(wanted)
    index: dict[str, int] = {}
    for i, lab in enumerate(all_labels):
        if lab not in index and (keep is None or lab in keep):
            index[lab] = i
    return index


def _analog_channels(params: Mapping[str, Mapping[str, Any]], layout: C3DLayout) -> int:
    """Analog channels per sample: ``ANALOG:USED`` (0 when the frames hold no analogs).

    The layout checks have made ``USED`` x samples per frame equal the header's analog
    words per frame.
    """
    if layout.n_analog_per_frame == 0:
        return 0
    used = params.get("ANALOG", {}).get("USED")
    n = int(np.ravel(used)[0]) if used is not None and np.size(used) else 0
    return n if n > 0 and layout.n_analog_per_frame % n == 0 else 0


def _decode_data(
    path: Path, layout: C3DLayout, n_frames: int, columns: list[int], channels: int | None,
    start: int = 0,
) -> tuple[list[NDArray[np.float64]], NDArray[Any] | None]:
    """Map the data section once and decode the point ``columns`` and, when ``channels``,
    the analog words, of ``n_frames`` frames from frame index ``start`` (a frame range:
    :mod:`gaitangles.io.c3d_range`).

    (Reading a short trial's data section into a reused buffer instead of mapping it was
    measured no faster: ``benchmarks/bench_trial_cost.py``.)

    Returns
    -------
    points : list of ndarray, each (n_frames, 3) float64
        See :func:`_read_points`.
    analogs : ndarray, shape (n_frames * samples_per_frame, channels), or None
        The analog words as stored (float32, int16 or uint16), owning their memory.
    """
    want_analogs = bool(channels) and layout.n_analog_per_frame > 0
    if n_frames <= 0 or not (want_analogs or (columns and layout.n_points > 0)):
        return [], None
    frame_bytes = layout.frame_bytes
    points: list[NDArray[np.float64]] = []
    raw = None
    with open(path, "rb") as fh:
        mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    try:
        frames = np.frombuffer(mm, dtype=np.uint8, count=n_frames * frame_bytes,
                               offset=layout.data_offset + start * frame_bytes
                               ).reshape(n_frames, frame_bytes)
        if columns and layout.n_points > 0:
            points = _read_points(frames, layout, columns)
        if want_analogs:
            raw = _analog_words(frames, layout, int(channels or 0))
        del frames  # release the buffer before the map closes
    finally:
        try:
            mm.close()
        except BufferError:  # an error's traceback still holds views: unmapped with them
            pass
    return points, raw


def _analog_words(frames: NDArray[np.uint8], layout: C3DLayout, channels: int) -> NDArray[Any]:
    """The analog words of every frame, (n_frames * samples_per_frame, channels), as stored
    (DEC floats converted to IEEE float32; integers signed, unsigned with
    ``ANALOG:FORMAT`` ``UNSIGNED``: see :func:`_analog_dtype`)."""
    word = 4 if layout.is_float else 2
    start = 4 * layout.n_points * word
    block = np.array(frames[:, start : start + layout.n_analog_per_frame * word])  # a copy
    n = block.shape[0] * (layout.n_analog_per_frame // channels)
    big = layout.processor == PROCESSOR_SGI
    if layout.is_float and layout.processor == PROCESSOR_DEC:
        return dec_to_ieee(block.view("<u2").reshape(n, 2 * channels))
    if layout.is_float:
        words = block.view(">f4" if big else "<f4")
    else:
        unsigned = _analog_format(layout) == "UNSIGNED"
        words = block.view((">" if big else "<") + ("u2" if unsigned else "i2"))
    return words.reshape(n, channels)


def _analog_format(layout: C3DLayout) -> str:
    """``ANALOG:FORMAT`` upper case (``"SIGNED"`` when absent)."""
    rec = layout.lookup.get("ANALOG", {}).get("FORMAT")
    values = rec.strings() if rec is not None else []
    return values[0].decode("latin-1").strip().upper() if values else "SIGNED"


def _scaled_analogs(
    raw: NDArray[Any], params: Mapping[str, Mapping[str, Any]], layout: C3DLayout,
    n_frames: int,
) -> AnalogBlock:
    """Scale the analog words (:func:`gaitangles.io.analog.scale_analogs`) and gather the
    channel metadata and the plates (:func:`gaitangles.io.analog.analog_block`)."""
    analog = params.get("ANALOG", {})
    gen = analog.get("GEN_SCALE")
    gen_scale = float(np.ravel(gen)[0]) if gen is not None and np.size(gen) else 1.0
    values = scale_analogs(raw, channel_parameter(analog, "OFFSET"),
                           channel_parameter(analog, "SCALE"), gen_scale)
    spf = layout.n_analog_per_frame // raw.shape[1]
    return analog_block(values, params, float(layout.rate), n_frames,
                        default_rate=float(layout.rate) * spf)


def _read_points(
    frames: NDArray[np.uint8], layout: C3DLayout, columns: list[int]
) -> list[NDArray[np.float64]]:
    """Decode some points out of the memory-mapped data section.

    Each point of a frame is one 16-byte (float) or 8-byte (integer) unit; viewing the
    map as such units and gathering the wanted columns moves whole units (a fancy index
    over the float32 words is ~3x slower), column-major (each column's frames
    contiguous, as the results). A short trial (at most ``_SMALL`` samples) is gathered
    and decoded as one block; a long one in blocks of about ``_BLOCK`` samples (all the
    wanted columns of a run of frames), so that each block's words, masks and float64
    results stay in the CPU cache while they are decoded, and the data section is read
    once, front to back.

    Returns
    -------
    list of ndarray, each shape (n_frames, 3), float64
        One per column, in order (see :func:`_decode_block`): C-contiguous views of one
        ``(len(columns), n_frames, 3)`` buffer.
    """
    is_float, processor = layout.is_float, layout.processor
    n_frames, m = frames.shape[0], len(columns)
    unit = 16 if is_float else 8
    big = processor == PROCESSOR_SGI
    dec = is_float and processor == PROCESSOR_DEC
    word: np.dtype[Any]
    if dec:
        word = np.dtype("<u2")
    elif is_float:
        word = np.dtype(">f4" if big else "<f4")
    else:
        word = np.dtype(">i2" if big else "<i2")
    scale = None if is_float else np.float64(np.float32(abs(layout.scale)))
    units = frames[:, : layout.n_points * unit].view(np.complex128 if is_float else np.int64)
    take = np.asarray(columns, dtype=np.intp)
    out = np.empty((m, n_frames, 3))
    rows = out.reshape(m * n_frames, 3)
    step = n_frames if n_frames * m <= _SMALL else max(1, _BLOCK // max(m, 1))
    for lo in range(0, n_frames, step):
        hi = min(lo + step, n_frames)
        # (columns, frames) units, a copy (``ndarray.take`` would first copy the whole
        # strided map: ~30x slower)
        block = units[lo:hi].T[take]
        words = block.view(word).reshape(m, hi - lo, -1)
        _decode_block(dec_to_ieee(words) if dec else words, out[:, lo:hi], scale, rows,
                      lo, n_frames)
    del units
    return list(out)


#: Point samples (frames x columns) decoded as one block: a short trial is one block (the
#: per-call overhead dominates it).
_SMALL = 1 << 18

#: Samples per block of a long trial: the block's words, masks and float64 results stay
#: in the CPU cache (measured: ``benchmarks/bench_long.py``).
_BLOCK = 1 << 15


def _decode_block(
    vals: NDArray[Any], out: NDArray[np.float64], scale: np.float64 | None,
    rows: NDArray[np.float64], lo: int, n_frames: int,
) -> None:
    """A block's stored values (columns, frames, 4) to float64 points, written into ``out``
    (columns, frames, 3): frames ``lo:`` of the ``(columns, n_frames, 3)`` buffer whose
    ``(columns * n_frames, 3)`` view is ``rows``. Gaps are NaN.

    ``vals`` are IEEE float32 (DEC words already converted) or int16 words times
    ``scale``. A sample is a gap when its fourth word (residual) is negative or when x, y,
    z are exactly 0 (Vicon, Motion Lab Systems), as in the ezc3d path. Each coordinate is
    converted by one strided cast per axis straight into the destination (a cast of the
    (frames, 3) rows is a loop per row inside numpy: ~3x slower).
    """
    for k in range(3):
        np.copyto(out[:, :, k], vals[:, :, k])
    if scale is not None:
        out *= scale
    bad = vals[:, :, 3] < 0  # (columns, frames)
    zero = out[:, :, 0] == 0  # x, y and z exactly 0 (NaN is not 0)
    zero &= out[:, :, 1] == 0
    zero &= out[:, :, 2] == 0
    bad |= zero
    if bad.any():
        flat = np.flatnonzero(bad)  # column j, frame i of the block: j * c + i
        c = out.shape[1]
        if c != n_frames:  # its row in the whole buffer: j * n_frames + lo + i
            flat += flat // c * (n_frames - c) + lo
        rows[flat] = np.nan
