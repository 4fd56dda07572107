"""Timing helpers shared by the benchmarks (best of N wall-clock runs, same process)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


def best_of(fn: Callable[[], Any], repeat: int = 5, warmup: int = 1) -> float:
    """Best wall-clock seconds of ``repeat`` calls after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def row(name: str, seconds: float, frames: int, baseline: float) -> str:
    """One line: name, ms, frames/s, time as a multiple of the baseline's time."""
    return (f"{name:<44} {seconds * 1e3:10.2f} ms {frames / seconds / 1e6:9.4f} Mframes/s "
            f"{seconds / baseline:9.3g}x")
