"""Gap filling of labelled marker trajectories.

Four methods, chosen per gap (a run of frames where a marker has no sample):

``spline``
    A quintic interpolating spline (as Nexus's Woltring fill) through the valid samples
    around the gap (up to ``gap // 2 + 5`` frames on each side, as Nexus's pipeline
    Woltring fill looks for; at least 3 on each side). For short gaps.
``pattern``
    Nexus's pattern fill from one donor marker ``D`` valid over the gap and at both of its
    ends ``a``, ``b``: ``F(t) = V_F(t) + D(t) - V_D(t)``, where ``V_G`` is the straight line
    from ``G(a)`` to ``G(b)``. The donor is the marker of the same segment (else any
    marker) whose velocity correlates best with the target's around the gap.
``rigid``
    Rigid-body fill from three or more other markers of the same Plug-in Gait cluster
    (:data:`CLUSTERS`) valid over the gap: the least-squares rigid motion (Kabsch) of the
    donors from the last valid frame before the gap to each gap frame carries the target's
    position forward; the same from the first valid frame after the gap carries it back;
    the two are blended linearly over the gap, so the fill meets the measured samples at
    both ends. A gap at the start or end of the trial is filled from its one side.
``auto``
    Per gap: ``spline`` for gaps of at most :data:`AUTO_SPLINE_SECONDS` (10 frames at
    100 Hz), else ``rigid`` where a rigid donor set exists, else ``spline`` up to twice
    that length, else ``pattern`` where a correlated donor exists (the order the
    validation on real trials gives, docs/validation-fill.md). A rigid gap up to twice
    the spline limit is filled by ``rigid+spline``: the rigid and the spline fills
    averaged with weights inversely proportional to their leave-out errors (each method
    run on gaps of the same length cut into the marker's own samples just before and
    just after the gap, :func:`leave_out_mse`).

A gap longer than ``max_gap`` frames, or that no method can fill (no donors, too few
samples around it), stays missing and is reported with the reason. A gap filled by a
method whose error at that gap length was large on the validation's real trials
(:func:`expected_error` above :data:`FILL_WARN_MM`) is filled and warned about
(:class:`~gaitangles.errors.FillWarning`).
"""

from __future__ import annotations

import dataclasses
import math
import re
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from ..errors import FillWarning, MissingMarkerError
from ..trial import Trial

__all__ = [
    "CLUSTERS",
    "METHODS",
    "AUTO_SPLINE_SECONDS",
    "FillRecord",
    "find_gaps",
    "physical_labels",
    "fill_markers",
    "fill_trial",
    "expected_error",
    "leave_out_mse",
    "EXPECTED_RMS_MM",
    "FILL_WARN_MM",
]

METHODS = ("auto", "spline", "pattern", "rigid")

#: Gaps up to this long (seconds) are spline-filled by ``auto``.
AUTO_SPLINE_SECONDS = 0.1

#: Minimum velocity correlation of a pattern donor taken from outside the segment.
MIN_DONOR_CORRELATION = 0.8

#: Gap durations (s) of :data:`EXPECTED_RMS_MM`: 5, 10, 20, 40 frames at 100 Hz.
EXPECTED_SECONDS: tuple[float, ...] = (0.05, 0.1, 0.2, 0.4)

#: RMS 3D error (mm) of each method per marker group at :data:`EXPECTED_SECONDS`, measured
#: on six real walking trials (docs/validation-fill.md, ``scripts/validation_fill.py``;
#: tests/test_fill_safety.py checks these figures against that page). ``rigid+spline``
#: uses the ``rigid`` row (it was below it at every length it is used for).
EXPECTED_RMS_MM: dict[tuple[str, str], tuple[float, ...]] = {
    ("spline", "pelvis"): (0.011, 0.132, 1.483, 6.326),
    ("spline", "thigh"): (0.045, 0.587, 3.830, 19.905),
    ("spline", "shank"): (0.100, 0.656, 6.719, 29.284),
    ("spline", "foot"): (0.057, 0.649, 6.725, 37.920),
    ("spline", "head"): (0.004, 0.055, 0.513, 4.975),
    ("pattern", "pelvis"): (0.744, 1.971, 5.275, 10.781),
    ("pattern", "thigh"): (1.217, 3.357, 8.490, 19.274),
    ("pattern", "shank"): (2.366, 6.450, 15.408, 36.015),
    ("pattern", "foot"): (2.517, 6.792, 16.916, 37.056),
    ("pattern", "head"): (0.279, 0.872, 2.338, 5.734),
    ("rigid", "pelvis"): (0.017, 0.197, 1.606, 3.453),
    ("rigid", "head"): (0.007, 0.098, 0.345, 1.050),
}

