"""Spatiotemporal parameters: Nexus's stored ANALYSIS values, a synthetic walker, the CLI."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import shared_file

from gaitangles.errors import EventError, GaitParameterWarning, MissingMarkerError
from gaitangles.gait_params import (
    NEXUS_PARAMETERS,
    complete_cycles,
    gait_parameters,
    parameters_table,
    step_width,
    stored_parameters,
)
from gaitangles.io import read_trial
from gaitangles.trial import Event, Trial

#: The files whose ANALYSIS values their events and markers explain (GAIT-ANALYSIS.md 1).
REFERENCE_FILES = (
    "BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d",
    "BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d",
    "c3d.org/sample03/gait-pig-nz.c3d",
    "gaitalytics/test_small.c3d",
    "openma-data/plugingait/PiG_Motion4_noFF_noHO.c3d",
)


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gaitangles", *args], capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize("relative", REFERENCE_FILES)
def test_the_22_values_equal_nexus(relative: str) -> None:
    trial = read_trial(shared_file(relative))
    ref = stored_parameters(trial)
    result = gait_parameters(trial)  # support unit: the file's own (test_small stores %)
    assert set(ref) == set(result) == {"Left", "Right"}
    n = 0
    for side in ("Left", "Right"):
        ours = result[side][0]
        assert set(ref[side]) == {name for name, _ in NEXUS_PARAMETERS}
        for name, (value, unit) in ref[side].items():
            assert ours.units[name] == unit, (side, name)
            assert ours.values[name] == pytest.approx(value, rel=1e-6, abs=0), (side, name)
            n += 1
    assert n == 22


def test_compare_reports_the_stored_parameters() -> None:
    path = shared_file("gaitalytics/test_small.c3d")
    from gaitangles.gait_params import compare_parameters

    rows = compare_parameters(read_trial(path))
    assert len(rows) == 22
    assert max(r["rel_diff"] for r in rows) < 1e-5
    out = run_cli("compare", str(path), "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert len(data["gait_params"]) == 22


def _walker(*, theta: float, width: float, stride: float, rate: float = 100.0,
            swing_height: float = 60.0) -> Trial:
    """Feet planted on two parallel lines ``width`` apart (mm), heading ``theta`` (rad).

    Left foot strikes every 1.0 s from t = 0.2 s, right every 1.0 s from 0.7 s; each foot
    is planted for 60 % of the cycle (foot off 0.6 s after its strike) and swings forward
    by ``stride`` along a raised arc. Returns a Trial with LTOE, RTOE and the events.
    """
    n = int(5.0 * rate)
    t = np.arange(n) / rate  # first_frame 1: sample i at (i) / rate s
    u = np.array([np.cos(theta), np.sin(theta), 0.0])
    lat = np.array([-np.sin(theta), np.cos(theta), 0.0])
    origin = np.array([1234.0, -567.0, 40.0])
    events = []

    def foot(first_strike: float, side_sign: float, offset: float, ctx: str) -> np.ndarray:
        # progress along u: planted at k * stride + offset from strike k to foot off k, then
        # swings linearly to (k + 1) * stride + offset at strike k + 1
        strikes = first_strike + np.arange(-1, 6) * 1.0
        prog = np.empty(n)
        height = np.zeros(n)
        for k, s in enumerate(strikes):
            fo = s + 0.6
            nxt = s + 1.0
            plant = (k - 1) * stride + offset
            sel = (t >= s) & (t < fo)
            prog[sel] = plant
            sw = (t >= fo) & (t < nxt)
            frac = (t[sw] - fo) / 0.4
            prog[sw] = plant + frac * stride
            height[sw] = swing_height * np.sin(np.pi * frac)
        before = t < strikes[0]
        prog[before] = -stride + offset
        for s in strikes:
            if 0.0 <= s < t[-1]:
                events.append(Event("Foot Strike", ctx, float(s), int(round(s * rate)) + 1))
            if 0.0 <= s + 0.6 < t[-1]:
                events.append(Event("Foot Off", ctx, float(s + 0.6),
                                    int(round((s + 0.6) * rate)) + 1))
        return (origin + prog[:, None] * u + side_sign * width / 2 * lat
                + height[:, None] * np.array([0.0, 0.0, 1.0]))

    left = foot(0.2, +1.0, 0.0, "Left")
    right = foot(0.7, -1.0, stride / 2, "Right")
    return Trial(markers={"LTOE": left, "RTOE": right}, rate=rate, first_frame=1,
                 n_frames=n, events=tuple(events))


@pytest.mark.parametrize("theta", [0.0, 0.6, np.pi, -2.0])
def test_synthetic_walker_known_values(theta: float) -> None:
    trial = _walker(theta=theta, width=150.0, stride=1300.0)
    res = gait_parameters(trial, all_cycles=True)
    for side in ("Left", "Right"):
        assert len(res[side]) >= 3
        for c in res[side]:
            v = c.values
            assert v["Stride Time"] == pytest.approx(1.0, abs=1e-9)
            assert v["Cadence"] == pytest.approx(120.0, abs=1e-7)
            assert v["Stride Length"] == pytest.approx(1.3, abs=1e-9)
            assert v["Walking Speed"] == pytest.approx(1.3, abs=1e-9)
            assert v["Step Length"] == pytest.approx(0.65, abs=1e-9)
            assert v["Step Width"] == pytest.approx(0.15, abs=1e-9)
            assert v["Step Time"] == pytest.approx(0.5, abs=1e-9)
            assert v["Foot Off"] == pytest.approx(60.0, abs=1e-7)
            assert v["Opposite Foot Contact"] == pytest.approx(50.0, abs=1e-7)
            assert v["Opposite Foot Off"] == pytest.approx(10.0, abs=1e-7)
            assert v["Single Support"] == pytest.approx(0.4, abs=1e-9)
            assert v["Double Support"] == pytest.approx(0.2, abs=1e-9)
            assert c.units["Single Support"] == "s"


def test_step_width_is_horizontal_and_unsigned() -> None:
    a, b = np.array([0.0, 0.0, 0.0]), np.array([1000.0, 0.0, 50.0])
    assert step_width(a, b, np.array([500.0, -120.0, 300.0])) == pytest.approx(120.0)
    assert step_width(a, b, np.array([500.0, 120.0, 0.0])) == pytest.approx(120.0)
    assert np.isnan(step_width(a, a + [0, 0, 10.0], b))


def test_support_unit_percent_and_file_default() -> None:
    trial = _walker(theta=0.3, width=100.0, stride=1200.0)
    pct = gait_parameters(trial, support_unit="%")["Left"][0]
    assert pct.values["Single Support"] == pytest.approx(40.0, abs=1e-7)
    assert pct.units["Double Support"] == "%"
    small = read_trial(shared_file("gaitalytics/test_small.c3d"))
    assert gait_parameters(small)["Left"][0].units["Single Support"] == "%"
    s = gait_parameters(small, support_unit="s")["Left"][0]
    assert s.values["Single Support"] == pytest.approx(0.44, abs=1e-6)


def test_first_complete_cycle_is_nexus_choice() -> None:
    # FlatFoot-Full: the first right strike pair (154-255) has no left foot off inside it
    trial = read_trial(shared_file("BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d"))
    cycles = complete_cycles(trial.events, "R")
    assert cycles[0].index == 2 and cycles[0].start.frame == 255


def test_side_without_complete_cycle_warns_and_none_fails() -> None:
    trial = _walker(theta=0.0, width=100.0, stride=1200.0)
    # one right cycle (strikes 0.7, 1.7 s) with its events, one left strike only (1.2 s)
    keep = tuple(e for e in trial.events if 0.6 < e.time < 1.75)
    with pytest.warns(GaitParameterWarning, match="Left side has no complete gait cycle"):
        res = gait_parameters(trial, keep)
    assert set(res) == {"Right"}
    only_strikes = tuple(e for e in trial.events if e.label == "Foot Strike")
    with pytest.raises(EventError, match="no side has a complete gait cycle"):
        gait_parameters(trial, only_strikes)
    with pytest.raises(EventError, match="no foot strike"):
        gait_parameters(trial, ())


def test_missing_foot_marker_is_named() -> None:
    trial = _walker(theta=0.0, width=100.0, stride=1200.0)
    with pytest.raises(MissingMarkerError, match="LHEE.*another foot_marker is needed"):
        gait_parameters(trial, foot_marker="HEE")


def test_table_long_format() -> None:
    trial = _walker(theta=0.0, width=100.0, stride=1200.0)
    res = gait_parameters(trial, all_cycles=True)
    t = parameters_table(res, all_cycles=True)
    assert list(t) == ["side", "cycle", "parameter", "value", "unit"]
    cyc = t["cycle"].astype(str)
    assert {"mean", "sd"} <= set(cyc)
    sel = (t["side"] == "Left") & (cyc == "mean") & (t["parameter"] == "Stride Length")
    assert t["value"][sel][0] == pytest.approx(1.2)


def test_cli_json_csv_and_all_cycles(tmp_path) -> None:
    path = shared_file("gaitalytics/test_small.c3d")
    out = run_cli("gait-params", str(path), "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    ref = stored_parameters(read_trial(path))
    assert set(data) == {"Left", "Right"}
    assert data["Left"]["Cadence"]["unit"] == "steps/min"
    assert data["Left"]["Cadence"]["value"] == pytest.approx(ref["Left"]["Cadence"][0],
                                                              rel=1e-5)
    assert "Step Width" in data["Right"]
    out = run_cli("gait-params", str(path))
    rows = list(csv.DictReader(io.StringIO(out.stdout)))
    assert list(rows[0]) == ["side", "parameter", "value", "unit"]
    assert len(rows) == 24
    dst = tmp_path / "gp.csv"
    out = run_cli("gait-params", str(path), "--all-cycles", "-o", str(dst), "--support-unit",
                  "s")
    assert out.returncode == 0, out.stderr
    rows = list(csv.DictReader(io.StringIO(dst.read_text())))
    assert list(rows[0]) == ["side", "cycle", "parameter", "value", "unit"]
    first = {r["parameter"]: float(r["value"]) for r in rows
             if r["side"] == "Left" and r["cycle"] == "1"}
    assert first["Stride Length"] == pytest.approx(ref["Left"]["Stride Length"][0], rel=1e-5)
    assert {r["unit"] for r in rows if r["parameter"] == "Double Support"} == {"s"}


def test_cli_bad_input_one_line(tmp_path) -> None:
    static = shared_file("BTKData/PiG/PiG_Calibration2-NoOption.c3d")
    out = run_cli("gait-params", str(static))
    assert out.returncode == 1
    assert out.stderr.count("\n") == 1 and "--detect-events" in out.stderr
    small = shared_file("gaitalytics/test_small.c3d")
    out = run_cli("gait-params", str(small), "--foot-marker", "NOPE")
    assert out.returncode == 1 and "LNOPE" in out.stderr and "Traceback" not in out.stderr
    out = run_cli("gait-params", str(small), "-o", str(small))
    assert out.returncode == 2


def test_validation_page_reproduces() -> None:
    from conftest import REPO, SHARED_DATA

    if not SHARED_DATA.exists():
        pytest.skip("../shared/data is absent on this machine")
    import validation_gait_params as vgp

    rows = vgp.collect(SHARED_DATA)
    assert {r["file"] for r in rows if r["status"] == "reproduced"} == set(REFERENCE_FILES)
    assert all(r["causes"] for r in rows if r["status"] != "reproduced")
    page = (REPO / "docs" / "validation-gait-params.md").read_text()
    assert vgp.render(rows) == page, "regenerate: python scripts/validation_gait_params.py"


def test_batch_gait_params_table(tmp_path) -> None:
    import pandas as pd

    from gaitangles.batch import DatasetMismatchError, run_batch

    files = [shared_file("gaitalytics/test_small.c3d"),
             shared_file("BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d"),
             shared_file("BTKData/PiG/PiG_Calibration2-NoOption.c3d")]
    src = tmp_path / "in"
    src.mkdir()
    for f in files:
        (src / f.name).symlink_to(f)
    out = tmp_path / "ds"
    result = run_batch([src], out, workers=1, gait_params=True)
    assert {o.status for o in result.outcomes} == {"ok"}
    static = next(o for o in result.outcomes if "Calibration2" in o.trial)
    assert any("no gait parameters" in w for w in static.warnings)
    table = pd.read_parquet(out / "gait_params")
    assert list(table.columns) == ["trial", "side", "cycle", "parameter", "value", "unit"]
    for f in files[:2]:
        want = gait_parameters(read_trial(f), support_unit="s", all_cycles=True)
        rows = table[table["trial"] == f.name]
        assert len(rows) == 12 * sum(len(v) for v in want.values())
        for side, cycles in want.items():
            for c in cycles:
                sel = rows[(rows["side"] == side) & (rows["cycle"] == c.cycle)]
                got = dict(zip(sel["parameter"], sel["value"], strict=True))
                assert got == pytest.approx(c.values, rel=1e-15)
    # resuming with the flag on a dataset made without it is refused
    plain = tmp_path / "plain"
    run_batch([files[0]], plain, workers=1)
    with pytest.raises(DatasetMismatchError, match="gait_params=True"):
        run_batch([files[0]], plain, workers=1, gait_params=True)
    again = run_batch([src], out, workers=1, gait_params=True)
    assert again.skipped == 3
    # and resuming without it on a dataset made with it (new trials would be left out of
    # gait_params/, and a later --gait-params run refused for good)
    (src / "extra.c3d").symlink_to(shared_file("openma-data/plugingait/PiG_Motion4_noFF_noHO.c3d"))
    with pytest.raises(DatasetMismatchError, match="processed with gait_params=True"):
        run_batch([src], out, workers=1)
    assert run_batch([src], out, workers=1, gait_params=True).skipped == 3
    assert pd.read_parquet(out / "gait_params")["trial"].nunique() == 3  # the static has none
    out = run_cli("batch", str(files[0]), "-o", str(tmp_path / "cli"), "--gait-params",
                  "--no-progress", "--workers", "1")
    assert out.returncode == 0, out.stderr
    assert len(pd.read_parquet(tmp_path / "cli" / "gait_params")) == 48


def test_cli_one_side_without_a_cycle(tmp_path) -> None:
    small = shared_file("gaitalytics/test_small.c3d")
    ev = tmp_path / "ev.csv"
    ev.write_text("side,event,frame\nR,FS,290\nL,FO,304\nL,FS,343\nR,FO,355\nR,FS,399\n")
    out = run_cli("gait-params", str(small), "--events", str(ev))
    assert out.returncode == 0, out.stderr
    assert out.stderr.count("\n") == 1 and "Left side has no complete gait cycle" in out.stderr
    rows = list(csv.DictReader(io.StringIO(out.stdout)))
    assert {r["side"] for r in rows} == {"Right"} and len(rows) == 12
    ref = stored_parameters(read_trial(small))["Right"]
    got = {r["parameter"]: float(r["value"]) for r in rows}
    assert got["Step Length"] == pytest.approx(ref["Step Length"][0], rel=1e-5)
    ev.write_text("side,event,frame\nR,FS,290\nR,FS,399\n")
    out = run_cli("gait-params", str(small), "--events", str(ev))
    assert out.returncode == 1 and "no side has a complete gait cycle" in out.stderr


def test_events_out_of_order_skip_the_cycle_with_a_warning() -> None:
    # the walker's left cycle 0.2 -> 1.2 s with its right foot off moved after the right
    # strike (oFS before oFO): the support times would be negative
    trial = _walker(theta=0.0, width=100.0, stride=1200.0)
    moved = tuple(
        Event("Foot Off", "Right", 0.75, 76) if e.context == "Right" and e.label == "Foot Off"
        and abs(e.time - 0.3) < 1e-9 else e for e in trial.events)
    with pytest.warns(GaitParameterWarning) as rec:
        res = gait_parameters(trial, moved, all_cycles=True)
    msgs = [str(w.message) for w in rec if issubclass(w.category, GaitParameterWarning)]
    assert "Left cycle 1 (frames 21-121) left out" in msgs[0] and "oFS 71, oFO 76" in msgs[0]
    # the moved foot off is also the right cycle 1's own foot off, now before oFO: that
    # cycle is left out too, by the order check or already by the stride check
    # (events.stride_problems), which runs first
    assert all("Right cycle 1 (frames 71-171) left out" in m and "FO 76, oFO 81" in m
               for m in msgs[1:])
    assert res["Left"][0].cycle == 2 and res["Right"][0].cycle == 2
    for side in res.values():
        for c in side:
            assert c.values["Single Support"] > 0 and c.values["Double Support"] > 0


def test_cli_events_out_of_order_warns_and_fails(tmp_path) -> None:
    path = shared_file("gaitalytics/test_small.c3d")
    ev = tmp_path / "ev.csv"
    ev.write_text("side,event,frame\nL,FS,343\nR,FS,399\nR,FO,420\nL,FO,410\nL,FS,449\n"
                  "R,FS,502\nL,FO,515\n")
    out = run_cli("gait-params", str(path), "--events", str(ev))
    assert out.returncode == 1
    assert "Left cycle 1 (frames 343-449) left out: its events are out of order" in out.stderr
    assert "Traceback" not in out.stderr


def _turned(trial: Trial, after: float, degrees: float) -> Trial:
    """The walker with every marker sample from ``after`` s rotated about the vertical."""
    import dataclasses

    a = np.radians(degrees)
    rot = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0, 0, 1.0]])
    t = np.arange(trial.n_frames) / trial.rate
    markers = {}
    for k, v in trial.markers.items():
        m = np.array(v, dtype=np.float64)
        m[t >= after] = m[t >= after] @ rot.T
        markers[k] = m
    return dataclasses.replace(trial, markers=markers)


def test_turning_trial_warns_with_cycle_and_heading_change() -> None:
    straight = _walker(theta=0.4, width=100.0, stride=1200.0)
    from gaitangles.gait_params import cycle_headings

    with warnings_as_list() as rec:
        gait_parameters(straight, all_cycles=True)
    assert rec == []
    heads = cycle_headings(straight, complete_cycles(straight.events, "L"))
    assert all(h == pytest.approx(np.degrees(0.4), abs=1e-9) for h in heads.values())
    # strides wholly after 2.15 s head 60 deg further: left cycles 3 and 4 (2.2-3.2-4.2 s),
    # right 3 (2.7-3.7 s) and on; the straddling strides 2 head elsewhere
    turned = _turned(straight, 2.15, 60.0)
    heads = cycle_headings(turned, complete_cycles(turned.events, "L"))
    assert heads[("L", 3)] == pytest.approx(np.degrees(0.4) + 60.0, abs=1e-9)
    from gaitangles.gait_params import heading_changes

    both = [c for s in "LR" for c in complete_cycles(turned.events, s)]
    changes = heading_changes(cycle_headings(turned, both))
    assert changes[("L", 1)][0] >= 60.0 - 1e-9
    assert changes[("L", 4)][0] <= 60.0 + 1e-9  # 4 is turned; the straddling strides differ
    with pytest.warns(GaitParameterWarning, match=r"walking direction changes by more than "
                      r"20 deg") as rec:
        gait_parameters(turned)  # the first cycles only: compared with all the others
    msg = str(rec[0].message)
    assert f"Left cycle 1 {changes[('L', 1)][0]:.0f} deg from" in msg
    assert "Right cycle 1" in msg and "cycle 3" not in msg  # only the cycles used are named


def test_turning_real_trial_warns() -> None:
    from gaitangles.events import detect_events

    trial = read_trial(shared_file("biomechZoo/HC030A/Turn/HC030A22.c3d"))
    with pytest.warns(GaitParameterWarning, match=r"HC030A22.c3d: the walking direction "
                      r"changes.*Left cycle 1 99 deg from Left cycle 4"):
        gait_parameters(trial, detect_events(trial))
    straight = read_trial(shared_file("biomechZoo/HC030A/Straight/HC030A05.c3d"))
    with warnings_as_list() as rec:
        gait_parameters(straight, detect_events(straight), all_cycles=True)
    assert rec == []


class warnings_as_list:  # noqa: N801 - used like warnings.catch_warnings
    """Record every warning (none may escape as an error)."""

    def __enter__(self) -> list[str]:
        import warnings

        self._cm = warnings.catch_warnings(record=True)
        self._rec = self._cm.__enter__()
        warnings.simplefilter("always")
        self.messages: list[str] = []
        return self.messages

    def __exit__(self, *exc: object) -> None:
        self.messages += [str(w.message) for w in self._rec]
        self._cm.__exit__(*exc)


def test_library_messages_name_parameters_and_each_command_its_options(tmp_path) -> None:
    trial = _walker(theta=0.0, width=100.0, stride=1200.0)
    with pytest.raises(EventError) as exc:
        gait_parameters(trial, ())
    assert "--" not in str(exc.value) and exc.value.hint_params == ("events",)
    with pytest.raises(MissingMarkerError) as exc2:
        gait_parameters(trial, foot_marker="HEE")
    assert "--" not in str(exc2.value) and exc2.value.hint_params == ("foot_marker",)
    small = shared_file("gaitalytics/test_small.c3d")
    out = run_cli("gait-params", str(small), "--foot-marker", "NOPE")
    assert out.stderr.rstrip().endswith("; choose it with --foot-marker NAME"), out.stderr
    # batch has no --foot-marker / --detect-events: its outcome names no option
    from gaitangles.gait_params import trial_parameters_table

    with pytest.warns(GaitParameterWarning) as rec:
        trial_parameters_table(dataclasses_replace(trial, events=()), "t")
    assert "no foot strike" in str(rec[0].message) and "--" not in str(rec[0].message)


def dataclasses_replace(trial: Trial, **kw: object) -> Trial:
    import dataclasses

    return dataclasses.replace(trial, **kw)  # type: ignore[arg-type]


def test_event_times_snap_to_the_frame_grid_only_within_float32_noise() -> None:
    from gaitangles.gait_params import event_time

    stored = float(np.float32(0.2))  # 0.2000000030, as a C3D stores it
    assert stored != 0.2 and event_time(Event("Foot Strike", "Left", stored, 21), 100.0) == 0.2
    # gait-pig-nz's left strike at 566.5 frames (120 Hz): a genuine sub-frame time, kept
    half = float(np.float32(566.5 / 120.0))
    assert event_time(Event("Foot Strike", "Left", half, 567), 120.0) == half
    # 1e-3 frame is the limit: 2e-3 frame off the grid is kept as given
    off = (20 + 2e-3) / 100.0
    assert event_time(Event("Foot Strike", "Left", off, 21), 100.0) == off


def test_batch_rows_keep_the_turning_warning() -> None:
    from gaitangles.gait_params import trial_parameters_table

    turned = _turned(_walker(theta=0.0, width=100.0, stride=1200.0), 2.15, 60.0)
    with pytest.warns(GaitParameterWarning, match="walking direction changes"):
        rows = trial_parameters_table(turned, "t")
    assert rows["value"].size > 0
