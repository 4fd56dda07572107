"""The GCV evaluation's recursions: scipy's lfilter against a compiled loop, if numba is there.

Usage::

    python benchmarks/bench_recursion.py [--n 100000] [--repeat 20]

Each GCV evaluation of the kinetics' smoothing spline at length runs two order-5 all-pole
recursions over the (n, 3) centre of mass (``preprocess.woltring.solve_penalised``, through
:func:`scipy.signal.lfilter`). This prints lfilter's time per call for orders 1, 2 and 5 on one
column (its cost per sample does not depend on the order: the loop's overhead dominates) and
on (n, 3) along either axis, as ratios to a numpy multiply of the same (n, 3) array (the
baseline, in the same process). When numba is importable (it is not a dependency of
gaitangles: ``pip install numba`` in a scratch environment), the same order-5 recursion
compiled, column after column and with the three columns interleaved in one loop, is timed
too, checked against lfilter, with numba's import and first-call (compile or cache) times.
docs/kinetics.md ("The 3x target and the derivative") gives the figures and the decision.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
from scipy.signal import lfilter


def best(fn: Callable[[], Any], repeat: int) -> float:
    """Best wall-clock seconds of ``repeat`` calls (after one warm-up call)."""
    fn()
    out = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out = min(out, time.perf_counter() - t0)
    return float(out)


def _numba_kernels() -> tuple[Any, Any, float, float] | None:
    """(one column at a time, three interleaved, import s, first call s), or None."""
    t0 = time.perf_counter()
    try:
        import numba
    except ImportError:
        return None
    t1 = time.perf_counter()

    @numba.njit(cache=False)
    def columns(a: Any, x: Any) -> Any:  # pragma: no cover - compiled
        n, k = x.shape
        y = np.empty_like(x)
        for j in range(k):
            y1 = y2 = y3 = y4 = y5 = 0.0
            for i in range(n):
                v = x[i, j] - a[1] * y1 - a[2] * y2 - a[3] * y3 - a[4] * y4 - a[5] * y5
                y[i, j] = v
                y5, y4, y3, y2, y1 = y4, y3, y2, y1, v
        return y

    @numba.njit(cache=False)
    def interleaved(a: Any, x: Any) -> Any:  # pragma: no cover - compiled
        n = x.shape[0]
        y = np.empty_like(x)
        a1, a2, a3, a4, a5 = a[1], a[2], a[3], a[4], a[5]
        u1 = u2 = u3 = u4 = u5 = v1 = v2 = v3 = v4 = v5 = w1 = w2 = w3 = w4 = w5 = 0.0
        for i in range(n):
            u = x[i, 0] - a1 * u1 - a2 * u2 - a3 * u3 - a4 * u4 - a5 * u5
            v = x[i, 1] - a1 * v1 - a2 * v2 - a3 * v3 - a4 * v4 - a5 * v5
            w = x[i, 2] - a1 * w1 - a2 * w2 - a3 * w3 - a4 * w4 - a5 * w5
            y[i, 0] = u
            y[i, 1] = v
            y[i, 2] = w
            u5, u4, u3, u2, u1 = u4, u3, u2, u1, u
            v5, v4, v3, v2, v1 = v4, v3, v2, v1, v
            w5, w4, w3, w2, w1 = w4, w3, w2, w1, w
        return y

    a = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    x = np.zeros((8, 3))
    t2 = time.perf_counter()
    columns(a, x)
    interleaved(a, x)
    return columns, interleaved, t1 - t0, time.perf_counter() - t2


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=100_000, help="samples (default 1e5)")
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    n, repeat = args.n, args.repeat
    rng = np.random.default_rng(0)
    x = rng.standard_normal((n, 3))
    xt = np.ascontiguousarray(x.T)
    # a stable order-5 all-pole filter (the settled Cholesky row's poles are of this kind)
    a = np.poly(np.array([0.9, 0.8 + 0.1j, 0.8 - 0.1j, 0.7 + 0.2j, 0.7 - 0.2j])).real
    base = best(lambda: x * 2.0, repeat)
    rows: dict[str, float] = {"numpy multiply of (n, 3) (baseline)": base}
    for order in (1, 2, 5):
        rows[f"lfilter order {order}, one column"] = best(
            partial(lfilter, [1.0], a[: order + 1], xt[0]), repeat)
    rows["lfilter order 5, (n, 3) along axis 0"] = best(
        lambda: lfilter([1.0], a, x, axis=0), repeat)
    rows["lfilter order 5, (3, n) along axis 1"] = best(
        lambda: lfilter([1.0], a, xt, axis=1), repeat)
    kernels = _numba_kernels()
    if kernels is not None:
        columns, inter, t_import, t_first = kernels
        ref = lfilter([1.0], a, x, axis=0)
        for name, fn in (("numba order 5, (n, 3) column after column", columns),
                         ("numba order 5, (n, 3) columns interleaved", inter)):
            err = float(np.max(np.abs(fn(a, x) - ref)) / np.max(np.abs(ref)))
            rows[name] = best(partial(fn, a, x), repeat)
            print(f"{name}: max |numba - lfilter| / max |lfilter| = {err:.1e}")
        print(f"numba: import {t_import:.3f} s, first calls (compile) {t_first:.3f} s")
    else:
        print("numba is not importable: the compiled rows are left out")
    ref5 = rows["lfilter order 5, (n, 3) along axis 0"]
    print(f"n = {n}: best of {repeat}")
    print(f"{'computation':<46} {'ms':>8} {'ns/sample':>10} {'x baseline':>11} "
          f"{'x lfilter (n, 3)':>17}")
    for name, sec in rows.items():
        per = sec / (n * (1 if "one column" in name else 3)) * 1e9
        print(f"{name:<46} {sec * 1e3:>8.3f} {per:>10.2f} {sec / base:>11.1f} "
              f"{sec / ref5:>17.2f}")


if __name__ == "__main__":
    main()
