"""C3D write-back: a copy of the input C3D with computed angles added as POINT outputs.

The copy is made at the byte level, not through ezc3d's writer, so that Vicon Nexus and
Mokka see the file they wrote with a few points more:

* the header, every parameter group and parameter (SUBJECTS, PROCESSING, EVENT, ANALOG,
  FORCE_PLATFORM...) are copied byte for byte, in their original order, with their
  original dimensions, descriptions, lock flags and odd label bytes (ezc3d issues #162,
  #296, #366: Nexus matches a trial to its subject through these);
* only these are edited: header word 2 (number of points), the data start block (header
  and ``POINT:DATA_START``, when the parameter section grows), ``POINT:USED``,
  ``POINT:LABELS`` / ``DESCRIPTIONS`` (continued in ``LABELS2``... past 255 points, as the
  C3D standard says), ``POINT:ANGLES`` (and ``POINT:ANGLE_UNITS = deg`` when absent),
  and, for a truncated input read with ``allow_truncated``, the frame count;
* the data section keeps every stored sample of every point and analog channel as stored
  (integer or float, Intel or DEC); the new points are appended after the existing ones
  in each frame, encoded in the file's own storage and processor format, with residual
  -1 (invalid) where an angle is NaN.
"""

from __future__ import annotations

import math
import os
import struct
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidFileError, OutputExistsError, ShapeError, UnsupportedFormatError
from ._common import UNIT_TO_MM, split_prefix
from .c3d import C3DLayout, ParamRecord, check_c3d_layout, parameter_lookup
from .writers import atomic_path

__all__ = ["write_c3d_with_outputs", "write_c3d_with_markers", "write_c3d_with_points",
           "output_labels"]

_MAX_ENTRIES = 255  # a C3D dimension is one byte


def output_labels(
    existing: Sequence[str], names: Sequence[str], prefix: str = ""
) -> tuple[list[str], str | None]:
    """The labels new outputs get in a file whose point labels are ``existing``.

    The file's subject prefix (``A22:`` in ``A22:LKNE``) is kept, so Nexus attaches the
    outputs to the same subject; ``prefix`` goes between it and the name
    (``A22:gaLHipAngles``).

    Returns
    -------
    labels : list of str
        One per name, in order.
    subject : str or None
        The subject prefix found.
    """
    _, subject = split_prefix(list(existing))
    head = f"{subject}:" if subject else ""
    return [f"{head}{prefix}{n}" for n in names], subject


def _encode_points(
    values: NDArray[np.float64], layout: C3DLayout
) -> NDArray[np.uint8]:
    """Encode points in the file's storage.

    Parameters
    ----------
    values : ndarray, shape (n_frames, n_new, 3)
        NaN where a sample is missing (written as 0, 0, 0 with residual -1).

    Returns
    -------
    ndarray of uint8, shape (n_frames, n_new * word * 4)
    """
    n, k, _ = values.shape
    valid = np.all(np.isfinite(values), axis=-1)
    if layout.scale < 0:  # float storage
        words = np.zeros((n, k, 4), dtype=np.float64)
        words[..., :3] = np.where(valid[..., None], values, 0.0)
        with np.errstate(over="ignore", invalid="ignore"):
            f32 = words.astype(np.float32)
        bad = ~np.all(np.isfinite(f32[..., :3]), axis=-1) | ~valid
        f32[bad] = 0.0
        f32[..., 3] = np.where(bad, -1.0, 0.0)
        if layout.processor == 85:  # DEC F-float: IEEE * 4 with the 16-bit words swapped
            u16 = (f32 * np.float32(4.0)).astype("<f4").view("<u2").reshape(n, k, 4, 2)
            u16 = u16[..., ::-1].copy()
            return u16.view(np.uint8).reshape(n, -1)
        return f32.astype("<f4").view(np.uint8).reshape(n, -1)
    scaled = np.where(valid[..., None], values / layout.scale, 0.0)
    with np.errstate(invalid="ignore"):
        fits = valid & np.all(np.abs(scaled) <= 32767.0, axis=-1)
    ints = np.zeros((n, k, 4), dtype=np.int16)
    ints[..., :3] = np.where(fits[..., None], np.round(scaled), 0).astype(np.int16)
    ints[..., 3] = np.where(fits, 0, -1)
    return ints.astype("<i2").view(np.uint8).reshape(n, -1)