#: A fill whose expected RMS error (:func:`expected_error`) is above this (mm) is warned
#: about: the validation measured ~0.15 deg of the 30 Nexus angles per mm of marker error
#: (lower-body markers, 10-40-frame gaps), so 3 mm is where the angles pass 0.5 deg.
FILL_WARN_MM = 3.0

_GROUP_OF = {"ASI": "pelvis", "PSI": "pelvis", "SACR": "pelvis", "FHD": "head",
             "BHD": "head", "THI": "thigh", "KNE": "thigh", "TIB": "shank", "ANK": "shank",
             "HEE": "foot", "TOE": "foot"}


def marker_group(label: str) -> str:
    """The validation's group of a Plug-in Gait marker (``"pelvis"``... ``"foot"``), or
    ``"other"`` for a marker the validation did not measure."""
    key = label[1:] if label[:1] in ("L", "R") and label[1:] in _GROUP_OF else label
    return _GROUP_OF.get(key, "other")


def expected_error(method: str, label: str, n_frames: int, rate: float) -> float:
    """Expected RMS error (mm) of a ``method`` fill of an ``n_frames`` gap of ``label``.

    Log-log interpolation of :data:`EXPECTED_RMS_MM` in the gap's duration (extended
    along the end segments beyond 0.05-0.4 s); a marker of a group the method was not
    measured on (a thigh cluster with KAD for ``rigid``, the arms) gets the method's worst
    measured group. NaN for a method never measured.
    """
    base = "rigid" if method == "rigid+spline" else method
    group = marker_group(label)
    rows = [v for (m, g), v in EXPECTED_RMS_MM.items() if m == base and g == group]
    if not rows:  # a group the method was not measured on: its worst measured group
        rows = [v for (m, _), v in EXPECTED_RMS_MM.items() if m == base]
    if not rows or rate <= 0 or n_frames < 1:
        return float("nan")
    vals = np.max(np.asarray(rows, dtype=np.float64), axis=0)
    lx = np.log(np.asarray(EXPECTED_SECONDS))
    ly = np.log(np.maximum(vals, 1e-6))
    x = math.log(n_frames / rate)
    if x <= lx[0]:
        y = ly[0] + (x - lx[0]) * (ly[1] - ly[0]) / (lx[1] - lx[0])
    elif x >= lx[-1]:
        y = ly[-1] + (x - lx[-1]) * (ly[-1] - ly[-2]) / (lx[-1] - lx[-2])
    else:
        y = float(np.interp(x, lx, ly))
    return float(math.exp(y))


def _sides(labels: Sequence[str]) -> tuple[tuple[str, ...], ...]:
    return tuple(tuple(s + lab for lab in labels) for s in ("L", "R"))


#: Plug-in Gait marker clusters treated as (near-)rigid, per segment. The thigh of the
#: standard marker set carries only LTHI and LKNE, so it has a rigid set only with the
#: KAD or extra thigh markers; shank and foot include the ankle / knee marker on the
#: joint axis, which moves little relative to the segment (the blend absorbs the rest).
CLUSTERS: dict[str, tuple[str, ...]] = {
    "pelvis": ("LASI", "RASI", "LPSI", "RPSI", "SACR"),
    "head": ("LFHD", "RFHD", "LBHD", "RBHD"),
    "thorax": ("C7", "T10", "CLAV", "STRN", "RBAK"),
}
for _seg, _labs in (
    ("thigh", ("THI", "KNE", "KAX", "KD1", "KD2", "THAP", "THAD")),
    ("shank", ("TIB", "ANK", "KNE", "TIAP", "TIAD", "MED")),
    ("foot", ("HEE", "TOE", "ANK")),
):
    _left, _right = _sides(_labs)
    CLUSTERS[f"L{_seg}"] = _left
    CLUSTERS[f"R{_seg}"] = _right

