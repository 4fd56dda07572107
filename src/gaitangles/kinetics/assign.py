"""Which foot stands on which force plate, and on which frames.

The rule, measured on the files of ``../shared/data`` (docs/kinetics.md):

* a **strike** on a plate is a run of frames with a vertical ground reaction above
  :data:`STRIKE_FORCE` (20 N);
* the strike goes to the foot whose ankle joint centre is over the plate (inside the
  corners, seen from above) at the strike's peak vertical force; it is **invalid** when
  neither or both ankles are over the plate then. (Nexus does not ask for the heel and
  toe markers to be over the plate: PiG_Motion-FlatFoot-Full's right heel hangs 47 mm
  off plate 1 at the strike and Nexus still uses the plate; the ankle centre decides);
* the foot's force from that plate is defined on the frames where its ankle joint centre
  is over the plate (the run of such frames holding the strike) and the frame's force is
  above the contact threshold (|F| > 5 N: Nexus's stored GRF has no frame below 5.14 N
  and leaves out every frame up to 4.63 N).

``--plates 1=L,2=R,3=-`` (:func:`parse_plates`) sets the foot of every strike on a plate
by hand (``-``: invalid); the windows are then found the same way.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from ..geometry import rows_finite
from .forceplate import PlateReaction

__all__ = [
    "ANKLE_HEIGHT",
    "FOOT_MARKERS",
    "FOOT_REACH",
    "Contact",
    "STRIKE_FORCE",
    "CONTACT_FORCE",
    "parse_plates",
    "assign_contacts",
    "inside_plate",
    "outside_distance",
    "runs",
]

#: Vertical force that makes a strike, N.
STRIKE_FORCE: float = 20.0
#: |force| of a frame below which Nexus leaves the frame out, N.
CONTACT_FORCE: float = 5.0
#: Height of the ankle centre above the plate's surface up to which the foot can be on
#: the plate, mm (Movement_trial's stair plates: Nexus starts the contact when the ankle
#: comes down to 293-295 mm above the plate and not at 303-307 mm).
ANKLE_HEIGHT: float = 300.0
#: The foot markers whose position over a plate says a foot stands on it (with the ankle
#: joint centre).
FOOT_MARKERS: tuple[str, ...] = ("HEE", "TOE", "ANK")
#: How far past its markers a foot reaches, mm: the toes beyond the TOE marker, the
#: foot's sides beyond the heel and ankle markers. A plate loaded while no foot marker is
#: over it is loaded by a foot whose nearest marker is within this of it (PiGKadMed_Motion2
#: plate 5: the left toe marker 24-31 mm off it; the nearest marker of a plate loaded by
#: no foot, gait-pig-nz plate 3, is 265 mm off).
FOOT_REACH: float = 60.0
#: A decision within this of its threshold (mm) is marginal and warned about.
MARGINAL: float = 15.0


@dataclasses.dataclass(frozen=True)
class Contact:
    """One strike on one plate and what was decided about it.

    Attributes
    ----------
    plate : int
        1-based plate number.
    side : str or None
        ``"L"``, ``"R"``, or None when invalid.
    first, last : int
        0-based frame indices of the strike (vertical force above :data:`STRIKE_FORCE`).
    window : tuple of int
        (first, last) 0-based frames where the foot's force from this plate is defined
        (empty when invalid).
    reason : str
        Why: ``"auto"``, ``"manual"``, or why it is invalid.
    shared : tuple
        ``(other side, first, last)``, 0-based frames, when the other foot takes some of
        the strike's frames (the frames only its ankle covers); else empty.
    marginal : tuple of (int, int, str)
        Where the decision is marginal: ``(first, last, cause)``, 0-based frames and what
        a few millimetres would change (:meth:`cautions` prints them).
    """

    plate: int
    side: str | None
    first: int
    last: int
    window: tuple[int, int] | tuple[()]
    reason: str
    shared: tuple[str, int, int] | tuple[()] = ()
    marginal: tuple[tuple[int, int, str], ...] = ()

    def cautions(self, first_frame: int = 1) -> list[str]:
        """The marginal decisions, capture frame numbers:
        ``plate 2 frames 282-316: ... (the decision is marginal)``."""
        return [f"plate {self.plate} frames {a + first_frame}-{b + first_frame}: {why}"
                for a, b, why in self.marginal]

    def describe(self, first_frame: int = 1) -> str:
        """One line, capture frame numbers: ``plate 2 frames 94-162: L (auto)``, or
        ``... L (auto; R on frames 352-354 of it)``."""
        who = self.side if self.side else "invalid"
        why = self.reason
        if self.shared:
            other, a, b = self.shared
            why += f"; {other} on frames {a + first_frame}-{b + first_frame} of it"
        return (f"plate {self.plate} frames {self.first + first_frame}-"
                f"{self.last + first_frame}: {who} ({why})")


def runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(first, last) index of each run of True values."""
    m = np.asarray(mask, dtype=np.int8)
    d = np.diff(np.concatenate([[0], m, [0]]))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def inside_plate(points: NDArray[np.float64], corners: NDArray[np.float64],
                 margin: float = 0.0) -> NDArray[np.bool_]:
    """Whether points are over the plate, seen from above (lab x-y), shape (n,).

    The plate's corners are taken as a convex quadrilateral; ``margin`` (mm) grows it.
    NaN points are outside.
    """
    p = np.asarray(points, dtype=np.float64)[:, :2]
    c = np.asarray(corners, dtype=np.float64)[:, :2]
    centre = c.mean(axis=0)
    ok = np.ones(p.shape[0], dtype=bool)
    for k in range(4):
        a, b = c[k], c[(k + 1) % 4]
        edge = b - a
        normal = np.array([edge[1], -edge[0]])
        normal /= np.linalg.norm(normal)
        if (centre - a) @ normal > 0:
            normal = -normal  # outward
        d = p - a
        with np.errstate(invalid="ignore"):
            # the matrix-vector product in blocks of rows: the same figures, without
            # BLAS's per-call cost over 10^5 rows
            for i in range(0, d.shape[0], 4096):
                ok[i : i + 4096] &= d[i : i + 4096] @ normal <= margin
    ok &= rows_finite(p)
    return ok


