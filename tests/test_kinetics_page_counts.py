"""The kinetics page and summary say how many cycles their kinetics come from (reviewer's
item 13 on issue 12): the footer inside the page, the legend's cycles on a plate, the
summary's per-column count."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_file

SMALL = "gaitalytics/test_small.c3d"  # left cycle 2 off the plates
FF = "BTKData/PiG/PiG_Motion3_FF_N18.c3d"  # right cycle 1 off the plates


def _table(rel: str) -> dict:
    from gaitangles.errors import GaitAnglesWarning
    from gaitangles.report import kinematics_data

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GaitAnglesWarning)
        return dict(kinematics_data([shared_file(rel)], kinetics=True)[0].table)


@pytest.mark.reference
def test_footer_inside_the_page() -> None:
    """Every text of the kinetics page lies within the page (the footer overran its left
    edge: "...red, right green")."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from gaitangles.plotting import plot_kinetics

    fig = plot_kinetics(_table(SMALL))
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    width, height = fig.bbox.width, fig.bbox.height
    footer = [t for t in fig.texts if "Vicon's colours" in t.get_text()]
    assert len(footer) == 1
    for t in fig.texts:
        box = t.get_window_extent(renderer)
        assert box.x0 >= 0 and box.x1 <= width and box.y0 >= 0 and box.y1 <= height, \
            (t.get_text()[:40], box)


@pytest.mark.reference
@pytest.mark.parametrize(("rel", "left", "right"), [(SMALL, 1, 2), (FF, 2, 1)])
def test_legend_counts_the_cycles_on_a_plate(rel: str, left: int, right: int) -> None:
    """test_small: 2 cycles a side, the left one's second stance off the plates; FF_N18:
    the right one's first. The legend said "2 cycles" for every side."""
    from gaitangles.plotting import plot_kinetics

    table = _table(rel)
    # the oracle, from the table: cycles whose stance has its vertical ground reaction
    side, cyc = np.asarray(table["side"]).astype(str), np.asarray(table["cycle"])
    pct, fo = np.asarray(table["percent"]), np.asarray(table["foot_off"], dtype=float)
    grf = np.asarray(table["GroundReactionForceZ"], dtype=float)
    for s, n in (("L", left), ("R", right)):
        loaded = [c for c in sorted(set(cyc[side == s].tolist()))
                  if np.isfinite(grf[(side == s) & (cyc == c) & (pct <= fo)]).mean() > 0.9]
        assert len(loaded) == n, (s, loaded)
        assert len(set(cyc[side == s].tolist())) == 2
    texts = [t.get_text() for t in plot_kinetics(table).legends[0].get_texts()]
    assert f"Left (red), {left} cycle{'s' if left != 1 else ''} on a plate" in texts, texts
    assert f"Right (green), {right} cycle{'s' if right != 1 else ''} on a plate" in texts


@pytest.mark.reference
def test_summary_states_the_kinetic_means_n(tmp_path: Path) -> None:
    """``cycles --kinetics --summary``: each kinetic column has ``<Column>_n``, the cycles
    its mean and SD come from at that percent (the long table's finite values), and the
    SD is NaN exactly where it is below 2; ``n_cycles`` stays the side's cycles."""
    import pandas as pd

    out = tmp_path / "c.csv"
    p = subprocess.run([sys.executable, "-m", "gaitangles", "cycles", str(shared_file(FF)),
                        "--kinetics", "-o", str(out), "--summary"],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    long = pd.read_csv(out)
    summ = pd.read_csv(tmp_path / "c_summary.csv")
    assert set(summ["n_cycles"]) == {2}
    assert "HipFlexion_n" not in summ  # the angles: n_cycles
    for col in ("GroundReactionForceZ", "KneeMomentX", "HipPower"):
        for s in "LR":
            rows = summ[summ["side"] == s].sort_values("percent")
            expect = (long[long["side"] == s].groupby("percent")[col]
                      .apply(lambda x: int(np.isfinite(x).sum())).sort_index())
            np.testing.assert_array_equal(rows[f"{col}_n"].to_numpy(), expect.to_numpy())
            np.testing.assert_array_equal(np.isnan(rows[f"{col}_sd"].to_numpy()),
                                          rows[f"{col}_n"].to_numpy() < 2)
    right = summ[summ["side"] == "R"]
    assert (right["GroundReactionForceZ_n"] == 1).sum() > 40  # one right stance on a plate
