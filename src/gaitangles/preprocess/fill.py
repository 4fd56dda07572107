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
    validation on real trials gives, docs/validation-fill.md).

A gap longer than ``max_gap`` frames, or that no method can fill (no donors, too few
samples around it), stays missing and is reported with the reason.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Iterable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from ..errors import MissingMarkerError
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
]

METHODS = ("auto", "spline", "pattern", "rigid")

#: Gaps up to this long (seconds) are spline-filled by ``auto``.
AUTO_SPLINE_SECONDS = 0.1

#: Minimum velocity correlation of a pattern donor taken from outside the segment.
MIN_DONOR_CORRELATION = 0.8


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
    """

    marker: str
    first_frame: int
    last_frame: int
    method: str
    donors: tuple[str, ...] = ()
    reason: str = ""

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
            return f"filled {span}: {self.method}{via}"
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

    Searched in a window first (8 ``want`` frames each side), so that a long trial costs
    O(gap) per gap, then over the whole trial when the window holds too few.
    """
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
    # the frames valid for the target and every donor, in a window around the gap
    lo, hi = max(start - 8 * want, 0), min(stop + 8 * want, n)
    ok = np.zeros(n, dtype=bool)
    ok[lo:hi] = np.all(np.isfinite(x[lo:hi]), axis=1)
    for d in donors:
        ok[lo:hi] &= np.all(np.isfinite(markers[d][lo:hi]), axis=1)
    ref_i = start - 1 if start > 0 else stop
    span = np.arange(start, stop)
    idx = _context(ok, start, stop, want)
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


def fill_markers(
    markers: Mapping[str, NDArray[np.float64]],
    *,
    rate: float,
    max_gap: int = 20,
    method: str = "auto",
    labels: Sequence[str] | None = None,
    first_frame: int = 1,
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
            report.append(rec)
        out[lab] = new
    return out, report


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
            new[start:stop] = rigid_fill(arrays, lab, donors, start, stop)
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
) -> tuple[Trial, list[FillRecord]]:
    """:func:`fill_markers` on a trial's markers; returns the new trial and the report."""
    filled, report = fill_markers(
        trial.markers, rate=trial.rate, max_gap=max_gap, method=method, labels=labels,
        first_frame=trial.first_frame,
    )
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
    }
