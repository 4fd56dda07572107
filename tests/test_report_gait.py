"""The report's spatiotemporal table and Movement Analysis Profile."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import shared_file

from gaitangles.cli import main
from gaitangles.cycles import concat_tables
from gaitangles.gait_params import gait_parameters
from gaitangles.io import read_trial
from gaitangles.plotting import MAP_LABELS, plot_kinematics, plot_map, read_normative
from gaitangles.report import kinematics_data, spatiotemporal_rows, write_report
from gaitangles.scores import gait_scores, read_normative_meta

CONTROLS = ("BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d",
            "openma-data/plugingait/PiG_Motion4_noFF_noHO.c3d")


@pytest.fixture(scope="module")
def norm(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("n") / "norm.csv"
    assert main(["normative", *[str(shared_file(c)) for c in CONTROLS], "-o", str(out)]) == 0
    return out


def test_rows_are_mean_sd_over_cycles(norm) -> None:
    p = shared_file("gaitalytics/test_small.c3d")
    data = kinematics_data([p], definition="nexus", gait_params=True)
    rows = spatiotemporal_rows(data, read_normative_meta(norm)["gait_params"])
    res = gait_parameters(read_trial(p), all_cycles=True)
    cad = [c.values["Cadence"] for c in res["Left"]]
    want = f"{np.mean(cad):.1f} \u00b1 {np.std(cad, ddof=1):.1f}"
    row = next(r for r in rows if r[0] == "Cadence")
    assert row[1] == "steps/min" and row[2] == want
    meta = read_normative_meta(norm)
    n = next(e for e in meta["gait_params"] if e["parameter"] == "Cadence")
    assert row[4] == f"{n['mean']:.1f} \u00b1 {n['sd']:.1f}"
    # test_small stores its support times in %: the table follows, the norm matches the unit
    ss = next(r for r in rows if r[0] == "Single Support")
    assert ss[1] == "%" and ss[4]
    assert [r[0] for r in rows][-1] == "Step Width"


def test_map_bars_are_the_gvs(norm) -> None:
    p = shared_file("gaitalytics/test_small.c3d")
    data = kinematics_data([p], definition="nexus")
    table = concat_tables([d.table for d in data])
    scores = gait_scores(table, read_normative(norm))
    fig = plot_map(scores)
    ax = fig.axes[0]
    heights = [r.get_height() for r in ax.patches]
    want = [scores.gvs["Left"][v] for v in MAP_LABELS] + [scores.gps["Left"]] + \
        [scores.gvs["Right"][v] for v in MAP_LABELS] + [scores.gps["Right"]]
    np.testing.assert_allclose(heights, want, rtol=1e-12)
    assert [t.get_text() for t in ax.get_xticklabels()][-1] == "GPS"
    # the page with the band: one more axes pair, taller than the page without
    plain = plot_kinematics(table)
    page = plot_kinematics(table, spatiotemporal=[("Cadence", "steps/min", "1", "2", "")],
                           scores=scores)
    assert page.get_figheight() > plain.get_figheight()
    assert len(page.axes) == len(plain.axes) + 2


def test_report_outputs_carry_table_and_scores(tmp_path, norm) -> None:
    p = shared_file("gaitalytics/test_small.c3d")
    out = write_report([p], tmp_path / "r.html", normative=norm, definition="nexus")
    text = out.read_text()
    assert "Cadence (steps/min)" in text and "GPS overall" in text and "GDI*" in text
    # a seed report has the table but no scores (no pelvis / foot progression)
    seed = write_report([p], tmp_path / "s.html", normative=norm).read_text()
    assert "Cadence (steps/min)" in seed and "GPS overall" not in seed
    assert main(["report", str(p), "-o", str(tmp_path / "r.png"), "--definition", "nexus",
                 "--normative", str(norm)]) == 0
    from PIL import Image

    im = np.asarray(Image.open(tmp_path / "r.png").convert("RGB")).astype(int)
    h = im.shape[0]
    band = im[int(h * 0.8):, int(im.shape[1] * 0.6):]  # the MAP, bottom right
    red = ((band[..., 0] > 180) & (band[..., 1] < 90) & (band[..., 2] < 90)).sum()
    green = ((band[..., 1] > 120) & (band[..., 0] < 90) & (band[..., 2] < 110)).sum()
    assert red > 2000 and green > 2000, (red, green)


def _synthetic_scores(n_cycles: int = 1) -> object:
    from gaitangles.scores import Scores

    gvs = {side: {v: 2.0 + j for j, v in enumerate(MAP_LABELS)} for side in ("Left", "Right")}
    return Scores(gvs=gvs, gps={"Left": 6.0, "Right": 6.5, "Overall": 6.2},
                  gdi={"Left": 99.0, "Right": 105.0}, n_cycles={"Left": n_cycles, "Right": 2},
                  per_cycle=[], gdi_constants=(1.6, 0.25))


def test_map_layout_scores_above_axes_headroom_and_convention() -> None:
    fig = plot_map(_synthetic_scores(1))
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["Left (1 cycle)", "Right (2 cycles)"]
    top = 10.0  # the tallest bar: GVS 2 + 8 (Foot Progression)
    assert ax.get_ylim()[1] == pytest.approx(max(10.0, 1.25 * top))
    facts = [t for t in ax.texts if "Overall GPS" in t.get_text()]
    assert [t.get_text() for t in facts] == ["Overall GPS 6.2\u00b0   GDI* L 99, R 105"]
    box = facts[0].get_window_extent(renderer)
    axbox = ax.get_window_extent(renderer)
    assert box.y0 >= axbox.y1 - 0.5  # above the axes: the separator at x = 8.5 cannot cut it
    legend = ax.get_legend().get_window_extent(renderer)
    bars = [p.get_window_extent(renderer) for p in ax.patches]
    assert all(legend.y0 >= b.y1 - 0.5 or legend.x1 <= b.x0 or legend.x0 >= b.x1
               for b in bars)  # the legend clear of every bar
    conv = [t.get_text() for t in fig.texts]
    assert any("Overall GPS: sqrt((9 GPS_L\u00b2 + 6 GPS_R6\u00b2) / 15)" in t for t in conv)


def test_map_placeholder_names_only_what_is_missing(tmp_path, norm) -> None:
    p = str(shared_file("gaitalytics/test_small.c3d"))
    data = kinematics_data([p], definition="nexus", gait_params=True)
    fig_texts: list[str] = []

    import gaitangles.plotting as plotting

    real = plotting.plot_kinematics

    def spy(*a, **k):  # type: ignore[no-untyped-def]
        fig = real(*a, **k)
        fig_texts[:] = [t.get_text() for ax in fig.axes for t in ax.texts]
        return fig

    plotting.plot_kinematics = spy  # type: ignore[assignment]
    try:
        write_report(data, tmp_path / "a.png")  # nexus, no normative
        assert "Movement Analysis Profile: needs a normative set" in fig_texts
        seed = kinematics_data([p], definition="seed", gait_params=True)
        write_report(seed, tmp_path / "b.png", normative=norm)
        msg = [t for t in fig_texts if t.startswith("Movement Analysis Profile: needs")]
        assert msg and "nexus definition" in " ".join(msg[0].split())
        assert "normative" not in msg[0] and "--" not in msg[0]
    finally:
        plotting.plot_kinematics = real  # type: ignore[assignment]


def test_report_map_scores_the_cycles_of_the_spatiotemporal_table(tmp_path, norm) -> None:
    # FlatFoot-Full's first right strike pair lacks a left foot off: a kinematic cycle on
    # the angle panels, but neither in the spatiotemporal table nor in the MAP
    p = str(shared_file("BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d"))
    data = kinematics_data([p], definition="nexus", gait_params=True)
    assert data[0].counts()["R"] == len(data[0].params["Right"]) + 1
    import gaitangles.plotting as plotting

    seen: dict = {}
    real = plotting.plot_kinematics

    def spy(*a, **k):  # type: ignore[no-untyped-def]
        seen.update(k)
        return real(*a, **k)

    plotting.plot_kinematics = spy  # type: ignore[assignment]
    try:
        write_report(data, tmp_path / "r.png", normative=norm)
    finally:
        plotting.plot_kinematics = real  # type: ignore[assignment]
    n = seen["scores"].n_cycles
    assert n == {"Left": len(data[0].params["Left"]), "Right": len(data[0].params["Right"])}
