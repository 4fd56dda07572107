"""Gap filling, filtering, the fill command, OpenSim files (issue 14)."""

from __future__ import annotations

import numpy as np
import pytest
import validation_fill
from conftest import REPO, shared_file

from gaitangles.cli import main
from gaitangles.io import read_trial
from gaitangles.preprocess import fill as fillmod
from gaitangles.preprocess import woltring
from gaitangles.preprocess.fill import fill_markers, find_gaps, pattern_fill
from gaitangles.preprocess.filters import (
    FilterSpec,
    FilterSpecError,
    butterworth,
    filter_markers,
    parse_filter,
)


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


# ---------------------------------------------------------------- gaps and methods (synthetic)

def test_find_gaps():
    v = np.array([0, 1, 1, 0, 0, 1, 0], dtype=bool)
    assert find_gaps(v) == [(0, 1), (3, 5), (6, 7)]
    assert find_gaps(np.ones(4, dtype=bool)) == []


def _rot(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def test_rigid_fill_is_exact_for_a_rigid_cluster():
    n = 200
    t = np.arange(n) / 100.0
    local = {"LASI": [120, 0, 0], "RASI": [-120, 0, 0], "LPSI": [50, -150, 10],
             "RPSI": [-50, -150, 10], "SACR": [0, -160, 0]}
    markers = {}
    for k, p in local.items():
        pts = np.stack([_rot(0.4 * np.sin(2 * np.pi * ti)) @ np.asarray(p, float)
                        + [1000 * ti, 30 * np.sin(ti * 9), 900] for ti in t])
        markers[k] = pts
    truth = markers["LASI"].copy()
    markers["LASI"] = truth.copy()
    markers["LASI"][80:120] = np.nan
    # a 40-frame rigid pelvis fill is warned about (the measured rule, tested in
    # test_fill_safety.py); this cluster is exactly rigid, so the fill is exact
    out, rep = fill_markers(markers, rate=100, max_gap=50, method="rigid", labels=["LASI"],
                            warn=False)
    assert rep[0].method == "rigid" and len(rep[0].donors) >= 3
    np.testing.assert_allclose(out["LASI"], truth, atol=1e-8)


def test_pattern_fill_is_nexus_formula():
    # F(t) = V_F(t) + D(t) - V_D(t): a donor moving like the target plus a linear drift
    n = 50
    t = np.arange(n, dtype=float)[:, None]
    donor = np.hstack([np.sin(t / 5) * 40, np.cos(t / 7) * 30, t])
    target = donor + np.array([10.0, -5, 3]) + 0.2 * t
    gapped = target.copy()
    gapped[20:30] = np.nan
    filled = pattern_fill(gapped, donor, 20, 30)
    np.testing.assert_allclose(filled, target[20:30], atol=1e-12)


def test_max_gap_and_no_donor_stay_missing():
    n = 100
    x = np.column_stack([np.linspace(0, 1000, n), np.zeros(n), np.full(n, 900.0)])
    m = {"LTHI": x.copy()}
    m["LTHI"][40:70] = np.nan
    out, rep = fill_markers(m, rate=100, max_gap=20)
    assert not rep[0].filled and "longer than max_gap=20" in rep[0].reason
    assert np.isnan(out["LTHI"][40:70]).all()
    out, rep = fill_markers(m, rate=100, max_gap=40, method="pattern")
    assert not rep[0].filled and "no donor" in rep[0].reason
    out, rep = fill_markers(m, rate=100, max_gap=40, method="rigid")
    assert not rep[0].filled and "rigid" in rep[0].reason


def test_segment_all_missing_is_reported():
    n = 120
    base = np.column_stack([np.linspace(0, 1200, n), np.zeros(n), np.full(n, 900.0)])
    m = {k: base + off for k, off in (("LASI", [0, 100, 0]), ("RASI", [0, -100, 0]),
                                         ("LPSI", [-150, 50, 0]), ("RPSI", [-150, -50, 0]))}
    for k in m:
        m[k] = m[k].copy()
        m[k][50:70] = np.nan
    _, rep = fill_markers(m, rate=100, max_gap=30, method="rigid", labels=["LASI"])
    assert not rep[0].filled
    assert "every other marker of its segment" in rep[0].reason


def test_filled_gaps_never_feed_other_gaps():
    n = 100
    x = np.column_stack([np.linspace(0, 1, n) ** 2 * 1000, np.zeros(n), np.zeros(n) + 5])
    m = {"LTOE": x.copy(), "LHEE": x.copy() + 100}
    m["LTOE"][30:35] = np.nan
    m["LHEE"][30:35] = np.nan
    a, _ = fill_markers(m, rate=100, labels=["LTOE", "LHEE"])
    b, _ = fill_markers(m, rate=100, labels=["LHEE", "LTOE"])
    np.testing.assert_array_equal(a["LTOE"], b["LTOE"])


# ---------------------------------------------------------------- acceptance on real trials

REAL = ("gaitalytics/test_small.c3d", "BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d")


@pytest.mark.reference
def test_spline_5_frame_gaps_within_0_2_mm():
    errs = []
    for rel in REAL:
        t = read_trial(shared_file(rel))
        m = {k: np.asarray(v) for k, v in t.markers.items()}
        for lab in ("LASI", "RTHI", "LKNE", "RTIB", "LANK", "RHEE", "LTOE"):
            if lab in m:
                errs += [e for e, _ in validation_fill.gap_errors(m, t.rate, lab, 5, "spline")]
    assert len(errs) > 40
    assert np.sqrt(np.mean(np.square(errs))) <= 0.2


@pytest.mark.reference
@pytest.mark.parametrize("length", [5, 10])
def test_auto_with_rigid_set_within_1_mm(length):
    t = read_trial(shared_file("BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d"))
    m = {k: np.asarray(v) for k, v in t.markers.items()}
    errs = []
    for lab in ("LASI", "RPSI", "LFHD", "RBHD"):
        errs += [e for e, ok in validation_fill.gap_errors(m, t.rate, lab, length, "auto")
                 if ok]
    assert len(errs) > 20
    assert np.sqrt(np.mean(np.square(errs))) <= 1.0


@pytest.mark.reference
def test_auto_10_frame_gaps_on_the_30_angles_within_0_5_deg():
    rms, _, count = validation_fill.angle_effect(
        REPO.parent / "shared" / "data" if (REPO.parent / "shared").exists()
        else shared_file("gaitalytics/test_small.c3d").parents[1],
        10, step=61, trials=("gaitalytics/test_small.c3d",),
    )
    if count == 0:
        pytest.skip("the model could not run on the trial")
    assert rms <= 0.5


@pytest.mark.reference
def test_auto_20_frame_gaps_with_rigid_set_on_the_30_angles_within_0_5_deg():
    path = shared_file("BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d")
    rms, _, count = validation_fill.angle_effect(
        path.parents[2], 20, trials=("BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d",),
        rigid_only=True,
    )
    assert count >= 10
    assert rms <= 0.5


# ---------------------------------------------------------------- filters

def _kernel_smoother(y, p):
    """Independent reference: the RKHS (kernel) form of the same natural quintic spline."""
    n = len(y)
    x = np.arange(n, dtype=float)
    s, t = np.minimum.outer(x, x), np.maximum.outer(x, x)
    a = t - s
    k = (a**2 * s**3 / 3 + a * s**4 / 2 + s**5 / 5) / 4
    tt = np.vander(x, 3, increasing=True)
    big = np.block([[k + p * np.eye(n), tt], [tt.T, np.zeros((3, 3))]])
    inv = np.linalg.inv(big)
    h = np.hstack([k, tt]) @ inv[:, :n]
    return h @ y, np.trace(h)


@pytest.mark.parametrize("p", [1e-1, 1.0, 1e2, 1e4])
def test_woltring_spline_matches_the_kernel_form(rng, p):
    y = np.sin(np.arange(70) / 6.0) * 40 + rng.normal(0, 1, 70)
    ref, tr = _kernel_smoother(y, p)
    np.testing.assert_allclose(woltring.smooth(y, p), ref, atol=1e-6 * 40)
    assert woltring.influence_trace(70, np.log10(p)) == pytest.approx(tr, rel=1e-7)


def test_woltring_trace_extension_beyond_exact_length():
    n = woltring.EXACT_TRACE_N + 250
    b, c, g = woltring.smoothing_matrices(n)
    from scipy.linalg import solveh_banded

    bd = b.toarray()
    exact = float(np.einsum("ij,ji->i", bd, solveh_banded(c + 10**1.5 * g, bd.T)).sum())
    assert woltring.influence_trace(n, 1.5) == pytest.approx(exact, rel=1e-9)


def test_woltring_mse_mode_minimises_the_criterion_of_the_reference(rng):
    n = 60
    truth = np.sin(np.arange(n) / 8.0) * 30
    y = (truth + rng.normal(0, 2.0, n))[:, None]
    out, logp = woltring.woltring_mse(y, 4.0)
    grid = np.round(np.arange(logp - 1, logp + 1.001, 0.01), 4)

    def crit(lp):
        f, tr = _kernel_smoother(y[:, 0], 10.0**lp)
        return np.mean((f - y[:, 0]) ** 2) - 4.0 + 2 * 4.0 * tr / n

    best = min(grid, key=crit)
    assert abs(best - logp) <= 0.02
    assert np.sqrt(np.mean((out[:, 0] - truth) ** 2)) < 2.0  # smoothing reduced the noise


@pytest.mark.parametrize("f", [1.0, 3.0, 6.0, 10.0, 20.0])
def test_butterworth_is_zero_lag_4th_order(f):
    # independent reference: the bilinear Butterworth magnitude |H|^2 of the double pass
    rate, fc = 100.0, 6.0
    t = np.arange(4000) / rate
    x = np.sin(2 * np.pi * f * t)[:, None]
    y = butterworth(x, fc, rate)[1000:-1000, 0]
    gain = np.sqrt(2 * np.mean(y**2))
    ratio = np.tan(np.pi * f / rate) / np.tan(np.pi * fc / rate)
    assert gain == pytest.approx(1 / (1 + ratio**4), rel=2e-3, abs=1e-4)
    lag = np.argmax(np.correlate(y, x[1000:-1000, 0], "full")) - (len(y) - 1)
    assert lag == 0


def test_filter_spec_errors():
    assert parse_filter("woltring:10") == FilterSpec("woltring", 10.0)
    for bad in ("woltring", "gauss:3", "butterworth:-1", "butterworth:x"):
        with pytest.raises(FilterSpecError):
            parse_filter(bad)
    with pytest.raises(FilterSpecError, match="Nyquist"):
        FilterSpec("butterworth", 60).check_rate(100)


def test_filter_keeps_gaps_and_short_runs():
    n = 50
    x = np.column_stack([np.arange(n, dtype=float)] * 3)
    x[20:23] = np.nan
    x[45:] = np.nan
    out = filter_markers({"LTOE": x}, FilterSpec("woltring", 1.0), rate=100)
    assert np.isnan(out["LTOE"][20:23]).all() and np.isnan(out["LTOE"][45:]).all()
    # a line is kept (it is in the spline's null space); the MSE criterion of a line falls
    # with p up to the grid's cap 1e8, where the banded Cholesky keeps ~1e-4 mm
    np.testing.assert_allclose(out["LTOE"][:20], x[:20], atol=1e-3)


@pytest.mark.reference
def test_sample03_filters_approach_vicons_processing():
    shared = shared_file("c3d.org/sample03/gait-raw.c3d").parents[2]
    raw_rms, _ = validation_fill.sample03(shared, None)
    w_rms, _ = validation_fill.sample03(shared, FilterSpec("woltring", 50))
    b_rms, _ = validation_fill.sample03(shared, FilterSpec("butterworth", 6))
    assert raw_rms > 3.0
    assert w_rms < 0.5  # Woltring MSE 50 mm^2 comes within 0.5 mm RMS of gait-pig
    assert b_rms < raw_rms


# ---------------------------------------------------------------- the command

@pytest.mark.reference
def test_fill_c3d_is_a_byte_copy_with_filled_samples(tmp_path, capsys):
    import ezc3d

    src = shared_file("c3d.org/sample03/gait-raw.c3d")
    out = tmp_path / "filled.c3d"
    report = tmp_path / "report.csv"
    code, _, err = run(["fill", src, "-o", out, "--max-gap", 10, "--fill-report", report],
                       capsys)
    assert code == 0, err
    assert "gaps filled" in err
    a, b = ezc3d.c3d(str(src)), ezc3d.c3d(str(out))
    raw_a, raw_b = src.read_bytes(), out.read_bytes()
    assert len(raw_a) == len(raw_b)
    start = (a["header"]["points"]["first_frame"] * 0 + raw_a[0] - 1) * 512
    data = (int(a["parameters"]["POINT"]["DATA_START"]["value"][0]) - 1) * 512
    assert raw_a[:data] == raw_b[:data] and start < data  # header and parameters
    ra = a["data"]["meta_points"]["residuals"][0]
    rb = b["data"]["meta_points"]["residuals"][0]
    was, now = ra >= 0, rb >= 0
    assert (now & ~was).any()
    assert not (was & ~now).any()
    np.testing.assert_array_equal(a["data"]["points"][:3][:, was], b["data"]["points"][:3][:, was])
    np.testing.assert_array_equal(ra[was], rb[was])
    assert np.all(rb[now & ~was] == 0)  # filled samples: residual 0
    np.testing.assert_array_equal(a["data"]["analogs"], b["data"]["analogs"])
    rows = report.read_text().splitlines()
    assert rows[0] == ("marker,first_frame,last_frame,frames,method,donors,reason,"
                       "expected_rms_mm")
    methods = (",spline,", ",rigid,", ",pattern,", ",rigid+spline,")
    assert sum(1 for r in rows[1:] if any(m in r for m in methods)) \
        == int(err.split(" of ")[0].rsplit(" ", 1)[-1])


@pytest.mark.reference
def test_fill_refuses_nyquist_and_input(tmp_path, capsys):
    src = shared_file("c3d.org/sample03/gait-raw.c3d")
    out = tmp_path / "x.c3d"
    code, _, err = run(["fill", src, "-o", out, "--filter", "butterworth:30"], capsys)
    assert code == 2 and "Nyquist frequency 25 Hz" in err and not out.exists()
    code, _, err = run(["fill", src, "-o", src], capsys)
    assert code == 2 and "is the input file" in err
    with pytest.raises(SystemExit) as exc:  # argparse: a usage error
        run(["fill", src, "-o", out, "--filter", "gauss:3"], capsys)
    assert exc.value.code == 2 and "woltring:MSE" in capsys.readouterr().err


@pytest.mark.reference
def test_fill_report_needs_fill_gaps(tmp_path, capsys):
    src = shared_file("gaitalytics/test_small.c3d")
    code, _, err = run(["angles", src, "--fill-report", tmp_path / "r.csv"], capsys)
    assert code == 2 and "--fill-report needs --fill-gaps" in err


@pytest.mark.reference
def test_angles_with_fill_and_filter_options(tmp_path, capsys):
    src = shared_file("gaitalytics/test_small.c3d")
    out = tmp_path / "a.mot"
    code, _, err = run(["angles", src, "--fill-gaps", 10, "--filter", "butterworth:6",
                        "--definition", "nexus", "-o", out], capsys)
    assert code == 0, err
    lines = out.read_text().splitlines()
    assert lines[1:6] == ["version=1", "nRows=337", "nColumns=31", "inDegrees=yes",
                          "endheader"]
    # independent parser: pandas reads the table after the header
    import pandas as pd

    df = pd.read_csv(out, sep="\t", skiprows=6)
    assert list(df.columns)[0] == "time" and df.shape == (337, 31)
    np.testing.assert_allclose(df["time"].to_numpy(), np.arange(337) / 100.0, atol=1e-6)


def test_trc_round_trip_and_independent_parse(tmp_path):
    import pandas as pd

    from gaitangles.io.opensim import write_trc

    rng = np.random.default_rng(3)
    m = {"LASI": rng.normal(0, 500, (40, 3)), "LHJC": rng.normal(0, 500, (40, 3))}
    m["LASI"][5] = np.nan
    p = tmp_path / "w.trc"
    write_trc(p, m, rate=120.0, first_frame=11)
    back = read_trial(p)
    assert back.rate == 120.0 and back.first_frame == 11 and back.fmt == "trc"
    for k in m:
        np.testing.assert_allclose(back.markers[k], m[k], atol=1e-6)
    lines = p.read_text().splitlines()
    assert lines[0].startswith("PathFileType\t4\t(X/Y/Z)")
    head = dict(zip(lines[1].split("\t"), lines[2].split("\t"), strict=True))
    assert head["Units"] == "mm" and head["NumMarkers"] == "2" and head["NumFrames"] == "40"
    df = pd.read_csv(p, sep="\t", skiprows=5, header=None)
    assert df.shape == (40, 8)
    np.testing.assert_allclose(df.iloc[:, 5:8].to_numpy(), m["LHJC"], atol=1e-6)
    assert df.iloc[:, 0].tolist() == list(range(11, 51))


def test_opensim_adapters_when_installed(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # OpenSim writes opensim.log into the current folder
    osim = pytest.importorskip("opensim")
    from gaitangles.io.opensim import write_mot, write_trc

    rng = np.random.default_rng(5)
    m = {"LASI": rng.normal(0, 500, (30, 3)), "LHJC": rng.normal(0, 500, (30, 3))}
    m["LHJC"][4] = np.nan
    p = tmp_path / "w.trc"
    write_trc(p, m, rate=100.0, first_frame=7)
    table = osim.TimeSeriesTableVec3(str(p))
    assert table.getNumRows() == 30 and list(table.getColumnLabels()) == ["LASI", "LHJC"]
    assert table.getTableMetaDataAsString("Units") == "mm"
    v = table.getRowAtIndex(2)[0]
    np.testing.assert_allclose([v[0], v[1], v[2]], m["LASI"][2], atol=1e-5)
    assert np.isnan(table.getRowAtIndex(4)[1][0])
    q = tmp_path / "a.mot"
    cols = {"time": np.arange(30) / 100.0, "LKneeFlexion": rng.normal(0, 20, 30)}
    write_mot(q, cols)
    sto = osim.TimeSeriesTable(str(q))
    assert sto.getNumRows() == 30 and list(sto.getColumnLabels()) == ["LKneeFlexion"]
    assert sto.getTableMetaDataAsString("inDegrees") == "yes"
    np.testing.assert_allclose(sto.getDependentColumn("LKneeFlexion").to_numpy(),
                               cols["LKneeFlexion"], atol=1e-6)
    assert osim.Storage(str(q)).isInDegrees()
    capsys.readouterr()


def test_clusters_cover_the_plugin_gait_segments():
    for seg in ("pelvis", "Lthigh", "Rshank", "Lfoot"):
        assert seg in fillmod.CLUSTERS


@pytest.mark.reference
def test_batch_fill_and_filter_options(tmp_path):
    import pandas as pd

    from gaitangles.batch import run_batch

    src = shared_file("c3d.org/sample03/gait-pig.c3d")
    plain = run_batch([src], tmp_path / "plain", workers=1, definition="nexus")
    assert not plain.failed
    bad = run_batch([src], tmp_path / "bad", workers=1, definition="nexus",
                    filter_spec="butterworth:30")
    (fail,) = bad.failed
    assert "Nyquist frequency 25 Hz" in fail.message
    errors = (tmp_path / "bad" / "errors.csv").read_text()
    assert "Nyquist" in errors and len(errors.splitlines()) == 2
    done = run_batch([src], tmp_path / "f", workers=1, definition="nexus",
                     fill_gaps=10, filter_spec="butterworth:6")
    assert not done.failed
    a = pd.read_parquet(tmp_path / "plain" / "frames")
    b = pd.read_parquet(tmp_path / "f" / "frames")
    assert a.shape == b.shape
    assert not np.allclose(a["LKneeFlexion"], b["LKneeFlexion"], equal_nan=True)


def test_pattern_donor_missing_is_reported():
    n = 100
    t = np.arange(n, dtype=float)[:, None]
    base = np.hstack([t * 10, np.sin(t / 5) * 20, np.full_like(t, 900.0)])
    m = {"LHEE": base.copy(), "LTOE": base + [150.0, 0, 0], "LANK": base + [20.0, 50, 80]}
    for k in m:
        m[k][40:50] = np.nan  # the whole foot is lost over the same frames
    _, rep = fill_markers(m, rate=100, max_gap=20, method="pattern", labels=["LHEE"])
    assert not rep[0].filled
    assert "missing there too" in rep[0].reason and "LTOE" in rep[0].reason
    line = rep[0].line()
    assert line.startswith("not filled LHEE frames 41-50 (10): pattern: no donor")
