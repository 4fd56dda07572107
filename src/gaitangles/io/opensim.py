"""OpenSim files: TRC marker trajectories (read and write) and MOT storage (write).

TRC (``PathFileType 4 (X/Y/Z)``): a header line, the ``DataRate ... OrigNumFrames`` line
and its values, ``Frame#  Time  LABEL...`` and ``X1 Y1 Z1 ...`` label lines, a blank line,
then one tab-separated row per frame; missing samples are ``NaN``, as OpenSim's
TRCFileAdapter reads them. MOT (OpenSim storage, version 1): ``name``, ``version=1``,
``nRows``, ``nColumns``, ``inDegrees=yes``, ``endheader``, then a tab-separated table
whose first column is ``time``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..errors import InvalidFileError
from ..trial import Trial
from ._common import UNIT_TO_MM
from .writers import atomic_path

__all__ = ["write_trc", "write_mot", "read_trc"]


def _cells(values: NDArray[np.float64]) -> NDArray[np.str_]:
    out = np.char.mod("%.6f", np.where(np.isfinite(values), values, 0.0))
    out[~np.isfinite(values)] = "NaN"
    return out


def write_trc(
    path: str | os.PathLike[str],
    markers: Mapping[str, NDArray[np.float64]],
    *,
    rate: float,
    first_frame: int = 1,
) -> None:
    """Write markers (n_frames, 3) in mm to an OpenSim TRC file (atomically).

    The ``Frame#`` column holds the capture frame numbers, ``Time`` the seconds from the
    first exported frame.
    """
    p = Path(path)
    labels = list(markers)
    n = len(next(iter(markers.values()))) if labels else 0
    frames = np.arange(first_frame, first_frame + n)
    lines = [
        f"PathFileType\t4\t(X/Y/Z)\t{p.name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
        "OrigDataStartFrame\tOrigNumFrames",
        f"{rate:g}\t{rate:g}\t{n}\t{len(labels)}\tmm\t{rate:g}\t{first_frame}\t{n}",
        "Frame#\tTime\t" + "\t".join(f"{lab}\t\t" for lab in labels).rstrip("\t"),
        "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, len(labels) + 1)),
        "",
    ]
    cols = [np.char.mod("%d", frames), np.char.mod("%.6f", np.arange(n) / rate)]
    for lab in labels:
        xyz = np.asarray(markers[lab], dtype=np.float64)
        cols += [_cells(xyz[:, k]) for k in range(3)]
    body = ["\t".join(row) for row in zip(*cols, strict=True)]
    with atomic_path(p) as tmp:
        tmp.write_text("\n".join(lines + body) + "\n", encoding="utf-8")


def write_mot(
    path: str | os.PathLike[str],
    columns: Mapping[str, Sequence[float] | NDArray[np.float64]],
    *,
    in_degrees: bool = True,
    metadata: Mapping[str, str] | None = None,
) -> None:
    """Write a table to an OpenSim storage (.mot) file; ``columns`` starts with ``time``.

    ``metadata``: further ``key=value`` header lines, after ``inDegrees`` (OpenSim's
    STOFileAdapter keeps them as the table's metadata); keys and values on one line, no
    ``=`` in a key.
    """
    p = Path(path)
    names = list(columns)
    if not names or names[0] != "time":
        raise ValueError("the first column of a .mot table must be 'time'")
    extra = dict(metadata or {})
    for k, v in extra.items():
        if not k or "=" in k or "\n" in k + v or k in ("version", "nRows", "nColumns",
                                                       "inDegrees", "endheader"):
            raise ValueError(f"metadata key {k!r}: one word without '=' and not a key "
                             "the header already holds")
    n = len(np.asarray(columns["time"]))
    head = [
        p.stem,
        "version=1",
        f"nRows={n}",
        f"nColumns={len(names)}",
        f"inDegrees={'yes' if in_degrees else 'no'}",
        *(f"{k}={v}" for k, v in extra.items()),
        "endheader",
        "\t".join(names),
    ]
    cols = [_cells(np.asarray(columns[k], dtype=np.float64)) for k in names]
    body = ["\t".join(row) for row in zip(*cols, strict=True)]
    with atomic_path(p) as tmp:
        tmp.write_text("\n".join(head + body) + "\n", encoding="utf-8")


def read_trc(path: str | os.PathLike[str]) -> Trial:
    """Read an OpenSim / Vicon TRC file into a :class:`Trial` (markers in mm).

    Raises
    ------
    InvalidFileError
        Not a TRC file (header missing, rows of the wrong width, rate not positive).
    """
    p = Path(path)
    text = p.read_text(encoding="utf-8", errors="replace").splitlines()
    if len(text) < 5 or not text[0].startswith("PathFileType"):
        raise InvalidFileError(f"{p}: not a TRC file (no 'PathFileType' header line)")
    keys = text[1].split("\t")
    vals = text[2].split("\t")
    meta = {k.strip(): v.strip() for k, v in zip(keys, vals, strict=False)}
    try:
        rate = float(meta.get("DataRate") or meta.get("CameraRate") or "nan")
        n_markers = int(meta.get("NumMarkers", "0"))
    except ValueError:
        rate, n_markers = float("nan"), 0
    if not np.isfinite(rate) or rate <= 0:
        raise InvalidFileError(f"{p}: the TRC header gives no positive DataRate")
    units = meta.get("Units", "mm") or "mm"
    factor = UNIT_TO_MM.get(units.lower())
    if factor is None:
        raise InvalidFileError(f"{p}: unknown TRC units {units!r}; expected mm or m")
    names = [c.strip() for c in text[3].split("\t")[2:] if c.strip()]
    if n_markers and len(names) != n_markers:
        raise InvalidFileError(
            f"{p}: the TRC header declares {n_markers} markers but names {len(names)}"
        )
    rows = [line.split("\t") for line in text[5:] if line.strip()]
    width = 2 + 3 * len(names)
    data = np.full((len(rows), width), np.nan)
    for i, row in enumerate(rows):
        if len(row) > width or len(row) < 2:
            raise InvalidFileError(f"{p}: data row {i + 1} has {len(row)} fields, not {width}")
        for j, cell in enumerate(row):
            cell = cell.strip()
            if cell:
                try:
                    data[i, j] = float(cell)
                except ValueError as exc:
                    raise InvalidFileError(
                        f"{p}: data row {i + 1}, field {j + 1} is not a number: {cell!r}"
                    ) from exc
    first = int(data[0, 0]) if len(rows) and np.isfinite(data[0, 0]) else 1
    markers = {
        lab: data[:, 2 + 3 * k : 5 + 3 * k] * factor for k, lab in enumerate(names)
    }
    return Trial(markers=markers, rate=rate, first_frame=first, n_frames=len(rows),
                 point_units=units, source=p, fmt="trc")
