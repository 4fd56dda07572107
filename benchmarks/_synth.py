"""Synthetic long trials for the benchmarks: a real trial tiled to many frames.

The real trial is the one shipped with gaitangles (``test_small.c3d``, Nexus 2.10, 337
frames at 100 Hz, 191 points: markers, PiG virtual markers and model outputs). Files are
written with ezc3d (the project's writer); captures longer than 65535 frames also carry
``TRIAL:ACTUAL_START_FIELD`` / ``ACTUAL_END_FIELD`` (two 16-bit words), as Vicon writes
them, because the 16-bit header cannot hold the count (ezc3d 1.7 reads only 65535).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

import gaitangles
from gaitangles.angles import SEED_MARKERS

#: The real files (../shared/data next to the repository, or $GAITANGLES_SHARED/data).
REAL_DATA = Path(os.environ.get("GAITANGLES_SHARED",
                                Path(__file__).resolve().parents[2] / "shared")) / "data"

#: The 19 distinct markers the seed's angles use (PiG virtual markers and KNE, ANK).
SEED = sorted({m for labels in SEED_MARKERS.values() for m in labels})


def cache_dir() -> Path:
    """Where generated files are kept between runs (``$GAITANGLES_BENCH_DIR`` or tmp)."""
    default = Path(tempfile.gettempdir()) / "gaitangles-bench"
    d = Path(os.environ.get("GAITANGLES_BENCH_DIR", default))
    d.mkdir(parents=True, exist_ok=True)
    return d


def example_points(n_points: int | None = None) -> tuple[list[str], np.ndarray]:
    """Labels and (4, n_points, 337) points of the example trial, as ezc3d reads them.

    ``n_points``: keep the 19 seed markers and the first other labels up to this many
    (e.g. 39, the marker count of the issue's 62 MB file); ``None`` keeps all 191.
    """
    import ezc3d

    c = ezc3d.c3d(str(gaitangles.example_path()))
    labels = list(c["parameters"]["POINT"]["LABELS"]["value"])
    pts = np.asarray(c["data"]["points"])
    if n_points is not None:
        keep = [i for i, lab in enumerate(labels) if lab in SEED]
        keep += [i for i, lab in enumerate(labels) if lab not in SEED][: n_points - len(keep)]
        keep.sort()
        labels = [labels[i] for i in keep]
        pts = pts[:, keep, :]
    return labels, pts


def tiled_trial(n_frames: int, n_points: int | None = 39) -> Path:
    """A C3D of ``n_frames`` frames (the example tiled), written once and cached."""
    tag = "all" if n_points is None else str(n_points)
    path = cache_dir() / f"tiled_{n_frames}_{tag}.c3d"
    if path.exists():
        return path
    import ezc3d

    labels, pts = example_points(n_points)
    reps = -(-n_frames // pts.shape[2])
    data = np.tile(pts, (1, 1, reps))[:, :, :n_frames].copy()
    # 0.05 mm of noise, so that no two tiles are equal (a repeated tile would flatter
    # Parquet's dictionary encoding and compression)
    rng = np.random.default_rng(n_frames)
    data[:3] += rng.normal(0.0, 0.05, size=data[:3].shape).astype(np.float32)
    data[3] = np.where(np.isnan(data[0]), -1.0, 0.0)
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = labels
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    for name, value in (("ACTUAL_START_FIELD", 1), ("ACTUAL_END_FIELD", n_frames)):
        lo = value & 0xFFFF
        p = ezc3d.ezc3d.Parameter(name, "")
        # int16 words, as Vicon writes them (a Python list would be stored as floats,
        # whose negative low word no reader takes as unsigned)
        p.set(ezc3d.ezc3d.VecInt([lo - 65536 if lo > 32767 else lo, value >> 16]), [2])
        c._storage["parameters"].add_parameter("TRIAL", p)
    c["data"]["points"] = data
    tmp = path.with_name(path.stem + ".part.c3d")  # ezc3d appends .c3d to other names
    c.write(str(tmp))
    os.replace(tmp, path)
    return path


def archive(n_trials: int, n_frames: int, n_points: int | None = None) -> Path:
    """A folder of ``n_trials`` copies of a tiled trial (hard links when possible)."""
    tag = "all" if n_points is None else str(n_points)
    folder = cache_dir() / f"archive_{n_trials}x{n_frames}_{tag}"
    if folder.exists() and len(list(folder.glob("*.c3d"))) == n_trials:
        return folder
    folder.mkdir(exist_ok=True)
    src = (gaitangles.example_path() if n_frames == 337 and n_points is None
           else tiled_trial(n_frames, n_points))
    for i in range(n_trials):
        dst = folder / f"trial{i:05d}.c3d"
        if not dst.exists():
            try:
                os.link(src, dst)
            except OSError:
                dst.write_bytes(src.read_bytes())
    return folder


def mmap_bound(path: Path) -> np.ndarray:
    """The read bound: map the file's POINT block and copy x, y, z of every point to
    float64 (header offsets only; no parameter, no label, no gap handling).

    Returns the (n_frames, n_points, 3) array (so the copy is not optimised away).
    """
    import struct

    with open(path, "rb") as fh:
        head = fh.read(512)
        fh.seek((head[0] - 1) * 512)
        fh.read(4)
    n_points, n_analog = struct.unpack("<2H", head[2:6])
    data_block = struct.unpack("<H", head[16:18])[0]
    offset = (data_block - 1) * 512
    stride = 4 * n_points + n_analog
    n_frames = (path.stat().st_size - offset) // (4 * stride)
    mm = np.memmap(path, dtype="<f4", mode="r", offset=offset, shape=(n_frames, stride))
    pts = mm[:, : 4 * n_points].reshape(n_frames, n_points, 4)
    return pts[:, :, :3].astype(np.float64)
