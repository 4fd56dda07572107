"""The per-event steps of cycles and gait parameters are O(n log n) and give what the old
O(n^2) rules gave (issue 15 item 5).

Each old rule is kept here in its plain form (one scan of every event per stride, the full
``(n, n)`` heading matrix): the oracle. The new code is compared with it on the events
Vicon stored in the real files of ../shared/data and on random synthetic event sequences
(overlapping sides, missing events, unsorted input, duplicates, odd contexts and labels,
strides given in any order and of any sign), for exact equality: the same problems with
the same words in the same order, the same cycles, the same heading changes to the bit.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable, Sequence

import numpy as np
import pytest
from conftest import shared_file

from gaitangles.cycles import Cycle, gait_cycles, split_cycles
from gaitangles.errors import GaitParameterWarning
from gaitangles.events import (
    CYCLE_RATIO_RANGE,
    CYCLE_SECONDS_RANGE,
    EVENT_LABELS,
    foot_events,
    match_events,
    stride_problems,
    trial_events,
)
from gaitangles.gait_params import GaitCycle, complete_cycles, heading_changes
from gaitangles.io import read_trial
from gaitangles.trial import Event

_SIDE_WORD = {"L": "left", "R": "right"}

# --------------------------------------------------------------------------------------
# The old rules, as they were written before issue 15 item 5 (the oracles)
# --------------------------------------------------------------------------------------


def old_stride_problems(strides: Sequence[tuple[str, float, float]],
                        events: Iterable[Event]) -> dict[int, str]:
    evs = foot_events(events)
    first = {s: min((e.time for e in evs if e.side == s), default=np.inf) for s in "LR"}
    problems: dict[int, str] = {}
    for k, (side, start, end) in enumerate(strides):
        other = "R" if side == "L" else "L"
        inside = [e for e in evs if start < e.time < end]
        own_fo = sum(1 for e in inside if e.side == side and e.label == EVENT_LABELS[1])
        opp_fs = sum(1 for e in inside if e.side == other and e.label == EVENT_LABELS[0])
        opp_fo = sum(1 for e in inside if e.side == other and e.label == EVENT_LABELS[1])
        sw, ow = _SIDE_WORD[side], _SIDE_WORD[other]
        counts = f"{own_fo} {sw} foot offs, {opp_fs} {ow} foot strikes inside"
        if not np.isfinite(first[other]):
            opp_fs = opp_fo = 1
            counts = f"{own_fo} {sw} foot offs inside"
        if own_fo >= 2 or opp_fs >= 2:
            problems[k] = (f"it spans more than one stride ({counts}; a {sw} foot strike "
                           "missed?)")
        elif own_fo == 0:
            problems[k] = f"no {sw} foot off inside it"
        elif opp_fs == 0:
            problems[k] = f"no {ow} foot strike inside it"
        elif opp_fo >= 2:
            problems[k] = f"{opp_fo} {ow} foot offs inside it"
        elif opp_fo == 0 and first[other] < start:
            problems[k] = f"no {ow} foot off inside it"
    ok = [end - start for k, (_, start, end) in enumerate(strides) if k not in problems]
    median = float(np.median(ok)) if ok else float("nan")
    lo_s, hi_s = CYCLE_SECONDS_RANGE
    lo_r, hi_r = CYCLE_RATIO_RANGE
    for k, (_, start, end) in enumerate(strides):
        d = end - start
        if k in problems:
            continue
        if not lo_s <= d <= hi_s:
            problems[k] = f"it lasts {d:.2f} s, outside {lo_s:g}-{hi_s:g} s"
        elif not lo_r * median <= d <= hi_r * median:
            problems[k] = (f"it lasts {d:.2f} s, {d / median:.2f} times the median cycle "
                           f"({median:.2f} s; allowed {lo_r:g}-{hi_r:g})")
    return problems


def old_split_cycles(events: Iterable[Event]) -> tuple[Cycle, ...]:
    evs = foot_events(events)
    out: list[Cycle] = []
    for s in ("L", "R"):
        strikes = [e for e in evs if e.side == s and e.label == EVENT_LABELS[0]]
        offs = np.array([e.time for e in evs if e.side == s and e.label == EVENT_LABELS[1]])
        k = 0
        for a, b in zip(strikes[:-1], strikes[1:], strict=False):
            if not b.time > a.time:
                continue
            inside = offs[(offs > a.time) & (offs < b.time)]
            k += 1
            out.append(Cycle(side=s, index=k, start=a.time, end=b.time,
                             start_frame=a.frame, end_frame=b.frame,
                             foot_off=float(inside[0]) if inside.size else float("nan")))
    return tuple(out)


def old_complete_cycles(events: Iterable[Event], side: str) -> tuple[GaitCycle, ...]:
    """The old loop (its out-of-order warning is left out: the new one is compared with
    warnings recorded)."""
    evs = foot_events(events)
    other = "R" if side == "L" else "L"
    pairs = []
    for s in "LR":
        st = [e.time for e in evs if e.side == s and e.label == EVENT_LABELS[0]]
        pairs += [(s, a, b) for a, b in zip(st[:-1], st[1:], strict=False) if b > a]
    implausible = {(pairs[k][0], pairs[k][1]) for k in old_stride_problems(pairs, evs)}

    def of(s: str, label: str) -> list[Event]:
        return [e for e in evs if e.side == s and e.label == label]

    def first(items: list[Event], a: Event, b: Event) -> Event | None:
        return next((e for e in items if a.time < e.time < b.time), None)

    strikes, offs = of(side, EVENT_LABELS[0]), of(side, EVENT_LABELS[1])
    o_strikes, o_offs = of(other, EVENT_LABELS[0]), of(other, EVENT_LABELS[1])
    out: list[GaitCycle] = []
    k = 0
    for a, b in zip(strikes[:-1], strikes[1:], strict=False):
        if not b.time > a.time:
            continue
        k += 1
        ofo, ofs, fo = first(o_offs, a, b), first(o_strikes, a, b), first(offs, a, b)
        if ofo is None or ofs is None or fo is None or (side, a.time) in implausible:
            continue
        if not ofo.time < ofs.time < fo.time:
            continue
        out.append(GaitCycle(side, k, a, b, ofo, ofs, fo))
    return tuple(out)


def old_heading_changes(headings: dict[tuple[str, int], float]) -> dict:
    keys = list(headings)
    h = np.array([headings[k] for k in keys], dtype=np.float64)
    out: dict = {}
    if h.size < 2:
        return out
    diff = np.abs((h[:, None] - h[None, :] + 180.0) % 360.0 - 180.0)
    for i, k in enumerate(keys):
        j = int(np.argmax(diff[i]))
        out[k] = (float(diff[i, j]), f"{'Left' if keys[j][0] == 'L' else 'Right'} cycle "
                  f"{keys[j][1]}")
    return out


def old_match_events(reference: Sequence[Event], detected: Sequence[Event], *,
                     max_frames: int) -> dict:
    out = {}
    for s in "LR":
        for lab in EVENT_LABELS:
            ref = np.array([e.frame for e in reference if e.side == s and e.label == lab])
            det = np.array([e.frame for e in detected if e.side == s and e.label == lab])
            if ref.size == 0 or det.size == 0:
                out[(s, lab)] = np.zeros(0, dtype=np.int64)
                continue
            d = det[None, :] - ref[:, None]
            nearest = d[np.arange(ref.size), np.argmin(np.abs(d), axis=1)]
            out[(s, lab)] = nearest[np.abs(nearest) <= max_frames].astype(np.int64)
    return out


# --------------------------------------------------------------------------------------
# Inputs
# --------------------------------------------------------------------------------------

#: Every file of ../shared/data whose EVENT group holds foot events.
REAL = (
    "BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d", "BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d",
    "BTKData/PiG/PiG_Motion-FlatFoot-One.c3d", "BTKData/PiG/PiG_Motion3_FF.c3d",
    "BTKData/PiG/PiG_Motion3_FF_N18.c3d", "BTKData/PiG/PiG_Motion3_noFF.c3d",
    "BTKData/others/FunctionalWalk.c3d", "biomechZoo/HC002D/Straight/HC002D06.c3d",
    "biomechZoo/HC002D/Turn/HC002D25.c3d", "biomechZoo/HC030A/Straight/HC030A05.c3d",
    "biomechZoo/HC030A/Turn/HC030A22.c3d",
    "biomechZoo/HC039A/Straight/HC039A17.c3d", "biomechZoo/HC039A/Turn/HC039A31.c3d",
    "biomechZoo/HC040A/Straight/HC040A14.c3d", "c3d.org/sample03/gait-pig-nz.c3d",
    "c3d.org/sample03/gait-pig.c3d", "c3d.org/sample09/PlugInC3D.c3d",
    "c3d.org/sample23/Vicon_analysis.c3d", "gaitalytics/test_small.c3d",
    "openma-data/plugingait/PiGKadMed_Motion2.c3d",
    "openma-data/plugingait/PiG_Motion4_noFF_noHO.c3d",
)


def random_events(rng: np.random.Generator, n: int) -> list[Event]:
    """Gait-like events of both sides with defects: jittered, some dropped (missing),
    some repeated (exact duplicates and same-time twins), extra random ones (overlapping),
    odd contexts and labels, shuffled (unsorted)."""
    rate = 100.0
    # mostly a plausible cycle time, sometimes one outside CYCLE_SECONDS_RANGE
    cycle = float(rng.choice([rng.uniform(0.8, 1.3), rng.uniform(0.2, 0.45),
                              rng.uniform(2.6, 3.6)], p=[0.8, 0.1, 0.1]))
    phase = {("L", "Foot Strike"): 0.0, ("R", "Foot Off"): 0.1, ("R", "Foot Strike"): 0.5,
             ("L", "Foot Off"): 0.6}
    evs: list[Event] = []
    for c in range(n):
        for (s, lab), ph in phase.items():
            if rng.random() < 0.1:  # missing
                continue
            t = (c + ph) * cycle + rng.normal(0.0, 0.05 * cycle)
            if rng.random() < 0.05:  # a grossly wrong time: overlapping another stride
                t += rng.uniform(-2.0, 2.0) * cycle
            t = round(t * rate) / rate if rng.random() < 0.7 else t
            ctx = {"L": ("Left", "left", "L"), "R": ("Right", "RIGHT", "r")}[s]
            e = Event(lab, str(rng.choice(ctx)), float(t), int(round(t * rate)) + 1)
            evs.append(e)
            if rng.random() < 0.05:
                evs.append(e)  # exact duplicate
            if rng.random() < 0.03:
                evs.append(Event(lab, "Left" if s == "R" else "Right", e.time, e.frame))
    for _ in range(int(rng.integers(0, 4))):
        evs.append(Event("Event", "General", float(rng.uniform(0, n * cycle)), 1))
    if rng.random() < 0.1:  # one side not labelled at all
        drop = str(rng.choice(["L", "R"]))
        evs = [e for e in evs if e.side != drop]
    order = rng.permutation(len(evs))
    return [evs[i] for i in order]


def strides_of(evs: Sequence[Event], rng: np.random.Generator) -> list[tuple[str, float,
                                                                             float]]:
    """The split cycles of the events, plus random strides (reversed, empty, long)."""
    out = [(c.side, c.start, c.end) for c in old_split_cycles(evs)]
    times = [e.time for e in evs] or [0.0]
    for _ in range(int(rng.integers(0, 6))):
        a, b = rng.choice(times, 2)
        out.append((str(rng.choice(["L", "R"])), float(a), float(b)))
    order = rng.permutation(len(out))
    return [out[i] for i in order]


# --------------------------------------------------------------------------------------
# Tests
# --------------------------------------------------------------------------------------


def _same_problems(strides, evs) -> None:  # type: ignore[no-untyped-def]
    new, old = stride_problems(strides, evs), old_stride_problems(strides, evs)
    assert list(new.items()) == list(old.items())


@pytest.mark.reference
@pytest.mark.parametrize("relative", REAL)
def test_real_events_as_the_old_rules(relative: str) -> None:
    trial = read_trial(shared_file(relative))
    for evs in (trial_events(trial), trial_events(trial, inside=False)):
        assert evs, "the file holds foot events"
        strides = [(c.side, c.start, c.end) for c in old_split_cycles(evs)]
        _same_problems(strides, evs)
        assert repr(split_cycles(evs)) == repr(old_split_cycles(evs))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", GaitParameterWarning)
            for s in "LR":
                assert complete_cycles(evs, s) == old_complete_cycles(evs, s)
        ref = trial_events(trial)
        for lim in (0, 3, 20):
            new, old = match_events(ref, evs, max_frames=lim), old_match_events(
                ref, evs, max_frames=lim)
            assert new.keys() == old.keys()
            for k in new:
                np.testing.assert_array_equal(new[k], old[k])


@pytest.mark.parametrize("seed", range(60))
def test_random_events_as_the_old_rules(seed: int) -> None:
    rng = np.random.default_rng(seed)
    evs = random_events(rng, int(rng.integers(0, 25)))
    strides = strides_of(evs, rng)
    _same_problems(strides, evs)
    _same_problems([], evs)
    _same_problems(strides, [])
    assert repr(split_cycles(evs)) == repr(old_split_cycles(evs))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GaitParameterWarning)
        for s in "LR":
            assert complete_cycles(evs, s) == old_complete_cycles(evs, s)
    kept = gait_cycles(evs, warn=False)
    old_problems = old_stride_problems([(c.side, c.start, c.end)
                                        for c in old_split_cycles(evs)], evs)
    assert len(kept) == len(old_split_cycles(evs)) - len(old_problems)
    det = random_events(rng, int(rng.integers(0, 25)))
    for lim in (0, 5, 1000):
        new, old = match_events(evs, det, max_frames=lim), old_match_events(
            evs, det, max_frames=lim)
        for k in old:
            np.testing.assert_array_equal(new[k], old[k])


def test_random_events_exercise_every_reason() -> None:
    """The random sequences reach every branch of the rule (else the equality above would
    test less than it claims)."""
    reasons = set()
    for seed in range(60):
        rng = np.random.default_rng(seed)
        evs = random_events(rng, int(rng.integers(0, 25)))
        for why in stride_problems(strides_of(evs, rng), evs).values():
            reasons.add(next(r for r in ("spans", "median", "outside", "foot offs inside",
                                         "foot off inside", "foot strike inside")
                             if r in why))
    assert reasons == {"spans", "median", "outside", "foot offs inside", "foot off inside",
                       "foot strike inside"}


def headings_cases(rng: np.random.Generator) -> Iterable[dict[tuple[str, int], float]]:
    yield {("L", 1): 10.0}
    yield {("L", 1): 10.0, ("R", 1): 10.0}
    yield {("L", 1): 0.0, ("R", 1): 180.0}
    yield {("L", 1): -180.0, ("R", 1): 180.0, ("L", 2): 0.0, ("R", 2): -0.0}
    yield {("L", k): v for k, v in enumerate([90.0, -90.0, 0.0, 180.0, 45.0, -135.0], 1)}
    for _ in range(200):
        n = int(rng.integers(2, 40))
        kind = rng.integers(0, 5)
        if kind == 0:  # anywhere
            h = rng.uniform(-180.0, 180.0, n)
        elif kind == 1:  # straight walking, both directions, with repeats
            h = rng.choice([rng.normal(0, 3), rng.normal(180, 3)], n) % 360 - 180
            h[rng.random(n) < 0.3] = h[0]
        elif kind == 2:  # exact opposites and near-opposites within float noise
            base = rng.uniform(-180.0, 180.0, n // 2 + 1)
            h = np.concatenate([base, base - 180.0 * np.sign(base) + rng.choice(
                [0.0, 1e-13, -1e-13, 1e-9], base.size)])[:n]
        elif kind == 3:  # few distinct values (the tiled trial of the benchmark)
            h = rng.choice(rng.uniform(-180, 180, 3), n)
        else:  # a cluster of values a few ulps apart at some distance from one value's
            # opposite: their rounded differences tie although the values differ
            b = rng.uniform(-180.0, 180.0)
            anti = b - 180.0 if b >= 0 else b + 180.0
            off = rng.choice([0.0, 1e-9, 1e-7, 2e-6, 1e-3]) * rng.choice([-1.0, 1.0])
            h = anti + off + rng.integers(-6, 7, n) * np.spacing(anti)
            h[rng.integers(0, n)] = b
        yield {(str(rng.choice(["L", "R"])), k): float(v) for k, v in enumerate(h, 1)}


def test_heading_changes_as_the_full_matrix() -> None:
    rng = np.random.default_rng(7)
    for case in headings_cases(rng):
        new, old = heading_changes(case), old_heading_changes(case)
        assert list(new.items()) == list(old.items()), case


def test_heading_changes_is_what_the_turning_warning_measures() -> None:
    """A literal: three cycles at 0, 10 and 350 deg; each one's largest change."""
    got = heading_changes({("L", 1): 0.0, ("R", 1): 10.0, ("L", 2): 350.0})
    assert got[("L", 1)] == (10.0, "Right cycle 1")
    assert got[("R", 1)] == (20.0, "Left cycle 2")
    assert math.isclose(got[("L", 2)][0], 20.0) and got[("L", 2)][1] == "Right cycle 1"
