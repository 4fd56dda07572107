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

from .geometry import _dot_cf, frame_from_zy, frames_cf_inplace

__all__ = [
    "ANGLE_COLUMNS",
    "JOINTS",
    "JOINT_COMPONENTS",
    "JOINT_OUTPUTS",
    "SIGN_RULES",
    "SEED_MARKERS",
    "cardan_yxz",
    "joint_angles",
    "seed_frames",
    "seed_angles",
    "seed_angles_reference",
    "angles_to_columns",
    "wrap_deg",
    "unwrap_deg",
]

#: The three joints, proximal to distal, and the names of their three components (seed
#: symbols alpha, beta, gamma): the one declaration the joint-angle labels and columns
#: (here and in :mod:`gaitangles.registry`) are built from.
JOINTS: tuple[str, ...] = ("Hip", "Knee", "Ankle")
JOINT_COMPONENTS: tuple[str, str, str] = ("Flexion", "Adduction", "Rotation")

#: Nexus output labels of the 18 seed angles, in CSV order.
JOINT_OUTPUTS: tuple[str, ...] = tuple(f"{side}{joint}Angles" for side in "LR"
                                       for joint in JOINTS)

#: CSV column names of the 18 angles, in order.
ANGLE_COLUMNS: tuple[str, ...] = tuple(
    f"{side}{joint}{comp}" for side in "LR" for joint in JOINTS for comp in JOINT_COMPONENTS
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
    """Wrap angles into (-180, 180] deg, the range of every output.

    Parameters
    ----------
    a : ndarray
        Degrees, any shape.

    Returns
    -------
    ndarray
        Same shape; NaN stays NaN.
    """
    return _wrap180(a)


def unwrap_deg(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Remove +-360 deg jumps between consecutive valid samples (NaN gaps are skipped).

    Parameters
    ----------
    a : ndarray, shape (n,)
        Degrees over frames.

    Returns
    -------
    ndarray, shape (n,)
        The first valid sample as it is; each later one moved by a multiple of 360 deg to
        within 180 deg of the previous valid sample, so a curve crossing +-180 deg stays
        continuous. NaN stays NaN.
    """
    out = np.array(a, dtype=np.float64, copy=True)
    ok = np.isfinite(out)
    if ok.sum() > 1:
        out[ok] = np.degrees(np.unwrap(np.radians(out[ok])))
    return out


def _cardan_cf(
    parent: NDArray[np.float64], child: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Y-X-Z kernel on component-first frames ``(..., 3 axes, 3 comps, n)``, radians."""

    def entry(i: int, j: int) -> NDArray[np.float64]:  # R[i, j] = parent_i . child_j
        return _dot_cf(parent[..., i, :, :], child[..., j, :, :])

    r12 = entry(1, 2)
    np.clip(r12, -1.0, 1.0, out=r12)
    e1 = np.arctan2(entry(0, 2), entry(2, 2))
    e2 = np.arcsin(np.negative(r12, out=r12))
    e3 = np.arctan2(entry(1, 0), entry(1, 1))
    return e1, e2, e3


def cardan_yxz(
    parent2lab: NDArray[np.float64],
    child2lab: NDArray[np.float64],
    *,
    degrees: bool = True,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Y-X-Z Cardan angles of ``child`` in ``parent``, in degrees (or radians).

    Only the five entries of ``R = parent^T child`` that the decomposition needs are
    formed (dot products of the frames' columns).

    Parameters
    ----------
    parent2lab, child2lab : ndarray, shape (n, 3, 3)
        Frames whose columns are the x, y, z axes in lab coordinates.
    degrees : bool
        Degrees (default) or radians.

    Returns
    -------
    E1, E2, E3 : ndarray, shape (n,)
        ``R = Ry(E1) Rx(E2) Rz(E3)`` (:func:`gaitangles.geometry.rot_y` ...); E1 and E3
        in (-180, 180], E2 in [-90, 90] (degrees).
    """
    p = np.transpose(np.asarray(parent2lab), (2, 1, 0))
    c = np.transpose(np.asarray(child2lab), (2, 1, 0))
    e1, e2, e3 = _cardan_cf(p, c)
    if not degrees:
        return e1, e2, e3
    return np.degrees(e1), np.degrees(e2), np.degrees(e3)


def joint_angles(
    parent2lab: NDArray[np.float64],
    child2lab: NDArray[np.float64],
    joint: str,
    side: str,
    *,
    e1_nonpositive: bool = False,
) -> NDArray[np.float64]:
    """Clinical angles of one joint, in degrees, shape (n, 3).

    Parameters
    ----------
    parent2lab, child2lab : ndarray, shape (n, 3, 3)
        Proximal and distal segment frames (for ``Pelvis`` and ``FootProgress`` the
        parent is the progression frame).
    joint : {"Hip", "Knee", "Ankle", "Pelvis", "FootProgress"}
    side : {"L", "R"}
    e1_nonpositive : bool
        Take the other solution of the decomposition, ``(E1 - 180, 180 - E2, E3 + 180)``,
        wherever E1 > 0, so E1 stays in (-180, 0]. For a foot in the progression frame E1 is
        near -90 deg (the foot lies flat), and its rotation about the vertical is the middle
        angle E2: this branch lets that angle pass +-90 deg continuously (a foot turned
        back in a turning trial) instead of folding.

    Returns
    -------
    ndarray, shape (n, 3)
        Columns in Nexus order (sagittal, frontal, transverse), signs of
        :data:`SIGN_RULES`; the ankle's first column is dorsiflexion (E1 offset by 90 deg).
    """
    e = cardan_yxz(parent2lab, child2lab)
    if e1_nonpositive:
        flip = e[0] > 0
        e = (
            np.where(flip, e[0] - 180.0, e[0]),
            np.where(flip, _wrap180(180.0 - e[1]), e[1]),
            np.where(flip, _wrap180(e[2] + 180.0), e[2]),
        )
    out = np.empty((parent2lab.shape[0], 3))
    _apply_rule(e, joint, side, out.T)
    return out


def _apply_rule(
    e: tuple[NDArray[np.float64], ...], joint: str, side: str, out: NDArray[np.float64]
) -> None:
    """Write the clinical angles of ``joint`` (degrees) into ``out`` (3, n) from E1..E3."""
    for k, (src, sign) in enumerate(SIGN_RULES[joint][side]):
        np.multiply(e[src], sign, out=out[k])
    off = _FLEXION_OFFSET.get(joint)
    if off is not None:
        out[0] = _wrap180(out[0] + off)


def _wrap180(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Wrap into (-180, 180]."""
    return 180.0 - (180.0 - a) % 360.0


def seed_frames(
    markers: Mapping[str, NDArray[np.float64]], *, resolution: float = 0.0
) -> dict[str, NDArray[np.float64]]:
    """The seven segment frames of the seed, equations (19)-(39).

    Parameters
    ----------
    markers : mapping of str to ndarray, shape (n, 3), mm
        Must hold the labels of :data:`SEED_MARKERS` for the segments wanted; segments
        whose markers are absent are left out of the result.
    resolution : float
        Storage resolution of the markers, mm (integer C3D; 0 for float): collinear
        markers within it give NaN (:func:`gaitangles.geometry.frames_cf_inplace`).

    Returns
    -------
    dict of str to ndarray, shape (n, 3, 3)
        ``pelvis``, ``Lfemur``, ``Rfemur``, ``Ltibia``, ``Rtibia``, ``Lfoot``, ``Rfoot``.
        Columns are x (anterior), y (left), z (proximal). The feet are returned in Plug-in
        Gait's axes: the seed's foot vectors x_P, y_P, z_P are this frame's z, y, x.
    """
    out = {}
    for seg, (o, zt, yt, ysign) in _SEED_SPEC.items():
        if not all(k in markers for k in (o, zt, yt)):
            continue
        origin = markers[o]
        out[seg] = frame_from_zy(markers[zt] - origin, ysign * (markers[yt] - origin),
                                 resolution=resolution)
    return out


#: Frames per block in :func:`seed_angles`: small enough that a block's working set stays
#: in the CPU cache (measured in benchmarks/bench_angles.py). 8192 rather than 4096: a
#: batch chunk of 30 real trials (about 7 700 frames) is one block instead of two (each
#: block is about 120 numpy calls), 1.10x faster there; the same time at 10^5 frames
#: (17 Dec, same process, best of 25 and 9 rounds); results do not depend on it.
CHUNK_FRAMES = 8192

_SEED_SPEC: dict[str, tuple[str, str, str, float]] = {
    # segment: (origin, z target, y target, y sign) -- equations (19)-(39)
    "pelvis": ("PELO", "PELP", "PELL", +1.0),
    "Lfemur": ("LFEO", "LFEP", "LKNE", +1.0),  # (23) with the typo LFEQ read as LFEO
    "Rfemur": ("RFEO", "RFEP", "RKNE", -1.0),  # (26): y = RFEO - RKNE
    "Ltibia": ("LTIO", "LFEO", "LANK", +1.0),
    "Rtibia": ("RTIO", "RFEO", "RANK", -1.0),  # (32): y = RTIO - RANK
    "Lfoot": ("LFOO", "LFOP", "LFOL", +1.0),
    "Rfoot": ("RFOO", "RFOP", "RFOL", +1.0),
}


def seed_angles(
    markers: Mapping[str, NDArray[np.float64]],
    chunk: int = CHUNK_FRAMES,
    *,
    resolution: float = 0.0,
) -> dict[str, NDArray[np.float64]]:
    """The 18 angles of the seed's formulas (1)-(39), vectorised over frames.

    Parameters
    ----------
    markers : mapping of str to ndarray, shape (n, 3), mm
        The virtual markers of :data:`SEED_MARKERS`.
    chunk : int
        Frames computed per block (a speed setting; results do not depend on it).
    resolution : float
        Storage resolution of the markers in mm (``Trial.resolution``: POINT:SCALE of an
        integer C3D; 0 for float storage). Frames whose markers are collinear or
        coincident within it are NaN (:func:`gaitangles.geometry.frames_cf_inplace`).

    Returns
    -------
    dict of str to ndarray, shape (n, 3)
        ``LHipAngles`` ... ``RAnkleAngles`` in degrees (flexion, adduction, rotation; for
        the ankle dorsiflexion, adduction, foot internal rotation). A joint whose markers
        are absent from ``markers`` is all NaN; a frame with a missing (NaN) or
        coincident marker is NaN for exactly the joints that need it.

    Notes
    -----
    Each block stacks the segment chains ``pelvis -> femur -> tibia -> foot`` of both
    sides as one ``(2 sides, 4 segments, ...)`` array, so all frames are built and all six
    joints decomposed in single numpy calls (parents and children are slices of the same
    array); there is no per-frame Python loop.
    """
    n = next(iter(markers.values())).shape[0] if markers else 0
    # component-major storage: each of the 18 angle columns is contiguous, so tables and
    # Parquet take them without copies; the returned (n, 3) arrays are views of it
    labels = sorted({k for s in _SEED_SPEC.values() for k in s[:3]})
    present = [k for k in labels if k in markers]
    if not present or n == 0:
        out = np.full((3 * len(JOINT_OUTPUTS), n), np.nan).T
        return {label: out[:, 3 * i : 3 * i + 3] for i, label in enumerate(JOINT_OUTPUTS)}
    out_cols = np.empty((3 * len(JOINT_OUTPUTS), n))  # every block writes all 18 rows
    # per side and chain segment (pelvis, femur, tibia, foot): the markers of z = target -
    # origin and y = sign * (target - origin), written as (to - from): no multiplication
    # a segment whose markers are absent is computed from NaN and so gives NaN joints
    nan_block = np.full((min(chunk, n), 3), np.nan)
    arrays = {k: np.asarray(markers[k], dtype=np.float64) if k in markers else None
              for k in labels}
    pairs = []
    for side in "LR":
        for seg in ("pelvis", side + "femur", side + "tibia", side + "foot"):
            origin, z_to, target, sign = _SEED_SPEC[seg]
            y_to, y_from = (target, origin) if sign > 0 else (origin, target)
            pairs.append((z_to, origin, y_to, y_from))
    for start in range(0, n, chunk):
        stop = min(start + chunk, n)
        _block(arrays, nan_block, start, stop, pairs, out_cols, resolution)
    out = out_cols.T
    return {label: out[:, 3 * i : 3 * i + 3] for i, label in enumerate(JOINT_OUTPUTS)}


#: Radians to degrees, the factor of :func:`numpy.degrees` (``x * (180 / pi)``); with a
#: sign of +-1 folded in the product is bit for bit ``sign * numpy.degrees(x)``.
_DEG = 180.0 / np.pi


def _block(
    arrays: Mapping[str, NDArray[np.float64] | None],
    nan_block: NDArray[np.float64],
    start: int,
    stop: int,
    pairs: list[tuple[str, str, str, str]],
    out_cols: NDArray[np.float64],
    resolution: float = 0.0,
) -> None:
    """Frames ``start:stop`` of :func:`seed_angles`, written into ``out_cols`` (18, n).

    Non-finite inputs (NaN, inf) give NaN outputs without floating-point warnings.
    """
    c = stop - start

    def pts(label: str) -> NDArray[np.float64]:  # (3, c) view of a marker's block
        a = arrays[label]
        return (a[start:stop] if a is not None else nan_block[:c]).T

    with np.errstate(invalid="ignore", over="ignore"):
        frames = np.empty((2, 4, 3, 3, c))  # side, segment, axis, component, frame
        for i, (z_to, z_from, y_to, y_from) in enumerate(pairs):
            f = frames[i // 4, i % 4]
            np.subtract(pts(z_to), pts(z_from), out=f[2])  # z direction
            np.subtract(pts(y_to), pts(y_from), out=f[1])  # y direction
        frames_cf_inplace(frames, resolution)
        e = _cardan_cf(frames[:, :3], frames[:, 1:])  # (2 sides, 3 joints, frames), radians
        # rows 9 * side + 3 * joint + component of the output, as (side, joint, comp, c)
        out = out_cols[:, start:stop].reshape(2, len(JOINT_SEGMENTS), 3, c)
        for k, src, j0, j1, factor in _SIGN_PLAN:
            np.multiply(e[src][:, j0:j1], factor, out=out[:, j0:j1, k])
        for ji, off in _OFFSET_PLAN:
            first = out[:, ji, 0]
            first[...] = _wrap180(first + off)


def _sign_plan() -> tuple[tuple[int, int, int, int, NDArray[np.float64]], ...]:
    """:data:`SIGN_RULES` of the three joints as few multiplications as possible: for
    each output component, the runs of joints that take the same source angle (both sides
    do), with their factors ``sign * 180 / pi``, shape (2 sides, joints, 1)."""
    joints = list(JOINT_SEGMENTS)
    plan = []
    for k in range(3):
        srcs = []
        for joint in joints:
            both = {SIGN_RULES[joint][side][k][0] for side in "LR"}
            assert len(both) == 1  # both sides decompose the same way
            srcs.append(both.pop())
        j0 = 0
        for j1 in range(1, len(joints) + 1):
            if j1 == len(joints) or srcs[j1] != srcs[j0]:
                factor = np.array([[[SIGN_RULES[joints[j]][side][k][1] * _DEG]
                                    for j in range(j0, j1)] for side in "LR"])
                plan.append((k, srcs[j0], j0, j1, factor))
                j0 = j1
    return tuple(plan)


_SIGN_PLAN = _sign_plan()

#: (joint index, offset in degrees) of the flexion columns offset after the signs.
_OFFSET_PLAN = tuple((ji, off) for ji, joint in enumerate(JOINT_SEGMENTS)
                     if (off := _FLEXION_OFFSET.get(joint)) is not None)


def seed_angles_reference(
    markers: Mapping[str, NDArray[np.float64]], *, resolution: float = 0.0
) -> dict[str, NDArray[np.float64]]:
    """The 18 seed angles the readable way: segment frames, then each joint's angles.

    What :func:`seed_angles` computes in blocks, written as the method reads:
    :func:`seed_frames` builds the seven frames (:func:`gaitangles.geometry.frame_from_zy`),
    and :func:`joint_angles` decomposes each joint (:func:`cardan_yxz`, then the signs of
    :data:`SIGN_RULES`). The test suite holds the two equal to 1e-9 deg; use this one to
    read or change the method, :func:`seed_angles` for speed.

    Parameters
    ----------
    markers : mapping of str to ndarray, shape (n, 3), mm
        The virtual markers of :data:`SEED_MARKERS`.
    resolution : float
        Storage resolution of the markers in mm (see :func:`seed_angles`).

    Returns
    -------
    dict of str to ndarray, shape (n, 3)
        ``LHipAngles`` ... ``RAnkleAngles`` in degrees; all NaN where a segment's markers
        are absent.
    """
    n = next(iter(markers.values())).shape[0] if markers else 0
    frames = seed_frames(markers, resolution=resolution)
    out = {}
    for label in JOINT_OUTPUTS:
        side, joint = label[0], label[1:].replace("Angles", "")
        proximal, distal = JOINT_SEGMENTS[joint]
        parent = frames.get(proximal if proximal == "pelvis" else side + proximal)
        child = frames.get(side + distal)
        if parent is None or child is None:
            out[label] = np.full((n, 3), np.nan)
        else:
            out[label] = joint_angles(parent, child, joint, side)
    return out


def angles_to_columns(angles: Mapping[str, NDArray[np.float64]]) -> NDArray[np.float64]:
    """Stack the six joint outputs into the 18 CSV columns.

    Parameters
    ----------
    angles : mapping of str to ndarray, shape (n, 3)
        ``LHipAngles`` ... ``RAnkleAngles`` (:data:`JOINT_OUTPUTS`).

    Returns
    -------
    ndarray, shape (n, 18)
        In :data:`ANGLE_COLUMNS` order.
    """
    return np.concatenate([angles[k] for k in JOINT_OUTPUTS], axis=1)
