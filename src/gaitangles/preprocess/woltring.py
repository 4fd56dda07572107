"""Woltring's quintic smoothing spline (GCVSPL) in mean-squared-error mode.

For ``n`` equidistant samples ``y`` (frames 0 .. n-1), the natural quintic smoothing spline
minimises ``sum (y_i - s(i))**2 + p * integral (s''')**2``. It is found here in the space
of quintic splines with knots at the samples (B-spline basis, ``n + 4`` functions, which
holds the natural spline), from the banded system ``(B^T B + p G) c = B^T y`` with ``G``
the exact Gram matrix of the third derivatives. The MSE mode of GCVSPL (``|MD| = 3``)
chooses ``p`` to minimise the unbiased estimate of the true mean squared error for a known
noise variance ``v``::

    MSE(p) = RSS(p) / (n K) - v + 2 v tr(A(p)) / n

where ``A(p)`` is the influence matrix and ``K`` the number of signals smoothed with a
common ``p`` (3: the X, Y, Z of a marker). ``p`` is searched on a grid in ``log10 p``
(steps of 1 from -6 to 8), then by a bounded Brent search between the grid neighbours of
the best point, not by GCVSPL's golden-section search from ``n / 2`` degrees of freedom,
so where the criterion has several local minima this takes the lowest one on the grid.
The trace of ``A`` is exact (a banded solve) up to :data:`EXACT_TRACE_N` samples and,
beyond, extended linearly from that length (whose trace comes from the generalised
eigenvalues of ``B^T B`` and ``G``, computed once) with the diagonal of ``A`` at its
centre (the smoother is translation invariant away from the ends, so the error is
exponentially small).
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray

__all__ = ["smoothing_matrices", "solve_penalised", "spline_at_samples", "smooth",
           "mse_criterion", "woltring_mse"]

DEGREE = 5
HALF_ORDER = 3
EXACT_TRACE_N = 300
_COARSE = np.arange(-6.0, 8.0001, 1.0)  # beyond 1e8 the band system loses digits
_FINE_STEP = 0.05


def _knots(n: int) -> NDArray[np.float64]:
    inner = np.arange(1, n - 1, dtype=np.float64)
    return np.concatenate((np.zeros(DEGREE + 1), inner, np.full(DEGREE + 1, n - 1.0)))


def _derivative_map(t: NDArray[np.float64], k: int, nb: int):  # type: ignore[no-untyped-def]
    """Sparse map from the coefficients of a degree-k spline to those of its derivative."""
    import scipy.sparse as sp

    i = np.arange(nb - 1)
    h = t[i + k + 1] - t[i + 1]
    f = np.where(h > 0, k / np.where(h > 0, h, 1.0), 0.0)
    return sp.csr_matrix(
        (np.concatenate((-f, f)), (np.concatenate((i, i)), np.concatenate((i, i + 1)))),
        shape=(nb - 1, nb),
    )


@functools.lru_cache(maxsize=1024)
def smoothing_matrices(n: int) -> tuple[object, NDArray[np.float64], NDArray[np.float64]]:
    """The design matrix and the banded normal and penalty matrices for ``n`` samples.

    Returns
    -------
    B : scipy.sparse.csr_matrix, shape (n, n + 4)
        Quintic B-splines at the samples.
    C, G : ndarray, shape (6, n + 4)
        ``B^T B`` and ``integral B''' B'''^T`` in the upper banded form of
        :func:`scipy.linalg.solveh_banded`.
    """
    from scipy.interpolate import BSpline

    if n < 2 * HALF_ORDER:
        raise ValueError(f"the Woltring spline needs at least {2 * HALF_ORDER} samples, got {n}")
    t = _knots(n)
    nb = n + DEGREE - 1
    x = np.arange(n, dtype=np.float64)
    b = BSpline.design_matrix(x, t, DEGREE).tocsr()
    # third derivative: coefficients mapped down to degree 2, then the degree-2 Gram matrix
    d = _derivative_map(t, 5, nb)
    d = _derivative_map(t[1:-1], 4, nb - 1) @ d
    d = _derivative_map(t[2:-2], 3, nb - 2) @ d
    t2 = t[3:-3]
    gx, gw = np.polynomial.legendre.leggauss(3)
    left = np.arange(n - 1, dtype=np.float64)
    xq = (left[:, None] + 0.5 * (gx[None, :] + 1.0)).ravel()
    wq = np.tile(0.5 * gw, n - 1)
    b2 = BSpline.design_matrix(np.minimum(xq, n - 1 - 1e-12), t2, 2).tocsr()
    import scipy.sparse as sp

    g2 = b2.T @ sp.diags(wq) @ b2
    g = d.T @ g2 @ d
    c = b.T @ b
    return b, _upper_band(c, nb), _upper_band(g, nb)


#: The least number of samples whose design product :func:`spline_at_samples` forms by
#: its interior stencil (below it, the sparse product).
STENCIL_N = 2000
_END_ROWS = DEGREE - 1  # rows at each end whose B-splines are not the interior's


@functools.lru_cache(maxsize=64)
def _design_stencil(n: int) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                     NDArray[np.float64]]:
    """The rows of ``B`` (:func:`smoothing_matrices`) as an interior stencil and two ends.

    Rows ``4 .. n - 5`` of ``B`` hold the same five values, at columns ``i .. i + 4`` (the
    quintic B-splines at integer knots, ``(1, 26, 66, 26, 1) / 120``, as scipy evaluates
    them); the first and last four rows reach the multiple end knots. Returns ``taps``
    (5,), ``head`` (4, 8) = ``B[:4, :8]`` and ``tail`` (4, 8) = ``B[-4:, -8:]``. Raises
    ``ValueError`` when an interior row differs from the stencil (then the sparse
    product is the one to use).
    """
    b = smoothing_matrices(n)[0]
    nb = n + DEGREE - 1
    w = 2 * _END_ROWS
    inner = b[_END_ROWS:n - _END_ROWS].tocoo()  # type: ignore[index]
    order = np.lexsort((inner.col, inner.row))
    order = order[inner.data[order] != 0.0]  # the design matrix stores six per row
    rows, cols, vals = inner.row[order], inner.col[order], inner.data[order]
    taps = vals[:DEGREE].copy()
    m = n - 2 * _END_ROWS
    if not (len(vals) == m * DEGREE
            and np.array_equal(vals.reshape(m, DEGREE), np.broadcast_to(taps, (m, DEGREE)))
            and np.array_equal(cols.reshape(m, DEGREE) - rows.reshape(m, DEGREE)[:, :1],
                               np.broadcast_to(_END_ROWS + np.arange(DEGREE), (m, DEGREE)))
            and np.array_equal(taps, taps[::-1])):
        raise ValueError(f"the design matrix of {n} samples is not a stencil inside")
    head = np.asarray(b[:_END_ROWS, :w].toarray())  # type: ignore[index]
    tail = np.asarray(b[n - _END_ROWS:, nb - w:].toarray())  # type: ignore[index]
    return taps, head, tail


def spline_at_samples(coef: NDArray[np.float64]) -> NDArray[np.float64]:
    """``B @ coef``: the spline of B-spline coefficients ``coef`` at its ``n`` samples.

    From :data:`STENCIL_N` samples on, the interior rows are one 5-tap convolution per
    column (:func:`numpy.convolve`) and the four rows at each end small dense products
    (:func:`_design_stencil`); equal to the sparse product to rounding (1e-16 of the
    coefficients' size; tests/test_gcv_eval.py), in a third of its time on 1e5 samples (below
    2000 samples scipy's sparse product, whose fixed cost is then smaller, is used).

    Parameters
    ----------
    coef : ndarray, shape (n + 4, k)

    Returns
    -------
    ndarray, shape (n, k)
    """
    coef = np.asarray(coef, dtype=np.float64)
    nb = coef.shape[0]
    n = nb - DEGREE + 1
    if n < STENCIL_N:
        return np.asarray(smoothing_matrices(n)[0] @ coef)  # type: ignore[operator]
    taps, head, tail = _design_stencil(n)
    w = 2 * _END_ROWS
    out = np.empty((n, coef.shape[1]))
    out[:_END_ROWS] = head @ coef[:w]
    out[n - _END_ROWS:] = tail @ coef[nb - w:]
    cols = coef.T
    for j in range(coef.shape[1]):
        out[_END_ROWS:n - _END_ROWS, j] = np.convolve(cols[j, _END_ROWS:n], taps, "valid")
    return out


def _upper_band(m, nb: int) -> NDArray[np.float64]:  # type: ignore[no-untyped-def]
    import scipy.sparse as sp

    dense_band = np.zeros((DEGREE + 1, nb))
    mm = sp.csr_matrix(m)
    for k in range(DEGREE + 1):
        diag = mm.diagonal(k)
        dense_band[DEGREE - k, k:] = diag
    return dense_band


#: From this many samples on, :func:`solve_penalised` factors only the ends of the system.
FAST_SOLVE_N = 4096
#: Relative agreement of two Cholesky rows, half a head apart, that :func:`solve_penalised`
#: takes for the factor's steady state (below it the rows wander by their own rounding:
#: 1e-14 - 1e-12 of the row at large ``p``).
STEADY_TOL = 1e-11
#: The largest ``(sum |a|)^2 / m(1)`` (``a`` the steady Cholesky row, ``m(1)`` the sum of
#: the interior's band, 1: the splines' partition of unity) :func:`solve_penalised` takes
#: the steady factor for: the ratio of a row's entries to the matrix's low-frequency scale
#: grows with ``p`` (1 at log10 p -6, 1.6e4 at 3, 1.6e7 at 6) and so does the rounding a
#: repeated row carries to the spline's low frequencies. At log10 p 4 the steady solve's
#: GCV strayed from ``solveh_banded``'s by 1e-10 (a random walk); below this bound (about
#: log10 p 3.2) by 3e-11 at most in tests/test_gcv_eval.py; beyond it the full factor is
#: used.
STEADY_GAIN_MAX = 3e4
_HEAD = 64


def _steady_factor(c: NDArray[np.float64], g: NDArray[np.float64], p: float,
                   ) -> tuple[NDArray[np.float64], int, NDArray[np.float64]] | None:
    """The Cholesky factor of the ends of ``m = C + p G`` (6, nb), banded SPD with a
    Toeplitz interior, and its steady row: ``(U, h, a)``.

    ``U`` (6, 2h) is the upper factor, banded, of ``m``'s first ``h`` and last ``h``
    columns joined (the same system for ``2h`` samples: its first ``h`` rows are those
    of ``m``'s factor, its last ``h`` those of the end of ``m``'s factor once the rows
    have settled); ``a`` (6,) the settled row (``a[0]`` the diagonal, ``a[k] = U[j-k,
    j]``), refined by :func:`_spectral_factor`. ``h`` = 64, 128, ... until two rows
    ``h / 2`` apart agree to :data:`STEADY_TOL`. None when they have not settled by a
    quarter of ``nb``, or when the row's gain exceeds :data:`STEADY_GAIN_MAX`.
    """
    from scipy.linalg.lapack import dpbtrf

    nb = c.shape[1]
    h = _HEAD
    while 4 * h <= nb:
        ends = np.concatenate((c[:, :h], c[:, nb - h:]), axis=1)
        ends += p * np.concatenate((g[:, :h], g[:, nb - h:]), axis=1)
        u, info = dpbtrf(ends, lower=0, overwrite_ab=1)
        if info == 0:
            ref = u[:, h]
            if float(np.max(np.abs(u[:, h // 2] - ref))) <= STEADY_TOL * float(
                    np.max(np.abs(ref))):
                band = c[::-1, h] + p * g[::-1, h]
                a = _spectral_factor(u[::-1, h], band)
                gain = float(np.sum(np.abs(a))) ** 2 / float(band[0] + 2.0 * band[1:].sum())
                return (u, h, a) if gain <= STEADY_GAIN_MAX else None
        h *= 2
    return None


# index grids of the small 6x6 / 5x5 matrices the steady solve builds per evaluation
_K6, _I6 = np.indices((DEGREE + 1, DEGREE + 1))
_T5, _S5 = np.indices((DEGREE, DEGREE))


def _spectral_factor(a: NDArray[np.float64], m: NDArray[np.float64]) -> NDArray[np.float64]:
    """The steady Cholesky row ``a`` (6,) refined so that its autocorrelation is the
    Toeplitz band ``m`` (6,): ``sum_l a[l] a[l + k] = m[k]``, by Newton's method.

    A row of the factor carries its rounding (1e-14 - 1e-12 of the row at large ``p``,
    whose entries are far larger than the matrix's: at ``z = 1`` the symbol is ``1``
    while the row sums to thousands), and repeating one row over the interior would
    repeat that error on every row; the refined row reproduces the interior to rounding.
    The row is within :data:`STEADY_TOL` of the solution, so two steps (quadratic
    convergence) reach rounding.
    """
    out = np.array(a, dtype=np.float64)
    pad = np.zeros(2 * DEGREE + 2)
    for _ in range(2):
        acf = np.correlate(out, out, "full")[DEGREE:]
        pad[: DEGREE + 1] = out
        up = pad[_I6 + _K6]  # a[i + k], 0 beyond the row
        pad[DEGREE + 1 :] = out
        down = np.where(_I6 >= _K6, pad[DEGREE + 1 + _I6 - _K6], 0.0)  # a[i - k]
        out = out - np.linalg.solve(up + down, acf - m)
    return out


def _initial_state(an: NDArray[np.float64], prev: NDArray[np.float64]) -> NDArray[np.float64]:
    """``zi`` of :func:`scipy.signal.lfilter` (b = [1], a normalised ``an`` (6,)) that
    continues a recursion whose last five outputs were ``prev`` (5, k), latest first:
    ``zi[i] = -sum_q an[i + 1 + q] prev[q]``."""
    q = np.where(_T5 + _S5 <= DEGREE - 1, an[np.minimum(_T5 + _S5 + 1, DEGREE)], 0.0)
    return np.asarray(-(q @ prev))


def _banded_solve(m: NDArray[np.float64], rhs: NDArray[np.float64]) -> NDArray[np.float64]:
    """``solveh_banded(m, rhs, overwrite_ab=True, check_finite=False)`` (upper form, 6
    rows): the same LAPACK ``dpbsv`` call, the same figures bit for bit, without the
    wrapper's checks (a third of the time of a 300-sample solve). ``m`` is overwritten."""
    from scipy.linalg import LinAlgError
    from scipy.linalg.lapack import dpbsv

    _, x, info = dpbsv(m, rhs, lower=0, overwrite_ab=1)
    if info > 0:
        raise LinAlgError(f"{info}th leading minor not positive definite")
    if info < 0:
        raise ValueError(f"illegal value in {-info}th argument of internal pbsv")
    return np.asarray(x)


def solve_penalised(c: NDArray[np.float64], g: NDArray[np.float64], p: float,
                    rhs: NDArray[np.float64],
                    fast_from: int = FAST_SOLVE_N) -> NDArray[np.float64]:
    """``(C + p G)^-1 rhs`` for the banded ``C, G`` of :func:`smoothing_matrices`.

    Below ``fast_from`` columns, :func:`scipy.linalg.solveh_banded`. From it on, the
    matrix is Toeplitz away from its ends (knots one unit apart), and so, to rounding, is
    its Cholesky factor ``U`` (``C + p G = U^T U``): its rows settle, exponentially, on the
    steady state. Only the ends are factored (LAPACK ``dpbtrf`` on the first and last ``h``
    columns joined, ``h`` = 64, 128, ... until two rows ``h / 2`` apart agree to
    :data:`STEADY_TOL`), the two triangular solves are LAPACK ``dtbtrs`` at the ends and,
    between them, the steady row's recursion run as an IIR filter
    (:func:`scipy.signal.lfilter`, forwards for ``U^T``, backwards for ``U``), the
    steady row refined so that the interior is reproduced to rounding
    (:func:`_spectral_factor`). The result differs from ``solveh_banded``'s by rounding:
    the GCV of a 1e4 - 1e5-frame centre of mass or of a synthetic signal moves by
    1e-16 - 3e-11 relative, as much as scaling the system by 3 moves ``solveh_banded``'s
    own (tests/test_gcv_eval.py). Falls back to ``solveh_banded`` when the rows do not
    settle by a quarter of the length, or beyond :data:`STEADY_GAIN_MAX` (large ``p``).

    Parameters
    ----------
    c, g : ndarray, shape (6, nb)
        Upper banded, as :func:`smoothing_matrices` returns them.
    p : float
    rhs : ndarray, shape (nb, k)
    fast_from : int
        The least ``nb`` solved by the steady factor.

    Returns
    -------
    ndarray, shape (nb, k)
    """
    nb = c.shape[1]
    factored = _steady_factor(c, g, p) if nb >= fast_from else None
    if factored is None:
        return _banded_solve(c + p * g, rhs)
    from scipy.linalg.lapack import dtbtrs
    from scipy.signal import lfilter

    u, h, a = factored
    r = np.asarray(rhs, dtype=np.float64)
    an = a / a[0]
    t0 = nb - h  # the first row of the tail block
    # U^T z = r: the head, the interior (forwards), the tail (its first rows lean on the
    # interior's last five)
    z = np.empty(r.shape)  # C order, whatever r's: the flat views below need it
    z[:h] = dtbtrs(u[:, :h], r[:h], trans="T")[0]
    z[h:t0] = lfilter([1.0], a, r[h:t0], axis=0,
                      zi=_initial_state(an, z[h - 1:h - DEGREE - 1:-1]))[0]
    rt = r[t0:].copy()
    # row t0 + t takes U[t0 + t - k, t0 + t] z[t0 + t - k] for t0 + t - k < t0, i.e.
    # column s = 5 + t - k of z[t0 - 5 : t0]: U[...] = u[s - t, h + t] for s >= t
    lean = np.where(_S5 >= _T5, u[np.maximum(_S5 - _T5, 0), h + _T5], 0.0)
    rt[:DEGREE] -= lean @ z[t0 - DEGREE:t0]
    z[t0:] = dtbtrs(u[:, h:], rt, trans="T")[0]
    # U x = z: the tail, the interior (backwards), the head (its last rows lean on the
    # interior's first five)
    x = np.empty(r.shape)
    x[t0:] = dtbtrs(u[:, h:], z[t0:], trans="N")[0]
    # backwards through the interior: the rows reversed as the flat block reversed (the
    # columns then come reversed too, and each is filtered on its own), so the result is
    # put back by one reversed flat copy, not a row-reversed one (8x slower for (n, 3))
    k = r.shape[1]
    back = lfilter([1.0], a, z[h:t0].reshape(-1)[::-1].reshape(-1, k), axis=0,
                   zi=_initial_state(an, x[t0:t0 + DEGREE])[:, ::-1])[0]
    x[h:t0].reshape(-1)[::-1] = back.reshape(-1)
    zh = z[:h].copy()
    # row h - 5 + t takes a[k] x[h - 5 + t + k] for h - 5 + t + k >= h, i.e. column
    # s = t + k - 5 of x[h : h + 5]: a[5 - t + s] for s <= t
    lean = np.where(_S5 <= _T5, a[np.minimum(DEGREE - _T5 + _S5, DEGREE)], 0.0)
    zh[h - DEGREE:] -= lean @ x[h:h + DEGREE]
    x[:h] = dtbtrs(u[:, :h], zh, trans="N")[0]
    return x


def smooth(y: NDArray[np.float64], p: float) -> NDArray[np.float64]:
    """The smoothing spline at the samples for smoothing parameter ``p``.

    Parameters
    ----------
    y : ndarray, shape (n,) or (n, K)
    p : float
        Weight of ``integral (s''')**2`` with the samples one unit apart.
    """
    from scipy.linalg import solveh_banded

    y = np.asarray(y, dtype=np.float64)
    b, c, g = smoothing_matrices(len(y))
    coef = solveh_banded(c + p * g, b.T @ y, check_finite=False)  # type: ignore[attr-defined]
    return np.asarray(b @ coef)  # type: ignore[operator]


@functools.lru_cache(maxsize=512)
def _spectrum(n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Generalised eigenvalues of ``B^T B`` against ``B^T B + G`` for ``n`` samples, and the
    squared projections of the centre sample's B-spline row on the eigenvectors.

    With ``C v = theta S v`` (``S = C + G``), ``C + p G = S V diag(theta + p (1 - theta))
    V^T S``, so ``tr A(p) = sum theta / (theta + p (1 - theta))`` and the centre diagonal
    of ``A(p)`` is ``sum w / (theta + p (1 - theta))``: every ``p`` costs O(n).
    """
    from scipy.linalg import eigh

    b, c, g = smoothing_matrices(n)
    nb = c.shape[1]
    cd, gd = _dense(c, nb), _dense(g, nb)
    theta, v = eigh(cd, cd + gd)
    row = b[[n // 2]].toarray()[0]  # type: ignore[index]
    w = (row @ v) ** 2
    return np.clip(theta, 0.0, 1.0), w


def _dense(band: NDArray[np.float64], nb: int) -> NDArray[np.float64]:
    m = np.zeros((nb, nb))
    for k in range(DEGREE + 1):
        d = band[DEGREE - k, k:]
        m += np.diag(d, k)
        if k:
            m += np.diag(d, -k)
    return m


@functools.lru_cache(maxsize=4096)
def _trace_exact(n: int, logp: float) -> tuple[float, float]:
    """``tr A`` for ``n`` samples, and the diagonal of ``A`` at the centre.

    At :data:`EXACT_TRACE_N` (the base every longer run extends from, evaluated at many
    ``p``) from the generalised eigenvalues, computed once; for shorter runs from one
    banded solve with the ``n`` columns of ``B^T`` (O(n^2), cheaper than an
    eigendecomposition for the few ``p`` a run needs).
    """
    if n == EXACT_TRACE_N:
        theta, w = _spectrum(n)
        den = theta + 10.0**logp * (1.0 - theta)
        return float(np.sum(theta / den)), float(np.sum(w / den))
    from scipy.linalg import solveh_banded

    b, c, g = smoothing_matrices(n)
    bd = b.toarray()  # type: ignore[attr-defined]
    y = solveh_banded(c + 10.0**logp * g, bd.T, check_finite=False)  # M^-1 B^T
    diag = np.einsum("ij,ji->i", bd, y)
    return float(diag.sum()), float(diag[n // 2])


def influence_trace(n: int, logp: float) -> float:
    """``tr A(p)`` for ``n`` equidistant samples, ``p = 10**logp``."""
    if n <= EXACT_TRACE_N:
        return _trace_exact(n, logp)[0]
    tr, centre = _trace_exact(EXACT_TRACE_N, logp)
    return tr + (n - EXACT_TRACE_N) * centre


def _band_quadratic(band: NDArray[np.float64], c: NDArray[np.float64]) -> float:
    """``sum over columns of c^T M c`` for ``M`` in upper banded form, ``c`` (nb, K)."""
    out = float(np.sum(band[DEGREE][:, None] * c * c))
    for k in range(1, DEGREE + 1):
        out += 2.0 * float(np.sum(band[DEGREE - k, k:][:, None] * c[:-k] * c[k:]))
    return out


def _criterion(flat: NDArray[np.float64], variance: float):  # type: ignore[no-untyped-def]
    """The MSE criterion of ``flat`` (n, K) as a function of ``log10 p``.

    ``RSS = y^T y - 2 c^T B^T y + c^T B^T B c`` with ``y`` centred (the spline reproduces
    constants), so each ``p`` costs one banded solve.
    """
    from scipy.linalg import LinAlgError, solveh_banded

    n, k = flat.shape
    yc = flat - flat.mean(axis=0)
    b, c, g = smoothing_matrices(n)
    bty = np.asarray(b.T @ yc)  # type: ignore[attr-defined]
    yty = float(np.sum(yc * yc))

    def crit(logp: float) -> float:
        try:
            coef = solveh_banded(c + 10.0**logp * g, bty, check_finite=False)
        except LinAlgError:  # numerically singular (p far too large): never the optimum
            return float("inf")
        rss = max(yty - 2.0 * float(np.sum(coef * bty)) + _band_quadratic(c, coef), 0.0)
        return rss / (n * k) - variance + 2.0 * variance * influence_trace(n, logp) / n

    return crit


def mse_criterion(y: NDArray[np.float64], logp: float, variance: float) -> float:
    """GCVSPL's MSE-mode criterion for signals ``y`` (n, K) at ``p = 10**logp``."""
    flat = np.asarray(y, dtype=np.float64).reshape(len(y), -1)
    return float(_criterion(flat, variance)(logp))


def woltring_mse(y: NDArray[np.float64], variance: float) -> tuple[NDArray[np.float64], float]:
    """Smooth ``y`` (n, K) with the Woltring spline, ``p`` chosen in MSE mode.

    Parameters
    ----------
    y : ndarray, shape (n,) or (n, K), n >= 6
        Equidistant samples; the K signals share ``p``.
    variance : float
        The noise variance (Nexus's "MSE" value, mm**2 for markers in mm), > 0.

    Returns
    -------
    smoothed : ndarray, same shape as ``y``
    logp : float
        ``log10`` of the smoothing parameter chosen.
    """
    from scipy.optimize import minimize_scalar

    y = np.asarray(y, dtype=np.float64)
    flat = y.reshape(len(y), -1)
    f = _criterion(flat, variance)
    crit = {float(lp): f(float(lp)) for lp in _COARSE}
    grid = sorted(crit)
    k = int(np.argmin([crit[g] for g in grid]))
    best = grid[k]
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    if hi > lo:
        res = minimize_scalar(f, bounds=(lo, hi), method="bounded",
                              options={"xatol": _FINE_STEP / 5})
        if res.fun <= crit[best]:
            best = float(res.x)
    return smooth(flat, 10.0**best).reshape(y.shape), best
