"""What a positive value means, checked on pure anatomical motions built from markers.

Independent of the sign table: a standing subject in the lab (x forward, y to the left,
z up), one segment turned about one lab axis, markers placed by hand; the seed's angles are
computed from those markers and the sign of the one column that should move is checked.
"""

from __future__ import annotations

import numpy as np
import pytest

from gaitangles.angles import seed_angles


def rot(axis: str, deg: float) -> np.ndarray:
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    return {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


def standing(thigh=None, shank=None, foot=None):
    """Markers of a subject standing; optional extra rotations (lab frame) per side."""
    m = {
        "PELO": np.array([0.0, 0, 1000]),
        "PELL": np.array([0.0, 120, 1000]),
        "PELP": np.array([0.0, 0, 1100]),
    }
    for side, lat in (("L", 1.0), ("R", -1.0)):
        Rt = (thigh or {}).get(side, np.eye(3))
        Rs = Rt @ (shank or {}).get(side, np.eye(3))
        Rf = Rs @ (foot or {}).get(side, np.eye(3))
        hjc = np.array([0.0, lat * 90, 950])
        kjc = hjc + Rt @ [0, 0, -420]
        ajc = kjc + Rs @ [0, 0, -400]
        m[side + "FEP"], m[side + "FEO"], m[side + "TIO"] = hjc, kjc, ajc
        m[side + "KNE"] = kjc + Rt @ [0, lat * 50, 0]  # lateral knee marker
        m[side + "ANK"] = ajc + Rs @ [0, lat * 40, 0]  # lateral malleolus
        foo = ajc + Rf @ [60, 0, -50]
        m[side + "FOO"] = foo
        m[side + "FOP"] = foo + Rf @ [-150, 0, 0]  # P: towards the heel
        m[side + "FOL"] = foo + Rf @ [0, 150, 0]  # L: to the subject's left on both sides
    return {k: np.asarray(v, dtype=float)[None, :] for k, v in m.items()}


def angles_of(**kw):
    a = seed_angles(standing(**kw))
    return {k: v[0] for k, v in a.items()}


def test_neutral_standing_is_zero():
    for k, v in angles_of().items():
        np.testing.assert_allclose(v, 0.0, atol=1e-9, err_msg=k)


# (description, builder kwargs per side, output, column, expected sign on both sides)
L_, R_ = "L", "R"


def _both(make):
    return {"L": make(1.0), "R": make(-1.0)}


CASES = [
    ("hip flexion: knee forward", "thigh", lambda lat: rot("y", -20), "Hip", 0, +1),
    (
        "hip adduction: knee towards the midline",
        "thigh",
        lambda lat: rot("x", -lat * 10),
        "Hip",
        1,
        +1,
    ),
    (
        "hip internal rotation: knee turns in",
        "thigh",
        lambda lat: rot("z", -lat * 15),
        "Hip",
        2,
        +1,
    ),
    ("knee flexion: ankle backwards", "shank", lambda lat: rot("y", 30), "Knee", 0, +1),
    (
        "knee varus: ankle towards the midline",
        "shank",
        lambda lat: rot("x", -lat * 8),
        "Knee",
        1,
        +1,
    ),
    (
        "knee internal rotation: tibia turns in",
        "shank",
        lambda lat: rot("z", -lat * 12),
        "Knee",
        2,
        +1,
    ),
    ("ankle dorsiflexion: toes up", "foot", lambda lat: rot("y", -15), "Ankle", 0, +1),
    ("foot internal rotation: toes in", "foot", lambda lat: rot("z", -lat * 10), "Ankle", 2, +1),
    # rotation about the foot's long axis with the sole turned outward (eversion)
    (
        "ankle eversion: sole turned outward",
        "foot",
        lambda lat: rot("x", lat * 10),
        "Ankle",
        1,
        +1,
    ),
]


@pytest.mark.parametrize("what,segment,make,joint,col,sign", CASES, ids=[c[0] for c in CASES])
def test_positive_means(what, segment, make, joint, col, sign):
    a = angles_of(**{segment: _both(make)})
    for side in "LR":
        v = a[f"{side}{joint}Angles"]
        assert np.sign(v[col]) == sign, (side, v)
        others = [k for k in range(3) if k != col]
        np.testing.assert_allclose(v[others], 0.0, atol=1e-9)


def _pelvis(R):
    o = np.array([0.0, 0, 1000])
    m = {"PELO": o, "PELL": o + R @ [0, 120, 0], "PELP": o + R @ [0, 0, 100]}
    return {k: v[None] for k, v in m.items()}


@pytest.mark.parametrize(
    "what,R,col,left_sign",
    [
        ("anterior tilt: top forward", rot("y", 10), 0, +1),
        ("obliquity: the left side up", rot("x", 10), 1, +1),
        ("rotation: the left side forward", rot("z", -10), 2, +1),
    ],
)
def test_pelvis_positive_means(what, R, col, left_sign):
    """Pelvis angles (nexus definition): tilt + anterior; obliquity and rotation + on the
    side that is up / forward (so the other side reads negative)."""
    from gaitangles.plugin_gait.nexus import nexus_angles_from_markers

    a = nexus_angles_from_markers(_pelvis(R), 1, progression="+X")
    left, right = a["LPelvisAngles"][0], a["RPelvisAngles"][0]
    assert np.sign(left[col]) == left_sign
    assert np.sign(right[col]) == (left_sign if col == 0 else -left_sign)
