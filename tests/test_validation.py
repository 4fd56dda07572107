"""docs/validation.md reproduces: every figure is recomputed from ../shared/data."""

from __future__ import annotations

import json

import numpy as np
import pytest
import validation
from conftest import REPO, SHARED_DATA

TABLE = json.loads((REPO / "docs" / "validation.json").read_text())
C3D_ROWS = [r for r in TABLE if "seed" in r]

pytestmark = pytest.mark.reference


def _needs(rel: str):
    p = SHARED_DATA / rel
    if not p.exists():
        pytest.skip(f"{rel}: ../shared/data is absent on this machine")
    return p


@pytest.mark.parametrize("row", C3D_ROWS, ids=[r["file"] for r in C3D_ROWS])
def test_table_figures_reproduce(row):
    path = _needs(row["file"])
    (now,) = validation.rows_for(path, SHARED_DATA)
    for key in ("seed", "nexus", "nexus-reduced"):
        assert set(now[key]) == set(row[key]), key
        for joint, pinned in row[key].items():
            np.testing.assert_allclose(now[key][joint], pinned, rtol=1e-6, atol=1e-12,
                                       err_msg=f"{key} {joint}")
    assert validation.causes(now) == row["causes"]


# The acceptance bounds of the issue, checked on the pinned table, with the listed causes
FLOAT_NEXUS = [r for r in C3D_ROWS if r["storage"] == "float" and "nexus" in r["software"].lower()]


@pytest.mark.parametrize("row", FLOAT_NEXUS, ids=[r["file"] for r in FLOAT_NEXUS])
def test_nexus_from_bones_within_2e4_or_explained(row):
    worst = max(row["nexus"].values())
    if worst > 2e-4:  # KAD-Med statics; turning walks near the foot's gimbal point
        assert row["causes"], f"{row['file']}: {worst:.1e} deg above the floor without a cause"
        assert "KadMed_Calibration" in row["file"] or "/Turn/" in row["file"]
        if "/Turn/" in row["file"]:  # the figure scaled by its condition is at the floor
            assert row["nexus_foot_cos_e2_scaled"] <= 2e-4
            assert all(v <= 2e-4 for j, v in row["nexus"].items()
                       if j != "FootProgress" and not ("HC002D25" in row["file"]
                                                      and j == "Knee")), row["nexus"]
    else:
        assert worst <= 2e-4


@pytest.mark.parametrize("row", FLOAT_NEXUS, ids=[r["file"] for r in FLOAT_NEXUS])
def test_nexus_reduced_within_1e3_or_explained(row):
    worst = max(row["nexus-reduced"].values())
    assert worst <= 1e-3 or row["causes"], row["file"]


#: Files where the seed exceeds 1e-3 deg with torsion 0 (causes in docs/validation.md):
#: test_small (stored KNE off the chord plane, 3.4e-3), FlatFoot-Hole (float32 floor,
#: 1.05e-3), the KAD-Med statics (Nexus's ankle uses another shank axis, 1.5e-2).
EXPLAINED_SEED_EXCEPTIONS = ("test_small", "FlatFoot-Hole", "KadMed_Calibration")


def test_seed_within_1e3_where_torsion_zero():
    """The issue's bound for the seed: tibial torsion 0, flexion < 90 deg, float Nexus files."""
    checked = 0
    for r in FLOAT_NEXUS:
        tt = r["tibial_torsion_rad"]
        if tt[0] in (0.0, None) and tt[1] in (0.0, None) and r["max_knee_flexion_deg"] < 90:
            worst = max(r["seed"][j] for j in ("Hip", "Knee", "Ankle"))
            if worst > 1e-3:  # the exceptions, each with its cause in the table
                assert r["causes"], (r["file"], worst)
                assert any(k in r["file"] for k in EXPLAINED_SEED_EXCEPTIONS), r["file"]
            checked += 1
    assert checked >= 15


def test_csv_row():
    rows = [r for r in TABLE if "nexus-csv" in r]
    if not rows:
        pytest.skip("no CSV in the table")
    _needs(rows[0]["file"])
    (now,) = validation.csv_rows(SHARED_DATA)
    for joint, pinned in rows[0]["nexus-csv"].items():
        np.testing.assert_allclose(now["nexus-csv"][joint], pinned, rtol=1e-6)
        assert pinned <= 2e-3


def test_event_detection_table_reproduces():
    pinned = json.loads((REPO / "docs" / "validation-events.json").read_text())
    _needs(pinned["files"][0])
    now = validation.event_rows(SHARED_DATA)
    assert now["files"] == pinned["files"]
    for method in ("zeni-velocity", "zeni"):
        assert now[method] == pinned[method]
        if method == "zeni-velocity":
            assert all(r["median"] <= 2.0 for r in now[method].values())  # the target


def test_every_pair_missing_the_acceptance_has_a_cause():
    _needs("BTKData/PiG/PiG_Calibration3_FF.c3d")
    rows = validation.pair_rows(SHARED_DATA)
    assert len(rows) >= 13
    for r in rows:
        miss = [k for k, lim in validation.PAIR_LIMITS.items() if r[k] == r[k] and r[k] > lim]
        if miss:
            assert r["pair"] in validation.PAIR_CAUSES, (r["pair"], miss)


def test_static_output_rows_reproduce():
    """The static-output rows of docs/validation.md (a static as its own calibration)."""
    _needs("BTKData/PiG/PiG_Calibration3_FF.c3d")
    pinned = json.loads((REPO / "docs" / "validation-statics.json").read_text())
    now = validation.static_rows(SHARED_DATA)
    assert [r["pair"] for r in now] == [r["pair"] for r in pinned]
    for a, b in zip(now, pinned, strict=True):
        for key in ("dynamic_foot", "static_foot", "dynamic_foot_processing_offsets",
                    "dynamic_model_dynamic_settings"):
            for k, v in b[key].items():
                np.testing.assert_allclose(a[key][k], v, rtol=1e-6, atol=1e-12,
                                           err_msg=f"{a['pair']} {key} {k}")
    missed = {r["pair"] for r in now if r["static_foot"]["all"] > validation.STATIC_LIMIT}
    assert missed <= set(validation.STATIC_CAUSES), missed
    for r in now:  # each miss is a static Nexus processed as a dynamic trial, shown so
        if r["pair"] in missed:
            assert min(r["dynamic_foot_processing_offsets"]["all"],
                       r["dynamic_model_dynamic_settings"]["all"]) <= validation.STATIC_LIMIT
    # the discrepancy: the dynamic foot is off by degrees in ankle adduction on
    # every static that Nexus processed as a static, and the static foot is not
    ok = [r for r in now if r["pair"] not in missed]
    assert len(ok) >= 9
    for r in ok:
        assert r["dynamic_foot"]["ankle_y"] > 0.5, r["pair"]
        assert r["static_foot"]["ankle_y"] <= 1e-3 and r["static_foot"]["foot_progress_y"] <= 1e-3
