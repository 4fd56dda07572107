"""The 18 lower-limb joint angles (and Nexus's pelvis / foot progression angles).

Every joint angle is the intrinsic Y-X-Z Cardan decomposition of the distal segment's
frame in the proximal one, ``R = parent2lab^T child2lab = Ry(E1) Rx(E2) Rz(E3)``:

* ``E2 = asin(-R[1, 2])`` (the middle angle, adduction, always within +-90 deg),
* ``E1 = atan2(R[0, 2], R[2, 2])`` and ``E3 = atan2(R[1, 0], R[1, 1])``, atan2 of the same
  dot products the seed's arcsin formulas divide by ``cos(E2)``, so that flexion beyond
  +-90 deg (deep knee flexion) is not folded back.

Each output then takes the per-side signs of :data:`SIGN_RULES` (seed equations (1)-(18);
``docs/conventions.md``). The numerical core works on plain arrays; nothing here reads a
file.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from .geometry import frame_from_zy

__all__ = [
    "ANGLE_COLUMNS",
    "JOINT_OUTPUTS",
    "SIGN_RULES",
    "SEED_MARKERS",
    "cardan_yxz",
    "joint_angles",
    "seed_frames",
    "seed_angles",
    "angles_to_columns",
    "wrap_deg",
    "unwrap_deg",
]

#: Nexus output labels of the 18 seed angles, in CSV order.
JOINT_OUTPUTS: tuple[str, ...] = (
    "LHipAngles",
    "LKneeAngles",
    "LAnkleAngles",
    "RHipAngles",
    "RKneeAngles",
    "RAnkleAngles",
)

#: CSV column names of the 18 angles, in order (seed symbols alpha, beta, gamma).
ANGLE_COLUMNS: tuple[str, ...] = tuple(
    f"{side}{joint}{comp}"
    for side in "LR"
    for joint in ("Hip", "Knee", "Ankle")
    for comp in ("Flexion", "Adduction", "Rotation")
)

#: For each joint and side: three (source, sign) pairs, where source 0, 1, 2 is E1, E2, E3
#: of the Y-X-Z decomposition. Ankle flexion additionally has -90 deg added (see
#: :func:`joint_angles`). Verified against the seed's equations (1)-(18) and against Vicon.
SIGN_RULES: dict[str, dict[str, tuple[tuple[int, int], ...]]] = {
    "Hip": {"L": ((0, -1), (1, -1), (2, -1)), "R": ((0, -1), (1, +1), (2, +1))},
    "Knee": {"L": ((0, +1), (1, -1), (2, -1)), "R": ((0, +1), (1, +1), (2, +1))},
    "Ankle": {"L": ((0, -1), (2, -1), (1, -1)), "R": ((0, -1), (2, +1), (1, +1))},
    "Pelvis": {"L": ((0, +1), (1, +1), (2, -1)), "R": ((0, +1), (1, -1), (2, +1))},
    "FootProgress": {"L": ((0, +1), (2, +1), (1, -1)), "R": ((0, +1), (2, -1), (1, +1))},
}

_FLEXION_OFFSET = {"Ankle": -90.0}

#: The virtual markers the seed's formulas (19)-(39) need, per side and joint.
SEED_MARKERS: dict[str, tuple[str, ...]] = {
    "pelvis": ("PELO", "PELL", "PELP"),
    "Lfemur": ("LFEO", "LFEP", "LKNE"),
    "Rfemur": ("RFEO", "RFEP", "RKNE"),
    "Ltibia": ("LTIO", "LANK", "LFEO"),
    "Rtibia": ("RTIO", "RANK", "RFEO"),
    "Lfoot": ("LFOO", "LFOP", "LFOL"),
    "Rfoot": ("RFOO", "RFOP", "RFOL"),
}

#: Which segments (proximal, distal) each joint output needs.
JOINT_SEGMENTS: dict[str, tuple[str, str]] = {
    "Hip": ("pelvis", "femur"),
    "Knee": ("femur", "tibia"),
    "Ankle": ("tibia", "foot"),
}


def wrap_deg(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Wrap degrees into [-180, 180)."""
    return (a + 180.0) % 360.0 - 180.0


