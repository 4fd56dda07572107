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
from gaitangles.plotting import (
    FORE_AFT_GRF,
    KINETIC_PANELS,
    SIDE_COLOURS,
    plot_kinetics,
)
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
                col = p[0]
                if col == FORE_AFT_GRF:  # test_small walks along +X: 100 GRF_x / g
                    x = np.array([np.nan if v is None else v
                                  for v in rows["GroundReactionForceX"]]) * 100.0 / 9.81
                else:
                    x = np.array([np.nan if v is None else v for v in rows[col]], dtype=float)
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
    assert axes[FORE_AFT_GRF].get_ylabel() == "Post \u2212   % BW   Ant +"


def _turned(trial, quarter_turns: int):  # type: ignore[no-untyped-def]
    """The trial turned about the lab's vertical by ``quarter_turns`` x 90 deg: every
    point and the plates' corners (lab coordinates) turned; the analog channels and
    ORIGIN are in plate coordinates and stay. A walk along +X becomes one along +Y (1),
    -X (2), -Y (3)."""
    a = np.pi / 2 * quarter_turns
    c, s = round(np.cos(a)), round(np.sin(a))
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    markers = {k: np.asarray(v) @ rot.T for k, v in trial.markers.items()}
    plates = tuple(dataclasses.replace(p, corners=np.asarray(p.corners) @ rot.T)
                   for p in trial.force_plates)
    return dataclasses.replace(trial, markers=markers, force_plates=plates)


def _mean_curve(table, col: str, side: str) -> np.ndarray:  # type: ignore[no-untyped-def]
    sel = np.asarray(table["side"]).astype(str) == side
    x = np.asarray(table[col], dtype=float)[sel].reshape(-1, 101)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.asarray(np.nanmean(x, axis=0))


@pytest.mark.parametrize(("turns", "direction"), [(1, (0, 1)), (2, (-1, 0)), (3, (0, -1))])
def test_fore_aft_grf_follows_the_walking_direction(turns: int, direction: tuple) -> None:
    """The fore-aft panel is the GRF along the progression direction: test_small (+X)
    turned to walk along +Y, -X or -Y draws the same fore-aft curves (1e-6 % BW, the
    float rounding of the turned corners), and so the same braking then propulsion;
    Nexus's NormalisedGRFX, which the panel plotted before, is that curve along +-X
    and its negative along +-Y (a +Y walker's braking was drawn as "Ant +")."""
    from gaitangles.kinetics import progression_direction

    t = read_trial(shared_file(SMALL), analogs=True)
    turned = _turned(t, turns)
    assert tuple(progression_direction(turned)[:2]) == direction
    base = kinematics_data([t], kinetics=True)[0].table
    new = kinematics_data([turned], kinetics=True)[0].table
    axes = _panel_axes(plot_kinetics(new))
    for side in "LR":
        want = _mean_curve(base, FORE_AFT_GRF, side)
        got = _side_line(axes[FORE_AFT_GRF], side)
        assert got is not None
        ok = np.isfinite(want)
        assert ok.sum() > 50 and np.array_equal(ok, np.isfinite(got))
        np.testing.assert_allclose(got[ok], want[ok], rtol=0, atol=1e-6)
        # along +X the panel is Nexus's NormalisedGRFX; along +-Y its negative
        nexus_x = _mean_curve(new, "NormalisedGRFX", side)
        sign = -1.0 if direction[1] else 1.0
        np.testing.assert_allclose(nexus_x[ok], sign * got[ok], rtol=0, atol=1e-6)
    np.testing.assert_allclose(_mean_curve(base, "NormalisedGRFX", "L")[ok],
                               _mean_curve(base, FORE_AFT_GRF, "L")[ok], rtol=0, atol=1e-9)


@pytest.mark.parametrize(("rel", "direction"), [
    ("BTKData/PiG/PiG_Motion3_FF.c3d", (0, 1)),          # a real walk along +Y
    ("BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d", (-1, 0)),  # a real walk along -X
])
def test_fore_aft_grf_brakes_then_propels_on_real_walks(rel: str, direction: tuple) -> None:
    """On Nexus's own walks along +Y and -X the fore-aft panel shows what every walk
    does: braking (posterior, < -3 % BW) over the loading response (2-12 % of the cycle)
    and propulsion (anterior, > +5 % BW) before foot off (45-55 %). On the +Y walk
    Nexus's NormalisedGRFX is the opposite (> +3 % BW while braking)."""
    from gaitangles.kinetics import progression_direction

    t = read_trial(shared_file(rel), analogs=True)
    assert tuple(progression_direction(t)[:2]) == direction
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", KineticsWarning)
        table = kinematics_data([t], kinetics=True)[0].table
    axes = _panel_axes(plot_kinetics(table))
    drawn = 0
    for side in "LR":
        got = _side_line(axes[FORE_AFT_GRF], side)
        if got is None:
            continue  # FlatFoot-Hole: no right foot on a plate
        drawn += 1
        assert np.nanmean(got[2:12]) < -3.0, (side, np.nanmean(got[2:12]))
        assert np.nanmean(got[45:55]) > 5.0, (side, np.nanmean(got[45:55]))
        nexus_early = np.nanmean(_mean_curve(table, "NormalisedGRFX", side)[2:12])
        assert (nexus_early > 3.0) if direction[1] else (nexus_early < -3.0)
    assert drawn >= 1


def test_plot_kinetics_of_a_cycles_table_takes_the_direction() -> None:
    """A table without ForeAftGRF (one trial's cycles --kinetics table) gets its fore-aft
    panel from ``forward``; without it the panel is empty."""
    t = read_trial(shared_file(SMALL), analogs=True)
    table = dict(kinematics_data([t], kinetics=True)[0].table)
    want = _mean_curve(table, FORE_AFT_GRF, "R")
    bare = {k: v for k, v in table.items() if k != FORE_AFT_GRF}
    got = _side_line(_panel_axes(plot_kinetics(bare, forward=(1.0, 0.0, 0.0)))[FORE_AFT_GRF],
                     "R")
    assert got is not None
    ok = np.isfinite(want)
    np.testing.assert_allclose(got[ok], want[ok], rtol=0, atol=1e-12)
    assert _side_line(_panel_axes(plot_kinetics(bare))[FORE_AFT_GRF], "R") is None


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
