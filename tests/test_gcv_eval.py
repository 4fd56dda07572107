"""The gcv-spline's GCV evaluation on long runs (the steady-factor solve) equals the plain
formula: ``solveh_banded`` of the whole system and the residual ``y - B c`` summed.

From :data:`~gaitangles.preprocess.woltring.FAST_SOLVE_N` samples on, each GCV evaluation
factors only the ends of ``C + p G`` and runs the settled Cholesky row as an IIR filter
(preprocess/woltring.py, :func:`solve_penalised`). Oracle: the literal formula. The
tolerance is 1e-10 relative on GCV; where the literal formula's own rounding (the same
system scaled by 3, the same numbers in exact arithmetic) exceeds 1e-11 (a smooth real
centre of mass near interpolation, whose residual is at the rounding of the positions),
the bar is ten times that rounding.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_file


def _plain_gcv(y: np.ndarray, logp: float, scale: float = 1.0) -> float:
    from scipy.linalg import solveh_banded

    from gaitangles.preprocess.woltring import influence_trace, smoothing_matrices

    n, k = y.shape
    b, c, g = smoothing_matrices(n)
    p = 10.0**logp
    coef = solveh_banded(scale * c + (scale * p) * g, scale * (b.T @ y), check_finite=False)
    rss = float(np.sum((y - b @ coef) ** 2))
    return rss / (n * k) / (1.0 - influence_trace(n, logp) / n) ** 2


def _rel(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


def _tiled_com(n: int, segment: str) -> np.ndarray:
    """A real centre of mass (the shipped trial's, from its stored bones) tiled to n
    frames, as benchmarks/bench_kinetics.py tiles the trial."""
    import gaitangles as ga
    from gaitangles.kinetics.dynamics import leg_geometry

    t = ga.read_trial(ga.example_path())
    y = leg_geometry(t.markers, "L")[f"c_{segment}"]
    assert np.isfinite(y).all()
    return np.ascontiguousarray(np.tile(y, (-(-n // len(y)), 1))[:n])


def _synthetic(kind: str, n: int = 20_000) -> np.ndarray:
    rng = np.random.default_rng(7)
    t = np.arange(n) / 100.0
    if kind == "sines":
        return 100.0 * np.sin(np.outer(t, [0.7, 1.3, 2.1])) + rng.normal(0.0, 0.1, (n, 3))
    if kind == "walk":
        return np.cumsum(rng.normal(0.0, 1.0, (n, 3)), axis=0)
    return rng.normal(0.0, 1.0, (n, 3))


LOGP = [float(x) for x in np.arange(-6.0, 6.001, 0.5)]


def _check_long(y: np.ndarray) -> None:
    from gaitangles.kinetics.dynamics import _gcv_evaluator
    from gaitangles.preprocess.woltring import FAST_SOLVE_N, _steady_factor, smoothing_matrices

    n = len(y)
    assert n + 4 >= FAST_SOLVE_N  # the default evaluator takes the steady solve
    _, c, g = smoothing_matrices(n)
    gcv, _ = _gcv_evaluator(y)
    steady = 0
    for lp in LOGP:
        steady += _steady_factor(c, g, 10.0**lp) is not None
        assert _rel(gcv(lp)[0], _plain_gcv(y, lp)) <= 1e-10, lp
    # the steady solve is what was compared on most of the range (large p falls back)
    assert steady >= 18


@pytest.mark.parametrize("segment", ["foot", "shank", "thigh"])
def test_gcv_equals_plain_formula_real_com_tiled(segment: str) -> None:
    _check_long(_tiled_com(10_000, segment))


@pytest.mark.parametrize("kind", ["sines", "walk", "noise"])
def test_gcv_equals_plain_formula_synthetic(kind: str) -> None:
    _check_long(_synthetic(kind))


@pytest.mark.parametrize("rel", ["BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d",
                                 "gaitalytics/test_small.c3d"])
def test_gcv_equals_plain_formula_real_com_forced(rel: str) -> None:
    """A real trial's own centres of mass (shorter than FAST_SOLVE_N, so the steady solve
    is forced with fast_from=0 wherever its rows settle within a quarter of the run)."""
    import gaitangles as ga
    from gaitangles.kinetics.dynamics import _finite_runs, _gcv_evaluator, leg_geometry
    from gaitangles.preprocess.woltring import _steady_factor, smoothing_matrices

    t = ga.read_trial(shared_file(rel))
    compared = 0
    for side in "LR":
        for segment in ("foot", "shank", "thigh"):
            com = leg_geometry(t.markers, side)[f"c_{segment}"]
            a, b = max(_finite_runs(com), key=lambda r: r[1] - r[0])
            y = com[a:b]
            _, c, g = smoothing_matrices(len(y))
            gcv, _ = _gcv_evaluator(y, fast_from=0)
            for lp in LOGP:
                if _steady_factor(c, g, 10.0**lp) is None:
                    continue
                compared += 1
                plain = _plain_gcv(y, lp)
                own = _rel(_plain_gcv(y, lp, scale=3.0), plain)
                assert _rel(gcv(lp)[0], plain) <= max(1e-10, 10.0 * own), (side, segment, lp)
    assert compared >= 30


def test_steady_solve_coefficients() -> None:
    """The coefficients themselves, against solveh_banded, relative to their size."""
    from scipy.linalg import solveh_banded

    from gaitangles.preprocess.woltring import smoothing_matrices, solve_penalised

    y = _synthetic("sines", 8000)
    b, c, g = smoothing_matrices(len(y))
    rhs = np.asarray(b.T @ y)
    for lp in (-6.0, -3.0, -1.0, 0.0, 1.0, 2.0, 3.0):
        p = 10.0**lp
        got = solve_penalised(c, g, p, rhs)
        want = solveh_banded(c + p * g, rhs)
        assert np.max(np.abs(got - want)) <= 1e-9 * np.max(np.abs(want)), lp


def test_short_and_large_p_fall_back_bit_for_bit() -> None:
    from scipy.linalg import solveh_banded

    from gaitangles.preprocess.woltring import _steady_factor, smoothing_matrices, solve_penalised

    for n, lp in ((300, 0.0), (20_000, 6.0)):
        y = _synthetic("walk", n)
        b, c, g = smoothing_matrices(n)
        rhs = np.asarray(b.T @ y)
        if n > 1000:
            assert _steady_factor(c, g, 10.0**lp) is None  # the gain bound
        got = solve_penalised(c, g, 10.0**lp, rhs)
        assert np.array_equal(got, solveh_banded(c + 10.0**lp * g, rhs, check_finite=False))


def test_initial_state_continues_the_recursion() -> None:
    """lfilter from _initial_state continues a recursion run in one piece (scipy's
    lfiltic is the reference for the state)."""
    from scipy.signal import lfilter, lfiltic

    from gaitangles.preprocess.woltring import _initial_state

    rng = np.random.default_rng(3)
    a = np.array([2.0, -0.9, 0.3, -0.05, 0.01, 0.002])
    x = rng.normal(size=(400, 2))
    whole = lfilter([1.0], a, x, axis=0)
    zi = _initial_state(a / a[0], whole[199:194:-1])
    for col in range(2):
        np.testing.assert_allclose(zi[:, col], lfiltic([1.0], a, whole[199:194:-1, col]),
                                   rtol=1e-14, atol=1e-15)
    rest = lfilter([1.0], a, x[200:], axis=0, zi=zi)[0]
    np.testing.assert_allclose(rest, whole[200:], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("n", [16, 17, 40, 2000, 10_001])
def test_spline_at_samples_equals_the_sparse_design_product(n: int, monkeypatch) -> None:
    """The stencil product (interior 5-tap convolution, dense ends) is ``B @ coef`` to
    rounding: 1e-15 of the coefficients' size (measured 2e-17 - 6e-17), from the least
    length it applies to (forced down to 16 here) to 10^4 samples."""
    from gaitangles.preprocess import woltring

    monkeypatch.setattr(woltring, "STENCIL_N", 16)
    b = woltring.smoothing_matrices(n)[0]
    coef = np.random.default_rng(n).normal(size=(n + 4, 3)) * 1000.0
    ours = woltring.spline_at_samples(coef)
    assert ours.shape == (n, 3)
    assert np.max(np.abs(ours - b @ coef)) <= 1e-15 * np.max(np.abs(coef))


def test_spline_at_samples_short_is_the_sparse_product() -> None:
    """Below STENCIL_N samples the sparse product itself (bit for bit)."""
    from gaitangles.preprocess import woltring

    n = woltring.STENCIL_N - 1
    b = woltring.smoothing_matrices(n)[0]
    coef = np.random.default_rng(3).normal(size=(n + 4, 2))
    assert np.array_equal(woltring.spline_at_samples(coef), b @ coef)


def test_steady_solve_takes_any_memory_order() -> None:
    """A Fortran-ordered right-hand side gives the C-ordered one's solution bit for bit
    (the backward pass writes through a flat view of its output, which must be C order:
    with ``empty_like`` of an F-ordered input the write went to a copy and the interior
    rows stayed uninitialised)."""
    from gaitangles.preprocess.woltring import (
        FAST_SOLVE_N,
        smoothing_matrices,
        solve_penalised,
    )

    n = FAST_SOLVE_N + 900
    b, c, g = smoothing_matrices(n)
    y = np.cumsum(np.random.default_rng(5).normal(size=(n, 3)), axis=0)
    rhs = np.asarray(b.T @ y)
    ref = solve_penalised(c, g, 0.2, np.ascontiguousarray(rhs))
    assert np.array_equal(solve_penalised(c, g, 0.2, np.asfortranarray(rhs)), ref)
    assert np.array_equal(solve_penalised(c, g, 0.2, rhs[::-1][::-1]), ref)
