"""Per-trial cost on the real-trial archive, against the per-file floor (issue 15 item 1).

    python benchmarks/bench_trial_cost.py [--copies 5] [--repeat 5] [--profile]
        [--compare-src DIR] [--batch] [--collector] [--cpu]

The archive is ``--copies`` hard-linked copies of every C3D of ``../shared/data`` (the
issue's 210-trial archive: five copies of the 42 files then; 48 files today). Timed in
this process, interleaved, best of ``--repeat`` rounds per configuration:

* ``floor``: what any reader of these trials must do per file: open it, map it, read
  the header, walk the parameter section to POINT:LABELS (names and offsets only),
  decode the labels and copy the POINT columns of the 19 seed markers out of the map
  (raw words, no decoding, no checks). The issue's target: the per-trial cost within 3x
  of this, <= 2.5 ms per trial.
* ``read``: ``batch``'s reading step (``gaitangles.batch._read``: the fast reader, the
  seed markers, every check of the layout, the Trial with its events and subject).
* ``read + angles``: ``batch.trial_tables`` (read, 18 seed angles, the frame table).
* ``worker``: ``batch.process_chunk`` over the archive in the chunks one worker gets
  (read, angles of the whole chunk in one call, tables, Arrow, a Parquet part written
  and renamed): a worker's whole per-trial cost, without the pool's start-up (the
  dataset is removed after each round, outside the timing).
* ``--batch``: also ``run_batch(workers=1)`` whole (pool start-up included; 3 runs).
* ``--collector``: also ``worker`` with Python's garbage collector running while the
  chunks are computed (``batch._compute_chunk`` pauses it): what the pause saves.

``--compare-src DIR`` imports another checkout's ``src/gaitangles`` (e.g. ``git archive
a7bc08f src | tar -x -C DIR``) as ``gaitangles_base`` and times its ``read``, ``read +
angles`` and ``worker`` in the same rounds: the before/after ratio on a busy machine.
``--cpu`` takes the ratios from this process's CPU time instead of wall-clock time (a
shared machine: other processes' time on the core is not counted). ``--profile`` prints
cProfile's top functions for ``read + angles`` of a typical trial.
"""

from __future__ import annotations

import argparse
import importlib
import mmap
import shutil
import statistics
import struct
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import _synth  # noqa: E402
from _common import machine  # noqa: E402

from gaitangles.batch import _markers_needed  # noqa: E402

#: the 19 markers batch reads for the seed definition
SEED_MARKER_SET = frozenset(_markers_needed("seed") or ())

TYPICAL = "biomechZoo/HC002D/Straight/HC002D06.c3d"


def archive(copies: int) -> tuple[Path, list[Path]]:
    """``copies`` hard-linked copies of every C3D of ../shared/data (cached folder)."""
    from bench_batch import real_archive

    folder = real_archive(copies)
    return folder, sorted(folder.rglob("*.c3d"))


def floor_read(path: Path, wanted: frozenset[str] = SEED_MARKER_SET) -> int:
    """The per-file floor: open, map, header, walk to POINT:LABELS, copy the columns.

    Returns the number of columns copied (so that nothing is optimised away).
    """
    with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        pstart = (mm[0] - 1) * 512
        processor = mm[pstart + 3]
        end = ">" if processor == 86 else "<"
        n_points, n_analog, first, last = struct.unpack_from(end + "4H", mm, 2)
        # the scale's sign (float storage when negative): its high byte is byte 15
        # (Intel), 13 (DEC: 16-bit words swapped) or 12 (SGI, big-endian)
        is_float = mm[{84: 15, 85: 13, 86: 12}.get(processor, 15)] & 0x80
        data_block = struct.unpack_from(end + "H", mm, 16)[0]
        section = mm[pstart : pstart + mm[pstart + 2] * 512]
        labels = _floor_labels(section, end)
        index = [i for i, lab in enumerate(labels[:n_points])
                 if lab.rpartition(":")[2] in wanted]
        n_frames = last - first + 1
        unit = 16 if is_float else 8
        frame_bytes = (4 * n_points + n_analog) * unit // 4
        raw = np.frombuffer(mm, np.uint8, n_frames * frame_bytes, (data_block - 1) * 512)
        units = raw.reshape(n_frames, frame_bytes)[:, : n_points * unit].view(
            np.complex128 if is_float else np.int64)
        block = np.empty((len(index), n_frames), dtype=units.dtype)
        for j, c in enumerate(index):
            block[j] = units[:, c]
        del units, raw
    return len(index)


