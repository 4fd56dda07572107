"""The kinematics report: figure layout, normative band, HTML/PDF/PNG outputs.

The rendering tests need Debian's ``chromium`` and ``poppler-utils`` (pdftoppm); they skip
with the reason when those are not installed.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_file
from test_events import read

from gaitangles.cli import main
from gaitangles.cycles import cycle_table, split_cycles, summary_table
from gaitangles.errors import InvalidFileError, UnsupportedFormatError
from gaitangles.events import trial_events
from gaitangles.io.writers import write_table
from gaitangles.pipeline import compute_angles
from gaitangles.plotting import SIDE_COLOURS, page_rows, plot_kinematics, read_normative
from gaitangles.report import kinematics_data, write_report

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
PDFTOPPM = shutil.which("pdftoppm")
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="chromium is not installed (apt-get install -y chromium)")
needs_pdftoppm = pytest.mark.skipif(
    PDFTOPPM is None, reason="pdftoppm is not installed (apt-get install -y poppler-utils)")


def example_table(example_c3d: Path, definition: str = "seed") -> dict[str, np.ndarray]:
    t = read(example_c3d)
    return cycle_table(t, compute_angles(t, definition), split_cycles(trial_events(t)))


def pixel_stats(png: Path) -> dict[str, float]:
    """Variance and counts of Vicon-red, Vicon-green and grey-band pixels of an image."""
    from matplotlib.image import imread

    img = imread(str(png))[..., :3].astype(np.float64)
    if img.max() > 1.0:
        img = img / 255.0
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    red = (r > 0.65) & (g < 0.35) & (b < 0.35)
    green = (g > 0.45) & (r < 0.3) & (b < 0.45) & (g - r > 0.25)
    grey = (np.abs(r - g) < 0.03) & (np.abs(g - b) < 0.03) & (r > 0.6) & (r < 0.85)
    return {"var": float(img.var()), "red": int(red.sum()), "green": int(green.sum()),
            "grey": int(grey.sum()), "h": img.shape[0], "w": img.shape[1]}


def assert_report_picture(png: Path, min_colour: int) -> dict[str, float]:
    s = pixel_stats(png)
    assert s["var"] > 0.005, s  # not blank
    assert s["red"] >= min_colour and s["green"] >= min_colour, s
    return s


# -- figure --------------------------------------------------------------------------------


def test_rows_follow_the_definition(example_c3d: Path) -> None:
    assert page_rows(example_table(example_c3d, "seed")) == ["hip", "knee", "ankle"]
    assert page_rows(example_table(example_c3d, "nexus")) == [
        "pelvis", "hip", "knee", "ankle", "footprogress"]


def test_plot_kinematics_figure(example_c3d: Path) -> None:
    from matplotlib.figure import Figure

    tab = example_table(example_c3d, "nexus")
    fig = plot_kinematics(tab)
    assert isinstance(fig, Figure)
    visible = [a for a in fig.axes if a.axison]
    assert len(visible) == 13  # 4 rows x 3 + foot progression
    titles = {a.get_title() for a in visible}
    assert {"Pelvic Tilt", "Hip Flexion", "Knee Adduction", "Foot Progression"} <= titles
    hip = next(a for a in visible if a.get_title() == "Hip Flexion")
    assert hip.get_ylabel() == "Ext \u2212   deg   Flex +"
    assert hip.get_xlim() == (0.0, 100.0)
    # the drawn mean is the summary's mean, in Vicon's colours
    summ = summary_table(tab)
    lines = [ln for ln in hip.get_lines() if len(ln.get_xdata()) == 101]
    assert [ln.get_color() for ln in lines] == [SIDE_COLOURS["L"], SIDE_COLOURS["R"]]
    np.testing.assert_allclose(lines[0].get_ydata(), summ["HipFlexion_mean"][:101])
    # foot off lines at the mean foot off
    vlines = [ln for ln in hip.get_lines() if len(ln.get_xdata()) == 2
              and ln.get_xdata()[0] == ln.get_xdata()[1]]
    np.testing.assert_allclose(sorted(ln.get_xdata()[0] for ln in vlines),
                               sorted([summ["foot_off_mean"][0], summ["foot_off_mean"][101]]))
    text = " ".join(t.get_text() for t in fig.texts)
    assert "test_small.c3d (L 2, R 2)" in text and "Vicon's colours" in text


def test_plot_into_given_axes(example_c3d: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure()
    axes = fig.subplots(3, 3)
    assert plot_kinematics(example_table(example_c3d), axes=axes) is fig
    assert axes[1, 0].get_title() == "Knee Flexion"


# -- normative -----------------------------------------------------------------------------


def test_normative_from_a_summary_file(tmp_path: Path, example_c3d: Path) -> None:
    tab = example_table(example_c3d)
    summ = summary_table(tab)
    p = tmp_path / "norm.csv"
    write_table(summ, p)
    norm = read_normative(p)
    m, sd = norm["KneeFlexion"]
    want_m = 0.5 * (summ["KneeFlexion_mean"][:101] + summ["KneeFlexion_mean"][101:])
    sd_l, sd_r = summ["KneeFlexion_sd"][:101], summ["KneeFlexion_sd"][101:]
    want_sd = np.sqrt(0.5 * (sd_l**2 + sd_r**2))
    np.testing.assert_allclose(m, want_m, atol=1e-7)
    np.testing.assert_allclose(sd, want_sd, atol=1e-7)


def test_normative_coarse_grid_is_interpolated(tmp_path: Path) -> None:
    p = tmp_path / "norm.csv"
    p.write_text("percent,HipFlexion_mean,HipFlexion_sd\n0,30,5\n50,-10,4\n100,30,5\n")
    m, sd = read_normative(p)["HipFlexion"]
    assert m.shape == (101,) and m[25] == pytest.approx(10.0) and sd[75] == pytest.approx(4.5)


@pytest.mark.parametrize(
    ("text", "match"),
    [("x,y\n1,2\n", "needs a 'percent' column"),
     ("percent,HipFlexion_mean\n0,1\n", "no <Angle>_mean/<Angle>_sd column pairs"),
     ("percent,HipFlexion_mean,HipFlexion_sd\n0,a,1\n", "'HipFlexion_mean' is not numeric")],
)
def test_normative_errors(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "n.csv"
    p.write_text(text)
    with pytest.raises(InvalidFileError, match=match):
        read_normative(p)


# -- outputs -------------------------------------------------------------------------------


def test_html_is_self_contained(tmp_path: Path, example_c3d: Path) -> None:
    out = write_report([example_c3d], tmp_path / "r.html", definition="nexus")
    text = out.read_text()
    assert text.startswith("<!DOCTYPE html>") and "<svg" in text
    assert not re.search(r"<script|<link|<img|@import|url\(\s*['\"]?http", text, re.I)
    hrefs = re.findall(r'href="([^"]*)"', text)
    assert hrefs and all(h.startswith("#") for h in hrefs)
    assert "test_small.c3d" in text and "Vicon's colours" in text
    assert re.search(r"<td class=L>2</td><td class=R>2</td>", text)


def test_report_pools_trials(tmp_path: Path, example_c3d: Path) -> None:
    other = shared_file("BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d")
    data = kinematics_data([example_c3d, other])
    assert [d.counts() for d in data] == [{"L": 2, "R": 2}, {"L": 2, "R": 3}]
    out = write_report(data, tmp_path / "r.html")
    text = out.read_text()
    assert "<td class=L>4</td><td class=R>5</td>" in text
    assert "PiG_Motion-FlatFoot-Full.c3d" in text


def test_report_with_vicon_outputs_shows_pelvis(tmp_path: Path, example_c3d: Path) -> None:
    t = read(example_c3d)
    data = kinematics_data([t], angles=[dict(t.outputs)])
    assert page_rows(data[0].table)[0] == "pelvis"


def test_bad_report_suffix(tmp_path: Path, example_c3d: Path) -> None:
    with pytest.raises(UnsupportedFormatError, match="use .html, .pdf or .png"):
        write_report([example_c3d], tmp_path / "r.svg")


def test_cli_report_errors_leave_outputs(tmp_path: Path, example_c3d: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "r.html"
    out.write_text("old")
    assert main(["report", str(example_c3d), "-o", str(out), "--normative",
                 str(tmp_path / "missing.csv")]) == 1
    assert "missing.csv" in capsys.readouterr().err and out.read_text() == "old"
    assert main(["report", "-o", str(tmp_path / "x.docx"), str(example_c3d)]) == 2
    assert "unsupported output type" in capsys.readouterr().err
    assert main(["report", "-o", str(out)]) == 2  # no input: usage error
    assert "no input file" in capsys.readouterr().err and out.read_text() == "old"
    ev = tmp_path / "ev.csv"
    ev.write_text("side,event,frame\nL,FS,300\nL,FS,400\n")
    other = tmp_path / "other.c3d"  # a second trial (the same file twice counts once)
    other.write_bytes(example_c3d.read_bytes())
    assert main(["report", str(example_c3d), str(other), "-o", str(out),
                 "--events", str(ev)]) == 2
    assert "2 inputs were given" in capsys.readouterr().err and out.read_text() == "old"


def test_png_output(tmp_path: Path, example_c3d: Path) -> None:
    out = tmp_path / "r.png"
    norm = tmp_path / "norm.csv"
    assert main(["cycles", str(example_c3d), "-o", str(tmp_path / "c.csv"),
                 "--summary", str(norm)]) == 0
    plain = tmp_path / "plain.png"
    assert main(["report", "--example", "-o", str(plain), "--definition", "nexus"]) == 0
    assert main(["report", "--example", "-o", str(out), "--definition", "nexus",
                 "--normative", str(norm)]) == 0
    s = assert_report_picture(out, min_colour=3000)
    # the normative band adds grey pixels (the plain page has grey text and frames too)
    assert s["grey"] > pixel_stats(plain)["grey"] + 5000, s


@needs_pdftoppm
def test_pdf_output(tmp_path: Path, example_c3d: Path) -> None:
    out = tmp_path / "r.pdf"
    assert main(["report", str(example_c3d), "-o", str(out), "--definition", "nexus"]) == 0
    assert out.read_bytes()[:5] == b"%PDF-"
    subprocess.run([PDFTOPPM, "-png", "-r", "80", "-singlefile", str(out),
                    str(tmp_path / "page")], check=True, timeout=60)
    assert_report_picture(tmp_path / "page.png", min_colour=1500)


@needs_chromium
def test_html_renders_in_headless_chromium(tmp_path: Path, example_c3d: Path) -> None:
    out = tmp_path / "r.html"
    assert main(["report", str(example_c3d), "-o", str(out), "--definition", "nexus"]) == 0
    shot = tmp_path / "shot.png"
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}",
           f"--screenshot={shot}", "--window-size=1400,1800", out.resolve().as_uri()]
    subprocess.run(cmd, check=True, timeout=120, capture_output=True)
    s = assert_report_picture(shot, min_colour=3000)
    assert (s["w"], s["h"]) == (1400, 1800)


def test_report_leaves_out_a_trial_without_cycles(tmp_path, capsys):
    from conftest import shared_file

    walk = shared_file("BTKData/PiG/PiG_Motion3_FF.c3d")
    static = shared_file("BTKData/PiG/PiG_Calibration3_FF.c3d")
    out = tmp_path / "r.png"
    assert main(["report", str(walk), str(static), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "left out of the report" in err and "PiG_Calibration3_FF.c3d" in err
    assert out.stat().st_size > 10_000
    # alone, a static still fails: there is nothing to report
    assert main(["report", str(static), "-o", str(tmp_path / "s.png")]) == 1
