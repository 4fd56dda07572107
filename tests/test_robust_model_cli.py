"""The Plug-in Gait model path from physical markers (``calibrate``, ``angles --model
plugingait --static/--vsk/--mp/--subject-file``) and the event inputs, on real files
damaged the ways labs' files are: each case an input that gave a silently wrong value, a
misleading message or a traceback before.

Every damaged input is built in ``tmp_path`` from a real file of ../shared/data (a VSK, an
MP file, a C3D re-written by ezc3d with one thing changed); the oracle is the result of the
undamaged file, where the damage should not matter.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import shared_file

from gaitangles.errors import InvalidFileError
from gaitangles.subject import read_mp, read_vsk

pytestmark = pytest.mark.reference

MP = "c3d.org/sample09/42798.mp"
VSK = "pyCGM/Test_Files/Test.vsk"
STATIC = "BTKData/PiG/PiG_Calibration3_FF.c3d"
MOTION = "BTKData/PiG/PiG_Motion3_FF.c3d"
FOOT_FLAT = ("--subject", "LFootFlat=1", "--subject", "RFootFlat=1")


def _cli(*args: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gaitangles", *map(str, args)],
                          capture_output=True, text=True, timeout=600)


def _rewrite(src: str, out: Path, edit: Callable[[Any], None]) -> Path:
    ezc3d = pytest.importorskip("ezc3d")
    c = ezc3d.c3d(str(shared_file(src)))
    edit(c)
    c.write(str(out))
    return out


def _relabel(change: Callable[[str], str]) -> Callable[[Any], None]:
    def edit(c: Any) -> None:
        labels = c["parameters"]["POINT"]["LABELS"]["value"]
        c["parameters"]["POINT"]["LABELS"]["value"] = [change(lab) for lab in labels]
    return edit


# ------------------------------------------------------------------------- MP files
def test_mp_decimal_comma_is_refused_not_cut(tmp_path: Path) -> None:
    # before: '$LLegLength = 1040,5' was read as 1040 without a word
    text = shared_file(MP).read_text()
    assert "$LLegLength = 1040 " in text
    bad = tmp_path / "comma.mp"
    bad.write_text(text.replace("$LLegLength = 1040 ", "$LLegLength = 1040,5 "))
    with pytest.raises(InvalidFileError, match=r"comma\.mp: line 3: \$LLegLength = '1040,5'"
                       r" is not a number \(a decimal comma\? write 1040\.5\)"):
        read_mp(bad)
    r = _cli("angles", shared_file("c3d.org/sample09/PlugInC3D.c3d"), "--model", "plugingait",
             "--mp", bad, "-o", tmp_path / "a.csv")
    assert r.returncode == 1, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("gaitangles: error: ") and "comma.mp" in last and "1040.5" in last
    assert "Traceback" not in r.stderr and not (tmp_path / "a.csv").exists()


def test_mp_with_a_bom_keeps_its_first_parameter(tmp_path: Path) -> None:
    # before: the BOM hid the first line's parameter (here LLegLength): it came from
    # another source or was missing
    lines = [ln for ln in shared_file(MP).read_text().splitlines()
             if not ln.startswith(("$Bodymass", "$Height"))]
    assert lines[0].startswith("$LLegLength")
    bom = tmp_path / "bom.mp"
    bom.write_bytes(b"\xef\xbb\xbf" + ("\r\n".join(lines) + "\r\n").encode())
    plain = read_mp(shared_file(MP))
    got = read_mp(bom)
    assert got["LLegLength"] == 1040.0
    assert got == {k: v for k, v in plain.items() if k not in ("Bodymass", "Height")}


def test_mp_duplicate_key_with_two_values_is_refused(tmp_path: Path) -> None:
    # before: the later line won silently
    dup = tmp_path / "dup.mp"
    dup.write_text(shared_file(MP).read_text() + "$LLegLength = 900\n")
    with pytest.raises(InvalidFileError, match=r"dup\.mp: \$LLegLength is given twice, 1040 "
                       r"on line 3 and 900 on line 22"):
        read_mp(dup)
    same = tmp_path / "same.mp"  # the same value twice is harmless
    same.write_text(shared_file(MP).read_text() + "$LLegLength = 1040\n")
    assert read_mp(same) == read_mp(shared_file(MP))


def test_mp_angles_still_converted_to_radians() -> None:
    got = read_mp(shared_file(MP))
    assert got["LTibialTorsion"] == pytest.approx(math.radians(-19), abs=1e-15)
    assert got["RLegLength"] == 1040.0


# ------------------------------------------------------------------------- VSK files
def test_vsk_decimal_comma_is_refused_not_skipped(tmp_path: Path) -> None:
    # before: VALUE="877,5" was skipped and the static's PROCESSING 877 used silently
    text = shared_file(VSK).read_text()
    assert 'NAME="LeftLegLength" VALUE="877"' in text
    bad = tmp_path / "comma.vsk"
    bad.write_text(text.replace('NAME="LeftLegLength" VALUE="877"',
                                'NAME="LeftLegLength" VALUE="877,5"'))
    with pytest.raises(InvalidFileError, match=r"comma\.vsk: parameter LeftLegLength has "
                       r"VALUE='877,5', not a number \(a decimal comma\? write 877\.5\)"):
        read_vsk(bad)


def test_vsk_with_bom_and_crlf_reads_as_the_original(tmp_path: Path) -> None:
    raw = shared_file(VSK).read_bytes()
    v = tmp_path / "bomcrlf.vsk"
    v.write_bytes(b"\xef\xbb\xbf" + raw.replace(b"\r\n", b"\n").replace(b"\n", b"\r\n"))
    assert read_vsk(v) == read_vsk(shared_file(VSK))


def test_vsk_twice_the_same_parameter_with_two_values_is_refused(tmp_path: Path) -> None:
    text = shared_file(VSK).read_text()
    extra = '<StaticParameter NAME="LeftLegLength" VALUE="900"/>\n\t</Parameters>'
    dup = tmp_path / "dup.vsk"
    dup.write_text(text.replace("</Parameters>", extra, 1))
    with pytest.raises(InvalidFileError, match=r"dup\.vsk: parameter LeftLegLength is given "
                       r"twice, as 877 and 900"):
        read_vsk(dup)


# ------------------------------------------------------------------------- subject files
def _calibrated(tmp_path: Path) -> dict[str, Any]:
    r = _cli("calibrate", shared_file(STATIC), "-o", tmp_path / "subject.json", *FOOT_FLAT)
    assert r.returncode == 0, r.stderr
    doc: dict[str, Any] = json.loads((tmp_path / "subject.json").read_text())
    assert doc["parameters"]["LKneeWidth"] == 102.0
    return doc


def test_subject_file_with_a_misspelt_name_is_refused(tmp_path: Path) -> None:
    # before: 'LKneeWidht' was ignored and LKneeWidth taken from the trial's PROCESSING
    doc = _calibrated(tmp_path)
    doc["parameters"]["LKneeWidht"] = doc["parameters"].pop("LKneeWidth") + 8
    bad = tmp_path / "typo.json"
    bad.write_text(json.dumps(doc))
    r = _cli("angles", shared_file(MOTION), "--model", "plugingait", "--subject-file", bad,
             *FOOT_FLAT, "-o", tmp_path / "a.csv")
    assert r.returncode == 1
    assert r.stderr.strip().splitlines()[-1] == (
        f"gaitangles: error: {bad}: 'LKneeWidht' is not a Plug-in Gait subject parameter; "
        "did you mean 'LKneeWidth'? Correct the name (an unknown name is not used)")
    assert not (tmp_path / "a.csv").exists()


def test_subject_file_unknown_names_far_from_any_parameter_are_ignored(tmp_path: Path) -> None:
    # already correct: extra notes ('FooBar') do not change the angles
    doc = _calibrated(tmp_path)
    base = _cli("angles", shared_file(MOTION), "--model", "plugingait", "--subject-file",
                tmp_path / "subject.json", *FOOT_FLAT, "-o", tmp_path / "base.csv")
    doc["parameters"]["FooBar"] = 3
    (tmp_path / "extra.json").write_text(json.dumps(doc))
    r = _cli("angles", shared_file(MOTION), "--model", "plugingait", "--subject-file",
             tmp_path / "extra.json", *FOOT_FLAT, "-o", tmp_path / "x.csv")
    assert base.returncode == r.returncode == 0, r.stderr
    assert (tmp_path / "x.csv").read_bytes() == (tmp_path / "base.csv").read_bytes()


def test_subject_file_two_spellings_with_two_values_are_refused(tmp_path: Path) -> None:
    # before: {"LKneeWidth": 102, "LeftKneeWidth": 110} used 110 without a word
    conf = tmp_path / "conf.json"
    conf.write_text(json.dumps({"LKneeWidth": 102, "LeftKneeWidth": 110}))
    from gaitangles.subject import read_subject_file

    with pytest.raises(InvalidFileError, match=r"conf\.json: LKneeWidth is given twice, "
                       r"'LKneeWidth': 102 and 'LeftKneeWidth': 110; keep one of them"):
        read_subject_file(conf)
    (tmp_path / "ok.json").write_text(json.dumps({"LKneeWidth": 102, "LeftKneeWidth": 102}))
    assert read_subject_file(tmp_path / "ok.json") == {"LKneeWidth": 102.0}


@pytest.mark.parametrize("value,needle", [
    (-102, "LKneeWidth = -102 (from "),
    (0.102, "it looks like m: 0.102 m is 102 mm"),
    ("102,0", "'LKneeWidth' is \"102,0\", not a number"),
])
def test_subject_file_bad_values_are_one_line(tmp_path: Path, value: object, needle: str
                                              ) -> None:
    # already correct: negative, metres, a decimal comma
    doc = _calibrated(tmp_path)
    doc["parameters"]["LKneeWidth"] = value
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    r = _cli("angles", shared_file(MOTION), "--model", "plugingait", "--subject-file",
             tmp_path / "bad.json", *FOOT_FLAT, "-o", tmp_path / "a.csv")
    assert r.returncode == 1 and "Traceback" not in r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("gaitangles: error: ") and needle in last, last
    assert "bad.json" in last


# ------------------------------------------------------------------------- marker labels
def test_lower_case_labels_give_the_same_angles_with_a_warning(tmp_path: Path) -> None:
    # before: 'the trial holds only virtual markers (none of the model's physical markers
    # LASI, RASI...)' for a dynamic labelled lasi, rasi...; and calibrate: 'marker LASI is
    # missing'
    lower = _relabel(str.lower)
    static = _rewrite(STATIC, tmp_path / "static.c3d", lambda c: None)
    motion = _rewrite(MOTION, tmp_path / "motion.c3d", lambda c: None)
    lstatic = _rewrite(STATIC, tmp_path / "lstatic.c3d", lower)
    lmotion = _rewrite(MOTION, tmp_path / "lmotion.c3d", lower)
    base = _cli("angles", motion, "--model", "plugingait", "--static", static, *FOOT_FLAT,
                "-o", tmp_path / "base.csv")
    assert base.returncode == 0, base.stderr
    r = _cli("angles", lmotion, "--model", "plugingait", "--static", lstatic, *FOOT_FLAT,
             "-o", tmp_path / "lower.csv")
    assert r.returncode == 0, r.stderr
    assert "lmotion.c3d: marker labels in another case read as the model's: lasi as LASI" \
        in r.stderr
    assert "lstatic.c3d: marker labels in another case" in r.stderr
    assert (tmp_path / "lower.csv").read_bytes() == (tmp_path / "base.csv").read_bytes()
    c0 = _cli("calibrate", static, "-o", tmp_path / "s.json", *FOOT_FLAT)
    c1 = _cli("calibrate", lstatic, "-o", tmp_path / "l.json", *FOOT_FLAT)
    assert c0.returncode == 0 and c1.returncode == 0, c1.stderr
    p0 = json.loads((tmp_path / "s.json").read_text())["parameters"]
    p1 = json.loads((tmp_path / "l.json").read_text())["parameters"]
    assert p0 == p1 and np.isfinite(p1["LStaticPlantFlex"])


def test_prefix_and_trailing_spaces_do_not_change_the_angles(tmp_path: Path) -> None:
    # already correct: a static with 'Subj:' labels against a dynamic without, and labels
    # padded with spaces, give the undamaged run's angles bit for bit
    static = _rewrite(STATIC, tmp_path / "static.c3d", lambda c: None)
    motion = _rewrite(MOTION, tmp_path / "motion.c3d", lambda c: None)
    pstatic = _rewrite(STATIC, tmp_path / "pstatic.c3d", _relabel(lambda s: "Subj:" + s))
    tmotion = _rewrite(MOTION, tmp_path / "tmotion.c3d", _relabel(lambda s: s + "  "))
    base = _cli("angles", motion, "--model", "plugingait", "--static", static, *FOOT_FLAT,
                "-o", tmp_path / "base.csv")
    r = _cli("angles", tmotion, "--model", "plugingait", "--static", pstatic, *FOOT_FLAT,
             "-o", tmp_path / "x.csv")
    assert base.returncode == 0 and r.returncode == 0, r.stderr
    assert (tmp_path / "x.csv").read_bytes() == (tmp_path / "base.csv").read_bytes()


# ------------------------------------------------------------------------- statics
def _blank(*names: str) -> Callable[[Any], None]:
    def edit(c: Any) -> None:
        labels = c["parameters"]["POINT"]["LABELS"]["value"]
        for n in names:
            c["data"]["points"][:3, labels.index(n), :] = np.nan
    return edit


@pytest.mark.parametrize("blank,needle", [
    (("LKAX", "LKD1", "LKD2"), "LKAX, LKD1, LKD2 hold no sample in any frame; the L knee "
     "alignment device calibration (thigh and shank rotation) needs LASI, RASI, LTHI, LKAX, "
     "LKD1, LKD2, LANK, LTIB: calibrate on a static where they are seen"),
    (("RKD1",), "RKD1 holds no sample in any frame; the R knee alignment device"),
])
def test_kad_static_with_a_kad_marker_never_seen_names_it(
    tmp_path: Path, blank: tuple[str, ...], needle: str
) -> None:
    # before: 'no frame has the markers needed for the L thigh rotation', naming none
    static = _rewrite("openma-data/plugingait/PiGKad_Calibration.c3d", tmp_path / "kad.c3d",
                      _blank(*blank))
    r = _cli("calibrate", static)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith(f"gaitangles: error: {static.name}: {needle}"), last


def test_kad_static_intact_calibrates() -> None:
    # already correct, the undamaged oracle of the case above
    r = _cli("calibrate", shared_file("openma-data/plugingait/PiGKad_Calibration.c3d"))
    assert r.returncode == 0, r.stderr
    p = json.loads(r.stdout)["parameters"]
    assert abs(p["LThighRotation"]) > 0 and np.isfinite(p["RShankRotation"])


def test_static_with_an_asis_never_seen_names_it(tmp_path: Path) -> None:
    # before: numpy's 'Mean of empty slice' warning, then an error about the L leg only
    static = _rewrite(STATIC, tmp_path / "noasi.c3d", _blank("LASI"))
    r = _cli("calibrate", static)
    assert r.returncode == 1
    assert "Mean of empty slice" not in r.stderr
    assert r.stderr.strip().splitlines()[-1] == (
        "gaitangles: error: noasi.c3d: marker 'LASI' is labelled but holds no sample in any "
        "frame; the static calibration needs it for the inter-ASIS distance and the pelvis")


def test_static_that_is_a_walk_is_warned_about(tmp_path: Path) -> None:
    # already correct
    r = _cli("calibrate", shared_file(MOTION), *FOOT_FLAT)
    assert r.returncode == 0
    assert "the static trial moves" in r.stderr and "is it a walking trial?" in r.stderr


# ------------------------------------------------------------------------- events
def _contexts(change: Callable[[str], str]) -> Callable[[Any], None]:
    def edit(c: Any) -> None:
        ev = c["parameters"]["EVENT"]["CONTEXTS"]
        ev["value"] = [change(x) for x in ev["value"]]
    return edit


def test_general_context_foot_events_are_named_not_dropped_silently(tmp_path: Path) -> None:
    # before: 'events' printed the header only, exit 0, no word on stderr
    gen = _rewrite(MOTION, tmp_path / "general.c3d", _contexts(lambda x: "General"))
    r = _cli("events", gen)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "side,event,frame,time"
    assert ("general.c3d: 12 Foot Off/Foot Strike event(s) with context 'General' name no "
            "foot and are left out; set their context to Left or Right") in r.stderr
    assert "pass --detect" in r.stderr


def test_lower_case_contexts_give_the_stored_events(tmp_path: Path) -> None:
    # already correct: 'left'/'right' read as Left/Right
    same = _rewrite(MOTION, tmp_path / "same.c3d", lambda c: None)
    low = _rewrite(MOTION, tmp_path / "low.c3d", _contexts(str.lower))
    a, b = _cli("events", same), _cli("events", low)
    assert a.returncode == b.returncode == 0
    assert a.stdout == b.stdout and len(a.stdout.splitlines()) == 13
    assert "warning" not in b.stderr


def test_no_event_group_says_so_and_names_detect(tmp_path: Path) -> None:
    def drop(c: Any) -> None:
        del c["parameters"]["EVENT"]
    noev = _rewrite(MOTION, tmp_path / "noev.c3d", drop)
    r = _cli("events", noev)
    assert r.returncode == 0
    assert r.stdout.strip() == "side,event,frame,time"
    assert "noev.c3d: no events stored; pass --detect to find them from the markers" \
        in r.stderr
    d = _cli("events", noev, "--detect")  # the markers are all there
    assert d.returncode == 0 and len(d.stdout.splitlines()) > 4, d.stderr


def _rotate(rot: np.ndarray) -> Callable[[Any], None]:
    def edit(c: Any) -> None:
        p = c["data"]["points"]
        p[:3] = np.einsum("ij,jkl->ikl", rot, p[:3])
    return edit


def _treadmill(c: Any) -> None:
    labels = c["parameters"]["POINT"]["LABELS"]["value"]
    p = c["data"]["points"]
    pelvis = (p[:3, labels.index("LASI")] + p[:3, labels.index("RASI")]) / 2
    drift = pelvis[:2] - pelvis[:2, :1]
    p[:2] -= drift[:, None, :]


@pytest.mark.parametrize("name,edit", [
    ("negx", _rotate(np.diag([-1.0, -1.0, 1.0]))),
    ("alongy", _rotate(np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))),
    ("treadmill", _treadmill),
])
def test_detect_does_not_depend_on_direction_or_progression(
    tmp_path: Path, name: str, edit: Callable[[Any], None]
) -> None:
    # already correct: walking in -X, along Y, or on the spot (the pelvis held still)
    # gives the events of the original walk
    same = _rewrite(MOTION, tmp_path / "same.c3d", lambda c: None)
    moved = _rewrite(MOTION, tmp_path / f"{name}.c3d", edit)
    a, b = _cli("events", same, "--detect"), _cli("events", moved, "--detect")
    assert a.returncode == b.returncode == 0, b.stderr
    assert len(a.stdout.splitlines()) == 12
    assert b.stdout == a.stdout


def test_detect_on_a_static_warns_and_lists_nothing() -> None:
    r = _cli("events", shared_file(STATIC), "--detect")
    assert r.returncode == 0
    assert r.stdout.strip() == "side,event,frame,time"
    assert "no gait events detected: the subject does not walk" in r.stderr


def test_subject_file_with_a_bom_is_read(tmp_path: Path) -> None:
    # before: 'Unexpected UTF-8 BOM', exit 1 (Notepad's "UTF-8" writes one)
    from gaitangles.subject import read_subject_file

    f = tmp_path / "bom.json"
    f.write_bytes(b"\xef\xbb\xbf" + json.dumps({"LeftLegLength": 920}).encode())
    assert read_subject_file(f) == {"LLegLength": 920.0}


@pytest.mark.parametrize("src,needle", [
    (VSK, "it is XML: give a VSK with --vsk VSK"),
    (MP, "it holds '$Name = value' lines: give an MP file with --mp MP"),
])
def test_vsk_or_mp_given_as_subject_file_names_the_right_option(
    tmp_path: Path, src: str, needle: str
) -> None:
    r = _cli("angles", shared_file(MOTION), "--model", "plugingait", "--subject-file",
             shared_file(src), "-o", tmp_path / "a.csv")
    assert r.returncode == 1
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith(f"gaitangles: error: {shared_file(src)}: not a readable subject "
                           "JSON file") and last.endswith(needle), last


def test_subject_option_decimal_comma_names_the_fix() -> None:
    r = _cli("angles", shared_file(MOTION), "--model", "plugingait", "--subject",
             "LeftLegLength=920,5")
    assert r.returncode == 2
    assert r.stderr.strip().endswith("the value '920,5' is not a number (a decimal comma? "
                                     "write 920.5)")


def test_vsk_cut_and_in_metres_are_one_line(tmp_path: Path) -> None:
    # already correct
    text = shared_file(VSK).read_text()
    cut = tmp_path / "cut.vsk"
    cut.write_text(text[:3000])
    metres = tmp_path / "m.vsk"
    metres.write_text(text.replace('NAME="LeftLegLength" VALUE="877"',
                                   'NAME="LeftLegLength" VALUE="0.877"'))
    static = shared_file("pyCGM/Test_Files/Static_trial.c3d")
    motion = shared_file("pyCGM/Test_Files/Movement_trial.c3d")
    for vsk, needle in ((cut, "cut.vsk: not a readable VSK (XML) file"),
                        (metres, "it looks like m: 0.877 m is 877 mm")):
        r = _cli("angles", motion, "--model", "plugingait", "--static", static, "--vsk", vsk,
                 "-o", tmp_path / "a.csv")
        assert r.returncode == 1 and "Traceback" not in r.stderr
        assert needle in r.stderr.strip().splitlines()[-1]
    assert not (tmp_path / "a.csv").exists()
