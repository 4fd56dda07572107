"""Gap filling's per-gap steps cost O(gap + the context it needs), not O(n_frames), and give
what the old rules gave (issue 15 item 5).

The old rules are kept here in their plain form: the context search that fell back to a
scan of the whole trial, and the rigid fill's validity mask of the whole trial per gap.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pytest
from numpy.typing import NDArray

from gaitangles.preprocess.fill import _context, _kabsch, rigid_fill


def old_context(valid: NDArray[np.bool_], start: int, stop: int, want: int) -> NDArray[np.intp]:
    reach = 8 * want
    lo = max(start - reach, 0)
    before = np.flatnonzero(valid[lo:start])[-want:] + lo
    if len(before) < want and lo > 0:
        before = np.flatnonzero(valid[:start])[-want:]
    hi = min(stop + reach, len(valid))
    after = np.flatnonzero(valid[stop:hi])[:want] + stop
    if len(after) < want and hi < len(valid):
        after = np.flatnonzero(valid[stop:])[:want] + stop
    return np.concatenate((before, after))


def old_rigid_fill(markers: Mapping[str, NDArray[np.float64]], target: str,
                   donors: Sequence[str], start: int, stop: int) -> NDArray[np.float64]:
    x = markers[target]
    n = len(x)
    want = (stop - start) // 2 + 5
    lo, hi = max(start - 8 * want, 0), min(stop + 8 * want, n)
    ok = np.zeros(n, dtype=bool)
    ok[lo:hi] = np.all(np.isfinite(x[lo:hi]), axis=1)
    for d in donors:
        ok[lo:hi] &= np.all(np.isfinite(markers[d][lo:hi]), axis=1)
    ref_i = start - 1 if start > 0 else stop
    span = np.arange(start, stop)
    idx = old_context(ok, start, stop, want)
    frames = np.concatenate((idx, span))
    cur = np.stack([markers[d][frames] for d in donors], axis=1)
    ref = np.stack([markers[d][ref_i] for d in donors])
    rot, t = _kabsch(ref, cur)
    pred = np.einsum("nij,j->ni", rot, x[ref_i]) + t
    n_ctx = len(idx)
    gap_pred = pred[n_ctx:]
    n_before = int(np.sum(idx < start))
    if start == 0 or stop == n or n_before < 3 or n_ctx - n_before < 3:
        return np.asarray(gap_pred)
    from scipy.interpolate import make_interp_spline

    resid = x[idx] - pred[:n_ctx]
    sp = make_interp_spline(idx.astype(np.float64), resid, k=5, axis=0)
    return np.asarray(gap_pred + sp(span.astype(np.float64)))


@pytest.mark.parametrize("seed", range(30))
def test_context_as_the_old_rule(seed: int) -> None:
    """Dense and very sparse validity (where the old rule fell back to the whole trial)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 3000))
    density = float(rng.choice([0.02, 0.1, 0.5, 0.95]))
    valid = rng.random(n) < density
    for _ in range(40):
        start = int(rng.integers(0, n))
        stop = int(rng.integers(start, min(start + 40, n) + 1))
        want = int(rng.integers(1, 30))
        np.testing.assert_array_equal(_context(valid, start, stop, want),
                                      old_context(valid, start, stop, want))


@pytest.mark.parametrize("seed", range(8))
def test_rigid_fill_as_the_old_rule(seed: int) -> None:
    """A moving rigid cluster of four markers with gaps in the donors and the target."""
    rng = np.random.default_rng(100 + seed)
    n = 600
    t = np.arange(n) / 100.0
    ang = 0.5 * np.sin(2 * np.pi * 0.7 * t)
    c, s = np.cos(ang), np.sin(ang)
    body = rng.normal(0, 60, (4, 3))
    pos = np.stack([300 * t, 20 * np.sin(3 * t), 900 + 10 * np.cos(5 * t)], axis=1)
    names = ["T", "A", "B", "C"]
    markers = {}
    for k, name in enumerate(names):
        p = body[k]
        rot = np.stack([c * p[0] - s * p[1], s * p[0] + c * p[1], np.full(n, p[2])], axis=1)
        x = pos + rot + rng.normal(0, 0.5, (n, 3))
        # gaps in every marker: many in the target, a few in the donors
        for _ in range(int(rng.integers(5, 30) if name == "T" else rng.integers(0, 6))):
            a = int(rng.integers(0, n - 1))
            x[a : a + int(rng.integers(1, 15))] = np.nan
        markers[name] = x
    valid_t = np.isfinite(markers["T"]).all(axis=1)
    d = np.diff(np.concatenate(([1], valid_t.astype(np.int8), [1])))
    gaps = list(zip(np.flatnonzero(d == -1), np.flatnonzero(d == 1), strict=True))
    checked = 0
    for start, stop in gaps:
        donors = ("A", "B", "C")
        lo, hi = max(start - 1, 0), min(stop + 1, n)
        if not all(np.isfinite(markers[m][lo:hi]).all() for m in donors):
            continue
        got = rigid_fill(markers, "T", donors, int(start), int(stop))
        want = old_rigid_fill(markers, "T", donors, int(start), int(stop))
        np.testing.assert_array_equal(got, want)
        checked += 1
    assert checked > 0
