"""Readers: one per format, behind :func:`read_trial`."""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ..errors import InvalidFileError, UnsupportedFormatError
from ..trial import Trial
from .c3d import read_c3d
from .nexus_csv import read_nexus_csv
from .opensim import read_trc

__all__ = ["read_trial", "read_c3d", "read_nexus_csv", "read_trc"]

_READERS = {".c3d": read_c3d, ".csv": read_nexus_csv, ".trc": read_trc}


def read_trial(
    path: str | os.PathLike[str], *, engine: str = "auto", analogs: bool = False,
    **kwargs: object
) -> Trial:
    """Read a Vicon trial (C3D or Nexus CSV export), chosen by the file's suffix.

    Parameters
    ----------
    path : path-like
        A ``.c3d``, Nexus ``.csv`` or OpenSim ``.trc`` file.
    engine : {"auto", "fast", "ezc3d"}
        C3D decoder. ``"fast"``: the memory-mapped reader of :mod:`gaitangles.io.c3d_fast`
        (pure NumPy, no C++ library loaded; 10-100x faster and a fraction of the memory,
        see docs/performance.md; reads every processor type and captures longer than
        65535 frames). ``"ezc3d"``: the reference, the C3D library ezc3d (the fast reader
        is checked equal to it on every real file, ``tests/test_c3d_fast.py``). ``"auto"``
        (default): the fast reader, which applies to every C3D both readers accept (the
        two share one set of layout checks, :mod:`gaitangles.io.c3d_format`).
    analogs : bool
        Also read the analog channels and force platforms (``Trial.analogs``,
        ``Trial.force_plates``; needed by the kinetics). Both engines decode them, value
        for value the same (``tests/test_c3d_fast.py``); without it the fast reader leaves
        them empty (the ezc3d path always fills them).
    **kwargs
        Passed to the C3D reader: ``allow_truncated``, ``subject_prefix`` (the subject to
        read when the labels carry several); with the fast reader also ``labels``, the
        only points to decode.

    Raises
    ------
    FileNotFoundError
        The file does not exist (a :class:`InvalidFileError` too).
    UnsupportedFormatError
        The suffix is neither ``.c3d`` nor ``.csv``.
    """
    if engine not in ("auto", "ezc3d", "fast"):
        raise ValueError(f"engine must be 'auto', 'fast' or 'ezc3d', got {engine!r}")
    p = path if isinstance(path, Path) else Path(path)
    try:
        mode = os.stat(p).st_mode  # one call for "exists" and "is a folder"
    except (FileNotFoundError, NotADirectoryError):
        raise _NotFound(
            f"{p}: no such file; check the path (current folder: {Path.cwd()})") from None
    if stat.S_ISDIR(mode):
        raise InvalidFileError(f"{p}: is a folder, not a trial file; name a .c3d or .csv file")
    reader = _READERS.get(p.suffix.lower())
    if reader is None:
        raise UnsupportedFormatError(
            f"{p}: unknown file type '{p.suffix}'; gaitangles reads .c3d, Nexus .csv "
            "exports and .trc"
        )
    if reader is read_nexus_csv:
        return read_nexus_csv(p)
    if reader is read_trc:
        return read_trc(p)
    if engine == "ezc3d":
        return read_c3d(p, **kwargs)  # type: ignore[arg-type]
    from .c3d_fast import read_c3d_fast

    return read_c3d_fast(p, analogs=analogs, **kwargs)  # type: ignore[arg-type]


class _NotFound(InvalidFileError, FileNotFoundError):
    """The input file does not exist."""
