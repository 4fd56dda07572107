"""The 18 seed angles against oracles: a synthetic walker and the literal formulas."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from seed_literal import literal_seed_angles
from walker import random_angles, random_rotation, walker

from gaitangles.angles import (
    ANGLE_COLUMNS,
    JOINT_OUTPUTS,
    SEED_MARKERS,
    angles_to_columns,
    cardan_yxz,
    seed_angles,
    seed_frames,
    unwrap_deg,
)

TOL_WALKER = 1e-9  # deg: the bound for recovery of known angles


def _make(rng, n, limit=85.0):
    truth = random_angles(rng, n, limit)
    pelvis = random_rotation(rng, n)
    origin = rng.uniform(-3000, 3000, size=(n, 3))
    return truth, walker(truth, pelvis, origin)


def test_walker_recovers_known_angles(rng):
    truth, markers = _make(rng, 5000)
    got = seed_angles(markers)
    for side in "LR":
        for joint in ("Hip", "Knee", "Ankle"):
            np.testing.assert_allclose(
                got[f"{side}{joint}Angles"], truth[side + joint], rtol=0, atol=TOL_WALKER
            )


def test_walker_deep_knee_flexion_not_folded(rng):
    """Knee flexion of 100-120 deg (beyond the arcsin range) is recovered, not folded."""
    truth = random_angles(rng, 400, limit=30.0)
    for side in "LR":
        truth[side + "Knee"][:, 0] = np.linspace(100.0, 120.0, 400)
    markers = walker(truth, random_rotation(rng, 400), np.zeros((400, 3)))
    got = seed_angles(markers)
    for side in "LR":
        np.testing.assert_allclose(got[side + "KneeAngles"][:, 0], truth[side + "Knee"][:, 0],
                                   rtol=0, atol=TOL_WALKER)
        # the literal arcsin formula folds: 110 deg reads as 70 deg
        lit = literal_seed_angles(markers)[side + "KneeAngles"][:, 0]
        np.testing.assert_allclose(lit, 180.0 - truth[side + "Knee"][:, 0], atol=1e-6)


def test_walker_near_85_degrees(rng):
    truth = {}
    n = 200
    for side in "LR":
        for joint in ("Hip", "Knee", "Ankle"):
            truth[side + joint] = np.tile([[84.9, -84.9, 84.9]], (n, 1)) * rng.choice(
                [-1, 1], size=(n, 3)
            )
    markers = walker(truth, random_rotation(rng, n), np.zeros((n, 3)))
    got = seed_angles(markers)
    for side in "LR":
        for joint in ("Hip", "Knee", "Ankle"):
            np.testing.assert_allclose(got[f"{side}{joint}Angles"], truth[side + joint],
                                       rtol=0, atol=TOL_WALKER)


def test_equals_literal_arcsin_formulas_inside_90(rng):
    truth, markers = _make(rng, 5000, limit=80.0)
    for side in "LR":  # keep every first/third angle inside +-90 for the arcsin form
        truth[side + "Knee"][:, 0] = np.clip(truth[side + "Knee"][:, 0], -80, 80)
    markers = walker(truth, random_rotation(rng, 5000), rng.uniform(-2000, 2000, (5000, 3)))
    ours = seed_angles(markers)
    lit = literal_seed_angles(markers)
    for k in JOINT_OUTPUTS:
        np.testing.assert_allclose(ours[k], lit[k], rtol=0, atol=1e-9)


def test_chunking_does_not_change_results(rng):
    _, markers = _make(rng, 1001)
    a = seed_angles(markers, chunk=4096)
    b = seed_angles(markers, chunk=7)
    for k in JOINT_OUTPUTS:
        np.testing.assert_array_equal(a[k], b[k])


def test_columns_order():
    assert ANGLE_COLUMNS[:3] == ("LHipFlexion", "LHipAdduction", "LHipRotation")
    assert ANGLE_COLUMNS[6:9] == ("LAnkleFlexion", "LAnkleAdduction", "LAnkleRotation")
    assert ANGLE_COLUMNS[9] == "RHipFlexion" and len(ANGLE_COLUMNS) == 18
    block = angles_to_columns({k: np.full((2, 3), i) for i, k in enumerate(JOINT_OUTPUTS)})
    np.testing.assert_array_equal(block[0], np.repeat(np.arange(6), 3))


def test_cardan_yxz_identity():
    eye = np.broadcast_to(np.eye(3), (4, 3, 3))
    for e in cardan_yxz(eye, eye):
        np.testing.assert_allclose(e, 0.0, atol=1e-12)


def test_unwrap_keeps_continuity_and_nan():
    a = np.array([170.0, 179.0, -179.0, np.nan, -170.0, 175.0])
    np.testing.assert_allclose(unwrap_deg(a), [170, 179, 181, np.nan, 190, 175])


# ---------------------------------------------------------------- missing / degenerate data

NEEDS = {  # which outputs each marker feeds (the issue: LTIO hides left knee and ankle only)
    lab: {
        f"{side}{joint}Angles"
        for side in "LR"
        for joint, segs in (("Hip", ("pelvis", "femur")), ("Knee", ("femur", "tibia")),
                            ("Ankle", ("tibia", "foot")))
        if any(lab in SEED_MARKERS[s if s == "pelvis" else side + s] for s in segs)
    }
    for lab in {m for v in SEED_MARKERS.values() for m in v}
}


def test_ltio_missing_hides_left_knee_and_ankle_only(rng):
    _, markers = _make(rng, 50)
    markers["LTIO"] = markers["LTIO"].copy()
    markers["LTIO"][10:20] = np.nan
    got = seed_angles(markers)
    for k, v in got.items():
        bad = np.isnan(v).any(axis=1)
        if k in ("LKneeAngles", "LAnkleAngles"):
            assert bad[10:20].all() and not bad[:10].any() and not bad[20:].any()
        else:
            assert not bad.any(), k


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    drop=st.sets(st.sampled_from(sorted(NEEDS)), min_size=0, max_size=4),
)
def test_nan_exactly_where_inputs_missing(seed, drop):
    rng = np.random.default_rng(seed)
    _, markers = _make(rng, 30)
    frames = rng.random(30) < 0.3
    for lab in drop:
        markers[lab] = markers[lab].copy()
        markers[lab][frames] = np.nan
    got = seed_angles(markers)
    expect_bad = set().union(*(NEEDS[lab] for lab in drop)) if drop else set()
    for k, v in got.items():
        bad = np.isnan(v).any(axis=1)
        if k in expect_bad:
            np.testing.assert_array_equal(bad, frames)
        else:
            assert not bad.any(), k


def test_absent_marker_gives_nan_joints_without_exception(rng):
    _, markers = _make(rng, 5)
    del markers["RFOL"]
    got = seed_angles(markers)
    assert np.isnan(got["RAnkleAngles"]).all()
    assert np.isfinite(got["RKneeAngles"]).all()


def test_coincident_markers_give_nan_not_exception(rng):
    _, markers = _make(rng, 6)
    markers["LKNE"] = markers["LKNE"].copy()
    markers["LKNE"][2] = markers["LFEO"][2]  # zero-length femur y axis
    markers["RANK"] = markers["RANK"].copy()
    markers["RANK"][4] = markers["RTIO"][4] + 3.0 * (markers["RFEO"][4] - markers["RTIO"][4])
    got = seed_angles(markers)  # collinear: the tibia y is along its z
    assert np.isnan(got["LHipAngles"][2]).all() and np.isnan(got["LKneeAngles"][2]).all()
    assert np.isnan(got["RKneeAngles"][4]).all() and np.isnan(got["RAnkleAngles"][4]).all()
    assert np.isfinite(got["LHipAngles"][[0, 1, 3, 4, 5]]).all()


# ---------------------------------------------------------------- properties


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), shift=st.floats(-1e4, 1e4))
def test_invariant_under_rigid_motion_of_the_lab(seed, shift):
    rng = np.random.default_rng(seed)
    _, markers = _make(rng, 20)
    R = random_rotation(rng, 1)[0]
    t = np.array([shift, -0.5 * shift, 0.25 * shift])
    moved = {k: v @ R.T + t for k, v in markers.items()}
    a, b = seed_angles(markers), seed_angles(moved)
    for k in JOINT_OUTPUTS:
        np.testing.assert_allclose(a[k], b[k], rtol=0, atol=1e-7)


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_segment_frames_orthonormal_right_handed(seed):
    rng = np.random.default_rng(seed)
    markers = {lab: rng.uniform(-1000, 1000, (40, 3)) for lab in NEEDS}  # arbitrary geometry
    for name, R in seed_frames(markers).items():
        np.testing.assert_allclose(R.transpose(0, 2, 1) @ R, np.broadcast_to(np.eye(3), R.shape),
                                   atol=1e-12, err_msg=name)
        np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)


def test_mirrored_walker_gives_documented_right_side_signs(rng):
    """Mirror a left-side pose through the sagittal plane: same clinical angles on the right."""
    truth, markers = _make(rng, 300, limit=60.0)
    for side in "LR":
        truth[side + "Knee"][:, 0] = np.clip(truth[side + "Knee"][:, 0], -60, 60)
    pelvis = np.broadcast_to(np.eye(3), (300, 3, 3)).copy()
    markers = walker(truth, pelvis, np.zeros((300, 3)))
    flip = np.array([1.0, -1.0, 1.0])  # lab y is the pelvis y: mirror left <-> right
    mirrored = {}
    for k, v in markers.items():
        other = {"L": "R", "R": "L"}.get(k[0], "")
        mirrored[(other + k[1:]) if other else k] = v * flip
    # y must still point to the subject's left: the "L" bone points (PELL, xFOL) are
    # reflected back through their origin (KNE and ANK are lateral on both sides already)
    for lab in ("PELL", "LFOL", "RFOL"):
        o = "PELO" if lab == "PELL" else lab[0] + "FOO"
        mirrored[lab] = 2.0 * mirrored[o] - mirrored[lab]
    got = seed_angles(mirrored)
    for joint in ("Hip", "Knee", "Ankle"):
        np.testing.assert_allclose(got[f"R{joint}Angles"], truth["L" + joint], atol=1e-9)
        np.testing.assert_allclose(got[f"L{joint}Angles"], truth["R" + joint], atol=1e-9)


@pytest.mark.parametrize("n", [1, 2, 4097])
def test_any_frame_count(rng, n):
    truth, markers = _make(rng, n)
    got = seed_angles(markers)
    np.testing.assert_allclose(got["LHipAngles"], truth["LHip"], atol=TOL_WALKER)


def test_nearly_collinear_and_nearly_coincident_markers_give_nan(rng):
    _, markers = _make(rng, 4)
    m = {k: v.copy() for k, v in markers.items()}
    axis = m["LFEP"][1] - m["LFEO"][1]
    m["LKNE"][1] = m["LFEO"][1] + 0.1 * axis + 1e-7  # 1e-7 mm off the femur's long axis
    m["RKNE"][2] = m["RFEO"][2] + 1e-4  # 0.1 micrometre from the knee centre
    got = seed_angles(m)
    assert np.isnan(got["LHipAngles"][1]).all() and np.isnan(got["LKneeAngles"][1]).all()
    assert np.isnan(got["RHipAngles"][2]).all()
    assert np.isfinite(got["LHipAngles"][[0, 2, 3]]).all()


def test_infinite_input_gives_nan_without_warnings(rng):
    _, markers = _make(rng, 3)
    m = {k: v.copy() for k, v in markers.items()}
    m["RANK"][1] = np.inf
    got = seed_angles(m)  # warnings are errors in this suite
    assert np.isnan(got["RKneeAngles"][1]).all() and np.isfinite(got["RKneeAngles"][0]).all()
