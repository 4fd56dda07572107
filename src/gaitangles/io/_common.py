"""Helpers shared by the readers: labels, outputs, events, missing data."""

from __future__ import annotations

import functools
import math
import re
from collections import Counter
from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import NDArray

from ..trial import Event

#: Suffixes that mark a label as a model output when no POINT:ANGLES-like list says so.
_OUTPUT_PATTERNS: tuple[tuple[str, str], ...] = (
    (r"Angles?V?$", "angle"),
    (r"Force[s]?V?$", "force"),
    (r"Moment[s]?V?$", "moment"),
    (r"Power[s]?V?$", "power"),
)

UNIT_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "dm": 100.0, "in": 25.4, "inch": 25.4}


def split_prefix(labels: Sequence[str]) -> tuple[list[str], str | None]:
    """Strip a subject prefix (``Pat01:LKNE`` -> ``LKNE``).

    When several subjects are present the most common prefix is stripped and the labels
    of other subjects keep theirs, so nothing collides.
    """
    prefixes = Counter(lab.split(":", 1)[0] for lab in labels if ":" in lab)
    if not prefixes:
        return [lab.strip() for lab in labels], None
    main = prefixes.most_common(1)[0][0]
    out = []
    for lab in labels:
        lab = lab.strip()
        if lab.startswith(main + ":"):
            lab = lab[len(main) + 1 :]
        out.append(lab)
    return out, main


def split_subjects(
    labels: Sequence[str], subject: str | None = None, source: object = None
) -> tuple[list[str], str | None, tuple[str, ...]]:
    """Strip one subject's prefix (``Pat01:LKNE`` -> ``LKNE``); list every subject.

    Parameters
    ----------
    labels : sequence of str
        Point labels as stored.
    subject : str, optional
        The subject prefix to read; default: the first found in label order.
    source : object
        Named in the error message (the file).

    Returns
    -------
    labels : list of str
        ``subject``'s labels without its prefix; other subjects' labels keep theirs, so
        nothing collides.
    subject : str or None
        The prefix stripped (None when no label has one).
    subjects : tuple of str
        Every prefix found, the one stripped first, then in label order.

    Raises
    ------
    InvalidFileError
        ``subject`` is given but no label carries that prefix.
    """
    found: dict[str, None] = {}
    for lab in labels:
        if ":" in lab:
            found.setdefault(lab.split(":", 1)[0].strip(), None)
    order = list(found)
    if subject is not None and subject not in found:
        from ..errors import InvalidFileError

        have = ", ".join(order) if order else "none (the labels carry no prefix)"
        raise InvalidFileError(
            f"{source}: no subject prefix '{subject}' on the point labels; subjects: {have}"
        )
    if not order:
        return [lab.strip() for lab in labels], None, ()
    main = subject if subject is not None else order[0]
    head = main + ":"
    out = []
    for lab in labels:
        lab = lab.strip()
        if lab.startswith(head):
            lab = lab[len(head) :]
        out.append(lab)
    return out, main, (main, *(o for o in order if o != main))


def duplicates(labels: Iterable[str]) -> tuple[str, ...]:
    """Labels that occur more than once, in order of first occurrence."""
    counts = Counter(labels)
    return tuple(lab for lab, n in counts.items() if n > 1)


def guess_output_type(label: str) -> str | None:
    """Return the output kind suggested by a label's name, or None for a marker."""
    for pattern, kind in _OUTPUT_PATTERNS:
        if re.search(pattern, label):
            return kind
    return None


def zeros_to_nan(arr: NDArray[np.float64]) -> NDArray[np.float64]:
    """Samples stored as exactly 0, 0, 0 are gaps (Vicon, Motion Lab Systems)."""
    zero = np.all(arr == 0.0, axis=-1)
    if zero.any():
        arr = arr.copy()
        arr[zero] = np.nan
    return arr


@functools.lru_cache(maxsize=1024)
def normalise_event_label(label: str) -> str:
    """``foot strike`` / ``FOOT_STRIKE`` -> ``Foot Strike``; others kept as stored
    (a pure function of the label: converted once per process)."""
    key = re.sub(r"[\s_\-]+", " ", label.strip()).lower()
    if key in ("foot strike", "heel strike", "initial contact", "fs"):
        return "Foot Strike"
    if key in ("foot off", "toe off", "fo"):
        return "Foot Off"
    return label.strip()


def normalise_context(context: str) -> str:
    c = context.strip().lower()
    if c.startswith("l"):
        return "Left"
    if c.startswith("r"):
        return "Right"
    return context.strip() or "General"


def make_events(
    labels: Iterable[str], contexts: Iterable[str], times: Iterable[float], rate: float
) -> tuple[Event, ...]:
    """Build events from parallel lists; capture frame = round(time * rate) + 1."""
    out = []
    for lab, ctx, t in zip(labels, contexts, times, strict=False):
        t = float(t)
        if not math.isfinite(t):
            continue
        out.append(
            Event(
                label=normalise_event_label(lab),
                context=normalise_context(ctx),
                time=t,
                frame=int(round(t * rate)) + 1,
            )
        )
    return tuple(out)


#: Body segments whose length tells whether POINT:UNITS fits the data: (name, from, to).
_UNIT_SEGMENTS: tuple[tuple[str, str, str], ...] = (
    ("shank (LKNE-LANK)", "LKNE", "LANK"),
    ("shank (RKNE-RANK)", "RKNE", "RANK"),
    ("pelvis width (LASI-RASI)", "LASI", "RASI"),
    ("tibia (LFEO-LTIO, knee to ankle centre)", "LFEO", "LTIO"),
    ("tibia (RFEO-RTIO, knee to ankle centre)", "RFEO", "RTIO"),
)

