"""Batch processing of a whole archive into a Parquet dataset.

Layout of ``DATASET_DIR`` (see ``docs/performance.md`` for the figures)::

    DATASET_DIR/frames/part-<key>.parquet   one row per trial and frame: trial, frame,
                                            time, the 18 angle columns (+ pelvis and foot
                                            progression with the nexus definition)
    DATASET_DIR/cycles/part-<key>.parquet   with cycles=True: the normalised cycles
    DATASET_DIR/gait_params/part-<key>.parquet  with gait_params=True: trial, side, cycle,
                                            parameter, value, unit (every complete cycle)
    DATASET_DIR/trials/part-<key>.parquet   one row per trial: trial, subject, rate, frames,
                                            software, n_events, definition, static
    DATASET_DIR/kinetics/part-<key>.parquet  with kinetics=True: trial, frame, time and the
                                            pinned columns of ``gaitangles kinetics``
    DATASET_DIR/errors.csv                  path, error_type, message of each failure
    DATASET_DIR/dataset.json                the root the trial names are relative to
    DATASET_DIR/files.json                  size and modification time of each trial file
                                            written (a changed file is computed again)
    DATASET_DIR/bad-parts/                  damaged or duplicate parts found when resuming

Trials are grouped into chunks (a few to a few hundred trials, by file size); each chunk
is one task of a pool of worker processes (:class:`_Pool`) or of a Dask cluster, which
computes it and writes its Parquet file(s) under temporary names the readers ignore.
Only the driver (the process that runs :func:`run_batch`, holding an exclusive lock on
the dataset folder) renames them into place, so a killed run leaves only complete parts
and a worker left over from it can never add one. Every part records in its footer the
trials it holds; a re-run checks the parts (a damaged or duplicate one is set aside in
``bad-parts/`` and its trials redone) and skips the trials they hold, so it resumes
after a kill and never writes a trial twice. ``dataset.json`` records the folder the
trial names are relative to. A worker that dies (segfault, bus error, killed) fails the
trial it was on; the others go on. Failed trials are retried on every run.

The readers: ``pandas.read_parquet(DATASET_DIR / "frames")`` and DuckDB
``SELECT ... FROM 'DATASET_DIR/frames/*.parquet'``.
"""

from __future__ import annotations

import csv
import dataclasses
import glob
import hashlib
import io
import json
import os
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, TypeVar, cast

import numpy as np
from numpy.typing import NDArray

from .angles import ANGLE_COLUMNS
from .errors import (
    BadPartWarning,
    DatasetBusyError,
    DatasetMismatchError,
    GaitAnglesError,
    GapWarning,
    InputListWarning,
    KineticsWarning,
    MissingDependencyError,
    OutputWriteError,
    SchedulerUnreachableError,
    WorkerDiedError,
)

__all__ = [
    "BatchResult",
    "TrialOutcome",
    "collect_trials",
    "frame_columns",
    "plan_chunks",
    "process_chunk",
    "run_batch",
    "done_trials",
]

#: Suffixes of the trial files a folder or pattern contributes.
TRIAL_SUFFIXES = (".c3d", ".csv", ".trc")
#: Key in each Parquet part's metadata listing the trials it holds (JSON).
META_TRIALS = b"gaitangles.trials"
META_DEFINITION = b"gaitangles.definition"
META_CYCLES = b"gaitangles.cycles"
META_GAIT_PARAMS = b"gaitangles.gait_params"
#: Key holding the number of rows the part was written with (a check when resuming).
META_ROWS = b"gaitangles.rows"
#: A chunk holds at most this many trials and about this many input bytes.
CHUNK_TRIALS = 256
CHUNK_BYTES = 64 * 2**20
#: The fixed cost of one trial (open, parameters, angles' per-call overheads), expressed
#: in bytes of a long trial's data, for balancing chunks (measured: ~3 ms ~ 1.5 MB).
TRIAL_COST_BYTES = 2**20
#: Key of a part holding one frame range of a split trial: ``{"start", "stop", "frames"}``.
META_RANGE = b"gaitangles.range"
#: Key of a part recording the options that change its numbers beyond the definition
#: (gap filling, filter, the kinetics' body mass, the sessions' model; JSON, absent when
#: none was given), so that a resumed run with other options cannot mix two kinds of trial.
META_OPTIONS = b"gaitangles.options"
#: A trial larger than this (or than a chunk's share of the work) is split into frame
#: ranges computed as separate tasks (when every output is a function of each frame
#: alone); pieces are never smaller than PIECE_MIN_BYTES, nor more than MAX_PIECES.
PIECE_MIN_BYTES = 8 * 2**20
#: Work (bytes, as :data:`TRIAL_COST_BYTES` counts it) below which chunks are not cut to
#: spread the trials over the workers, unless a worker would get fewer than 2: a chunk
#: costs about 1.5 short trials of its own (two Parquet parts, the chunk's angle call),
#: so 20 chunks of 1-4 trials took 1.42x the CPU time of the same trials in 2 chunks
#: (``benchmarks/bench_batch.py --chunks``; 7 chunks at this floor: 1.08x)
MIN_CHUNK_BYTES = 16 * 2**20
MAX_PIECES = 64
#: The file in the dataset folder recording the root the trial names are relative to.
DATASET_META = "dataset.json"
#: Where damaged or duplicate parts are moved to (outside the tables' folders).
BAD_PARTS = "bad-parts"
#: The file in the dataset folder recording each written trial's file size and
#: modification time, so that a re-run finds the trials whose file changed since.
FILES_META = "files.json"


@dataclasses.dataclass(frozen=True)
class TrialOutcome:
    """What happened to one trial.

    ``status`` is ``"ok"`` or ``"failed"``; ``n_frames`` the rows written, ``n_gap_frames``
    those where some of the 18 angles is NaN (missing markers); for a failure
    ``error_type`` and a one-line ``message``; ``warnings`` the warning messages raised
    while computing it; ``kinetic_warnings`` those of them that are the kinetics' own
    (``KineticsWarning``: plates left out, saturation, frames left empty, stairs), which
    ``gaitangles batch --kinetics`` prints per trial.
    """

    trial: str
    path: str
    status: str
    n_frames: int = 0
    n_gap_frames: int = 0
    n_cycles: int = 0
    error_type: str = ""
    message: str = ""
    warnings: tuple[str, ...] = ()
    kinetic_warnings: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class BatchResult:
    """Summary of a batch run (``outcomes`` covers the trials processed in this run)."""

    out_dir: Path
    root: Path
    outcomes: tuple[TrialOutcome, ...]
    skipped: int

    @property
    def failed(self) -> tuple[TrialOutcome, ...]:
        return tuple(o for o in self.outcomes if o.status != "ok")

    @property
    def n_done(self) -> int:
        return sum(o.status == "ok" for o in self.outcomes)

    @property
    def n_frames(self) -> int:
        return sum(o.n_frames for o in self.outcomes)


# --------------------------------------------------------------------------- inputs
def _is_pattern(text: str) -> bool:
    return any(c in text for c in "*?[")


def collect_trials(
    inputs: Sequence[str | os.PathLike[str]], exclude: Path | None = None
) -> tuple[list[Path], Path]:
    """The trial files named by files, folders (searched recursively) and glob patterns.

    Parameters
    ----------
    inputs : sequence of path-like or str
        Files (any suffix: a wrong one is reported as that trial's failure), folders
        (their ``.c3d`` / ``.csv`` files, recursively, except those of a batch dataset
        inside them: a folder whose ``dataset.json`` records a root, and the macOS
        AppleDouble ``._NAME`` files a copy from a Mac leaves, with a warning) and patterns
        (``data/**/*.c3d``).
    exclude : Path, optional
        A folder whose files are never taken (the output dataset).

    Returns
    -------
    files : list of Path
        Absolute, sorted, without duplicates: a file reached through a symbolic link
        inside a folder as well as under its own name (or through another link) is taken
        once, with a :class:`InputListWarning` (hard links: warned about, kept).
    root : Path
        The common folder of the inputs: folders count themselves, files and pattern
        matches their parent folder. Trial names are relative to it.

    Raises
    ------
    FileNotFoundError
        An input is neither a file, nor a folder, nor a pattern matching something.
    """
    files: set[Path] = set()
    roots: list[Path] = []
    ex = exclude.resolve() if exclude is not None else None
    in_dataset: dict[Path, bool] = {}
    apple: list[Path] = []  # macOS metadata beside each file copied from a Mac

    def keep(p: Path) -> bool:
        return ex is None or not p.is_relative_to(ex)

    for item in inputs:
        text = os.fspath(item)
        p = Path(text)
        if p.is_dir():
            base = p.resolve()
            if ex is not None and base.is_relative_to(ex):
                raise _NoInput(f"{text}: is the output dataset folder {exclude} or inside it, "
                               "whose files are never read as trials; write the dataset to "
                               "another folder (it may be inside this one)")
            roots.append(base)
            found: list[Path] = []
            datasets: list[Path] = []
            for f in base.rglob("*"):
                if f.name == DATASET_META:
                    datasets.append(f.parent)
                elif f.suffix.lower() in TRIAL_SUFFIXES and f.is_file():
                    if not keep(f):
                        _refuse_trial_in_output(f, ex)
                    elif f.name.startswith("._") and _apple_double(f):
                        apple.append(f)
                    else:
                        found.append(f)
            # an earlier batch's dataset inside the folder: its errors.csv is no trial
            datasets = [d for d in datasets if _is_dataset(d)]
            files.update(f for f in found
                         if not any(f.is_relative_to(d) for d in datasets))
        elif p.is_file():
            f = p.resolve()
            roots.append(f.parent)
            files.add(f)
        elif _is_pattern(text):
            matches = [Path(m).resolve() for m in glob.glob(text, recursive=True)]
            matches = [m for m in matches if m.is_file()]
            for m in matches:
                if not keep(m) and m.suffix.lower() in TRIAL_SUFFIXES:
                    _refuse_trial_in_output(m, ex)
            matches = [m for m in matches if keep(m)]
            outside = [m for m in matches if not _in_dataset(m, in_dataset)]
            if matches and not outside:
                raise _NoInput(f"{text}: matches only files of batch datasets (folders "
                               f"holding {DATASET_META}, e.g. {matches[0].parent}), which "
                               "are never read as trials; give a pattern matching trials")
            matches = outside
            if not matches:
                raise _NoInput(f"{text}: no file matches this pattern; check the quotes and "
                               "the folder")
            for m in matches:
                roots.append(m.parent)
                files.add(m)
        else:
            raise _NoInput(f"{text}: no such file or folder; check the path (current folder: "
                           f"{Path.cwd()})")
    if not files:
        raise _NoInput(
            f"no .c3d, .csv or .trc trial found in {', '.join(os.fspath(i) for i in inputs)}; "
            "name trial files, folders holding them, or a pattern such as 'data/**/*.c3d'"
        )
    if apple:
        warnings.warn(InputListWarning(
            f"{len(apple)} macOS metadata file(s) left out (AppleDouble '._NAME' files that "
            f"a copy from a Mac leaves beside each file; first: {min(apple)}); they hold no "
            "trial"), stacklevel=2)
    root = Path(os.path.commonpath([str(r) for r in roots]))
    return _once(sorted(files)), root


