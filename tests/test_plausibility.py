"""Events and cycles that are not gait are not drawn as gait (issue 10, items 4 and 5).

* a trial where the subject does not walk (a static) gets no detected events and one
  warning, whatever file it is: every static of ../shared/data, and every walk keeps them;
* a cycle whose events are not one plausible stride (a missed foot strike, a missing foot
  off, an implausible duration) is left out, with a warning naming it, in ``cycles``,
  ``report`` and ``batch --cycles``.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import data_file, shared_file

import gaitangles as ga
from gaitangles.cli import main
from gaitangles.cycles import cycle_problems, gait_cycles, split_cycles
from gaitangles.errors import CycleWarning, NoGaitWarning
from gaitangles.events import (
    MIN_STEP_MM,
    detect_events,
    events_table,
    trial_events,
    walking_motion,
)
from gaitangles.io.writers import write_table
from gaitangles.trial import Event, Trial

#: Every standing trial of ../shared/data (SOURCES.md): no events may be detected in them.
STATICS = (
    "BTKData/PiG/PiG_Calibration-FlatFoot-Full.c3d",
    "BTKData/PiG/PiG_Calibration-FlatFoot-Hole.c3d",
    "BTKData/PiG/PiG_Calibration-FlatFoot-One.c3d",
    "BTKData/PiG/PiG_Calibration2-NoOption.c3d",
    "BTKData/PiG/PiG_Calibration3_FF.c3d",
    "BTKData/PiG/PiG_Calibration3_FF_N18.c3d",
    "BTKData/PiG/PiG_Calibration3_noFF.c3d",
    "BTKData/others/FunctionalStatic.c3d",
    "biomechZoo/HC002D/Static/HC002D02.c3d",
    "biomechZoo/HC030A/Static/HC030A01.c3d",
    "biomechZoo/HC039A/Static/HC039A01.c3d",
    "biomechZoo/HC040A/Static/HC040A04.c3d",
    "openma-data/plugingait/PiG_Calibration4.c3d",
    "openma-data/plugingait/PiGKad_Calibration.c3d",
    "openma-data/plugingait/PiGKad_Calibration_FootFlat.c3d",
    "openma-data/plugingait/PiGKadMed_Calibration.c3d",
    "openma-data/plugingait/PiGKadMed_Calibration2.c3d",
    "pyCGM/59993_Frame/59993_Frame_Static.c3d",
    "pyCGM/ROM/Sample_Static.c3d",
    "pyCGM/ROM/Sample_Static.csv",
    "pyCGM/Sample_2/RoboStatic.c3d",
    "pyCGM/Test_Files/Static_trial.c3d",
)

#: Every trial of ../shared/data where the subject moves (walks, turns, steps down), with
#: the number of events detected before the walking check existed (it must not change).
WALKS = {
    "BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d": 12,
    "BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d": 10,
    "BTKData/PiG/PiG_Motion-FlatFoot-One.c3d": 8,
    "BTKData/PiG/PiG_Motion3_FF.c3d": 11,
    "BTKData/PiG/PiG_Motion3_FF_N18.c3d": 11,
    "BTKData/PiG/PiG_Motion3_noFF.c3d": 11,
    "BTKData/others/FunctionalWalk.c3d": 13,
    "biomechZoo/HC002D/Straight/HC002D06.c3d": 10,
    "biomechZoo/HC002D/Turn/HC002D25.c3d": 14,
    "biomechZoo/HC030A/Straight/HC030A05.c3d": 8,
    "biomechZoo/HC030A/Turn/HC030A22.c3d": 20,
    "biomechZoo/HC039A/Straight/HC039A17.c3d": 8,
    "biomechZoo/HC039A/Turn/HC039A31.c3d": 12,
    "biomechZoo/HC040A/Straight/HC040A14.c3d": 10,
    "biomechZoo/HC040A/Turn/HC040A40.c3d": 12,
    "c3d.org/sample03/gait-pig-nz.c3d": 10,
    "c3d.org/sample03/gait-pig.c3d": 10,
    "c3d.org/sample03/gait-raw.c3d": 10,
    "c3d.org/sample09/PlugInC3D.c3d": 11,
    "c3d.org/sample23/Vicon_analysis.c3d": 11,
    "gaitalytics/test_small.c3d": 12,
    "openma-data/plugingait/PiGKad_Motion.c3d": 8,
    "openma-data/plugingait/PiGKad_Motion_FootFlat.c3d": 10,
    "openma-data/plugingait/PiGKadMed_Motion.c3d": 10,
    "openma-data/plugingait/PiGKadMed_Motion2.c3d": 13,
    "openma-data/plugingait/PiG_Motion4_noFF_noHO.c3d": 11,
    "pyCGM/Test_Files/Movement_trial.c3d": 9,
}


def read(path: Path) -> Trial:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # reader warnings are not tested here
        return ga.read_trial(path)


def detect_recording(t: Trial) -> tuple[tuple[Event, ...], list[warnings.WarningMessage]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ev = detect_events(t)
    return ev, list(caught)


# -- item 4: no walking, no events -------------------------------------------------------


@pytest.mark.parametrize("rel", STATICS)
def test_no_events_are_detected_in_a_static(rel: str) -> None:
    ev, caught = detect_recording(read(shared_file(rel)))
    assert ev == ()
    assert len(caught) == 1 and issubclass(caught[0].category, NoGaitWarning)
    assert "no gait events detected" in str(caught[0].message)


@pytest.mark.parametrize("rel", sorted(WALKS))
def test_every_walk_keeps_its_detected_events(rel: str) -> None:
    t = read(shared_file(rel))
    ev, caught = detect_recording(t)
    assert len(ev) == WALKS[rel]
    assert not [w for w in caught if issubclass(w.category, NoGaitWarning)]
    assert walking_motion(t)["walking"]


def test_statics_and_walks_are_far_from_the_limit() -> None:
    # the measured margins of docs/cycles.md: statics <= 30 mm, walks >= 340 mm
    statics = [min(walking_motion(read(shared_file(r)))["excursion_mm"].values())
               for r in STATICS if not r.endswith("-One.c3d")]
    walks = [min(walking_motion(read(shared_file(r)))["excursion_mm"].values())
             for r in WALKS]
    assert max(statics) < 0.3 * MIN_STEP_MM and min(walks) > 3 * MIN_STEP_MM


def _stepping_trial(amplitude: float, *, travel: float = 0.0, n: int = 600,
                    rate: float = 100.0) -> Trial:
    """Pelvis, heels and toes of a synthetic walker: feet swing +-amplitude mm, 1 Hz."""
    t = np.arange(n) / rate
    base = np.column_stack([travel * t / t[-1], np.zeros(n), np.full(n, 900.0)])
    m = {"LASI": base + [100.0, 120.0, 0.0], "RASI": base + [100.0, -120.0, 0.0],
         "SACR": base + [-80.0, 0.0, 0.0]}
    for side, phase, y in (("L", 0.0, 100.0), ("R", np.pi, -100.0)):
        x = amplitude * np.sin(2 * np.pi * t + phase)
        lift = 60.0 * np.clip(np.cos(2 * np.pi * t + phase), 0.0, None)
        heel = base + np.column_stack([x, np.full(n, y), lift - 850.0])
        m[f"{side}HEE"] = heel
        m[f"{side}TOE"] = heel + [150.0, 0.0, 0.0]
    return Trial(markers=m, rate=rate, first_frame=1, n_frames=n)


def test_synthetic_walker_on_a_treadmill_walks_and_a_swaying_one_does_not() -> None:
    ev, caught = detect_recording(_stepping_trial(300.0))  # pelvis in place: a treadmill
    assert len(ev) >= 16 and not caught
    ev, caught = detect_recording(_stepping_trial(20.0))  # feet still relative to pelvis
    assert ev == () and len(caught) == 1 and issubclass(caught[0].category, NoGaitWarning)
    # a pelvis that travels on a moving platform, feet not stepping: no gait either
    ev, caught = detect_recording(_stepping_trial(20.0, travel=3000.0))
    assert ev == () and "travels 3000 mm" in str(caught[0].message)


def test_cli_events_detect_on_a_static(capsys: pytest.CaptureFixture[str]) -> None:
    path = shared_file("BTKData/PiG/PiG_Calibration3_FF.c3d")
    assert main(["events", str(path), "--detect"]) == 0
    out = capsys.readouterr()
    assert out.out.splitlines() == ["side,event,frame,time"]  # was frames 609..689
    assert out.err.count("gaitangles: warning:") == 1 and "does not walk" in out.err


def test_cli_events_detect_on_a_one_frame_trial(capsys: pytest.CaptureFixture[str]) -> None:
    path = shared_file("BTKData/PiG/PiG_Calibration-FlatFoot-One.c3d")
    assert main(["events", str(path), "--detect"]) == 0  # was "unexpected ValueError"
    out = capsys.readouterr()
    assert out.out.splitlines() == ["side,event,frame,time"]
    assert out.err.count("\n") == 1 and "1 frame(s)" in out.err and "unexpected" not in out.err


def test_cli_cycles_detect_on_a_static_is_an_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = shared_file("pyCGM/Test_Files/Static_trial.c3d")
    assert main(["cycles", str(path), "--detect-events", "-o", str(tmp_path / "c.csv")]) == 1
    err = capsys.readouterr().err
    assert "does not walk" in err and "no complete gait cycle" in err
    assert not (tmp_path / "c.csv").exists()


def test_report_over_a_session_folder_pools_no_static_cycles(tmp_path: Path) -> None:
    from gaitangles.report import kinematics_data

    static = shared_file("BTKData/PiG/PiG_Calibration3_FF.c3d")
    walk = shared_file("BTKData/PiG/PiG_Motion3_FF.c3d")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        data = kinematics_data([static, walk], definition="nexus", detect_events=True,
                               skip_without_cycles=True)
    assert [d.name for d in data] == [walk.name]
    assert data[0].counts() == {"L": 2, "R": 1}
    said = [str(w.message) for w in caught if "left out of the report" in str(w.message)]
    assert len(said) == 1 and static.name in said[0] and "does not walk" in said[0]
    assert not [w for w in caught if issubclass(w.category, NoGaitWarning)]
    out = tmp_path / "r.png"
    assert main(["report", str(static), str(walk), "--detect-events", "-o", str(out)]) == 0


# -- item 5: every cycle is one plausible stride -------------------------------------------


def ev(side: str, label: str, t: float, rate: float = 100.0) -> Event:
    return Event(label=label, context={"L": "Left", "R": "Right"}[side], time=t,
                 frame=int(round(t * rate)) + 1)


def walker_events(n_strides: int = 6, period: float = 1.1) -> list[Event]:
    """A regular walker's events: right strike half a cycle after left, foot off at 60 %."""
    out = []
    for k in range(n_strides + 1):
        t0 = 0.5 + k * period
        out += [ev("L", "Foot Strike", t0), ev("R", "Foot Off", t0 + 0.1 * period),
                ev("R", "Foot Strike", t0 + 0.5 * period),
                ev("L", "Foot Off", t0 + 0.6 * period)]
    return out


