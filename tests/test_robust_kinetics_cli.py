"""``gaitangles kinetics`` (and ``angles``, ``compare --json``) on real trials damaged the
ways labs' files are: each case a file that gave a traceback, a misleading message or a
silently wrong number before.

Every damaged file is a real trial (gaitalytics' ``test_small.c3d``: Nexus 2.10, four
AMTI plates, events) re-written by ezc3d into ``tmp_path`` with one thing changed; the
oracle is the kinetics of the unchanged file (ezc3d's rewrite of it gives the same CSV
bit for bit, checked below).
"""

from __future__ import annotations

import subprocess
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import rewrite_c3d, shared_file

import gaitangles as ga
from gaitangles.errors import KineticsWarning
from gaitangles.kinetics import NoForcePlatesError, compute_kinetics

pytestmark = pytest.mark.reference

SMALL = "gaitalytics/test_small.c3d"


def _rewrite(tmp: Path, name: str, edit: Callable[[Any], None]) -> Path:
    return rewrite_c3d(tmp, name, edit, SMALL)


def _cli(*args: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gaitangles", *map(str, args)],
                          capture_output=True, text=True, timeout=600)


def _kinetics(path: Path) -> tuple[dict[str, np.ndarray], list[str]]:
    t = ga.read_trial(path, analogs=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cols = compute_kinetics(t).columns()
    return cols, [str(w.message) for w in caught if issubclass(w.category, KineticsWarning)]


@pytest.fixture(scope="module")
def original() -> dict[str, np.ndarray]:
    return _kinetics(shared_file(SMALL))[0]


def _error_line(r: subprocess.CompletedProcess[str], path: Path) -> str:
    """The one error line: exit 1, no traceback, naming the file."""
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr and "unexpected" not in r.stderr, r.stderr
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("gaitangles: error:")]
    assert len(errors) == 1, r.stderr
    assert str(path) in errors[0]
    return errors[0]


def _set(c: Any, group: str, name: str, value: Any) -> None:
    c["parameters"][group][name]["value"] = value


def _nan_points(c: Any, keep: Callable[[str], bool]) -> None:
    labels = [s.strip() for s in c["parameters"]["POINT"]["LABELS"]["value"]]
    p = c["data"]["points"].copy()
    for i, label in enumerate(labels):
        if keep(label):
            p[:3, i, :] = np.nan
    c["data"]["points"] = p


# --- FORCE_PLATFORM damaged -------------------------------------------------------------


def test_missing_origin_is_one_line_and_keeps_the_output(tmp_path: Path) -> None:
    """ORIGIN missing: was ``unexpected IndexError``; a zero ORIGIN instead would put the
    transducer on the surface (the centre of pressure 43 mm off), silently."""
    bad = _rewrite(tmp_path, "no_origin.c3d",
                   lambda c: c["parameters"]["FORCE_PLATFORM"].pop("ORIGIN"))
    out = tmp_path / "out.csv"
    out.write_text("keep me\n")
    line = _error_line(_cli("kinetics", bad, "-o", out), bad)
    assert "FORCE_PLATFORM:ORIGIN entry is missing" in line
    assert "re-export" in line
    assert out.read_text() == "keep me\n"


def test_rewrite_itself_changes_nothing(tmp_path: Path) -> None:
    """The oracle's premise: ezc3d's rewrite of the undamaged file gives the same CSV."""
    same = _rewrite(tmp_path, "same.c3d", lambda c: None)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert _cli("kinetics", same, "-o", a).returncode == 0
    assert _cli("kinetics", shared_file(SMALL), "-o", b).returncode == 0
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("how", ["nan", "line"])
def test_plate_with_degenerate_corners_is_left_out_naming_corners(
        tmp_path: Path, original: dict[str, np.ndarray], how: str) -> None:
    """Plate 1's CORNERS NaN, or two pairs of corners equal (a line): was "its analog
    channels are empty (NaN)" (the wrong cause) or numpy's "invalid value encountered in
    divide" without a file name; now the plate is left out naming CORNERS, every other
    value as before."""
    def edit(c: Any) -> None:
        v = np.array(c["parameters"]["FORCE_PLATFORM"]["CORNERS"]["value"], dtype=float)
        if how == "nan":
            v[:, :, 0] = np.nan
        else:
            v[:, 1, 0], v[:, 2, 0] = v[:, 0, 0], v[:, 3, 0]
        _set(c, "FORCE_PLATFORM", "CORNERS", v)

    cols, caught = _kinetics(_rewrite(tmp_path, f"corners_{how}.c3d", edit))
    assert any("force plate 1 is left out" in w and "FORCE_PLATFORM:CORNERS" in w
               for w in caught), caught
    assert not any("analog channels are empty" in w for w in caught), caught
    for name, ref in original.items():
        both = np.isfinite(ref) & np.isfinite(cols[name])
        assert np.array_equal(cols[name][both], ref[both]), name
        assert not (np.isfinite(cols[name]) & ~np.isfinite(ref)).any(), name
    # plate 1 held the right foot's first stance (frames 290-355): its GRF is gone
    frames = ga.read_trial(shared_file(SMALL)).frames
    on1 = (frames >= 300) & (frames <= 340)
    assert np.isfinite(original["RGroundReactionForceZ"][on1]).all()
    assert np.isnan(cols["RGroundReactionForceZ"][on1]).all()