def unwrap_deg(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Remove +-360 deg jumps between consecutive valid samples (NaN gaps are skipped).

    The first valid sample is kept in [-180, 180); each later one is moved by a multiple of
    360 deg to within 180 deg of the previous valid sample, so a curve crossing +-180 deg
    stays continuous.
    """
    out = np.array(a, dtype=np.float64, copy=True)
    ok = np.isfinite(out)
    if ok.sum() > 1:
        out[ok] = np.degrees(np.unwrap(np.radians(out[ok])))
    return out


def cardan_yxz(
    parent2lab: NDArray[np.float64], child2lab: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Y-X-Z Cardan angles of ``child`` in ``parent``, in degrees.

    Only the five entries of ``R = parent^T child`` that the decomposition needs are
    formed (row-wise dot products of the frames' columns).

    Parameters
    ----------
    parent2lab, child2lab : ndarray, shape (n, 3, 3)
        Frames whose columns are the x, y, z axes in lab coordinates.

    Returns
    -------
    E1, E2, E3 : ndarray, shape (n,)
        ``R = Ry(E1) Rx(E2) Rz(E3)``; E1 and E3 in (-180, 180], E2 in [-90, 90].
    """
    px, py, pz = parent2lab[:, :, 0], parent2lab[:, :, 1], parent2lab[:, :, 2]
    cx, cy, cz = child2lab[:, :, 0], child2lab[:, :, 1], child2lab[:, :, 2]
    r02 = np.einsum("ij,ij->i", px, cz)
    r22 = np.einsum("ij,ij->i", pz, cz)
    r12 = np.einsum("ij,ij->i", py, cz)
    r10 = np.einsum("ij,ij->i", py, cx)
    r11 = np.einsum("ij,ij->i", py, cy)
    e1 = np.degrees(np.arctan2(r02, r22))
    e2 = np.degrees(np.arcsin(np.clip(-r12, -1.0, 1.0)))
    e3 = np.degrees(np.arctan2(r10, r11))
    return e1, e2, e3


def joint_angles(
    parent2lab: NDArray[np.float64],
    child2lab: NDArray[np.float64],
    joint: str,
    side: str,
) -> NDArray[np.float64]:
    """Clinical angles of one joint, in degrees, shape (n, 3).

    Parameters
    ----------
    parent2lab, child2lab : ndarray, shape (n, 3, 3)
        Proximal and distal segment frames (for ``Pelvis`` and ``FootProgress`` the
        parent is the progression frame).
    joint : {"Hip", "Knee", "Ankle", "Pelvis", "FootProgress"}
    side : {"L", "R"}

    Returns
    -------
    ndarray, shape (n, 3)
        Columns in Nexus order (sagittal, frontal, transverse), signs of
        :data:`SIGN_RULES`; the ankle's first column is dorsiflexion (E1 offset by 90 deg).
    """
    e = cardan_yxz(parent2lab, child2lab)
    rule = SIGN_RULES[joint][side]
    out = np.empty((parent2lab.shape[0], 3))
    for k, (src, sign) in enumerate(rule):
        out[:, k] = sign * e[src]
    off = _FLEXION_OFFSET.get(joint)
    if off is not None:
        out[:, 0] = _wrap180(out[:, 0] + off)
    return out


def _wrap180(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Wrap into (-180, 180]."""
    return 180.0 - (180.0 - a) % 360.0


def seed_frames(markers: Mapping[str, NDArray[np.float64]]) -> dict[str, NDArray[np.float64]]:
    """The seven segment frames of the seed, equations (19)-(39).

    Parameters
    ----------
    markers : mapping of str to ndarray, shape (n, 3), mm
        Must hold the labels of :data:`SEED_MARKERS` for the segments wanted; segments
        whose markers are absent are left out of the result.

    Returns
    -------
    dict of str to ndarray, shape (n, 3, 3)
        ``pelvis``, ``Lfemur``, ``Rfemur``, ``Ltibia``, ``Rtibia``, ``Lfoot``, ``Rfoot``.
        Columns are x (anterior), y (left), z (proximal). The feet are returned in Plug-in
        Gait's axes: the seed's foot vectors x_P, y_P, z_P are this frame's z, y, x.
    """
    m = markers
    spec = {
        # segment: (origin, z target, y target, y sign)
        "pelvis": ("PELO", "PELP", "PELL", +1),
        "Lfemur": ("LFEO", "LFEP", "LKNE", +1),  # (23) with the typo LFEQ read as LFEO
        "Rfemur": ("RFEO", "RFEP", "RKNE", -1),  # (26): y = RFEO - RKNE
        "Ltibia": ("LTIO", "LFEO", "LANK", +1),
        "Rtibia": ("RTIO", "RFEO", "RANK", -1),  # (32): y = RTIO - RANK
        "Lfoot": ("LFOO", "LFOP", "LFOL", +1),
        "Rfoot": ("RFOO", "RFOP", "RFOL", +1),
    }
    out = {}
    for seg, (o, zt, yt, ysign) in spec.items():
        if not all(k in m for k in (o, zt, yt)):
            continue
        origin = m[o]
        out[seg] = frame_from_zy(m[zt] - origin, ysign * (m[yt] - origin))
    return out


def seed_angles(markers: Mapping[str, NDArray[np.float64]]) -> dict[str, NDArray[np.float64]]:
    """The 18 angles of the seed's formulas (1)-(39), vectorised over frames.

    Parameters
    ----------
    markers : mapping of str to ndarray, shape (n, 3), mm
        The virtual markers of :data:`SEED_MARKERS`.

    Returns
    -------
    dict of str to ndarray, shape (n, 3)
        ``LHipAngles`` ... ``RAnkleAngles`` in degrees (flexion, adduction, rotation; for
        the ankle dorsiflexion, adduction, foot internal rotation). A joint whose markers
        are absent from ``markers`` is all NaN; a frame with a missing (NaN) or
        coincident marker is NaN for exactly the joints that need it.
    """
    frames = seed_frames(markers)
    n = next(iter(markers.values())).shape[0] if markers else 0
    out = {}
    for side in "LR":
        for joint, (p, c) in JOINT_SEGMENTS.items():
            pk = p if p == "pelvis" else side + p
            ck = side + c
            if pk in frames and ck in frames:
                out[f"{side}{joint}Angles"] = joint_angles(frames[pk], frames[ck], joint, side)
            else:
                out[f"{side}{joint}Angles"] = np.full((n, 3), np.nan)
    return out


def angles_to_columns(angles: Mapping[str, NDArray[np.float64]]) -> NDArray[np.float64]:
    """Stack ``LHipAngles`` ... ``RAnkleAngles`` into (n, 18) in :data:`ANGLE_COLUMNS` order."""
    return np.concatenate([angles[k] for k in JOINT_OUTPUTS], axis=1)
