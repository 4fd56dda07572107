"""``kinetics`` with the preprocessing options (issue 14): --fill-gaps, --filter and the
force-plate filter (--filter-forces), against an independent computation."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import shared_file

from gaitangles.io import read_trial
from gaitangles.kinetics import KineticsWarning, compute_kinetics, kinetic_columns
from gaitangles.preprocess.filters import (
    FilterSpecError,
    filter_force_plates,
    force_plate_channels,
)

SMALL = "gaitalytics/test_small.c3d"


def _run(*args: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gaitangles", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def _reference(cutoff: float, markers: str | None = None) -> dict[str, np.ndarray]:
    """The kinetics of SMALL with its plate channels filtered by scipy.signal.filtfilt
    (transfer-function form, an implementation separate from ours) and, with ``markers``
    (a filter spec), every labelled point filtered as the command does on a trial that
    keeps Nexus's bones (the bones drive the kinetics, so they are smoothed too)."""
    from scipy.signal import butter, filtfilt

    t = read_trial(shared_file(SMALL), analogs=True)
    assert t.analogs is not None
    a = np.array(t.analogs)
    chans = sorted({c - 1 for p in t.force_plates for c in p.channels})
    b, den = butter(2, cutoff / (t.analog_rate / 2.0))
    a[:, chans] = filtfilt(b, den, a[:, chans], axis=0)
    if markers is not None:
        from gaitangles.preprocess import filter_trial, parse_filter

        t = filter_trial(t, parse_filter(markers),
                         labels=[k for k in t.markers if not k.startswith("*")])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", KineticsWarning)
        return compute_kinetics(t.with_changes(analogs=a)).columns()


def _table(path: Path) -> pd.DataFrame:
    return pd.read_csv(path)


def _assert_matches(df: pd.DataFrame, ref: dict[str, np.ndarray]) -> None:
    for col in kinetic_columns():
        got, want = df[col].to_numpy(dtype=float), ref[col]
        np.testing.assert_array_equal(np.isnan(got), np.isnan(want), err_msg=col)
        ok = np.isfinite(want)
        scale = max(float(np.abs(want[ok]).max(initial=0.0)), 1e-3)
        np.testing.assert_allclose(got[ok], want[ok], rtol=1e-6, atol=1e-6 * scale,
                                   err_msg=col)


@pytest.mark.reference
def test_kinetics_butterworth_filters_the_plates_like_filtfilt(tmp_path: Path) -> None:
    out = tmp_path / "k6.csv"
    p = _run("kinetics", shared_file(SMALL), "--filter", "butterworth:6", "-o", out)
    assert p.returncode == 0, p.stderr
    df = _table(out)
    _assert_matches(df, _reference(6.0, "butterworth:6"))
    # the filter did something: the unfiltered GRF differs by newtons per kg
    plain = tmp_path / "k.csv"
    assert _run("kinetics", shared_file(SMALL), "-o", plain).returncode == 0
    a = _table(plain)["RGroundReactionForceZ"].to_numpy()
    b = df["RGroundReactionForceZ"].to_numpy()
    both = np.isfinite(a) & np.isfinite(b)
    assert np.abs(a[both] - b[both]).max() > 0.05


@pytest.mark.reference
def test_filter_forces_gives_its_own_cutoff(tmp_path: Path) -> None:
    out = tmp_path / "k.csv"
    p = _run("kinetics", shared_file(SMALL), "--filter", "woltring:10",
             "--filter-forces", "butterworth:20", "--fill-gaps", 10, "-o", out)
    assert p.returncode == 0, p.stderr
    _assert_matches(_table(out), _reference(20.0, "woltring:10"))
    assert "smooths the markers only" not in p.stderr