def _rebuild(rec: ParamRecord, dtype: int, dims: tuple[int, ...], data: bytes) -> ParamRecord:
    """A parameter record with new data, keeping its name, lock flag, group and description."""
    first = rec.raw[0:1] if rec.raw else bytes([len(rec.name)])
    gid = struct.pack("<b", rec.group_id)
    offset = 2 + 2 + len(dims) + len(data) + 1 + len(rec.desc)
    raw = (
        first
        + gid
        + rec.name
        + struct.pack("<h", offset)
        + struct.pack("<b", dtype)
        + bytes([len(dims)])
        + bytes(dims)
        + data
        + bytes([len(rec.desc)])
        + rec.desc
    )
    out = ParamRecord(rec.group_id, rec.name, raw, dtype, dims, data, rec.desc)
    return out


def _new_record(group_id: int, name: str, desc: str = "") -> ParamRecord:
    nb = name.encode("ascii")
    rec = ParamRecord(group_id, nb, b"", desc=desc.encode("ascii"))
    rec.raw = bytes([len(nb)])
    return rec


def _char_record(rec: ParamRecord, entries: list[bytes]) -> ParamRecord:
    width = max([len(e) for e in entries] + [rec.dims[0] if rec.dims else 1, 1])
    if width > _MAX_ENTRIES:
        raise ShapeError(f"C3D label longer than {_MAX_ENTRIES} characters: {entries!r}")
    data = b"".join(e.ljust(width, b" ") for e in entries)
    return _rebuild(rec, -1, (width, len(entries)), data)


def _int16_record(rec: ParamRecord, value: int) -> ParamRecord:
    dims = rec.dims if rec.dtype == 2 and rec.dims else ()
    data = struct.pack("<h", value if value < 32768 else value - 65536)
    if dims:
        data = data + rec.data[2:]
    return _rebuild(rec, 2, dims, data)


def _chain(point: Mapping[str, ParamRecord], base: str) -> list[ParamRecord]:
    out = []
    if base in point:
        out.append(point[base])
        k = 2
        while f"{base}{k}" in point:
            out.append(point[f"{base}{k}"])
            k += 1
    return out


def _extend_chain(
    records: list[ParamRecord],
    point_gid: int,
    chain: list[ParamRecord],
    base: str,
    additions: list[bytes],
    after: ParamRecord,
    expected: int | None = None,
) -> None:
    """Append entries to a LABELS/LABELS2... chain in ``records`` (in place)."""
    if not additions:
        return
    if not chain:
        rec = _new_record(point_gid, base)
        rec.dims = (1, 0)
        records.insert(records.index(after) + 1, rec)
        chain = [rec]
    last = chain[-1]
    entries = last.strings() if last.dims and len(last.dims) > 1 else last.strings()[:1]
    if last.dims and len(last.dims) == 1 and not last.data.strip():
        entries = []
    if expected is not None:
        # keep the new entries aligned with their points: a chain holding more or fewer
        # entries than the file's points is trimmed or padded (blank) in its last record
        before = sum(len(r.strings()) for r in chain[:-1])
        want = expected - before
        if 0 <= want <= _MAX_ENTRIES:
            entries = (entries + [b""] * want)[:want]
    pending = list(additions)
    room = _MAX_ENTRIES - len(entries)
    take, pending = pending[:room], pending[room:]
    rebuilt = _char_record(last, entries + take)
    records[records.index(last)] = rebuilt
    anchor = rebuilt
    k = len(chain) + 1
    while pending:
        take, pending = pending[:_MAX_ENTRIES], pending[_MAX_ENTRIES:]
        rec = _new_record(point_gid, f"{base}{k}")
        rec.dims = (1, 0)
        new = _char_record(rec, take)
        records.insert(records.index(anchor) + 1, new)
        anchor = new
        k += 1


