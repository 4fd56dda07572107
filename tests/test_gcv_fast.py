"""The fast GCV search of the gcv-spline against a slow, readable reference.

The reference runs the same search (GCVSPL's, ``dynamics.gcvspl_search``) over a plain
evaluator that recomputes ``B^T y`` and solves afresh at every ``p``; the fast one reuses
``B^T y``, the traces and the winning solve. They must choose the same ``log10 p`` (the
fast evaluator performs the same floating-point operations at the points it evaluates, so
the tolerance is 1e-10 relative, not a statistical one).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_file


def reference_gcv_log10p(y: np.ndarray) -> float:
    """GCVSPL's search over a plain GCV evaluator (a fresh ``B^T y`` and solve at every p)."""
    from scipy.linalg import solveh_banded

    from gaitangles.kinetics.dynamics import gcvspl_search
    from gaitangles.preprocess.woltring import influence_trace, smoothing_matrices

    y = np.asarray(y, dtype=np.float64)
    n, k = y.shape
    b, c, g = smoothing_matrices(n)

    def gcv(logp: float) -> float:
        coef = solveh_banded(c + 10.0**logp * g, b.T @ y)
        s = b @ coef
        dof = 1.0 - influence_trace(n, logp) / n
        return float(np.sum((y - s) ** 2)) / (n * k) / max(dof, 1e-300) ** 2

    return gcvspl_search(gcv, n)


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-10 * max(abs(a), abs(b), 1.0)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("n", [7, 40, 337, 1200])
def test_fast_gcv_equals_reference_random(seed: int, n: int) -> None:
    from gaitangles.kinetics.dynamics import gcv_log10p

    rng = np.random.default_rng(seed)
    t = np.arange(n) / 100.0
    freq = rng.uniform(0.5, 3.0, 3)
    noise = 10.0 ** rng.uniform(-3, 0)
    y = 100.0 * np.sin(np.outer(t, freq)) + rng.normal(0.0, noise, (n, 3))
    if seed % 2:  # a walk of steps and a pure-noise signal take other paths of the walk
        y = rng.normal(0.0, 1.0, (n, 3)) if seed == 5 else np.cumsum(y, axis=0)
    assert _close(gcv_log10p(y), reference_gcv_log10p(y))


@pytest.mark.parametrize("marker", ["LANK", "RHEE", "LKNE", "RASI"])
def test_fast_gcv_equals_reference_real(marker: str) -> None:
    import gaitangles as ga
    from gaitangles.kinetics.dynamics import gcv_log10p

    trial = ga.read_trial(shared_file("biomechZoo/HC002D/Straight/HC002D06.c3d"))
    y = np.asarray(trial.markers[marker], dtype=np.float64)
    ok = np.isfinite(y).all(axis=1)
    y = y[np.argmax(ok):][: int(np.argmin(ok[np.argmax(ok):])) or None]
    assert len(y) > 100 and np.isfinite(y).all()
    assert _close(gcv_log10p(y), reference_gcv_log10p(y))


@pytest.mark.parametrize("seed", range(4))
def test_gcv_spline_second_derivative_equals_reference(seed: int) -> None:
    """The derivative from the search's own solve equals a fresh solve at the chosen p."""
    from scipy.interpolate import BSpline

    from gaitangles.kinetics.dynamics import _woltring_coefficients, gcv_spline_second_derivative

    rng = np.random.default_rng(seed)
    n, rate = 500, 100.0
    t = np.arange(n) / rate
    y = 100.0 * np.sin(np.outer(t, rng.uniform(0.5, 3.0, 3))) + rng.normal(0.0, 0.1, (n, 3))
    coef = _woltring_coefficients(y, 10.0 ** reference_gcv_log10p(y))
    knots = np.concatenate((np.zeros(6), np.arange(1.0, n - 1.0), np.full(6, n - 1.0)))
    expected = BSpline(knots, coef, 5)(np.arange(n, dtype=np.float64), 2) * rate * rate
    got = gcv_spline_second_derivative(y, rate)
    np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-10 * np.abs(expected).max())