_VIRTUAL = re.compile(
    r"^([LR]?(PEL|FE|TI|FO|TO|HED|CL|HU|RA|HN|TRX)[OALP]|[LR](HJC|KJC|AJC|SJC|EJC|WJC)|"
    r"CentreOfMass.*|.*Angles?|.*Forces?|.*Moments?|.*Powers?)$"
)


@dataclasses.dataclass(frozen=True)
class FillRecord:
    """One gap of one marker, filled or not.

    Attributes
    ----------
    marker : str
    first_frame, last_frame : int
        Capture frame numbers of the first and last missing sample.
    method : str
        ``"spline"``, ``"pattern"``, ``"rigid"``, or ``""`` when not filled.
    donors : tuple of str
        The markers the fill was built from.
    reason : str
        Why the gap stays missing (empty when filled).
    weights : tuple of float
        ``rigid+spline``: the weights of the rigid and the spline fill.
    expected_mm : float
        The fill's expected RMS error (mm, :func:`expected_error`); NaN when not filled.
    """

    marker: str
    first_frame: int
    last_frame: int
    method: str
    donors: tuple[str, ...] = ()
    reason: str = ""
    weights: tuple[float, ...] = ()
    expected_mm: float = float("nan")

    @property
    def n_frames(self) -> int:
        return self.last_frame - self.first_frame + 1

    @property
    def filled(self) -> bool:
        return bool(self.method)

    def line(self) -> str:
        """One line for stderr."""
        span = f"{self.marker} frames {self.first_frame}-{self.last_frame} ({self.n_frames})"
        if self.filled:
            via = f" from {', '.join(self.donors)}" if self.donors else ""
            w = (f" (weights {'/'.join(f'{x:.2f}' for x in self.weights)})"
                 if self.weights else "")
            return f"filled {span}: {self.method}{w}{via}"
        return f"not filled {span}: {self.reason}"