def outside_distance(points: NDArray[np.float64],
                     corners: NDArray[np.float64]) -> NDArray[np.float64]:
    """How far points lie past the plate's edge, seen from above (lab x-y), mm, shape
    (n,): the largest signed distance to the four edge lines, outward positive (a point
    inside is negative: minus its distance to the nearest edge). NaN points give NaN."""
    p = np.asarray(points, dtype=np.float64)[:, :2]
    c = np.asarray(corners, dtype=np.float64)[:, :2]
    centre = c.mean(axis=0)
    out = np.full(p.shape[0], -np.inf)
    for k in range(4):
        a, b = c[k], c[(k + 1) % 4]
        edge = b - a
        normal = np.array([edge[1], -edge[0]]) / np.linalg.norm(edge)
        if (centre - a) @ normal > 0:
            normal = -normal  # outward
        out = np.maximum(out, (p - a) @ normal)
    out[~rows_finite(p)] = np.nan
    return out


def parse_plates(spec: str) -> dict[int, str | None]:
    """``"1=L,2=R,3=-"`` -> ``{1: "L", 2: "R", 3: None}``.

    Raises
    ------
    ValueError
        A malformed item (names the item and the expected form).
    """
    out: dict[int, str | None] = {}
    if not spec.strip(" ,"):
        raise ValueError(
            f"plate assignment {spec!r} is empty: name plates as PLATE=L, PLATE=R or PLATE=- "
            "(e.g. 1=L,2=R,3=-), or leave the assignment automatic"
        )
    for item in (s.strip() for s in spec.split(",")):
        if not item:
            continue
        num, sep, who = item.partition("=")
        who = who.strip().upper()
        if not sep or not num.strip().isdigit() or who not in ("L", "R", "-"):
            raise ValueError(
                f"plate assignment {item!r}: expected PLATE=L, PLATE=R or PLATE=- "
                "(e.g. 1=L,2=R,3=-)"
            )
        if int(num) in out:
            raise ValueError(
                f"plate assignment {spec!r}: plate {int(num)} is given twice; give each "
                "plate once (e.g. 1=L,2=R,3=-)"
            )
        out[int(num)] = None if who == "-" else who
    return out


