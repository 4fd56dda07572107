"""Writers that never leave a half-written output: write a temporary file, then rename."""

from __future__ import annotations

import contextlib
import errno
import functools
import io
import math
import os
import re
import stat
import sys
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import IO

import numpy as np
from numpy.typing import NDArray

from ..errors import GaitAnglesError, OutputError, UnsupportedFormatError

__all__ = [
    "atomic_path", "temporary_beside", "replace_with", "check_output_path",
    "remove_stale_temporaries", "output_error",
    "write_table", "table_to_csv_text", "TABLE_SUFFIXES",
]

TABLE_SUFFIXES = (".csv", ".parquet")


@functools.lru_cache(maxsize=1)
def _umask() -> int:
    """The process umask, read once (reading it means setting it, which threads race on)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: Room kept for ``.NAME.<pid>.<random>.part<ext>`` within a 255-byte file name.
_TEMP_NAME_BYTES = 200
_TEMP_RE = re.compile(r"\.(?P<pid>\d+)\.[a-z0-9_]{8}\.part(?:\.[A-Za-z0-9]+)?$")


def _temp_stem(target: Path) -> str:
    """``.NAME`` shortened so that the temporary name fits the file system's limit."""
    name = target.name.encode("utf-8", "surrogateescape")[:_TEMP_NAME_BYTES]
    return "." + name.decode("utf-8", "ignore")


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):  # someone else's process: alive
        return True
    return True