def find_gaps(valid: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Runs of ``False`` in ``valid``.

    Parameters
    ----------
    valid : ndarray of bool, shape (n_frames,)

    Returns
    -------
    list of (start, stop)
        Half-open index ranges ``[start, stop)`` of the missing runs.
    """
    v = np.asarray(valid, dtype=bool)
    d = np.diff(np.concatenate(([1], v.astype(np.int8), [1])))
    starts = np.flatnonzero(d == -1)
    stops = np.flatnonzero(d == 1)
    return [(int(a), int(b)) for a, b in zip(starts, stops, strict=True)]


def physical_labels(labels: Iterable[str]) -> list[str]:
    """The labels that are measured trajectories: not Plug-in Gait bones, joint centres or
    model outputs, and not unlabelled (``*115``) reconstructions."""
    return [lab for lab in labels if not lab.startswith("*") and not _VIRTUAL.match(lab)]


def _valid(x: NDArray[np.float64]) -> NDArray[np.bool_]:
    return np.all(np.isfinite(x), axis=1)


def _context(valid: NDArray[np.bool_], start: int, stop: int, want: int) -> NDArray[np.intp]:
    """Up to ``want`` valid frame indices before ``start`` and after ``stop`` (sorted).

    Searched in a window first (8 ``want`` frames each side), widened fourfold while it
    holds too few (up to the whole trial), so that a gap costs O(gap + the distance to its
    context samples), never O(n_frames) per gap.
    """
    n = len(valid)
    reach = 8 * want
    while True:
        lo = max(start - reach, 0)
        before = np.flatnonzero(valid[lo:start])[-want:] + lo
        if len(before) >= want or lo == 0:
            break
        reach *= 4
    reach = 8 * want
    while True:
        hi = min(stop + reach, n)
        after = np.flatnonzero(valid[stop:hi])[:want] + stop
        if len(after) >= want or hi == n:
            break
        reach *= 4
    return np.concatenate((before, after))


def spline_fill(
    x: NDArray[np.float64], valid: NDArray[np.bool_], start: int, stop: int
) -> NDArray[np.float64] | str:
    """Cubic-spline values for frames ``[start, stop)``, or the reason it cannot."""
    from scipy.interpolate import make_interp_spline

    n_gap = stop - start
    want = n_gap // 2 + 5
    idx = _context(valid, start, stop, want)
    n_before = int(np.sum(idx < start))
    n_after = idx.size - n_before
    if n_before < 3 or n_after < 3:
        return "fewer than 3 valid samples on a side of the gap"
    sp = make_interp_spline(idx.astype(np.float64), x[idx], k=5, axis=0)
    return np.asarray(sp(np.arange(start, stop, dtype=np.float64)))


def _velocity_correlation(
    a: NDArray[np.float64], b: NDArray[np.float64]
) -> float:
    """Mean over axes of the Pearson correlation of two trajectories' first differences."""
    va = np.diff(a, axis=0)
    vb = np.diff(b, axis=0)
    ok = np.all(np.isfinite(va), axis=1) & np.all(np.isfinite(vb), axis=1)
    if ok.sum() < 5:
        return -1.0
    va, vb = va[ok] - va[ok].mean(0), vb[ok] - vb[ok].mean(0)
    den = np.sqrt((va**2).sum(0) * (vb**2).sum(0))
    r = np.where(den > 0, (va * vb).sum(0) / np.where(den > 0, den, 1.0), 0.0)
    return float(r.mean())


def _cluster_of(label: str) -> tuple[str, ...]:
    mates: list[str] = []
    for labs in CLUSTERS.values():
        if label in labs:
            mates += [m for m in labs if m != label and m not in mates]
    return tuple(mates)


def pattern_donor(
    markers: Mapping[str, NDArray[np.float64]],
    valid: Mapping[str, NDArray[np.bool_]],
    target: str,
    start: int,
    stop: int,
) -> tuple[str | None, str]:
    """The best pattern donor for ``target`` over ``[start, stop)``, or None with the reason."""
    n = len(valid[target])
    if start == 0 or stop == n:
        return None, "the gap reaches the start or end of the trial (pattern needs both ends)"
    a, b = start - 1, stop
    w = max(stop - start, 10)
    lo, hi = max(a - w, 0), min(b + w + 1, n)
    mates = set(_cluster_of(target))
    best: tuple[float, str] | None = None
    missing_mates = []
    for lab, x in markers.items():
        if lab == target or lab not in valid:
            continue
        if not valid[lab][a : b + 1].all():
            if lab in mates:
                missing_mates.append(lab)
            continue
        r = _velocity_correlation(markers[target][lo:hi], x[lo:hi])
        score = r + (1.0 if lab in mates else 0.0)  # a segment mate always ranks first
        if lab not in mates and r < MIN_DONOR_CORRELATION:
            continue
        if best is None or score > best[0]:
            best = (score, lab)
    if best is None:
        why = "no donor marker is valid over the gap"
        if missing_mates:
            why += f" (the segment's {', '.join(sorted(missing_mates))} are missing there too)"
        return None, why
    return best[1], ""


def pattern_fill(
    x: NDArray[np.float64], donor: NDArray[np.float64], start: int, stop: int
) -> NDArray[np.float64]:
    """Nexus's pattern fill of frames ``[start, stop)`` of ``x`` from ``donor``."""
    a, b = start - 1, stop
    s = (np.arange(start, stop, dtype=np.float64) - a)[:, None] / (b - a)
    vx = x[a] + s * (x[b] - x[a])
    vd = donor[a] + s * (donor[b] - donor[a])
    return np.asarray(vx + donor[start:stop] - vd)


def _kabsch(
    ref: NDArray[np.float64], cur: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rigid motions mapping ``ref`` (k, 3) onto each ``cur`` (n, k, 3).

    Returns R (n, 3, 3) and t (n, 3) with ``cur ~= ref @ R^T + t``.
    """
    rc = ref.mean(axis=0)
    cc = cur.mean(axis=1)
    h = np.einsum("kj,nki->nji", ref - rc, cur - cc[:, None, :])  # (n, 3, 3) = P^T Q
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.einsum("nij,njk->nik", u, vt)))
    fix = np.ones((len(d), 3))
    fix[:, 2] = d
    rot = np.einsum("nji,nj,nkj->nik", vt, fix, u)  # V diag U^T
    t = cc - np.einsum("nij,j->ni", rot, rc)
    return rot, t


def _clusters_of(label: str) -> list[tuple[str, ...]]:
    return [tuple(m for m in labs if m != label) for labs in CLUSTERS.values() if label in labs]


def _rigid_residual(points_a: NDArray[np.float64], points_b: NDArray[np.float64]) -> float:
    """RMS distance (mm) left after the best rigid motion of ``points_a`` onto ``points_b``."""
    rot, t = _kabsch(points_a, points_b[None])
    moved = points_a @ rot[0].T + t[0]
    return float(np.sqrt(np.mean(np.sum((moved - points_b) ** 2, axis=1))))


def rigid_donors(
    markers: Mapping[str, NDArray[np.float64]],
    valid: Mapping[str, NDArray[np.bool_]],
    target: str,
    start: int,
    stop: int,
) -> tuple[tuple[str, ...], str]:
    """Three or more markers of one cluster of ``target``, valid over the gap and its ends.

    Of the clusters holding ``target`` (the ankle marker is in the shank's and the foot's),
    the one that moves most rigidly with the target between the frames bounding the gap
    (smallest Kabsch residual) is taken.
    """
    clusters = _clusters_of(target)
    if not clusters:
        return (), f"{target} belongs to no Plug-in Gait cluster"
    n = len(valid[target])
    lo, hi = max(start - 1, 0), min(stop + 1, n)
    ends = [i for i in (start - 1, stop) if 0 <= i < n]
    best: tuple[float, tuple[str, ...]] | None = None
    why = ""
    for mates in clusters:
        ok = tuple(m for m in mates if m in valid and valid[m][lo:hi].all())
        if len(ok) < 3:
            present = [m for m in mates if m in valid]
            if present and not ok:
                why = (f"every other marker of its segment ({', '.join(present)}) is missing "
                       "over the gap")
            elif not why:
                why = (f"only {len(ok)} other marker(s) of its segment valid over the gap "
                       "(rigid needs 3)")
            continue
        if len(ends) == 2:
            group = (*ok, target)
            pa = np.stack([markers[m][ends[0]] for m in group])
            pb = np.stack([markers[m][ends[1]] for m in group])
            score = _rigid_residual(pa, pb)
        else:
            score = 0.0
        if best is None or score < best[0]:
            best = (score, ok)
    if best is None:
        return (), why
    return best[1], ""


def rigid_fill(
    markers: Mapping[str, NDArray[np.float64]],
    target: str,
    donors: Sequence[str],
    start: int,
    stop: int,
) -> NDArray[np.float64]:
    """Rigid-body fill of frames ``[start, stop)`` of ``target`` from ``donors``.

    The donors' least-squares rigid motion from a reference frame next to the gap carries
    the target's reference position to every frame around and in the gap; what that
    prediction misses on the valid frames around the gap (skin motion, a cluster not quite
    rigid) is smooth and small, and is interpolated over the gap with the quintic spline of
    :func:`spline_fill`. A gap at the start or end of the trial gets the prediction alone.
    """
    x = markers[target]
    n = len(x)
    want = (stop - start) // 2 + 5
    # the frames valid for the target and every donor, in a window around the gap (an
    # array of the window only: one of the whole trial per gap made a long trial's fill
    # O(n_frames) per gap)
    lo, hi = max(start - 8 * want, 0), min(stop + 8 * want, n)
    ok = np.all(np.isfinite(x[lo:hi]), axis=1)
    for d in donors:
        ok &= np.all(np.isfinite(markers[d][lo:hi]), axis=1)
    ref_i = start - 1 if start > 0 else stop
    span = np.arange(start, stop)
    idx = _context(ok, start - lo, stop - lo, want) + lo
    frames = np.concatenate((idx, span))
    cur = np.stack([markers[d][frames] for d in donors], axis=1)  # (f, k, 3)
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


FillFunction = Callable[
    [Mapping[str, NDArray[np.float64]], Mapping[str, NDArray[np.bool_]], int, int],
    "NDArray[np.float64] | str",
]


def leave_out_mse(
    markers: Mapping[str, NDArray[np.float64]],
    valid: Mapping[str, NDArray[np.bool_]],
    target: str,
    start: int,
    stop: int,
    donors: Sequence[str],
    fill: FillFunction,
) -> float:
    """Mean squared 3D error (mm**2) of ``fill`` on the target's own samples next to a gap.

    A gap of the same length is cut into ``target`` just before the gap (its after-side
    context ending where the gap begins) and just after it, wherever those frames and
    their ``n // 2 + 5`` context frames on each side are valid for ``target`` and every
    donor; ``fill(markers, valid, start, stop)`` fills it from a window holding only those
    frames, and the result is compared with the samples cut out.

    Returns
    -------
    float
        The mean over the pseudo-gaps filled, NaN when none could be cut.
    """
    n = stop - start
    k = n // 2 + 5
    total = len(valid[target])
    errs = []
    for p0 in (start - k - n, stop + k):
        lo, hi = p0 - k, p0 + n + k
        if lo < 0 or hi > total:
            continue
        if not all(valid[m][lo:hi].all() for m in (target, *donors)):
            continue
        sub = {m: markers[m][lo:hi] for m in (target, *donors)}
        y = sub[target].copy()
        y[k : k + n] = np.nan
        sub[target] = y
        sub_valid = {m: np.ones(hi - lo, dtype=bool) for m in sub}
        sub_valid[target] = _valid(y)
        vals = fill(sub, sub_valid, k, k + n)
        if isinstance(vals, str):
            continue
        d = np.asarray(vals) - markers[target][p0 : p0 + n]
        errs.append(float(np.mean(np.sum(d**2, axis=1))))
    return float(np.mean(errs)) if errs else float("nan")


def rigid_spline_blend(
    markers: Mapping[str, NDArray[np.float64]],
    valid: Mapping[str, NDArray[np.bool_]],
    target: str,
    donors: Sequence[str],
    start: int,
    stop: int,
    rigid: NDArray[np.float64],
) -> tuple[NDArray[np.float64], float] | None:
    """The rigid and spline fills of a gap averaged with inverse leave-out MSE weights.

    Returns the blended values and the rigid fill's weight, or None when the spline cannot
    fill the gap or either leave-out error cannot be measured (the rigid fill stands).
    """
    spline = spline_fill(markers[target], valid[target], start, stop)
    if isinstance(spline, str):
        return None

    def by_spline(m: Mapping[str, NDArray[np.float64]], v: Mapping[str, NDArray[np.bool_]],
                  a: int, b: int) -> NDArray[np.float64] | str:
        return spline_fill(m[target], v[target], a, b)

    def by_rigid(m: Mapping[str, NDArray[np.float64]], v: Mapping[str, NDArray[np.bool_]],
                 a: int, b: int) -> NDArray[np.float64] | str:
        return rigid_fill(m, target, donors, a, b)

    e_rigid = leave_out_mse(markers, valid, target, start, stop, donors, by_rigid)
    e_spline = leave_out_mse(markers, valid, target, start, stop, donors, by_spline)
    if not (np.isfinite(e_rigid) and np.isfinite(e_spline)):
        return None
    w_r, w_s = 1.0 / max(e_rigid, 1e-12), 1.0 / max(e_spline, 1e-12)
    w = w_r / (w_r + w_s)
    return np.asarray(w * rigid + (1.0 - w) * spline), float(w)


def fill_markers(
    markers: Mapping[str, NDArray[np.float64]],
    *,
    rate: float,
    max_gap: int = 20,
    method: str = "auto",
    labels: Sequence[str] | None = None,
    first_frame: int = 1,
    warn: bool = True,
) -> tuple[dict[str, NDArray[np.float64]], list[FillRecord]]:
    """Fill the gaps of marker trajectories.

    Parameters
    ----------
    markers : mapping of str to ndarray, shape (n_frames, 3), mm
        NaN where a sample is missing. Donors are taken from all of them.
    rate : float
        Frame rate in Hz (``auto`` scales its spline limit with it).
    max_gap : int
        Longest gap filled, in frames; longer gaps stay missing.
    method : {"auto", "spline", "pattern", "rigid"}
    labels : sequence of str, optional
        The markers to fill (default: :func:`physical_labels` of ``markers``).
    first_frame : int
        Capture frame number of the first sample (for the report).
    warn : bool
        Emit a :class:`~gaitangles.errors.FillWarning` for every gap filled whose
        expected error (:func:`expected_error`) is above :data:`FILL_WARN_MM`.

    Returns
    -------
    filled : dict of str to ndarray, shape (n_frames, 3)
        Every marker; those filled are new arrays, the rest the inputs.
    report : list of FillRecord
        One per gap of the markers filled, in marker then frame order.

    Notes
    -----
    Gaps are filled from the input samples only: a filled gap never serves as donor or
    context for another gap, so the result does not depend on the order of the markers.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if max_gap < 1:
        raise ValueError(f"max_gap must be at least 1 frame, got {max_gap}")
    arrays = {k: np.asarray(v, dtype=np.float64) for k, v in markers.items()}
    valid = {k: _valid(v) for k, v in arrays.items()}
    todo = physical_labels(arrays) if labels is None else list(labels)
    unknown = [lab for lab in todo if lab not in arrays]
    if unknown:
        raise MissingMarkerError(
            f"markers to fill are not in the trial: {', '.join(unknown)}"
        )
    auto_spline = max(int(round(AUTO_SPLINE_SECONDS * rate)), 1)
    out = dict(arrays)
    report: list[FillRecord] = []
    for lab in todo:
        x = arrays[lab]
        v = valid[lab]
        if not v.any():
            continue  # an absent trajectory is not a gap
        gaps = find_gaps(v)
        if not gaps:
            continue
        new = x.copy()
        for start, stop in gaps:
            rec = _fill_one(arrays, valid, lab, start, stop, new, max_gap, method,
                            auto_spline, first_frame)
            if rec.filled:
                rec = dataclasses.replace(
                    rec, expected_mm=expected_error(rec.method, lab, rec.n_frames, rate))
                if warn and rec.expected_mm > FILL_WARN_MM:
                    warnings.warn(FillWarning(_risk_message(rec, rate)), stacklevel=2)
            report.append(rec)
        out[lab] = new
    return out, report


def _risk_message(rec: FillRecord, rate: float) -> str:
    via = f" from {', '.join(rec.donors)}" if rec.donors else ""
    group = marker_group(rec.marker)
    where = f"{group} markers" if group != "other" else "the worst marker group"
    return (f"{rec.marker} frames {rec.first_frame}-{rec.last_frame} ({rec.n_frames}) "
            f"filled by {rec.method}{via}: {rec.method} fills of {rec.n_frames / rate:.2f} s "
            f"gaps of {where} were {rec.expected_mm:.1f} mm RMS off on the real trials of "
            f"docs/validation-fill.md, above {FILL_WARN_MM:g} mm (about 0.5 deg on the "
            "angles); check it, or fill shorter gaps only (a smaller max_gap=)")


def _fill_one(
    arrays: Mapping[str, NDArray[np.float64]],
    valid: Mapping[str, NDArray[np.bool_]],
    lab: str,
    start: int,
    stop: int,
    new: NDArray[np.float64],
    max_gap: int,
    method: str,
    auto_spline: int,
    first_frame: int,
) -> FillRecord:
    x = arrays[lab]
    v = valid[lab]
    n_gap = stop - start
    f0, f1 = first_frame + start, first_frame + stop - 1

    def missing(reason: str) -> FillRecord:
        return FillRecord(lab, f0, f1, "", (), reason)

    if n_gap > max_gap:
        return missing(f"longer than max_gap={max_gap}")
    edge = start == 0 or stop == len(x)
    reasons: list[str] = []
    if method == "auto":
        order = ["spline"] if n_gap <= auto_spline and not edge else []
        order.append("rigid")
        if n_gap <= 2 * auto_spline:
            order.append("spline")
        order.append("pattern")
    else:
        order = [method]
    for m in order:
        if m == "spline":
            if edge:
                reasons.append("spline: the gap reaches the start or end of the trial")
                continue
            vals = spline_fill(x, v, start, stop)
            if isinstance(vals, str):
                reasons.append(f"spline: {vals}")
                continue
            new[start:stop] = vals
            return FillRecord(lab, f0, f1, "spline")
        if m == "rigid":
            donors, why = rigid_donors(arrays, valid, lab, start, stop)
            if why:
                reasons.append(f"rigid: {why}")
                continue
            if not edge and not (v[start - 1] and v[stop]):
                reasons.append("rigid: no sample on either side")
                continue
            vals = rigid_fill(arrays, lab, donors, start, stop)
            if method == "auto" and not edge and n_gap <= 2 * auto_spline:
                blend = rigid_spline_blend(arrays, valid, lab, donors, start, stop, vals)
                if blend is not None:
                    new[start:stop] = blend[0]
                    return FillRecord(lab, f0, f1, "rigid+spline", donors,
                                      weights=(blend[1], 1.0 - blend[1]))
            new[start:stop] = vals
            return FillRecord(lab, f0, f1, "rigid", donors)
        if m == "pattern":
            donor, why = pattern_donor(arrays, valid, lab, start, stop)
            if donor is None:
                reasons.append(f"pattern: {why}")
                continue
            new[start:stop] = pattern_fill(x, arrays[donor], start, stop)
            return FillRecord(lab, f0, f1, "pattern", (donor,))
    return missing("; ".join(dict.fromkeys(reasons)) or "no method applies")


def fill_trial(
    trial: Trial,
    *,
    max_gap: int = 20,
    method: str = "auto",
    labels: Sequence[str] | None = None,
    warn: bool = True,
) -> tuple[Trial, list[FillRecord]]:
    """:func:`fill_markers` on a trial's markers; returns the new trial and the report
    (a :class:`~gaitangles.errors.FillWarning` per risky fill, naming the trial, unless
    ``warn`` is False)."""
    filled, report = fill_markers(
        trial.markers, rate=trial.rate, max_gap=max_gap, method=method, labels=labels,
        first_frame=trial.first_frame, warn=False,
    )
    if warn:
        where = trial.source or trial.name
        for rec in report:
            if rec.filled and rec.expected_mm > FILL_WARN_MM:
                warnings.warn(FillWarning(f"{where}: {_risk_message(rec, trial.rate)}"),
                              stacklevel=2)
    return trial.with_changes(markers=filled), report


def report_table(report: Sequence[FillRecord]) -> dict[str, list[object]]:
    """The fill report as columns (the ``--fill-report`` CSV)."""
    return {
        "marker": [r.marker for r in report],
        "first_frame": [r.first_frame for r in report],
        "last_frame": [r.last_frame for r in report],
        "frames": [r.n_frames for r in report],
        "method": [r.method for r in report],
        "donors": [" ".join(r.donors) for r in report],
        "reason": [r.reason for r in report],
        "expected_rms_mm": [round(r.expected_mm, 3) for r in report],  # NaN: not filled
    }
