"""A vectorised, memory-mapped C3D point reader (``read_trial(path, engine="fast")``).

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
  captures longer than 65535 frames (the 16-bit header cannot; ezc3d 1.7 stops at 65535).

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

from ..errors import InvalidFileError, TruncatedFileError
from ..trial import Trial
from ._common import split_prefix
from .c3d import (
    _point_labels,
    _scalar,
    _strings,
    assemble_trial,
)

__all__ = ["read_c3d_fast", "read_parameters", "PROCESSOR_INTEL", "PROCESSOR_DEC", "PROCESSOR_SGI"]

PROCESSOR_INTEL = 84
PROCESSOR_DEC = 85
PROCESSOR_SGI = 86


def _dec_to_ieee(raw: NDArray[np.uint16]) -> NDArray[np.float32]:
    """DEC (VAX F-float) words to IEEE float32: swap the two 16-bit words, divide by 4.

    A DEC exponent of 0 means 0 (the sign bit set there is a VAX reserved operand, which
    no writer produces); it is decoded as 0.

    Parameters
    ----------
    raw : ndarray of uint16, shape (..., 2 * m)
        Little-endian 16-bit words, two per value, as stored.

    Returns
    -------
    ndarray of float32, shape (..., m)
    """
    pairs = raw.reshape(raw.shape[:-1] + (raw.shape[-1] // 2, 2))
    swapped = np.ascontiguousarray(pairs[..., ::-1])
    out = swapped.view("<f4")[..., 0] / np.float32(4.0)
    zero = (swapped.view("<u4")[..., 0] & 0x7F800000) == 0  # DEC exponent 0: zero
    if zero.any():
        out[zero] = 0.0
    return out


def _param_value(
    kind: int, dims: tuple[int, ...], data: bytes, processor: int
) -> Any:
    """Decode a parameter's data the way ezc3d's Python binding presents it.

    Characters: a list of strings (one per column of a 2-D array, trailing blanks
    removed). Numbers: an ndarray of shape ``dims`` (Fortran order), ``(1,)`` for a scalar;
    int8 / int16 as int, float32 as float64.
    """
    if kind == -1:
        text = data.decode("utf-8", "surrogateescape")  # as ezc3d (bytes >= 128 kept)
        if len(dims) == 0:
            return [text.rstrip(" \x00")]
        width = dims[0]
        count = math.prod(dims[1:])
        return [text[i * width : (i + 1) * width].rstrip(" \x00") for i in range(count)]
    n = math.prod(dims)
    big = processor == PROCESSOR_SGI
    if kind == 1:
        arr: NDArray[Any] = np.frombuffer(data, dtype=np.int8, count=n).astype(np.int64)
    elif kind == 2:
        arr = np.frombuffer(data, dtype=">i2" if big else "<i2", count=n).astype(np.int64)
    elif kind == 4:
        if processor == PROCESSOR_DEC:
            arr = _dec_to_ieee(np.frombuffer(data, dtype="<u2", count=2 * n)).astype(np.float64)
        else:
            arr = np.frombuffer(data, dtype=">f4" if big else "<f4", count=n).astype(np.float64)
    else:
        raise ValueError(f"unknown parameter type {kind}")
    if len(dims) > 1:
        return arr.reshape(dims, order="F")
    return arr


class _LazyGroup(Mapping[str, Any]):
    """One parameter group; each value is decoded on first access (batch jobs read a
    handful of the hundreds of parameters a Nexus file holds)."""

    __slots__ = ("_raw", "_done", "_processor")

    def __init__(self, processor: int) -> None:
        self._raw: dict[str, tuple[int, tuple[int, ...], bytes]] = {}
        self._done: dict[str, Any] = {}
        self._processor = processor

    def __getitem__(self, name: str) -> Any:
        try:
            return self._done[name]
        except KeyError:
            kind, dims, data = self._raw[name]
            value = self._done[name] = _param_value(kind, dims, data, self._processor)
            return value

    def __iter__(self) -> Iterator[str]:
        return iter(self._raw)

    def __len__(self) -> int:
        return len(self._raw)

    def __repr__(self) -> str:
        return f"<C3D parameter group: {', '.join(self._raw)}>"


def read_parameters(block: bytes, processor: int) -> dict[str, Mapping[str, Any]]:
    """Parse a C3D parameter section into ``{group: {name: value}}``.

    Parameters
    ----------
    block : bytes
        The parameter section from its first byte (the 4-byte section header included),
        as many 512-byte blocks as its header declares.
    processor : {84, 85, 86}
        Intel, DEC or SGI/MIPS: the byte order of integers (SGI big-endian) and the float
        format (DEC VAX F-float).

    Returns
    -------
    dict
        Group name to a read-only mapping of parameter name to value (see
        :func:`_param_value`; decoded when first read), groups in group-id order. A
        parameter name repeated in a group keeps its last value, as in ezc3d.
    """
    i16 = struct.Struct(">h" if processor == PROCESSOR_SGI else "<h")
    head = struct.Struct("bb")
    groups: dict[int, str] = {}
    params: list[tuple[int, str, int, tuple[int, ...], bytes]] = []
    pos = 4
    end = len(block)
    while pos + 2 <= end:
        nchar, gid = head.unpack_from(block, pos)
        if nchar == 0 or gid == 0:
            break
        nlen = abs(nchar)
        off_pos = pos + 2 + nlen
        if off_pos + 2 > end:
            break
        name = block[pos + 2 : off_pos].decode("utf-8", "surrogateescape")
        offset = i16.unpack_from(block, off_pos)[0]
        body = off_pos + 2
        nxt = off_pos + offset if offset > 0 else end
        if nxt > end:
            raise ValueError(f"record {name!r} points past the section")
        if gid < 0:
            if body < end and body + 1 + block[body] > nxt:
                raise ValueError(f"group {name!r} overlaps the next record")
            groups.setdefault(-gid, name)
        elif gid > 0 and body + 2 <= end:
            kind = head.unpack_from(block, body)[0]
            ndim = block[body + 1]
            if ndim > 7:  # the C3D format allows at most 7 dimensions
                raise ValueError(f"parameter {name!r} declares {ndim} dimensions")
            if kind not in (-1, 1, 2, 4):
                raise ValueError(f"parameter {name!r} has data type {kind}")
            dims = tuple(block[body + 2 : body + 2 + ndim])
            start = body + 2 + ndim
            size = math.prod(dims) * abs(kind)
            desc_end = start + size + 1 + (block[start + size] if start + size < end else 0)
            if start + size > end or desc_end > nxt:
                raise ValueError(f"parameter {name!r} overlaps the next record")
            params.append((gid, name, kind, dims, block[start : start + size]))
        if offset <= 0:
            break
        pos = off_pos + offset
    out: dict[str, _LazyGroup] = {}
    for _, gname in sorted(groups.items()):
        out.setdefault(gname, _LazyGroup(processor))
    for gid, name, kind, dims, data in params:
        owner = groups.get(gid)
        if owner is not None:
            out[owner]._raw[name] = (kind, dims, data)
    return dict(out)


def _uint_pair(value: Any) -> int | None:
    """Frame number from a TRIAL field stored as two 16-bit words (low, high)."""
    if value is None:
        return None
    words = np.asarray(value, dtype=np.int64).ravel()
    if words.size == 0:
        return None
    return int(words[0] & 0xFFFF) + (int(words[1] & 0xFFFF) * 65536 if words.size > 1 else 0)


def _check_analog_layout(
    path: Path, n_analog: int, analog: Mapping[str, Any], rate: float
) -> None:
    """The frame layout needs the header's analog count; refuse it if the ANALOG group
    contradicts it (ezc3d lays the frames out from the group and silently misreads)."""
    used = _scalar(analog.get("USED")) if "USED" in analog else None
    arate = _scalar(analog.get("RATE")) if "RATE" in analog else None
    if used is None:
        if n_analog:
            raise InvalidFileError(
                f"{path}: damaged C3D: the header declares {n_analog} analog samples per "
                "frame but there is no ANALOG:USED parameter; re-export the trial"
            )
        return
    if used <= 0 or not arate or not np.isfinite(arate):
        expected = 0 if used <= 0 else n_analog
    else:
        expected = int(used) * int(round(arate / rate))
    if expected != n_analog:
        raise InvalidFileError(
            f"{path}: damaged C3D: the header declares {n_analog} analog samples per frame "
            f"but ANALOG:USED ({int(used)}) and ANALOG:RATE ({arate:g} Hz) give {expected}; "
            "re-export the trial"
        )


def _header(head: bytes, processor: int) -> dict[str, Any]:
    """The header words the point reader needs (16-bit words, SGI big-endian)."""
    end = ">" if processor == PROCESSOR_SGI else "<"
    n_points, n_analog, first, last = struct.unpack(end + "4H", head[2:10])
    if processor == PROCESSOR_DEC:
        scale, rate = (float(_dec_to_ieee(np.frombuffer(head[a : a + 4], "<u2"))[0])
                       for a in (12, 20))
    else:
        scale, rate = (struct.unpack(end + "f", head[a : a + 4])[0] for a in (12, 20))
    return {
        "n_points": n_points, "n_analog": n_analog, "first": first, "last": last,
        "scale": scale, "rate": rate, "data_block": struct.unpack(end + "H", head[16:18])[0],
    }


def read_c3d_fast(
    path: str | os.PathLike[str],
    *,
    labels: Collection[str] | None = None,
    allow_truncated: bool = False,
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
    path = Path(path)
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(512)
        if len(head) < 512 or head[1] != 0x50 or head[0] < 2:
            raise InvalidFileError(
                f"{path}: not a C3D file (no C3D header signature); "
                "check that the file is a .c3d export and not renamed or damaged"
            )
        param_start = (head[0] - 1) * 512
        fh.seek(param_start)
        phead = fh.read(4)
        if len(phead) < 4:
            raise TruncatedFileError(
                f"{path}: truncated C3D: the file ends before its parameter section; "
                "copy the file again from the capture PC"
            )
        processor = phead[3]
        if processor not in (PROCESSOR_INTEL, PROCESSOR_DEC, PROCESSOR_SGI):
            raise InvalidFileError(
                f"{path}: unknown C3D processor type {processor} (expected 84 Intel, 85 DEC "
                "or 86 SGI/MIPS); the parameter section is damaged"
            )
        layout = _header(head, processor)
        if layout["data_block"] < 2 or (layout["data_block"] - 1) * 512 > size:
            raise TruncatedFileError(
                f"{path}: truncated or damaged C3D: the data section is declared at block "
                f"{layout['data_block']} but the file has {size} bytes; copy it again"
            )
        if phead[2] < 1:
            raise InvalidFileError(
                f"{path}: damaged C3D: the parameter section declares {phead[2]} blocks; "
                "re-export the trial"
            )
        fh.seek(param_start)
        block = fh.read(phead[2] * 512)
    try:
        params = read_parameters(block, processor)
    except (ValueError, struct.error, UnicodeDecodeError) as exc:
        raise InvalidFileError(
            f"{path}: damaged C3D parameter section ({exc}); re-export the trial"
        ) from exc
    point = params.get("POINT", {})

    rate = float(layout["rate"]) or (_scalar(point.get("RATE")) or 0.0)
    if not np.isfinite(rate) or rate <= 0:
        raise InvalidFileError(
            f"{path}: the C3D declares a point rate of {rate} Hz; the file is damaged"
        )
    n_points = layout["n_points"]
    header_first = layout["first"]
    n_frames = max(layout["last"] - header_first + 1, 0)
    first = header_first
    trial_params = params.get("TRIAL", {})
    start_field = _uint_pair(trial_params.get("ACTUAL_START_FIELD"))
    end_field = _uint_pair(trial_params.get("ACTUAL_END_FIELD"))
    if start_field is not None and start_field > 0 and (start_field - header_first) % 65536 == 0:
        first = start_field
        long_capture = layout["last"] == 0xFFFF  # the 16-bit header's ceiling
        if long_capture and end_field is not None and end_field - start_field + 1 > n_frames:
            n_frames = end_field - start_field + 1

    _check_analog_layout(path, layout["n_analog"], params.get("ANALOG", {}), rate)
    scale_param = _scalar(point.get("SCALE"))
    scale = scale_param if scale_param is not None else layout["scale"]
    is_float = scale < 0
    word = 4 if is_float else 2
    stride = 4 * n_points + layout["n_analog"]
    data_start = (layout["data_block"] - 1) * 512
    available = max((size - data_start) // (stride * word), 0) if stride else n_frames
    if available < n_frames:
        if not allow_truncated:
            raise TruncatedFileError(
                f"{path}: truncated C3D: {n_frames} frames declared but only {available} "
                f"complete frames in the file; copy it again, or use the complete frames "
                "with 'gaitangles angles --allow-truncated'"
            )
        n_frames = int(available)

    all_labels, prefix = split_prefix(_point_labels(dict(point), n_points))
    units = (_strings(point.get("UNITS")) or ["mm"])[0].strip() or "mm"
    wanted = None if labels is None else set(labels)
    index: dict[str, int] = {}
    for i, lab in enumerate(all_labels):
        if lab not in index and (wanted is None or lab in wanted):
            index[lab] = i

    arrays: dict[str, NDArray[np.float64]] = {}
    if index and n_frames > 0 and n_points > 0:
        decoded = _read_points(path, data_start, n_frames, stride * word, n_points, is_float,
                               processor, abs(scale), list(index.values()))
        arrays = dict(zip(index, decoded, strict=True))
    storage = "integer" if (scale_param if scale_param is not None else -1.0) > 0 else "float"
    return assemble_trial(path, arrays, params, rate=rate, first_frame=first,
                          n_frames=n_frames, units=units, prefix=prefix, storage=storage)


def _read_points(
    path: Path,
    offset: int,
    n_frames: int,
    frame_bytes: int,
    n_points: int,
    is_float: bool,
    processor: int,
    scale: float,
    columns: list[int],
) -> list[NDArray[np.float64]]:
    """Decode some points out of the memory-mapped data section.

    Each point of a frame is one 16-byte (float) or 8-byte (integer) unit; viewing the
    map as such units and copying one point column at a time moves whole units (a fancy
    index over the float32 words is ~3x slower), and decoding each column as soon as it
    is copied keeps the extra memory to one column (short trials: one block, one decode).

    Returns
    -------
    list of ndarray, each shape (n_frames, 3), float64
        One per column, in order (see :func:`_decode_point`).
    """
    unit = 16 if is_float else 8
    big = processor == PROCESSOR_SGI
    word: np.dtype[Any]
    if is_float and processor == PROCESSOR_DEC:
        word, per = np.dtype("<u2"), 8
    elif is_float:
        word, per = np.dtype(">f4" if big else "<f4"), 4
    else:
        word, per = np.dtype(">i2" if big else "<i2"), 4
    out = []
    with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        raw = np.frombuffer(mm, dtype=np.uint8, count=n_frames * frame_bytes, offset=offset)
        units = raw.reshape(n_frames, frame_bytes)[:, : n_points * unit].view(
            np.complex128 if is_float else np.int64)
        if n_frames * len(columns) <= _SMALL:  # short trial: one decode for all points
            block = np.empty((len(columns), n_frames), dtype=units.dtype)
            for j, c in enumerate(columns):
                block[j] = units[:, c]
            xyz = _decode_point(block.view(word).reshape(len(columns) * n_frames, per),
                                is_float, processor, scale)
            out = list(xyz.reshape(len(columns), n_frames, 3))
        else:
            buf = np.empty(n_frames, dtype=units.dtype)
            for c in columns:
                np.copyto(buf, units[:, c])
                out.append(_decode_point(buf.view(word).reshape(n_frames, per), is_float,
                                         processor, scale))
        del units, raw  # release the buffer before the map closes
    return out


#: Up to this many point samples, the points are decoded in one block (per-call
#: overhead dominates); beyond, one column at a time (memory).
_SMALL = 1 << 16


def _decode_point(
    words: NDArray[Any], is_float: bool, processor: int, scale: float
) -> NDArray[np.float64]:
    """One point's stored words (n_frames, 4 or 8) to (n_frames, 3) float64, NaN gaps.

    A sample is a gap when its fourth word (residual) is negative or when x, y, z are
    exactly 0 (Vicon, Motion Lab Systems), as in the ezc3d path. The result owns its
    memory (the trial keeps it without a copy).
    """
    vals = _dec_to_ieee(words) if is_float and processor == PROCESSOR_DEC else words
    xyz = vals[:, :3].astype(np.float64)
    if not is_float:
        xyz *= np.float64(np.float32(scale))
    bad = vals[:, 3] < 0
    bad |= (vals[:, 0] == 0) & (vals[:, 1] == 0) & (vals[:, 2] == 0)
    if bad.any():
        xyz[bad] = np.nan
    return xyz