def _list_angles(records: list[ParamRecord], gid: int, labels: list[str], target: Path
                 ) -> None:
    """List ``labels`` in ``POINT:ANGLES`` (created when absent, with ANGLE_UNITS = deg)."""
    point = parameter_lookup(records)["POINT"]
    angles_rec = point.get("ANGLES")
    listed = [s.decode("latin-1").strip() for s in angles_rec.strings()] if angles_rec else []
    add_angles = [lab.encode("latin-1") for lab in labels if lab not in listed]
    if angles_rec is None:
        anchor = _chain(point, "LABELS")[-1]
        angles_rec = _new_record(gid, "ANGLES")
        angles_rec.dims = (1, 0)
        records.insert(records.index(anchor) + 1, angles_rec)
        listed_raw: list[bytes] = []
    else:
        listed_raw = angles_rec.strings() if len(angles_rec.dims) > 1 else angles_rec.strings()[:1]
    if add_angles:
        if len(listed_raw) + len(add_angles) > _MAX_ENTRIES:
            raise ShapeError(f"{target}: POINT:ANGLES would exceed {_MAX_ENTRIES} entries")
        records[records.index(angles_rec)] = _char_record(angles_rec, listed_raw + add_angles)
    point = parameter_lookup(records)["POINT"]
    if "ANGLE_UNITS" not in point:
        unit_rec = _new_record(gid, "ANGLE_UNITS")
        unit_rec.dims = (3,)
        unit_rec = _rebuild(unit_rec, -1, (3,), b"deg")
        records.insert(records.index(point["ANGLES"]) + 1, unit_rec)


def _serialise(phead: bytes, records: list[ParamRecord]) -> tuple[bytes, int]:
    body = b"".join(r.raw for r in records)
    n_blocks = max(math.ceil((4 + len(body) + 2) / 512), 1)
    if n_blocks > 255:
        raise ShapeError("the C3D parameter section would exceed 255 blocks")
    section = bytes([phead[0], phead[1], n_blocks, phead[3]]) + body
    return section.ljust(n_blocks * 512, b"\x00"), n_blocks


def write_c3d_with_markers(
    source: str | os.PathLike[str],
    target: str | os.PathLike[str],
    markers: Mapping[str, NDArray[np.float64]],
    *,
    prefix: str = "",
    overwrite: bool = False,
    description: str = "gaitangles virtual marker",
    replace: Mapping[str, NDArray[np.float64]] | None = None,
    computed: Mapping[str, NDArray[np.bool_]] | None = None,
) -> list[str]:
    """Write a copy of ``source`` with ``markers`` added as POINT markers.

    The byte-level copy of :func:`write_c3d_with_outputs` (events, PROCESSING, SUBJECTS,
    Vicon's outputs and every other parameter kept as stored), for points that are
    markers: not listed in ``POINT:ANGLES``, and converted from mm to the file's
    ``POINT:UNITS``.

    Parameters
    ----------
    markers : mapping of str to ndarray, shape (n_frames, 3), mm
        ``{"PELO": ...}``; NaN samples are written as invalid (residual -1).
    prefix, overwrite, description
        As for :func:`write_c3d_with_outputs`: a marker of the same label already in the
        file is refused unless ``overwrite`` (then its samples are replaced).
    replace : mapping of str to ndarray, shape (n_frames, 3), mm, optional
        New samples of points already in the file (the markers a gap fill or a filter
        changed), written as :func:`write_c3d_with_points` writes them, so that the copy
        holds the markers the added ones were computed from.
    computed : mapping of str to ndarray of bool, shape (n_frames,), optional
        With ``replace``: the samples that were filled rather than measured (residual 0).

    Returns
    -------
    list of str
        The labels written, as stored (subject prefix included).
    """
    return _write_back(source, target, markers, prefix=prefix, overwrite=overwrite,
                       description=description, angles=False, replace=replace,
                       computed=computed)


