"""Which plates and frames Nexus gives a foot's kinetics, and what the warnings name:
measured against the kinetics Nexus stored in the real files of ../shared/data."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import warnings

import numpy as np
import pytest
from conftest import shared_file

from gaitangles.io import read_trial
from gaitangles.kinetics import compute_kinetics
from gaitangles.kinetics.reference import vicon_kinetics


def _stored_frames(t, side: str) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Capture frames where Nexus stored a non-zero ground reaction for ``side``."""
    g = vicon_kinetics(t)[side + "GroundReactionForce"]
    with np.errstate(invalid="ignore"):
        on = np.isfinite(g).all(axis=1) & (np.abs(g).sum(axis=1) > 0)
    return np.flatnonzero(on) + t.first_frame


@pytest.mark.parametrize(("rel", "plate", "other"), [
    ("BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d", 2, "R"),
    ("openma-data/plugingait/PiGKadMed_Motion.c3d", 2, "L"),
    ("openma-data/plugingait/PiGKad_Motion_FootFlat.c3d", 2, "R"),
])
def test_shared_strike_names_capture_frames(rel: str, plate: int, other: str) -> None:
    """The frames the other foot takes of a strike are printed as capture frame numbers:
    those where Nexus stores that foot's ground reaction from the plate."""
    t = read_trial(shared_file(rel), analogs=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = compute_kinetics(t)
    line = next(c.describe(t.first_frame) for c in r.contacts if c.plate == plate)
    m = re.search(rf"{other} on frames (\d+)-(\d+) of it", line)
    assert m, line
    a, b = int(m.group(1)), int(m.group(2))
    stored = _stored_frames(t, other)
    # the run of the other foot's stored frames that the printed range names
    assert a in stored and b in stored, (line, stored[:20])
    assert set(range(a, b + 1)) <= set(stored.tolist())
    assert a - 1 not in stored and b + 1 not in stored


def test_lost_frames_name_the_ankle_off_the_plate() -> None:
    """PiG_Motion-FlatFoot-Full: Nexus leaves frames 262-266 of the right stance on plate 1
    empty (the ankle centre 1-3 mm past the plate's edge), mid-trial (frames 148-462): the
    warning names that cause, not the trial's ends."""
    rel = "BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d"
    t = read_trial(shared_file(rel), analogs=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = compute_kinetics(t)
    text = [str(w.message) for w in caught]
    lost = [m for m in text if "262-266" in m]
    assert lost, text
    assert all("trial's ends" not in m for m in lost), lost
    m = re.search(r"plate 1's strike .* on frame\(s\) 257, 262-266: its ankle joint centre "
                  r"is past the plate's edge by up to (\d+\.\d) mm", lost[0])
    assert m, lost[0]
    assert 2.0 < float(m.group(1)) < 4.0  # -502.98 against the edge at x = -499.92
    # Nexus leaves exactly those frames empty between the strike and the foot off
    stored = set(_stored_frames(t, "R").tolist())
    assert not stored & {257, 262, 263, 264, 265, 266}
    assert {258, 261, 267}.issubset(stored)
    ours = np.isfinite(r.outputs["RAnkleMoment"]).all(axis=1)
    assert not ours[np.array([257, 262, 266]) - t.first_frame].any()



# --- which plates Nexus keeps (issue 12 item 2, the reviewer's item 1) --------------------

#: Every file of ../shared/data with force plates and Vicon's stored kinetics.
KINETIC_FILES = [
    "gaitalytics/test_small.c3d",
    "BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d",
    "BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d",
    "BTKData/PiG/PiG_Motion-FlatFoot-One.c3d",
    "BTKData/PiG/PiG_Motion3_FF.c3d",
    "BTKData/PiG/PiG_Motion3_FF_N18.c3d",
    "BTKData/PiG/PiG_Motion3_noFF.c3d",
    "BTKData/others/FunctionalWalk.c3d",
    "openma-data/plugingait/PiGKad_Motion.c3d",
    "openma-data/plugingait/PiGKad_Motion_FootFlat.c3d",
    "openma-data/plugingait/PiGKadMed_Motion.c3d",
    "openma-data/plugingait/PiGKadMed_Motion2.c3d",
    "openma-data/plugingait/PiG_Motion4_noFF_noHO.c3d",
    pytest.param("pyCGM/Test_Files/Movement_trial.c3d", marks=pytest.mark.xfail(
        strict=True, reason="stairs: Nexus rejected the middle treads (plates 2, 3); no rule "
        "measured on the files separates them from plates 1 and 4 (docs/kinetics.md)")),
    "biomechZoo/HC002D/Straight/HC002D06.c3d",
    "biomechZoo/HC030A/Straight/HC030A05.c3d",
    "biomechZoo/HC039A/Straight/HC039A17.c3d",
    "biomechZoo/HC040A/Straight/HC040A14.c3d",
    "biomechZoo/HC002D/Turn/HC002D25.c3d",
    "biomechZoo/HC030A/Turn/HC030A22.c3d",
    "biomechZoo/HC039A/Turn/HC039A31.c3d",
    "biomechZoo/HC040A/Turn/HC040A40.c3d",
]
# (PlugInC3D.c3d and Vicon_analysis.c3d store kinetics but no Bodymass: their N/kg cannot
# be turned back into the plates' N)


def _nexus_used(t, reaction, lo: int, hi: int, mass: float) -> dict[str, int]:  # type: ignore[no-untyped-def]
    """Frames ``lo..hi`` (0-based) on which Nexus's stored ground reaction of each side
    is this plate's force (within 1 N)."""
    ref = vicon_kinetics(t)
    out = {}
    f = reaction.force[lo : hi + 1]
    for side in "LR":
        g = ref.get(side + "GroundReactionForce")
        if g is None:
            out[side] = 0
            continue
        with np.errstate(invalid="ignore"):
            d = np.linalg.norm(g[lo : hi + 1] * mass - f, axis=1)
        out[side] = int(np.count_nonzero(d < 1.0))
    return out


@pytest.mark.parametrize("rel", KINETIC_FILES)
def test_automatic_plates_are_those_nexus_kept(rel: str) -> None:
    """Every strike the automatic rule gives a foot is one whose force Nexus stored for
    that foot, and every strike it rejects is one Nexus used for no foot."""
    t = read_trial(shared_file(rel), analogs=True)
    mass = float(t.subject["Bodymass"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = compute_kinetics(t, body_mass=mass)
    by_plate = {x.plate.number: x for x in r.reactions}
    for c in r.contacts:
        used = _nexus_used(t, by_plate[c.plate], c.first, c.last, mass)
        if c.side is None:
            assert max(used.values()) == 0, (c.describe(t.first_frame), used)
        else:
            ours = r.outputs[c.side + "GroundReactionForce"][c.first : c.last + 1] * mass
            with np.errstate(invalid="ignore"):
                mine = np.linalg.norm(ours - by_plate[c.plate].force[c.first : c.last + 1],
                                      axis=1) < 1.0
            n_ours = int(np.count_nonzero(mine))
            assert n_ours > 0, c.describe(t.first_frame)
            assert used[c.side] >= 0.8 * n_ours, (c.describe(t.first_frame), used, n_ours)


def test_kadmed_motion2_plates_4_and_5_rejected() -> None:
    """PiGKadMed_Motion2: the left toe loads plate 5 beside plate 4 (no foot marker over
    plate 5 on frames 215-242), the right foot strikes plate 5 later: Nexus used neither
    plate. Automatically, our kinetics now equal Nexus's (the right ankle moment was off by
    3017 N.mm/kg, 2.5x its range)."""
    rel = "openma-data/plugingait/PiGKadMed_Motion2.c3d"
    t = read_trial(shared_file(rel), analogs=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = compute_kinetics(t)
    sides = {c.plate: c.side for c in r.contacts}
    assert sides == {1: "R", 2: "L", 3: "R", 4: None, 5: None}
    why = {c.plate: c.reason for c in r.contacts}
    assert "no foot marker over it" in why[5] and "TOE of the left foot" in why[5]
    assert "also loads plate 5" in why[4]
    ref = vicon_kinetics(t)
    for name in ("RAnkleMoment", "LAnkleMoment", "RKneePower", "LHipMoment"):
        a, b = r.outputs[name], ref[name]
        both = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
        k = 2 if name.endswith("Power") else 0
        rng = np.ptp(b[np.isfinite(b[:, k]), k])
        assert np.abs(a[both, k] - b[both, k]).max() < 1e-2 * rng, name


def test_marginal_plate_decision_is_warned() -> None:
    """FlatFoot-Hole: plate 2's first frames are loaded by the right foot whose toe marker
    is 14 mm inside the edge (no other marker over it): kept, as Nexus keeps it, with a
    warning naming the plate, the frames and the cause."""
    from gaitangles.kinetics import KineticsWarning

    t = read_trial(shared_file("BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d"), analogs=True)
    with pytest.warns(KineticsWarning) as caught:
        r = compute_kinetics(t)
    lines = [str(w.message) for w in caught if "marginal" in str(w.message)]
    assert len(lines) == 1, lines
    assert "plate 2 frames 282-283" in lines[0] and "RTOE" in lines[0]
    assert "14 mm inside" in lines[0]
    assert {c.plate: c.side for c in r.contacts} == {1: "L", 2: "L"}


# --- the frames Nexus leaves empty (issue 12 item 4, the reviewer's item 2) ----------------

#: The frames where we have joint kinetics and Nexus none, measured: one frame each before
#: a plate window whose strike Nexus's own events put a frame earlier (docs/kinetics.md).
OURS_ONLY = {"openma-data/plugingait/PiGKadMed_Motion2.c3d": {"R": [166]},
             "biomechZoo/HC002D/Turn/HC002D25.c3d": {"R": [206]}}


@pytest.mark.parametrize("rel", [f for f in KINETIC_FILES if isinstance(f, str)])
def test_joint_kinetics_only_where_nexus_has_them(rel: str) -> None:
    """Stances on no valid plate are empty, as Nexus leaves them: on the biomechZoo walks
    whose events no longer cover every stance (HC030A05's right stance 407-469, HC030A22,
    HC002D06, HC002D25) too. No joint output of ours has a value on a frame where Nexus
    stores none, but the two frames of OURS_ONLY."""
    t = read_trial(shared_file(rel), analogs=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = compute_kinetics(t)
    ref = vicon_kinetics(t)
    for side in "LR":
        name = side + "AnkleMoment"
        if name not in ref:
            continue
        ours = np.isfinite(r.outputs[name]).all(axis=1)
        theirs = np.isfinite(ref[name]).all(axis=1)
        extra = (np.flatnonzero(ours & ~theirs) + t.first_frame).tolist()
        assert extra == OURS_ONLY.get(rel, {}).get(side, []), (side, extra[:20])
        for other in ("KneeMoment", "HipPower", "AnkleForce"):
            assert np.array_equal(np.isfinite(r.outputs[side + other]).all(axis=1), ours)


def test_compare_json_counts_frames_only_one_side_has() -> None:
    """compare --json: ``n_ours_only`` / ``n_vicon_only`` beside the pinned max_abs, rms, n.
    HC030A05's right stance 407-469 off the plates held 63 frames of ours only."""
    p = subprocess.run([sys.executable, "-m", "gaitangles", "compare",
                        str(shared_file("biomechZoo/HC030A/Straight/HC030A05.c3d")), "--json"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    e = d["RAnkleMoment"]["X"]
    assert {"max_abs", "rms", "n", "n_ours_only", "n_vicon_only"} <= set(e)
    assert e["n_ours_only"] == 0
    assert e["n_vicon_only"] > 0  # the detected stance is widened by 0.08 s at each end
    total = e["n"] + e["n_vicon_only"]
    assert total == int(np.isfinite(vicon_kinetics(read_trial(shared_file(
        "biomechZoo/HC030A/Straight/HC030A05.c3d")))["RAnkleMoment"][:, 0]).sum())


def test_plates_at_different_heights_are_warned() -> None:
    """Movement_trial (stairs): the automatic assignment keeps the middle treads Nexus
    rejected (no rule found): a warning says so, naming the plates' heights; set by hand
    for all of them, or on a level walkway, no warning."""
    from gaitangles.kinetics import KineticsWarning

    t = read_trial(shared_file("pyCGM/Test_Files/Movement_trial.c3d"), analogs=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        compute_kinetics(t)
    lines = [str(w.message) for w in caught if issubclass(w.category, KineticsWarning)
             and "different heights" in str(w.message)]
    assert len(lines) == 1, lines
    assert re.search(r"1: 0, 2: 195, 3: 389, 4: 584.*plate\(s\) \[1, 2, 3, 4\]", lines[0])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        compute_kinetics(t, plates="1=L,2=-,3=-,4=R")
    assert not [w for w in caught if "different heights" in str(w.message)]
    small = read_trial(shared_file("gaitalytics/test_small.c3d"), analogs=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        compute_kinetics(small)
    assert not [w for w in caught if "different heights" in str(w.message)]


def test_rejection_names_a_foot_too_high_above_the_plate() -> None:
    """A strike on which every foot marker is more than ANKLE_HEIGHT above the plate is
    rejected saying so, naming no marker, not the largest float as a distance (it printed
    "1797693134862315708...mm off it"). PiGKadMed_Motion2 with the whole body lifted by
    2 m on plate 5's loaded frames."""
    import dataclasses

    rel = "openma-data/plugingait/PiGKadMed_Motion2.c3d"
    t = read_trial(shared_file(rel), analogs=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        before = compute_kinetics(t)
    (five,) = [c for c in before.contacts if c.plate == 5 and c.side is None
               and "no foot marker" in (c.reason or "")]
    lifted = {}
    for k, v in t.markers.items():
        w = np.array(v, dtype=np.float64)
        w[five.first: five.last + 1, 2] += 2000.0
        lifted[k] = w
    t2 = dataclasses.replace(t, markers=lifted)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        after = compute_kinetics(t2)
    (again,) = [c for c in after.contacts if c.plate == 5 and c.first == five.first]
    assert again.side is None
    assert "every foot marker more than 300 mm above it" in again.reason, again.reason
    assert "HEE" not in again.reason  # no marker named as the nearest: none is near
    assert "e+" not in again.reason and len(again.reason) < 400, again.reason
