"""docs/validation-kinetics.md is what the code computes: every figure recomputed."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest
from conftest import REPO, SHARED_DATA


def _script():
    spec = importlib.util.spec_from_file_location(
        "validation_kinetics", REPO / "scripts" / "validation_kinetics.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_kinetics_table_reproduces() -> None:
    if not SHARED_DATA.exists():
        pytest.skip("../shared/data absent: the table cannot be recomputed")
    mod = _script()
    stored_all = json.loads((REPO / "docs" / "validation-kinetics.json").read_text())
    stored = stored_all["files"]
    rows = mod.build(SHARED_DATA)
    pairs = mod.pair_rows(SHARED_DATA, rows)
    assert [r["file"] for r in rows] == [r["file"] for r in stored]
    for new, old in zip(rows, stored, strict=True):
        for fam in mod.FAMILIES:
            a, b = new["worst"][fam], old["worst"][fam]
            assert (a is None) == (b is None), (new["file"], fam)
            if a is not None:
                assert a == pytest.approx(b, rel=1e-6, abs=1e-12), (new["file"], fam)
        assert new["contacts"] == old["contacts"]
        assert new["causes"] == old["causes"]
        for key in ("worst_five", "worst_spline"):  # the five-point and quintic columns
            for fam in mod.FAMILIES:
                a, b = new[key][fam], old[key][fam]
                assert (a is None) == (b is None), (new["file"], key, fam)
                if a is not None:
                    assert a == pytest.approx(b, rel=1e-6, abs=1e-12), (new["file"], key, fam)
        for side in "LR":  # the foot's GCV and fitted smoothing
            a, b = new["foot_log10p"][side], old["foot_log10p"][side]
            assert (a is None) == (b is None) and (
                a is None or a == pytest.approx(b, abs=0.011)), new["file"]
        for side in "LR":
            for a, b in zip(new["ankle_force"][side], old["ankle_force"][side], strict=True):
                assert (a is None) == (b is None) and (
                    a is None or a == pytest.approx(b, rel=1e-6, abs=1e-12)), new["file"]
    # the physical-marker path covers every file of the bones' table
    assert [p["file"] for p in pairs] == [r["file"] for r in rows]
    assert [p["file"] for p in pairs] == [p["file"] for p in stored_all["pairs"]]
    for new, old in zip(pairs, stored_all["pairs"], strict=True):
        for fam in mod.FAMILIES:
            a, b = new["worst"][fam], old["worst"][fam]
            assert (a is None) == (b is None), (new["file"], fam)
            if a is not None:
                assert a == pytest.approx(b, rel=1e-6, abs=1e-12), (new["file"], fam)
        assert new["static"] == old["static"]
        assert new["bones_mm"] == pytest.approx(old["bones_mm"], rel=1e-6, abs=1e-9)
        assert new["bones_deg"] == pytest.approx(old["bones_deg"], rel=1e-6, abs=1e-9)
        assert new["causes"] == old["causes"]
        a, b = new["motion_calibration"], old["motion_calibration"]
        assert (a is None) == (b is None), new["file"]
        if a is not None:
            for fam in mod.FAMILIES:
                assert (a["worst"][fam] is None) == (b["worst"][fam] is None)
                if a["worst"][fam] is not None:
                    assert a["worst"][fam] == pytest.approx(b["worst"][fam], rel=1e-6,
                                                            abs=1e-12), (new["file"], fam)
    md = (REPO / "docs" / "validation-kinetics.md").read_text()
    assert md == mod.markdown(rows, pairs)


def test_ground_reaction_at_the_float32_floor_everywhere() -> None:
    """The claim of the table's summary: GRF and NormalisedGRF <= 1e-6 of the range, from
    the bones and from the physical-marker model."""
    stored = json.loads((REPO / "docs" / "validation-kinetics.json").read_text())["files"]
    assert len(stored) >= 20
    for r in stored:
        assert r["worst"]["GroundReactionForce"] <= 1e-6, r["file"]
        assert r["worst"]["NormalisedGRF"] <= 1e-6, r["file"]
    pairs = json.loads((REPO / "docs" / "validation-kinetics.json").read_text())["pairs"]
    assert len(pairs) >= 10
    for p in pairs:
        assert p["worst"]["GroundReactionForce"] <= 1e-6, p["file"]


def test_differentiation_findings() -> None:
    """The docs' claims about the three differentiations, on the stored figures: the
    default (gcv-spline, GCVSPL's search) keeps the five files at the goal with the
    five-point differences there and takes PiG_Motion4, FunctionalWalk, PiGKad_Motion,
    PiG_Motion-FlatFoot-One and -Full (five-point: above the acceptance) and HC040A40
    (five-point: within it) to it; no file is above the acceptance; the interpolating
    spline takes HC002D06 and HC030A05 above the goal. On FlatFoot-Full, whose feet have
    two GCV minima each, GCVSPL's walk takes the right foot to interpolation (the
    interpolating spline's figure, below 1e-4) and the left to its local minimum (below
    1e-4, where the interpolating spline misses by 3.4e-2), as Nexus did."""
    rows = {r["file"]: r for r in
            json.loads((REPO / "docs" / "validation-kinetics.json").read_text())["files"]}

    def worst(r: dict, key: str) -> float:
        return max(v for v in r[key].values() if v is not None)

    for r in rows.values():
        if worst(r, "worst_five") <= 1e-3:
            assert worst(r, "worst") <= 1e-3, r["file"]
    for rel in ("openma-data/plugingait/PiG_Motion4_noFF_noHO.c3d",
                "BTKData/others/FunctionalWalk.c3d",
                "openma-data/plugingait/PiGKad_Motion.c3d",
                "BTKData/PiG/PiG_Motion-FlatFoot-One.c3d",
                "BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d"):
        assert worst(rows[rel], "worst_five") > 1e-2, rel
        assert worst(rows[rel], "worst") <= 1e-3, rel
    # HC040A40 (no events): its stances off the plates, detected from the markers, are
    # empty now and no longer compared; the five-point figure went from 1.0e-2 to 5.5e-3
    rel = "biomechZoo/HC040A/Turn/HC040A40.c3d"
    assert 1e-3 < worst(rows[rel], "worst_five") <= 1e-2, rel
    assert worst(rows[rel], "worst") <= 1e-3, rel
    assert not [f for f, r in rows.items() if worst(r, "worst") > 1e-2]
    for rel in ("biomechZoo/HC002D/Straight/HC002D06.c3d",
                "biomechZoo/HC030A/Straight/HC030A05.c3d"):
        assert worst(rows[rel], "worst") <= 1e-3 < worst(rows[rel], "worst_spline"), rel
    full = rows["BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d"]
    gcv, five, spline = full["ankle_force"]["R"]
    assert gcv < 1e-4 and spline < 1e-4 and five > 0.1
    gcv, five, spline = full["ankle_force"]["L"]
    assert gcv < 1e-4 < spline


def test_chosen_smoothing_is_nexus_where_gcv_smooths() -> None:
    """Every foot where GCVSPL's search smooths (log10 p above -6, its walk's end): the
    ``p`` chosen equals the one fitted to Nexus's ankle force to 0.02 in log10 p (7 of
    the 10, FlatFoot-Full's left among them; test_small's left and HC030A22's are the
    smooth-bones cause of the table); where it interpolates, Nexus's fitted p is
    the interpolating end too on the rough-data files (FlatFoot-Full right, -Hole left,
    FunctionalWalk right: fitted below -5)."""
    rows = {r["file"]: r for r in
            json.loads((REPO / "docs" / "validation-kinetics.json").read_text())["files"]}
    smoothed = 0
    for r in rows.values():
        for side in "LR":
            lp = r["foot_log10p"][side]
            if lp is None or lp[0] <= -6.0:
                continue
            smoothed += 1
            if r["file"] in ("gaitalytics/test_small.c3d", "biomechZoo/HC030A/Turn/HC030A22.c3d"):
                continue  # smooth Nexus 2.x bones: GCV's p is not Nexus's (SMOOTHING_CAUSE)
            assert lp[0] == pytest.approx(lp[1], abs=0.02), (r["file"], side)
    assert smoothed == 10
    for rel, side in (("BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d", "R"),
                      ("BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d", "L"),
                      ("BTKData/others/FunctionalWalk.c3d", "R")):
        gcv, fitted = rows[rel]["foot_log10p"][side]
        assert gcv <= -6.0 and fitted < -5.0, (rel, side)


def test_static_nexus_did_not_use_is_warned_and_measured() -> None:
    """From the physical markers, the two rows above the goal are the two whose static the
    CalibrationWarning names (HC040A04); with the motion file's stored calibration, as the
    warning advises, both reach the goal (bones to 1e-3 mm / 2e-4 deg). No other row warns."""
    pairs = json.loads((REPO / "docs" / "validation-kinetics.json").read_text())["pairs"]
    warned = [p["file"] for p in pairs if p["motion_calibration"] is not None]
    assert warned == ["biomechZoo/HC040A/Straight/HC040A14.c3d",
                      "biomechZoo/HC040A/Turn/HC040A40.c3d"]
    above = [p["file"] for p in pairs
             if max(v for v in p["worst"].values() if v is not None) > 1e-2]
    assert above == warned
    for p in pairs:
        m = p["motion_calibration"]
        if m is not None:
            assert max(v for v in m["worst"].values() if v is not None) <= 1e-3, p["file"]
            assert m["bones_mm"] < 1e-3 and m["bones_deg"] < 2e-4, p["file"]


def test_every_file_above_the_goal_names_a_cause() -> None:
    stored = json.loads((REPO / "docs" / "validation-kinetics.json").read_text())
    for r in stored["files"] + stored["pairs"]:
        if any(v is not None and v > 1e-3 for v in r["worst"].values()):
            assert r["causes"], r["file"]


def test_script_runs_on_a_copy(tmp_path: Path) -> None:
    """The generator refuses a missing data folder with a one-line message."""
    import subprocess
    import sys

    p = subprocess.run([sys.executable, str(REPO / "scripts" / "validation_kinetics.py"),
                        "--data", str(tmp_path / "nowhere")], capture_output=True, text=True)
    assert p.returncode == 1 and "not found" in p.stderr