#: Lengths (mm) a human shank or pelvis width can have, child to adult, with a wide
#: margin (166-525 mm on every file of ../shared/data): outside, the declared unit does
#: not fit the data (a factor 10 or 1000 off moves them out).
SEGMENT_RANGE_MM: tuple[float, float] = (80.0, 1500.0)


#: Frames the unit check measures at most (:func:`segment_length_problem`).
UNIT_CHECK_FRAMES = 4096

#: Valid lengths a segment needs in the unit check's sample; fewer: every frame is used.
UNIT_CHECK_MIN_VALID = 64


def segment_length_problem(
    markers: dict[str, NDArray[np.float64]], units: str,
    sample: int | None = UNIT_CHECK_FRAMES,
) -> str | None:
    """Why the marker unit looks wrong, or None.

    The median length over frames of each segment of :data:`_UNIT_SEGMENTS` present is
    taken (markers in mm, as the readers return them); when the median of those lengths is
    outside :data:`SEGMENT_RANGE_MM`, the declared ``POINT:UNITS`` does not fit the data.
    A trial longer than ``sample`` frames is measured on ``sample`` evenly spaced frames
    or a few fewer (:func:`_median_lengths`): a unit off by a factor 10 moves every
    length 10x, and the lengths of rigid segments barely change over a trial, so a few
    thousand frames decide what all of them decide (``tests/test_c3d_fast.py`` checks it
    on every real file and on mis-scaled synthetic trials).

    Parameters
    ----------
    markers : dict of str to ndarray, shape (n_frames, 3), mm
    units : str
        The unit the file declares (``POINT:UNITS``).
    sample : int or None
        At most this many frames measured (None: every frame).

    Returns
    -------
    str or None
        The segments measured and the unit that would make them plausible.
    """
    lengths = _median_lengths(markers, sample)
    if not lengths:
        return None
    ordered = sorted(lengths.values())
    typical = (ordered[(len(ordered) - 1) // 2] + ordered[len(ordered) // 2]) / 2
    lo, hi = SEGMENT_RANGE_MM
    if lo <= typical <= hi:
        return None
    declared = UNIT_TO_MM.get(units.lower(), 1.0)
    raw = typical / declared  # in the file's own numbers
    fits = [u for u, k in UNIT_TO_MM.items() if u != "inch" and lo <= raw * k <= hi]
    best = min(fits, key=lambda u: abs(np.log(raw * UNIT_TO_MM[u] / 400.0)), default=None)
    shown = ", ".join(f"{n} {_length_text(v)}" for n, v in lengths.items())
    fix = (f"the numbers fit '{best}': set POINT:UNITS to '{best}'" if best
           else "no length unit makes them plausible: check the file")
    return (f"POINT:UNITS '{units}' does not fit the markers: with it, {shown} (a human "
            f"segment is {lo:g}-{hi:g} mm); {fix}; angles that use distances (the "
            "progression axis, the Plug-in Gait model) would be wrong")


def _median_lengths(
    markers: dict[str, NDArray[np.float64]], sample: int | None = None
) -> dict[str, float]:
    """Median over frames of each :data:`_UNIT_SEGMENTS` length present (frames where it
    is missing or 0 left out): every segment in one sort (a reader calls this per file).

    With ``sample``, a trial of more frames is measured on every ``ceil(n / sample)``-th
    frame (``sample`` frames or a few fewer, evenly spaced from the first); when that
    leaves a present segment fewer than :data:`UNIT_CHECK_MIN_VALID` valid lengths (a
    marker missing in most frames) every frame is measured instead.
    """
    present = [(name, a, b) for name, a, b in _UNIT_SEGMENTS if a in markers and b in markers]
    if not present:
        return {}
    n = min(markers[m].shape[0] for _, a, b in present for m in (a, b))
    step = 1 if sample is None or n <= sample else -(-n // max(sample, 1))
    out = _segment_medians(markers, present, step)
    if step > 1 and (len(out) < len(present) or min(out.values(), key=lambda v: v[1])[1]
                     < UNIT_CHECK_MIN_VALID):
        out = _segment_medians(markers, present, 1)
    return {name: value for name, (value, _) in out.items()}


def _segment_medians(
    markers: dict[str, NDArray[np.float64]], present: list[tuple[str, str, str]], step: int
) -> dict[str, tuple[float, int]]:
    """(median, valid count) of each present segment's length over every ``step``-th
    frame; segments without a valid length left out."""
    first = markers[present[0][1]][::step]
    # each segment's vectors written straight into one buffer (no stacked copies: a
    # reader calls this per file, and numpy's per-call cost is most of it on a short trial)
    diff = np.empty((len(present), *first.shape))
    for row, (_, a, b) in enumerate(present):
        np.subtract(markers[a][::step], markers[b][::step], out=diff[row])
    d = np.sqrt(np.einsum("snk,snk->sn", diff, diff))
    ok = d > 0
    ok &= d < np.inf  # a valid length: neither NaN (a gap), 0, nor an overflow
    d[~ok] = np.inf  # the others sort last, then are not counted
    d.sort(axis=1)
    out: dict[str, tuple[float, int]] = {}
    for row, m in enumerate(ok.sum(axis=1).tolist()):
        if m:
            out[present[row][0]] = (float((d[row, (m - 1) // 2] + d[row, m // 2]) / 2), m)
    return out


def _length_text(mm: float) -> str:
    return f"{mm / 1000:.4g} m" if mm >= 1000 else f"{mm:.4g} mm"
