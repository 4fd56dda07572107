"""C3D reader: the only module that imports ezc3d for reading.

Converts ezc3d's ``(4, n_points, n_frames)`` arrays once into time-first ``(n_frames, 3)``
arrays in mm, separates Vicon's model outputs (POINT:ANGLES, FORCES, MOMENTS, POWERS) from
the markers without unit-scaling them, strips subject prefixes, merges POINT:LABELS2...,
treats residual -1 and exact 0,0,0 as gaps, and reads the EVENT group.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InvalidFileError, TruncatedFileError
from ..trial import Event, Trial
from ._common import UNIT_TO_MM, guess_output_type, make_events, split_prefix, zeros_to_nan

__all__ = ["read_c3d", "check_c3d_layout", "C3DLayout"]

_OUTPUT_GROUPS = {
    "ANGLES": "angle",
    "FORCES": "force",
    "MOMENTS": "moment",
    "POWERS": "power",
    "SCALARS": "scalar",
    "REACTIONS": "force",
}


class C3DLayout:
    """What the header and parameter section of a C3D declare about the data block."""

    def __init__(
        self,
        n_points: int,
        n_analog_per_frame: int,
        first_frame: int,
        last_frame: int,
        scale: float,
        data_start_block: int,
        processor: int,
        rate: float,
    ) -> None:
        self.n_points = n_points
        self.n_analog_per_frame = n_analog_per_frame
        self.first_frame = first_frame
        self.last_frame = last_frame
        self.scale = scale
        self.data_start_block = data_start_block
        self.processor = processor
        self.rate = rate

    @property
    def n_frames(self) -> int:
        return max(self.last_frame - self.first_frame + 1, 0)

    @property
    def frame_bytes(self) -> int:
        word = 4 if self.scale < 0 else 2
        return (self.n_points * 4 + self.n_analog_per_frame) * word

    @property
    def expected_size(self) -> int:
        return (self.data_start_block - 1) * 512 + self.n_frames * self.frame_bytes


def check_c3d_layout(path: Path) -> C3DLayout:
    """Read the 512-byte header of a C3D and check that the file can hold its data.

    Raises
    ------
    InvalidFileError
        The file is not a C3D (byte 2 is not 0x50) or its header is absurd.
    TruncatedFileError
        The file is shorter than its header declares.
    """
    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        head = fh.read(512)
    if len(head) < 512 or head[1] != 0x50:
        raise InvalidFileError(
            f"{path}: not a C3D file (no C3D header signature); "
            "check that the file is a .c3d export and not renamed or damaged"
        )
    param_block = head[0]
    processor = 84
    if param_block >= 1 and size >= param_block * 512 - 512 + 4:
        with open(path, "rb") as fh:
            fh.seek((param_block - 1) * 512)
            pstart = fh.read(4)
        if len(pstart) == 4:
            processor = pstart[3]
    endian = ">" if processor == 86 else "<"
    n_points, n_analog, first, last = struct.unpack(endian + "4H", head[2:10])
    if processor == 85:  # DEC: floats differ, integers are little-endian
        scale = _dec_float(head[12:16])
        rate = _dec_float(head[20:24])
    else:
        scale = struct.unpack(endian + "f", head[12:16])[0]
        rate = struct.unpack(endian + "f", head[20:24])[0]
    data_start = struct.unpack(endian + "H", head[16:18])[0]
    layout = C3DLayout(n_points, n_analog, first, last, scale, data_start, processor, rate)
    if data_start < 2 or param_block < 2:
        raise InvalidFileError(
            f"{path}: damaged C3D header (data block {data_start}, parameter block "
            f"{param_block}); re-export the trial from Nexus"
        )
    if size < (data_start - 1) * 512:
        raise TruncatedFileError(
            f"{path}: truncated C3D: the file ends before its data section "
            f"({size} bytes, data declared at byte {(data_start - 1) * 512}); "
            "copy the file again from the capture PC"
        )
    return layout


def _dec_float(b: bytes) -> float:
    """Decode a DEC (VAX F-float) 4-byte value: swap the 16-bit words, divide by 4."""
    return float(struct.unpack("<f", b[2:4] + b[0:2])[0] / 4.0)


def _param_dict(ez: Any) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for gname, group in ez["parameters"].items():
        if not isinstance(group, dict):
            continue
        out[gname] = {}
        for pname, p in group.items():
            if pname == "__METADATA__" or not isinstance(p, dict):
                continue
            out[gname][pname] = p.get("value")
    return out


def _strings(value: Any) -> list[str]:
    if value is None:
        return []
    if isinstance(value, str):
        return [value]
    return [str(v) for v in list(value)]


def _scalar(value: Any) -> float | None:
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        return None
    return float(arr[0]) if arr.size else None


def _point_labels(point: dict[str, Any], n_points: int) -> list[str]:
    labels = _strings(point.get("LABELS"))
    k = 2
    while f"LABELS{k}" in point:
        labels += _strings(point[f"LABELS{k}"])
        k += 1
    labels = labels[:n_points]
    labels += [f"unnamed_{i}" for i in range(len(labels), n_points)]
    return labels


def _events(params: dict[str, dict[str, Any]], rate: float) -> tuple[Event, ...]:
    ev = params.get("EVENT", {})
    labels = _strings(ev.get("LABELS"))
    if not labels:
        return ()
    n = len(labels)
    used = _scalar(ev.get("USED"))
    if used is not None:
        n = min(n, int(used))
    contexts = _strings(ev.get("CONTEXTS")) + ["General"] * n
    raw = ev.get("TIMES")
    if raw is None:
        return ()
    times = np.asarray(raw, dtype=float)
    if times.ndim == 2 and times.shape[0] == 2:
        secs = times[0] * 60.0 + times[1]
    elif times.ndim == 2 and times.shape[1] == 2:
        secs = times[:, 0] * 60.0 + times[:, 1]
    else:  # flat, interleaved [min, sec, min, sec, ...]
        flat = times.ravel()
        flat = flat[: (flat.size // 2) * 2].reshape(-1, 2)
        secs = flat[:, 0] * 60.0 + flat[:, 1]
    n = min(n, secs.size)
    return make_events(labels[:n], contexts[:n], secs[:n], rate)


def read_c3d(path: str | os.PathLike[str], *, allow_truncated: bool = False) -> Trial:
    """Read a C3D file (any Vicon version) into a :class:`~gaitangles.Trial`.

    Parameters
    ----------
    path : path-like
        The ``.c3d`` file.
    allow_truncated : bool
        Read a file shorter than its header declares, keeping the complete frames.

    Returns
    -------
    Trial
        Markers in mm (n_frames, 3), model outputs unscaled, events, PROCESSING values.

    Raises
    ------
    InvalidFileError, TruncatedFileError
        Not a C3D, or cut short.
    """
    path = Path(path)
    layout = check_c3d_layout(path)
    size = path.stat().st_size
    truncated_frames: int | None = None
    if size < layout.expected_size and layout.frame_bytes > 0:
        complete = (size - (layout.data_start_block - 1) * 512) // layout.frame_bytes
        if not allow_truncated:
            raise TruncatedFileError(
                f"{path}: truncated C3D: {layout.n_frames} frames declared but only "
                f"{max(complete, 0)} complete frames in the file ({size} of "
                f"{layout.expected_size} bytes); copy it again, or pass --allow-truncated "
                "to use the complete frames"
            )
        truncated_frames = int(max(complete, 0))

    import ezc3d  # the only place ezc3d is imported for reading

    try:
        ez = ezc3d.c3d(str(path), extract_forceplat_data=False)
    except Exception as exc:  # ezc3d raises RuntimeError / IOError for damaged files
        raise InvalidFileError(
            f"{path}: ezc3d could not read this C3D ({exc}); re-export the trial"
        ) from exc
    return trial_from_ezc3d(ez, path, truncated_frames=truncated_frames)


def trial_from_ezc3d(ez: Any, path: Path | None, truncated_frames: int | None = None) -> Trial:
    """Build a :class:`Trial` from an ``ezc3d.c3d`` object (see :func:`read_c3d`)."""
    params = _param_dict(ez)
    point = params.get("POINT", {})
    header = ez["header"]["points"]
    rate = float(header["frame_rate"]) or (_scalar(point.get("RATE")) or 0.0)
    if not np.isfinite(rate) or rate <= 0:
        raise InvalidFileError(
            f"{path}: the C3D declares a point rate of {rate} Hz; the file is damaged"
        )
    data = np.asarray(ez["data"]["points"], dtype=np.float64)
    if data.ndim != 3 or data.shape[0] < 3:
        data = np.zeros((4, 0, 0))
    n_points, n_frames = data.shape[1], data.shape[2]
    if truncated_frames is not None:
        n_frames = min(n_frames, truncated_frames)
        data = data[:, :, :n_frames]
    residuals = ez["data"]["meta_points"].get("residuals") if "meta_points" in ez["data"] else None

    first = int(header["first_frame"]) + 1
    start_field = params.get("TRIAL", {}).get("ACTUAL_START_FIELD")
    if start_field is not None:
        words = np.asarray(start_field, dtype=np.int64).ravel()
        if words.size >= 1:
            candidate = int(words[0] & 0xFFFF) + (
                int(words[1] & 0xFFFF) * 65536 if words.size > 1 else 0
            )
            if candidate > 0 and (candidate - 1) % 65536 == header["first_frame"] % 65536:
                first = candidate

    labels, prefix = split_prefix(_point_labels(point, n_points))
    units = (_strings(point.get("UNITS")) or ["mm"])[0].strip() or "mm"
    factor = UNIT_TO_MM.get(units.lower(), 1.0)

    typed: dict[str, str] = {}
    for group, kind in _OUTPUT_GROUPS.items():
        for lab in split_prefix(_strings(point.get(group)))[0]:
            typed[lab] = kind

    storage = "integer" if (_scalar(point.get("SCALE")) or -1.0) > 0 else "float"
    markers: dict[str, np.ndarray] = {}
    outputs: dict[str, np.ndarray] = {}
    output_types: dict[str, str] = {}
    xyz = np.ascontiguousarray(np.transpose(data[:3], (1, 2, 0)))  # (n_points, n_frames, 3)
    if residuals is not None:
        res = np.asarray(residuals)[0, :, :n_frames]
        xyz[res < 0] = np.nan
    for i, lab in enumerate(labels):
        arr = zeros_to_nan(xyz[i])
        if lab in markers or lab in outputs:
            continue
        kind = typed.get(lab)
        if kind is None and not typed:
            kind = guess_output_type(lab)
        if kind is not None:
            outputs[lab] = arr
            output_types[lab] = kind
        else:
            markers[lab] = arr * factor if factor != 1.0 else arr

    subject: dict[str, float] = {}
    for name, value in params.get("PROCESSING", {}).items():
        v = _scalar(value)
        if v is not None and np.isfinite(v):
            subject[name] = v

    manu = params.get("MANUFACTURER", {})
    software = " ".join(
        s for s in (_strings(manu.get("SOFTWARE"))[:1] + _strings(manu.get("VERSION_LABEL"))[:1]) if s
    ).strip()
    if not software and "VERSION" in manu:
        software = " ".join(str(v) for v in np.ravel(manu["VERSION"]))

    return Trial(
        markers=markers,
        outputs=outputs,
        output_types=output_types,
        rate=rate,
        first_frame=first,
        n_frames=n_frames,
        events=_events(params, rate),
        subject=subject,
        parameters=params,
        point_units=units,
        subject_name=prefix,
        source=path,
        software=software,
        fmt="c3d",
        storage=storage,
    )
