"""``report --kinetics``: the kinetics page (moments, powers, ground reaction) against the
cycle table of ``cycles --kinetics``, its HTML/PDF/PNG pages and its bad input."""

from __future__ import annotations

import dataclasses
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_file
from test_report import assert_report_picture

from gaitangles.cli import main
from gaitangles.io import read_trial
from gaitangles.kinetics import KineticsWarning, NoForcePlatesError, parse_plates
from gaitangles.plotting import KINETIC_PANELS, SIDE_COLOURS, plot_kinetics
from gaitangles.report import kinematics_data

SMALL = "gaitalytics/test_small.c3d"


def _panel_axes(fig):  # type: ignore[no-untyped-def]
    """``{column: Axes}`` of a kinetics page, every row shown (row-major subplots)."""
    out = {}
    axes = iter(fig.axes)
    for panels in KINETIC_PANELS.values():
        for p in panels:
            a = next(axes)
            if p is not None:
                out[p[0]] = a
    return out


def _side_line(ax, side: str) -> np.ndarray | None:  # type: ignore[no-untyped-def]
    lines = [ln for ln in ax.get_lines() if ln.get_color() == SIDE_COLOURS[side]
             and len(ln.get_xdata()) == 101]
    assert len(lines) <= 1
    return np.asarray(lines[0].get_ydata(), dtype=float) if lines else None


def _cycles_means(tmp_path: Path) -> dict[tuple[str, str], np.ndarray]:
    """The oracle: mean over cycles per percent of ``cycles --kinetics``'s columns."""
    import pyarrow.parquet as pq

    out = tmp_path / "c.parquet"  # full float64 (the CSV holds 9 significant digits)
    assert main(["cycles", str(shared_file(SMALL)), "-o", str(out), "--kinetics"]) == 0
    rows = pq.read_table(out).to_pydict()
    side_col = np.asarray(rows["side"]).astype(str)
    means = {}
    for side in "LR":
        sel = side_col == side
        n = len(set(np.asarray(rows["cycle"])[sel].tolist()))
        for panels in KINETIC_PANELS.values():
            for p in panels:
                if p is None:
                    continue
                x = np.array([np.nan if v is None else v for v in rows[p[0]]], dtype=float)
                x = x[sel].reshape(n, 101)  # cycle-major, as cycle_table writes them
                with warnings.catch_warnings():  # all-NaN percents (GRF in swing)
                    warnings.simplefilter("ignore", RuntimeWarning)
                    means[side, p[0]] = np.nanmean(x, axis=0)
    return means


def test_kinetics_page_curves_are_the_cycle_means(tmp_path: Path) -> None:
    """Every plotted mean curve equals the mean over cycles of the matching column of
    ``cycles --kinetics`` (to 1e-9: the same numbers by another path), NaN where
    no cycle has a value (GRF in swing)."""
    means = _cycles_means(tmp_path)
    data = kinematics_data([shared_file(SMALL)], kinetics=True)
    fig = plot_kinetics(data[0].table)
    axes = _panel_axes(fig)
    assert len(axes) == 14
    for (side, col), want in means.items():
        got = _side_line(axes[col], side)
        assert got is not None, (side, col)
        assert np.array_equal(np.isnan(got), np.isnan(want)), (side, col)
        ok = np.isfinite(want)
        assert ok.sum() > 50, (side, col)
        np.testing.assert_allclose(got[ok], want[ok], rtol=0, atol=1e-9, err_msg=col)
    # units and sign words on the axes, as the kinematics page writes them
    assert axes["AnkleMomentX"].get_ylabel() == "Dors \u2212   N.mm/kg   Plan +"
    assert axes["HipPower"].get_ylabel() == "Abs \u2212   W/kg   Gen +"
    assert axes["NormalisedGRFZ"].get_ylabel() == "Down \u2212   % BW   Up +"


def test_report_kinetics_html_pdf_png(tmp_path: Path) -> None:
    small = str(shared_file(SMALL))
    html = tmp_path / "r.html"
    assert main(["report", small, "-o", str(html), "--kinetics"]) == 0
    text = html.read_text()
    assert 'id="kinetics"' in text and text.count("<svg") == 2
    assert text.index("Lower-limb kinematics") < text.index('id="kinetics"')
    plain = tmp_path / "plain.html"
    assert main(["report", small, "-o", str(plain)]) == 0
    assert plain.read_text().count("<svg") == 1 and 'id="kinetics"' not in plain.read_text()

    pdf = tmp_path / "r.pdf"
    assert main(["report", small, "-o", str(pdf), "--kinetics"]) == 0
    pages = len(re.findall(rb"/Type\s*/Page[^s]", pdf.read_bytes()))
    assert pages == 2
    assert main(["report", small, "-o", str(tmp_path / "p.pdf")]) == 0
    assert len(re.findall(rb"/Type\s*/Page[^s]", (tmp_path / "p.pdf").read_bytes())) == 1

    png = tmp_path / "r.png"
    assert main(["report", small, "-o", str(png), "--kinetics"]) == 0
    assert png.is_file()
    assert_report_picture(tmp_path / "r_kinetics.png", min_colour=3000)


def test_report_kinetics_leaves_out_a_side_and_a_trial(tmp_path: Path) -> None:
    t = read_trial(shared_file(SMALL), analogs=True)
    # plate 2 holds the only left contact: without it the left curves are left out
    with pytest.warns(KineticsWarning, match="left curves are left out|no valid left"):
        data = kinematics_data([t], kinetics=True, plates=parse_plates("2=-"))
    axes = _panel_axes(plot_kinetics(data[0].table))
    assert _side_line(axes["KneeMomentX"], "L") is None
    assert _side_line(axes["KneeMomentX"], "R") is not None
    # a trial without force plates, pooled with one with: a warning, its cycles left out
    bare = dataclasses.replace(t, force_plates=(), source=t.source.with_name("bare.c3d"))
    with pytest.warns(KineticsWarning, match="left out of the kinetics page.*bare.c3d"):
        data = kinematics_data([t, bare], kinetics=True)
    assert "KneeMomentX" not in data[1].table and "KneeMomentX" in data[0].table
    # nothing at all: an error
    with pytest.warns(KineticsWarning), pytest.raises(NoForcePlatesError,
                                                      match="no kinetics to report"):
        kinematics_data([bare], kinetics=True)


def test_report_kinetics_cli_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    small = str(shared_file(SMALL))
    out = tmp_path / "r.pdf"
    assert main(["report", small, "-o", str(out), "--kinetics",
                 "--plates", "1=-,2=-,3=-,4=-"]) == 1
    err = capsys.readouterr().err
    last = [ln for ln in err.splitlines() if "error" in ln]
    assert len(last) == 1 and "no kinetics to report" in last[0] and not out.exists()
    assert main(["report", small, "-o", str(out), "--plates", "1=L"]) == 2
    assert main(["report", small, "-o", str(out), "--kinetics", "--plates", "1=Q"]) == 2
