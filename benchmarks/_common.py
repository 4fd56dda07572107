"""Helpers shared by the benchmark scripts: best-of-N timing and real-trial tiling."""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable, Mapping

import numpy as np


def best_of(fn: Callable[[], object], repeat: int = 5) -> float:
    """Smallest wall time of ``repeat`` calls, in seconds (least disturbed by noise)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def tile_markers(
    markers: Mapping[str, np.ndarray], labels: list[str], n: int
) -> dict[str, np.ndarray]:
    """Repeat a real trial's markers to ``n`` frames (contiguous (n, 3) float64)."""
    out = {}
    for k in labels:
        a = np.asarray(markers[k], dtype=np.float64)
        reps = -(-n // a.shape[0])
        out[k] = np.ascontiguousarray(np.tile(a, (reps, 1))[:n])
    return out


def machine() -> str:
    cpu = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"numpy {np.__version__}"
    )