def _floor_labels(section: bytes, end: str) -> list[str]:
    """POINT:LABELS (then LABELS2...) found by names and offsets alone (no checks)."""
    pos, point, found = 4, None, {}
    big = end == ">"
    n = len(section)
    while pos + 4 <= n:
        n_chars = section[pos]
        gid = section[pos + 1]
        if n_chars == 0 or gid == 0:
            break
        if n_chars > 127:
            n_chars = 256 - n_chars
        at = pos + 2 + n_chars
        if gid > 127:
            if section[pos + 2 : at] == b"POINT":
                point = gid - 256
        elif point is not None and gid == -point and section[pos + 2 : pos + 8] == b"LABELS":
            ndim = section[at + 3]
            width = section[at + 4]
            count = section[at + 5] if ndim > 1 else 1
            data = at + 4 + ndim
            text = section[data : data + width * count].decode("latin-1")
            found[section[pos + 2 : at]] = [text[i : i + width].strip()
                                            for i in range(0, width * count, width)]
        offset = (section[at] << 8 | section[at + 1]) if big else (
            section[at] | section[at + 1] << 8)
        if offset == 0 or offset > 32767:
            break
        pos = at + offset
    out = list(found.get(b"LABELS", []))
    k = 2
    while f"LABELS{k}".encode() in found:
        out += found[f"LABELS{k}".encode()]
        k += 1
    return out


def _quiet(fn: Callable[[Path], Any]) -> Callable[[Path], Any]:
    def run(path: Path) -> Any:
        try:
            return fn(path)
        except Exception:  # statics without the seed's markers fail, every time alike
            return None
    return run


#: Datasets the ``worker`` loops wrote, removed between rounds (outside the timing).
_CLEANUP: list[Path] = []


def _clean() -> None:
    while _CLEANUP:
        shutil.rmtree(_CLEANUP.pop(), ignore_errors=True)


def configurations(mod: str, folder: Path, files: list[Path], tag: str,
                   collector: bool = False) -> dict[str, Callable[[], Any]]:
    """The timed loops of one gaitangles package (``gaitangles`` or ``gaitangles_base``)."""
    batch = importlib.import_module(f"{mod}.batch")
    read = _quiet(lambda p: batch._read(p, "seed", "fast"))
    tables = _quiet(lambda p: batch.trial_tables(p, p.name, "seed", False, "fast"))
    chunks = batch.plan_chunks([(f, str(f.relative_to(folder))) for f in files], 1)

    def worker() -> None:
        # the dataset is removed after the round's timing (_CLEANUP): deleting a
        # dataset is no part of a worker's cost (it was timed before 17 Dec, 17:00 UTC)
        out = Path(tempfile.mkdtemp(prefix="gaitangles-cost-"))
        _CLEANUP.append(out)
        for chunk in chunks:
            batch.process_chunk(chunk, str(out), "seed", False, "fast")

    loops = {
        f"read{tag}": lambda: [read(f) for f in files],
        f"read + angles{tag}": lambda: [tables(f) for f in files],
        f"worker{tag}": worker,
    }
    plain = getattr(batch._compute_chunk, "__wrapped__", None)
    if collector and plain is not None:
        def worker_collecting() -> None:  # the chunk computed with the collector running
            out = Path(tempfile.mkdtemp(prefix="gaitangles-cost-"))
            _CLEANUP.append(out)
            for chunk in chunks:
                batch._commit(plain(chunk, str(out), "seed", False, "fast")[1])

        loops[f"worker, collector on{tag}"] = worker_collecting
    return loops


def run_batch_once(folder: Path) -> float:
    from gaitangles.batch import run_batch

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run_batch([folder], Path(tmp) / "ds", workers=1, progress=False)
        return time.perf_counter() - t0