def test_a_regular_walker_keeps_every_cycle() -> None:
    evs = walker_events()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cyc = gait_cycles(evs)
    assert len(cyc) == len(split_cycles(evs)) == 12
    np.testing.assert_allclose([c.foot_off_percent for c in cyc if c.side == "L"], 60.0)


def test_a_missed_foot_strike_leaves_its_two_stride_cycle_out() -> None:
    evs = walker_events()
    missed = evs[8]  # the third left foot strike
    assert missed.side == "L" and missed.label == "Foot Strike"
    rest = [e for e in evs if e is not missed]
    raw = [c for c in split_cycles(rest) if c.side == "L"]
    assert len(raw) == 5 and raw[1].duration == pytest.approx(2.2)  # accepted until now
    # the left cycle over two strides, and the right one that lacks the missed strike
    with pytest.warns(CycleWarning, match=r"walker: 2 gait cycle\(s\) left out: left cycle "
                      r"from frame 161 to 381: it spans more than one stride \(2 left foot "
                      r"offs, 2 right foot strikes.*right cycle from frame 216 to 326: no "
                      r"left foot strike inside it"):
        cyc = gait_cycles(rest, name="walker")
    assert [c.index for c in cyc if c.side == "L"] == [1, 2, 3, 4]
    assert [c.start_frame for c in cyc if c.side == "R"] == [106, 326, 436, 546, 656]
    assert all(c.duration == pytest.approx(1.1) for c in cyc)