def remove_stale_temporaries(target: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporary files an earlier, killed write of ``target`` left beside it.

    A temporary is named ``.NAME.<pid>.<random>.part``; one whose process no longer runs
    (killed with SIGKILL, power cut) can never be completed and is removed. Those of
    running processes (another write of the same output going on) are left alone.

    Returns
    -------
    list of Path
        The files removed.
    """
    target = Path(target)
    stem = _temp_stem(target)
    removed: list[Path] = []
    try:
        entries = list(os.scandir(target.parent))
    except OSError:
        return removed
    for entry in entries:
        name = entry.name
        if not name.startswith(stem + "."):
            continue
        m = _TEMP_RE.fullmatch(name[len(stem):])
        if m is None or _pid_alive(int(m.group("pid"))):
            continue
        try:
            os.unlink(entry.path)
            removed.append(Path(entry.path))
        except OSError:
            pass
    return removed


def _errno_of(exc: BaseException) -> int | None:
    code = getattr(exc, "errno", None)
    if isinstance(code, int):
        return code
    m = re.search(r"\[Errno (\d+)\]", str(exc))  # pyarrow puts it in the text only
    return int(m.group(1)) if m else None


def _folder_is_dir(folder: Path) -> bool:
    try:
        return folder.is_dir()
    except OSError:
        return False


def output_error(target: Path, exc: BaseException) -> OutputError:
    """The error for an output that could not be written: the user's path and the fix."""
    code = _errno_of(exc)
    folder = target.parent if str(target.parent) else Path(".")
    if code in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
        why = ("the disk is full (no space left while writing it); free some space or "
               "write the output to another disk")
    elif code == errno.EROFS:
        why = f"the folder {folder} is on a read-only disk; write the output to another folder"
    elif code in (errno.EACCES, errno.EPERM) and _folder_is_dir(folder):
        why = (f"the folder {folder} cannot be written (permission denied); write the "
               "output to a folder you can write to")
    elif code == errno.ENAMETOOLONG:
        why = "the file name is too long for this file system; choose a shorter name"
    elif code == errno.EISDIR:
        why = "is a folder; give a file name for the output"
    elif code == errno.ENOTDIR or (code == errno.ENOENT and not _folder_is_dir(folder)):
        why = (f"the folder {folder} cannot be created (a part of it is a file, not a "
               "folder); choose another output path")
    elif code == errno.ENOENT:
        why = (f"the folder {folder} does not take new files (a system folder?); write the "
               "output to another folder")
    else:
        detail = getattr(exc, "strerror", None) or str(exc)
        detail = re.sub(r"\S*\.part\S*", "", detail).strip(" :'") or type(exc).__name__
        why = f"cannot be written ({detail}); choose another output path"
    try:
        kept = " (an earlier file of that name is unchanged)" if target.exists() else ""
    except OSError:
        kept = ""
    return OutputError(f"{target}: {why}{kept}")


def check_output_path(path: str | os.PathLike[str]) -> Path:
    """Check that ``path`` can be written as an output, before any work is done.

    Refused (:class:`~gaitangles.errors.OutputError`):

    * a folder, or an existing entry that is not a regular file (a device, a pipe: the
      rename would replace it);
    * an existing file that is write-protected: its owner has no write permission
      (``chmod 444``; checked on the mode bits, so that it holds for root too, whom the
      operating system lets write anything) or the current user may not write it;
    * a path whose folder is a file, or a folder that cannot be written.

    Returns
    -------
    Path
        Where the file will be written: ``path`` with a symbolic link as its last part
        followed (the link is kept, the file it points to is replaced).
    """
    try:
        return _check_output_path(Path(path))
    except OutputError:
        raise
    except OSError as exc:  # a name too long, a folder that cannot be looked into
        raise output_error(Path(path), exc) from None


def _check_output_path(path: Path) -> Path:
    target = path
    if target.is_symlink():
        target = Path(os.path.realpath(target))
    if target.is_dir():
        raise OutputError(
            f"{path}: is a folder; give the name of a file for the output (for example a "
            "new file inside that folder)"
        )
    folder = target.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if folder.exists() and not folder.is_dir():
        raise OutputError(
            f"{path}: cannot be created: {folder} is a file, not a folder; choose another "
            "output path"
        )
    if folder.is_dir() and _read_only(folder):
        raise OutputError(
            f"{path}: the folder {folder} is on a read-only disk; write the output to "
            "another folder"
        )
    if target.exists():
        st = target.stat()
        if not stat.S_ISREG(st.st_mode):
            raise OutputError(
                f"{path}: is not a regular file (a device or pipe); give a file name for "
                "the output (without -o the table goes to the screen)"
            )
        if not st.st_mode & stat.S_IWUSR:
            raise OutputError(
                f"{path}: the existing file is write-protected (mode "
                f"{stat.S_IMODE(st.st_mode):03o}) and is not replaced; make it writable "
                f"(chmod u+w {path}) or choose another name"
            )
        if not os.access(target, os.W_OK):
            raise OutputError(
                f"{path}: the existing file belongs to someone else and you may not write "
                "it; choose another name"
            )
    if folder.is_dir() and not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(
            f"{path}: the folder {folder} cannot be written (permission denied); write the "
            "output to a folder you can write to"
        )
    return target


def _read_only(folder: Path) -> bool:
    """Whether ``folder`` is on a file system mounted read-only."""
    try:
        return bool(os.statvfs(folder).f_flag & os.ST_RDONLY)
    except (OSError, AttributeError):
        return False


def temporary_beside(
    target: str | os.PathLike[str], *, suffix: str = "", remove_stale: bool = True
) -> Path:
    """Create the empty temporary file a write of ``target`` goes to; return its path.

    Named ``.NAME.<pid>.<random>.part`` + ``suffix`` in ``target``'s folder (which must
    exist), so that readers of the folder skip it (a dot file) and a later write of
    ``target`` removes it if its process died (:func:`remove_stale_temporaries`, run
    here first unless ``remove_stale`` is false: the batch clears its dataset's once per
    run). Raises the plain :class:`OSError` of the file system; the caller names the
    output (:func:`atomic_path` does). Finish with :func:`replace_with`.
    """
    target = Path(target)
    if remove_stale:
        remove_stale_temporaries(target)
    fd, tmp = tempfile.mkstemp(
        prefix=f"{_temp_stem(target)}.{os.getpid()}.", suffix=".part" + suffix,
        dir=target.parent,
    )
    os.close(fd)
    return Path(tmp)


def replace_with(tmp: str | os.PathLike[str], target: str | os.PathLike[str]) -> None:
    """Rename a complete temporary of :func:`temporary_beside` onto ``target`` (atomic).

    The file gets the permissions a plain ``open()`` would have given it (mkstemp creates
    0600). Raises the plain :class:`OSError`; the temporary is left for the caller.
    """
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, target)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], *, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success.

    An existing ``path`` is replaced atomically once the new file is complete and is left
    untouched when the block raises. This is the one implementation of "write to a
    temporary, then rename" that every writer of gaitangles uses (the batch dataset stages
    its parts with the same two steps, :func:`temporary_beside` and :func:`replace_with`,
    and renames them later, in order).

    * ``path`` is checked first (:func:`check_output_path`): a folder, a write-protected
      file, a folder that cannot be written are refused, naming ``path``;
    * the temporary is ``.NAME.<pid>.<random>.part`` + ``suffix`` (``suffix=".c3d"`` for
      writers that want an extension); temporaries of earlier writes of ``path`` whose
      process is dead (SIGKILL) are removed, so they do not pile up;
    * any :class:`OSError` while writing (disk full, read-only disk) is raised as
      :class:`~gaitangles.errors.OutputError` naming ``path`` and the fix, never the
      temporary name; errors of gaitangles itself pass through unchanged.
    """
    user = Path(path)
    target = check_output_path(user)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp_path = temporary_beside(target, suffix=suffix)
    except OSError as exc:
        raise output_error(user, exc) from None
    try:
        try:
            yield tmp_path
            replace_with(tmp_path, target)
        except GaitAnglesError:
            raise
        except OSError as exc:
            raise output_error(user, exc) from None
    finally:
        with contextlib.suppress(OSError):
            tmp_path.unlink(missing_ok=True)


def _format_column(values: NDArray[np.generic]) -> list[str]:
    if np.issubdtype(values.dtype, np.integer):
        return [str(int(v)) for v in values]
    if values.dtype.kind in "OUS":
        return [str(v) for v in values]
    # "%.9g" per value; plain Python formatting is faster than numpy.char for these
    # sizes and spares the CLI importing numpy.char
    floats = values.astype(np.float64).tolist()
    return [format(v, ".9g") if math.isfinite(v) else "" for v in floats]


def table_to_csv_text(columns: Mapping[str, Sequence[object] | NDArray[np.generic]]) -> str:
    """CSV text of a column table; NaN becomes an empty cell."""
    names = list(columns)
    cols = [_format_column(np.asarray(columns[k])) for k in names]
    buf = io.StringIO()
    buf.write(",".join(names) + "\n")
    for row in zip(*cols, strict=True):
        buf.write(",".join(row) + "\n")
    return buf.getvalue()


def write_table(
    columns: Mapping[str, Sequence[object] | NDArray[np.generic]],
    path: str | os.PathLike[str] | None,
    stream: IO[str] | None = None,
) -> None:
    """Write a column table as CSV or Parquet (by suffix), atomically.

    Parameters
    ----------
    columns : mapping of str to array, each shape (n,)
    path : path-like or None
        ``.csv`` or ``.parquet``; ``None`` writes CSV to ``stream`` (default stdout).
    """
    if path is None:
        (stream or sys.stdout).write(table_to_csv_text(columns))
        return
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in TABLE_SUFFIXES:
        raise UnsupportedFormatError(
            f"{p}: cannot write '{p.suffix}' tables; use a .csv or .parquet output name"
        )
    with atomic_path(p) as tmp:
        if suffix == ".csv":
            tmp.write_text(table_to_csv_text(columns), encoding="utf-8")
        else:
            from .._optional import require

            pa = require("pyarrow", f"writing {p.name} (Parquet)")
            import pyarrow.parquet as pq

            table = pa.table({k: np.asarray(v) for k, v in columns.items()})
            pq.write_table(table, tmp)