def profile_typical(mod: str = "gaitangles") -> None:
    import cProfile
    import pstats

    batch = importlib.import_module(f"{mod}.batch")
    path = _synth.REAL_DATA / TYPICAL
    for _ in range(3):
        batch.trial_tables(path, path.name, "seed", False, "fast")
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(200):
        batch.trial_tables(path, path.name, "seed", False, "fast")
    prof.disable()
    print(f"\ncProfile of read + angles of {TYPICAL} ({mod}), 200 calls:")
    stats = pstats.Stats(prof)
    total = stats.total_tt  # type: ignore[attr-defined]
    calls = sum(v[1] for v in stats.stats.values()) / 200  # type: ignore[attr-defined]
    print(f"  {total / 200 * 1e3:.3f} ms per call under the profiler, "
          f"{calls:.0f} function calls per trial")
    for (file, _, name), v in stats.stats.items():  # type: ignore[attr-defined]
        if name in ("check_c3d_layout", "read_c3d_fast", "compute_angles", "assemble_trial",
                    "parameter_groups", "segment_length_problem") and mod in file:
            print(f"  {name:<24} {v[3] / total * 100:5.1f} % of the time (cumulative)")
    stats.sort_stats("tottime").print_stats(12)


def main() -> None:
    # the archives are hard links of one set of files on purpose (copies that cost no
    # disk): batch's warning that they are is expected here
    warnings.filterwarnings("ignore", message=r".*hard links of other inputs")
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--copies", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--batch", action="store_true")
    ap.add_argument("--collector", action="store_true",
                    help="also time the worker with the garbage collector running during "
                    "its chunks (the pause of batch._compute_chunk undone)")
    ap.add_argument("--cpu", action="store_true",
                    help="ratios from the process's CPU time (a busy machine), not wall-clock")
    ap.add_argument("--compare-src", type=Path, default=None,
                    help="a folder holding gaitangles_base/ (another checkout's package)")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    folder, files = archive(args.copies)
    n = len(files)
    print(machine())
    print(f"archive: {n} real C3D files ({args.copies} copies of {n // max(args.copies, 1)})")
    configs: dict[str, Callable[[], Any]] = {
        "floor": lambda: [floor_read(f) for f in files]}
    configs.update(configurations("gaitangles", folder, files, "", args.collector))
    if args.compare_src is not None:
        sys.path.insert(0, str(args.compare_src))
        configs.update(configurations("gaitangles_base", folder, files, " (base)"))
    for fn in configs.values():  # warm up: imports, page cache
        fn()
    _clean()
    times: dict[str, list[float]] = {k: [] for k in configs}
    cpu: dict[str, list[float]] = {k: [] for k in configs}
    for _ in range(args.repeat):
        for name, fn in configs.items():
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            times[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
            _clean()
    # on a shared machine the process's CPU time is the steadier figure (wall-clock time
    # includes the time other processes held the core); both are printed
    best = {k: min(v) for k, v in (cpu if args.cpu else times).items()}
    what = "CPU time of this process" if args.cpu else "wall-clock"
    print(f"\n{what}, best of {args.repeat} rounds")
    print(f"{'':<26} {'ms/trial':>9} {'x floor':>8} {'wall ms/trial':>14} {'CPU ms/trial':>13}")
    for name, t in best.items():
        print(f"{name:<26} {t / n * 1e3:9.3f} {t / best['floor']:8.2f} "
              f"{min(times[name]) / n * 1e3:14.3f} {min(cpu[name]) / n * 1e3:13.3f}")
    if args.compare_src is not None:
        for step in ("read", "read + angles", "worker"):
            print(f"{step}: base / now = {best[step + ' (base)'] / best[step]:.2f}x")
    if "worker, collector on" in best:
        print(f"worker: collector on / paused = "
              f"{best['worker, collector on'] / best['worker']:.2f}x")
    print(f"target: worker <= 3x floor and <= 2.5 ms per trial; now "
          f"{best['worker'] / best['floor']:.2f}x, {best['worker'] / n * 1e3:.2f} ms")
    if args.batch:
        runs = [run_batch_once(folder) for _ in range(3)]
        t = statistics.median(runs)
        print(f"run_batch(workers=1), pool start-up included: {t:.2f} s wall-clock, "
              f"{t / n * 1e3:.2f} ms/trial, {t / min(times['floor']):.2f}x the floor's "
              "wall-clock time")
    if args.profile:
        profile_typical()
        if args.compare_src is not None:
            profile_typical("gaitangles_base")


if __name__ == "__main__":
    main()
