"""Inverse dynamics of the Plug-in Gait leg: foot -> shank -> thigh, Newton-Euler.

Each segment ``s`` has a mass ``m``, a centre of mass ``c`` and an inertia tensor ``I``
(Dempster, :data:`DEMPSTER`), a proximal joint ``p`` and a distal load (the ground
reaction for the foot, the reaction of the segment below otherwise). With ``a`` the
acceleration of ``c`` and ``w``, ``dw`` the segment's angular velocity and acceleration::

    F_p = m a - m g - F_d
    M_p = I dw + w x (I w) - (p - c) x F_p - (d - c) x F_d - M_d

(``F_d, M_d``: the distal load on the segment at the point ``d``). Measured choices that
reproduce Nexus (docs/kinetics.md):

* centres of mass: foot ``AJC - 0.5 * S_foot * z_foot`` (``S_foot`` the foot bone's
  scale), shank ``KJC + 0.433 (AJC - KJC)``, thigh ``HJC + 0.433 (KJC - HJC)``;
* derivatives: the centre of mass's acceleration is the second derivative of Woltring's
  quintic smoothing spline, ``p`` by GCV searched as GCVSPL searches it
  (:func:`gcv_spline_second_derivative`, :func:`gcvspl_search`; the outputs start at the
  fifth frame, as Nexus's do); the angular
  velocity is Plug-in Gait's own formula on frames two apart (:func:`angular_velocity_pig`)
  and the angular acceleration its central difference over frames two apart;
  ``g = 9.81 m/s^2`` along -z;
* inertia: a rod, no inertia about the segment's long axis (z); about x and y the
  inertia is Dempster's ``m (k L)^2`` *plus* ``m |p - c|^2`` (taken about the proximal
  joint, as Nexus's figures need; without it the moments miss by 1-7 % of their range);
* joint forces and moments are expressed in the distal segment's axes (the foot for the
  ankle, the tibia for the knee, the femur for the hip) with Nexus's component order and
  signs (:data:`OUTPUT_AXES`), divided by body mass (N/kg, N.mm/kg);
* powers: ``M . (w_distal - w_proximal)`` with the joint moment in the lab and the
  angular velocities of :func:`angular_velocity_pig`, W/kg.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Generator, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from ..geometry import cross, norm

__all__ = [
    "DEMPSTER",
    "GRAVITY",
    "OUTPUT_AXES",
    "derivative",
    "central_derivative",
    "second_derivative",
    "spline_second_derivative",
    "ACCELERATIONS",
    "com_accelerations",
    "angular_velocity",
    "angular_velocity_pig",
    "segment_frame",
    "leg_geometry",
    "foot_length",
    "solve_segment",
    "express",
]

Array = NDArray[np.float64]

#: Dempster's parameters as Plug-in Gait uses them: mass (fraction of body mass), centre
#: of mass (fraction of the length from the proximal joint), radius of gyration (fraction
#: of the length).
DEMPSTER: Mapping[str, tuple[float, float, float]] = {
    "foot": (0.0145, 0.5, 0.475),
    "shank": (0.0465, 0.433, 0.302),
    "thigh": (0.100, 0.433, 0.323),
}

#: Gravity, m/s^2, along -z of the lab.
GRAVITY: float = 9.81

#: For each side and output: (segment axis index, sign) of Nexus's X, Y, Z components.
#: Forces are those of the proximal segment on the distal one; moments likewise.
OUTPUT_AXES: Mapping[str, tuple[tuple[int, float], ...]] = {
    "LAnkleForce": ((0, -1.0), (1, 1.0), (2, -1.0)),
    "LAnkleMoment": ((1, 1.0), (2, -1.0), (0, 1.0)),
    "LKneeForce": ((0, 1.0), (1, 1.0), (2, 1.0)),
    "LKneeMoment": ((1, -1.0), (0, 1.0), (2, 1.0)),
    "LHipForce": ((0, 1.0), (1, 1.0), (2, 1.0)),
    "LHipMoment": ((1, 1.0), (0, 1.0), (2, 1.0)),
    "RAnkleForce": ((0, -1.0), (1, 1.0), (2, -1.0)),
    "RAnkleMoment": ((1, 1.0), (2, 1.0), (0, -1.0)),
    "RKneeForce": ((0, 1.0), (1, 1.0), (2, 1.0)),
    "RKneeMoment": ((1, -1.0), (0, -1.0), (2, -1.0)),
    "RHipForce": ((0, 1.0), (1, 1.0), (2, 1.0)),
    "RHipMoment": ((1, 1.0), (0, -1.0), (2, -1.0)),
}


def derivative(x: Array, rate: float) -> Array:
    """Five-point central first derivative along axis 0 (NaN on the first and last 2).

    Parameters
    ----------
    x : ndarray, shape (n, ...)
    rate : float
        Samples per second.
    """
    out = np.full_like(x, np.nan, dtype=np.float64)
    if x.shape[0] >= 5:
        out[2:-2] = (-x[4:] + 8.0 * x[3:-1] - 8.0 * x[1:-3] + x[:-4]) * (rate / 12.0)
    return out


def central_derivative(x: Array, rate: float, step: int = 1) -> Array:
    """Central first difference ``(x[i+s] - x[i-s]) / 2sh`` along axis 0 (NaN on the first
    and last ``s``)."""
    out = np.full_like(x, np.nan, dtype=np.float64)
    s = int(step)
    if x.shape[0] >= 2 * s + 1:
        out[s:-s] = (x[2 * s :] - x[: -2 * s]) * (rate / (2.0 * s))
    return out


def second_derivative(x: Array, rate: float) -> Array:
    """Five-point central second derivative along axis 0 (NaN on the first and last 2)."""
    out = np.full_like(x, np.nan, dtype=np.float64)
    if x.shape[0] >= 5:
        out[2:-2] = (-x[4:] + 16.0 * x[3:-1] - 30.0 * x[2:-2] + 16.0 * x[1:-3]
                     - x[:-4]) * (rate * rate / 12.0)
    return out


#: How the centres of mass are differentiated twice (``solve_segment(acceleration=...)``).
ACCELERATIONS = ("five-point", "quintic-spline", "gcv-spline")


def _finite_runs(y: Array) -> list[tuple[int, int]]:
    """``[a, b)`` of each run of rows of ``y`` (n, k) that are finite in every column."""
    ok = np.isfinite(y).all(axis=1)
    edges = np.flatnonzero(np.diff(np.r_[0, ok.astype(np.int8), 0]))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def spline_second_derivative(x: Array, rate: float) -> Array:
    """Second derivative along axis 0 of the natural quintic spline through the samples.

    The interpolating quintic spline (knots at the samples, 3rd and 4th derivatives zero at
    both ends: Woltring's quintic with no smoothing), fitted to each run of finite rows
    separately; runs shorter than 6 rows and NaN rows give NaN.

    Parameters
    ----------
    x : ndarray, shape (n, k)
    rate : float
        Samples per second.

    Returns
    -------
    ndarray, shape (n, k)
        Per second squared.
    """
    from scipy.interpolate import make_interp_spline

    y = np.asarray(x, dtype=np.float64)
    out = np.full_like(y, np.nan)
    zero = np.zeros(y.shape[1])
    natural = ([(3, zero), (4, zero)], [(3, zero), (4, zero)])
    for a, b in _finite_runs(y):
        if b - a < 6:
            continue
        t = np.arange(a, b, dtype=np.float64) / rate
        out[a:b] = make_interp_spline(t, y[a:b], k=5, bc_type=natural)(t, 2)
    return out


#: ``log10 p`` grid of the search used before GCVSPL's own (:func:`gcvspl_search`), which
#: does not use it; kept for code that compares with that rule. At its lower end the
#: spline interpolates.
GCV_GRID = np.arange(-6.0, 6.0001, 0.25)

#: GCVSPL's search (Woltring 1986, GCVSPL.FOR, |MD| = 2): the ratio of its bracketing
#: steps in ``p``, the golden ratio of its section search and that search's relative
#: tolerance on ``p``.
GCVSPL_RATIO = 2.0
GCVSPL_TAU = 1.618033983
GCVSPL_TOL = 1e-6
#: How the gcv-spline locates the minimum inside GCVSPL's bracket (:func:`gcvspl_search`):
#: ``"brent"`` (the default: about half the refinement's GCV evaluations, the same
#: accelerations to 1e-6 of their range) or GCVSPL's own ``"golden"``.
GCV_REFINE = "brent"
#: The ends of the walk (``p`` with the samples one unit apart). GCVSPL walks towards
#: interpolation until ``p EL < 1e-15`` (its rounding floor) and towards the least-squares
#: polynomial until ``p EL > 1e15``; our banded normal equations hold GCV's digits to
#: 1e-8 (relative) at ``p = 1e-6`` but only to 1e-3 at ``3e-9`` (measured against
#: GCVSPL.FOR's own values on the stored centres of mass), so the walk stops at these
#: ends instead, below 1e-6 the spline being the interpolating one to the float32 floor
#: of every output, and above 1e8 the band system losing digits.
GCV_P_MIN = 1e-6
GCV_P_MAX = 1e8


def gcvspl_start(n: int) -> float:
    """GCVSPL's first ``p`` for ``n`` samples one unit apart, unit weights, quintic.

    GCVSPL starts at ``p = 1 / EL``, ``EL`` the ratio of the L1 norms (mean absolute row
    sums) of its two banded matrices, ``W^-1 E`` (the weighted divided differences,
    subroutine PREP) and ``B`` (the natural B-splines at the knots, BASIS), which its
    comment calls "DOF ~ 0.5". For equidistant knots both norms are linear in ``n``:
    ``sum |B| = n + 92.5`` (each interior row one, the partition of unity, plus the
    natural end B-splines) and ``sum |W^-1 E| = 64 n + 160`` (each interior column the
    sixth difference's binomials, 2**6 = 64), measured with GCVSPL.FOR compiled for
    ``n`` = 6 to 5000 (tests/test_gcvspl_search.py). With the knots in seconds instead
    of frames the end rows scale otherwise and the start is 0.1 decade lower; on the 132
    centres of mass of docs/validation-kinetics.md both choose the same ``p``.
    """
    return (n + 92.5) / (64.0 * n + 160.0)


def gcvspl_search(gcv: Callable[[float], float], n: int, refine: str = "brent") -> float:
    """``log10 p`` by GCVSPL's own search (its mode 2) over a GCV evaluator.

    ``gcv(log10 p)`` is the GCV function of the ``n`` samples. As GCVSPL.FOR does: from
    ``r1 =`` :func:`gcvspl_start`, GCV at ``2 r1`` and at ``r1``; while ``r1`` is no worse
    it halves ``r1`` (towards interpolation; at :data:`GCV_P_MIN` it stops and
    interpolates); then it doubles the upper point while that is no worse (towards the
    polynomial, up to :data:`GCV_P_MAX`), so ``[r1, r3]`` brackets the first local
    minimum reached downhill; then the minimum inside that bracket is located. With
    ``refine="golden"`` as GCVSPL does: a golden-section search on ``p`` (linear, not
    ``log p``) narrows the bracket to a relative width of :data:`GCVSPL_TOL` and its
    midpoint is the result (~28 evaluations). The default, ``"brent"``, locates the same
    minimum of the same bracket by Brent's method on ``log10 p`` to the same tolerance
    (:data:`GCVSPL_TOL` relative in ``p``) in fewer evaluations: the walk, and so which
    minimum, is GCVSPL's, and the accelerations of the two agree to 1e-6 of their range
    on every centre of mass of docs/validation-kinetics.md (tests/test_gcvspl_search.py).
    Where GCV has several minima this is the one the walk from the start
    reaches, not the lowest: Nexus's choice on the three feet of the data with two
    (PiG_Motion-FlatFoot-Full left and right, -One right; docs/kinetics.md).
    """
    walk = _gcvspl_walk(n)
    logp = next(walk)
    try:
        while True:
            logp = walk.send(gcv(logp))
    except StopIteration as stop:
        done, r1, r2 = stop.value
    return done if done is not None else _gcvspl_refine(gcv, r1, r2, refine)


def _gcvspl_walk(n: int) -> Generator[float, float, tuple[float | None, float, float]]:
    """GCVSPL's walk (:func:`gcvspl_search`) for ``n`` samples, as a generator.

    It yields each ``log10 p`` whose GCV it needs and is sent that GCV; it returns
    ``(log10 p, r1, r2)``: the result when the walk ends at :data:`GCV_P_MIN` or
    :data:`GCV_P_MAX` (then ``r1 = r2`` is that ``p``), else None and the bracket
    ``[r1, r2]`` of ``p`` that holds the first local minimum reached downhill. One
    walk, driven by one evaluator (:func:`gcvspl_search`) or by several signals'
    evaluations side by side (:func:`_gcv_searches`).
    """
    ratio = GCVSPL_RATIO
    r1 = gcvspl_start(n)
    r2 = r1 * ratio
    gf2 = yield math.log10(r2)
    while True:  # towards interpolation while no worse
        gf1 = yield math.log10(r1)
        if gf1 > gf2:
            break
        if r1 <= GCV_P_MIN:
            return math.log10(r1), r1, r1
        r2, gf2 = r1, gf1
        r1 /= ratio
    r3 = r2 * ratio
    while True:  # towards the polynomial while no worse
        gf3 = yield math.log10(r3)
        if gf3 > gf2:
            break
        if r3 >= GCV_P_MAX:
            return math.log10(r3), r3, r3
        r2, gf2 = r3, gf3
        r3 *= ratio
    return None, r1, r3  # the bracket [r1, r3] holds a minimum


def _gcvspl_refine(gcv: Callable[[float], float], r1: float, r2: float,
                   refine: str) -> float:
    """``log10 p`` of the minimum of ``gcv`` (of ``log10 p``) inside the walk's bracket
    ``[r1, r2]`` of ``p``, by Brent's method on ``log10 p`` or GCVSPL's golden section
    (:func:`gcvspl_search`)."""

    def f(r: float) -> float:
        return gcv(math.log10(r))

    tau, tol = GCVSPL_TAU, GCVSPL_TOL
    if refine == "brent":
        from scipy.optimize import minimize_scalar

        lo, hi = math.log10(r1), math.log10(r2)
        # a relative width tol in p is tol / ln(10) in log10 p (either side: half that)
        res = minimize_scalar(gcv, bounds=(lo, hi), method="bounded",
                              options={"xatol": 0.5 * tol / math.log(10.0)})
        return float(res.x)
    if refine != "golden":
        raise ValueError(f"refine={refine!r}: 'brent' or 'golden'")
    alpha = (r2 - r1) / tau
    r4 = r1 + alpha
    r3 = r2 - alpha
    gf3, gf4 = f(r3), f(r4)
    while True:
        if gf3 <= gf4:
            r2 = r4
            err = (r2 - r1) / (r1 + r2)
            if err * err + 1.0 == 1.0 or err <= tol:
                break
            r4, gf4 = r3, gf3
            alpha /= tau
            r3 = r2 - alpha
            gf3 = f(r3)
        else:
            r1 = r3
            err = (r2 - r1) / (r1 + r2)
            if err * err + 1.0 == 1.0 or err <= tol:
                break
            r3, gf3 = r4, gf4
            alpha /= tau
            r4 = r1 + alpha
            gf4 = f(r4)
    return math.log10(0.5 * (r1 + r2))


def _woltring_coefficients(y: Array, p: float) -> Array:
    """B-spline coefficients of Woltring's quintic smoothing spline of ``y`` (n, k)."""
    from ..preprocess.woltring import smoothing_matrices, solve_penalised

    b, c, g = smoothing_matrices(len(y))
    rhs = np.asarray(b.T @ y)  # type: ignore[attr-defined]
    return solve_penalised(c, g, p, rhs)


def _gcv_evaluator(y: Array, fast_from: int | None = None):  # type: ignore[no-untyped-def]
    """GCV of Woltring's spline of ``y`` (n, k) as a function of ``log10 p``.

    Returns ``(gcv, trace)``: ``gcv(logp)`` gives ``(GCV(p), coefficients (n + 4, k))``,
    ``trace(logp)`` the influence trace ``tr A(p)`` (memoised). ``B^T y`` is formed
    once; each evaluation is one :func:`~gaitangles.preprocess.woltring.solve_penalised`
    (``fast_from`` its threshold, default its own) and the residual ``y - B c``
    (:func:`~gaitangles.preprocess.woltring.spline_at_samples`).
    """
    many, trace = _gcv_evaluator_many([y], fast_from)

    def gcv(logp: float) -> tuple[float, Array]:
        return many(logp, [0])[0]  # type: ignore[no-any-return]

    return gcv, trace


def _gcv_evaluator_many(ys: Sequence[Array],  # type: ignore[no-untyped-def]
                        fast_from: int | None = None):
    """GCV of Woltring's spline of each of ``ys`` (n, k_j), all of one length ``n``.

    Returns ``(gcv, trace)``: ``gcv(logp, which)`` gives ``[(GCV_j(p), coefficients
    (n + 4, k_j)) for j in which]``, ``trace`` as :func:`_gcv_evaluator`'s. The signals'
    systems share their matrix ``C + p G``, so the signals of ``which`` are one
    :func:`~gaitangles.preprocess.woltring.solve_penalised` of all their columns and one
    :func:`~gaitangles.preprocess.woltring.spline_at_samples`; below ``STENCIL_N`` samples
    (LAPACK ``dpbsv``, whose solves run column by column, and scipy's sparse product,
    row by row over every column) each column's figures are those of its signal alone,
    bit for bit (tests/test_gcv_eval.py), and each residual is summed over its own
    signal's ``(n, k_j)`` as :func:`_gcv_evaluator` sums it.
    """
    from ..preprocess.woltring import (
        FAST_SOLVE_N,
        influence_trace,
        smoothing_matrices,
        solve_penalised,
        spline_at_samples,
    )

    ys = [np.asarray(y, dtype=np.float64) for y in ys]
    n = ys[0].shape[0]
    b, c, g = smoothing_matrices(n)
    joined = ys[0] if len(ys) == 1 else np.concatenate(ys, axis=1)
    bty = np.asarray(b.T @ joined)  # type: ignore[attr-defined]
    edges = np.cumsum([0] + [y.shape[1] for y in ys])
    everyone = list(range(len(ys)))
    threshold = FAST_SOLVE_N if fast_from is None else int(fast_from)
    traces: dict[float, float] = {}

    def trace(logp: float) -> float:
        if logp not in traces:
            traces[logp] = influence_trace(n, logp)
        return traces[logp]

    def gcv(logp: float, which: Sequence[int]) -> list[tuple[float, Array]]:
        rhs = bty if list(which) == everyone else bty[:, np.concatenate(
            [np.arange(edges[j], edges[j + 1]) for j in which])]
        coef = solve_penalised(c, g, 10.0**logp, rhs, fast_from=threshold)
        s = spline_at_samples(coef)
        dof = 1.0 - trace(logp) / n
        out = []
        at = 0
        for j in which:
            y = ys[j]
            k = y.shape[1]
            if len(which) == 1:  # the whole solve is this signal's
                cj, sj = coef, s
            else:
                cj, sj = np.array(coef[:, at:at + k]), s[:, at:at + k]
            at += k
            out.append((float(np.sum((y - sj) ** 2)) / (n * k) / max(dof, 1e-300) ** 2, cj))
        return out

    return gcv, trace


class _Lowest:
    """One signal's GCV by ``log10 p``, each ``p`` evaluated once (GCVSPL's walk, when it
    first halves ``p`` and then turns back up, asks again for the ``p`` it turned at: 3 %
    of the evaluations on the real files), and the coefficients of the lowest seen."""

    __slots__ = ("best", "seen")

    def __init__(self) -> None:
        self.seen: dict[float, float] = {}
        self.best: tuple[float, float, Array] | None = None  # log10 p, GCV, coefficients

    def add(self, logp: float, out: float, coef: Array) -> None:
        self.seen[logp] = out
        if self.best is None or out <= self.best[1]:
            self.best = (logp, out, coef)

    def value(self, logp: float, evaluate: Callable[[float], tuple[float, Array]]) -> float:
        """GCV at ``logp``: the one seen, else ``evaluate(logp)`` (GCV, coefficients)."""
        if logp not in self.seen:
            self.add(logp, *evaluate(logp))
        return self.seen[logp]

    def coefficients(self, y: Array, logp: float) -> Array:
        """The spline's coefficients at the chosen ``logp``: those of its evaluation
        when it was the lowest seen, else a fresh solve at that ``p``."""
        if self.best is not None and self.best[0] == logp:
            return self.best[2]
        return _woltring_coefficients(y, 10.0**logp)


def gcv_log10p(y: Array) -> float:
    """``log10 p`` of Woltring's spline by generalised cross-validation, searched as GCVSPL.

    ``GCV(p) = RSS(p) / (n k) / (1 - tr A(p) / n)**2`` for the ``k`` columns of ``y``
    smoothed with one ``p`` (GCVSPL's mode 2, the three coordinates of a point as one
    signal; ``p`` weighs the integral of the squared third derivative, samples one unit
    apart: GCVSPL's own ``p`` with the knots in frames, its GCV values to 1e-10). The
    minimum is searched as GCVSPL.FOR searches it (:func:`gcvspl_search`: from its
    start, halving or doubling ``p`` downhill to the first local minimum, then a
    golden section), not for the lowest one: a walk's GCV often also falls towards
    interpolation (p -> 0), and Nexus's accelerations are those of the minimum GCVSPL
    reaches (PiG_Motion-FlatFoot-Full's left foot, -One's right foot: a local minimum;
    -Full's right foot: interpolation; docs/kinetics.md).

    Parameters
    ----------
    y : ndarray, shape (n, k), n >= 6
    """
    return _gcv_search(y)[0]


def _gcv_search(y: Array) -> tuple[float, Array]:
    """:func:`gcv_log10p` and the spline's B-spline coefficients at that ``p``, (n + 4, k).

    ``gcv(logp)`` evaluates GCV (``B^T y`` once, one banded solve per ``p``);
    :func:`gcvspl_search` chooses ``p`` from its values; the coefficients of the chosen
    ``p`` are those of its GCV evaluation when it was the lowest seen, else a fresh
    solve at that ``p`` (the same solve as :func:`_woltring_coefficients`). Each ``p`` is
    evaluated once (:class:`_Lowest`).
    """
    y = np.asarray(y, dtype=np.float64)
    evaluate, _ = _gcv_evaluator(y)
    memo = _Lowest()
    best = gcvspl_search(lambda logp: memo.value(logp, evaluate), len(y), refine=GCV_REFINE)
    return best, memo.coefficients(y, best)


def _first_of(evaluate: Callable[[float, Sequence[int]], list[tuple[float, Array]]],
              logp: float, which: Sequence[int]) -> tuple[float, Array]:
    return evaluate(logp, which)[0]


def _gcv_searches(ys: Sequence[Array]) -> list[tuple[float, Array]]:
    """:func:`_gcv_search` of each of ``ys`` (n, k_j), all of one length: the same
    results, bit for bit.

    Below ``STENCIL_N`` samples (every real trial here) GCVSPL's walks
    (:func:`_gcvspl_walk`) run side by side: they all start at :func:`gcvspl_start` and
    halve or double ``p``, so at each step the walks asking for one ``p`` are evaluated
    together (:func:`_gcv_evaluator_many`: one LAPACK solve and one sparse product for
    all their columns instead of one each; at 300 frames a solve's cost is mostly its
    call, and the six segments' walks are about 17 evaluations each, most of them down
    to :data:`GCV_P_MIN`). Then each signal's refinement runs on its own. From
    ``STENCIL_N`` samples on, each signal is searched alone (a solve there costs by the
    sample, not by the call).
    """
    from ..preprocess.woltring import STENCIL_N

    ys = [np.asarray(y, dtype=np.float64) for y in ys]
    if len(ys) < 2 or len(ys[0]) >= STENCIL_N:
        return [_gcv_search(y) for y in ys]
    evaluate, _ = _gcv_evaluator_many(ys)
    memos = [_Lowest() for _ in ys]
    walks = [_gcvspl_walk(len(ys[0])) for _ in ys]
    asked = {j: next(w) for j, w in enumerate(walks)}
    ends: dict[int, tuple[float | None, float, float]] = {}
    while asked:
        need: dict[float, list[int]] = {}
        for j, logp in asked.items():
            if logp not in memos[j].seen:
                need.setdefault(logp, []).append(j)
        for logp, which in need.items():
            for j, (out, coef) in zip(which, evaluate(logp, which), strict=True):
                memos[j].add(logp, out, coef)
        going = {}
        for j, logp in asked.items():
            try:
                going[j] = walks[j].send(memos[j].seen[logp])
            except StopIteration as stop:
                ends[j] = stop.value
        asked = going
    found = []
    for j, y in enumerate(ys):
        done, r1, r2 = ends[j]
        if done is None:
            alone = functools.partial(_first_of, evaluate, which=[j])
            done = _gcvspl_refine(functools.partial(memos[j].value, evaluate=alone),
                                  r1, r2, GCV_REFINE)
        found.append((done, memos[j].coefficients(y, done)))
    return found


def gcv_spline_second_derivative(x: Array, rate: float) -> Array:
    """Second derivative along axis 0 of Woltring's quintic smoothing spline, ``p`` by GCV.

    Each run of finite rows is smoothed with one ``p`` for its ``k`` columns
    (:func:`gcv_log10p`); runs shorter than 6 rows and NaN rows give NaN. Where the GCV
    chooses no smoothing this is :func:`spline_second_derivative` (the natural quintic
    spline through the samples).

    Parameters
    ----------
    x : ndarray, shape (n, k)
    rate : float
        Samples per second.

    Returns
    -------
    ndarray, shape (n, k)
        Per second squared.
    """
    return gcv_spline_second_derivatives([x], rate)[0]


def gcv_spline_second_derivatives(xs: Sequence[Array], rate: float) -> list[Array]:
    """:func:`gcv_spline_second_derivative` of each of ``xs`` (n_i, k): the same arrays,
    bit for bit, with the runs of one length searched side by side
    (:func:`_gcv_searches`: the six segments of a trial's legs share one walk's solves)."""
    from scipy.interpolate import BSpline

    ys = [np.asarray(x, dtype=np.float64) for x in xs]
    outs = [np.full_like(y, np.nan) for y in ys]
    runs: dict[int, list[tuple[int, int, int]]] = {}
    for i, y in enumerate(ys):
        for a, b in _finite_runs(y):
            if b - a >= 6:
                runs.setdefault(int(b - a), []).append((i, int(a), int(b)))
    for n, group in runs.items():
        found = _gcv_searches([ys[i][a:b] for i, a, b in group])
        knots = np.concatenate((np.zeros(6), np.arange(1.0, n - 1.0), np.full(6, n - 1.0)))
        at = np.arange(n, dtype=np.float64)
        for (i, a, b), (_, coef) in zip(group, found, strict=True):
            outs[i][a:b] = BSpline(knots, coef, 5)(at, 2) * rate * rate
    return outs


def angular_velocity(R: Array, rate: float) -> Array:
    """Angular velocity in the lab, rad/s, from frames ``R`` (n, 3, 3): vee(dR/dt R^T)."""
    dR = derivative(R.reshape(R.shape[0], 9), rate).reshape(R.shape)
    W = np.einsum("nij,nkj->nik", dR, R)
    return 0.5 * np.stack([W[:, 2, 1] - W[:, 1, 2], W[:, 0, 2] - W[:, 2, 0],
                           W[:, 1, 0] - W[:, 0, 1]], axis=1)


def angular_velocity_pig(R: Array, rate: float, step: int = 2) -> Array:
    """Plug-in Gait's own angular velocity, lab, rad/s, from frames ``R`` (n, 3, 3).

    The BodyBuilder form of Plug-in Gait (pyCGM2's ``getAngularVelocity(method="pig")``
    quotes it with neighbouring frames): in the segment's axes at frame i,
    ``w_x = y(i+s) . z(i-s) / 2sh``, ``w_y = z(i+s) . x(i-s) / 2sh``,
    ``w_z = x(i+s) . y(i-s) / 2sh``, turned into the lab by ``R(i)``. Nexus's kinetics use
    ``s = 2`` (frames two apart: measured in swing, where the ankle moment is the foot's
    inertia alone, 5e-4 of the range against 3e-2 with s = 1). NaN on the first and last
    ``s`` frames.
    """
    n = R.shape[0]
    out = np.full((n, 3), np.nan)
    s = int(step)
    if n < 2 * s + 1:
        return out
    # the axes as strided views: einsum sums contiguous rows in another order (the last
    # bit differs), and these are the figures the validation tables were made with
    x, y, z = R[:, :, 0], R[:, :, 1], R[:, :, 2]
    local = np.empty((n - 2 * s, 3))
    local[:, 0] = np.einsum("ni,ni->n", y[2 * s :], z[: -2 * s])
    local[:, 1] = np.einsum("ni,ni->n", z[2 * s :], x[: -2 * s])
    local[:, 2] = np.einsum("ni,ni->n", x[2 * s :], y[: -2 * s])
    local *= rate / (2.0 * s)
    out[s:-s] = np.einsum("nij,nj->ni", R[s:-s], local)
    return out


def segment_frame(markers: Mapping[str, Array], bone: str) -> Array:
    """The frame of a Plug-in Gait bone ``bone`` (``LFO``...): columns unit(A-O),
    unit(L-O), unit(P-O), shape (n, 3, 3)."""
    o = np.asarray(markers[bone + "O"], dtype=np.float64)
    cols = []
    for k in "ALP":
        v = np.asarray(markers[bone + k], dtype=np.float64) - o
        with np.errstate(invalid="ignore", divide="ignore"):
            cols.append(v / norm(v)[:, None])
    return np.stack(cols, axis=2)


def foot_length(markers: Mapping[str, Array], side: str, marker_diameter: float) -> Array:
    """Nexus's foot bone scale from the heel and toe markers, shape (n,), mm.

    Nexus's foot scale is not |AJC - TOE| (the physical-marker model's) but one value per
    trial: the mean over the trial's frames of |HEE - TOE| less half a marker diameter
    (measured on the stored bones of the 22 files of docs/validation-kinetics.md: within
    1e-4 mm on every one; the median of the heel-to-toe distance along the foot's z axis,
    tried first, misses by up to 4.3 mm). The same value is used on every frame.
    """
    heel_toe = np.asarray(markers[f"{side}HEE"], dtype=np.float64) - np.asarray(
        markers[f"{side}TOE"], dtype=np.float64)
    d = norm(heel_toe)
    with np.errstate(invalid="ignore"):
        value = float(np.nanmean(d)) - marker_diameter / 2.0 if np.isfinite(d).any() \
            else float("nan")
    return np.full(heel_toe.shape[0], value)


def leg_geometry(markers: Mapping[str, Array], side: str,
                 foot_scale: Array | None = None) -> dict[str, Array]:
    """Joint centres, frames, lengths and centres of mass of one leg, from the bones.

    Needs ``<side>FO*``, ``<side>TI*``, ``<side>FE*`` (O, A, L, P). The ankle centre is
    the tibia's origin, the knee centre the femur's origin, the hip centre the femur's
    proximal point ``FEP`` (the femur's scale is the hip-knee distance). ``foot_scale``
    (n,) replaces the foot bone's scale (the physical-marker model's bones carry
    |AJC - TOE|, not Nexus's foot length: :func:`foot_length`).

    Returns
    -------
    dict
        ``ajc, kjc, hjc`` (n, 3) mm; ``R_foot, R_shank, R_thigh`` (n, 3, 3); ``L_foot,
        L_shank, L_thigh`` (n,) mm; ``c_foot, c_shank, c_thigh`` (n, 3) mm.
    """
    s = side
    ajc = np.asarray(markers[f"{s}TIO"], dtype=np.float64)
    kjc = np.asarray(markers[f"{s}FEO"], dtype=np.float64)
    hjc = np.asarray(markers[f"{s}FEP"], dtype=np.float64)
    rf = segment_frame(markers, f"{s}FO")
    rs = segment_frame(markers, f"{s}TI")
    rt = segment_frame(markers, f"{s}FE")
    if foot_scale is None:
        l_foot = norm(np.asarray(markers[f"{s}FOP"], dtype=np.float64)
                      - np.asarray(markers[f"{s}FOO"], dtype=np.float64))
    else:
        l_foot = np.asarray(foot_scale, dtype=np.float64)
    l_shank = norm(kjc - ajc)
    l_thigh = norm(hjc - kjc)
    fc = DEMPSTER["foot"][1]
    sc = DEMPSTER["shank"][1]
    tc = DEMPSTER["thigh"][1]
    return {
        "ajc": ajc, "kjc": kjc, "hjc": hjc,
        "R_foot": rf, "R_shank": rs, "R_thigh": rt,
        "L_foot": l_foot, "L_shank": l_shank, "L_thigh": l_thigh,
        "c_foot": ajc - fc * l_foot[:, None] * rf[:, :, 2],
        "c_shank": kjc + sc * (ajc - kjc),
        "c_thigh": hjc + tc * (kjc - hjc),
    }


def com_accelerations(coms: Sequence[Array], rate: float,
                      acceleration: str = "gcv-spline") -> list[Array]:
    """The accelerations of centres of mass as :func:`solve_segment` takes them, m/s^2.

    Parameters
    ----------
    coms : sequence of ndarray, shape (n, 3), mm
    rate : float, Hz
    acceleration : {"gcv-spline", "five-point", "quintic-spline"}
        As :func:`solve_segment`'s. The gcv-spline's searches of all ``coms`` run side by
        side (:func:`gcv_spline_second_derivatives`), the same figures as one by one.

    Returns
    -------
    list of ndarray, shape (n, 3)
    """
    if acceleration == "quintic-spline":
        return [spline_second_derivative(c, rate) / 1000.0 for c in coms]
    if acceleration == "gcv-spline":
        accs = [a / 1000.0 for a in gcv_spline_second_derivatives(coms, rate)]
        for a in accs:
            a[:4] = a[len(a) - 4:] = np.nan  # Nexus's outputs start at the fifth frame
        return accs
    if acceleration == "five-point":
        return [derivative(derivative(c, rate), rate) / 1000.0 for c in coms]
    raise ValueError(f"acceleration={acceleration!r}: use one of {ACCELERATIONS}")


def solve_segment(
    R: Array,
    com: Array,
    length: Array,
    proximal: Array,
    mass: float,
    gyration: float,
    rate: float,
    f_dist: Array,
    m_dist_origin: Array,
    acceleration: str = "gcv-spline",
    acc: Array | None = None,
) -> tuple[Array, Array, Array]:
    """Newton-Euler for one segment: the proximal joint's force and moment.

    Parameters
    ----------
    R : ndarray, shape (n, 3, 3)
        Segment frames (z: the long axis).
    com, proximal : ndarray, shape (n, 3), mm
    length : ndarray, shape (n,), mm
    mass : float, kg
    gyration : float
        Radius of gyration, fraction of ``length``.
    rate : float, Hz
    f_dist : ndarray, shape (n, 3), N
        The distal load on the segment (the ground reaction, or minus the joint force of
        the segment below).
    m_dist_origin : ndarray, shape (n, 3), N.mm
        Its moment about the lab origin.
    acceleration : {"gcv-spline", "five-point", "quintic-spline"}
        The centre of mass's acceleration: the second derivative of Woltring's quintic
        smoothing spline with ``p`` by GCV (:func:`gcv_spline_second_derivative`, the
        default: what Nexus does, docs/kinetics.md), the five-point central difference
        applied twice, or the natural quintic spline through it
        (:func:`spline_second_derivative`). The first and last four frames of the
        gcv-spline and five-point accelerations are NaN, as Nexus leaves them.
    acc : ndarray, shape (n, 3), m/s^2, optional
        That acceleration already computed (:func:`com_accelerations`, which does the
        segments of a trial together); default computed here.

    Returns
    -------
    force : ndarray, shape (n, 3), N
        Of the proximal segment on this one, lab.
    moment : ndarray, shape (n, 3), N.mm
        Likewise, about the proximal joint centre.
    omega : ndarray, shape (n, 3), rad/s
        The segment's angular velocity, lab.
    """
    g = np.array([0.0, 0.0, -GRAVITY])
    # Nexus's outputs are defined from the fifth frame to the fifth-last (the five-point
    # differences applied twice give exactly that; the gcv-spline is cut to it)
    if acc is None:
        acc = com_accelerations([com], rate, acceleration)[0]
    force = mass * acc - mass * g - f_dist
    omega = angular_velocity_pig(R, rate, 2)
    alpha = central_derivative(omega, rate, 2)
    lever2 = (np.asarray(length) * gyration / 1000.0) ** 2 + (
        norm(proximal - com) / 1000.0) ** 2
    z = R[:, :, 2]  # a strided view (see angular_velocity_pig)
    scale = (mass * lever2)[:, None]

    # I v = m r^2 (v - z (z . v)): a rod about x and y, nothing about z
    def inertia(v: Array) -> Array:
        out = z * np.einsum("ni,ni->n", z, v)[:, None]
        np.subtract(v, out, out=out)
        out *= scale
        return out

    dh = (inertia(alpha) + cross(omega, inertia(omega))) * 1000.0  # N.mm
    # moment of the distal load about the centre of mass
    m_dist_com = m_dist_origin - cross(com, f_dist)
    moment = dh - cross(proximal - com, force) - m_dist_com
    return force, moment, omega


def express(R: Array, v: Array, output: str) -> Array:
    """A lab vector in a segment's axes with Nexus's component order and signs.

    Parameters
    ----------
    R : ndarray, shape (n, 3, 3)
    v : ndarray, shape (n, 3)
    output : str
        A key of :data:`OUTPUT_AXES` (``"LKneeMoment"``).
    """
    local = np.einsum("nji,nj->ni", R, v)
    out = np.empty_like(local)
    for k, (axis, sign) in enumerate(OUTPUT_AXES[output]):
        np.multiply(local[:, axis], sign, out=out[:, k])
    return out