def write_c3d_with_outputs(
    source: str | os.PathLike[str],
    target: str | os.PathLike[str],
    outputs: Mapping[str, NDArray[np.float64]],
    *,
    prefix: str = "",
    overwrite: bool = False,
    description: str = "gaitangles",
) -> list[str]:
    """Write a copy of ``source`` with ``outputs`` added as POINT angle outputs.

    Parameters
    ----------
    source : path-like
        The C3D the angles were computed from (read again here, byte for byte).
    target : path-like
        The C3D to write (atomically: a temporary file renamed; may equal ``source``).
    outputs : mapping of str to ndarray, shape (n_frames, 3), degrees
        ``{"LHipAngles": ...}``; NaN samples are written as invalid (residual -1).
        ``n_frames`` must be the file's frame count, or the number of complete frames of a
        truncated file (the copy then holds those frames only).
    prefix : str
        Put before each name (after the subject prefix): ``prefix="ga"`` writes
        ``gaLHipAngles``.
    overwrite : bool
        Replace the samples of outputs already in the file (Vicon's own) instead of
        refusing.
    description : str
        ``POINT:DESCRIPTIONS`` text of the new points.

    Returns
    -------
    list of str
        The labels written, as stored (subject prefix included).

    Raises
    ------
    OutputExistsError
        An output of that label is already in the file and ``overwrite`` is false.
    ShapeError
        An output's shape does not match the file's frames.
    """
    return _write_back(source, target, outputs, prefix=prefix, overwrite=overwrite,
                       description=description, angles=True)


def _write_back(
    source: str | os.PathLike[str],
    target: str | os.PathLike[str],
    outputs: Mapping[str, NDArray[np.float64]],
    *,
    prefix: str,
    overwrite: bool,
    description: str,
    angles: bool,
    replace: Mapping[str, NDArray[np.float64]] | None = None,
    computed: Mapping[str, NDArray[np.bool_]] | None = None,
) -> list[str]:
    """The copy of ``source`` with ``outputs`` as points (angles or markers), written.

    ``replace`` (mm): new samples of points already in the file, written first.
    """
    source, target = Path(source), Path(target)
    _check_request(source, target, prefix)
    layout = check_c3d_layout(source)
    raw = source.read_bytes()
    if replace:
        point0 = parameter_lookup(list(layout.records)).get("POINT")
        to_mm = _units_to_mm(point0) if point0 is not None else 1.0
        raw = _replace_samples(raw, layout, replace, computed, to_mm, source, target)[0]
    n_frames = _output_frames(outputs, layout, len(raw), source, target)
    records = list(layout.records)
    point, gid, label_chain, existing = _point_labels(records, layout, source)
    names = list(outputs)
    labels, _subject = output_labels(existing, names, prefix)
    clash = _clashes(labels, existing)
    if clash and not overwrite:
        raise _clash_error(source, target, clash, labels, names, prefix, angles)
    values = np.stack([np.asarray(outputs[k], dtype=np.float64) for k in names], axis=1)
    if not angles:  # markers are given in mm; the file stores POINT:UNITS
        values = values / _units_to_mm(point)
    data, new_labels = _data_section(raw, layout, n_frames, _encode_points(values, layout),
                                     labels, clash)
    n_points = layout.n_points + len(new_labels)
    if n_points > 65535:
        raise ShapeError(f"{target}: a C3D holds at most 65535 points")
    _add_point_parameters(records, gid, label_chain, layout, new_labels, description)
    if angles:
        _list_angles(records, gid, labels, target)
    _set_counts(records, n_points, n_frames if n_frames < layout.n_frames else None)
    out = _assemble(raw, layout, records, data, n_points, n_frames, target)
    with atomic_path(target) as tmp:
        tmp.write_bytes(out)
    return labels


def _check_request(source: Path, target: Path, prefix: str) -> None:
    """Refuse a source that is not a C3D, and a prefix a C3D label cannot hold."""
    if source.suffix.lower() != ".c3d":
        raise UnsupportedFormatError(
            f"{target}: C3D write-back needs a C3D input, got {source}; write a .csv or "
            ".parquet table instead"
        )
    if not all(32 < ord(ch) < 127 and ch != ":" for ch in prefix):
        raise UnsupportedFormatError(
            f"{target}: prefix {prefix!r}: C3D labels are ASCII; use letters, digits and "
            "'_' only (e.g. prefix='ga')"
        )


