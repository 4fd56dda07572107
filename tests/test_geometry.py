"""Geometry primitives against literal formulas, and the readable path against the kernel.

Oracles: the matrices written out by hand (``[[1, 0, 0], [0, c, -s], [0, s, c]]``...),
known angles turned into markers by the synthetic walker (tests/walker.py, which does not
use gaitangles), and the construction each model frame had before it went through the
primitives (written out here).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import data_file, shared_file
from walker import random_angles, random_rotation, walker

from gaitangles.angles import (
    _FLEXION_OFFSET,
    JOINT_OUTPUTS,
    JOINT_SEGMENTS,
    SIGN_RULES,
    cardan_yxz,
    seed_angles,
    seed_angles_reference,
    seed_frames,
)
from gaitangles.geometry import (
    DEGENERATE_MM,
    angle_about,
    axis_angle,
    frame_from_axes,
    frame_from_zy,
    relative_rotation,
    rot_x,
    rot_y,
    rot_z,
    rotate_about_z,
    rotate_vectors,
    rotation_from_rotvec,
    unit,
)

ORDERS = ("zy", "yx", "xz", "zx", "yz", "xy")


def _orthonormal(R: np.ndarray) -> None:
    eye = np.broadcast_to(np.eye(3), R.shape)
    np.testing.assert_allclose(np.swapaxes(R, -1, -2) @ R, eye, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)


def test_elementary_rotations_are_the_written_matrices(rng: np.random.Generator) -> None:
    a = rng.uniform(-np.pi, np.pi, 50)
    c, s, o, z = np.cos(a), np.sin(a), np.ones(50), np.zeros(50)
    want = {
        "x": [[o, z, z], [z, c, -s], [z, s, c]],
        "y": [[c, z, s], [z, o, z], [-s, z, c]],
        "z": [[c, -s, z], [s, c, z], [z, z, o]],
    }
    for name, f in (("x", rot_x), ("y", rot_y), ("z", rot_z)):
        np.testing.assert_array_equal(f(a), np.moveaxis(np.array(want[name]), -1, 0))
        assert f(0.3).shape == (3, 3)
        _orthonormal(f(a))


def test_cardan_recovers_the_composed_rotation(rng: np.random.Generator) -> None:
    n = 500
    e1, e3 = rng.uniform(-179, 179, n), rng.uniform(-179, 179, n)
    e2 = rng.uniform(-89, 89, n)
    R = rot_y(np.radians(e1)) @ rot_x(np.radians(e2)) @ rot_z(np.radians(e3))
    parent = random_rotation(rng, n)
    got = cardan_yxz(parent, parent @ R)
    for g, w in zip(got, (e1, e2, e3), strict=True):
        np.testing.assert_allclose(g, w, rtol=0, atol=1e-9)
    rad = cardan_yxz(parent, parent @ R, degrees=False)
    for g, w in zip(rad, (e1, e2, e3), strict=True):
        np.testing.assert_allclose(g, np.radians(w), rtol=0, atol=1e-11)


def test_axis_angle_about_lab_axes_is_the_elementary_rotation(rng: np.random.Generator) -> None:
    a = rng.uniform(-np.pi, np.pi, 20)
    for k, f in enumerate((rot_x, rot_y, rot_z)):
        axis = np.zeros((20, 3))
        axis[:, k] = 1.0
        np.testing.assert_allclose(axis_angle(axis, a), f(a), atol=1e-15)
        np.testing.assert_allclose(rotation_from_rotvec(axis * a[:, None]), f(a), atol=1e-15)


def test_axis_angle_keeps_the_axis_and_turns_vectors(rng: np.random.Generator) -> None:
    n = 200
    axis = unit(rng.normal(size=(n, 3)))
    a = rng.uniform(-np.pi, np.pi, n)
    R = axis_angle(axis, a)
    _orthonormal(R)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", R, axis), axis, atol=1e-14)
    v = rng.normal(size=(n, 3)) * 100.0
    np.testing.assert_allclose(rotate_vectors(v, axis, a), np.einsum("nij,nj->ni", R, v),
                               atol=1e-12)
    # the turn is the angle about the axis: measured back by angle_about
    ref = unit(v - np.sum(v * axis, axis=1)[:, None] * axis)
    np.testing.assert_allclose(angle_about(axis, ref, rotate_vectors(ref, axis, a)), a,
                               atol=1e-12)
    assert np.array_equal(rotation_from_rotvec(np.zeros((1, 3)))[0], np.eye(3))
    assert np.isnan(rotation_from_rotvec(np.full((1, 3), np.nan))).all()


def test_angle_about_a_known_angle() -> None:
    a = np.radians([0.0, 30.0, 90.0, 135.0, -60.0, 180.0])
    z = np.tile([0.0, 0.0, 1.0], (6, 1))
    x = np.tile([1.0, 0.0, 0.0], (6, 1))
    v = np.stack([np.cos(a), np.sin(a), np.full(6, 7.0)], axis=1) * 40.0  # axial part: no say
    np.testing.assert_allclose(angle_about(z, x, v), a, atol=1e-15)


@pytest.mark.parametrize("axes", ORDERS)
def test_frame_from_axes_keeps_the_primary_and_the_plane(rng: np.random.Generator,
                                                         axes: str) -> None:
    n = 300
    primary = rng.normal(size=(n, 3)) * 100.0
    secondary = rng.normal(size=(n, 3)) * 100.0
    R = frame_from_axes(primary, secondary, axes)
    _orthonormal(R)
    p, s = "xyz".index(axes[0]), "xyz".index(axes[1])
    np.testing.assert_allclose(R[:, :, p], unit(primary), atol=1e-15)
    t = 3 - p - s
    assert np.abs(np.sum(secondary * R[:, :, t], axis=1)).max() < 1e-10  # in the plane
    assert (np.sum(secondary * R[:, :, s], axis=1) > 0).all()  # on the positive side


def test_frame_from_axes_zy_is_frame_from_zy_and_refuses_bad_axes(
    rng: np.random.Generator,
) -> None:
    z, y = rng.normal(size=(10, 3)), rng.normal(size=(10, 3))
    np.testing.assert_array_equal(frame_from_axes(z, y, "zy"), frame_from_zy(z, y))
    for bad in ("zz", "x", "ab", "xyz"):
        with pytest.raises(ValueError, match="axes"):
            frame_from_axes(z, y, bad)


def test_one_degeneracy_threshold(rng: np.random.Generator) -> None:
    """Below DEGENERATE_MM a direction, or the perpendicular part of y, gives NaN."""
    z = np.tile([0.0, 0.0, 100.0], (4, 1))
    off = np.array([0.5, 2.0, 0.5, 2.0]) * DEGENERATE_MM
    y = np.stack([off, np.zeros(4), [30.0, 30.0, 0.0, 0.0]], axis=1)  # collinear, coincident
    R = frame_from_zy(z, y)
    assert np.isnan(R[[0, 2]]).all() and np.isfinite(R[[1, 3]]).all()
    short = np.array([[0.5 * DEGENERATE_MM, 0, 0], [2 * DEGENERATE_MM, 0, 0]])
    u = unit(short)
    assert np.isnan(u[0]).all() and np.allclose(u[1], [1, 0, 0])
    assert np.isnan(frame_from_zy(short, np.tile([0.0, 50.0, 0.0], (2, 1)))[0]).all()


def test_rotate_about_z_is_the_product_with_rot_z(rng: np.random.Generator) -> None:
    R = random_rotation(rng, 100)
    a = rng.uniform(-np.pi, np.pi, 100)
    np.testing.assert_allclose(rotate_about_z(R, a), R @ rot_z(a), atol=1e-15)


def test_pelvis_frame_is_the_davis_construction(rng: np.random.Generator) -> None:
    from gaitangles.plugin_gait.model import pelvis_frame

    n = 200
    lasi = rng.normal(size=(n, 3)) * 50 + [0, 120, 900]
    rasi = rng.normal(size=(n, 3)) * 50 + [0, -120, 900]
    sacr = rng.normal(size=(n, 3)) * 50 + [-150, 0, 950]
    y = unit(lasi - rasi)
    back = (lasi + rasi) / 2 - sacr
    x = unit(back - np.sum(back * y, axis=1)[:, None] * y)
    want = np.stack([x, y, np.cross(x, y)], axis=-1)
    np.testing.assert_allclose(pelvis_frame(lasi, rasi, sacr), want, rtol=0, atol=1e-14)


@pytest.mark.parametrize("forward", [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0)])
def test_progression_frame_for_the_lab_axes(forward: tuple[int, int, int]) -> None:
    from gaitangles.plugin_gait.nexus import progression_frame

    x = np.array(forward, dtype=np.float64)
    z = np.array([0.0, 0.0, 1.0])
    want = np.stack([x, np.cross(z, x), z], axis=-1)
    got = progression_frame(x, 5)
    assert got.shape == (5, 3, 3)
    np.testing.assert_array_equal(got, np.broadcast_to(want, (5, 3, 3)))


# -- the readable path (frames, then joint angles) equals the blocked kernel --------------


def _readable_angles(markers: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Segment frames, the relative rotation, its Y-X-Z angles read off the matrix and
    checked by recomposing it from rot_y, rot_x, rot_z, then the documented signs."""
    frames = seed_frames(markers)
    out = {}
    for label in JOINT_OUTPUTS:
        side, joint = label[0], label[1:].replace("Angles", "")
        proximal, distal = JOINT_SEGMENTS[joint]
        parent = frames[proximal if proximal == "pelvis" else side + proximal]
        R = relative_rotation(parent, frames[side + distal])
        e = (np.arctan2(R[:, 0, 2], R[:, 2, 2]), np.arcsin(np.clip(-R[:, 1, 2], -1, 1)),
             np.arctan2(R[:, 1, 0], R[:, 1, 1]))
        ok = np.isfinite(R).all(axis=(1, 2))
        back = rot_y(e[0]) @ rot_x(e[1]) @ rot_z(e[2])
        np.testing.assert_allclose(back[ok], R[ok], atol=1e-9)
        deg = [np.degrees(x) for x in e]
        cols = [sign * deg[src] for src, sign in SIGN_RULES[joint][side]]
        if joint in _FLEXION_OFFSET:
            cols[0] = 180.0 - (180.0 - (cols[0] + _FLEXION_OFFSET[joint])) % 360.0
        out[label] = np.stack(cols, axis=1)
    return out


