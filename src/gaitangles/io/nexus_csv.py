"""Reader of Vicon Nexus CSV exports.

Handles the Nexus 2.x layout (section title, rate, labels with subject prefix, components,
units row, data with ``Frame, Sub Frame``) and the Nexus 1.x layout (``Title``/``Date:``
header block, ``TRAJECTORIES``, ``100,Hz``, labels, ``Field #,X,Y,Z``, data, no units row).

Sections read: *Trajectories* (markers; in 1.x exports, labels named like outputs --
``LHipAngles`` -- go to the outputs) and *Model Outputs* (angles and other outputs with
components X, Y, Z; PiG bones exported as ``RX RY RZ TX TY TZ SX SY SZ`` -- rotation vector
in degrees, origin in mm, scale in mm -- are turned back into the four virtual points
``O, A, L, P`` that a C3D stores). Empty cells are missing samples (NaN).
"""

from __future__ import annotations

import csv
import io
import os
import warnings
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..errors import GaitAnglesWarning, InvalidFileError, UnsupportedFormatError
from ..trial import Trial
from ._common import UNIT_TO_MM, guess_output_type, split_prefix, zeros_to_nan

__all__ = ["read_nexus_csv", "bone_points_from_pose"]

_BONE_COMPONENTS = ["RX", "RY", "RZ", "TX", "TY", "TZ", "SX", "SY", "SZ"]
_SECTIONS = {"trajectories": "trajectories", "model outputs": "model outputs"}


def _is_number(cell: str) -> bool:
    """True for a finite number (``nan``/``inf`` cells are not numbers here)."""
    try:
        return bool(np.isfinite(float(cell)))
    except ValueError:
        return False


