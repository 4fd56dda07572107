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
import re
import warnings
from pathlib import Path
from typing import NamedTuple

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
    """Rotation matrices of Nexus's bone rotation vectors, given in degrees.

    Parameters
    ----------
    rotvec_deg : ndarray, shape (n, 3)
        Rotation vectors (axis times angle) in degrees.

    Returns
    -------
    ndarray, shape (n, 3, 3)
        :func:`gaitangles.geometry.rotation_from_rotvec` of the vectors in radians; NaN
        rows give NaN matrices.
    """
    from ..geometry import rotation_from_rotvec

    return rotation_from_rotvec(np.radians(np.asarray(rotvec_deg, dtype=np.float64)))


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


def _ends_line(path: Path) -> bool:
    """Whether the file's last byte ends a line (LF or CR; NUL-padded UTF-16 too)."""
    with open(path, "rb") as fh:
        fh.seek(0, os.SEEK_END)
        size = fh.tell()
        fh.seek(max(size - 4, 0))
        tail = fh.read().rstrip(b"\x00")
    return size == 0 or tail.endswith((b"\n", b"\r"))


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


#: Most columns a header row may have: 3 per point of the most points a trial can hold
#: (a C3D's 65535) plus the frame columns. A longer header is refused before parsing.
_MAX_COLUMNS = 3 * 65535 + 2

#: Most samples (rows x columns) of one section's data block (8 bytes each: 1 GiB).
_MAX_CELLS = 2**27

_DELIMITER_NAMES = {",": "comma", ";": "semicolon", "\t": "tab"}
_HEADER_RE = re.compile(r'^\s*"?(?:frame|field #)"?\s*([,;\t])', re.IGNORECASE | re.MULTILINE)
_DECIMAL_COMMA_RE = re.compile(r'(?:^|[;\t])"?[-+]?\d+,\d+(?:[eE][-+]?\d+)?"?(?=$|[;\t])',
                               re.MULTILINE)


