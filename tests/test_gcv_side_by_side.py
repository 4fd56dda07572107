"""GCVSPL's walks run side by side (``dynamics._gcv_searches``) give each signal's search
alone (``dynamics._gcv_search``), bit for bit.

Below ``STENCIL_N`` samples the walks of several signals of one length share each step's
LAPACK solve and sparse product (one call with all their columns); the oracle is the
search of each signal on its own, the path every signal took before. Equality is exact
(``numpy.array_equal``): the solve runs column by column and the residual is summed over
each signal's own columns, so nothing but the grouping changes.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_file


def _coms(rel: str) -> list[np.ndarray]:
    """The six segments' centres of mass of a real trial (its stored bones)."""
    import gaitangles as ga
    from gaitangles.kinetics.dynamics import leg_geometry

    t = ga.read_trial(shared_file(rel))
    return [leg_geometry(t.markers, side)[f"c_{seg}"] for side in "LR"
            for seg in ("foot", "shank", "thigh")]


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))


@pytest.mark.parametrize("rel", ["gaitalytics/test_small.c3d",
                                 "openma-data/plugingait/PiGKadMed_Motion.c3d",
                                 "BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d"])
def test_searches_side_by_side_equal_alone(rel: str) -> None:
    """The six segments of real walks: the chosen log10 p and the coefficients. In each
    file the walk ends past GCV_P_MIN for some segments and is refined by Brent's method
    inside its bracket for others, so both ends of the walk are covered."""
    from gaitangles.kinetics.dynamics import GCV_P_MIN, _finite_runs, _gcv_search, _gcv_searches

    ys = []
    for com in _coms(rel):
        a, b = max(_finite_runs(com), key=lambda r: r[1] - r[0])
        ys.append(com[a:b])
    assert len({len(y) for y in ys}) == 1
    together = _gcv_searches(ys)
    alone = [_gcv_search(y) for y in ys]
    for (lp, coef), (lp0, coef0) in zip(together, alone, strict=True):
        assert lp == lp0
        assert _same(np.asarray(coef), np.asarray(coef0))
    floor = np.log10(GCV_P_MIN)
    assert any(lp < floor for lp, _ in alone) and any(lp > floor for lp, _ in alone)


def test_searches_diverging_walks_and_widths() -> None:
    """Synthetic signals of one length whose walks part at once (one smooth, one noisy,
    one a random walk, one of a single column, one of five): every result as alone."""
    from gaitangles.kinetics.dynamics import _gcv_search, _gcv_searches

    rng = np.random.default_rng(11)
    n = 400
    t = np.arange(n) / 100.0
    ys = [
        100.0 * np.sin(np.outer(t, [0.7, 1.3, 2.1])) + rng.normal(0.0, 0.01, (n, 3)),
        100.0 * np.sin(np.outer(t, [0.7, 1.3, 2.1])) + rng.normal(0.0, 5.0, (n, 3)),
        np.cumsum(rng.normal(0.0, 1.0, (n, 3)), axis=0),
        rng.normal(0.0, 1.0, (n, 1)),
        np.cumsum(rng.normal(0.0, 1.0, (n, 5)), axis=0) + 50.0 * np.sin(t)[:, None],
    ]
    together = _gcv_searches(ys)
    alone = [_gcv_search(y) for y in ys]
    chosen = [lp for lp, _ in alone]
    assert len(set(np.round(chosen, 6))) >= 3  # the walks did part
    for (lp, coef), (lp0, coef0) in zip(together, alone, strict=True):
        assert lp == lp0
        assert _same(np.asarray(coef), np.asarray(coef0))


def test_second_derivatives_together_equal_one_by_one() -> None:
    """gcv_spline_second_derivatives of signals with gaps (runs of one length shared
    between signals, runs too short, NaN rows) equals gcv_spline_second_derivative of
    each, bit for bit; and com_accelerations equals solve_segment's own acceleration."""
    from gaitangles.kinetics.dynamics import (
        com_accelerations,
        gcv_spline_second_derivative,
        gcv_spline_second_derivatives,
    )

    rng = np.random.default_rng(3)
    n = 500
    t = np.arange(n) / 100.0
    xs = []
    for k in range(4):
        x = 300.0 * np.sin(np.outer(t, [0.9, 1.1, 1.7]) + k) + rng.normal(0.0, 0.2, (n, 3))
        xs.append(x)
    xs[1][200:210] = np.nan  # runs 0-200 and 210-500
    xs[2][200:210] = np.nan  # the same runs: searched together with xs[1]'s
    xs[3][3:5] = np.nan  # a run of 3 rows: left NaN
    together = gcv_spline_second_derivatives(xs, 100.0)
    for x, got in zip(xs, together, strict=True):
        assert _same(got, gcv_spline_second_derivative(x, 100.0))
    assert np.isnan(together[3][:3]).all() and np.isfinite(together[3][10:-10]).all()
    for how in ("gcv-spline", "five-point", "quintic-spline"):
        accs = com_accelerations(xs, 100.0, how)
        for x, a in zip(xs, accs, strict=True):
            assert _same(a, com_accelerations([x], 100.0, how)[0])
    with pytest.raises(ValueError, match="acceleration="):
        com_accelerations(xs, 100.0, "nine-point")


def test_long_signals_searched_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    """From STENCIL_N samples on each signal is searched alone (a solve there costs by
    the sample, and its end products are not column by column)."""
    import gaitangles.kinetics.dynamics as dyn
    from gaitangles.preprocess.woltring import STENCIL_N

    calls: list[int] = []
    original = dyn._gcv_search

    def spy(y: np.ndarray) -> tuple[float, np.ndarray]:
        calls.append(len(y))
        return original(y)

    monkeypatch.setattr(dyn, "_gcv_search", spy)
    rng = np.random.default_rng(5)
    ys = [np.cumsum(rng.normal(0.0, 1.0, (STENCIL_N, 3)), axis=0) for _ in range(2)]
    dyn._gcv_searches(ys)
    assert calls == [STENCIL_N, STENCIL_N]
    calls.clear()
    dyn._gcv_searches([y[:300] for y in ys])
    assert calls == []