#: What a dataset folder holds (:mod:`gaitangles.batch`, :mod:`gaitangles.sessions`).
_DATASET_PARTS = ("frames", "cycles", "gait_params", "trials", "kinetics", "sessions",
                  BAD_PARTS)


def _refuse_trial_in_output(f: Path, out: Path | None) -> None:
    """A trial file of an input folder inside the output folder: it would be left out
    as the dataset's own file, silently (``batch data -o data/session2``)."""
    if out is None:
        return
    rel = f.relative_to(out).parts
    if (len(rel) == 1 and rel[0] == "errors.csv") or (len(rel) > 1 and rel[0] in
                                                      _DATASET_PARTS):
        return
    raise _NoInput(f"{f}: a trial file inside the output folder {out}, whose files are "
                   "not read as trials (it would be left out of the dataset); write the "
                   "dataset to a new folder")


def _apple_double(f: Path) -> bool:
    """Whether ``f`` is a macOS AppleDouble file (magic 0x00051607): metadata, no trial."""
    try:
        with open(f, "rb") as fh:
            return fh.read(4) == b"\x00\x05\x16\x07"
    except OSError:
        return False


def _once(files: list[Path]) -> list[Path]:
    """``files`` (sorted) with each file reached through a symbolic link once.

    A symbolic link to a file that is also taken (under its own name, or through another
    link) is left out, with a :class:`InputListWarning` naming both. Hard links
    (several names of one file, none of them a link to another) stay separate trials, as
    copies would: nothing tells which name is the file's, and archives of hard-linked
    copies are a deliberate way to test at scale; one warning counts them.
    """
    seen: dict[tuple[int, int], list[Path]] = {}
    for f in files:
        try:
            st = f.stat()
        except OSError:  # gone or unreadable: that trial's failure, reported later
            continue
        seen.setdefault((st.st_dev, st.st_ino), []).append(f)
    drop: set[Path] = set()
    hard: list[list[Path]] = []
    for names in seen.values():
        if len(names) < 2:
            continue
        links = [f for f in names if f.is_symlink()]
        plain = [f for f in names if not f.is_symlink()]
        kept = plain or links[:1]
        gone = [f for f in links if f not in kept]
        if gone:
            drop.update(gone)
            warnings.warn(InputListWarning(
                f"{', '.join(map(str, gone))}: a symbolic link to {kept[0]}, which is also "
                f"an input; computed once, as {kept[0]}"), stacklevel=3)
        if len(kept) > 1:
            hard.append(kept)
    if hard:
        warnings.warn(InputListWarning(
            f"{sum(len(k) - 1 for k in hard)} file(s) are hard links of other inputs (first: "
            f"{hard[0][1]} is {hard[0][0]}); each name is written as its own trial: leave "
            "the copies out of the inputs if they are not other trials"), stacklevel=3)
    return [f for f in files if f not in drop]


def _is_dataset(folder: Path) -> bool:
    """Whether ``folder`` is a batch dataset (its ``dataset.json`` records a root)."""
    try:
        meta = json.loads((folder / DATASET_META).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(meta, dict) and "root" in meta


def _in_dataset(f: Path, cache: dict[Path, bool]) -> bool:
    """Whether a pattern's match lies inside a batch dataset (:func:`_is_dataset`)."""
    for d in f.parents:
        if d not in cache:
            cache[d] = _is_dataset(d)
        if cache[d]:
            return True
    return False


class _NoInput(GaitAnglesError, FileNotFoundError):
    """An input names nothing."""


def trial_name(path: Path, root: Path) -> str:
    """The ``trial`` column: the path relative to the root, with ``/`` (bytes of a name
    that are not UTF-8 as ``\\xNN``: :func:`gaitangles.trial.display_text`)."""
    from .trial import display_text

    return display_text(path.relative_to(root).as_posix())


# --------------------------------------------------------------------------- tables
def frame_columns(definition: str) -> list[str]:
    """Columns of the frame table, in order (fixed per definition: its families'
    columns, :mod:`gaitangles.registry`)."""
    from .registry import get_definition

    return ["trial", "frame", "time", *get_definition(definition).frame_columns()]


def cycle_columns(definition: str) -> list[str]:
    """Columns of the cycle table, in order (fixed per definition)."""
    from .registry import get_definition

    return ["trial", "side", "cycle", "percent", *get_definition(definition).cycle_columns(),
            "foot_off", "start_frame", "end_frame", "gaps"]


def _markers_needed(definition: str) -> set[str] | None:
    """Point labels the definition reads (None: all of them)."""
    from .registry import get_definition

    d = get_definition(definition)
    return None if d.bones else set(d.markers)


def _read(path: Path, definition: str, engine: str, gait_params: bool = False,
          kinetics: bool = False, every_label: bool = False) -> Any:
    from .io import read_trial

    if engine == "fast" and not kinetics and path.suffix.lower() == ".c3d":
        labels = None if every_label else _markers_needed(definition)
        if gait_params and labels is not None:
            labels = labels | {"LTOE", "RTOE"}
        return read_trial(path, engine="fast", labels=labels)
    # the kinetics need the analog channels: read_trial(analogs=True) decodes them (fast
    # reader for engine 'auto', ezc3d for 'ezc3d')
    c3d = path.suffix.lower() == ".c3d"  # a CSV or TRC has one reader: no engine to choose
    return read_trial(path, engine="auto" if engine == "fast" or not c3d else engine,
                      analogs=kinetics and c3d)  # a CSV's missing plates: the kinetics say


def _preprocess(trial: Any, fill_gaps: int | None, filter_spec: str | None,
                kinetics: bool = False) -> Any:
    """Fill gaps up to ``fill_gaps`` frames, then filter, every labelled marker read
    (batch computes from the stored markers, virtual ones included). With ``kinetics``,
    a Butterworth filter also filters the force plates' analog channels at the same
    cut-off, as ``gaitangles kinetics --filter butterworth:HZ`` does; a Woltring filter
    smooths the markers only, and says so."""
    from .preprocess import fill_trial, filter_trial, parse_filter

    labels = [k for k in trial.markers if not k.startswith("*")]
    if fill_gaps is not None:
        trial, report = fill_trial(trial, max_gap=fill_gaps, labels=labels)
        if report:
            warnings.warn(GapWarning(
                f"{trial.source}: filled {sum(r.filled for r in report)} of {len(report)} "
                f"marker gaps (fill_gaps={fill_gaps})"), stacklevel=2)
    if filter_spec is not None:
        spec = parse_filter(filter_spec)
        trial = filter_trial(trial, spec, labels=labels)
        if kinetics and trial.force_plates:
            from .preprocess.filters import filter_force_plates, force_filter_of

            forces = force_filter_of(spec)
            if forces is not None:
                trial = filter_force_plates(trial, forces.value)
            else:
                from .kinetics import KineticsWarning

                warnings.warn(KineticsWarning(
                    f"{trial.source}: filter={filter_spec!r} smooths the markers only; the "
                    "force plates are not filtered (a Butterworth filter filters both)"),
                    stacklevel=2)
    return trial


def trial_tables(
    path: Path, name: str, definition: str, cycles: bool, engine: str
) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """Frame table (and cycle table) of one trial, columns as :func:`frame_columns`."""
    from .pipeline import compute_angles

    trial = _read(path, definition, engine)
    angles = compute_angles(trial, definition)
    return tables_from_angles(trial, angles, name, definition, cycles)


def tables_from_angles(
    trial: Any, angles: Any, name: str, definition: str, cycles: bool,
    columns: tuple[list[str], list[str]] | None = None,
) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """The frame table (and cycle table) of a trial whose angles are computed.

    ``columns``: ``(frame_columns(definition), cycle_columns(definition))`` when the
    caller has them (a chunk asks once, not per trial).
    """
    from .pipeline import angle_table, warn_seed_torsion

    frame_cols, cycle_cols = columns if columns is not None else (
        frame_columns(definition), cycle_columns(definition) if cycles else [])
    warn_seed_torsion(trial, definition)  # recorded in the trial's outcome
    table = angle_table(trial, angles)
    n = trial.n_frames
    frames: dict[str, Any] = {"trial": name}
    for col in frame_cols[1:]:
        frames[col] = table[col] if col in table else np.full(n, np.nan)
    cyc: dict[str, Any] | None = None
    if cycles:
        from .cycles import cycle_table, gait_cycles
        from .events import trial_events

        ct = cycle_table(trial, angles, gait_cycles(trial_events(trial), name=name))
        rows = len(ct["cycle"])
        cyc = {"trial": name}
        for col in cycle_cols[1:]:
            cyc[col] = ct[col] if col in ct else np.full(rows, np.nan)
    return frames, cyc


def _gap_frames(tables: Sequence[dict[str, Any]]) -> list[int]:
    """Per frame table, how many of its rows have a missing angle (any of
    :data:`~gaitangles.angles.ANGLE_COLUMNS` NaN): one pass over the chunk's rows."""
    if not tables:
        return []
    bounds = np.cumsum([0, *(len(t["frame"]) for t in tables)])
    gap = np.zeros(int(bounds[-1]), dtype=bool)
    for col in ANGLE_COLUMNS:
        gap |= np.isnan(np.concatenate([t[col] for t in tables]))
    seen = np.concatenate([[0], np.cumsum(gap)])
    return (seen[bounds[1:]] - seen[bounds[:-1]]).tolist()


def _arrow_strings(values: Sequence[str]) -> Any:
    """A pyarrow string array from Python strings, built from buffers."""
    import pyarrow as pa

    encoded = [v.encode("utf-8") for v in values]
    offsets = np.zeros(len(encoded) + 1, dtype=np.int32)
    np.cumsum([len(e) for e in encoded], out=offsets[1:])
    return pa.Array.from_buffers(pa.string(), len(encoded),
                                 [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(encoded))])


def _arrow_column(data: NDArray[Any]) -> Any:
    """A pyarrow array of a numpy column; NaN becomes null (a missing angle).

    Built from the numpy buffers (no copy for numbers): ``pa.array(ndarray)`` imports
    pandas when it is installed, 0.2-0.3 s paid again in every worker process.
    """
    import pyarrow as pa

    kinds = {"f8": pa.float64(), "f4": pa.float32(), "i8": pa.int64(), "i4": pa.int32(),
             "i2": pa.int16(), "u1": pa.uint8()}
    if data.dtype == object or data.dtype.kind == "U":
        return _arrow_strings([str(v) for v in data.tolist()])
    n = len(data)
    if data.dtype.kind == "b":
        bits = np.packbits(np.ascontiguousarray(data, dtype=bool), bitorder="little")
        return pa.Array.from_buffers(pa.bool_(), n, [None, pa.py_buffer(bits)])
    key = f"{data.dtype.kind}{data.dtype.itemsize}"
    if key not in kinds:
        return pa.array(data)
    data = np.ascontiguousarray(data, dtype=data.dtype.newbyteorder("="))
    validity = None
    nulls = 0
    if data.dtype.kind == "f":
        missing = np.isnan(data)
        nulls = int(missing.sum())
        if nulls:
            validity = pa.py_buffer(np.packbits(~missing, bitorder="little"))
    return pa.Array.from_buffers(kinds[key], n, [validity, pa.py_buffer(data)],
                                 null_count=nulls)