def _output_frames(
    outputs: Mapping[str, NDArray[np.float64]],
    layout: C3DLayout,
    file_bytes: int,
    source: Path,
    target: Path,
) -> int:
    """The frame count of the outputs: all (n_frames, 3), n_frames the file's own.

    A truncated file (fewer complete frames than its header says) takes outputs of its
    complete frames; the copy then holds those frames only.
    """
    if not outputs:
        raise ShapeError(f"{target}: no outputs to write")
    shapes = {np.asarray(v).shape for v in outputs.values()}
    first = next(iter(shapes))
    if len(shapes) != 1 or len(first) != 2 or first[1] != 3:
        raise ShapeError(
            f"{target}: outputs must all have shape (n_frames, 3), got {sorted(shapes)}"
        )
    n_frames = first[0]
    data_off = (layout.data_start_block - 1) * 512
    complete = (file_bytes - data_off) // layout.frame_bytes if layout.frame_bytes else 0
    if n_frames > min(layout.n_frames, complete) or (
        n_frames < layout.n_frames and complete >= layout.n_frames
    ):
        raise ShapeError(
            f"{target}: outputs have {n_frames} frames but {source} holds "
            f"{min(layout.n_frames, complete)}"
        )
    return int(n_frames)


def _point_labels(
    records: list[ParamRecord], layout: C3DLayout, source: Path
) -> tuple[dict[str, ParamRecord], int, list[ParamRecord], list[str]]:
    """The POINT group: its parameters, group id, LABELS chain and the labels stored."""
    point = parameter_lookup(records).get("POINT")
    if point is None:
        raise InvalidFileError(f"{source}: the C3D has no POINT group; cannot add outputs")
    gid = next(-r.group_id for r in records if r.is_group and r.key == "POINT")
    label_chain = _chain(point, "LABELS")
    existing_raw = [s for r in label_chain for s in r.strings()][: layout.n_points]
    return dict(point), gid, label_chain, [s.decode("latin-1").strip() for s in existing_raw]


def _clashes(labels: list[str], existing: list[str]) -> dict[str, int]:
    """New labels already in the file (with or without its subject prefix): their index."""
    stripped = {lab.split(":", 1)[1] if ":" in lab else lab: i for i, lab in enumerate(existing)}
    exact = {lab: i for i, lab in enumerate(existing)}
    clash = {}
    for lab in labels:
        short = lab.split(":", 1)[1] if ":" in lab else lab
        i = exact.get(lab, stripped.get(short))
        if i is not None:
            clash[lab] = i
    return clash


def _clash_error(
    source: Path,
    target: Path,
    clash: Mapping[str, int],
    labels: list[str],
    names: list[str],
    prefix: str,
    angles: bool,
) -> OutputExistsError:
    """The refusal to write over points the file holds, with the two ways out."""
    what = "Vicon's outputs are" if angles else "points already in the file are"
    return OutputExistsError(
        f"{target}: {source.name} already holds {', '.join(sorted(clash))}; {what} "
        "never overwritten: pass prefix= (e.g. prefix='ga' writes "
        f"{labels[0].replace(prefix + names[0], 'ga' + names[0])}) or "
        "overwrite=True"
    )


def _units_to_mm(point: Mapping[str, ParamRecord]) -> float:
    """The factor from the file's POINT:UNITS to mm (1 when absent or unknown)."""
    units_rec = point.get("UNITS")
    unit = (units_rec.strings()[:1] or [b"mm"])[0] if units_rec else b"mm"
    return UNIT_TO_MM.get(unit.decode("latin-1").strip().lower(), 1.0)


def _data_section(
    raw: bytes,
    layout: C3DLayout,
    n_frames: int,
    encoded: NDArray[np.uint8],
    labels: list[str],
    clash: Mapping[str, int],
) -> tuple[bytes, list[str]]:
    """The new data section: stored points, clashing ones replaced, new ones, analogs.

    Returns the bytes and the labels of the points appended (in order).
    """
    point_bytes = 4 * (4 if layout.scale < 0 else 2)
    data_off = (layout.data_start_block - 1) * 512
    frames = np.frombuffer(
        raw, dtype=np.uint8, count=n_frames * layout.frame_bytes, offset=data_off
    ).reshape(n_frames, layout.frame_bytes)
    pts = frames[:, : layout.n_points * point_bytes].copy()
    analog = frames[:, layout.n_points * point_bytes :]
    new_cols = []
    new_labels = []
    for j, lab in enumerate(labels):
        cols = encoded[:, j * point_bytes : (j + 1) * point_bytes]
        if lab in clash:
            i = clash[lab]
            pts[:, i * point_bytes : (i + 1) * point_bytes] = cols
        else:
            new_cols.append(cols)
            new_labels.append(lab)
    return np.concatenate([pts, *new_cols, analog], axis=1).tobytes(), new_labels


