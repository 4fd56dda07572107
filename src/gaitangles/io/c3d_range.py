"""One frame range of a C3D, decoded by the fast reader's machinery (batch splits).

``gaitangles batch`` splits a long trial into frame ranges computed by different
workers (:mod:`gaitangles.batch`); each reads only its range of the data section. This
is :func:`gaitangles.io.c3d_fast.read_c3d_fast` with the data section's start moved to
the range's first frame (``_decode_data(start=)``): the same layout checks, parameters,
label plan and point decoder, so the range's points are those of the whole trial's
decode, bit for bit (``tests/test_batch_split.py``).
"""

from __future__ import annotations

import os
from collections.abc import Collection
from pathlib import Path

import numpy as np

from ..trial import Trial
from .c3d import _point_labels, assemble_trial
from .c3d_fast import _decode_data, _label_plan, _point_units, parameter_groups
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
    index, prefix, subjects, duplicate_labels = _label_plan(
        tuple(_point_labels(point, layout.n_points)), None,
        None if labels is None else frozenset(labels), path)
    points, _ = _decode_data(path, layout, stop - start, list(index.values()), None,
                             start=start)
    if points:
        arrays = dict(zip(index, points, strict=True))
    else:  # an empty range (or no points): the labels, without frames
        arrays = {lab: np.empty((0, 3)) for lab in index} if layout.n_points > 0 else {}
    trial = assemble_trial(path, arrays, params, rate=float(layout.rate),
                           first_frame=layout.capture_first + start, n_frames=stop - start,
                           units=_point_units(point), prefix=prefix,
                           storage="float" if layout.is_float else "integer",
                           subjects=subjects, duplicate_labels=duplicate_labels)
    return trial, start, total