@pytest.mark.parametrize(("drop", "reason"), [
    (3, "no left foot off inside it"),
    (2, "no right foot strike inside it"),
    (5, "no right foot off inside it"),
])
def test_a_missing_event_leaves_its_cycle_out(drop: int, reason: str) -> None:
    evs = walker_events()
    rest = [e for k, e in enumerate(evs) if k != drop]
    # the cycle of each side that should hold the event (a dropped strike also shortens
    # its own side by one cycle)
    with pytest.warns(CycleWarning, match=reason):
        cyc = gait_cycles(rest)
    assert len(cyc) == 10


def test_first_opposite_foot_off_may_be_unlabelled() -> None:
    # labelling of the right side starts at its first strike: the first left cycle has no
    # right foot off, as on PiG_Motion-FlatFoot-Full and gait-pig.c3d
    evs = walker_events()[2:]
    evs = [ev("L", "Foot Strike", 0.5)] + evs
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(gait_cycles(evs)) == len(split_cycles(evs)) == 12


def test_durations_outside_the_plausible_range() -> None:
    evs = walker_events()
    # stretch the last left cycle's events to 1.9x (one slow stride, events complete)
    last = [e for e in evs if e.time > 0.5 + 5 * 1.1 - 1e-9]
    stretched = [e for e in evs if e not in last] + [
        ev(e.side or "L", e.label, 0.5 + 5 * 1.1 + 1.9 * (e.time - 0.5 - 5 * 1.1))
        for e in last]
    problems = cycle_problems(split_cycles(stretched), stretched)
    assert len(problems) == 2  # the left cycle (1.9x) and the right one across it
    assert all("times the median cycle" in p for p in problems.values())
    slow = walker_events(period=3.5)
    assert all("outside 0.4-3 s" in p for p in cycle_problems(split_cycles(slow),
                                                            slow).values())
    assert len(cycle_problems(split_cycles(slow), slow)) == 12


