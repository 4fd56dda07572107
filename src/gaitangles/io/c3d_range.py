"""One frame range of a C3D, decoded by the fast reader's machinery (batch splits).

``gaitangles batch`` splits a long trial into frame ranges computed by different
workers (:mod:`gaitangles.batch`); each reads only its range of the data section. This
is :func:`gaitangles.io.c3d_fast.read_c3d_fast` with the data section's start moved to
the range's first frame: the same layout checks, parameters, label rules and point
decoder, so the range's points are those of the whole trial's decode, bit for bit
(``tests/test_batch_split.py``).
"""

from __future__ import annotations

import os
from collections.abc import Collection
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..trial import Trial
from ._common import duplicates, split_subjects
from .c3d import _point_labels, _strings, assemble_trial
from .c3d_fast import _read_points, parameter_groups
from .c3d_format import check_c3d_layout, frames_to_read

__all__ = ["piece_bounds", "read_c3d_piece"]


def piece_bounds(n_frames: int, piece: int, pieces: int) -> tuple[int, int]:
    """Frames ``[start, stop)`` of piece ``piece`` of ``pieces`` near-equal ranges.

    The last piece always ends at ``n_frames``; with fewer frames than pieces some of
    the first pieces are empty.
    """
    if not 0 <= piece < pieces:
        raise ValueError(f"piece must be in [0, {pieces}), got {piece}")
    return piece * n_frames // pieces, (piece + 1) * n_frames // pieces


def read_c3d_piece(
    path: str | os.PathLike[str],
    piece: int,
    pieces: int,
    *,
    labels: Collection[str] | None = None,
) -> tuple[Trial, int, int]:
    """Read piece ``piece`` of ``pieces`` frame ranges of a C3D (:func:`piece_bounds`).

    Parameters
    ----------
    path : path-like
        The ``.c3d`` file.
    piece, pieces : int
        Which of how many near-equal frame ranges.
    labels : collection of str, optional
        Point labels to decode, as :func:`~gaitangles.io.c3d_fast.read_c3d_fast`.

    Returns
    -------
    trial : Trial
        The range's frames only: ``first_frame`` is the capture number of the range's
        first frame, markers (stop - start, 3) in mm; parameters and events are the
        whole file's.
    start : int
        Index of the range's first frame in the whole trial.
    n_frames : int
        Frames of the whole trial.

    Raises
    ------
    InvalidFileError, TruncatedFileError
        As the fast reader (a truncated file is refused: its frame count is unknown).
    """
    path = Path(path)
    layout = check_c3d_layout(path, big_endian=True)
    layout.warn()
    params = parameter_groups(layout)
    point = params.get("POINT", {})
    total = frames_to_read(path, layout, False)
    start, stop = piece_bounds(total, piece, pieces)
    n_points = layout.n_points
    word = 4 if layout.is_float else 2
    frame_bytes = (4 * n_points + layout.n_analog_per_frame) * word
    all_labels, prefix, subjects = split_subjects(_point_labels(dict(point), n_points),
                                                  None, path)
    units = (_strings(point.get("UNITS")) or ["mm"])[0].strip() or "mm"
    wanted = None if labels is None else set(labels)
    index: dict[str, int] = {}
    for i, lab in enumerate(all_labels):
        if lab not in index and (wanted is None or lab in wanted):
            index[lab] = i
    arrays: dict[str, NDArray[np.float64]] = {}
    if index and stop > start and n_points > 0:
        decoded = _read_points(path, layout.data_offset + start * frame_bytes, stop - start,
                               frame_bytes, n_points, layout.is_float, layout.processor,
                               abs(layout.scale), list(index.values()))
        arrays = dict(zip(index, decoded, strict=True))
    elif index and n_points > 0:  # an empty range: the points, without frames
        arrays = {lab: np.empty((0, 3)) for lab in index}
    trial = assemble_trial(path, arrays, params, rate=float(layout.rate),
                           first_frame=layout.capture_first + start, n_frames=stop - start,
                           units=units, prefix=prefix,
                           storage="float" if layout.is_float else "integer",
                           subjects=subjects, duplicate_labels=duplicates(all_labels))
    return trial, start, total