@pytest.mark.reference
def test_woltring_alone_leaves_the_forces_and_says_so(tmp_path: Path) -> None:
    out = tmp_path / "k.csv"
    p = _run("kinetics", shared_file(SMALL), "--filter", "woltring:10", "-o", out)
    assert p.returncode == 0, p.stderr
    assert "--filter woltring:10 smooths the markers only" in p.stderr
    t = read_trial(shared_file(SMALL), analogs=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", KineticsWarning)
        ref = compute_kinetics(t).columns()
    # the forces are not filtered: the GRF is the unfiltered one
    got = _table(out)["LGroundReactionForceZ"].to_numpy()
    np.testing.assert_allclose(got, ref["LGroundReactionForceZ"], rtol=1e-7, atol=1e-7)


@pytest.mark.reference
def test_cutoff_above_nyquist_is_refused_in_one_line(tmp_path: Path) -> None:
    out = tmp_path / "k.csv"
    p = _run("kinetics", shared_file(SMALL), "--filter-forces", "butterworth:600", "-o", out)
    assert p.returncode == 2 and p.stderr.count("\n") == 1, p.stderr
    assert "Nyquist frequency 500 Hz of the 1000 Hz analog channels" in p.stderr
    assert not out.exists()
    p = _run("kinetics", shared_file(SMALL), "--filter", "butterworth:60", "-o", out)
    assert p.returncode == 2 and p.stderr.count("\n") == 1, p.stderr
    assert "Nyquist frequency 50 Hz of the 100 Hz trial" in p.stderr
    assert not out.exists()
    p = _run("kinetics", shared_file(SMALL), "--filter-forces", "woltring:3")
    assert p.returncode == 2 and "the forces take butterworth:HZ" in p.stderr


@pytest.mark.reference
def test_filter_force_plates_keeps_other_channels_and_saturation() -> None:
    t = read_trial(shared_file(SMALL), analogs=True)
    assert t.analogs is not None
    chans = force_plate_channels(t)
    others = [c for c in range(t.analogs.shape[1]) if c not in chans]
    f = filter_force_plates(t, 10.0)
    assert f.analogs is not None and t.analogs is not None
    np.testing.assert_array_equal(f.analogs[:, others], t.analogs[:, others])
    assert not np.allclose(f.analogs[:, chans], t.analogs[:, chans])
    # a clipped Fz channel: still found saturated after the filter, frames left empty
    a = np.array(t.analogs)
    fz = 8  # Force.Fz2 (plate 2, the left foot), 0-based
    assert t.analog_limits is not None
    a[1200:1210, fz] = t.analog_limits[fz, 0]  # the converter's lower rail
    clipped = filter_force_plates(t.with_changes(analogs=a), 10.0)
    with pytest.warns(KineticsWarning, match=r"force plate 2 saturates on frames"):
        r = compute_kinetics(clipped)
    assert np.isnan(r.outputs["LGroundReactionForce"][120]).all()
    with pytest.raises(FilterSpecError, match="analog channels"):
        filter_force_plates(t, 500.0)


def test_fill_report_on_kinetics_needs_fill_gaps(tmp_path: Path) -> None:
    p = _run("kinetics", "--example", "--fill-report", tmp_path / "r.csv")
    assert p.returncode == 2 and "--fill-report needs --fill-gaps" in p.stderr


# ---------------------------------------------------------------- kinetics -o OUT.mot

def _mot_header(path: Path) -> list[str]:
    lines = path.read_text().splitlines()
    return lines[: lines.index("endheader") + 1]


@pytest.mark.reference
def test_kinetics_mot_read_back_by_an_independent_parser(tmp_path: Path) -> None:
    out = tmp_path / "k.mot"
    p = _run("kinetics", shared_file(SMALL), "-o", out)
    assert p.returncode == 0, p.stderr
    head = _mot_header(out)
    assert head[1:5] == ["version=1", "nRows=337", "nColumns=55", "inDegrees=no"]
    meta = dict(line.split("=", 1) for line in head[5:-1])
    assert "N.mm/kg" in meta["units"] and "W/kg" in meta["units"]
    df = pd.read_csv(out, sep="\t", skiprows=len(head))
    assert list(df.columns) == ["time"] + kinetic_columns() and df.shape == (337, 55)
    t = read_trial(shared_file(SMALL), analogs=True)
    np.testing.assert_allclose(df["time"].to_numpy(), np.round(t.times, 9),
                               atol=1e-6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", KineticsWarning)
        ref = compute_kinetics(t).columns()
    for col in kinetic_columns():
        got = df[col].to_numpy(dtype=float)
        np.testing.assert_array_equal(np.isnan(got), np.isnan(ref[col]), err_msg=col)
        # %.6f cells, and the CLI's process against this one: the GCV search stops within
        # its tolerance, which can move an output by ~1e-6 of its range between processes
        # (tests/test_batch_kinetics.py)
        span = float(np.nanmax(ref[col]) - np.nanmin(ref[col])) if np.isfinite(
            ref[col]).any() else 0.0
        np.testing.assert_allclose(got, ref[col], atol=1e-6 + 1e-6 * span, err_msg=col)


def test_kinetics_mot_with_opensim_when_installed(tmp_path: Path, monkeypatch) -> None:
    # optional (opensim is not in the test extra): not a reference test, so its skip is
    # not turned into a failure when the reference data are required
    monkeypatch.chdir(tmp_path)  # OpenSim writes opensim.log into the current folder
    osim = pytest.importorskip("opensim")
    out = tmp_path / "k.mot"
    p = _run("kinetics", shared_file(SMALL), "-o", out)
    assert p.returncode == 0, p.stderr
    table = osim.TimeSeriesTable(str(out))
    assert table.getNumRows() == 337
    assert list(table.getColumnLabels()) == kinetic_columns()
    assert table.getTableMetaDataAsString("inDegrees") == "no"
    assert "N/kg" in table.getTableMetaDataAsString("units")
    df = pd.read_csv(out, sep="\t", skiprows=len(_mot_header(out)))
    for col in ("LKneeMomentX", "RGroundReactionForceZ", "LHipPower"):
        np.testing.assert_allclose(table.getDependentColumn(col).to_numpy(),
                                   df[col].to_numpy(dtype=float), atol=1e-9)
    assert not osim.Storage(str(out)).isInDegrees()


def test_batch_filters_the_forces_as_the_kinetics_command(tmp_path: Path) -> None:
    """``batch --kinetics --filter butterworth:HZ`` filters the force plates' channels
    too, so its kinetics table equals ``gaitangles kinetics --filter butterworth:HZ``
    (one archive, one answer); a Woltring filter leaves the forces and says so."""
    import shutil

    from gaitangles.batch import run_batch

    archive = tmp_path / "archive"
    archive.mkdir()
    shutil.copy(shared_file(SMALL), archive / "trial.c3d")
    single = tmp_path / "single.csv"
    done = _run("kinetics", archive / "trial.c3d", "--filter", "butterworth:6", "-o", single)
    assert done.returncode == 0, done.stderr
    want = pd.read_csv(single)
    unfiltered = tmp_path / "raw.csv"
    assert _run("kinetics", archive / "trial.c3d", "-o", unfiltered).returncode == 0
    raw = pd.read_csv(unfiltered)

    out = tmp_path / "ds"
    run_batch([archive], out, workers=1, kinetics=True, filter_spec="butterworth:6")
    got = pd.concat([pd.read_parquet(p) for p in sorted((out / "kinetics").glob("*.parquet"))])
    got = got.sort_values("frame").reset_index(drop=True)
    assert list(got["frame"]) == list(want["frame"])
    for col in ("LGroundReactionForceZ", "RAnkleMomentX", "LHipPower"):
        np.testing.assert_allclose(got[col], want[col], rtol=1e-6, atol=1e-9,
                                   equal_nan=True, err_msg=col)
    # the filter does act on the forces: the unfiltered GRF differs
    diff = np.nanmax(np.abs(raw["LGroundReactionForceZ"] - want["LGroundReactionForceZ"]))
    assert diff > 1e-3

    out2 = tmp_path / "ds2"
    res = run_batch([archive], out2, workers=1, kinetics=True, filter_spec="woltring:1")
    said = " ".join(w for o in res.outcomes for w in o.warnings)
    assert "force plates are not filtered" in said
