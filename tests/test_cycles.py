"""Gait cycles: splitting, time normalisation, the long table and its summary."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_file
from hypothesis import given, settings
from hypothesis import strategies as st
from test_events import ezc3d_events, read

from gaitangles.cli import main
from gaitangles.cycles import (
    JOINT_VARIABLES,
    N_POINTS,
    concat_tables,
    cycle_table,
    split_cycles,
    summary_table,
    time_normalise,
)
from gaitangles.events import trial_events
from gaitangles.pipeline import compute_angles
from gaitangles.trial import Event

#: The real files of the acceptance criteria (events stored by Vicon).
REAL = (
    "gaitalytics/test_small.c3d",
    "BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d",
    "BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d",
    "BTKData/PiG/PiG_Motion-FlatFoot-One.c3d",
    "BTKData/PiG/PiG_Motion3_FF.c3d",
    "BTKData/PiG/PiG_Motion3_FF_N18.c3d",
    "BTKData/PiG/PiG_Motion3_noFF.c3d",
    "openma-data/plugingait/PiG_Motion4_noFF_noHO.c3d",
    "c3d.org/sample09/PlugInC3D.c3d",
    "biomechZoo/HC002D/Straight/HC002D06.c3d",
    "biomechZoo/HC030A/Straight/HC030A05.c3d",
    "biomechZoo/HC039A/Straight/HC039A17.c3d",
    "biomechZoo/HC040A/Straight/HC040A14.c3d",
    "BTKData/others/FunctionalWalk.c3d",
    "c3d.org/sample23/Vicon_analysis.c3d",
    "openma-data/plugingait/PiGKadMed_Motion2.c3d",
)

COLS = [v[2] for v in JOINT_VARIABLES]


def ev(side: str, label: str, t: float, rate: float = 100.0) -> Event:
    return Event(label, "Left" if side == "L" else "Right", t, int(round(t * rate)) + 1)


def test_split_counts_and_foot_off() -> None:
    evs = [ev("L", "Foot Strike", 1.0), ev("L", "Foot Off", 1.62), ev("L", "Foot Strike", 2.0),
           ev("L", "Foot Strike", 3.1), ev("L", "Foot Off", 3.7), ev("R", "Foot Strike", 1.5),
           ev("R", "Foot Off", 2.1), ev("L", "Foot Off", 0.6)]
    cyc = split_cycles(evs)
    assert [(c.side, c.index) for c in cyc] == [("L", 1), ("L", 2)]
    assert cyc[0].foot_off_percent == pytest.approx(62.0, abs=1e-9)
    # the foot off at 3.7 s lies after the second cycle: it has none (NaN), none is invented
    assert np.isnan(cyc[1].foot_off_percent)
    assert cyc[1].duration == pytest.approx(1.1, abs=1e-12)
    assert split_cycles(evs, side="R") == ()


def test_duplicated_strike_gives_no_empty_cycle() -> None:
    evs = [ev("L", "Foot Strike", 1.0), ev("L", "Foot Strike", 1.0), ev("L", "Foot Strike", 2.0)]
    assert len(split_cycles(evs)) == 1


@settings(max_examples=60, deadline=None)
@given(
    a=st.floats(-50, 50), b=st.floats(-20, 20),
    start=st.floats(0.0, 2.0), length=st.floats(0.05, 1.5),
)
def test_normalising_a_linear_signal_is_linear_and_keeps_the_endpoints(
    a: float, b: float, start: float, length: float
) -> None:
    times = np.arange(400) / 100.0
    values = np.stack([a + b * times, a - 2 * b * times], axis=1)
    out = time_normalise(values, times, start, start + length)
    assert out.shape == (N_POINTS, 2)
    want_t = start + length * np.linspace(0, 1, N_POINTS)
    np.testing.assert_allclose(out[:, 0], a + b * want_t, atol=1e-9)
    np.testing.assert_allclose(out[:, 1], a - 2 * b * want_t, atol=1e-9)
    np.testing.assert_allclose(out[[0, -1], 0], [a + b * start, a + b * (start + length)],
                               atol=1e-9)
    # equally spaced points of a line: constant differences
    np.testing.assert_allclose(np.diff(out[:, 0]), b * length / 100.0, atol=1e-9)


def test_normalise_on_samples_and_nan() -> None:
    times = np.arange(10.0)
    x = np.arange(10.0)[:, None] ** 2
    x[5] = np.nan
    out = time_normalise(x, times, 0.0, 9.0, n_points=10)  # exactly on the samples
    np.testing.assert_array_equal(np.isnan(out[:, 0]), np.arange(10) == 5)
    np.testing.assert_allclose(out[[0, 4, 6, 9], 0], [0, 16, 36, 81])
    out = time_normalise(x, times, 0.0, 9.0, n_points=19)  # halfway points too
    assert np.isnan(out[[9, 10, 11], 0]).all() and np.isfinite(out[[8, 12], 0]).all()
    with pytest.raises(ValueError, match="times must have shape"):
        time_normalise(x, times[:5], 0.0, 1.0)


def test_several_cycles_at_once() -> None:
    times = np.arange(50) / 10.0
    x = np.sin(times)[:, None]
    both = time_normalise(x, times, np.array([0.3, 1.7]), np.array([1.2, 3.05]))
    assert both.shape == (2, N_POINTS, 1)
    np.testing.assert_allclose(both[1], time_normalise(x, times, 1.7, 3.05), atol=0)


def test_nan_cycle_is_kept_and_flagged(example_c3d: Path) -> None:
    t = read(example_c3d)
    angles = compute_angles(t, "seed")
    cyc = split_cycles(trial_events(t))
    c0 = next(c for c in cyc if c.side == "L")
    i = c0.start_frame - t.first_frame + 30
    angles = dict(angles)
    knee = angles["LKneeAngles"].copy()
    knee[i : i + 3] = np.nan
    angles["LKneeAngles"] = knee
    tab = cycle_table(t, angles, cyc)
    left1 = (tab["side"] == "L") & (tab["cycle"] == 1)
    assert tab["gaps"][left1].all() and not tab["gaps"][~left1].any()
    assert np.isnan(tab["KneeFlexion"][left1]).sum() in (3, 4)
    assert np.isfinite(tab["HipFlexion"][left1]).all()
    summ = summary_table(tab)
    # the mean at those percents uses the other left cycle alone
    assert (summ["n_cycles"][summ["side"] == "L"] == 2).all()
    assert np.isfinite(summ["KneeFlexion_mean"]).all()


def _oracle_curves(path: Path, angles: dict[str, np.ndarray], side: str) -> np.ndarray:
    """Independent: ezc3d event times, np.interp on capture times, per cycle."""
    import ezc3d

    c = ezc3d.c3d(str(path), extract_forceplat_data=False)
    rate = c["header"]["points"]["frame_rate"]
    n = c["data"]["points"].shape[2]
    first = c["header"]["points"]["first_frame"]  # 0-based: capture frame - 1
    ts = (first + np.arange(n)) / rate
    strikes = [e[3] for e in ezc3d_events(path) if e[0] == side and e[1] == "Foot Strike"]
    curves = []
    for t0, t1 in zip(strikes[:-1], strikes[1:], strict=False):
        tq = t0 + (t1 - t0) * np.arange(101) / 100.0
        cols = []
        for label, k, _ in JOINT_VARIABLES:
            cols.append(np.interp(tq, ts, angles[side + label][:, k]))
        curves.append(np.stack(cols, axis=1))
    return np.array(curves).reshape(-1, len(JOINT_VARIABLES))


@pytest.mark.reference
@pytest.mark.parametrize("rel", REAL)
def test_real_cycles_equal_an_independent_interpolation(rel: str) -> None:
    path = shared_file(rel)
    t = read(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        angles = compute_angles(t, "seed", strict=False)
    events = trial_events(t)
    cyc = split_cycles(events)
    tab = cycle_table(t, angles, cyc)
    for side in "LR":
        n_fs = sum(1 for e in events if e.side == side and e.label == "Foot Strike")
        sel = tab["side"] == side
        # cycle count per side equals the events
        assert len(set(tab["cycle"][sel].tolist())) == max(n_fs - 1, 0)
        assert sel.sum() == max(n_fs - 1, 0) * N_POINTS
        if not sel.any():
            continue
        ours = np.stack([tab[c][sel] for c in COLS], axis=1)
        want = _oracle_curves(path, angles, side)
        # NaN in exactly the same places (both ways), equal values elsewhere
        np.testing.assert_array_equal(np.isnan(ours), np.isnan(want))
        ok = np.isfinite(want)
        np.testing.assert_allclose(ours[ok], want[ok], rtol=0, atol=1e-6)
        np.testing.assert_array_equal(tab["percent"][sel],
                                      np.tile(np.arange(101), sel.sum() // 101))


@pytest.mark.reference
def test_events_partly_outside_the_frames_give_the_inside_cycles() -> None:
    t = read(shared_file("biomechZoo/HC040A/Straight/HC040A14.c3d"))
    cyc = split_cycles(trial_events(t))
    assert {(c.side, c.start_frame, c.end_frame) for c in cyc} == {
        ("L", 226, 302), ("L", 302, 380), ("R", 263, 339)}
    for c in cyc:
        assert t.first_frame <= c.start_frame and c.end_frame <= t.first_frame + t.n_frames - 1


def test_summary_against_pandas(example_c3d: Path) -> None:
    pd = pytest.importorskip("pandas")
    t = read(example_c3d)
    tab = cycle_table(t, compute_angles(t, "seed"), split_cycles(trial_events(t)))
    two = concat_tables([tab, tab | {"trial": np.full(len(tab["trial"]), "copy", dtype=object)}])
    summ = summary_table(two)
    df = pd.DataFrame({k: v for k, v in two.items()})
    g = df.groupby(["side", "percent"])
    for col in ("HipFlexion", "KneeFlexion", "AnkleRotation"):
        np.testing.assert_allclose(summ[f"{col}_mean"], g[col].mean().to_numpy(), atol=1e-12)
        np.testing.assert_allclose(summ[f"{col}_sd"], g[col].std(ddof=1).to_numpy(), atol=1e-12)
    assert (summ["n_cycles"] == 4).all()
    fo = df[df.percent == 0].groupby("side")["foot_off"]
    np.testing.assert_allclose(summ["foot_off_mean"][::101], fo.mean().to_numpy(), atol=1e-12)


def test_foot_off_percent_from_event_times(example_c3d: Path) -> None:
    t = read(example_c3d)
    evs = trial_events(t)
    tab = cycle_table(t, compute_angles(t, "seed"), split_cycles(evs))
    for side in "LR":
        fs = [e.time for e in evs if e.side == side and e.label == "Foot Strike"]
        fo = [e.time for e in evs if e.side == side and e.label == "Foot Off"]
        want = [100 * (next(x for x in fo if a < x < b) - a) / (b - a)
                for a, b in zip(fs[:-1], fs[1:], strict=False)]
        got = tab["foot_off"][(tab["side"] == side) & (tab["percent"] == 0)]
        np.testing.assert_allclose(got, want, atol=1e-9)


# -- CLI -----------------------------------------------------------------------------------


def test_cli_cycles_csv_and_summary(tmp_path: Path, example_c3d: Path) -> None:
    import csv

    out = tmp_path / "cycles.csv"
    assert main(["cycles", str(example_c3d), "-o", str(out), "--summary"]) == 0
    with open(out) as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:12] == ["side", "cycle", "percent", *COLS]
    assert len(rows) == 1 + 4 * 101
    summ = tmp_path / "cycles_summary.csv"
    header = summ.read_text().splitlines()[0].split(",")
    assert header[:5] == ["side", "percent", "n_cycles", "HipFlexion_mean", "HipFlexion_sd"]


def test_cli_cycles_parquet_nexus(tmp_path: Path, example_c3d: Path) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    out = tmp_path / "c.parquet"
    s = tmp_path / "s.parquet"
    assert main(["cycles", str(example_c3d), "-o", str(out), "--definition", "nexus",
                 "--summary", str(s)]) == 0
    tab = pq.read_table(out)
    assert tab.column_names[:16] == ["side", "cycle", "percent", *COLS, "PelvisTilt",
                                     "PelvisObliquity", "PelvisRotation", "FootProgressRotation"]
    assert tab.num_rows == 404 and pq.read_table(s).num_rows == 202


def test_cli_cycles_detected_and_from_csv(tmp_path: Path, example_c3d: Path) -> None:
    evfile = tmp_path / "ev.csv"
    assert main(["events", str(example_c3d), "--detect", "-o", str(evfile)]) == 0
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert main(["cycles", str(example_c3d), "-o", str(a), "--detect-events"]) == 0
    assert main(["cycles", str(example_c3d), "-o", str(b), "--events", str(evfile)]) == 0
    assert a.read_text() == b.read_text()


def test_cli_cycles_errors(
    tmp_path: Path, example_c3d: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cycles.txt"
    assert main(["cycles", str(example_c3d), "-o", str(out)]) == 2  # usage error
    assert "unsupported output type '.txt'" in capsys.readouterr().err and not out.exists()
    ev = tmp_path / "ev.csv"
    ev.write_text("side,event,frame\nL,FS,300\n")
    keep = tmp_path / "keep.csv"
    keep.write_text("old")
    assert main(["cycles", str(example_c3d), "-o", str(keep), "--events", str(ev)]) == 1
    err = capsys.readouterr().err
    assert "no complete gait cycle" in err and err.count("\n") == 1
    assert keep.read_text() == "old"


def test_cli_events_columns(example_c3d: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["events", str(example_c3d)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "side,event,frame,time" and len(lines) == 14
    assert lines[2].startswith("R,Foot Strike,290,2.89")


@pytest.mark.reference
def test_cli_events_all_lists_outside_events(capsys: pytest.CaptureFixture[str]) -> None:
    path = shared_file("biomechZoo/HC040A/Straight/HC040A14.c3d")
    assert main(["events", str(path)]) == 0
    assert len(capsys.readouterr().out.splitlines()) == 1 + 10
    assert main(["events", str(path), "--all"]) == 0
    assert len(capsys.readouterr().out.splitlines()) == 1 + 24
