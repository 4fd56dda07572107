"""Gait events: stored (both EVENT:TIMES layouts), CSV, and kinematic detection.

Run as a script (``python tests/test_events.py``) to print the detection validation table
of docs/cycles.md.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED_DATA, shared_file

import gaitangles as ga
from gaitangles.errors import EventError, MissingMarkerError
from gaitangles.events import (
    detect_events,
    detection_accuracy,
    events_table,
    read_events_csv,
    trial_events,
)
from gaitangles.io.writers import write_table
from gaitangles.trial import Event

#: Every file of ../shared/data that stores Vicon's foot events (SOURCES.md).
EVENT_FILES = (
    "gaitalytics/test_small.c3d",
    "BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d",
    "BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d",
    "BTKData/PiG/PiG_Motion-FlatFoot-One.c3d",
    "BTKData/PiG/PiG_Motion3_FF.c3d",
    "BTKData/PiG/PiG_Motion3_FF_N18.c3d",
    "BTKData/PiG/PiG_Motion3_noFF.c3d",
    "BTKData/others/FunctionalWalk.c3d",
    "biomechZoo/HC002D/Straight/HC002D06.c3d",
    "biomechZoo/HC030A/Straight/HC030A05.c3d",
    "biomechZoo/HC039A/Straight/HC039A17.c3d",
    "biomechZoo/HC040A/Straight/HC040A14.c3d",
    "c3d.org/sample03/gait-pig.c3d",
    "c3d.org/sample03/gait-pig-nz.c3d",
    "c3d.org/sample09/PlugInC3D.c3d",
    "c3d.org/sample23/Vicon_analysis.c3d",
    "openma-data/plugingait/PiGKadMed_Motion2.c3d",
    "openma-data/plugingait/PiG_Motion4_noFF_noHO.c3d",
)


def read(path: Path) -> ga.Trial:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # reader warnings (gaps, defaults) are not tested here
        return ga.read_trial(path)


def ezc3d_events(path: Path) -> list[tuple[str, str, int, float]]:
    """Independent oracle: (side, label, capture frame, time) straight from ezc3d."""
    import ezc3d

    c = ezc3d.c3d(str(path))
    ev = c["parameters"]["EVENT"]
    labels = [s.strip().lower() for s in ev["LABELS"]["value"]]
    contexts = [s.strip().lower() for s in ev["CONTEXTS"]["value"]]
    times = np.asarray(ev["TIMES"]["value"], dtype=float)
    secs = times[1] + 60 * times[0] if times.ndim == 2 else times.reshape(-1, 2) @ [60, 1]
    rate = c["header"]["points"]["frame_rate"]
    first = c["header"]["points"]["first_frame"] + 1
    last = c["header"]["points"]["last_frame"] + 1
    out = []
    for lab, ctx, t in zip(labels, contexts, secs, strict=False):
        if lab not in ("foot strike", "foot off") or ctx[:1] not in ("l", "r"):
            continue
        frame = int(np.floor(t * rate + 0.5)) + 1
        if first <= frame <= last:
            out.append((ctx[0].upper(), lab.title(), frame, float(t)))
    return sorted(out, key=lambda e: e[3])


@pytest.mark.reference
@pytest.mark.parametrize("rel", EVENT_FILES)
def test_stored_events_match_an_independent_ezc3d_parse(rel: str) -> None:
    path = shared_file(rel)
    t = read(path)
    got = [(e.side, e.label, e.frame, e.time) for e in trial_events(t)]
    want = ezc3d_events(path)
    assert [g[:3] for g in got] == [w[:3] for w in want]
    np.testing.assert_allclose([g[3] for g in got], [w[3] for w in want], atol=1e-9)


def test_example_events_are_converted_with_the_first_frame(example_c3d: Path) -> None:
    t = read(example_c3d)
    evs = trial_events(t)
    assert len(evs) == 13 and t.first_frame == 249
    for e in evs:
        assert e.frame == round(e.time * t.rate) + 1
        assert t.first_frame <= e.frame < t.first_frame + t.n_frames


@pytest.mark.reference
def test_events_outside_the_exported_frames_are_dropped() -> None:
    t = read(shared_file("biomechZoo/HC040A/Straight/HC040A14.c3d"))
    all_ev = trial_events(t, inside=False)
    inside = trial_events(t)
    assert len(all_ev) == 24
    frames = np.array([e.frame for e in inside])
    assert frames.min() >= 207 and frames.max() <= 399
    assert len(inside) == sum(207 <= e.frame <= 399 for e in all_ev) == 10


@pytest.mark.reference
def test_lower_case_labels_are_foot_events() -> None:
    t = read(shared_file("c3d.org/sample23/Vicon_analysis.c3d"))
    labels = {e.label for e in trial_events(t)}
    assert labels == {"Foot Strike", "Foot Off"} and len(trial_events(t)) == 17


def test_general_events_are_left_out() -> None:
    evs = (Event("Event", "General", 1.0, 101), Event("Foot Strike", "Left", 1.0, 101))
    t = ga.Trial(markers={}, rate=100.0, first_frame=1, n_frames=300, events=evs)
    assert [e.label for e in trial_events(t)] == ["Foot Strike"]


# -- CSV ----------------------------------------------------------------------------------


def test_events_csv_round_trip(tmp_path: Path, example_c3d: Path) -> None:
    t = read(example_c3d)
    p = tmp_path / "ev.csv"
    write_table(events_table(trial_events(t)), p)
    back = read_events_csv(p, t.rate, trial=t)
    assert [(e.side, e.label, e.frame) for e in back] == [
        (e.side, e.label, e.frame) for e in trial_events(t)]
    np.testing.assert_allclose([e.time for e in back], [e.time for e in trial_events(t)],
                               atol=1e-8)


def test_events_csv_without_time_lies_on_frames(tmp_path: Path) -> None:
    p = tmp_path / "ev.csv"
    p.write_text("Side,Event,Frame\nleft,FS,101\nR,foot off,151\nL,Foot Strike,221\n\n")
    evs = read_events_csv(p, 100.0)
    assert [(e.side, e.label, e.frame) for e in evs] == [
        ("L", "Foot Strike", 101), ("R", "Foot Off", 151), ("L", "Foot Strike", 221)]
    np.testing.assert_allclose([e.time for e in evs], [1.0, 1.5, 2.2], atol=1e-12)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("side,event\nL,FS\n", "'frame' is missing"),
        ("side,event,frame\nX,FS,10\n", "line 2: side must be L or R"),
        ("side,event,frame\nL,Jump,10\n", "line 2: event must be 'Foot Strike'"),
        ("side,event,frame\nL,FS,ten\n", "line 2: frame/time must be numbers"),
    ],
)
def test_events_csv_errors(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(EventError, match=match):
        read_events_csv(p, 100.0)


# -- detection ----------------------------------------------------------------------------


def _rotated(t: ga.Trial, deg: float, shift: tuple[float, float, float]) -> ga.Trial:
    a = np.deg2rad(deg)
    r = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0, 0, 1.0]])
    return t.with_changes(markers={k: v @ r.T + np.array(shift) for k, v in t.markers.items()})


@pytest.mark.parametrize("deg", [90.0, 180.0, 270.0, 33.0])
def test_detection_does_not_depend_on_the_walking_direction(example_c3d: Path, deg: float) -> None:
    t = read(example_c3d)
    ref = [(e.side, e.label, e.frame) for e in detect_events(t)]
    got = [(e.side, e.label, e.frame) for e in
           detect_events(_rotated(t, deg, (1234.0, -567.0, 0.0)))]
    assert got == ref and len(ref) >= 10


def test_detection_on_a_simulated_treadmill(example_c3d: Path) -> None:
    # remove the walking progression (a horizontal translation common to all markers, as a
    # belt would): the pelvis-relative signals and the vertical are unchanged
    t = read(example_c3d)
    ref = [(e.side, e.label, e.frame) for e in detect_events(t)]
    sacr = t.markers["SACR"]
    ok = np.isfinite(sacr).all(axis=1)
    i = np.arange(t.n_frames)
    drift = np.stack([np.interp(i, i[ok], sacr[ok, k]) for k in (0, 1)], axis=1)
    shift = np.column_stack([drift, np.zeros(t.n_frames)])
    belt = t.with_changes(markers={k: v - shift for k, v in t.markers.items()})
    assert np.ptp(belt.markers["LASI"][:, 0]) < 100.0  # the pelvis stays in place
    assert [(e.side, e.label, e.frame) for e in detect_events(belt)] == ref


def test_detection_survives_gaps(example_c3d: Path) -> None:
    t = read(example_c3d)
    ref = detect_events(t)
    first_ls = next(e for e in ref if e.side == "L" and e.label == "Foot Strike")
    i = first_ls.frame - t.first_frame
    m = dict(t.markers)
    short = m["RTOE"].copy()
    short[10:15] = np.nan  # a 5-frame gap (filled for detection)
    long_gap = m["LHEE"].copy()
    long_gap[i - 20 : i + 20] = np.nan  # hides the first left foot strike
    got = detect_events(t.with_changes(markers={**m, "RTOE": short, "LHEE": long_gap}))
    want = [e for e in ref if e is not first_ls]
    assert [(e.side, e.label, e.frame) for e in got] == [
        (e.side, e.label, e.frame) for e in want]


def test_detection_needs_the_markers(example_c3d: Path) -> None:
    t = read(example_c3d).without({"LTOE", "SACR", "LPSI", "RPSI"})
    with pytest.raises(MissingMarkerError, match="LTOE.*events_file=FILE|SACR/PSIS.*LTOE"):
        detect_events(t)


def detection_errors(
    paths: list[Path], method: str = "zeni-velocity"
) -> dict[str, dict[str, float]]:
    """Median / max |detected - Vicon| frames, misses and extras, per event type."""
    return detection_accuracy([read(p) for p in paths], method=method)


#: Achieved on the 18 files (docs/cycles.md); frames at each file's rate.
ACHIEVED = {
    "L FS": {"median": 2.0, "max": 6.0, "missed": 4, "extra": 0},
    "L FO": {"median": 1.0, "max": 3.0, "missed": 1, "extra": 0},
    "R FS": {"median": 1.0, "max": 9.0, "missed": 7, "extra": 0},
    "R FO": {"median": 1.0, "max": 3.0, "missed": 3, "extra": 0},
}


@pytest.mark.reference
def test_detection_against_vicon_events_on_every_file() -> None:
    paths = [SHARED_DATA / rel for rel in EVENT_FILES]
    if not all(p.exists() for p in paths):
        pytest.skip("../shared/data is absent on this machine")
    res = detection_errors(paths)
    for k, want in ACHIEVED.items():
        got = res[k]
        assert got["median"] <= 2.0  # the target
        # pinned figures, tolerance: median +-0.5 frame, max +1 frame, misses/extras +1
        assert abs(got["median"] - want["median"]) <= 0.5, (k, got)
        assert got["max"] <= want["max"] + 1, (k, got)
        assert got["missed"] <= want["missed"] + 1, (k, got)
        assert got["extra"] <= want["extra"] + 1, (k, got)


if __name__ == "__main__":  # the validation table of docs/cycles.md
    for method in ("zeni-velocity", "zeni"):
        res = detection_errors([SHARED_DATA / rel for rel in EVENT_FILES], method)
        print(f"\nmethod={method}\n")
        print("| event | Vicon events | matched | median abs diff | max abs diff | "
              "median signed | missed | extra |")
        print("|---|---|---|---|---|---|---|---|")
        for k, r in res.items():
            print(f"| {k} | {r['n']} | {r['matched']} | {r['median']:g} | {r['max']:g} | "
                  f"{r['bias']:+g} | {r['missed']} | {r['extra']} |")