def _add_point_parameters(
    records: list[ParamRecord],
    gid: int,
    label_chain: list[ParamRecord],
    layout: C3DLayout,
    new_labels: list[str],
    description: str,
) -> None:
    """Append the new points to POINT:LABELS and POINT:DESCRIPTIONS (in place)."""
    point = parameter_lookup(records)["POINT"]
    _extend_chain(
        records, gid, label_chain, "LABELS", [s.encode("latin-1") for s in new_labels],
        after=label_chain[-1] if label_chain else point["USED"],
        expected=layout.n_points,
    )
    point = parameter_lookup(records)["POINT"]
    desc_chain = _chain(point, "DESCRIPTIONS")
    if desc_chain:
        _extend_chain(
            records, gid, desc_chain, "DESCRIPTIONS",
            [description.encode("latin-1")[:_MAX_ENTRIES]] * len(new_labels),
            after=desc_chain[-1],
            expected=layout.n_points,
        )


def _set_counts(records: list[ParamRecord], n_points: int, n_frames: int | None) -> None:
    """POINT:USED = ``n_points``; POINT:FRAMES = ``n_frames`` unless None (in place)."""
    point = parameter_lookup(records)["POINT"]
    if "USED" in point:
        records[records.index(point["USED"])] = _int16_record(point["USED"], n_points)
    if n_frames is not None and "FRAMES" in point:
        records[records.index(point["FRAMES"])] = _int16_record(point["FRAMES"], n_frames)


def _assemble(
    raw: bytes,
    layout: C3DLayout,
    records: list[ParamRecord],
    data: bytes,
    n_points: int,
    n_frames: int,
    target: Path,
) -> bytes:
    """The whole file: header, parameter section (moving the data when it grows), data.

    When the parameters need more blocks, the data starts later: header word 9 and
    POINT:DATA_START follow. Blocks between the header and the parameters (rare) are
    copied as they were.
    """
    param_block = raw[0]
    pstart = (param_block - 1) * 512
    phead = raw[pstart : pstart + 4]
    section, n_blocks = _serialise(phead, records)
    data_start = max(layout.data_start_block, param_block + n_blocks)
    if data_start != layout.data_start_block:
        point = parameter_lookup(records)["POINT"]
        if "DATA_START" in point:
            records[records.index(point["DATA_START"])] = _int16_record(
                point["DATA_START"], data_start
            )
            section, n_blocks = _serialise(phead, records)
            data_start = max(data_start, param_block + n_blocks)
    if data_start > 65535:
        raise ShapeError(f"{target}: the C3D parameter section is too large")
    header = bytearray(raw[:512])
    header[2:4] = struct.pack("<H", n_points)
    header[16:18] = struct.pack("<H", data_start)
    if n_frames < layout.n_frames:  # truncated input: the copy ends at its last frame
        header[8:10] = struct.pack("<H", (layout.first_frame + n_frames - 1) & 0xFFFF)
    out = bytearray(raw[:pstart])
    out[:512] = header
    out += section
    out += b"\x00" * ((data_start - 1) * 512 - len(out))
    out += data
    out += b"\x00" * (-len(out) % 512)
    return bytes(out)


