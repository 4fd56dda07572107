"""Vectorised geometry over time-first arrays.

Points and vectors are ``(n_frames, 3)``; rotations are ``(n_frames, 3, 3)`` whose
*columns* are the segment's x, y, z axes in lab coordinates (``segment2lab``). Every
function propagates NaN: a missing or degenerate input frame gives a NaN output frame,
never an exception.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "unit",
    "cross",
    "dot",
    "frame_from_zy",
    "frame_from_bones",
    "rotate_about_z",
    "relative_rotation",
    "DEGENERATE_NORM",
]

#: Vectors shorter than this (mm) are treated as undefined: a frame built from
#: coincident markers is NaN rather than an arbitrary direction.
DEGENERATE_NORM = 1e-9


def as_points(x: ArrayLike) -> NDArray[np.float64]:
    """Return ``x`` as a float64 array of shape (n, 3)."""
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1 and a.shape[0] == 3:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 3:
        from .errors import ShapeError

        raise ShapeError(
            f"expected points of shape (n_frames, 3), got {a.shape}; ezc3d arrays are "
            "(4, n_points, n_frames): read files with gaitangles.read_trial"
        )
    return a


def dot(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise dot product of two (n, 3) arrays, shape (n,)."""
    return np.einsum("ij,ij->i", a, b)


def cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise cross product of two (n, 3) arrays."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def unit(v: ArrayLike) -> NDArray[np.float64]:
    """Normalise rows to unit length; zero-length or non-finite rows become NaN.

    Parameters
    ----------
    v : array_like, shape (n, 3)

    Returns
    -------
    ndarray, shape (n, 3)
    """
    a = as_points(v)
    norm = np.sqrt(dot(a, a))
    with np.errstate(invalid="ignore", divide="ignore"):
        bad = ~(norm > DEGENERATE_NORM)
        norm[bad] = np.nan
        return a / norm[:, None]


def frame_from_zy(z_dir: ArrayLike, y_dir: ArrayLike) -> NDArray[np.float64]:
    """Build right-handed orthonormal frames from a primary z and a secondary y direction.

    ``z = unit(z_dir)``, ``x = unit(y_dir x z)``, ``y = z x x``: z is kept exactly, y is the
    component of ``y_dir`` perpendicular to z. This is how the seed's formulas (19)-(39)
    build every segment (x as the normalised cross product of y and z); when ``y_dir`` is
    already perpendicular to ``z_dir`` (Plug-in Gait bones, the chord function) the result
    equals the seed's vectors exactly.

    Parameters
    ----------
    z_dir, y_dir : array_like, shape (n, 3)

    Returns
    -------
    ndarray, shape (n, 3, 3)
        Columns x, y, z (segment to lab); NaN where the directions are zero or parallel.
    """
    z = unit(z_dir)
    x = unit(cross(as_points(y_dir), z))
    y = cross(z, x)
    return np.stack([x, y, z], axis=-1)


def frame_from_bones(
    origin: ArrayLike, lateral: ArrayLike, proximal: ArrayLike
) -> NDArray[np.float64]:
    """Segment frames from Plug-in Gait bone points ``xxxO``, ``xxxL``, ``xxxP``.

    y = unit(L - O) (the subject's left on both sides), z = unit(P - O); x completes the
    right-handed frame (it is unit(A - O) up to float32 rounding).

    Returns
    -------
    ndarray, shape (n, 3, 3)
    """
    o = as_points(origin)
    return frame_from_zy(as_points(proximal) - o, as_points(lateral) - o)


def rotate_about_z(R: NDArray[np.float64], angle: ArrayLike) -> NDArray[np.float64]:
    """Turn frames about their own z axis: ``R @ Rz(angle)``.

    Parameters
    ----------
    R : ndarray, shape (n, 3, 3)
    angle : float or array_like, shape (n,)
        Radians, positive counter-clockwise about +z.
    """
    a = np.broadcast_to(np.asarray(angle, dtype=np.float64), R.shape[:1])
    c, s = np.cos(a), np.sin(a)
    out = np.empty_like(R)
    out[:, :, 0] = R[:, :, 0] * c[:, None] + R[:, :, 1] * s[:, None]
    out[:, :, 1] = -R[:, :, 0] * s[:, None] + R[:, :, 1] * c[:, None]
    out[:, :, 2] = R[:, :, 2]
    return out


def relative_rotation(
    parent2lab: NDArray[np.float64], child2lab: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``child2parent = parent2lab^T @ child2lab``, shape (n, 3, 3)."""
    return np.einsum("nki,nkj->nij", parent2lab, child2lab)