#: The type of a column of a part whose chunk gave no row (e.g. no trial of it had
#: kinetics), so that every part of a table has one schema; other columns are float64.
_EMPTY_TYPES: dict[str, Any] = {
    "frame": np.int64, "cycle": np.int64, "percent": np.int64, "start_frame": np.int64,
    "end_frame": np.int64, "gaps": np.bool_, "side": object, "parameter": object,
    "unit": object}


def _to_arrow(tables: list[dict[str, Any]], columns: list[str], definition: str,
              trials: list[str], cycles: bool, gait_params: bool = False,
              extra_meta: dict[bytes, bytes] | None = None) -> Any:
    import pyarrow as pa

    arrays = {}
    lengths = [len(t[columns[1]]) for t in tables]
    # the trial name repeated on every row, built in Arrow (no Python object per row)
    index = _arrow_column(np.repeat(np.arange(len(tables), dtype=np.int32), lengths))
    names = _arrow_strings([t["trial"] for t in tables])
    arrays["trial"] = pa.DictionaryArray.from_arrays(index, names).cast(pa.string())
    for col in columns[1:]:
        parts = [np.asarray(t[col]) for t in tables]
        data = (parts[0] if len(parts) == 1 else np.concatenate(parts) if parts
                else np.zeros(0, dtype=_EMPTY_TYPES.get(col, np.float64)))
        arrays[col] = _arrow_column(data)
    meta = {META_TRIALS: json.dumps(trials).encode(), META_DEFINITION: definition.encode(),
            META_CYCLES: b"1" if cycles else b"0", META_ROWS: str(sum(lengths)).encode(),
            META_GAIT_PARAMS: b"1" if gait_params else b"0", **(extra_meta or {})}
    return pa.table(arrays).replace_schema_metadata(meta)


# --------------------------------------------------------------------------- writing
def _write_failure(path: Path, exc: BaseException) -> OutputWriteError:
    """A one-line error naming the output and a fix, from an OSError while writing it."""
    import errno as errno_mod
    import re

    code = getattr(exc, "errno", None)
    text = str(exc)
    if code is None:  # pyarrow's OSError carries the errno in its text only
        m = re.search(r"errno (\d+)", text, re.IGNORECASE)
        code = int(m.group(1)) if m else None
    if code in (errno_mod.ENOSPC, errno_mod.EDQUOT):
        why, fix = "the disk is full", "free space on that disk, or write the dataset elsewhere"
    elif code in (errno_mod.EROFS, errno_mod.EACCES, errno_mod.EPERM):
        why = ("the folder is read-only" if code == errno_mod.EROFS
               else "no permission to write there")
        fix = "write the dataset to a folder you can write to"
    else:
        why = getattr(exc, "strerror", None) or _one_line(exc)
        fix = "check the disk and the folder, then run the batch again (it resumes)"
    err = OutputWriteError(f"{path}: cannot write ({why}); {fix}")
    err.errno = code  # type: ignore[misc]
    return err


def _remove(path: Path) -> None:
    """Remove a temporary file if it is there (on a read-only disk it cannot be)."""
    try:
        path.unlink(missing_ok=True)
    except OSError:
        pass


#: How the parts are written (``pyarrow.parquet.write_table`` keywords), measured on a
#: 10^6-frame frame table (``benchmarks/bench_long.py --parquet``): the float64 angles do
#: not compress (LZ4 saved 5 % of the size, for 20-30 % more write time), dictionary
#: encoding pays only on the trial name, min/max statistics only on the columns a reader
#: filters on (trial, frame), and larger write batches cut per-batch overhead. Values
#: are stored as computed (float64): float32 would halve the files but change them.
PARQUET_OPTIONS: dict[str, Any] = {
    "compression": "none",
    "use_dictionary": ["trial"],
    "write_statistics": ["trial", "frame"],
    "write_batch_size": 65536,
}


def _stage_part(table: Any, path: Path) -> Path:
    """Write a Parquet part under a temporary name the readers ignore; return that name.

    The temporary of :func:`gaitangles.io.writers.temporary_beside` (a dot file), renamed
    by :func:`_commit` once the chunk's parts are all staged.
    """
    import pyarrow.parquet as pq

    from .io.writers import temporary_beside

    tmp: Path | None = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = temporary_beside(path, remove_stale=False)  # _cleanup_partial did
        pq.write_table(table, tmp, **PARQUET_OPTIONS)
    except OSError as exc:
        if tmp is not None:
            _remove(tmp)
        raise _write_failure(path, exc) from exc
    except BaseException:
        if tmp is not None:
            _remove(tmp)
        raise
    return tmp


def _write_part(table: Any, path: Path) -> None:
    """Stage a Parquet table and rename it into place (a table outside the chunks)."""
    _commit([(str(_stage_part(table, path)), str(path))])


def _commit(staged: Sequence[tuple[str, str]]) -> None:
    """Rename staged parts onto their names (cycles first: a frames part means done).

    Only the process that holds the dataset's lock (the driver of the run) commits, so a
    worker left over from a killed run can never add a part behind a new run's back.
    """
    from .io.writers import replace_with

    for tmp, final in staged:
        try:
            replace_with(tmp, final)
        except OSError as exc:
            _remove(Path(tmp))
            raise _write_failure(Path(final), exc) from exc


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


# --------------------------------------------------------------------------- one chunk
#: Test hook, never set in normal use. When this environment variable is ``1`` in the
#: process that runs the batch, a worker given a file whose name contains
#: ``@crash-SIGSEGV`` (or another signal name) sends itself that signal, ``@crash-SIGBUS``
#: reads a memory map whose file was truncated (a real bus error), and ``@sleep`` sleeps
#: for a minute, so that the tests can kill and crash real workers.
TEST_HOOK_ENV = "GAITANGLES_BATCH_TEST_HOOK"


def _test_hook(path: str) -> None:  # pragma: no cover - runs in workers that die
    import signal
    import time

    name = Path(path).name
    if "@sleep" in name:
        time.sleep(60)
    if "@crash-SIGBUS" in name:
        import mmap
        import tempfile

        fd, tmp = tempfile.mkstemp()
        os.write(fd, b"\0" * 8192)
        mm = mmap.mmap(fd, 8192, access=mmap.ACCESS_READ)
        os.unlink(tmp)
        os.ftruncate(fd, 0)
        mm[4096]  # the page is gone: SIGBUS
    elif "@crash-" in name:
        sig = name.split("@crash-", 1)[1].split(".")[0].split("@")[0]
        os.kill(os.getpid(), getattr(signal, sig))
        time.sleep(5)


def _without_collection(fn: _F) -> _F:
    """Run ``fn`` with Python's cyclic garbage collector paused (restored after).

    Reading a trial allocates a few thousand small container objects (the parameter
    walk's records, groups, the Trial's mappings); every 700 of them start a collection,
    and the older generations' collections walk the objects of the whole process
    (numpy's, pyarrow's and the package's modules: ~35 000): 1.03-1.10x of a worker's
    CPU time per real trial (``benchmarks/bench_trial_cost.py --collector``,
    docs/performance.md). A chunk makes no reference cycles worth collecting (the arrays
    are freed by reference counting as before): the collector runs again when the chunk
    is done.
    """
    import functools
    import gc

    @functools.wraps(fn)
    def run(*args: Any, **kwargs: Any) -> Any:
        paused = gc.isenabled()
        gc.disable()
        try:
            return fn(*args, **kwargs)
        finally:
            if paused:
                gc.enable()

    return cast(_F, run)


_F = TypeVar("_F", bound=Callable[..., Any])