def test_every_plate_degenerate_is_one_line(tmp_path: Path) -> None:
    def edit(c: Any) -> None:
        v = np.asarray(c["parameters"]["FORCE_PLATFORM"]["CORNERS"]["value"], dtype=float)
        _set(c, "FORCE_PLATFORM", "CORNERS", np.zeros_like(v))

    bad = _rewrite(tmp_path, "corners_zero.c3d", edit)
    r = _cli("kinetics", bad, "-o", tmp_path / "out.csv")
    line = _error_line(r, bad)
    assert "CORNERS span no plate" in line
    assert "invalid value" not in r.stderr  # numpy's own words, with no file name
    assert not (tmp_path / "out.csv").exists()


def test_type3_with_six_channels_names_the_channel_count(tmp_path: Path) -> None:
    """TYPE 3 (Kistler, 8 channels) over a 6-row CHANNEL: was "its CORNERS or CHANNEL
    entries are missing" (both present); now the count."""
    bad = _rewrite(tmp_path, "type3.c3d", lambda c: _set(c, "FORCE_PLATFORM", "TYPE",
                                                        [3, 3, 3, 3]))
    t = ga.read_trial(bad, analogs=True)
    with pytest.raises(NoForcePlatesError, match="TYPE 3 reads 8 analog channels, but "
                       "FORCE_PLATFORM:CHANNEL lists 6 per plate"):
        compute_kinetics(t)


# --- bones missing ----------------------------------------------------------------------


@pytest.mark.parametrize("side", ["L", "R"])
def test_one_legs_bones_missing_give_its_load_to_no_other_foot(
        tmp_path: Path, original: dict[str, np.ndarray], side: str) -> None:
    """One leg's bones (xFEx, xTIx, xFOx) all NaN: its ankle centre is unknown, so the
    other foot, in swing over that leg's plate, was given the plate's force (the right
    ankle moment 1780 N.mm/kg off on frames 367-382 with the left bones missing; the
    left foot given plate 4 with the right's missing), with no warning saying so. Now
    the foot over the plate at the peak by its ankle marker (LANK / RANK) takes it, and
    the other leg's kinetics are the original's bit for bit."""
    def edit(c: Any) -> None:
        _nan_points(c, lambda lb: len(lb) == 4 and lb[0] == side
                    and lb[1:3] in ("FE", "TI", "FO"))

    cols, caught = _kinetics(_rewrite(tmp_path, f"{side}_bones.c3d", edit))
    other = "R" if side == "L" else "L"
    for name, ref in original.items():
        if name.startswith(other):
            assert np.array_equal(cols[name], ref, equal_nan=True), name
        else:  # the leg without bones has no joint kinetics
            assert "GRF" in name or "GroundReaction" in name or np.isnan(cols[name]).all()
    leg = "left" if side == "L" else "right"
    assert any(f"the {leg} foot's contact" in w and "missing" in w for w in caught), caught