def _without_event(path: Path, side: str, label: str, frame: int) -> list[Event]:
    evs = list(trial_events(read(path)))
    drop = [e for e in evs if (e.side, e.label, e.frame) == (side, label, frame)]
    assert len(drop) == 1
    return [e for e in evs if e is not drop[0]]


@pytest.mark.reference
def test_real_file_with_a_strike_removed_loses_that_cycle_in_cycles(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import csv

    path = data_file("gaitalytics/test_small.c3d")
    evfile = tmp_path / "ev.csv"
    write_table(events_table(_without_event(path, "L", "Foot Strike", 449)), evfile)
    out = tmp_path / "c.csv"
    assert main(["cycles", str(path), "--events", str(evfile), "-o", str(out),
                 "--definition", "nexus"]) == 0
    err = capsys.readouterr().err
    assert "2 gait cycle(s) left out: left cycle from frame 343 to 554: it spans more " \
           "than one stride" in err
    assert "right cycle from frame 399 to 502: no left foot strike inside it" in err
    with open(out) as fh:
        rows = list(csv.DictReader(fh))
    kept = sorted({(r["side"], r["start_frame"], r["end_frame"]) for r in rows})
    assert kept == [("R", "290", "399")]


def _c3d_without_event(src: Path, dst: Path, side: str, label: str, frame: int) -> Path:
    """Copy ``src`` with one event's label byte-edited ("Foot Strike" -> "Foot Strikx")."""
    import ezc3d

    c = ezc3d.c3d(str(src))
    e = c["parameters"]["EVENT"]
    labels = [s.strip() for s in e["LABELS"]["value"]]
    contexts = [s.strip() for s in e["CONTEXTS"]["value"]]
    times = np.asarray(e["TIMES"]["value"], dtype=float).reshape(2, -1)[1]
    rate = float(c["header"]["points"]["frame_rate"])
    hit = [k for k in range(len(labels)) if labels[k] == label and contexts[k][0] == side
           and int(round(times[k] * rate)) + 1 == frame]
    assert len(hit) == 1
    nth = sum(1 for k in range(hit[0]) if labels[k] == label)
    data = bytearray(src.read_bytes())
    needle = label.encode()
    pos = -1
    for _ in range(nth + 1):
        pos = data.index(needle, pos + 1)
    data[pos + len(needle) - 1] = ord("x")
    dst.write_bytes(bytes(data))
    return dst


@pytest.mark.reference
def test_real_file_with_a_strike_removed_in_report_and_batch(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    src = data_file("gaitalytics/test_small.c3d")
    bad = _c3d_without_event(src, tmp_path / "missed.c3d", "L", "Foot Strike", 449)
    assert len(trial_events(read(bad))) == len(trial_events(read(src))) - 1
    from gaitangles.report import kinematics_data

    with pytest.warns(CycleWarning, match="left cycle from frame 343 to 554"):
        data = kinematics_data([bad], definition="nexus")
    assert data[0].counts() == {"L": 0, "R": 1}
    assert main(["batch", str(bad), "-o", str(tmp_path / "ds"), "--cycles", "--workers",
                 "1", "--no-progress"]) == 0
    assert "left cycle from frame 343 to 554" in capsys.readouterr().err
    tab = pq.read_table(tmp_path / "ds" / "cycles").to_pandas()
    assert sorted(set(zip(tab["side"], tab["start_frame"], strict=True))) == [("R", 290)]


def test_a_static_in_the_session_changes_nothing_in_the_report() -> None:
    # the HC002D session: its static and its straight walk; the pooled cycles are the
    # walk's alone (before: the static's fake cycles entered the mean)
    from gaitangles.cycles import summary_table
    from gaitangles.report import kinematics_data

    static = shared_file("biomechZoo/HC002D/Static/HC002D02.c3d")
    walk = shared_file("biomechZoo/HC002D/Straight/HC002D06.c3d")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        both = kinematics_data([static, walk], definition="nexus", detect_events=True,
                               skip_without_cycles=True)
        alone = kinematics_data([walk], definition="nexus", detect_events=True)
    a, b = summary_table(both[0].table), summary_table(alone[0].table)
    assert len(both) == 1
    for k in a:
        np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]))