@_without_collection
def _compute_chunk(
    chunk: Sequence[tuple[str, str]],
    out_dir: str,
    definition: str = "seed",
    cycles: bool = False,
    engine: str = "fast",
    progress: Any = None,
    hook: bool = False,
    gait_params: bool = False,
    fill_gaps: int | None = None,
    filter_spec: str | None = None,
    session_of: dict[str, tuple[dict[str, float], str]] | None = None,
    kinetics: bool = False,
    registered: Any = None,
    piece: tuple[int, int] | None = None,
    body_mass: float | None = None,
) -> tuple[list[TrialOutcome], list[tuple[str, str]]]:
    """Compute one chunk and stage its parts: (outcomes, [(temporary, final) name]).

    ``progress``, when given, is a shared integer set to the index of the trial being
    read or computed, -1 while the chunk is processed as a whole, so that the driver can
    name the trial a dying worker was on. ``registered``: the
    :class:`~gaitangles.registry.AngleDefinition` named ``definition`` when it was
    registered at run time in the driver (a worker process imports only the built-in
    ones); it is registered here if this process does not know it.
    ``piece`` ``(i, k)``: the chunk is one trial
    of which only frame range ``i`` of ``k`` is computed (:func:`plan_chunks`); its
    frames part records the range (:data:`META_RANGE`), the last range writes the
    trial's row of ``trials/``.
    """
    from .pipeline import compute_angles, refuse_duplicate_labels
    from .registry import definition_names, get_definition, register

    if registered is not None and registered.name not in definition_names():
        register(registered)

    d = get_definition(definition)

    def at(i: int) -> None:
        if progress is not None:
            progress.value = i

    frame_tables: list[dict[str, Any]] = []
    cycle_tables: list[dict[str, Any]] = []
    param_tables: list[dict[str, Any]] = []
    trial_rows: list[dict[str, Any]] = []
    kinetic_tables: list[dict[str, Any]] = []
    outcomes: dict[str, TrialOutcome] = {}
    index = {name: i for i, (_, name) in enumerate(chunk)}
    span: tuple[int, int, int] | None = None  # a piece: start, stop, frames of the trial
    # 1. read every trial (and, for the seed, check its markers)
    read: list[tuple[str, str, Any, tuple[str, ...]]] = []
    masses: dict[str, float | None] = {}  # the kinetics' body mass of each trial read
    for i, (path, name) in enumerate(chunk):
        at(i)
        if hook:
            _test_hook(path)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                session = session_of.get(path) if session_of is not None else None
                # a session runs the model: read every marker, not only the seed's
                if piece is not None:
                    from .io.c3d_range import read_c3d_piece

                    trial, start, total = read_c3d_piece(
                        path, *piece, labels=_markers_needed(definition))
                    span = (start, start + trial.n_frames, total)
                else:
                    trial = _read(Path(path), definition, engine, gait_params, kinetics,
                                  every_label=session is not None)
                if fill_gaps is not None or filter_spec is not None:
                    trial = _preprocess(trial, fill_gaps, filter_spec, kinetics)
                if kinetics:  # before the session's subject replaces the PROCESSING
                    masses[name] = _body_mass(trial, body_mass, session)
                if session is not None:  # the library call of every command (--model)
                    from .analysis import prepare

                    trial = prepare(trial, model="plugingait", subject=session[0]).trial
                if d.compute_many is not None:  # the chunk's angles skip compute_angles
                    refuse_duplicate_labels(trial, d.markers)
                    if any(m not in trial.markers for m in d.markers):
                        compute_angles(trial, definition)  # the one-line MissingMarkerError
            except Exception as exc:  # one bad file never stops the others
                outcomes[name] = _failed(name, path, exc)
                continue
        read.append((path, name, trial, tuple(str(w.message) for w in caught)))
    # 2. angles: for the seed, one call over the whole chunk
    at(-1)
    together = (d.compute_many([t for _, _, t, _ in read])
                if d.compute_many is not None and len(read) > 1 else None)
    table_columns = (frame_columns(definition), cycle_columns(definition) if cycles else [])
    done_trials: list[tuple[str, str, dict[str, Any], int, tuple[str, ...],
                            tuple[str, ...]]] = []
    for i, (path, name, trial, notes) in enumerate(read):
        at(index[name])
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                angles = (together[i] if together is not None
                          else compute_angles(trial, definition))
                frames, cyc = tables_from_angles(trial, angles, name, definition, cycles,
                                                 table_columns)
                if span is not None:  # the times of these frames in the whole trial
                    frames["time"] = np.round(
                        np.arange(span[0], span[1], dtype=np.float64) / trial.rate, 9)
                params = None
                if gait_params:
                    from .gait_params import trial_parameters_table

                    params = {**trial_parameters_table(trial, name), "trial": name}
                kin = _kinetics_table(trial, name, masses.get(name)) if kinetics else None
            except Exception as exc:
                outcomes[name] = _failed(name, path, exc)
                continue
        if params is not None:  # only a trial that succeeded: a failed one is redone
            param_tables.append(params)
        if span is None or span[1] == span[2]:  # a split trial's row: its last piece
            row = _trial_row(name, trial, definition,
                             session_of.get(path) if session_of else None)
            if span is not None:
                row["frames"] = span[2]
            trial_rows.append(row)
        if span is None or span[1] > span[0]:  # an empty range writes no frames part
            frame_tables.append(frames)
        if cyc is not None:
            cycle_tables.append(cyc)
        if kin is not None:
            kinetic_tables.append(kin)
        done_trials.append((
            name, path, frames,
            len(set(zip(cyc["side"], cyc["cycle"], strict=True))) if cyc else 0,
            tuple(dict.fromkeys(notes + tuple(str(w.message) for w in caught))),
            tuple(dict.fromkeys(str(w.message) for w in caught
                                if issubclass(w.category, KineticsWarning)))))
    at(-1)
    # the trials' gap counts in one pass over the chunk's rows
    for (name, path, frames, n_cycles, notes, kin_notes), n_gap in zip(
            done_trials, _gap_frames([t[2] for t in done_trials]), strict=True):
        outcomes[name] = TrialOutcome(name, path, "ok", n_frames=len(frames["frame"]),
                                      n_gap_frames=n_gap, n_cycles=n_cycles, warnings=notes,
                                      kinetic_warnings=kin_notes)
    done = [t["trial"] for t in frame_tables]
    staged: list[tuple[str, str]] = []
    ranged = {META_RANGE: json.dumps(dict(zip(("start", "stop", "frames"), span,
                                              strict=True))).encode()} if span else {}
    options = trial_options(fill_gaps, filter_spec, body_mass, kinetics, session_of is not None)
    if options:  # what changes the numbers, so that a resume cannot mix them
        ranged[META_OPTIONS] = json.dumps(options).encode()
    if done:
        key = hashlib.sha1("\n".join(done + ([f"@{span[0]}:{span[1]}"] if span else []))
                           .encode()).hexdigest()[:16]
        out = Path(out_dir)
        tables = [("frames", frame_tables, frame_columns(definition))]
        trials_final = out / "trials" / f"part-{key}.parquet"
        if cycles:  # cycles first: a part in frames/ means the trial is complete
            tables.insert(0, ("cycles", cycle_tables, cycle_columns(definition)))
        if gait_params:  # like cycles: committed before the frames part
            from .gait_params import BATCH_COLUMNS

            tables.insert(0, ("gait_params", param_tables, list(BATCH_COLUMNS)))
        if kinetics:  # like gait_params: committed before the frames part
            tables.insert(0, ("kinetics", kinetic_tables, kinetics_columns()))
        try:
            if trial_rows:
                table = _rows_to_arrow(trial_rows, TRIAL_COLUMNS)
                staged.append((str(_stage_part(table, trials_final)), str(trials_final)))
            for sub, rows, columns in tables:
                final = out / sub / f"part-{key}.parquet"
                table = _to_arrow(rows, columns, definition, done, cycles, gait_params,
                                  ranged)
                staged.append((str(_stage_part(table, final)), str(final)))
        except BaseException:
            for tmp, _ in staged:
                _remove(Path(tmp))
            raise
    return [outcomes[name] for _, name in chunk], staged


#: Columns of the ``trials/`` table: one row per trial written.
TRIAL_COLUMNS = ("trial", "subject", "rate", "frames", "software", "n_events", "definition",
                 "static")


def _trial_row(name: str, trial: Any, definition: str,
               session: tuple[dict[str, float], str] | None) -> dict[str, Any]:
    from .report import subject_of

    return {"trial": name, "subject": subject_of(trial) or "", "rate": float(trial.rate),
            "frames": int(trial.n_frames), "software": trial.software or "",
            "n_events": len(trial.events), "definition": definition,
            "static": session[1] if session is not None else ""}


def _rows_to_arrow(rows: list[dict[str, Any]], columns: Sequence[str]) -> Any:
    """A pyarrow table of one row per dict, built from buffers (no pandas import)."""
    import pyarrow as pa

    return pa.table({c: _arrow_column(np.asarray([r[c] for r in rows])) for c in columns})


def kinetics_columns() -> list[str]:
    """Columns of ``DATASET_DIR/kinetics``: trial, frame, time, then the kinetics family's
    (:data:`gaitangles.registry.KINETICS`, the columns of ``gaitangles kinetics``)."""
    from .registry import KINETICS

    return ["trial", "frame", "time", *KINETICS.frame_columns()]


def _body_mass(trial: Any, body_mass: float | None,
               session: tuple[dict[str, float], str] | None) -> float | None:
    """The kinetics' body mass of a trial as read (kg; None: no source gives one), by the
    rule of :func:`gaitangles.analysis.resolve_body_mass`: ``body_mass``, the trial's
    PROCESSING:Bodymass, then its session's subject (VSK and static), with a warning when
    two disagree."""
    from .analysis import choose_body_mass

    cands: list[tuple[str, object]] = []
    if body_mass is not None:
        cands.append((f"body_mass={float(body_mass):g}", body_mass))
    cands.append(("the trial's PROCESSING:Bodymass", trial.subject.get("Bodymass")))
    if session is not None:
        cands.append((f"the session's subject (static {session[1]}, VSK)",
                      session[0].get("Bodymass")))
    return choose_body_mass(str(trial.source or trial.name), cands, required=False).kg


def _kinetics_table(trial: Any, name: str,
                    body_mass: float | None = None) -> dict[str, Any] | None:
    """One trial's rows of ``DATASET_DIR/kinetics``, or None (with a warning, which goes
    into its outcome) when the file has nothing to compute them from: no force plates
    (a static, a CSV) or no valid foot contact on any plate (its angles are kept; nothing
    a run of the batch can change: the single-file ``kinetics`` command assigns plates
    by hand). Any other failure (no body mass, damaged analog channels, no bones) raises:
    the trial fails, with its row in ``errors.csv``, and is computed again on resume.
    ``body_mass`` (kg): the mass to use (:func:`_body_mass`)."""
    from .kinetics import (
        KineticsWarning,
        NoContactError,
        NoForcePlatesError,
        compute_kinetics,
    )

    try:
        result = compute_kinetics(trial, body_mass=body_mass)
    except (NoForcePlatesError, NoContactError) as exc:
        warnings.warn(KineticsWarning(f"no kinetics rows: {_one_line(exc)}"), stacklevel=2)
        return None
    table: dict[str, Any] = {"trial": name, "frame": np.asarray(trial.frames),
                             "time": np.round(trial.times, 9)}
    table.update(result.columns())
    return table


def process_chunk(
    chunk: Sequence[tuple[str, str]],
    out_dir: str,
    definition: str = "seed",
    cycles: bool = False,
    engine: str = "fast",
    driver_pid: int | None = None,
    gait_params: bool = False,
    fill_gaps: int | None = None,
    filter_spec: str | None = None,
    session_of: dict[str, tuple[dict[str, float], str]] | None = None,
    kinetics: bool = False,
    body_mass: float | None = None,
) -> list[TrialOutcome]:
    """Process one chunk of trials and write its Parquet part(s) (the unit of work).

    :func:`run_batch` computes chunks in worker processes and commits their parts
    itself, under the dataset's lock; this function does both in the calling process.

    Parameters
    ----------
    chunk : sequence of (path, trial name)
    out_dir : str
        The dataset folder.
    definition, cycles, engine, gait_params, fill_gaps, filter_spec, session_of, kinetics
    body_mass
        As :func:`run_batch`.
    driver_pid : int, optional
        When this process has died by the time the chunk is computed, nothing is
        written.

    Returns
    -------
    list of TrialOutcome
        One per trial, in chunk order. Exceptions of a trial never escape: they become a
        ``"failed"`` outcome (the part holds the other trials).
    """
    outcomes, staged = _compute_chunk(chunk, out_dir, definition, cycles, engine,
                                      gait_params=gait_params, fill_gaps=fill_gaps,
                                      filter_spec=filter_spec, session_of=session_of,
                                      kinetics=kinetics, body_mass=body_mass)
    if staged and driver_pid is not None and not _alive(driver_pid):
        for tmp, _ in staged:
            _remove(Path(tmp))
        return outcomes
    _commit(staged)
    return outcomes


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _failed(name: str, path: str, exc: BaseException) -> TrialOutcome:
    return TrialOutcome(name, path, "failed", error_type=type(exc).__name__,
                        message=_one_line(exc))


def _signal_text(exitcode: int | None) -> str:
    import signal

    if exitcode is None or exitcode >= 0:
        return f"exit code {exitcode}"
    sig = -exitcode
    try:
        name = signal.Signals(sig).name
    except ValueError:
        return f"signal {sig}"
    what = {"SIGSEGV": "segmentation fault: a crash in a C reader, most likely a damaged "
                       "file",
            "SIGBUS": "bus error: the file changed or was truncated while it was read",
            "SIGKILL": "killed from outside, e.g. out of memory",
            "SIGABRT": "aborted by a C library, most likely a damaged file",
            "SIGTERM": "terminated from outside"}.get(name)
    return f"{name}, {what}" if what else name


