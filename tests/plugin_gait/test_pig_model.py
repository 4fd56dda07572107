"""The dynamic model on synthetic markers: chord function, HJC, gaps, degenerate input."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from gaitangles.errors import DegenerateGeometryWarning, MissingMarkerError, MissingParameterError
from gaitangles.geometry import cross, dot, unit
from gaitangles.plugin_gait import chord, segment_frames, virtual_markers
from gaitangles.plugin_gait.model import BETA, THETA, hip_joint_centres, pelvis_frame


def _random_chord_input(rng: np.random.Generator, n: int):
    p = rng.normal(0.0, 30.0, (n, 3)) + [0.0, 0.0, 400.0]
    k = rng.normal(0.0, 5.0, (n, 3)) + [0.0, 60.0, 0.0]
    w = rng.normal(0.0, 10.0, (n, 3)) + [30.0, 120.0, 200.0]
    return p, k, w


@pytest.mark.parametrize("offset", [0.0, 0.05, -0.2, 0.35])
def test_chord_solves_its_three_conditions(rng: np.random.Generator, offset: float) -> None:
    p, k, w = _random_chord_input(rng, 500)
    delta = 55.0
    j = chord(p, k, w, delta, offset)
    # 1. at delta from the lateral marker
    np.testing.assert_allclose(np.linalg.norm(k - j, axis=1), delta, atol=1e-9)
    # 2. (K - J) perpendicular to (P - J)
    cosang = dot(unit(k - j), unit(p - j))
    np.testing.assert_allclose(cosang, 0.0, atol=1e-12)
    # 3. about z = unit(P - J), W is at `offset` from the lateral direction
    z, lat = unit(p - j), unit(k - j)
    got = np.arctan2(dot(w - j, cross(z, lat)), dot(w - j, lat))
    np.testing.assert_allclose(got, offset, atol=1e-10)


def test_chord_without_offset_is_in_the_wand_plane(rng: np.random.Generator) -> None:
    p, k, w = _random_chord_input(rng, 200)
    j = chord(p, k, w, 50.0)
    normal = unit(cross(p - k, w - k))
    np.testing.assert_allclose(dot(j - k, normal), 0.0, atol=1e-9)
    # on the side of the line P-K away from the wand
    u = unit(p - k)
    side_w = (w - k) - dot(w - k, u)[:, None] * u
    assert (dot(j - k, side_w) < 0).all()


def test_chord_frames_are_independent(rng: np.random.Generator) -> None:
    """All frames at once equals one frame at a time (vectorised, no cross-talk)."""
    p, k, w = _random_chord_input(rng, 50)
    whole = chord(p, k, w, 50.0, 0.1)
    single = np.concatenate([chord(p[i:i + 1], k[i:i + 1], w[i:i + 1], 50.0, 0.1)
                             for i in range(50)])
    np.testing.assert_allclose(whole, single, atol=1e-12)


def test_chord_degenerate_is_nan_not_an_exception() -> None:
    p = np.array([[0.0, 0.0, 400.0], [0.0, 0.0, 400.0], [0.0, 60.0, 30.0]])
    k = np.array([[0.0, 60.0, 0.0], [0.0, 60.0, 0.0], [0.0, 60.0, 0.0]])
    w = np.array([[0.0, 60.0, 200.0], [0.0, 120.0, 200.0], [0.0, 120.0, 200.0]])
    w[0] = k[0] + 0.5 * (p[0] - k[0])  # wand on the line P-K
    j = chord(p, k, w, 50.0, 0.2)
    assert np.isnan(j[0]).all()
    assert np.isfinite(j[1]).all()
    assert np.isnan(j[2]).all()  # delta longer than |P - K|


def test_hip_joint_centre_is_davis_in_the_pelvis_frame() -> None:
    """Known answer: the regression written out by hand for one subject."""
    n = 3
    lasi = np.tile([0.0, 120.0, 0.0], (n, 1))
    rasi = np.tile([0.0, -120.0, 0.0], (n, 1))
    sacr = np.tile([-160.0, 0.0, 0.0], (n, 1))
    R = pelvis_frame(lasi, rasi, sacr)
    np.testing.assert_allclose(R[0], np.eye(3), atol=1e-15)
    subj = {"LLegLength": 900.0, "RLegLength": 940.0, "InterAsisDistance": 240.0,
            "MarkerDiameter": 14.0, "LAsisTrocanterDistance": 70.0}
    lh, rh = hip_joint_centres(R, (lasi + rasi) / 2, subj)
    c = 0.115 * 920.0 - 15.3
    at_r = 0.1288 * 940.0 - 48.56
    for h, at, sign in ((lh, 70.0, 1), (rh, at_r, -1)):
        x = c * np.cos(0.5) * np.sin(0.314) - (at + 7.0) * np.cos(0.314)
        y = sign * (120.0 - c * np.sin(0.5))
        z = -c * np.cos(0.5) * np.cos(0.314) - (at + 7.0) * np.sin(0.314)
        # float32 theta / beta move the centre by < 1e-4 mm from the float64 constants
        np.testing.assert_allclose(h[0], [x, y, z], atol=1e-4)
    assert 0 < THETA - 0.5 < 2e-7 and 0 < BETA - 0.314 < 5e-7


def _walker(n: int = 20) -> dict[str, np.ndarray]:
    """A standing subject facing +x, left = +y, z up (mm)."""
    base = {
        "LASI": [60, 120, 1000], "RASI": [60, -120, 1000], "LPSI": [-100, 50, 1010],
        "RPSI": [-100, -50, 1010], "LTHI": [20, 170, 750], "LKNE": [0, 140, 520],
        "LTIB": [20, 130, 300], "LANK": [-10, 120, 80], "LHEE": [-60, 100, 50],
        "LTOE": [130, 110, 40], "RTHI": [20, -170, 750], "RKNE": [0, -140, 520],
        "RTIB": [20, -130, 300], "RANK": [-10, -120, 80], "RHEE": [-60, -100, 50],
        "RTOE": [130, -110, 40],
    }
    t = np.linspace(0, 1, n)[:, None]
    return {k: np.asarray(v, float) + t * [500.0, 0.0, 0.0] for k, v in base.items()}


SUBJECT = {"MarkerDiameter": 14.0, "InterAsisDistance": 240.0, "LLegLength": 900.0,
           "RLegLength": 900.0, "LKneeWidth": 100.0, "RKneeWidth": 100.0,
           "LAnkleWidth": 70.0, "RAnkleWidth": 70.0, "LTibialTorsion": 0.2,
           "RTibialTorsion": -0.1, "LStaticPlantFlex": 0.15, "LStaticRotOff": 0.02}


def test_virtual_markers_frames_are_orthonormal_and_tibia_torsion_applied() -> None:
    vm = virtual_markers(_walker(), SUBJECT)
    f = segment_frames(_walker(), SUBJECT)
    for seg in ("pelvis", "Lfemur", "Rfemur", "Ltibia", "Rtibia", "Lfoot", "Rfoot"):
        R = f[seg]
        np.testing.assert_allclose(np.einsum("nki,nkj->nij", R, R),
                                   np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
        np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    # untorsioned tibia = torsioned turned by +TT (left) about z
    lt, lu = f["Ltibia_torsioned"], f["Ltibia"]
    ang = np.arctan2(dot(lt[:, :, 1], -lu[:, :, 0]), dot(lt[:, :, 1], lu[:, :, 1]))
    np.testing.assert_allclose(ang, -0.2, atol=1e-12)
    # bones: O + scale * axis, femur P = HJC
    np.testing.assert_allclose(vm["LFEP"], vm["LHJC"], atol=1e-9)
    np.testing.assert_allclose(vm["LFEO"], vm["LKJC"], atol=0)
    # the knee is at (KneeWidth + MarkerDiameter) / 2 from LKNE
    np.testing.assert_allclose(np.linalg.norm(vm["LKJC"] - _walker()["LKNE"], axis=1), 57.0)


def test_gap_gives_nan_only_where_needed() -> None:
    m = _walker()
    m["LTOE"][5] = np.nan
    m["RTIB"][7] = np.nan
    vm = virtual_markers(m, SUBJECT)
    assert np.isnan(vm["LFOA"][5]).all() and np.isfinite(vm["LFOA"][4]).all()
    assert np.isfinite(vm["LTIA"][5]).all() and np.isfinite(vm["RFOA"][5]).all()
    assert np.isnan(vm["RTIA"][7]).all() and np.isnan(vm["RFOA"][7]).all()
    assert np.isfinite(vm["RFEA"][7]).all() and np.isfinite(vm["LTIA"][7]).all()
    m["LASI"][3] = np.nan
    vm = virtual_markers(m, SUBJECT)
    assert all(np.isnan(v[3]).all() for v in vm.values())


def test_degenerate_geometry_warns_and_gives_nan() -> None:
    m = _walker()
    m["RASI"][2] = m["LASI"][2]
    with pytest.warns(DegenerateGeometryWarning, match="pelvis"):
        vm = virtual_markers(m, SUBJECT)
    assert np.isnan(vm["PELA"][2]).all() and np.isfinite(vm["PELA"][3]).all()


def test_missing_marker_and_parameter_errors() -> None:
    m = _walker()
    del m["LTHI"]
    with pytest.raises(MissingMarkerError, match="LTHI"):
        virtual_markers(m, SUBJECT)
    subj = dict(SUBJECT)
    del subj["RKneeWidth"]
    with pytest.raises(MissingParameterError, match="RKneeWidth.*RightKneeWidth"):
        virtual_markers(_walker(), subj)
    subj["RKneeWidth"] = 0.0  # PROCESSING zeros mean "not set"
    with pytest.raises(MissingParameterError, match="RKneeWidth"):
        virtual_markers(_walker(), subj)


def test_sacr_or_psis() -> None:
    m = _walker()
    sacr = (m["LPSI"] + m["RPSI"]) / 2
    with_sacr = {k: v for k, v in m.items() if k not in ("LPSI", "RPSI")}
    with_sacr["SACR"] = sacr
    a, b = virtual_markers(m, SUBJECT), virtual_markers(with_sacr, SUBJECT)
    for k in a:
        np.testing.assert_allclose(a[k], b[k], atol=1e-9)


def test_no_warning_on_clean_data() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        virtual_markers(_walker(), SUBJECT)


def test_rigid_motion_of_the_lab_moves_the_bones_rigidly(rng: np.random.Generator) -> None:
    """Property: the model commutes with any rotation + translation of all markers."""
    from scipy.spatial.transform import Rotation

    m = _walker()
    subj = dict(SUBJECT, LThighRotation=0.1, RShankRotation=-0.05)
    ref = virtual_markers(m, subj)
    for _ in range(5):
        rot = Rotation.random(random_state=rng).as_matrix()
        shift = rng.normal(0.0, 1000.0, 3)
        moved = {k: v @ rot.T + shift for k, v in m.items()}
        got = virtual_markers(moved, subj)
        for k, v in ref.items():
            np.testing.assert_allclose(got[k], v @ rot.T + shift, atol=1e-8, err_msg=k)


def test_mirroring_left_to_right_gives_the_right_side(rng: np.random.Generator) -> None:
    """Property: a walker mirrored in the sagittal plane swaps L and R bones (y flipped)."""
    m = _walker()
    subj = dict(SUBJECT, LTibialTorsion=0.2, RTibialTorsion=0.2, LThighRotation=0.1,
                RThighRotation=0.1, LStaticPlantFlex=0.1, RStaticPlantFlex=0.1,
                LStaticRotOff=0.03, RStaticRotOff=0.03)
    flip = np.array([1.0, -1.0, 1.0])
    swap = {("L" + k[1:] if k[0] == "R" else "R" + k[1:] if k[0] == "L" else k): v * flip
            for k, v in m.items()}
    a, b = virtual_markers(m, subj), virtual_markers(swap, subj)
    for side, other in (("L", "R"), ("R", "L")):
        for bone in ("FEO", "TIO", "FEA", "TIA"):
            np.testing.assert_allclose(b[other + bone], a[side + bone] * flip, atol=1e-9)
        # the lateral bone point is mirrored across the segment: y of L is O + s*y
        np.testing.assert_allclose(b[other + "FOA"] - b[other + "FOO"],
                                   (a[side + "FOA"] - a[side + "FOO"]) * flip, atol=1e-9)
