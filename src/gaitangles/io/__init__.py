"""Readers: one per format, behind :func:`read_trial`."""

from __future__ import annotations

import dataclasses
import os
import stat
from collections.abc import Collection
from pathlib import Path

from ..errors import InvalidFileError, UnsupportedFormatError, UnsupportedParameterError
from ..trial import Trial
from .c3d import read_c3d
from .nexus_csv import read_nexus_csv
from .opensim import read_trc

__all__ = ["read_trial", "read_c3d", "read_nexus_csv", "read_trc"]

def read_trial(
    path: str | os.PathLike[str],
    *,
    engine: str = "auto",
    analogs: bool = False,
    labels: Collection[str] | None = None,
    allow_truncated: bool = False,
    subject_prefix: str | None = None,
) -> Trial:
    """Read a Vicon trial (C3D, Nexus CSV export or TRC), chosen by the file's suffix.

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
        two share one set of layout checks, :mod:`gaitangles.io.c3d_format`). A CSV or
        TRC has one reader: only ``"auto"`` applies.
    analogs : bool
        Also read the analog channels and force platforms (``Trial.analogs``,
        ``Trial.force_plates``; needed by the kinetics). Both engines decode them, value
        for value the same (``tests/test_c3d_fast.py``); without it the fast reader leaves
        them empty (the ezc3d path always fills them). C3D only.
    labels : collection of str, optional
        The only points to keep (labels without the subject prefix; markers and stored
        outputs alike). The fast reader decodes only those; the other readers read the
        file and keep those.
    allow_truncated : bool
        Read a C3D shorter than its header declares, keeping the complete frames. C3D only.
    subject_prefix : str, optional
        In a C3D whose labels carry several subjects (``Pat01:LKNE``), the one to read.
        C3D only.

    Raises
    ------
    FileNotFoundError
        The file does not exist (a :class:`InvalidFileError` too).
    UnsupportedFormatError
        The suffix is none of ``.c3d``, ``.csv``, ``.trc``.
    UnsupportedParameterError
        An option that does not apply to the file's type (``subject_prefix`` with a Nexus
        CSV, ``analogs`` with a TRC...): refused rather than ignored; the message names it.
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
    suffix = p.suffix.lower()
    if suffix not in _KINDS:
        raise UnsupportedFormatError(
            f"{p}: unknown file type '{p.suffix}'; gaitangles reads .c3d, Nexus .csv "
            "exports and .trc"
        )
    if suffix != ".c3d":
        _refuse_c3d_options(p, _KINDS[suffix], engine=engine, analogs=analogs,
                            allow_truncated=allow_truncated, subject_prefix=subject_prefix)
        trial = read_nexus_csv(p) if suffix == ".csv" else read_trc(p)
        return trial if labels is None else _keep(trial, labels)
    if engine == "ezc3d":
        trial = read_c3d(p, allow_truncated=allow_truncated, subject_prefix=subject_prefix)
        return trial if labels is None else _keep(trial, labels)
    from .c3d_fast import read_c3d_fast

    return read_c3d_fast(p, labels=labels, allow_truncated=allow_truncated,
                         subject_prefix=subject_prefix, analogs=analogs)


_KINDS = {".c3d": "a C3D", ".csv": "a Nexus CSV", ".trc": "a TRC"}

#: why each C3D-only option does not apply to a CSV or TRC (the message's second half)
_WHY = {
    "engine": "has one reader: there is no C3D decoder to choose",
    "analogs": "is read without analog channels or force plates; read the trial's C3D "
               "for the kinetics",
    "allow_truncated": "declares no length to be short of (a C3D does)",
    "subject_prefix": "holds one subject: there is none to choose",
}


def _refuse_c3d_options(p: Path, kind: str, **given: object) -> None:
    """Raise for the first C3D-only option given a value other than its default."""
    defaults = {"engine": "auto", "analogs": False, "allow_truncated": False,
                "subject_prefix": None}
    for name, value in given.items():
        if value != defaults[name]:
            raise UnsupportedParameterError(
                f"{p}: {name}={value!r}: {kind} {_WHY[name]}")


def _keep(trial: Trial, labels: Collection[str]) -> Trial:
    """``trial`` with only the points named in ``labels`` (markers and outputs)."""
    keep = set(labels)
    return dataclasses.replace(
        trial,
        markers={k: v for k, v in trial.markers.items() if k in keep},
        outputs={k: v for k, v in trial.outputs.items() if k in keep},
        output_types={k: v for k, v in trial.output_types.items() if k in keep},
    )


class _NotFound(InvalidFileError, FileNotFoundError):
    """The input file does not exist."""