def _died_on(path: str, name: str, cause: str) -> TrialOutcome:
    msg = (f"{path}: the batch worker died ({cause}) while processing this trial; the "
           "other trials went on; check the file with gaitangles info, or run the batch "
           "again to retry it")
    return TrialOutcome(name, path, "failed", error_type=WorkerDiedError.__name__,
                        message=msg)


def _after_death(
    chunk: list[tuple[str, str]], index: int, cause: str
) -> tuple[list[TrialOutcome], list[list[tuple[str, str]]]]:
    """The trial a dead worker was on (failed) and the chunks to do again.

    ``index`` is the trial the worker was on (-1: the chunk as a whole, -2: none yet).
    A known trial is failed and the rest redone as one chunk; an unknown one splits
    the chunk in halves until the trial that kills its worker is alone.
    """
    if 0 <= index < len(chunk):
        path, name = chunk[index]
        rest = chunk[:index] + chunk[index + 1:]
        return [_died_on(path, name, cause)], [rest] if rest else []
    if len(chunk) == 1 and index == -1:
        return [_died_on(*chunk[0], cause)], []
    if index == -2:  # died before starting: redo it as it was
        return [], [chunk]
    half = len(chunk) // 2
    return [], [chunk[:half], chunk[half:]]


# --------------------------------------------------------------------------- dataset
def _lock_dataset(out: Path) -> int:
    """Take the dataset's lock (an exclusive flock on its folder); returns the fd.

    The lock is released by the kernel when this process ends, however it ends, and is
    not inherited by the worker processes (they are forked from the forkserver).

    Raises
    ------
    DatasetBusyError
        Another run holds it.
    """
    fd = os.open(out, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: no lock
        return fd
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise DatasetBusyError(
            f"{out}: another gaitangles batch is writing this dataset right now; wait "
            "for it to finish (then run again: it resumes), or write to another folder"
        ) from None
    return fd


def _dataset_root(out: Path, files: Sequence[Path], root: Path) -> tuple[Path, bool]:
    """The root the trial names are relative to, and whether dataset.json must be written.

    The first run records its inputs' common folder in ``DATASET_DIR/dataset.json``;
    later runs name their trials relative to that folder, so ``batch arch`` then
    ``batch arch/small`` names a trial the same way both times.

    Raises
    ------
    DatasetMismatchError
        A file is outside the recorded root.
    """
    meta = out / DATASET_META
    if not meta.is_file():
        return root, True
    try:
        recorded = Path(json.loads(meta.read_text(encoding="utf-8"))["root"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DatasetMismatchError(
            f"{meta}: cannot be read ({_one_line(exc)}); it records the folder the trial "
            "names are relative to: restore it, or write to another output folder"
        ) from exc
    outside = [f for f in files if not f.is_relative_to(recorded)]
    if outside:
        raise DatasetMismatchError(
            f"{out}: its trials are named relative to {recorded}, and {outside[0]} is "
            f"outside that folder ({len(outside)} file(s)); give inputs inside {recorded}, "
            "or write to another output folder"
        )
    return recorded, False


def _write_if_changed(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` (through a temporary name) unless it already holds it."""
    from .io.writers import atomic_path

    try:
        if path.read_text(encoding="utf-8") == text:
            return
    except (OSError, UnicodeDecodeError):
        pass
    try:
        with atomic_path(path) as tmp:
            tmp.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise _write_failure(path, exc) from exc


def _set_aside(out: Path, part: Path) -> Path:
    """Move a damaged or duplicate part out of the tables' folders; returns where."""
    dest_dir = out / BAD_PARTS / part.parent.name
    dest_dir.mkdir(parents=True, exist_ok=True)
    dest = dest_dir / part.name
    n = 1
    while dest.exists():
        dest = dest_dir / f"{part.stem}.{n}{part.suffix}"
        n += 1
    os.replace(part, dest)
    return dest


def _part_trials(part: Path) -> tuple[list[str], dict[bytes, bytes]]:
    """The trials a part's footer lists and its metadata; raises ValueError if damaged."""
    import pyarrow.parquet as pq

    try:
        md = pq.read_metadata(part)
    except Exception as exc:  # ArrowInvalid, OSError: not a complete Parquet file
        raise ValueError(f"not a complete Parquet file ({_one_line(exc)})") from exc
    meta = dict(md.metadata or {})
    try:
        trials = json.loads(meta.get(META_TRIALS, b"[]"))
    except ValueError as exc:
        raise ValueError("its list of trials cannot be read") from exc
    if not trials:
        raise ValueError("it lists no trial")
    rows = meta.get(META_ROWS)
    if md.num_rows == 0 and part.parent.name == "frames":
        raise ValueError(f"it lists {len(trials)} trial(s) but holds no row")
    if rows is not None and int(rows) != md.num_rows:
        raise ValueError(f"it holds {md.num_rows} rows of the {int(rows)} written")
    return [str(t) for t in trials], meta


def done_trials(out_dir: Path, definition: str, cycles: bool,
                gait_params: bool = False, kinetics: bool = False,
                options: dict[str, Any] | None = None,
                stale: Iterable[str] = ()) -> set[str]:
    """Trials already in complete parts of ``out_dir/frames`` (read from the footers).

    Checks every part as it goes: a damaged one (not a complete Parquet file, no rows,
    fewer rows than written) is moved to ``out_dir/bad-parts/`` with a
    :class:`BadPartWarning` naming it, and its trials are not done (they are redone); a
    part holding a trial that another part also holds is set aside the same way (no
    trial is read twice). A cycles part whose frames part is missing (a run killed
    between the two renames) is removed: its trials are not done and will be written
    again.

    ``options``: :func:`trial_options` of this run; a part recording others (gap
    filling, filter, body mass, session model) is a mismatch. ``stale``: trials whose
    file changed since they were written (:data:`FILES_META`); their parts are set aside
    like damaged ones, and all their trials computed again.

    Raises
    ------
    DatasetMismatchError
        A part was made with another definition, without cycles (gait parameters,
        kinetics) when they are asked or with them when they are not, or with other
        ``options``.
    """
    done: set[str] = set()
    stale = set(stale)
    frames = out_dir / "frames"
    gp_dir = out_dir / "gait_params"
    gp_names = {p.name for p in gp_dir.glob("part-*.parquet")} if gp_dir.is_dir() else set()
    kin_dir = out_dir / "kinetics"
    kin_names = ({p.name for p in kin_dir.glob("part-*.parquet")} if kin_dir.is_dir()
                 else set())
    cyc_dir = out_dir / "cycles"
    parts = sorted(frames.glob("part-*.parquet")) if frames.is_dir() else []
    cyc_parts = {p.name: p for p in cyc_dir.glob("part-*.parquet")} if cyc_dir.is_dir() else {}

    def bad(part: Path, why: str) -> None:
        try:
            dest = _set_aside(out_dir, part)
        except OSError as exc:
            raise OutputWriteError(
                f"{part}: {why}; it cannot be moved to {out_dir / BAD_PARTS} "
                f"({exc.strerror or _one_line(exc)}): move or delete it, then run again"
            ) from exc
        warnings.warn(f"{part}: {why}; moved to {dest}, its trials will be computed again",
                      BadPartWarning, stacklevel=3)

    listed: list[tuple[Path, list[str]]] = []
    ranges: dict[str, list[tuple[tuple[int, int, int], Path]]] = {}
    for part in parts:
        try:
            trials, meta = _part_trials(part)
        except ValueError as exc:
            bad(part, str(exc))
            continue
        made = meta.get(META_DEFINITION, b"").decode()
        if made != definition:
            raise DatasetMismatchError(
                f"{out_dir}: holds trials computed with definition='{made or '?'}', not "
                f"'{definition}'; use another output folder or the same definition"
            )
        if cycles and meta.get(META_CYCLES) != b"1":
            raise DatasetMismatchError(
                f"{out_dir}: holds trials processed without cycles=True; use another output "
                "folder for a dataset with cycles"
            )
        if cycles or meta.get(META_CYCLES) == b"1":
            cpart = cyc_parts.get(part.name)
            why = "its cycles part is missing" if cpart is None else ""
            if cpart is not None:
                try:
                    _part_trials(cpart)
                except ValueError as exc:
                    why = f"its cycles part {cpart} is damaged: {exc}"
                    bad(cpart, str(exc))
                    del cyc_parts[part.name]
            if why and cycles:
                bad(part, why)
                continue
        # the other way round too: new trials would be left out of gait_params/ (cycles/)
        if not gait_params and (meta.get(META_GAIT_PARAMS) == b"1" or part.name in gp_names):
            raise DatasetMismatchError(
                f"{out_dir}: holds trials processed with gait_params=True; resume with "
                "gait_params=True, or use another output folder"
            )
        if not cycles and meta.get(META_CYCLES) == b"1":
            raise DatasetMismatchError(
                f"{out_dir}: holds trials processed with cycles=True; resume with cycles=True, or "
                "use another output folder"
            )
        if gait_params and part.name not in gp_names:
            raise DatasetMismatchError(
                f"{out_dir}: holds trials processed without gait parameters "
                "(gait_params=True); use another output folder for a dataset with gait parameters"
            )
        if kinetics and part.name not in kin_names:
            raise DatasetMismatchError(
                f"{out_dir}: holds trials processed without kinetics (kinetics=True); use "
                "another output folder for a dataset with kinetics"
            )
        # the other way round too: new trials would be left out of kinetics/
        if not kinetics and part.name in kin_names:
            raise DatasetMismatchError(
                f"{out_dir}: holds trials processed with kinetics=True; resume with "
                "kinetics=True, or use another output folder"
            )
        try:
            made_options = json.loads(meta.get(META_OPTIONS, b"{}"))
        except ValueError:
            made_options = None
        if made_options != (options or {}):
            raise DatasetMismatchError(
                f"{out_dir}: holds trials computed with "
                + ("options that cannot be read" if made_options is None
                   else _options_words(made_options))
                + f", and this run asks for {_options_words(options or {})}; resume with "
                "the options of the first run, or use another output folder"
            )
        changed = [t for t in trials if t in stale]
        if changed:
            bad(part, f"the file of its trial {changed[0]}"
                      + (f" (and {len(changed) - 1} more)" if len(changed) > 1 else "")
                      + " changed since it was written (size or modification time)")
            continue
        if META_RANGE in meta:
            try:
                r = json.loads(meta[META_RANGE])
                span = (int(r["start"]), int(r["stop"]), int(r["frames"]))
            except (ValueError, KeyError, TypeError):
                bad(part, "its frame range cannot be read")
                continue
            if len(trials) != 1:
                bad(part, f"it holds a frame range of {len(trials)} trials")
                continue
            ranges.setdefault(trials[0], []).append((span, part))
            continue
        listed.append((part, trials))
    # a trial in two parts (a copy, an old run): keep the larger part, set the other aside
    listed.sort(key=lambda pt: (-len(pt[1]), pt[0].name))
    kept: set[str] = set()
    for part, trials in listed:
        dup = kept.intersection(trials)
        if dup:
            bad(part, f"it holds {len(dup)} trial(s) another part holds "
                      f"(first: {sorted(dup)[0]})")
            cpart = cyc_parts.pop(part.name, None)
            if cpart is not None:
                _set_aside(out_dir, cpart)
            continue
        kept.update(trials)
    # a split trial is done when its parts' frame ranges tile all its frames exactly once
    for name, spans in sorted(ranges.items()):
        spans.sort(key=lambda sp: (sp[0][0], sp[1].name))
        ends = [0] + [sp[0][1] for sp in spans]
        tiled = (all(sp[0][0] == ends[i] for i, sp in enumerate(spans))
                 and ends[-1] == spans[0][0][2]
                 and all(sp[0][2] == spans[0][0][2] for sp in spans))
        if tiled and name not in kept:
            kept.add(name)
            continue
        covered = sum(sp[0][1] - sp[0][0] for sp in spans)
        for (start, stop, total), part in spans:
            bad(part, f"it holds frames {start}-{stop} of trial {name}, "
                      + ("which another part holds whole" if name in kept else
                         f"whose parts cover {covered} of its {total} frames (a run stopped "
                         "while committing them, or a copied part)"))
    done = kept
    frame_names = {p.name for p in frames.glob("part-*.parquet")} if frames.is_dir() else set()
    for name, cpart in cyc_parts.items():
        if name not in frame_names and cpart.exists():
            cpart.unlink()
    for name in gp_names - frame_names:  # a run killed between the renames
        (gp_dir / name).unlink(missing_ok=True)
    tr_dir = out_dir / "trials"
    for part in tr_dir.glob("part-*.parquet") if tr_dir.is_dir() else ():
        if part.name not in frame_names:
            part.unlink(missing_ok=True)
    for name in kin_names - frame_names:
        (kin_dir / name).unlink(missing_ok=True)
    return done


class _Piece(list):  # type: ignore[type-arg]
    """A task holding one frame range of one trial: ``piece`` of ``pieces`` ranges
    (:func:`gaitangles.io.c3d_range.piece_bounds`). A list of one (path, name), so that
    the executors and :func:`_after_death` treat it as a chunk of one trial."""

    def __init__(self, item: tuple[str, str], piece: int, pieces: int) -> None:
        super().__init__([item])
        self.piece = (piece, pieces)

    def __reduce__(self) -> Any:
        return (_Piece, (self[0], *self.piece))


def _task_kwargs(chunk: Sequence[tuple[str, str]], kwargs: dict[str, Any]) -> dict[str, Any]:
    """The keyword arguments of :func:`_compute_chunk` for one task (its piece, if any)."""
    piece = getattr(chunk, "piece", None)
    return kwargs if piece is None else {**kwargs, "piece": piece}


def _can_split(definition: str, engine: str, **options: Any) -> bool:
    """Whether a trial may be split into frame ranges: every output a function of each
    frame alone (the seed's angles), read by the fast reader. Cycles, gait parameters,
    kinetics, gap filling, filters and the model need neighbouring frames or the whole
    trial: such trials are computed whole."""
    return definition == "seed" and engine == "fast" and not any(options.values())


def trial_options(fill_gaps: int | None = None, filter_spec: str | None = None,
                  body_mass: float | None = None, kinetics: bool = False,
                  session: bool = False) -> dict[str, Any]:
    """The options a part records (:data:`META_OPTIONS`): those given, of the ones that
    change the numbers written (``body_mass`` only with ``kinetics``)."""
    options: dict[str, Any] = {}
    if fill_gaps is not None:
        options["fill_gaps"] = int(fill_gaps)
    if filter_spec is not None:
        options["filter_spec"] = str(filter_spec)
    if kinetics and body_mass is not None:
        options["body_mass"] = float(body_mass)
    if session:
        options["model"] = "plugingait"
    return options


def _options_words(options: dict[str, Any]) -> str:
    if not options:
        return "no gap filling, filter, body mass or session model"
    return " ".join(f"{k}={v!r}" if isinstance(v, str) else f"{k}={v:g}"
                    if isinstance(v, float) else f"{k}={v}" for k, v in options.items())


def plan_chunks(
    files: Sequence[tuple[Path, str]], n_workers: int, max_trials: int = CHUNK_TRIALS,
    split: bool = False, piece_bytes: int | None = None,
    min_chunk_bytes: int | None = None,
) -> list[list[tuple[str, str]]]:
    """Group trials into chunks of similar work, deterministically, largest first.

    A trial's work is estimated as its file size plus :data:`TRIAL_COST_BYTES` (the
    per-file cost of a short trial, in bytes of a long one). Chunks follow the trials'
    order and hold at most ``max_trials`` trials and about :data:`CHUNK_BYTES` of work,
    or an eighth of each worker's share when smaller (but not below ``min_chunk_bytes``,
    default :data:`MIN_CHUNK_BYTES`, unless a worker would get fewer than 2 chunks), so
    that the work spreads over the workers and a chunk's tables stay small in memory.
    They are returned largest first (a long trial starts at once instead of ending the
    run alone on one worker).

    With ``split``, a C3D larger than a chunk (or than ``piece_bytes``) becomes pieces
    of about that size, one task each (:class:`_Piece`, at least
    :data:`PIECE_MIN_BYTES` each unless ``piece_bytes`` is given, at most
    :data:`MAX_PIECES`), so that one long trial is computed by every worker.
    """
    sizes = [max(p.stat().st_size, 1) if p.exists() else 1 for p, _ in files]
    work = [s + TRIAL_COST_BYTES for s in sizes]
    total = sum(work)
    share = total // max(8 * n_workers, 1) if n_workers > 1 else total
    target = min(CHUNK_BYTES, share)
    if n_workers > 1:  # not below the minimum, unless a worker would get fewer than 2
        floor = MIN_CHUNK_BYTES if min_chunk_bytes is None else min_chunk_bytes
        target = max(target, min(floor, total // (2 * n_workers)))
    target = max(target, 1)
    if piece_bytes is None:
        piece_bytes = max(target, PIECE_MIN_BYTES)
    chunks: list[tuple[int, list[tuple[str, str]]]] = []
    cur: list[tuple[str, str]] = []
    cur_work = 0
    for (p, name), w, size in zip(files, work, sizes, strict=True):
        if split and size > piece_bytes and p.suffix.lower() == ".c3d":
            k = min(-(-size // piece_bytes), MAX_PIECES)
            chunks += [(w // k, _Piece((str(p), name), i, k)) for i in range(k)]
            continue
        if cur and (cur_work + w > target or len(cur) >= max_trials):
            chunks.append((cur_work, cur))
            cur, cur_work = [], 0
        cur.append((str(p), name))
        cur_work += w
    if cur:
        chunks.append((cur_work, cur))
    order = sorted(range(len(chunks)), key=lambda i: -chunks[i][0])  # stable: ties in order
    return [chunks[i][1] for i in order]


def _cleanup_partial(out_dir: Path) -> None:
    """Remove temporary files a killed run (or one of its workers) left behind."""
    for sub in ("frames", "cycles", "gait_params", "trials", "kinetics"):
        folder = out_dir / sub
        # the writers' temporaries (.part-KEY.parquet.PID.RANDOM.part); .tmp: older runs
        for pattern in (".part-*.part", ".part-*.tmp"):
            for tmp in folder.glob(pattern) if folder.is_dir() else ():
                _remove(tmp)
    for name in ("errors.csv", DATASET_META):
        for tmp in out_dir.glob(f".{name}.*.part"):
            _remove(tmp)


def _errors_text(failed: Iterable[TrialOutcome]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["path", "error_type", "message"])
    from .trial import display_text

    for o in failed:  # a path whose bytes are not UTF-8 cannot be written as they are
        w.writerow([display_text(o.path), o.error_type, display_text(o.message)])
    return buf.getvalue()


# --------------------------------------------------------------------------- executors
Result = tuple[list[TrialOutcome], list[tuple[str, str]]]


def _exit_with_driver(alive: Any) -> None:  # pragma: no cover - runs in the workers
    """In a worker: end this process as soon as the driver is gone (its pipe closes).

    A thread waits on a pipe that only the driver holds open. On Linux the kernel also
    kills the worker when its parent (the forkserver, which ends with the driver) ends,
    even while a C call holds the interpreter lock and the thread cannot run.
    """
    import sys
    import threading

    if sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal

            parent = os.getppid()
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PDEATHSIG
            if os.getppid() != parent:  # the parent ended before the call
                os._exit(0)
        except (OSError, AttributeError):
            pass

    def watch() -> None:
        try:
            alive.recv()
        except (EOFError, OSError):
            pass
        os._exit(0)

    threading.Thread(target=watch, name="gaitangles-driver-watch", daemon=True).start()


def _worker_main(conn: Any, alive: Any, current: Any) -> None:  # pragma: no cover
    """A pool worker: compute the chunks the driver sends until it sends None."""
    import pickle
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver stops the workers
    _exit_with_driver(alive)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        chunk, kwargs = task
        try:
            reply: tuple[str, Any] = ("ok", _compute_chunk(chunk, progress=current, **kwargs))
        except BaseException as exc:
            try:
                pickle.dumps(exc)
                reply = ("error", exc)
            except Exception:
                reply = ("error", RuntimeError(f"{type(exc).__name__}: {_one_line(exc)}"))
        current.value = -2
        conn.send(reply)


class _Pool:
    """Worker processes that survive their workers' deaths.

    Unlike :class:`concurrent.futures.ProcessPoolExecutor` (whose pool breaks, with every
    pending task, when one worker dies), a dead worker is replaced, the trial it was on
    becomes a failed outcome and the rest of its chunk is done again. Workers end with the
    driver: each watches a pipe that only the driver holds open.
    """

    def __init__(self, n: int) -> None:
        import threading

        from . import _forkserver

        # workers fork from a server that has imported numpy, pyarrow and gaitangles
        self.ctx = ctx = _forkserver.context()
        self.alive_r, self.alive_w = ctx.Pipe(duplex=False)
        self.workers: list[tuple[Any, Any, Any]] = []
        self.n = n
        self.error: BaseException | None = None
        # start the processes while the driver reads the dataset and plans the chunks
        self.starter = threading.Thread(target=self._start_all, daemon=True)
        self.starter.start()

    def _start_all(self) -> None:
        try:
            for _ in range(self.n):
                self.workers.append(self._start())
        except BaseException as exc:  # reported by run()
            self.error = exc

    def _start(self) -> tuple[Any, Any, Any]:
        parent, child = self.ctx.Pipe(duplex=True)
        current = self.ctx.RawValue("i", -2)
        proc = self.ctx.Process(target=_worker_main, args=(child, self.alive_r, current),
                                daemon=True, name="gaitangles-batch-worker")
        proc.start()
        child.close()
        return proc, parent, current

    def run(self, chunks: list[list[tuple[str, str]]],
            kwargs: dict[str, Any]) -> Iterator[Result]:
        from collections import deque
        from multiprocessing.connection import wait

        self.starter.join()
        if self.error is not None:
            raise self.error
        pending = deque(chunks)
        idle = list(self.workers)
        busy: dict[Any, tuple[tuple[Any, Any, Any], list[tuple[str, str]]]] = {}
        early_deaths = 0
        while pending or busy:
            while pending and idle:
                w = idle.pop()
                chunk = pending.popleft()
                w[2].value = -2
                try:
                    w[1].send((chunk, _task_kwargs(chunk, kwargs)))
                except OSError:  # dead already: found by wait() below
                    pass
                busy[w[0].sentinel] = (w, chunk)
            ready = wait([*busy, *(w[1] for w, _ in busy.values())])
            for sentinel in list(busy):
                w, chunk = busy[sentinel]
                if sentinel not in ready and w[1] not in ready:
                    continue
                reply = None
                try:
                    if w[1].poll():
                        reply = w[1].recv()
                except (EOFError, OSError):
                    reply = None
                if reply is None and w[0].is_alive():
                    continue  # woken by a message in flight: wait again
                del busy[sentinel]
                if reply is not None:
                    idle.append(w)
                    status, payload = reply
                    if status == "error":
                        raise payload
                    yield payload
                    continue
                # the worker died: name the trial it was on, redo the others
                w[0].join()
                w[1].close()
                self.workers.remove(w)
                index = w[2].value
                early_deaths = early_deaths + 1 if index == -2 else 0
                if early_deaths > 3:
                    raise RuntimeError(
                        f"batch worker processes die before computing anything "
                        f"({_signal_text(w[0].exitcode)}); run with workers=1 to see why")
                failed, again = _after_death(chunk, index, _signal_text(w[0].exitcode))
                pending.extendleft(reversed(again))
                if failed:
                    yield failed, []
                nw = self._start()
                self.workers.append(nw)
                idle.append(nw)

    def close(self, wait_s: float = 5.0) -> None:
        self.starter.join()
        for _, conn, _ in self.workers:
            try:
                conn.send(None)
            except OSError:
                pass
        self.alive_w.close()  # a worker still busy ends at once (its watcher sees EOF)
        self.alive_r.close()
        for proc, conn, _ in self.workers:
            proc.join(wait_s)
            if proc.is_alive():  # pragma: no cover
                proc.kill()
                proc.join()
            conn.close()
        self.workers.clear()


def _dask_chunk(chunk: list[tuple[str, str]], kwargs: dict[str, Any]) -> Result:
    """The Dask task: compute and stage one chunk (the driver commits it)."""
    return _compute_chunk(chunk, **kwargs)


def _check_scheduler(address: str, timeout: float = 5.0) -> None:
    """Fail at once when nothing listens at a ``tcp://host:port`` scheduler address."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    if parts.scheme not in ("tcp", "tls") or parts.hostname is None:
        return
    port = parts.port or 8786
    try:
        with socket.create_connection((parts.hostname, port), timeout=timeout):
            pass
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        if isinstance(exc, TimeoutError) or isinstance(exc, socket.timeout):
            why = f"no answer within {timeout:g} s"
        raise SchedulerUnreachableError(
            f"{address}: no Dask scheduler answers at this address ({why}); start one "
            "(dask scheduler) or check the address, or run without a scheduler"
        ) from exc


def _dask_missing(exc: BaseException | str) -> MissingDependencyError:
    return MissingDependencyError(
        "scheduler= needs Dask: pip install 'gaitangles[dask]' "
        f"(dask.distributed could not be imported: {exc})")


def _import_dask() -> Any:
    try:
        import dask.distributed as dd
    except ImportError as exc:
        raise _dask_missing(exc) from exc
    return dd


def _check_dask() -> None:
    """Fail at once, without importing it, when dask.distributed cannot be found."""
    import importlib.util
    import sys

    if "dask.distributed" in sys.modules:  # imported already, or blocked (None)
        if sys.modules["dask.distributed"] is None:
            raise _dask_missing("import of dask.distributed halted; None in sys.modules")
        return
    for name in ("dask", "distributed"):  # top-level names: nothing is imported
        if importlib.util.find_spec(name) is None:
            raise _dask_missing(f"no module named {name!r}")


#: The Dask settings of the local cluster, in effect while it runs (a worker restarted
#: after a death forks from the same server; the nannies pass them to the workers): a
#: worker holds one task at a time (no innocent task queued on a worker that dies), a
#: task whose worker dies comes back at once (run() retries it once), no statistical
#: profiler in the workers (a thread sampling every 10 ms: 0.5-0.9 s of CPU in a 20 s
#: run of the real archive at load 16). The workers fork from the batch's forkserver
#: (distributed, numpy, pyarrow and gaitangles imported once), not spawned interpreters.
LOCAL_DASK_CONFIG: dict[str, object] = {"distributed.scheduler.allowed-failures": 0,
                                        "distributed.scheduler.worker-saturation": 1.0,
                                        "distributed.worker.profile.enabled": False}


class _Dask:
    """A Dask client (a local cluster, or a scheduler's address) running the chunks.

    A local cluster starts in a thread (the import of distributed, the scheduler, the
    workers forked from the batch's forkserver), while the driver lists the inputs and
    reads the dataset's parts; :meth:`run` waits for it. No dashboard (its modules are
    not imported), one thread per worker process.
    """

    def __init__(self, scheduler: str, workers: int) -> None:
        self.cluster: Any = None
        self.client: Any = None
        self.config: Any = None
        self.error: BaseException | None = None
        self.starter: Any = None
        if scheduler == "local":
            import threading

            _check_dask()
            self.starter = threading.Thread(target=self._start_local, args=(workers,),
                                            daemon=True, name="gaitangles-dask-start")
            self.starter.start()
            return
        dd = _import_dask()
        _check_scheduler(scheduler)
        try:
            self.client = dd.Client(scheduler, timeout="10s")
        except OSError as exc:
            raise SchedulerUnreachableError(
                f"{scheduler}: cannot connect to the Dask scheduler "
                f"({_one_line(exc)}); check the address, or run without a scheduler"
            ) from exc

    def _start_local(self, workers: int) -> None:
        try:
            from . import _forkserver

            ctx = _forkserver.context(dask=True)
            dd = _import_dask()
            import dask

            config = dict(LOCAL_DASK_CONFIG)
            if ctx.get_start_method() == "forkserver":
                import distributed.utils as du

                # our server and preload: distributed would otherwise import pandas and
                # the rest of its optional packages here to preload them
                du._forkserver_preload_set = True
                config["distributed.worker.multiprocessing-method"] = "forkserver"
            self.config = dask.config.set(config)
            # no dashboard (the scheduler's HTTP routes on a free port: 8787 may be
            # taken); the scheduler's log of a dead worker stays off the one-line output
            self.cluster = dd.LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True,
                dashboard_address="127.0.0.1:0", scheduler_kwargs={"dashboard": False},
                scheduler_port=0, silence_logs=50)
            self.client = dd.Client(self.cluster)
        except BaseException as exc:  # reported by run()
            self.error = exc

    def _ready(self) -> None:
        if self.starter is not None:
            self.starter.join()
        if self.error is not None:
            if isinstance(self.error, ImportError) and \
                    not isinstance(self.error, GaitAnglesError):
                raise _dask_missing(self.error) from self.error
            raise self.error

    def run(self, chunks: list[list[tuple[str, str]]],
            kwargs: dict[str, Any]) -> Iterator[Result]:
        self._ready()
        dd = _import_dask()
        from distributed.scheduler import KilledWorker

        # priorities keep the plan's order (largest first)
        n = len(chunks)
        futures: dict[Any, list[tuple[str, str]]] = {}
        for i, c in enumerate(chunks):
            futures[self.client.submit(_dask_chunk, c, _task_kwargs(c, kwargs), pure=False,
                                       priority=n - i)] = c
        queue = dd.as_completed(list(futures))
        deaths: dict[tuple[Any, ...], int] = {}
        for f in queue:
            chunk = futures.pop(f)
            try:
                result = f.result()
            except KilledWorker:
                # a trial alone is failed at its second death (the first may have hit a
                # task that was only queued on a worker another trial killed)
                key = (*chunk, getattr(chunk, "piece", None))
                deaths[key] = deaths.get(key, 0) + 1
                failed, again = ([], [chunk]) if len(chunk) == 1 and deaths[key] < 2 else \
                    _after_death(chunk, -1 if len(chunk) == 1 else -3,
                                 "Dask KilledWorker: the workers that ran it died")
                for c in again:
                    nf = self.client.submit(_dask_chunk, c, _task_kwargs(c, kwargs),
                                            pure=False, priority=n)
                    futures[nf] = c
                    queue.add(nf)
                if failed:
                    yield failed, []
                continue
            yield result

    def close(self) -> None:
        if self.starter is not None:
            self.starter.join()
        try:
            if self.client is not None:
                self.client.close()
            if self.cluster is not None:
                self.cluster.close()
        finally:
            if self.config is not None:
                self.config.__exit__(None, None, None)


# --------------------------------------------------------------------------- run
def run_batch(
    inputs: Sequence[str | os.PathLike[str]],
    out_dir: str | os.PathLike[str],
    *,
    workers: int | None = None,
    definition: str = "seed",
    cycles: bool = False,
    scheduler: str | None = None,
    engine: str = "fast",
    progress: bool | Callable[[int], None] = False,
    chunk_trials: int = CHUNK_TRIALS,
    gait_params: bool = False,
    fill_gaps: int | None = None,
    filter_spec: str | None = None,
    session_of: dict[str, tuple[dict[str, float], str]] | None = None,
    kinetics: bool = False,
    piece_bytes: int | None = None,
    body_mass: float | None = None,
) -> BatchResult:
    """Compute the angles of every trial and write them as a Parquet dataset.

    Parameters
    ----------
    inputs : sequence of path-like or str
        Files, folders (recursive) and glob patterns (:func:`collect_trials`).
    out_dir : path-like
        The dataset folder (created). Trials already in it are skipped.
    workers : int, optional
        Worker processes (default: all cores); with ``scheduler="local"`` the Dask
        workers. The trials are always computed in worker processes, never in the
        calling one, so that a file that crashes a reader fails alone.
    definition : str
        A registered definition (:func:`gaitangles.registry.definition_names`).
    cycles : bool
        Also write the time-normalised cycles (``out_dir/cycles``).
    scheduler : str, optional
        ``None``: a local process pool; ``"local"``: a Dask LocalCluster; else the address
        of a Dask scheduler (``tcp://host:8786``), whose workers must see the inputs and
        ``out_dir`` at the same paths.
    engine : {"fast", "ezc3d"}
        C3D reader (``"fast"``: :mod:`gaitangles.io.c3d_fast`, checked equal to ezc3d).
    progress : bool or callable
        ``True``: a tqdm bar on stderr; a callable is called with the number of trials
        finished after each chunk.
    chunk_trials : int
        At most this many trials per task and Parquet part (:func:`plan_chunks`).
    gait_params : bool
        Also write every complete cycle's spatiotemporal parameters
        (``out_dir/gait_params``: trial, side, cycle, parameter, value, unit; stored events,
        TOE markers, support times in s).
    fill_gaps : int, optional
        Fill marker gaps up to this many frames first
        (:func:`gaitangles.preprocess.fill_trial`, ``auto``).
    filter_spec : str, optional
        Then filter the markers (``"woltring:MSE"`` or ``"butterworth:HZ"``).
    session_of : dict, optional
        ``{absolute path: (subject values, static trial name)}``: only these trials are
        processed, each through the Plug-in Gait model with its session's calibrated
        subject (:mod:`gaitangles.sessions`).
    kinetics : bool
        Also write the kinetics (``out_dir/kinetics``: trial, frame, time and the columns
        of ``gaitangles kinetics``; the file's bones and Bodymass, plates assigned
        automatically; C3Ds read with ezc3d, the fast reader has no analogs). A trial
        without them has no rows there and a warning in its outcome.
    body_mass : float, optional
        With ``kinetics``: the body mass in kg of every trial, instead of each file's
        PROCESSING:Bodymass.
    piece_bytes : int, optional
        Split C3D trials larger than this many bytes into frame ranges computed as
        separate tasks (default: a chunk's share of the work, at least
        :data:`PIECE_MIN_BYTES`). Only the seed definition's frames are split, without
        cycles, gait parameters, kinetics, gap filling, filters or sessions (they need
        neighbouring frames); the rows equal the unsplit computation's. A split trial's
        parts are committed once every range is computed, all or none.

    Returns
    -------
    BatchResult
        ``errors.csv`` in ``out_dir`` lists the failures of this run (a header only when
        none failed). A worker that dies (a segfault, a bus error, killed) fails the
        trial it was on (``error_type`` ``WorkerDiedError``); the others go on.

    Raises
    ------
    DatasetBusyError
        Another run is writing ``out_dir``.
    DatasetMismatchError
        ``out_dir`` holds trials made with other settings or named under another root.
    OutputWriteError
        A part or ``errors.csv`` cannot be written (disk full, read-only); names it.
    SchedulerUnreachableError
        Nothing answers at ``scheduler``; nothing is created.
    """
    from ._optional import require

    require("pyarrow", "a batch dataset (Parquet)")
    from .registry import BUILTIN_NAMES, get_definition

    get_definition(definition)  # an unknown name: UnknownDefinitionError (a ValueError)
    if engine not in ("fast", "ezc3d"):
        raise ValueError(f"engine must be 'fast' or 'ezc3d', got {engine!r}")
    out = Path(out_dir).resolve()
    if out.exists() and not out.is_dir():
        raise _NoInput(f"{out}: exists and is not a folder; name a folder for the dataset")
    n_workers = workers or os.cpu_count() or 1
    executor: _Pool | _Dask | None = None
    if scheduler in (None, "", "local"):
        # the workers' server imports its modules while the inputs are listed
        from . import _forkserver

        _forkserver.start(dask=scheduler == "local")
    if scheduler == "local" and not (out / "frames").is_dir():
        # a new dataset: the cluster starts (in a thread) while the inputs are listed
        executor = _Dask(scheduler, n_workers)
    try:
        files, root = collect_trials(inputs, exclude=out)
        if session_of is not None:
            files = [f for f in files if str(f) in session_of]
        if cycles:
            cycle_columns(definition)  # fail early if the cycles module is missing
        if scheduler and scheduler != "local":
            executor = _Dask(scheduler, n_workers)  # fails fast, before anything is created
    except BaseException:
        if executor is not None:
            executor.close()
        raise
    lock = -1
    outcomes: list[TrialOutcome] = []
    named: list[tuple[Path, str]] = []
    todo: list[tuple[Path, str]] = []
    prints: dict[str, list[int]] = {}
    now: dict[str, list[int] | None] = {}
    done: set[str] | None = None  # set once the parts are checked
    bar = None
    finished = False
    try:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise _write_failure(out, exc) from exc
        lock = _lock_dataset(out)
        root, new_root = _dataset_root(out, files, root)
        split = _can_split(definition, engine, cycles=cycles,
                           gait_params=gait_params, kinetics=kinetics,
                           fill=fill_gaps is not None, filter=filter_spec is not None,
                           session=session_of is not None)
        if executor is None and not scheduler and not (out / "frames").is_dir():
            # starts while we read the parts; fewer files than workers: all of them still
            # work when a long trial is split
            few = len(files) < n_workers and not (split and any(
                f.stat().st_size > (piece_bytes or PIECE_MIN_BYTES) for f in files))
            executor = _Pool(min(n_workers, len(files)) if few else n_workers)
        _cleanup_partial(out)
        named = [(f, trial_name(f, root)) for f in files]
        prints = _read_prints(out)
        now = {n: _fingerprint(f) for f, n in named}
        stale = {n for n, fp in now.items() if n in prints and prints[n] != fp}
        done = done_trials(out, definition, cycles, gait_params, kinetics,
                           trial_options(fill_gaps, filter_spec, body_mass, kinetics,
                                         session_of is not None), stale=stale)
        todo = [(f, n) for f, n in named if n not in done]
        if todo and new_root:
            _write_if_changed(out / DATASET_META,
                              json.dumps({"root": str(root)}, indent=1) + "\n")
        chunks = plan_chunks(todo, n_workers, chunk_trials, split=split,
                             piece_bytes=piece_bytes)
        # a split trial's pieces are committed together once all are back, all or none
        pieces_of = {c[0][1]: c.piece[1] for c in chunks if isinstance(c, _Piece)}
        held: dict[str, list[Result]] = {}
        if chunks and executor is None:
            executor = (_Dask(scheduler, n_workers) if scheduler
                        else _Pool(min(n_workers, len(chunks))))
        kwargs = {"out_dir": str(out), "definition": definition, "cycles": cycles,
                  "engine": engine, "hook": os.environ.get(TEST_HOOK_ENV) == "1",
                  "gait_params": gait_params, "kinetics": kinetics}
        if body_mass is not None:
            kwargs["body_mass"] = body_mass
        if fill_gaps is not None or filter_spec is not None:
            kwargs.update(fill_gaps=fill_gaps, filter_spec=filter_spec)
        if session_of is not None:
            kwargs["session_of"] = session_of
        if definition not in BUILTIN_NAMES:  # registered in this process only
            kwargs["registered"] = get_definition(definition)
        if progress is True:
            from tqdm import tqdm

            bar = tqdm(total=len(todo), unit="trial", desc="gaitangles batch", leave=True,
                       dynamic_ncols=True)
        if chunks:
            assert executor is not None
            for result, staged in executor.run(chunks, kwargs):
                if len(result) == 1 and result[0].trial in pieces_of:
                    got = held.setdefault(result[0].trial, [])
                    got.append((result, staged))
                    if len(got) < pieces_of[result[0].trial]:
                        continue
                    result, staged = _join_pieces(held.pop(result[0].trial))
                _commit(staged)
                outcomes += result
                if bar is not None:
                    bar.update(len(result))
                elif callable(progress):
                    progress(len(result))
        finished = True
    finally:
        try:
            if bar is not None:
                bar.close()
            if executor is not None:
                executor.close()
        finally:
            if lock >= 0:
                try:
                    failed = sorted((o for o in outcomes if o.status != "ok"),
                                    key=lambda o: o.trial)
                    if not finished:  # the failures of before not retried yet stay listed
                        failed = _with_earlier_errors(out, failed, outcomes)
                    _write_errors(out, failed, quiet=not finished)
                    if done is not None:
                        _write_prints(out, prints, done, now, outcomes)
                    _cleanup_partial(out)
                finally:
                    os.close(lock)
    return BatchResult(out_dir=out, root=root, outcomes=tuple(outcomes),
                       skipped=len(named) - len(todo))


def _fingerprint(path: Path) -> list[int] | None:
    """A trial file's size (bytes) and modification time (ns), or None (unreadable)."""
    try:
        st = path.stat()
    except OSError:
        return None
    return [int(st.st_size), int(st.st_mtime_ns)]


def _read_prints(out: Path) -> dict[str, list[int]]:
    """The fingerprints :data:`FILES_META` records (none when absent or unreadable)."""
    try:
        data = json.loads((out / FILES_META).read_text(encoding="utf-8"))["trials"]
    except (OSError, ValueError, KeyError, TypeError):
        return {}
    return {str(k): v for k, v in data.items()} if isinstance(data, dict) else {}


def _write_prints(out: Path, prints: dict[str, list[int]], done: set[str],
                  now: dict[str, list[int] | None], outcomes: list[TrialOutcome]) -> None:
    """Record the fingerprint of every trial in the dataset that has one: those of the
    trials still done from before, and those written by this run (as listed). Not
    written when nothing changes or cannot be written (then a changed file is not seen)."""
    keep = {n: fp for n, fp in prints.items() if n in done}
    for o in outcomes:
        fp = now.get(o.trial)
        if o.status == "ok" and fp is not None:
            keep[o.trial] = fp
    if not keep and not (out / FILES_META).exists():
        return
    try:
        _write_if_changed(out / FILES_META, json.dumps(
            {"trials": dict(sorted(keep.items()))}, separators=(",", ":")) + "\n")
    except (OSError, GaitAnglesError):
        pass


def _join_pieces(results: list[Result]) -> Result:
    """One trial's outcome and staged parts from the results of all its pieces: the
    parts when every piece succeeded, else the first failure (the parts are removed)."""
    outcomes = [r[0][0] for r in results]
    staged = [s for _, st in results for s in st]
    failed = [o for o in outcomes if o.status != "ok"]
    if failed:
        for tmp, _ in staged:
            _remove(Path(tmp))
        return [failed[0]], []
    first = outcomes[0]
    joined = dataclasses.replace(
        first, n_frames=sum(o.n_frames for o in outcomes),
        n_gap_frames=sum(o.n_gap_frames for o in outcomes),
        warnings=tuple(dict.fromkeys(w for o in outcomes for w in o.warnings)))
    return [joined], staged


def _with_earlier_errors(out: Path, failed: list[TrialOutcome],
                         outcomes: list[TrialOutcome]) -> list[TrialOutcome]:
    """``failed`` and the rows of the existing errors.csv whose file this (interrupted)
    run did not reach, so that an interruption does not drop a failure from the list:
    such a file is still not in the dataset. Sorted by path."""
    try:
        rows = list(csv.reader(io.StringIO((out / "errors.csv").read_text(encoding="utf-8"))))
    except (OSError, UnicodeDecodeError, csv.Error):
        return failed
    if not rows or rows[0] != ["path", "error_type", "message"]:
        return failed
    reached = {o.path for o in outcomes} | {o.path for o in failed}
    from .trial import display_text

    reached |= {display_text(p) for p in reached}
    earlier = [TrialOutcome("", r[0], "failed", error_type=r[1], message=r[2])
               for r in rows[1:] if len(r) == 3 and r[0] not in reached]
    return sorted([*failed, *earlier], key=lambda o: o.path)


def _write_errors(out: Path, failed: list[TrialOutcome], quiet: bool = False) -> None:
    """Write errors.csv unless it already holds the same (a complete dataset on a read-only
    disk stays readable); ``quiet``: a failure does not hide the error on its way out."""
    try:
        _write_if_changed(out / "errors.csv", _errors_text(failed))
    except OSError:
        if not quiet:
            raise
