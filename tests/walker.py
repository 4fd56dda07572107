"""A synthetic walker: Plug-in Gait virtual markers built from known joint angles.

The forward model is written here from the conventions (docs/conventions.md) and does not
use gaitangles: each joint's clinical angles are turned into Cardan angles E1, E2, E3 with
the sign table below, the child frame is ``parent @ Ry(E1) Rx(E2) Rz(E3)``, and the markers
are placed so that the seed's equations (19)-(39) rebuild exactly those frames.
"""

from __future__ import annotations

import numpy as np

# (source E index, sign) per output column, copied from ../shared/PLUGIN-GAIT.md
TABLE = {
    ("Hip", "L"): ((0, -1), (1, -1), (2, -1)),
    ("Hip", "R"): ((0, -1), (1, +1), (2, +1)),
    ("Knee", "L"): ((0, +1), (1, -1), (2, -1)),
    ("Knee", "R"): ((0, +1), (1, +1), (2, +1)),
    ("Ankle", "L"): ((0, -1), (2, -1), (1, -1)),
    ("Ankle", "R"): ((0, -1), (2, +1), (1, +1)),
}


def rot_x(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack(
        [np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2
    )


def rot_y(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack(
        [np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2
    )


def rot_z(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack(
        [np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2
    )


def cardan_from_clinical(joint: str, side: str, clinical_deg: np.ndarray) -> np.ndarray:
    """(n, 3) clinical angles (deg) -> (n, 3) E1, E2, E3 (radians)."""
    clin = np.asarray(clinical_deg, dtype=float).copy()
    if joint == "Ankle":
        clin[:, 0] = clin[:, 0] + 90.0  # dorsiflexion = -E1 - 90
    e = np.empty_like(clin)
    for k, (src, sign) in enumerate(TABLE[(joint, side)]):
        e[:, src] = sign * clin[:, k]
    return np.radians(e)


def child_frame(parent: np.ndarray, joint: str, side: str, clinical_deg: np.ndarray) -> np.ndarray:
    e = cardan_from_clinical(joint, side, clinical_deg)
    return parent @ rot_y(e[:, 0]) @ rot_x(e[:, 1]) @ rot_z(e[:, 2])


def random_rotation(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def walker(angles: dict, pelvis: np.ndarray, pelvis_origin: np.ndarray) -> dict:
    """Virtual markers for the given clinical angles.

    Parameters
    ----------
    angles : dict
        ``{"LHip": (n,3), "LKnee": (n,3), "LAnkle": (n,3), "RHip": ..., ...}`` in degrees.
    pelvis : (n, 3, 3) pelvis frames (columns x, y, z); pelvis_origin : (n, 3) mm.
    """
    m = {}
    o = pelvis_origin
    m["PELO"] = o
    m["PELL"] = o + 120.0 * pelvis[:, :, 1]
    m["PELP"] = o + 100.0 * pelvis[:, :, 2]
    for side, ysgn in (("L", 1.0), ("R", -1.0)):
        hjc = (
            o
            + 80.0 * pelvis[:, :, 0] * -1
            + ysgn * 85.0 * pelvis[:, :, 1]
            - 70.0 * pelvis[:, :, 2]
        )
        femur = child_frame(pelvis, "Hip", side, angles[side + "Hip"])
        kjc = hjc - 420.0 * femur[:, :, 2]
        m[side + "FEP"] = hjc
        m[side + "FEO"] = kjc
        # left: y = KNE - FEO; right: y = FEO - KNE
        m[side + "KNE"] = kjc + ysgn * 55.0 * femur[:, :, 1]
        tibia = child_frame(femur, "Knee", side, angles[side + "Knee"])
        ajc = kjc - 400.0 * tibia[:, :, 2]
        m[side + "TIO"] = ajc
        m[side + "ANK"] = ajc + ysgn * 40.0 * tibia[:, :, 1]
        foot = child_frame(tibia, "Ankle", side, angles[side + "Ankle"])
        foo = ajc + 30.0 * foot[:, :, 0] - 140.0 * foot[:, :, 2]  # an arbitrary origin
        m[side + "FOO"] = foo
        m[side + "FOP"] = foo + 150.0 * foot[:, :, 2]
        m[side + "FOL"] = foo + 150.0 * foot[:, :, 1]
    return m


def random_angles(rng: np.random.Generator, n: int, limit: float = 85.0) -> dict:
    """Clinical angles in (-limit, limit) for every joint, knee flexion in (-limit, 120)."""
    out = {}
    for side in "LR":
        for joint in ("Hip", "Knee", "Ankle"):
            a = rng.uniform(-limit, limit, size=(n, 3))
            out[side + joint] = a
        out[side + "Knee"][:, 0] = rng.uniform(-limit, 120.0, size=n)
    return out
