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
    "rot_x",
    "rot_y",
    "rot_z",
    "axis_angle",
    "rotation_from_rotvec",
    "rotate_vectors",
    "angle_about",
    "frame_from_axes",
    "frame_from_zy",
    "frames_cf",
    "frame_from_bones",
    "rotate_about_z",
    "relative_rotation",
    "bone_points",
    "DEGENERATE_MM",
    "RESOLUTION_FACTOR",
]

#: The one degeneracy threshold (mm). A direction shorter than this has none: a unit
#: vector of it, or a frame whose primary direction is this short, is NaN; so is a frame
#: where the part of the secondary direction perpendicular to the primary one is this
#: short (coincident or collinear markers), rather than a frame about an arbitrary axis.
#: Float32 storage resolves ~2e-4 mm at 2 m from the origin; real segment vectors are tens
#: of mm. (For a unit secondary direction, such as a parent's axis, it is a sine: a frame
#: within 0.06 deg of parallel axes is NaN.)
DEGENERATE_MM = 1e-3

#: With a storage resolution ``r`` (mm; integer C3D: POINT:SCALE), quantisation moves each
#: coordinate by up to r/2, so the part of the y direction perpendicular to z (mm) is
#: uncertain by up to ``sqrt(3) r (1 + |y| / |z|)`` (both ends of y, and z's direction):
#: a frame whose perpendicular part is within this many times that bound is NaN (collinear
#: markers stored as integers are no longer exactly collinear).
RESOLUTION_FACTOR = 2.0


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
    """Row-wise dot product.

    Parameters
    ----------
    a, b : ndarray, shape (n, 3)

    Returns
    -------
    ndarray, shape (n,)
    """
    return np.einsum("ij,ij->i", a, b)


def rows_finite(a: NDArray[np.float64]) -> NDArray[np.bool_]:
    """``np.isfinite(a).all(axis=1)``, column by column (numpy's reduction along short
    rows is several times slower than one elementwise pass per column).

    Parameters
    ----------
    a : ndarray, shape (n, k), k >= 1

    Returns
    -------
    ndarray of bool, shape (n,)
    """
    a = np.asarray(a)
    ok = np.isfinite(a[:, 0])
    for k in range(1, a.shape[1]):
        ok &= np.isfinite(a[:, k])
    return ok