def _assert_paths_agree(markers: dict[str, np.ndarray]) -> None:
    blocked = seed_angles(markers, chunk=257)  # several blocks
    reference = seed_angles_reference(markers)
    readable = _readable_angles(markers)
    for k in JOINT_OUTPUTS:
        for other in (reference, readable):
            np.testing.assert_array_equal(np.isnan(blocked[k]), np.isnan(other[k]), err_msg=k)
            np.testing.assert_allclose(other[k], blocked[k], rtol=0, atol=1e-9, err_msg=k)


def test_readable_path_equals_blocked_kernel_on_a_walker(rng: np.random.Generator) -> None:
    n = 3000
    truth = random_angles(rng, n, 85.0)
    for side in "LR":  # deep knee flexion as well
        truth[side + "Knee"][: n // 3, 0] = np.linspace(90.0, 130.0, n // 3)
    markers = walker(truth, random_rotation(rng, n), rng.uniform(-3000, 3000, (n, 3)))
    markers["RANK"] = markers["RANK"].copy()
    markers["RANK"][5] = np.nan  # a gap: NaN in exactly the joints that need it
    _assert_paths_agree(markers)


@pytest.mark.parametrize("where", ["example", "deep knee"])
def test_readable_path_equals_blocked_kernel_on_real_files(where: str) -> None:
    import gaitangles as ga

    path = (data_file("gaitalytics/test_small.c3d") if where == "example"
            else shared_file("pyCGM/Test_Files/Movement_trial.c3d"))
    _assert_paths_agree(dict(ga.read_trial(path).markers))


def test_norm_and_cross_are_numpys_to_the_last_bit() -> None:
    """geometry.norm and geometry.cross (column by column, the kinetics' hot path) give
    numpy.linalg.norm(axis=1)'s and numpy.cross's figures bit for bit, NaN included."""
    from gaitangles.geometry import cross, norm

    rng = np.random.default_rng(7)
    a = rng.normal(size=(1000, 3)) * 400.0
    b = rng.normal(size=(1000, 3)) * 3.0
    a[5] = np.nan
    assert np.array_equal(norm(a), np.linalg.norm(a, axis=1), equal_nan=True)
    assert np.array_equal(cross(a, b), np.cross(a, b), equal_nan=True)
    assert cross(a, b).flags.c_contiguous