def rotation_matrix_from_rotvec(rotvec_deg: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rodrigues' formula, vectorised.

    Parameters
    ----------
    rotvec_deg : ndarray, shape (n, 3)
        Rotation vectors (axis times angle) in degrees.

    Returns
    -------
    ndarray, shape (n, 3, 3)
        Rotation matrices; NaN rows give NaN matrices.
    """
    r = np.radians(np.asarray(rotvec_deg, dtype=np.float64))
    theta = np.linalg.norm(r, axis=-1)
    small = theta < 1e-12
    safe = np.where(small, 1.0, theta)
    k = r / safe[:, None]
    k[small] = 0.0
    kx, ky, kz = k[:, 0], k[:, 1], k[:, 2]
    zero = np.zeros_like(kx)
    K = np.stack(
        [
            np.stack([zero, -kz, ky], -1),
            np.stack([kz, zero, -kx], -1),
            np.stack([-ky, kx, zero], -1),
        ],
        -2,
    )
    s = np.sin(theta)[:, None, None]
    c = np.cos(theta)[:, None, None]
    eye = np.broadcast_to(np.eye(3), K.shape)
    return eye + s * K + (1.0 - c) * (K @ K)


def bone_points_from_pose(
    pose: NDArray[np.float64],
) -> dict[str, NDArray[np.float64]]:
    """Turn a Nexus CSV bone (RX..SZ) into its virtual points O, A, L, P.

    Parameters
    ----------
    pose : ndarray, shape (n_frames, 9)
        ``RX, RY, RZ`` rotation vector (degrees), ``TX, TY, TZ`` origin (mm),
        ``SX, SY, SZ`` scale (mm).

    Returns
    -------
    dict
        ``{"O": (n,3), "A": (n,3), "L": (n,3), "P": (n,3)}`` in mm, where
        ``A = O + S * x_axis`` and so on, as Nexus places the bone points.
    """
    from ..geometry import bone_points

    return bone_points(pose[:, 3:6], rotation_matrix_from_rotvec(pose[:, 0:3]), pose[:, 6:9])


def _parse_block(
    rows: list[list[str]], ncols: int
) -> NDArray[np.float64]:
    out = np.full((len(rows), ncols), np.nan)
    for i, row in enumerate(rows):
        for j, cell in enumerate(row[:ncols]):
            if cell:
                try:
                    out[i, j] = float(cell)
                except ValueError:
                    pass
    out[~np.isfinite(out)] = np.nan  # 'inf' cells are missing samples too
    return out


def _is_data_line(line: str) -> bool:
    """A data row: a number in the first cell and not only empty cells."""
    first = line.split(",", 1)[0]
    return bool(line.strip(", \t")) and _is_number(first)


def _parse_lines(lines: list[str], ncols: int, path: Path) -> NDArray[np.float64]:
    """A data block given as text lines, (n_rows, ncols), through numpy's C parser.

    Empty cells become NaN first; a block numpy cannot take (ragged rows, non-numeric
    cells) is parsed cell by cell as before (:func:`_parse_block`).
    """
    if not lines:
        return np.full((0, ncols), np.nan)
    data = "\n".join(lines) + "\n"
    data = data.replace(",,", ",nan,").replace(",,", ",nan,").replace(",\n", ",nan\n")
    if data.startswith(","):
        data = "nan" + data
    data = data.replace("\n,", "\nnan,")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out = np.loadtxt(io.StringIO(data), delimiter=",", ndmin=2, dtype=np.float64)
    except ValueError:
        try:
            rows = [[c.strip() for c in r] for r in csv.reader(lines)]
        except csv.Error as exc:
            raise InvalidFileError(
                f"{path}: not a readable CSV file ({exc}); export the trial again from Nexus"
            ) from exc
        return _parse_block(rows, ncols)
    if out.shape[1] < ncols:
        out = np.hstack([out, np.full((out.shape[0], ncols - out.shape[1]), np.nan)])
    out = out[:, :ncols]
    out[~np.isfinite(out)] = np.nan
    return out


class _Rows:
    """``rows[i]``: line ``i`` split as CSV and stripped, parsed when first asked for."""

    def __init__(self, lines: list[str], path: Path) -> None:
        self._lines = lines
        self._path = path
        self._cache: dict[int, list[str]] = {}

    def __len__(self) -> int:
        return len(self._lines)

    def __getitem__(self, i: int) -> list[str]:
        row = self._cache.get(i)
        if row is None:
            try:
                row = [c.strip() for c in next(csv.reader([self._lines[i]]), [])]
            except csv.Error as exc:
                raise InvalidFileError(
                    f"{self._path}: not a readable CSV file ({exc}); export the trial "
                    "again from Nexus"
                ) from exc
            self._cache[i] = row
        return row


#: Largest frame number accepted (Nexus numbers capture frames from 1).
_MAX_FRAME = 2**31 - 1


def _check_frames(path: Path, frames: NDArray[np.float64]) -> None:
    """Frame numbers must be whole, positive and roughly consecutive."""
    bad = frames[(frames != np.round(frames)) | (frames < 0) | (frames > _MAX_FRAME)]
    if bad.size:
        raise InvalidFileError(
            f"{path}: the Frame column holds {bad[0]:g}, not a capture frame number; "
            "export the trial again from Nexus"
        )
    span = frames[-1] - frames[0] + 1
    if span > 2 * frames.size + 1000:
        raise InvalidFileError(
            f"{path}: the Frame column jumps from {frames[0]:g} to {frames[-1]:g} with only "
            f"{frames.size} rows; the file is damaged, export the trial again from Nexus"
        )


def read_nexus_csv(path: str | os.PathLike[str]) -> Trial:
    """Read a Nexus CSV export into a :class:`~gaitangles.Trial`.

    Parameters
    ----------
    path : path-like
        The ``.csv`` file exported by Vicon Nexus (1.x or 2.x).

    Returns
    -------
    Trial
        Markers from the Trajectories section, outputs and bone points from the Model
        Outputs section; ``first_frame`` from the Frame column.

    Raises
    ------
    UnsupportedFormatError
        The CSV has no Trajectories or Model Outputs section.
    """
    path = Path(path)
    with open(path, newline="", encoding="utf-8-sig", errors="replace") as fh:
        text = fh.read()
    lines = text.splitlines()
    rows = _Rows(lines, path)  # header rows parsed on demand; data blocks as text
    if text and not text.endswith(("\n", "\r")) and lines:
        # Nexus ends every line; a file ending mid-line was cut short (copy interrupted)
        lines.pop()
        warnings.warn(
            GaitAnglesWarning(
                f"{path}: the CSV ends in the middle of a line (cut short?); its last, "
                "incomplete row is ignored"
            ),
            stacklevel=2,
        )

    sections: list[
        tuple[str, float, list[str], list[str], list[str], NDArray[np.float64], int]
    ] = []
    i = 0
    n = len(rows)
    while i < n:
        title = lines[i].split(",", 1)[0].strip().strip('"').lower()
        if title in _SECTIONS:
            row = rows[i]
            title = row[0].lower() if row else ""
        if title in _SECTIONS and i + 1 < n and rows[i + 1] and _is_number(rows[i + 1][0]):
            rate = float(rows[i + 1][0])
            j = i + 2
            labels_row: list[str] = []
            # labels row: first cell empty, some labels later
            if j < n and rows[j] and rows[j][0] == "":
                labels_row = rows[j]
                j += 1
            if j >= n or not rows[j] or rows[j][0].lower() not in ("frame", "field #"):
                raise UnsupportedFormatError(
                    f"{path}: the '{row[0]}' section has no 'Frame' or 'Field #' header row; "
                    "export the trial again from Nexus as CSV"
                )
            comps = rows[j]
            n_index = 2 if len(comps) > 1 and comps[1].lower() == "sub frame" else 1
            j += 1
            units: list[str] = []
            if j < n and rows[j] and not _is_number(rows[j][0]):
                units = rows[j]
                j += 1
            start = j
            while j < n and _is_data_line(lines[j]):
                j += 1
            block = _parse_lines(lines[start:j], len(comps), path)
            sections.append((_SECTIONS[title], rate, labels_row, comps, units, block, n_index))
            i = j
        else:
            i += 1
    if not sections:
        raise UnsupportedFormatError(
            f"{path}: not a Nexus CSV export (no 'Trajectories' or 'Model Outputs' section "
            "found); export the trial from Nexus with File > Export > CSV"
        )

    if not any(s[5].size for s in sections):
        raise InvalidFileError(f"{path}: the CSV export holds no data rows")
    frames_all = np.unique(np.concatenate([s[5][:, 0] for s in sections if s[5].size]))
    _check_frames(path, frames_all)
    frames_all = frames_all.astype(np.int64)
    first = int(frames_all[0])
    n_frames = int(frames_all[-1]) - first + 1
    rate = sections[0][1]
    if not 0 < rate <= 1e6:
        raise InvalidFileError(
            f"{path}: the CSV declares a frame rate of {rate:g} Hz; export the trial again"
        )

    markers: dict[str, NDArray[np.float64]] = {}
    outputs: dict[str, NDArray[np.float64]] = {}
    types: dict[str, str] = {}
    prefix_seen: str | None = None
    for kind, _rate, labels_row, comps, units, block, n_index in sections:
        if block.size == 0:
            continue
        if n_index == 2:  # keep only sub frame 0 (point-rate rows)
            block = block[np.nan_to_num(block[:, 1]) == 0]
        idx = block[:, 0].astype(np.int64) - first
        starts = [c for c in range(n_index, len(labels_row)) if labels_row[c]]
        names, prefix = split_prefix([labels_row[c] for c in starts])
        prefix_seen = prefix_seen or prefix
        for k, (c0, name) in enumerate(zip(starts, names, strict=True)):
            c1 = starts[k + 1] if k + 1 < len(starts) else len(comps)
            group = [x.upper() for x in comps[c0:c1]]
            unit = units[c0] if c0 < len(units) else ""
            if group[:9] == _BONE_COMPONENTS:
                pose = np.full((n_frames, 9), np.nan)
                pose[idx] = block[:, c0 : c0 + 9]
                for suffix, pts in bone_points_from_pose(pose).items():
                    markers.setdefault(name + suffix, pts)
                continue
            if group[:3] != ["X", "Y", "Z"]:
                continue
            arr = np.full((n_frames, 3), np.nan)
            arr[idx] = block[:, c0 : c0 + 3]
            out_kind = guess_output_type(name)
            if kind == "model outputs" and out_kind is None and unit.lower() not in UNIT_TO_MM:
                out_kind = "scalar"
            if out_kind is not None:
                outputs.setdefault(name, arr)
                types.setdefault(name, out_kind)
            else:
                factor = UNIT_TO_MM.get(unit.lower(), 1.0) if unit else 1.0
                markers.setdefault(name, zeros_to_nan(arr) * factor)

    return Trial(
        markers=markers,
        outputs=outputs,
        output_types=types,
        rate=rate,
        first_frame=first,
        n_frames=n_frames,
        subject_name=prefix_seen,
        source=path,
        software="Vicon Nexus (CSV export)",
        fmt="csv",
    )