def norm(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise Euclidean length: ``np.linalg.norm(a, axis=1)`` to the last bit for float64
    rows (the same sequential sum of the three squares, column by column; other dtypes
    are converted to float64 first), in a fifth of its time on (n, 3) rows (numpy's
    reduction over an axis of three is slow).

    Parameters
    ----------
    a : ndarray, shape (n, 3)

    Returns
    -------
    ndarray, shape (n,)
    """
    a = np.asarray(a, dtype=np.float64).T
    out = _dot_cf(a, a)
    return np.sqrt(out, out=out)


def cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise cross product.

    Parameters
    ----------
    a, b : ndarray, shape (n, 3)

    Returns
    -------
    ndarray, shape (n, 3)
    """
    a, b = np.asarray(a), np.asarray(b)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    _cross_cf(a.T, b.T, out=out.T)  # column by column: numpy.cross's figures, 8x faster
    return out


def _dot_cf(
    a: NDArray[np.float64], b: NDArray[np.float64], out: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """Dot product of component-first vectors ``(..., 3, n)`` -> ``(..., n)``."""
    out = np.multiply(a[..., 0, :], b[..., 0, :], out=out)
    tmp = a[..., 1, :] * b[..., 1, :]
    out += tmp
    np.multiply(a[..., 2, :], b[..., 2, :], out=tmp)
    out += tmp
    return out


def _unit_cf(
    v: NDArray[np.float64], min_norm: float | NDArray[np.float64] = DEGENERATE_MM
) -> NDArray[np.float64]:
    """Normalise component-first vectors ``(..., 3, n)`` in place; degenerate -> NaN.

    A vector not longer than ``min_norm`` (a scalar or one value per vector) is undefined.
    """
    norm = _dot_cf(v, v)
    np.sqrt(norm, out=norm)
    bad = norm <= min_norm
    if bad.any():
        norm[bad] = np.nan
    np.divide(1.0, norm, out=norm)
    v *= norm[..., None, :]
    return v


def _cross_cf(
    a: NDArray[np.float64], b: NDArray[np.float64], out: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """Cross product of component-first vectors ``(..., 3, n)``."""
    if out is None:
        out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    a0, a1, a2 = a[..., 0, :], a[..., 1, :], a[..., 2, :]
    b0, b1, b2 = b[..., 0, :], b[..., 1, :], b[..., 2, :]
    np.multiply(a1, b2, out=out[..., 0, :])
    out[..., 0, :] -= a2 * b1
    np.multiply(a2, b0, out=out[..., 1, :])
    out[..., 1, :] -= a0 * b2
    np.multiply(a0, b1, out=out[..., 2, :])
    out[..., 2, :] -= a1 * b0
    return out


def frames_cf(
    z_dir: NDArray[np.float64], y_dir: NDArray[np.float64], resolution: float = 0.0
) -> NDArray[np.float64]:
    """Frame kernel in component-first layout (the one implementation of frame building).

    Parameters
    ----------
    z_dir, y_dir : ndarray, shape (..., 3, n)
        Component-first directions.
    resolution : float
        Storage resolution of the marker coordinates (mm; 0 for float storage): see
        :func:`frames_cf_inplace`.

    Returns
    -------
    ndarray, shape (..., 3, 3, n)
        ``[..., axis, component, frame]`` with axes x, y, z; NaN where ``z_dir``, or the
        part of ``y_dir`` perpendicular to it, is no longer than :data:`DEGENERATE_MM`.
    """
    shape = np.broadcast_shapes(z_dir.shape, y_dir.shape)
    frames = np.empty(shape[:-2] + (3,) + shape[-2:])
    frames[..., 2, :, :] = z_dir
    frames[..., 1, :, :] = y_dir
    return frames_cf_inplace(frames, resolution)


def frames_cf_inplace(
    frames: NDArray[np.float64], resolution: float = 0.0
) -> NDArray[np.float64]:
    """:func:`frames_cf` on a buffer that holds ``y_dir`` in axis 1 and ``z_dir`` in axis 2.

    Parameters
    ----------
    frames : ndarray, shape (..., 3, 3, n)
        On entry ``frames[..., 1, :, :]`` is the y direction and ``frames[..., 2, :, :]``
        the z direction; on return the frame (axes x, y, z), written in place.
    resolution : float
        Storage resolution of the marker coordinates in mm (integer C3D: ``POINT:SCALE``
        in mm; 0 for float storage). When > 0 a frame is also NaN where z or y is no
        longer than ``RESOLUTION_FACTOR * sqrt(3) * resolution`` or the part of y
        perpendicular to z is within ``RESOLUTION_FACTOR * sqrt(3) * resolution *
        (1 + |y| / |z|)``: quantisation alone could have made such markers non-collinear
        or distinct (:data:`RESOLUTION_FACTOR`).

    Returns
    -------
    ndarray
        ``frames`` itself.
    """
    x, y_dir, z = frames[..., 0, :, :], frames[..., 1, :, :], frames[..., 2, :, :]
    noise = RESOLUTION_FACTOR * np.sqrt(3.0) * resolution if resolution > 0 else 0.0
    z_len = np.sqrt(_dot_cf(z, z)) if noise else None
    _unit_cf(z, min_norm=max(DEGENERATE_MM, noise))
    # |y_dir x z| is the part of y_dir perpendicular to z: y nearly parallel to z
    # (collinear markers) is as undefined as y of coincident markers
    _cross_cf(y_dir, z, out=x)
    x_len2 = _dot_cf(x, x)
    bad = x_len2 <= DEGENERATE_MM * DEGENERATE_MM
    if z_len is not None:
        y_len2 = _dot_cf(y_dir, y_dir)
        with np.errstate(invalid="ignore", divide="ignore"):
            limit = noise * (1.0 + np.sqrt(y_len2) / z_len)
            bad |= (x_len2 <= limit * limit) | (y_len2 <= noise * noise)
    with np.errstate(invalid="ignore", divide="ignore"):
        np.sqrt(x_len2, out=x_len2)
        if bad.any():
            x_len2[bad] = np.nan
        np.divide(1.0, x_len2, out=x_len2)
    x *= x_len2[..., None, :]
    # a frame is defined by all its markers or not at all: where x is undefined (y marker
    # missing, or y parallel to z) make z NaN too, so no angle comes from half a frame
    z += 0.0 * x[..., 0:1, :]
    _cross_cf(z, x, out=y_dir)
    return frames


def unit(v: ArrayLike) -> NDArray[np.float64]:
    """Normalise rows to unit length; degenerate or non-finite rows become NaN.

    Parameters
    ----------
    v : array_like, shape (n, 3)
        Vectors in mm; a row no longer than :data:`DEGENERATE_MM` has no direction.

    Returns
    -------
    ndarray, shape (n, 3)
    """
    a = as_points(v)
    return np.ascontiguousarray(_unit_cf(np.array(a.T, dtype=np.float64)).T)


def _elementary(angle: ArrayLike, i: int, j: int) -> NDArray[np.float64]:
    """Rotation by ``angle`` (radians) in the plane of axes ``i`` -> ``j``."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    k = 3 - i - j
    out[..., k, k] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., j, i] = s
    out[..., i, j] = -s
    return out


def rot_x(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices about x by ``angle``.

    Parameters
    ----------
    angle : float or array_like, shape (n,)
        Radians, positive counter-clockwise about +x (right-handed).

    Returns
    -------
    ndarray, shape (3, 3) or (n, 3, 3)
        ``[[1, 0, 0], [0, c, -s], [0, s, c]]``: ``R @ rot_x(a)`` turns frames ``R`` about
        their own x axis.
    """
    return _elementary(angle, 1, 2)


def rot_y(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices about y by ``angle`` (radians): ``[[c, 0, s], [0, 1, 0], [-s, 0, c]]``.

    Shapes as :func:`rot_x`.
    """
    return _elementary(angle, 2, 0)


def rot_z(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices about z by ``angle`` (radians): ``[[c, -s, 0], [s, c, 0], [0, 0, 1]]``.

    Shapes as :func:`rot_x`.
    """
    return _elementary(angle, 0, 1)


def axis_angle(axis: ArrayLike, angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices of ``angle`` about unit ``axis`` (Rodrigues' formula).

    Parameters
    ----------
    axis : array_like, shape (n, 3)
        Unit vectors (not normalised here).
    angle : float or array_like, shape (n,)
        Radians, right-handed about ``axis``.

    Returns
    -------
    ndarray, shape (n, 3, 3)
        ``I + sin(angle) K + (1 - cos(angle)) K @ K`` with ``K`` the cross-product matrix
        of ``axis``; NaN rows give NaN matrices.
    """
    k = as_points(axis)
    a = np.broadcast_to(np.asarray(angle, dtype=np.float64), k.shape[:1])
    kx, ky, kz = k[:, 0], k[:, 1], k[:, 2]
    zero = np.zeros_like(kx)
    K = np.stack(
        [
            np.stack([zero, -kz, ky], -1),
            np.stack([kz, zero, -kx], -1),
            np.stack([-ky, kx, zero], -1),
        ],
        -2,
    )
    s = np.sin(a)[:, None, None]
    c = np.cos(a)[:, None, None]
    eye = np.broadcast_to(np.eye(3), K.shape)
    return eye + s * K + (1.0 - c) * (K @ K)


def rotation_from_rotvec(rotvec: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices from rotation vectors (axis times angle, radians).

    Parameters
    ----------
    rotvec : array_like, shape (n, 3)
        Radians; a zero vector is the identity.

    Returns
    -------
    ndarray, shape (n, 3, 3)
        :func:`axis_angle` of ``(rotvec / |rotvec|, |rotvec|)``; NaN rows give NaN.
    """
    r = as_points(rotvec)
    theta = np.linalg.norm(r, axis=-1)
    zero = theta == 0.0  # no axis, and no turn either
    k = r / np.where(zero, 1.0, theta)[:, None]
    return axis_angle(k, theta)


def rotate_vectors(v: ArrayLike, axis: ArrayLike, angle: ArrayLike) -> NDArray[np.float64]:
    """Turn vectors ``v`` by ``angle`` about unit ``axis`` (Rodrigues' formula).

    Parameters
    ----------
    v, axis : array_like, shape (n, 3)
        ``axis`` of unit length (not normalised here).
    angle : float or array_like, shape (n,)
        Radians, right-handed about ``axis``.

    Returns
    -------
    ndarray, shape (n, 3)
        ``v cos(a) + (axis x v) sin(a) + axis (axis . v)(1 - cos(a))``.
    """
    v, k = as_points(v), as_points(axis)
    a = np.broadcast_to(np.asarray(angle, dtype=np.float64), v.shape[:1])
    c, s = np.cos(a)[:, None], np.sin(a)[:, None]
    along = dot(k, v)[:, None] * k
    return (v - along) * c + cross(k, v) * s + along


def angle_about(axis: ArrayLike, reference: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
    """The angle of ``v`` about ``axis``, measured from ``reference``, radians, shape (n,).

    Parameters
    ----------
    axis, reference : array_like, shape (n, 3)
        Unit vectors, ``reference`` perpendicular to ``axis``.
    v : array_like, shape (n, 3)
        Any length; its component along ``axis`` does not count.

    Returns
    -------
    ndarray, shape (n,)
        ``atan2(v . (axis x reference), v . reference)`` in (-pi, pi], right-handed about
        ``axis``; NaN where an input is.
    """
    k, ref, w = as_points(axis), as_points(reference), as_points(v)
    return np.arctan2(dot(w, cross(k, ref)), dot(w, ref))


_AXES = "xyz"


def frame_from_axes(
    primary: ArrayLike, secondary: ArrayLike, axes: str = "zy", *, resolution: float = 0.0
) -> NDArray[np.float64]:
    """Right-handed orthonormal frames from two directions: one kept, one giving the plane.

    Parameters
    ----------
    primary, secondary : array_like, shape (n, 3), mm
        The direction of the frame's axis ``axes[0]`` (kept exactly), and a direction in
        the plane of axes ``axes[0]`` and ``axes[1]``, on the positive side of
        ``axes[1]`` (only its part perpendicular to ``primary`` counts).
    axes : {"zy", "yx", "xz", "zx", "yz", "xy"}
        Which frame axes the two directions give. Plug-in Gait's segments are ``"zy"``
        (:func:`frame_from_zy`), its pelvis ``"yx"`` (y = LASI - RASI, x forward), a
        progression frame ``"zx"`` (z up, x forward).
    resolution : float
        Storage resolution of the markers (mm; 0: float storage), see
        :func:`frames_cf_inplace`.

    Returns
    -------
    ndarray, shape (n, 3, 3)
        Columns x, y, z (segment to lab); NaN where ``primary``, or the part of
        ``secondary`` perpendicular to it, is no longer than :data:`DEGENERATE_MM`.
    """
    if len(axes) != 2 or axes[0] not in _AXES or axes[1] not in _AXES or axes[0] == axes[1]:
        raise ValueError(f"axes must be two different letters of 'xyz', got {axes!r}")
    p, s = _AXES.index(axes[0]), _AXES.index(axes[1])
    t = 3 - p - s
    # the kernel builds (a, b, c) = (unit(s x p), c x a, unit(p)): right-handed when
    # (t, s, p) is a cyclic order of (x, y, z); otherwise the third axis is -a
    kernel = frame_from_zy(primary, secondary, resolution=resolution)
    out = np.empty_like(kernel)
    out[:, :, p] = kernel[:, :, 2]
    out[:, :, s] = kernel[:, :, 1]
    if (s - p) % 3 == 2:
        out[:, :, t] = kernel[:, :, 0]
    else:
        np.negative(kernel[:, :, 0], out=out[:, :, t])
    return out


def frame_from_zy(
    z_dir: ArrayLike, y_dir: ArrayLike, *, resolution: float = 0.0
) -> NDArray[np.float64]:
    """Build right-handed orthonormal frames from a primary z and a secondary y direction.

    ``z = unit(z_dir)``, ``x = unit(y_dir x z)``, ``y = z x x``: z is kept exactly, y is the
    component of ``y_dir`` perpendicular to z. This is how the seed's formulas (19)-(39)
    build every segment (x as the normalised cross product of y and z); when ``y_dir`` is
    already perpendicular to ``z_dir`` (Plug-in Gait bones, the chord function) the result
    equals the seed's vectors exactly.

    Parameters
    ----------
    z_dir, y_dir : array_like, shape (n, 3)
    resolution : float
        Storage resolution of the markers (mm; 0: float storage), see
        :func:`frames_cf_inplace`.

    Returns
    -------
    ndarray, shape (n, 3, 3)
        Columns x, y, z (segment to lab); NaN where the directions are zero or parallel
        (within the storage resolution).
    """
    z = np.array(as_points(z_dir).T, dtype=np.float64)
    y = np.ascontiguousarray(as_points(y_dir).T)
    return np.ascontiguousarray(np.transpose(frames_cf(z, y, resolution), (2, 1, 0)))


def frame_from_bones(
    origin: ArrayLike, lateral: ArrayLike, proximal: ArrayLike, *, resolution: float = 0.0
) -> NDArray[np.float64]:
    """Segment frames from Plug-in Gait bone points ``xxxO``, ``xxxL``, ``xxxP``.

    y = unit(L - O) (the subject's left on both sides), z = unit(P - O); x completes the
    right-handed frame (it is unit(A - O) up to float32 rounding).

    Returns
    -------
    ndarray, shape (n, 3, 3)
    """
    o = as_points(origin)
    return frame_from_zy(as_points(proximal) - o, as_points(lateral) - o,
                         resolution=resolution)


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
    """The child frame in the parent's axes: ``child2parent = parent2lab^T @ child2lab``.

    Parameters
    ----------
    parent2lab, child2lab : ndarray, shape (n, 3, 3)
        Columns are each frame's x, y, z axes in lab coordinates.

    Returns
    -------
    ndarray, shape (n, 3, 3)
    """
    return np.einsum("nki,nkj->nij", parent2lab, child2lab)


def bone_points(
    origin: NDArray[np.float64], R: NDArray[np.float64], scale: ArrayLike
) -> dict[str, NDArray[np.float64]]:
    """Plug-in Gait "bone" points of a segment: ``O`` and ``O + scale * axis`` for x, y, z.

    Parameters
    ----------
    origin : ndarray, shape (n, 3), mm
    R : ndarray, shape (n, 3, 3)
        Segment frames, columns x, y, z.
    scale : float or array_like, shape (n,) or (n, 3), mm
        Nexus's segment scale, one per frame or one per axis (the CSV's SX, SY, SZ).

    Returns
    -------
    dict
        ``{"O": (n, 3), "A": (n, 3), "L": (n, 3), "P": (n, 3)}``, as Nexus places them.
    """
    s = np.asarray(scale, dtype=np.float64)
    s = np.broadcast_to(s[:, None] if s.ndim == 1 else s, origin.shape)
    return {
        "O": origin,
        "A": origin + s[:, 0:1] * R[:, :, 0],
        "L": origin + s[:, 1:2] * R[:, :, 1],
        "P": origin + s[:, 2:3] * R[:, :, 2],
    }