def write_c3d_with_points(
    source: str | os.PathLike[str],
    target: str | os.PathLike[str],
    points: Mapping[str, NDArray[np.float64]],
    *,
    computed: Mapping[str, NDArray[np.bool_]] | None = None,
    units_to_mm: float = 1.0,
) -> list[str]:
    """Write a copy of ``source`` with the samples of some of its points replaced.

    The copy is byte-level like :func:`write_c3d_with_outputs`: the header, every
    parameter and every other point and analog sample are kept as stored; only the X, Y, Z
    words of the replaced points change (in the file's own storage and processor format).
    Each replaced sample keeps its residual word (camera mask and residual), except where
    ``computed`` is true: a sample that was not measured (a filled gap) gets residual 0 and
    no cameras, as the C3D standard marks an interpolated point and as Nexus stores the
    points it filled or modelled. A NaN sample is written as invalid (residual -1).

    Parameters
    ----------
    source, target : path-like
        The C3D read, and the copy to write (atomically; refused if it is ``source``).
    points : mapping of str to ndarray, shape (n_frames, 3), mm
        New samples by label (subject prefix stripped, as :class:`Trial` names them).
    computed : mapping of str to ndarray of bool, shape (n_frames,), optional
        Samples that were filled rather than measured.
    units_to_mm : float
        The factor from the file's POINT:UNITS to mm (1 for mm, 1000 for m).

    Returns
    -------
    list of str
        The labels replaced, as stored.

    Raises
    ------
    ShapeError
        A label is not a point of the file, or an array's shape does not match its frames.
    """
    source = Path(source)
    target = Path(target)
    if target.exists() and target.resolve() == source.resolve():
        raise OutputExistsError(f"{target}: is the input file; write the copy to another name")
    layout = check_c3d_layout(source)
    out, replaced = _replace_samples(source.read_bytes(), layout, points, computed,
                                     units_to_mm, source, target)
    with atomic_path(target) as tmp:
        tmp.write_bytes(out)
    return replaced


def _replace_samples(
    raw: bytes,
    layout: C3DLayout,
    points: Mapping[str, NDArray[np.float64]],
    computed: Mapping[str, NDArray[np.bool_]] | None,
    units_to_mm: float,
    source: Path,
    target: Path,
) -> tuple[bytes, list[str]]:
    """``raw`` with the X, Y, Z words of ``points`` replaced (see write_c3d_with_points).

    Returns the whole file's bytes and the labels replaced, as stored.
    """
    word = 4 if layout.scale < 0 else 2
    point_bytes = 4 * word
    data_off = (layout.data_start_block - 1) * 512
    n_frames = layout.n_frames
    if len(raw) < data_off + n_frames * layout.frame_bytes:
        raise ShapeError(f"{source}: truncated C3D; cannot copy it with new samples")
    records = list(layout.records)
    point = parameter_lookup(records).get("POINT")
    if point is None:
        raise InvalidFileError(f"{source}: the C3D has no POINT group")
    stored = [s.decode("latin-1").strip()
              for r in _chain(point, "LABELS") for s in r.strings()][: layout.n_points]
    short, _ = split_prefix(stored)
    index: dict[str, int] = {}
    for i, lab in enumerate(short):
        index.setdefault(lab, i)
    unknown = [k for k in points if k not in index]
    if unknown:
        raise ShapeError(f"{target}: {', '.join(unknown)} not points of {source.name}")
    names = list(points)
    if not names:
        raise ShapeError(f"{target}: no points to replace")
    values = np.stack([np.asarray(points[k], dtype=np.float64) for k in names], axis=1)
    if values.shape != (n_frames, len(names), 3):
        raise ShapeError(
            f"{target}: points must have shape ({n_frames}, 3), got {values.shape[0]} frames"
        )
    encoded = _encode_points(values / units_to_mm, layout).reshape(
        n_frames, len(names), point_bytes
    )
    frames = np.frombuffer(
        raw, dtype=np.uint8, count=n_frames * layout.frame_bytes, offset=data_off
    ).reshape(n_frames, layout.frame_bytes).copy()
    for j, lab in enumerate(names):
        i = index[lab]
        cols = slice(i * point_bytes, (i + 1) * point_bytes)
        new = encoded[:, j, :].copy()
        old = frames[:, cols]
        finite = np.all(np.isfinite(values[:, j, :]), axis=1)
        was_computed = (
            np.asarray(computed[lab], dtype=bool) if computed is not None and lab in computed
            else np.zeros(n_frames, dtype=bool)
        )
        # measured samples keep their residual / camera-mask word as stored
        keep = finite & ~was_computed
        new[keep, 3 * word :] = old[keep, 3 * word :]
        frames[:, cols] = new
    out = bytearray(raw)
    out[data_off : data_off + n_frames * layout.frame_bytes] = frames.tobytes()
    return bytes(out), [stored[index[k]] for k in names]
