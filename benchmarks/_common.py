"""Helpers shared by the benchmark scripts: real-trial tiling and the machine line.

Timing (best of N) is in ``_timing.py``.
"""

from __future__ import annotations

import os
import platform
from collections.abc import Mapping

import numpy as np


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