def _decode(raw: bytes) -> tuple[str, list[str]]:
    """The file's text and what its encoding was, if not Nexus's UTF-8.

    UTF-8 (with or without BOM) as Nexus writes it; UTF-16 with a BOM (Excel's "Unicode
    text"), or without one when every other byte is NUL. Undecodable bytes become U+FFFD
    (and the cells holding them missing samples).
    """
    import codecs

    if raw.startswith(codecs.BOM_UTF8):
        return raw[3:].decode("utf-8", errors="replace"), []
    if raw.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        return raw.decode("utf-16", errors="replace"), ["UTF-16"]
    head = raw[:512]
    if len(head) >= 8 and head.count(0) > len(head) // 3:
        even, odd = head[0::2].count(0), head[1::2].count(0)
        enc = "utf-16-le" if odd > even else "utf-16-be"
        return raw[: len(raw) // 2 * 2].decode(enc, errors="replace"), ["UTF-16"]
    return raw.decode("utf-8", errors="replace"), []


def _normalise(text: str) -> tuple[list[str], list[str], int]:
    """Lines of a CSV in Nexus's own form: comma-delimited, unquoted, decimal points.

    A CSV opened and saved again by a spreadsheet may be semicolon- or tab-delimited, use
    decimal commas (``12,5``) and quote every cell; the delimiter is the character after
    the ``Frame`` / ``Field #`` header cell. Line ends may be CRLF, LF or CR alone.

    Returns
    -------
    lines : list of str
        Without their line ends; a last line without one is kept (the caller warns).
    notes : list of str
        What was not Nexus's form ("semicolon-delimited", "decimal commas", "quoted cells").
    bare_cr : int
        Carriage returns not followed by a line feed in a file that otherwise ends its
        lines with LF: each was read as a line end (1-based line numbers are after it).
    """
    text = text.replace("\r\n", "\n")
    bare_cr = text.count("\r")
    if bare_cr:
        if "\n" not in text:
            bare_cr = 0  # a file of CR line ends (old Mac): nothing odd
        text = text.replace("\r", "\n")
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    m = _HEADER_RE.search(text)
    delim = m.group(1) if m else ","
    notes = []
    if delim != ",":
        notes.append(f"{_DELIMITER_NAMES[delim]}-delimited")
    decimal_comma = delim != "," and _DECIMAL_COMMA_RE.search(text) is not None
    if decimal_comma:
        notes.append("decimal commas")
    quoted = '"' in text
    if delim == "," and not quoted:
        return lines, notes, bare_cr
    out = []
    any_quotes = False
    for line in lines:
        if '"' in line:
            try:
                cells = next(csv.reader([line], delimiter=delim), [])
            except csv.Error:
                cells = line.split(delim)
            any_quotes = any_quotes or any(c != "" for c in cells)
            if delim == "," and not decimal_comma:
                out.append(",".join(c.replace(",", " ") for c in cells))
                continue
        elif delim == ",":
            out.append(line)
            continue
        else:
            cells = line.split(delim)
        if decimal_comma:
            out.append(",".join(c.replace(",", ".") for c in cells))
        else:
            out.append(",".join(c.replace(",", " ") for c in cells))
    if any_quotes:
        notes.append("quoted cells")
    return out, notes, bare_cr


def _check_width(path: Path, line: str, lineno: int) -> None:
    """Refuse a header row wider than any trial, before it is split into cells."""
    width = line.count(",") + 1
    if width > _MAX_COLUMNS:
        raise InvalidFileError(
            f"{path}: line {lineno} has {width} columns, more than a trial can hold "
            f"({_MAX_COLUMNS}: 3 per point of at most 65535 points); the file is damaged, "
            "export the trial again from Nexus"
        )


def _is_section_start(lines: list[str], i: int) -> bool:
    """A section title (one text cell), its rate line, then labels / a Frame header."""
    cells = lines[i].split(",")
    if not cells[0].strip().strip('"') or _is_number(cells[0]) or any(
        c.strip() for c in cells[1:]
    ):
        return False
    if i + 1 >= len(lines):
        return False
    rate = lines[i + 1].split(",")
    if not _is_number(rate[0]) or any(c.strip() and c.strip().lower() != "hz" for c in rate[1:]):
        return False
    for k in (i + 2, i + 3):
        if k < len(lines):
            first = lines[k].split(",", 1)[0].strip().strip('"').lower()
            if first in ("frame", "field #"):
                return True
    return False


def _lines_text(numbers: list[int], limit: int = 6) -> str:
    shown = ", ".join(str(k + 1) for k in numbers[:limit])
    return shown + (f" and {len(numbers) - limit} more" if len(numbers) > limit else "")


def _data_block(
    lines: list[str], start: int, ncols: int, path: Path
) -> tuple[list[int], int]:
    """Indices of the data rows of a section starting at ``start``, and where it ends.

    The block runs to the next section or the end of the file. Inside it, lines that are
    not data rows (a blank line, a repeated header row, a text line) and rows with a
    number of cells other than the header's (two rows run together, a cell split in two)
    are left out with a warning naming their line numbers; the rows after them are read.
    Lines after the last data row of the block (blank lines before the next section) are
    not warned about.
    """
    good: list[int] = []
    skipped: list[int] = []
    ragged: list[int] = []
    pending: list[int] = []
    j = start
    n = len(lines)
    while j < n:
        line = lines[j]
        if _is_data_line(line):
            if line.count(",") + 1 != ncols:
                ragged.append(j)
            else:
                good.append(j)
            skipped += pending
            pending = []
        elif _is_section_start(lines, j):
            break
        else:
            pending.append(j)
        j += 1
    if ragged and not good:
        widths = sorted({lines[k].count(",") + 1 for k in ragged})
        raise InvalidFileError(
            f"{path}: the header row has {ncols} columns but the data rows have "
            f"{', '.join(map(str, widths[:3]))} (line {ragged[0] + 1}...); the header is "
            "damaged, export the trial again from Nexus"
        )
    if skipped:
        warnings.warn(
            GaitAnglesWarning(
                f"{path}: line(s) {_lines_text(skipped)} inside the data block are not data "
                "rows (a blank line, a repeated header or text); they are skipped and the "
                "rows after them are read"
            ),
            stacklevel=3,
        )
    if ragged:
        warnings.warn(
            GaitAnglesWarning(
                f"{path}: row(s) on line(s) {_lines_text(ragged)} do not have the header's "
                f"{ncols} cells (damaged); they are left out, their frames' samples missing"
            ),
            stacklevel=3,
        )
    return good, j


def _check_unique_frames(path: Path, block: NDArray[np.float64], rows: list[int]) -> None:
    """Refuse a section whose frame numbers repeat (which row would be the frame?)."""
    if block.shape[0] < 2:
        return
    key = block[:, 0]
    order = np.argsort(key, kind="stable")
    same = np.flatnonzero(np.diff(key[order]) == 0)
    if same.size:
        a, b = order[same[0]], order[same[0] + 1]
        raise InvalidFileError(
            f"{path}: frame {block[a, 0]:g} appears twice (lines {rows[a] + 1} and "
            f"{rows[b] + 1}); the rows cannot both be that frame: the file is damaged, "
            "export the trial again from Nexus"
        )


def _is_marker_table(header: str) -> bool:
    """``frame,time,LKNE_X,LKNE_Y,LKNE_Z,...``: the table ``gaitangles markers`` writes."""
    cells = header.split(",")
    if [c.strip().lower() for c in cells[:2]] != ["frame", "time"] or len(cells) < 5:
        return False
    rest = [c.strip() for c in cells[2:]]
    return len(rest) % 3 == 0 and all(
        rest[k].endswith(f"_{axis}") and rest[k][:-2] == rest[k - k % 3][:-2]
        for k in range(len(rest)) for axis in ["XYZ"[k % 3]]
    )


def _read_marker_table(path: Path, lines: list[str]) -> Trial:
    """Read the marker table written by ``gaitangles markers -o virtual.csv`` (mm).

    The rate comes from the ``frame`` and ``time`` columns (``time`` is the seconds from the
    first frame, so a one-row table, which has no rate, is refused).
    """
    header = [c.strip() for c in lines[0].split(",")]
    _check_width(path, lines[0], 1)
    good, _end = _data_block(lines, 1, len(header), path)
    if not good:
        raise InvalidFileError(f"{path}: the marker table holds no data rows")
    block = _parse_lines([lines[k] for k in good], len(header), path)
    _check_unique_frames(path, block, good)
    frames, times = block[:, 0], block[:, 1]
    _check_frames(path, np.sort(frames))
    rate = float(np.ptp(frames) / np.ptp(times)) if np.ptp(times) > 0 else float("nan")
    if not (np.isfinite(rate) and 0 < rate <= 1e6):
        raise InvalidFileError(
            f"{path}: the frame and time columns do not give a frame rate; write the table "
            "again with 'gaitangles markers'"
        )
    rate = round(rate, 6)
    first = int(frames.min())
    n_frames = int(frames.max()) - first + 1
    idx = frames.astype(np.int64) - first
    markers: dict[str, NDArray[np.float64]] = {}
    for c in range(2, len(header), 3):
        arr = np.full((n_frames, 3), np.nan)
        arr[idx] = block[:, c : c + 3]
        markers[header[c][:-2]] = arr
    return Trial(
        markers=markers,
        rate=rate,
        first_frame=first,
        n_frames=n_frames,
        source=path,
        software="gaitangles (markers table)",
        fmt="csv",
    )


def _warn_missing_rows(path: Path, block: NDArray[np.float64], section: str) -> None:
    """Nexus writes a row for every frame; warn when frame numbers are missing in between
    (a row lost: its samples are missing, NaN, rather than silently interpolated)."""
    if block.shape[0] < 2:
        return
    frames = np.unique(block[:, 0])
    span = int(frames[-1] - frames[0]) + 1
    if span <= frames.size:
        return
    have = np.zeros(span, dtype=bool)
    have[(frames - frames[0]).astype(np.int64)] = True
    lost = np.flatnonzero(~have) + int(frames[0])
    shown = ", ".join(str(int(f)) for f in lost[:6]) + (
        f" and {lost.size - 6} more" if lost.size > 6 else "")
    warnings.warn(
        GaitAnglesWarning(
            f"{path}: the '{section}' section has no row for frame(s) {shown}; their samples "
            "are missing (NaN)"
        ),
        stacklevel=3,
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
    lines, notes = _read_lines(path)
    sections = _find_sections(path, lines)
    if not sections and lines and _is_marker_table(lines[0]):
        return _read_marker_table(path, lines)
    if not sections:
        read_as = f" (read as {', '.join(notes)})" if notes else ""
        raise UnsupportedFormatError(
            f"{path}: not a Nexus CSV export (no 'Trajectories' or 'Model Outputs' section "
            f"found{read_as}); export the trial from Nexus with File > Export > CSV"
        )
    first, n_frames, rate = _frame_range(path, sections)
    markers: dict[str, NDArray[np.float64]] = {}
    outputs: dict[str, NDArray[np.float64]] = {}
    types: dict[str, str] = {}
    prefix_seen: str | None = None
    for section in sections:
        prefix = _section_points(section, first, n_frames, markers, outputs, types)
        prefix_seen = prefix_seen or prefix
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


class _Section(NamedTuple):
    """One section of a Nexus CSV, parsed."""

    kind: str  #: "trajectories" or "model outputs"
    rate: float  #: Hz
    labels: list[str]  #: the labels row (a label where a point's columns start)
    comps: list[str]  #: the components row (Frame, Sub Frame, X, Y, Z, RX...)
    units: list[str]  #: the units row (empty in Nexus 1.x)
    block: NDArray[np.float64]  #: the data rows (sub frame 0 only), one column per cell
    n_index: int  #: frame columns before the data (2 with Sub Frame, else 1)


def _read_lines(path: Path) -> tuple[list[str], list[str]]:
    """The file's lines in Nexus's own form, and what was not (see :func:`_normalise`).

    Warns about carriage returns read as line ends, and leaves out a last line that the
    file ends in the middle of (a copy cut short).
    """
    text, notes = _decode(path.read_bytes())
    lines, layout, bare_cr = _normalise(text)
    notes += layout
    del text
    if bare_cr:
        warnings.warn(
            GaitAnglesWarning(
                f"{path}: {bare_cr} carriage return(s) (CR) without a line feed, read as line "
                "ends"
            ),
            stacklevel=3,
        )
    if lines and not _ends_line(path):
        # Nexus ends every line; a file ending mid-line was cut short (copy interrupted)
        lines.pop()
        warnings.warn(
            GaitAnglesWarning(
                f"{path}: the CSV ends in the middle of a line (cut short?); its last, "
                "incomplete row is ignored"
            ),
            stacklevel=3,
        )
    return lines, notes


def _find_sections(path: Path, lines: list[str]) -> list[_Section]:
    """Every Trajectories and Model Outputs section of the file, in order."""
    rows = _Rows(lines, path)  # header rows parsed on demand; data blocks as text
    sections: list[_Section] = []
    i = 0
    n = len(rows)
    while i < n:
        title = lines[i].split(",", 1)[0].strip().strip('"').lower()
        if title in _SECTIONS:
            _check_width(path, lines[i], i + 1)
            row = rows[i]
            title = row[0].lower() if row else ""
        if title in _SECTIONS and i + 1 < n and _is_number(lines[i + 1].split(",", 1)[0]):
            section, j = _read_section(path, lines, rows, i, _SECTIONS[title])
            sections.append(section)
            i = max(j, i + 1)
        else:
            i += 1
    return sections


def _read_section(
    path: Path, lines: list[str], rows: _Rows, i: int, kind: str
) -> tuple[_Section, int]:
    """The section whose title is on line ``i``, and the line after it.

    Title, rate, labels row, components row (``Frame``/``Field #``), units row (Nexus
    2.x), then the data block; only sub frame 0 rows are points (sub frames are analog).
    """
    n = len(rows)
    title = rows[i][0]
    for k in range(i + 1, min(i + 5, n)):
        _check_width(path, lines[k], k + 1)
    rate = float(rows[i + 1][0])
    j = i + 2
    labels_row: list[str] = []
    # labels row: first cell empty, some labels later
    if j < n and rows[j] and rows[j][0] == "":
        labels_row = rows[j]
        j += 1
    if j >= n or not rows[j] or rows[j][0].lower() not in ("frame", "field #"):
        raise UnsupportedFormatError(
            f"{path}: the '{title}' section has no 'Frame' or 'Field #' header row; "
            "export the trial again from Nexus as CSV"
        )
    if not any(labels_row):
        raise InvalidFileError(
            f"{path}: the '{title}' section has no labels row (the marker and output "
            f"names, expected on line {j}); the file is damaged, export the trial "
            "again from Nexus"
        )
    comps = rows[j]
    n_index = 2 if len(comps) > 1 and comps[1].lower() == "sub frame" else 1
    j += 1
    units: list[str] = []
    if j < n and rows[j] and not _is_number(rows[j][0]):
        units = rows[j]
        j += 1
    elif n_index == 2:  # Nexus 2.x writes a units row under the components
        warnings.warn(
            GaitAnglesWarning(
                f"{path}: the '{title}' section has no units row (line {j + 1}); "
                "markers are taken as mm and outputs by their names"
            ),
            stacklevel=4,
        )
    good, j = _data_block(lines, j, len(comps), path)
    if len(good) * len(comps) > _MAX_CELLS:
        raise InvalidFileError(
            f"{path}: the '{title}' section holds {len(good)} rows of "
            f"{len(comps)} columns, more than gaitangles reads at once "
            f"({_MAX_CELLS} samples); export fewer frames or markers"
        )
    block = _parse_lines([lines[k] for k in good], len(comps), path)
    if n_index == 2:  # only sub frame 0 rows are points; sub frames are analog
        keep = np.nan_to_num(block[:, 1]) == 0
        good = [k for k, ok in zip(good, keep, strict=True) if ok]
        block = block[keep]
    _check_unique_frames(path, block, good)
    return _Section(kind, rate, labels_row, comps, units, block, n_index), j


def _frame_range(path: Path, sections: list[_Section]) -> tuple[int, int, float]:
    """First frame, frame count and rate of the trial, checked; warns of lost rows."""
    if not any(s.block.size for s in sections):
        raise InvalidFileError(f"{path}: the CSV export holds no data rows")
    frames_all = np.unique(np.concatenate([s.block[:, 0] for s in sections if s.block.size]))
    _check_frames(path, frames_all)
    for s in sections:
        _warn_missing_rows(path, s.block, s.kind.title())
    frames_all = frames_all.astype(np.int64)
    first = int(frames_all[0])
    n_frames = int(frames_all[-1]) - first + 1
    rate = sections[0].rate
    if not 0 < rate <= 1e6:
        raise InvalidFileError(
            f"{path}: the CSV declares a frame rate of {rate:g} Hz; export the trial again"
        )
    return first, n_frames, rate


def _section_points(
    section: _Section,
    first: int,
    n_frames: int,
    markers: dict[str, NDArray[np.float64]],
    outputs: dict[str, NDArray[np.float64]],
    types: dict[str, str],
) -> str | None:
    """Put a section's points into ``markers`` / ``outputs`` (in place); its subject prefix.

    A point already there (from an earlier section) is kept. Bones (``RX..SZ``) become
    their four points O, A, L, P; X, Y, Z points are outputs when their name or (in Model
    Outputs) their unit says so, else markers converted to mm (exact zeros: missing).
    """
    block, comps, units = section.block, section.comps, section.units
    if block.size == 0:
        return None
    idx = block[:, 0].astype(np.int64) - first
    starts = [c for c in range(section.n_index, len(section.labels)) if section.labels[c]]
    names, prefix = split_prefix([section.labels[c] for c in starts])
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
        if section.kind == "model outputs" and out_kind is None and (
            unit.lower() not in UNIT_TO_MM
        ):
            out_kind = "scalar"
        if out_kind is not None:
            outputs.setdefault(name, arr)
            types.setdefault(name, out_kind)
        else:
            factor = UNIT_TO_MM.get(unit.lower(), 1.0) if unit else 1.0
            markers.setdefault(name, zeros_to_nan(arr) * factor)
    return prefix