def test_one_side_labelled_only_keeps_the_own_side_checks() -> None:
    left = [e for e in walker_events() if e.side == "L"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(gait_cycles(left)) == 6
    missed = [e for e in left if e is not left[4]]  # the third left foot strike
    assert left[4].label == "Foot Strike"
    with pytest.warns(CycleWarning, match=r"more than one stride \(2 left foot offs inside;"):
        assert len(gait_cycles(missed)) == 4


def test_a_walk_with_one_foot_hidden_keeps_the_other_foots_events() -> None:
    t = read(data_file("gaitalytics/test_small.c3d"))
    ref = detect_events(t)
    m = dict(t.markers)
    hidden = np.full_like(m["RHEE"], np.nan)
    hidden[:20] = m["RHEE"][:20]  # the right heel seen for 0.2 s only
    got = detect_events(t.with_changes(markers={**m, "RHEE": hidden, "RTOE": hidden}))
    assert [e for e in got if e.side == "L"] == [e for e in ref if e.side == "L"]
    assert len([e for e in got if e.side == "L"]) >= 5


@pytest.mark.reference
def test_gait_parameters_leave_the_two_stride_cycle_out_too() -> None:
    from gaitangles.gait_params import complete_cycles, gait_parameters

    path = data_file("gaitalytics/test_small.c3d")
    t = read(path)
    full = trial_events(t)
    missed = _without_event(path, "L", "Foot Strike", 449)
    assert [c.start.frame for c in complete_cycles(full, "L")] == [343, 449]
    assert [c.start.frame for c in complete_cycles(missed, "L")] == []  # was [343], 2.1 s
    assert [c.start.frame for c in complete_cycles(missed, "R")] == [290]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = gait_parameters(t, missed, all_cycles=True)
    assert "Left" not in res and len(res["Right"]) == 1
    assert res["Right"][0].values["Stride Time"] == pytest.approx(1.09, abs=0.011)