def test_a_foot_nowhere_makes_the_other_foots_strikes_undecidable(
        tmp_path: Path, original: dict[str, np.ndarray]) -> None:
    """The left leg's bones and its LANK, LHEE and LTOE markers all missing: the left
    foot is nowhere. Plate 2, the left's, went to the right foot in swing beside it; the
    partial-foot check then called it "a foot partly on the plate (nearest marker HEE of
    the right foot, 255 mm off)". Now plate 2 is the left foot's by elimination (the
    right foot is known and off it at the peak: the load is not its), and plates 1 and 4,
    where the right ankle is over the plate at the peak, cannot be told from a left
    foot's strike: invalid, said in the one error line. ``--plates 1=R,4=R`` gives the
    right foot its kinetics back, the original's bit for bit."""
    def edit(c: Any) -> None:
        _nan_points(c, lambda lb: (len(lb) == 4 and lb[0] == "L"
                                   and lb[1:3] in ("FE", "TI", "FO"))
                    or lb in ("LANK", "LHEE", "LTOE"))

    bad = _rewrite(tmp_path, "L_blind.c3d", edit)
    line = _error_line(_cli("kinetics", bad, "-o", tmp_path / "out.csv"), bad)
    assert line.count("the left foot's position is unknown at the strike's peak") == 2
    assert "plate 1 frames 290-355: invalid" in line and "plate 4 frames 399-460: invalid" in line
    assert "partly on the plate" not in line and "All-NaN" not in line
    out = tmp_path / "out.csv"
    r = _cli("kinetics", bad, "-o", out, "--plates", "1=R,4=R")
    assert r.returncode == 0, r.stderr
    assert "plate 2 frames 343-410: L (auto)" in r.stderr
    t = ga.read_trial(bad, analogs=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cols = compute_kinetics(t, plates="1=R,4=R").columns()
    for name, ref in original.items():
        if name.startswith("R"):
            assert np.array_equal(cols[name], ref, equal_nan=True), name


def test_ankle_marker_stands_in_for_a_missing_ankle_centre(
        tmp_path: Path, original: dict[str, np.ndarray]) -> None:
    """The left bones and LANK missing, LHEE there: the heel marker places the left foot,
    plate 2 stays the left's and the right foot keeps exactly its own kinetics."""
    def edit(c: Any) -> None:
        _nan_points(c, lambda lb: (len(lb) == 4 and lb[0] == "L"
                                   and lb[1:3] in ("FE", "TI", "FO")) or lb == "LANK")

    bad = _rewrite(tmp_path, "L_heel.c3d", edit)
    r = _cli("kinetics", bad, "-o", tmp_path / "out.csv")
    assert r.returncode == 0, r.stderr
    lines = r.stderr.splitlines()
    assert any("plate 2 frames 343-410: L (auto)" in ln for ln in lines), r.stderr
    assert any("plate 1 frames 290-355: R (auto)" in ln for ln in lines), r.stderr
    assert any("plate 4 frames 399-460: R (auto)" in ln for ln in lines), r.stderr
    cols, _ = _kinetics(bad)
    for name, ref in original.items():
        if name.startswith("R"):
            assert np.array_equal(cols[name], ref, equal_nan=True), name


def test_pelvis_bones_missing_warn_about_the_hip_power(
        tmp_path: Path, original: dict[str, np.ndarray]) -> None:
    """PELO/PELA/PELL/PELP missing: the hip powers were empty on every frame with no
    warning. Now a warning names the pelvis bones; every other value as before."""
    bad = _rewrite(tmp_path, "no_pelvis.c3d",
                   lambda c: _nan_points(c, lambda lb: len(lb) == 4 and lb[:3] == "PEL"))
    cols, caught = _kinetics(bad)
    for side in "LR":
        assert np.isnan(cols[f"{side}HipPower"]).all()
        leg = "left" if side == "L" else "right"
        assert any(f"the {leg} hip power is empty" in w and "PELO" in w for w in caught)
    for name, ref in original.items():
        if not name.endswith("HipPower"):
            assert np.array_equal(cols[name], ref, equal_nan=True), name


# --- body mass, plates never loaded ----------------------------------------------------


@pytest.mark.parametrize("mass", [63600.0, 6.36])
def test_body_mass_that_does_not_fit_the_load_is_warned(tmp_path: Path, mass: float) -> None:
    """PROCESSING:Bodymass in grams (63600) or a tenth of the mass: every output was off
    by 1000x or 10x with no word. The contacts peak at 637-665 N, about 1.05 body weights
    at the file's 63.6 kg (the largest peak: 0.53-1.63 on every real file)."""
    bad = _rewrite(tmp_path, "bm.c3d",
                   lambda c: _set(c, "PROCESSING", "Bodymass", [mass]))
    r = _cli("kinetics", bad, "-o", tmp_path / "out.csv")
    assert r.returncode == 0, r.stderr
    import re

    lines = [ln for ln in r.stderr.splitlines() if "does not fit the plates' load" in ln]
    assert len(lines) == 1, r.stderr
    assert f"the body mass used, {mass:g} kg" in lines[0]
    which = "the largest of" if mass > 63.6 else "the median over"
    m = re.search(rf"peaks at (\d+) N \({which} \d+ contact\(s\)\), (\S+) times",
                  lines[0])
    assert m is not None, lines[0]
    # the three strikes peak at 637-665 N (plates 1, 2, 4 of the original); 3 digits
    assert 630 <= int(m.group(1)) <= 670
    assert float(m.group(2)) == pytest.approx(int(m.group(1)) / (mass * 9.81), rel=6e-3)
    assert "--body-mass KG" in lines[0] and str(bad) in lines[0]


def test_true_body_mass_gives_no_such_warning() -> None:
    r = _cli("kinetics", shared_file(SMALL))  # CSV to stdout
    assert r.returncode == 0, r.stderr
    assert "does not fit the plates' load" not in r.stderr


def test_plates_never_loaded_say_so(tmp_path: Path) -> None:
    """Every plate's channels 0 (nobody on the plates): the error said only "no strike"."""
    def edit(c: Any) -> None:
        a = c["data"]["analogs"].copy()
        a[:, :24, :] = 0.0
        c["data"]["analogs"] = a

    bad = _rewrite(tmp_path, "unloaded.c3d", edit)
    line = _error_line(_cli("kinetics", bad, "-o", tmp_path / "out.csv"), bad)
    assert "no plate is loaded above 20 N on any frame" in line


@pytest.mark.parametrize("how", ["fz", "corners"])
def test_plate_read_upside_down_is_warned(
        tmp_path: Path, original: dict[str, np.ndarray], how: str) -> None:
    """Plate 1's Fz channel negated, or its CORNERS listed in reverse order (the plate's
    z axis up): its load points down (-665 N), no strike is found, and the right foot's
    first stance was lost with no word. Now a warning names the plate and the two causes;
    every other value as before."""
    def edit(c: Any) -> None:
        if how == "fz":
            a = c["data"]["analogs"].copy()
            a[:, 2, :] = -a[:, 2, :]
            c["data"]["analogs"] = a
        else:
            v = np.array(c["parameters"]["FORCE_PLATFORM"]["CORNERS"]["value"], dtype=float)
            v[:, :, 0] = v[:, ::-1, 0]
            _set(c, "FORCE_PLATFORM", "CORNERS", v)

    cols, caught = _kinetics(_rewrite(tmp_path, f"down_{how}.c3d", edit))
    down = [w for w in caught if "force plate 1's vertical force points down, to -665 N" in w]
    assert len(down) == 1, caught
    assert "ANALOG:SCALE" in down[0] and "CORNERS" in down[0]
    assert not any("plate 2's vertical" in w or "plate 4's vertical" in w for w in caught)
    for name, ref in original.items():
        both = np.isfinite(ref) & np.isfinite(cols[name])
        assert np.array_equal(cols[name][both], ref[both]), name


def test_no_real_plate_points_down() -> None:
    """The threshold's measure: the lowest vertical force of any plate of ../shared/data
    is -71 N (gait-pig-nz plate 3), far from -200 N; no real file gets the warning."""
    import glob

    from conftest import SHARED_DATA

    from gaitangles.kinetics import DOWNWARD_FORCE
    from gaitangles.kinetics.forceplate import plate_reactions

    files = sorted(glob.glob(str(SHARED_DATA / "**" / "*.c3d"), recursive=True))
    if not files:
        pytest.skip("../shared/data is absent on this machine")
    lowest = np.inf
    for f in files:
        t = ga.read_trial(f, analogs=True)
        if not t.force_plates or t.analogs is None:
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for r in plate_reactions(t.force_plates, t.analogs, t.analog_rate, t.rate,
                                     t.n_frames, limits=t.analog_limits,
                                     units=t.analog_units):
                z = r.force[:, 2]
                if np.isfinite(z).any():
                    lowest = min(lowest, float(np.nanmin(z)))
    assert -72.0 < lowest < -71.0
    assert lowest > -DOWNWARD_FORCE / 2


def test_two_plates_on_the_same_channels_are_refused(tmp_path: Path) -> None:
    """Plate 2's CHANNEL a copy of plate 1's: plate 1's forces were read as plate 2's
    too (the left foot lost its contact, silently)."""
    def edit(c: Any) -> None:
        v = np.array(c["parameters"]["FORCE_PLATFORM"]["CHANNEL"]["value"])
        v[:, 1] = v[:, 0]
        _set(c, "FORCE_PLATFORM", "CHANNEL", v)

    bad = _rewrite(tmp_path, "same_channels.c3d", edit)
    line = _error_line(_cli("kinetics", bad, "-o", tmp_path / "out.csv"), bad)
    assert "force plates 1 and 2 both name analog channel(s) [1, 2, 3, 4, 5, 6]" in line


# --- the EVENT group damaged --------------------------------------------------------------


@pytest.mark.parametrize(("name", "cut", "said"), [
    ("LABELS", 5, "LABELS holds 5, TIMES holds 13, CONTEXTS holds 13: 5 events are read"),
    ("CONTEXTS", 5, "LABELS holds 13, TIMES holds 13, CONTEXTS holds 5: 13 events are "
     "read, the last 8 without a side"),
    ("TIMES", 4, "LABELS holds 13, TIMES holds 4, CONTEXTS holds 13: 4 events are read"),
])
def test_event_arrays_of_different_lengths_are_warned(
        tmp_path: Path, name: str, cut: int, said: str) -> None:
    """EVENT:LABELS, CONTEXTS or TIMES shorter than EVENT:USED (13): the events past the
    shortest were dropped (or lost their side) with no word, and the kinetics computed
    the stances they bounded as swing (67 frames of the left foot's stance 449-515 with
    LABELS cut to 5)."""
    def edit(c: Any) -> None:
        v = c["parameters"]["EVENT"][name]["value"]
        v = np.asarray(v)[:, :cut] if name == "TIMES" else v[:cut]
        _set(c, "EVENT", name, v)

    bad = _rewrite(tmp_path, f"ev_{name}.c3d", edit)
    for engine in ("fast", "ezc3d"):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ga.read_trial(bad, engine=engine)
        lines = [str(w.message) for w in caught if "EVENT" in str(w.message)]
        assert len(lines) == 1 and str(bad) in lines[0], (engine, lines)
        assert f"EVENT:USED says 13 events, but EVENT:{said}" in " ".join(lines[0].split())


def test_real_event_groups_give_no_such_warning() -> None:
    import glob

    from conftest import SHARED_DATA

    files = sorted(glob.glob(str(SHARED_DATA / "**" / "*.c3d"), recursive=True))
    if not files:
        pytest.skip("../shared/data is absent on this machine")
    for f in files:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ga.read_trial(f)
        assert not [w for w in caught if "EVENT:" in str(w.message)], f


# --- ANALOG scaling damaged in the file's bytes (ezc3d rescales the samples it writes) ---


def _patch_parameter(src: Path, dst: Path, group: str, name: str,
                     values: list[float]) -> Path:
    """A byte copy of the Intel C3D ``src`` with the first ``len(values)`` numbers of
    parameter GROUP:NAME (float32 or int16) replaced: the samples stay the words
    recorded."""
    import struct

    buf = bytearray(src.read_bytes())
    p = (buf[0] - 1) * 512 + 4
    groups: dict[int, str] = {}
    while True:
        nchar, gid = struct.unpack("bb", buf[p : p + 2])
        label = buf[p + 2 : p + 2 + abs(nchar)].decode("latin1")
        q = p + 2 + abs(nchar)
        (step,) = struct.unpack("<h", buf[q : q + 2])
        if gid < 0:
            groups[-gid] = label
        elif groups.get(gid) == group and label == name:
            fmt = {4: "<f", 2: "<h"}[buf[q + 2]]
            size = struct.calcsize(fmt)
            start = q + 4 + buf[q + 3]
            for i, v in enumerate(values):
                word = v if fmt == "<f" else int(v)
                buf[start + size * i : start + size * (i + 1)] = struct.pack(fmt, word)
            dst.write_bytes(bytes(buf))
            return dst
        assert nchar != 0 and step != 0, f"{group}:{name} not found"
        p = q + step


def test_zero_scale_of_a_plates_channels_is_named(
        tmp_path: Path, original: dict[str, np.ndarray]) -> None:
    """ANALOG:SCALE 0 on plate 1's six channels: the plate read 0, its contact was lost
    with no word (every plate: "no strike" only). Now a warning names the plate, its
    channels and the parameter; the other plates' contacts are as before."""
    bad = _patch_parameter(shared_file(SMALL), tmp_path / "scale0.c3d", "ANALOG", "SCALE",
                           [0.0] * 6)
    cols, caught = _kinetics(bad)
    named = [w for w in caught if "force plate 1's analog channel(s) [1, 2, 3, 4, 5, 6] "
             "have ANALOG:SCALE x ANALOG:GEN_SCALE = 0" in w]
    assert len(named) == 1, caught
    assert not any("force plate 2's analog" in w for w in caught)
    for name, ref in original.items():
        both = np.isfinite(ref) & np.isfinite(cols[name])
        assert np.array_equal(cols[name][both], ref[both]), name
    # every plate: the CLI says why before its one error line
    allz = _patch_parameter(shared_file(SMALL), tmp_path / "gen0.c3d", "ANALOG",
                            "GEN_SCALE", [0.0])
    r = _cli("kinetics", allz, "-o", tmp_path / "out.csv")
    _error_line(r, allz)
    assert r.stderr.count("ANALOG:SCALE x ANALOG:GEN_SCALE = 0") == 4


def test_analog_rate_not_a_multiple_of_the_point_rate(tmp_path: Path) -> None:
    """ANALOG:RATE 1050 over 100 Hz frames (the header's 10 samples per frame): the
    samples per frame come from the rates rounded, as the file's words are laid out; the
    kinetics are the original's bit for bit (measured, not assumed)."""
    bad = _patch_parameter(shared_file(SMALL), tmp_path / "rate.c3d", "ANALOG", "RATE",
                           [1050.0])
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert _cli("kinetics", bad, "-o", a).returncode == 0
    assert _cli("kinetics", shared_file(SMALL), "-o", b).returncode == 0
    assert a.read_bytes() == b.read_bytes()


def test_integer_plates_with_no_offset_removed_say_so(tmp_path: Path) -> None:
    """PlugInC3D.c3d (Vicon Workstation, integer words, OFFSET about 2048, ZERO 1-10):
    ANALOG:OFFSET alone zeroed is harmless (ZERO's baseline removes it: the same CSV);
    with FORCE_PLATFORM:ZERO [0, 0] too, both plates carry about 1.5 kN on every frame.
    That error said "a foot partly on the plate" only; it now names the likely cause."""
    src = shared_file("c3d.org/sample09/PlugInC3D.c3d")
    no_off = _patch_parameter(src, tmp_path / "nooff.c3d", "ANALOG", "OFFSET", [0.0] * 12)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert _cli("kinetics", no_off, "--body-mass", "66.2", "-o", a).returncode == 0
    assert _cli("kinetics", src, "--body-mass", "66.2", "-o", b).returncode == 0
    assert a.read_bytes() == b.read_bytes()
    both = _patch_parameter(no_off, tmp_path / "both.c3d", "FORCE_PLATFORM", "ZERO",
                            [0.0, 0.0])
    line = _error_line(_cli("kinetics", both, "--body-mass", "66.2", "-o", a), both)
    assert line.count("loaded on every frame of the trial: an offset never removed? "
                      "(check ANALOG:OFFSET and FORCE_PLATFORM:ZERO)") == 2
    assert a.read_bytes() == b.read_bytes()  # the output of the failed run untouched


def test_capture_frames_past_the_headers_16_bits(tmp_path: Path) -> None:
    """A trial cut from a long capture: first capture frame 100249 (TRIAL's
    ACTUAL_START_FIELD words [34713, 1], the header's 16-bit first frame 100249 mod
    65536), the events 1000 s later: frames numbered 100249..., the contact lines in
    capture frames, every value the original's bit for bit."""
    def s16(x: int) -> int:
        return x - 65536 if x > 32767 else x

    def edit(c: Any) -> None:
        start, end = 100249, 100585
        c["header"]["points"]["first_frame"] = (start - 1) % 65536
        _set(c, "TRIAL", "ACTUAL_START_FIELD", np.array([s16(start & 0xFFFF), start >> 16]))
        _set(c, "TRIAL", "ACTUAL_END_FIELD", np.array([s16(end & 0xFFFF), end >> 16]))
        t = np.array(c["parameters"]["EVENT"]["TIMES"]["value"], dtype=float)
        t[1] += 1000.0
        _set(c, "EVENT", "TIMES", t)

    late = _rewrite(tmp_path, "late.c3d", edit)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    r = _cli("kinetics", late, "-o", a)
    assert r.returncode == 0 and "warning" not in r.stderr, r.stderr
    assert "plate 1 frames 100290-100355: R (auto)" in r.stderr
    assert _cli("kinetics", shared_file(SMALL), "-o", b).returncode == 0
    ra, rb = a.read_text().splitlines(), b.read_text().splitlines()
    assert ra[0] == rb[0] and len(ra) == len(rb) == 338
    for x, y in zip(ra[1:], rb[1:], strict=True):
        fx, rest_x = x.split(",", 1)
        fy, rest_y = y.split(",", 1)
        assert int(fx) == int(fy) + 100000 and rest_x == rest_y


def test_plates_declared_without_analog_channels(tmp_path: Path) -> None:
    """FORCE_PLATFORM:USED 4 but no analog channel (ANALOG:USED 0, an export without its
    analog data): the CLI told the user to "read it with read_trial(path, analogs=True)",
    Python advice that does not apply (it had). Now it says the file holds none."""
    def edit(c: Any) -> None:
        c["data"]["analogs"] = np.zeros((1, 0, c["data"]["points"].shape[2] * 10))
        an = c["parameters"]["ANALOG"]
        for k in ("LABELS", "DESCRIPTIONS", "UNITS"):
            an[k]["value"] = []
        for k in ("SCALE", "OFFSET", "GAIN"):
            an[k]["value"] = np.array([])
        an["USED"]["value"] = [0]

    bad = _rewrite(tmp_path, "no_analogs.c3d", edit)
    line = _error_line(_cli("kinetics", bad, "-o", tmp_path / "out.csv"), bad)
    assert "holds no analog channels (ANALOG:USED 0)" in line and "re-export" in line
    assert "read_trial" not in line
    # the library's own advice stays for a trial read without them
    t = ga.read_trial(shared_file(SMALL))
    with pytest.raises(NoForcePlatesError, match=r"read_trial\(path, analogs=True\)"):
        compute_kinetics(t)


def test_no_marker_anywhere_is_not_called_too_high(tmp_path: Path) -> None:
    """Every point NaN (a trial whose markers were deleted): each strike was "a foot
    partly on the plate (nearest marker none: every foot marker more than 300 mm above
    it)", the wrong cause (a missing marker was taken for one too high)."""
    def edit(c: Any) -> None:
        p = c["data"]["points"].copy()
        p[:3] = np.nan
        c["data"]["points"] = p

    bad = _rewrite(tmp_path, "no_points.c3d", edit)
    line = _error_line(_cli("kinetics", bad, "-o", tmp_path / "out.csv"), bad)
    assert "300 mm above" not in line and "partly on the plate" not in line
    assert line.count("both feet's positions are unknown at the strike's peak") == 3


def test_body_mass_stored_as_no_number_is_named(tmp_path: Path) -> None:
    """PROCESSING:Bodymass NaN, or the word 'sixty': the error said it was "absent"."""
    nan = _patch_parameter(shared_file(SMALL), tmp_path / "nan.c3d", "PROCESSING",
                           "Bodymass", [float("nan")])
    line = _error_line(_cli("kinetics", nan, "-o", tmp_path / "out.csv"), nan)
    assert "PROCESSING:Bodymass is nan, not a mass" in line and "--body-mass KG" in line

    def edit(c: Any) -> None:
        del c["parameters"]["PROCESSING"]["Bodymass"]
        c.add_parameter("PROCESSING", "Bodymass", ["sixty"])

    word = _rewrite(tmp_path, "word.c3d", edit)
    line = _error_line(_cli("kinetics", word, "-o", tmp_path / "out.csv"), word)
    assert "PROCESSING:Bodymass is 'sixty', not a mass" in line