#: How far past the box of a plate's corners (lab x-y, mm) :func:`_near_box` looks: a
#: point this far out is outside the (near-rectangular) plate by far more than any
#: rounding of :func:`inside_plate`'s test.
_BOX_MARGIN: float = 10.0


def _near_box(points: NDArray[np.float64], corners: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Points within :data:`_BOX_MARGIN` of the box of the plate's corners, seen from
    above (NaN points are not): a superset of the points over the plate, found with four
    comparisons a point."""
    c = np.asarray(corners, dtype=np.float64)[:, :2]
    lo, hi = c.min(axis=0) - _BOX_MARGIN, c.max(axis=0) + _BOX_MARGIN
    x, y = points[:, 0], points[:, 1]
    with np.errstate(invalid="ignore"):
        return np.asarray((x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1]))


def _over(ajc: NDArray[np.float64], corners: NDArray[np.float64]) -> NDArray[np.bool_]:
    """The ankle centre over the plate, seen from above, and less than
    :data:`ANKLE_HEIGHT` above its surface.

    :func:`inside_plate` is asked about the frames near the plate's box only
    (:func:`_near_box`; its figures are those of the whole trial, frame for frame)."""
    p = np.asarray(ajc, dtype=np.float64)
    surface = float(np.mean(np.asarray(corners)[:, 2]))
    with np.errstate(invalid="ignore"):
        low = (p[:, 2] - surface) < ANKLE_HEIGHT
    near = np.flatnonzero(_near_box(p, corners) & low)
    out = np.zeros(p.shape[0], dtype=bool)
    out[near] = inside_plate(p[near], corners)
    return out


def _runs_touching(mask: NDArray[np.bool_], first: int, last: int,
                   spans: tuple[NDArray[np.int64], NDArray[np.int64]] | None = None,
                   ) -> NDArray[np.bool_]:
    """The runs of ``mask`` that overlap frames ``first..last`` (``spans``: the runs'
    starts and ends, when already known)."""
    if spans is None:
        rr = runs(mask)
        starts = np.array([a for a, _ in rr], dtype=np.int64)
        ends = np.array([b for _, b in rr], dtype=np.int64)
    else:
        starts, ends = spans
    out = np.zeros(mask.shape[0], dtype=bool)
    lo = int(np.searchsorted(ends, first))  # first run ending at or after ``first``
    for k in range(lo, starts.size):
        if starts[k] > last:
            break
        out[starts[k] : ends[k] + 1] = True
    return out


def _spans(mask: NDArray[np.bool_]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    m = np.asarray(mask, dtype=np.int8)
    d = np.diff(np.concatenate([[0], m, [0]]))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1


#: The distance of a foot marker too high above the plate (:func:`_nearest_foot`).
_FAR: float = float(np.finfo(np.float64).max)


def _nearest_foot(markers: Mapping[str, NDArray[np.float64]],
                  ajc: Mapping[str, NDArray[np.float64]], corners: NDArray[np.float64],
                  frames: NDArray[np.int64]) -> tuple[NDArray[np.float64], NDArray[np.str_],
                                                      NDArray[np.str_]]:
    """On the given frames (0-based indices): the smallest distance past the plate's edge
    of any foot marker (:data:`FOOT_MARKERS` and the ankle joint centre) less than
    :data:`ANKLE_HEIGHT` above the plate (negative: inside), which marker, which side."""
    surface = float(np.mean(np.asarray(corners)[:, 2]))
    best = np.full(frames.size, np.inf)
    which = np.full(frames.size, -1, dtype=np.int64)
    labels: list[str] = []
    for s in ("L", "R"):
        points = [(s + m, markers.get(s + m)) for m in FOOT_MARKERS]
        points.append((s + "AJC", ajc.get(s)))
        for label, p in points:
            if p is None:
                continue
            q = np.asarray(p, dtype=np.float64)[frames]
            d = outside_distance(q, corners)
            # a marker without a position is infinitely far, one too high the largest
            # float (a missing one is not too high: it is nowhere)
            d[np.isnan(d)] = np.inf
            with np.errstate(invalid="ignore"):
                d[q[:, 2] - surface >= ANKLE_HEIGHT] = _FAR
            closer = d < best
            best[closer] = d[closer]
            which[closer] = len(labels)
            labels.append(label)
    names = np.array([*labels, ""], dtype="<U8")[which]  # -1: the last, no marker
    return best, names, np.array([n[:1] for n in [*labels, ""]], dtype="<U1")[which]


def _foot_nowhere(markers: Mapping[str, NDArray[np.float64]],
                  ajc: Mapping[str, NDArray[np.float64]],
                  frames: NDArray[np.int64]) -> NDArray[np.bool_]:
    """On the given frames (0-based indices): whether a foot is nowhere, none of its
    :data:`FOOT_MARKERS` nor its ankle joint centre having a position (it may stand on
    any plate)."""
    nowhere = np.zeros(frames.size, dtype=bool)
    for s in ("L", "R"):
        seen = np.zeros(frames.size, dtype=bool)
        for p in [markers.get(s + m) for m in FOOT_MARKERS] + [ajc.get(s)]:
            if p is not None:
                seen |= rows_finite(np.asarray(p, dtype=np.float64)[frames])
        nowhere |= ~seen
    return nowhere


def _partial_feet(
    reactions: Sequence[PlateReaction],
    markers: Mapping[str, NDArray[np.float64]],
    ajc: Mapping[str, NDArray[np.float64]],
) -> tuple[dict[tuple[int, int], str], list[tuple[str, int, int, int, str]],
           dict[tuple[int, int], list[tuple[int, int, str]]]]:
    """Strikes loaded while no foot stands on the plate: a foot partly on it.

    A frame of a strike (vertical force above :data:`STRIKE_FORCE`) on which no foot
    marker (heel, toe, ankle, ankle centre; less than :data:`ANKLE_HEIGHT` above it) is
    over the plate is loaded by a foot that stands beside it: the strike is invalid (Nexus
    rejects PiGKadMed_Motion2's plate 5; on every other strike of ../shared/data a foot
    marker is over the plate on every loaded frame). The foot whose marker is nearest, when
    within :data:`FOOT_REACH`, stands on another plate at the same time: that contact holds
    only part of its load (Nexus rejects plate 4 there too).

    Returns
    -------
    rejected : dict ``{(plate, first): reason}``
    spill : list of ``(side, plate, first, last, marker)``
        A foot loading ``plate`` from beside it on frames ``first..last`` (0-based).
    marginal : dict ``{(plate, first): [(first, last, cause)]}``
    """
    rejected: dict[tuple[int, int], str] = {}
    spill: list[tuple[str, int, int, int, str]] = []
    marginal: dict[tuple[int, int], list[tuple[int, int, str]]] = {}
    for r in reactions:
        vertical = np.nan_to_num(r.force[:, 2])
        strikes = runs(vertical > STRIKE_FORCE)
        if not strikes:
            continue
        # element-wise over frames: every strike's frames at once per plate, then each
        # strike's piece (the same values as per strike; one call per strike cost 2.7 ms
        # each)
        spans = np.array(strikes, dtype=np.int64)
        sizes = spans[:, 1] + 1 - spans[:, 0]
        ends = np.cumsum(sizes)
        frames = np.arange(int(ends[-1])) + np.repeat(spans[:, 0] - (ends - sizes), sizes)
        best_all, name_all, side_all = _nearest_foot(markers, ajc, r.plate.corners, frames)
        nowhere_all = _foot_nowhere(markers, ajc, frames)
        for (first, _), stop, size in zip(strikes, ends.tolist(), sizes.tolist(),
                                          strict=True):
            cut = slice(stop - size, stop)
            best, name, side = best_all[cut], name_all[cut], side_all[cut]
            # a frame where a foot is nowhere may be that foot's: not "no foot over it"
            off = np.flatnonzero((best > 0) & ~nowhere_all[cut])
            key = (r.plate.number, first)
            if off.size:
                k = off[int(np.argmax(best[off]))]
                a, b = first + int(off[0]), first + int(off[-1])
                far = float(best[k])
                foot = f"{name[k][1:]} of the {'left' if side[k] == 'L' else 'right'} foot"
                if not np.isfinite(far):
                    where = "none"
                elif far >= _FAR:  # every marker of both feet too high above the plate
                    where = f"none: every foot marker more than {ANKLE_HEIGHT:.0f} mm above it"
                else:
                    where = f"{foot}, {far:.0f} mm off it"
                rejected[key] = (f"loaded ({float(vertical[first + off].max()):.0f} N) on "
                                 f"{off.size} frame(s) with no foot marker over it: a foot "
                                 f"partly on the plate (nearest marker {where})")
                if first == 0 and first + size == vertical.size:
                    # loaded on every frame, nobody on it: an offset never removed
                    rejected[key] += (
                        "; it is loaded on every frame of the trial: an offset never "
                        "removed? (check ANALOG:OFFSET and FORCE_PLATFORM:ZERO)")
                near = best[off] <= FOOT_REACH
                if near.any():
                    j = off[near]
                    culprit = side[j[int(np.argmax(best[j]))]]
                    spill.append((str(culprit), r.plate.number, first + int(j[0]),
                                  first + int(j[-1]), str(name[j[0]])))
                if far <= MARGINAL:
                    marginal.setdefault(key, []).append((a, b, (
                        f"rejected because the nearest foot marker ({name[k]}) is {far:.0f} "
                        f"mm off the plate; {MARGINAL:.0f} mm less and it would be kept "
                        "(the decision is marginal)")))
            else:
                known = np.where(nowhere_all[cut], -np.inf, best)  # frames a foot is nowhere
                worst = int(np.argmax(known))
                if known[worst] > -MARGINAL:
                    edge = np.flatnonzero(known > -MARGINAL)
                    marginal.setdefault(key, []).append((
                        first + int(edge[0]), first + int(edge[-1]),
                        f"the load is held by a foot whose nearest marker ({name[worst]}) is "
                        f"only {-float(best[worst]):.0f} mm inside the plate's edge; "
                        f"{MARGINAL:.0f} mm further out and the plate would be rejected (a "
                        "foot partly on it; the decision is marginal)"))
    return rejected, spill, marginal


def assign_contacts(
    reactions: Sequence[PlateReaction],
    markers: Mapping[str, NDArray[np.float64]],
    ajc: Mapping[str, NDArray[np.float64]],
    manual: Mapping[int, str | None] | None = None,
    stand_in: Mapping[str, NDArray[np.float64]] | None = None,
) -> tuple[list[Contact], dict[str, list[tuple[PlateReaction, NDArray[np.bool_]]]]]:
    """Assign every strike on every plate to a foot (or reject it).

    Parameters
    ----------
    reactions : sequence of PlateReaction
    markers : mapping of str to ndarray, shape (n, 3)
        The trial's markers (the decision uses the ankle centres only).
    ajc : mapping ``{"L": (n, 3), "R": (n, 3)}``
        Ankle joint centres, mm.
    manual : mapping of int to "L" / "R" / None, optional
        Plate number -> foot, from ``--plates``; plates not named are assigned
        automatically.
    stand_in : mapping ``{"L": (n, 3), "R": (n, 3)}``, optional
        Where a foot's ankle centre is unknown (NaN, or the side absent from ``ajc``:
        its bones missing), a point that stands for it in the decision only (its ankle,
        heel or toe marker), never in the frames of a window. A strike whose peak finds a foot with
        neither is invalid: the foot over the plate then may be in swing above another
        foot's load (the other foot's position unknown), and which foot loads the plate
        cannot be told.

    Returns
    -------
    contacts : list of Contact
    per_side : dict ``{"L": [(reaction, frames mask)], "R": [...]}``
        The plates each foot stands on and the frames where each counts: one entry per
        plate and foot (the union of the foot's contacts on that plate), in the order the
        plates are first given to the foot.
    """
    manual = dict(manual or {})
    partial, spill, marginal = _partial_feet(reactions, markers, ajc)
    contacts: list[Contact] = []
    per_side: dict[str, list[tuple[PlateReaction, NDArray[np.bool_]]]] = {"L": [], "R": []}
    n_all = reactions[0].force.shape[0] if reactions else 0
    # the frames where each foot's ankle centre is unknown, and where its stand-in is too
    unknown: dict[str, NDArray[np.bool_]] = {
        s: np.asarray(~rows_finite(np.asarray(ajc[s], dtype=np.float64)) if s in ajc
                      else np.ones(n_all, dtype=bool), dtype=bool) for s in ("L", "R")}
    stand = {s: np.asarray(stand_in[s], dtype=np.float64) for s in ("L", "R")
             if stand_in is not None and s in stand_in and unknown[s].any()}
    blind: dict[str, NDArray[np.bool_]] = {
        s: (unknown[s] & ~rows_finite(stand[s])) if s in stand else unknown[s]
        for s in ("L", "R")}
    for r in reactions:
        n = r.force.shape[0]
        vertical = np.nan_to_num(r.force[:, 2])
        strike = vertical > STRIKE_FORCE
        over = {s: _over(ajc[s], r.plate.corners) for s in ("L", "R") if s in ajc}
        # a foot whose ankle centre is unknown, over the plate by its stand-in
        maybe = {s: _over(stand[s], r.plate.corners) & unknown[s] for s in stand}
        # |force| above the contact threshold, on the frames where it is asked about (an
        # ankle over the plate, or a strike): every use is under one of them
        need = strike.copy()
        for m in over.values():
            need |= m
        need_idx = np.flatnonzero(need)
        loaded = np.zeros(n, dtype=bool)
        loaded[need_idx] = np.linalg.norm(np.nan_to_num(r.force[need_idx]),
                                          axis=1) > CONTACT_FORCE
        spans = {s: _spans(m) for s, m in over.items()}
        only = {s: over[s] & ~over["R" if s == "L" else "L"] for s in over
                if ("R" if s == "L" else "L") in over}
        for s in over:  # not where the other foot may be over the plate too
            o = "R" if s == "L" else "L"
            if unknown[o].any():
                mine = only.get(s, over[s]) & ~blind[o]
                only[s] = mine & ~maybe[o] if o in maybe else mine
        only_spans = {s: _spans(m) for s, m in only.items()}
        # one frames mask per foot on this plate, the union of its contacts' frames (each
        # contact's work is confined to the frames it spans, not the whole trial)
        masks: dict[str, NDArray[np.bool_]] = {}

        def mask_of(foot: str, r: PlateReaction = r, n: int = n,
                    masks: dict[str, NDArray[np.bool_]] = masks) -> NDArray[np.bool_]:
            if foot not in masks:
                masks[foot] = np.zeros(n, dtype=bool)
                per_side[foot].append((r, masks[foot]))
            return masks[foot]

        for first, last in runs(strike):
            peak = first + int(np.argmax(vertical[first : last + 1]))
            blind_now = [s for s in ("L", "R") if blind[s][peak]]
            seen_now = [s for s in ("L", "R") if (s in over and over[s][peak])
                        or (s in maybe and maybe[s][peak])]
            counts = {s: int(np.count_nonzero(m[first : last + 1])) for s, m in over.items()}
            side: str | None
            if r.plate.number in manual:
                side = manual[r.plate.number]
                reason = "manual" if side else "set invalid by hand"
            elif blind_now and (len(blind_now) == 2 or seen_now):
                # a foot nowhere while the other is over the plate (or nowhere too): the
                # load may be either's
                legs = ["left" if s == "L" else "right" for s in blind_now]
                who, its = ((f"the {legs[0]} foot's position is", "its") if len(legs) == 1
                            else ("both feet's positions are", "their"))
                side, reason = None, (
                    f"{who} unknown at the strike's peak ({its} bones and ANK, HEE and TOE "
                    "markers missing there): which foot loads the plate cannot be told; "
                    "give the plate's foot by hand")
            elif (r.plate.number, first) in partial:
                side, reason = None, partial[(r.plate.number, first)]
            else:
                for s, m in maybe.items():
                    counts[s] = counts.get(s, 0) + int(np.count_nonzero(m[first : last + 1]))
                if len(seen_now) == 1:
                    side, reason = seen_now[0], "auto"
                elif blind_now:  # the other foot known and off the plate: the load is this one's
                    side, reason = blind_now[0], "auto"
                elif any(counts.values()):
                    side, reason = max(counts, key=lambda k: counts[k]), "auto"
                else:
                    side, reason = None, "no foot over the plate"
                cross = [x for x in spill if x[0] == side and x[1] != r.plate.number
                         and x[2] <= last and x[3] >= first]
                if side is not None and cross:
                    foot, other_plate, a, b, marker = cross[0]
                    leg = "left" if foot == "L" else "right"
                    side, reason = None, (
                        f"the {leg} foot also loads plate {other_plate} (its {marker[1:]} "
                        f"beside it) on {b + 1 - a} frame(s) of this contact: a cross-plate "
                        "strike, this plate holds only part of the foot's load")
            window: tuple[int, int] | tuple[()] = ()
            shared: tuple[str, int, int] | tuple[()] = ()
            if side is not None:
                own = over.get(side)
                if r.plate.number in manual and (own is None
                                                 or not own[first : last + 1].any()):
                    lo, piece = first, np.ones(last + 1 - first, dtype=bool)  # the strike
                elif own is None:  # given by its stand-in: a leg without bones, no window
                    lo, piece = first, np.zeros(0, dtype=bool)
                else:
                    lo, piece = _runs_touching_span(own, first, last, spans[side])
                loaded_piece = piece & loaded[lo : lo + piece.size]
                mask_of(side)[lo : lo + piece.size] |= loaded_piece
                if loaded_piece.any():
                    idx = np.flatnonzero(piece)
                    window = (lo + int(idx[0]), lo + int(idx[-1]))
                other = "R" if side == "L" else "L"
                if r.plate.number not in manual and other in over and other in only:
                    # the other foot takes the strike's frames where only its ankle is over
                    lo2, extra = _runs_touching_span(only[other], first, last,
                                                     only_spans[other])
                    a, b = max(lo2, max(first - 1, 0)), min(lo2 + extra.size, last + 2)
                    extra = extra[a - lo2 : max(b - lo2, 0)] & loaded[a:b]
                    if own is not None:
                        extra &= ~own[a:b]
                    if extra.any():
                        mask_of(other)[a:b] |= extra
                        idx = np.flatnonzero(extra)
                        shared = (other, a + int(idx[0]), a + int(idx[-1]))
            contacts.append(Contact(r.plate.number, side, first, last, window, reason, shared,
                                    tuple(marginal.get((r.plate.number, first), ()))))
    return contacts, per_side


def _runs_touching_span(mask: NDArray[np.bool_], first: int, last: int,
                        spans: tuple[NDArray[np.int64], NDArray[np.int64]],
                        ) -> tuple[int, NDArray[np.bool_]]:
    """:func:`_runs_touching` as ``(lo, piece)``: the runs' mask is ``piece`` on frames
    ``lo .. lo + len(piece) - 1`` and False elsewhere (``piece`` empty when no run of
    ``mask`` overlaps ``first..last``)."""
    starts, ends = spans
    k0 = int(np.searchsorted(ends, first))  # first run ending at or after ``first``
    k1 = int(np.searchsorted(starts, last, side="right"))  # runs starting after ``last``
    if k1 <= k0:
        return first, np.zeros(0, dtype=bool)
    lo, hi = int(starts[k0]), int(ends[k1 - 1]) + 1
    return lo, mask[lo:hi].copy()


def _span(mask: NDArray[np.bool_]) -> str:
    idx = np.flatnonzero(mask)
    return f"{idx[0]}-{idx[-1]}" if idx.size else "-"
