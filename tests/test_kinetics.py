"""Plug-in Gait kinetics: force plates (synthetic, every C3D type), assignment, inverse
dynamics and the ``kinetics`` command, against known values and Nexus's stored outputs."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_file
from kinetics_builders import R_PLATE, write_plate_c3d

from gaitangles.errors import InvalidFileError, MissingParameterError
from gaitangles.io import read_trial
from gaitangles.kinetics import (
    KINETIC_OUTPUTS,
    KINETIC_POWERS,
    KineticsWarning,
    NoContactError,
    NoForcePlatesError,
    compute_kinetics,
    kinetic_columns,
    parse_plates,
)
from gaitangles.kinetics.assign import inside_plate
from gaitangles.kinetics.dynamics import (
    angular_velocity,
    angular_velocity_pig,
    central_derivative,
    derivative,
)
from gaitangles.kinetics.forceplate import ground_reaction, plate_axes
from gaitangles.kinetics.reference import vicon_kinetics

SMALL = "gaitalytics/test_small.c3d"


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gaitangles", *args], capture_output=True,
                          text=True, timeout=300)


# --- force plates, every type, on synthetic files of known loading -----------------------

@pytest.mark.parametrize("kind", [1, 2, 3, 4])
def test_plate_types_recover_the_known_reaction(tmp_path: Path, kind: int) -> None:
    """Force, centre of pressure and free moment of a synthetic plate of each C3D type
    (written with ezc3d, read back through our reader): the float32 floor of the C3D."""
    known = write_plate_c3d(tmp_path / f"type{kind}.c3d", kind)
    t = read_trial(tmp_path / f"type{kind}.c3d", analogs=True)
    plate = t.force_plates[0]
    assert plate.type == kind
    assert len(plate.channels) == (8 if kind == 3 else 6)
    assert (plate.cal_matrix is not None) == (kind == 4)
    g = ground_reaction(plate, t.analogs, 1, t.analogs.shape[0], threshold=0.0)
    np.testing.assert_allclose(g.force, known["force"], atol=1e-3)
    np.testing.assert_allclose(g.cop, known["cop"], atol=1e-3)
    np.testing.assert_allclose(g.free_moment, known["tz"][:, None] * R_PLATE[:, 2], atol=1e-2)


def test_plate_axes_from_corners() -> None:
    c = np.array([[10.0, 20.0, 0.0], [-10.0, 20.0, 0.0], [-10.0, -20.0, 0.0], [10.0, -20.0, 0.0]])
    R, centre = plate_axes(c)
    np.testing.assert_allclose(R, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(centre, 0.0, atol=1e-12)


def test_zero_baseline_is_subtracted(tmp_path: Path) -> None:
    """FORCE_PLATFORM:ZERO = [1, 2] removes the mean of the first two frames' samples."""
    write_plate_c3d(tmp_path / "p.c3d", 2)
    t = read_trial(tmp_path / "p.c3d", analogs=True)
    plate = t.force_plates[0]
    from dataclasses import replace

    offset = np.zeros(t.analogs.shape[1])
    offset[2] = 25.0
    shifted = t.analogs + offset
    plain = ground_reaction(plate, t.analogs, 10, 20)
    with_zero = ground_reaction(replace(plate, zero=(1, 2)), shifted, 10, 20)
    baseline = t.analogs[:20, 2].mean()
    # the zeroed plate reads the original minus its own first-two-frames mean
    np.testing.assert_allclose(with_zero.force[:, 2], plain.force[:, 2] + baseline, atol=1e-6)


def test_inside_plate_quadrilateral() -> None:
    c = np.array([[0.0, 0.0, 0], [0, 500, 0], [400, 500, 0], [400, 0, 0]])
    pts = np.array([[10.0, 10, 0], [-1, 10, 0], [399, 499, 0], [np.nan, 0, 0]])
    assert inside_plate(pts, c).tolist() == [True, False, True, False]


def test_parse_plates() -> None:
    assert parse_plates("1=L,2=r,3=-") == {1: "L", 2: "R", 3: None}
    with pytest.raises(ValueError, match="PLATE=L"):
        parse_plates("1=X")


def test_angular_velocity_of_a_known_rotation() -> None:
    """A frame spinning at 2 rad/s about a fixed tilted axis ``a``. The five-point form
    gives 2 a; Plug-in Gait's three-frame form gives, in the segment's axes (``a`` has
    constant body coordinates), ``w_x = (sin d a_x + (1 - cos d) a_y a_z) / 2sh`` and its
    cyclic permutations with d = 2 w s h (Rodrigues' formula applied to y(i+s) . z(i-s))."""
    rate = 100.0
    h = 1.0 / rate
    t = np.arange(50) / rate
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    from scipy.spatial.transform import Rotation

    R = Rotation.from_rotvec(2.0 * t[:, None] * axis).as_matrix()
    w = angular_velocity(R, rate)[10:-10]
    np.testing.assert_allclose(w, np.broadcast_to(2.0 * axis, w.shape), atol=1e-6)
    for step in (1, 2):  # Nexus's kinetics use frames two apart
        wp = angular_velocity_pig(R, rate, step)
        d = 2.0 * 2.0 * step * h  # the rotation between frames i - s and i + s
        for i in (5, 20, 40):
            a = R[i].T @ axis  # body coordinates of the axis (constant)
            local = np.array([np.sin(d) * a[0] + (1 - np.cos(d)) * a[1] * a[2],
                              np.sin(d) * a[1] + (1 - np.cos(d)) * a[2] * a[0],
                              np.sin(d) * a[2] + (1 - np.cos(d)) * a[0] * a[1]]) / (2 * step * h)
            np.testing.assert_allclose(wp[i], R[i] @ local, atol=1e-9)


def test_spline_second_derivative() -> None:
    """The natural quintic spline's second derivative: exact on a parabola (natural end
    conditions hold), 1e-6 of the amplitude inside on a 1 Hz sine at 100 Hz, each run of
    finite frames fitted alone (a NaN gap stays NaN, a run under 6 frames too)."""
    from gaitangles.kinetics.dynamics import spline_second_derivative

    rate = 100.0
    t = np.arange(300) / rate
    x = np.stack([3.0 * t**2 - t + 2.0, np.sin(2 * np.pi * t), np.zeros_like(t)], axis=1)
    d2 = spline_second_derivative(x, rate)
    np.testing.assert_allclose(d2[:, 0], 6.0, atol=1e-6)
    want = -(2 * np.pi) ** 2 * np.sin(2 * np.pi * t)
    assert np.abs(d2[20:-20, 1] - want[20:-20]).max() < 1e-6 * (2 * np.pi) ** 2
    gap = x.copy()
    gap[100:103] = np.nan
    gap[296:298] = np.nan  # leaves a 2-frame run at the end: too short
    d2g = spline_second_derivative(gap, rate)
    assert np.isnan(d2g[100:103]).all() and np.isnan(d2g[296:]).all()
    np.testing.assert_allclose(d2g[:100, 0], 6.0, atol=1e-6)
    np.testing.assert_allclose(d2g[103:296, 0], 6.0, atol=1e-6)


def test_gcv_spline_second_derivative() -> None:
    """Woltring's spline with p by GCV: on exact samples of a smooth curve the GCV goes
    to interpolation (the natural quintic spline's derivative to 1e-5 of the amplitude:
    p = 1e-6, the grid's end, at the trial's ends); on a noisy sine it
    smooths (the second derivative within 5 % of the amplitude inside, where the
    interpolating spline's is off by more than the amplitude); NaN runs as the
    interpolating spline."""
    from gaitangles.kinetics.dynamics import (
        gcv_log10p,
        gcv_spline_second_derivative,
        spline_second_derivative,
    )

    rate = 100.0
    t = np.arange(300) / rate
    x = np.stack([3.0 * t**2 - t + 2.0, np.sin(2 * np.pi * t), np.cos(2 * np.pi * t)], axis=1)
    np.testing.assert_allclose(gcv_spline_second_derivative(x, rate),
                               spline_second_derivative(x, rate), atol=1e-5 * 40)
    rng = np.random.default_rng(3)
    noisy = 100.0 * x[:, 1:] + rng.normal(0.0, 0.05, (300, 2))  # mm, 0.05 mm noise
    assert gcv_log10p(noisy) > -4.0
    want = -100.0 * (2 * np.pi) ** 2 * x[:, 1:]
    amp = 100.0 * (2 * np.pi) ** 2
    d2 = gcv_spline_second_derivative(noisy, rate)
    assert np.abs(d2[20:-20] - want[20:-20]).max() < 0.05 * amp
    d2i = spline_second_derivative(noisy, rate)
    assert np.abs(d2i[20:-20] - want[20:-20]).max() > amp
    gap = x.copy()
    gap[100:103] = np.nan
    d2g = gcv_spline_second_derivative(gap, rate)
    assert np.isnan(d2g[100:103]).all() and np.isfinite(d2g[:100]).all()


#: Feet whose Nexus ankle force the five-point differences miss (measured, relative to
#: the range: five-point / gcv-spline); the gcv-spline bound 1e-3 (the goal).
GCV_FEET = (
    ("BTKData/others/FunctionalWalk.c3d", "L"),       # 7.1e-2 / 3.4e-4
    ("BTKData/others/FunctionalWalk.c3d", "R"),       # 3.7e-1 / 1.2e-4
    ("BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d", "R"),  # 1.4e-1 / 2.2e-4
    ("BTKData/PiG/PiG_Motion-FlatFoot-One.c3d", "L"),   # 7.4e-2 / 1.7e-5
    ("BTKData/PiG/PiG_Motion-FlatFoot-One.c3d", "R"),   # 8.4e-3 / 2.6e-6
    ("BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d", "L"),  # 2.6e-3 / 3.3e-5
    ("openma-data/plugingait/PiGKad_Motion.c3d", "L"),  # 2.2e-2 / 8.2e-5
    ("openma-data/plugingait/PiGKad_Motion.c3d", "R"),  # 1.3e-2 / 2.4e-5
)


@pytest.mark.parametrize(("rel", "side"), GCV_FEET)
def test_gcv_spline_reproduces_nexus_ankle_force(rel: str, side: str) -> None:
    """The ankle force is a force equation with the exact GRF: the foot's CoM
    acceleration alone. With the default (gcv-spline) it is Nexus's to 1e-3 of its range
    on feet where the five-point differences miss by 1e-2 - 0.4 and the interpolating
    spline by 0.1 - 0.9."""
    t = read_trial(shared_file(rel), analogs=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", KineticsWarning)
        r = compute_kinetics(t)
        five = compute_kinetics(t, acceleration="five-point")
    ref = vicon_kinetics(t)[f"{side}AnkleForce"]

    def worst(out: np.ndarray) -> float:
        ok = np.isfinite(out[:, 0]) & np.isfinite(ref[:, 0])
        return float((np.abs(out[ok] - ref[ok]).max(axis=0) / np.ptp(ref[ok], axis=0)).max())

    assert worst(r.outputs[f"{side}AnkleForce"]) <= 1e-3
    assert worst(five.outputs[f"{side}AnkleForce"]) > 2e-3


def test_acceleration_option() -> None:
    """compute_kinetics(acceleration=...): the quintic spline changes the joint forces
    (not the ground reaction); an unknown name is a ValueError naming the choices."""
    t = read_trial(shared_file(SMALL), analogs=True)
    a = compute_kinetics(t, acceleration="five-point")
    b = compute_kinetics(t, acceleration="quintic-spline")
    np.testing.assert_array_equal(a.outputs["LGroundReactionForce"],
                                  b.outputs["LGroundReactionForce"])
    d = np.nanmax(np.abs(a.outputs["LAnkleForce"] - b.outputs["LAnkleForce"]))
    assert 1e-6 < d < 0.1  # N/kg: the two differentiations agree closely on test_small
    with pytest.raises(ValueError, match="five-point"):
        compute_kinetics(t, acceleration="spline")


def test_derivatives_of_polynomials() -> None:
    """x = t^3: the five-point derivative is exact (3 t^2), the three-point one is
    3 t^2 + h^2."""
    rate = 10.0
    t = np.arange(30.0) / rate
    x = (t**3)[:, None]
    np.testing.assert_allclose(derivative(x, rate)[2:-2, 0], 3 * t[2:-2] ** 2, atol=1e-12)
    np.testing.assert_allclose(central_derivative(x, rate)[1:-1, 0],
                               3 * t[1:-1] ** 2 + (1 / rate) ** 2, atol=1e-12)


# --- real files ----------------------------------------------------------------------------

GRF_FILES = [
    ("gaitalytics/test_small.c3d", None),
    ("BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d", None),
    ("BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d", None),
    ("BTKData/PiG/PiG_Motion3_FF.c3d", None),
    ("BTKData/others/FunctionalWalk.c3d", None),
    ("openma-data/plugingait/PiGKad_Motion.c3d", None),
    ("openma-data/plugingait/PiGKadMed_Motion2.c3d", None),  # plates 4, 5 rejected (auto)
    ("openma-data/plugingait/PiG_Motion4_noFF_noHO.c3d", None),
    ("pyCGM/Test_Files/Movement_trial.c3d", "2=-,3=-"),
    ("biomechZoo/HC002D/Straight/HC002D06.c3d", None),
    ("biomechZoo/HC040A/Straight/HC040A14.c3d", None),
    ("biomechZoo/HC002D/Turn/HC002D25.c3d", None),
]


@pytest.mark.parametrize(("rel", "plates"), GRF_FILES)
def test_ground_reaction_equals_nexus(rel: str, plates: str | None) -> None:
    """GRF of both feet: the frames Nexus defines (assignment, ankle over the plate,
    |F| > 5 N) and the values; NormalisedGRF's values where both define it (Nexus 1.4
    files also store NormalisedGRF on frames without a ground reaction, values that are no
    force of the plates); all to the float32 floor (1e-6 of the range)."""
    t = read_trial(shared_file(rel), analogs=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", KineticsWarning)
        r = compute_kinetics(t, plates=plates)
    ref = vicon_kinetics(t)
    for side in "LR":
        for name in ("GroundReactionForce", "NormalisedGRF"):
            if side + name not in ref:
                continue
            ours, theirs = r.outputs[side + name], ref[side + name]
            if name == "GroundReactionForce":
                assert (np.isfinite(ours[:, 0]) == np.isfinite(theirs[:, 0])).all(), side
            ok = np.isfinite(theirs[:, 0]) & np.isfinite(ours[:, 0])
            assert ok.sum() >= 3
            rng = np.ptp(theirs[ok], axis=0).max()
            assert np.abs(ours[ok] - theirs[ok]).max() <= 1e-6 * rng


def test_joint_forces_of_test_small() -> None:
    """Joint forces: the force equations with Nexus's frames, centres of mass and twice-
    differentiated accelerations (gcv-spline); measured 3.0e-4 / 7e-4 / 3e-3 of the range
    (ankle, knee, hip; five-point: 9.0e-4 / 1.5e-3 / 3.8e-3)."""
    t = read_trial(shared_file(SMALL), analogs=True)
    r = compute_kinetics(t)
    ref = vicon_kinetics(t)
    for joint, bound in (("Ankle", 1e-3), ("Knee", 2e-3), ("Hip", 4e-3)):
        for side in "LR":
            a, b = r.outputs[f"{side}{joint}Force"], ref[f"{side}{joint}Force"]
            ok = np.isfinite(a[:, 0]) & np.isfinite(b[:, 0])
            assert ok.sum() >= 30
            rel = np.abs(a[ok] - b[ok]).max(axis=0) / np.ptp(b[ok], axis=0)
            assert rel.max() <= bound


@pytest.mark.parametrize(("rel", "plates"), GRF_FILES)
def test_ankle_moment_inversion_component_is_exact(rel: str, plates: str | None) -> None:
    """The ankle moment about the foot's long axis (Nexus's Y) has no inertial term: it
    checks the CoP, free moment, ankle centre and frames alone. Measured 1e-6 to 4e-5 of
    its range on every file; bound 5e-5."""
    t = read_trial(shared_file(rel), analogs=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", KineticsWarning)
        r = compute_kinetics(t, plates=plates)
    ref = vicon_kinetics(t)
    for side in "LR":
        a, b = r.outputs[f"{side}AnkleMoment"][:, 1], ref[f"{side}AnkleMoment"][:, 1]
        ok = np.isfinite(a) & np.isfinite(b)
        assert ok.sum() > 50
        assert np.abs(a[ok] - b[ok]).max() <= 5e-5 * np.ptp(b[ok])


def test_contacts_reported() -> None:
    t = read_trial(shared_file(SMALL), analogs=True)
    r = compute_kinetics(t)
    lines = [c.describe(t.first_frame) for c in r.contacts]
    assert lines == ["plate 1 frames 290-355: R (auto)", "plate 2 frames 343-410: L (auto)",
                     "plate 4 frames 399-460: R (auto)"]


def test_manual_plates_override() -> None:
    t = read_trial(shared_file(SMALL), analogs=True)
    with pytest.warns(KineticsWarning, match="left foot"):
        r = compute_kinetics(t, plates="2=-")
    assert np.isnan(r.outputs["LGroundReactionForce"]).all()
    assert np.isfinite(r.outputs["RGroundReactionForce"][:, 2]).sum() == 147


def test_no_force_plates() -> None:
    t = read_trial(shared_file("pyCGM/Sample_2/RoboStatic.c3d"), analogs=True)
    with pytest.raises(NoForcePlatesError, match="no force plates"):
        compute_kinetics(t)


def test_no_body_mass() -> None:
    t = read_trial(shared_file("c3d.org/sample23/Vicon_analysis.c3d"), analogs=True)
    with pytest.raises(MissingParameterError, match="body_mass="):
        compute_kinetics(t)


def test_no_contact() -> None:
    t = read_trial(shared_file(SMALL), analogs=True)
    assert t.analogs is not None
    quiet = t.with_changes(analogs=np.zeros_like(t.analogs))
    with pytest.raises(NoContactError, match="no valid foot contact"):
        compute_kinetics(quiet)


def test_saturated_channel_is_left_out() -> None:
    """A force channel clipped at its extreme for several samples: those frames are
    empty and a warning names the plate."""
    t = read_trial(shared_file(SMALL), analogs=True)
    assert t.analogs is not None
    a = np.array(t.analogs)
    fz = 8  # Force.Fz2 (plate 2, the left foot), 0-based
    assert t.analog_limits is not None
    a[1200:1210, fz] = t.analog_limits[fz, 0]  # the converter's lower rail
    with pytest.warns(KineticsWarning, match=r"force plate 2 saturates on frames"):
        r = compute_kinetics(t.with_changes(analogs=a))
    grf = r.outputs["LGroundReactionForce"]
    assert np.isnan(grf[120]).all() and np.isfinite(grf[110]).all()


def test_plateau_at_the_trials_extreme_is_not_saturation() -> None:
    """Clipping is a run at the converter's rail, or a plateau at the channel's extreme
    of at least 10 samples and 5 ms (``io.analog.plateau_samples``): an 8-sample plateau
    at the recorded minimum (a quantisation plateau; integer files hold 4-6) leaves the
    frames computed, no warning."""
    t = read_trial(shared_file(SMALL), analogs=True)
    assert t.analogs is not None
    a = np.array(t.analogs)
    fz = 8
    a[1200:1208, fz] = a[:, fz].min()
    with warnings.catch_warnings():
        warnings.simplefilter("error", KineticsWarning)
        r = compute_kinetics(t.with_changes(analogs=a))
    assert np.isfinite(r.outputs["LGroundReactionForce"][120]).all()
    # without known rails (a trial built by hand) nothing is called clipped
    r = compute_kinetics(t.with_changes(analogs=a, analog_limits=None))
    assert np.isfinite(r.outputs["LGroundReactionForce"][120]).all()


@pytest.mark.parametrize("name", ["c3d.org/sample23/Vicon_analysis.c3d",
                                  "c3d.org/sample03/gait-pig-nz.c3d",
                                  "c3d.org/sample03/gait-pig.c3d",
                                  "c3d.org/sample09/PlugInC3D.c3d"])
def test_c3d_org_plates_do_not_saturate(name: str) -> None:
    """The c3d.org files' plateaus of 3+ samples at their own maxima (offset-removed
    counts such as 1003 or 718 of a 12-bit converter) are quantisation, not clipping: no
    sample of any plate channel reaches a rail, no frame is blanked."""
    from gaitangles.io.analog import clipped_samples

    t = read_trial(shared_file(name), analogs=True)
    assert t.analogs is not None and t.analog_limits is not None
    chans = sorted({c - 1 for p in t.force_plates for c in p.channels})
    assert not clipped_samples(t.analogs[:, chans], t.analog_limits[chans]).any()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = compute_kinetics(t, body_mass=70.0)
    assert not [w for w in caught if "saturate" in str(w.message)]
    assert not any(x.saturated.any() for x in r.reactions)
    if name.endswith("Vicon_analysis.c3d"):  # frame 378: mid-stance of the right foot
        assert np.isfinite(r.outputs["RGroundReactionForce"][378 - t.first_frame]).all()


def test_clipped_samples_rule() -> None:
    """Runs of 3+ samples at a rail, either rail, within a channel; NaN rail: never."""
    from gaitangles.io.analog import clipped_samples

    x = np.array([[0.0, 5.0], [10.0, 5.0], [10.0, 5.0], [10.0, 5.0], [-10.0, 5.0],
                  [-10.0, 0.0], [9.0, 0.0]])
    lim = np.array([[-10.0, 10.0], [np.nan, np.nan]])
    got = clipped_samples(x, lim)
    np.testing.assert_array_equal(got[:, 0], [0, 1, 1, 1, 0, 0, 0])
    assert not got[:, 1].any()
    assert not clipped_samples(x, None).any()


def test_converter_limits_from_bits_and_format() -> None:
    """Rails: +-2**(BITS-1) counts when ANALOG:BITS is stored, else the 16-bit word
    (UNSIGNED: 0..65535 before the offset); scaled by SCALE * GEN_SCALE, sorted; a float
    channel past its rails stores no counts (NaN)."""
    from gaitangles.io.analog import converter_limits

    v = np.zeros((4, 2))
    base = {"SCALE": [0.5, -2.0], "OFFSET": [0, 2048], "GEN_SCALE": [1.0]}
    lim = converter_limits({"ANALOG": {**base, "BITS": [12]}, "POINT": {"SCALE": [0.1]}}, v)
    np.testing.assert_array_equal(lim, [[-1024.0, 1023.5], [-4094.0, 4096.0]])
    lim = converter_limits({"ANALOG": base, "POINT": {"SCALE": [0.1]}}, v)
    np.testing.assert_array_equal(lim, [[-16384.0, 16383.5], [-65534.0, 65536.0]])
    lim = converter_limits({"ANALOG": {**base, "FORMAT": ["UNSIGNED"]},
                            "POINT": {"SCALE": [0.1]}}, v)
    np.testing.assert_array_equal(lim[1], [-(65535 - 2048) * 2.0, 2048 * 2.0])
    far = np.array([[0.0, 0.0], [1e6, 0.0]])
    lim = converter_limits({"ANALOG": base, "POINT": {"SCALE": [-0.1]}}, far)
    assert np.isnan(lim[0]).all() and np.isfinite(lim[1]).all()


def test_missing_analog_channel() -> None:
    """A plate naming a channel the file lacks: one message naming the file, the plate,
    the channels and the fix."""
    from dataclasses import replace

    t = read_trial(shared_file(SMALL), analogs=True)
    bad = replace(t.force_plates[0], channels=(1, 2, 3, 4, 5, 99))
    with pytest.raises(InvalidFileError, match=r"test_small\.c3d: force plate 1: .*channels"
                       r".*re-export"):
        compute_kinetics(t.with_changes(force_plates=(bad,) + t.force_plates[1:]))
    assert t.analogs is not None
    with pytest.raises(InvalidFileError, match=r"test_small\.c3d: .*the file has 0"):
        compute_kinetics(t.with_changes(analogs=np.zeros((t.analogs.shape[0], 0))))


def test_missing_analog_samples() -> None:
    """NaN analog samples (not recorded or deleted): on some frames of a plate, a warning
    naming the plate and the frames, those frames empty; a whole plate, a warning and the
    plate left out; every plate, NoForcePlatesError naming the fix."""
    t = read_trial(shared_file(SMALL), analogs=True)
    assert t.analogs is not None
    base = compute_kinetics(t).outputs["LGroundReactionForce"]
    a = np.array(t.analogs)
    a[1200:1300, 6:12] = np.nan  # plate 2 (the left foot), analog samples 1200-1299
    with pytest.warns(KineticsWarning, match=r"force plate 2 has missing analog samples "
                      r"\(NaN\) on 11 frame\(s\), 369-379"):
        r = compute_kinetics(t.with_changes(analogs=a))
    grf = r.outputs["LGroundReactionForce"]
    gone = np.isnan(grf[:, 2]) & np.isfinite(base[:, 2])
    assert gone.sum() == 11 and (r.frames[gone] == np.arange(369, 380)).all()
    knee = r.outputs["LKneeMoment"][:, 0]
    assert np.isnan(knee[gone]).all()
    a = np.array(t.analogs)
    a[:, 6:12] = np.nan
    with pytest.warns(KineticsWarning) as rec:  # and: no valid left foot contact
        r = compute_kinetics(t.with_changes(analogs=a))
    assert any("force plate 2's analog channels are empty" in str(w.message) for w in rec)
    assert np.isnan(r.outputs["LGroundReactionForce"]).all()
    with pytest.raises(NoForcePlatesError, match=r"test_small\.c3d: the analog channels of "
                       r"every force plate are empty.*re-export"):
        compute_kinetics(t.with_changes(analogs=np.full_like(t.analogs, np.nan)))


# --- the command -------------------------------------------------------------------------

def test_kinetics_command_columns_and_empty_cells(tmp_path: Path) -> None:
    out = tmp_path / "k.csv"
    p = _run("kinetics", str(shared_file(SMALL)), "-o", str(out))
    assert p.returncode == 0, p.stderr
    assert "plate 2 frames 343-410: L (auto)" in p.stderr
    rows = list(csv.reader(io.StringIO(out.read_text())))
    header = rows[0]
    expected = ["frame", "time"]
    for side in "LR":
        expected += [f"{side}{o}{c}" for o in KINETIC_OUTPUTS for c in "XYZ"]
        expected += [f"{side}{p_}" for p_ in KINETIC_POWERS]
    assert header == expected == ["frame", "time"] + kinetic_columns()
    assert len(rows) == 1 + 337
    col = header.index("LGroundReactionForceZ")
    first = [r[col] for r in rows[1:]]
    assert first[0] == "" and first[100] != ""
    t = read_trial(shared_file(SMALL), analogs=True)
    stored = t.outputs["LKneeMoment"][120, 0]
    assert float(rows[121][header.index("LKneeMomentX")]) == pytest.approx(stored, abs=20)


def test_kinetics_command_errors() -> None:
    p = _run("kinetics", str(shared_file("pyCGM/Sample_2/RoboStatic.c3d")))
    assert p.returncode == 1 and p.stderr.count("\n") == 1 and "no force plates" in p.stderr
    # a Nexus CSV has no analog channels: the message says to use the trial's C3D
    p = _run("kinetics", str(shared_file("pyCGM/Test_Files/Movement_trial.csv")))
    assert p.returncode == 1 and p.stderr.count("\n") == 1, p.stderr
    assert "Movement_trial.csv" in p.stderr and "C3D" in p.stderr
    assert "Traceback" not in p.stderr
    p = _run("kinetics", str(shared_file("c3d.org/sample23/Vicon_analysis.c3d")))
    assert p.returncode == 1 and "--body-mass KG" in p.stderr
    p = _run("kinetics", str(shared_file(SMALL)), "--plates", "1=Q")
    assert p.returncode == 2 and "--plates" in p.stderr
    p = _run("kinetics", str(shared_file(SMALL)), "--plates", "1=-,2=-,3=-,4=-")
    assert p.returncode == 1 and "no valid foot contact" in p.stderr
    assert p.stderr.count("\n") == 1 and "--plates 1=L,2=R" in p.stderr


def test_info_json_pinned() -> None:
    p = _run("info", str(shared_file(SMALL)), "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    for key in ("rate", "frames", "first_frame", "markers", "analog_rate", "analog_channels",
                "force_plates"):
        assert key in d
    assert (d["rate"], d["frames"], d["first_frame"]) == (100.0, 337, 249)
    assert d["analog_rate"] == 1000.0 and len(d["analog_channels"]) == 42
    assert d["analog_channels"][0] == "Force.Fx1"
    assert len(d["force_plates"]) == 4
    fp = d["force_plates"][1]
    assert fp["type"] == 2 and fp["channels"] == [7, 8, 9, 10, 11, 12]
    assert np.asarray(fp["corners"]).shape == (4, 3)
    assert fp["origin"] == pytest.approx([0.0254, -0.3556, 42.7736], abs=1e-3)
    assert "LKNE" in d["markers"]


def test_compare_json_has_kinetics() -> None:
    p = _run("compare", str(shared_file(SMALL)), "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert set(d["LKneeMoment"]) == {"X", "Y", "Z"}
    assert {"max_abs", "rms", "n"} <= set(d["LKneeMoment"]["X"])
    assert set(d["RAnklePower"]) == {"Z"}
    assert d["LGroundReactionForce"]["Z"]["max_abs"] < 1e-5
    assert "LHipAngles" in d  # the angles are still there


def test_kinetics_command_from_the_physical_markers(tmp_path: Path) -> None:
    """--static with --model plugingait: the bones are rebuilt from the markers (Nexus's
    deleted) and the kinetics still follow Nexus's (knee moment within 1e-2 of its range;
    measured 5.1e-3 with these settings)."""
    dyn = shared_file("biomechZoo/HC002D/Straight/HC002D06.c3d")
    static = shared_file("biomechZoo/HC002D/Static/HC002D02.c3d")
    out = tmp_path / "m.csv"
    p = _run("kinetics", str(dyn), "--static", str(static), "--model", "plugingait",
             "--subject", "MarkerDiameter=14", "-o", str(out))
    assert p.returncode == 0, p.stderr
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    ours = np.array([float(r["LKneeMomentX"]) if r["LKneeMomentX"] else np.nan for r in rows])
    ref = read_trial(dyn, analogs=True).outputs["LKneeMoment"][:, 0]
    ok = np.isfinite(ours) & np.isfinite(ref)
    assert ok.sum() > 100
    assert np.abs(ours[ok] - ref[ok]).max() <= 1e-2 * np.ptp(ref[ok])


@pytest.mark.parametrize(("rel", "diameter"), [
    ("gaitalytics/test_small.c3d", 14.0), ("BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d", 16.0),
    ("pyCGM/Test_Files/Movement_trial.c3d", 14.0),
    ("biomechZoo/HC040A/Straight/HC040A14.c3d", 14.0),
])
def test_foot_length_is_nexus_foot_scale(rel: str, diameter: float) -> None:
    """dynamics.foot_length (the mean over the trial of |HEE - TOE| less half a marker
    diameter) equals the scale of Nexus's stored foot bone |FOP - FOO| to 1e-3 mm
    (measured 8e-5 mm on all 22 files; the former median of the heel-to-toe distance along
    the foot's z missed by 0.2-4.3 mm on these four). Marker diameters of SOURCES.md
    (HC040A14: 14, measured on Nexus's bones, its PROCESSING says 10)."""
    from gaitangles.kinetics.dynamics import foot_length

    t = read_trial(shared_file(rel))
    for side in "LR":
        nexus = np.linalg.norm(t.markers[side + "FOP"] - t.markers[side + "FOO"], axis=1)
        ours = foot_length(t.markers, side, diameter)
        ok = np.isfinite(nexus)
        assert np.abs(ours[ok] - nexus[ok]).max() < 1e-3, (rel, side)


def test_goal_files_reach_the_goal_on_every_output() -> None:
    """The docs' claim: PiGKad_Motion_FootFlat, PiGKadMed_Motion, PiGKadMed_Motion2 (plates
    4 and 5 by hand), HC002D06 and HC030A05 agree with Nexus to 1e-3 of the range on every
    kinetic output."""
    for rel, plates in (("openma-data/plugingait/PiGKad_Motion_FootFlat.c3d", None),
                        ("openma-data/plugingait/PiGKadMed_Motion.c3d", None),
                        ("openma-data/plugingait/PiGKadMed_Motion2.c3d", "4=-,5=-"),
                        ("biomechZoo/HC002D/Straight/HC002D06.c3d", None),
                        ("biomechZoo/HC030A/Straight/HC030A05.c3d", None)):
        t = read_trial(shared_file(rel), analogs=True)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", KineticsWarning)
            r = compute_kinetics(t, plates=plates)
        for name, ref in vicon_kinetics(t).items():
            comps = (2,) if name.endswith("Power") else (0, 1, 2)
            for k in comps:
                a, b = r.outputs[name][:, k], ref[:, k]
                ok = np.isfinite(a) & np.isfinite(b)
                if ok.sum() == 0 or np.ptp(b[ok]) <= 1e-6:
                    continue
                assert np.abs(a[ok] - b[ok]).max() <= 1e-3 * np.ptp(b[np.isfinite(b)]), \
                    (rel, name, k)


def test_cycles_kinetics_columns(tmp_path: Path) -> None:
    """cycles --kinetics: each side's kinetic columns normalised over its cycles, equal to
    Vicon's stored kinetics normalised the same way (to the frame figures: 2e-3 of the
    range for test_small's knee moment)."""
    from gaitangles.cycles import sample_times, split_cycles, time_normalise

    out = tmp_path / "c.csv"
    p = _run("cycles", str(shared_file(SMALL)), "-o", str(out), "--kinetics")
    assert p.returncode == 0, p.stderr
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    header = list(rows[0])
    assert header.index("KneeMomentX") < header.index("foot_off")
    assert "HipPower" in header and "LKneeMomentX" not in header
    t = read_trial(shared_file(SMALL), analogs=True)
    cycles = [c for c in split_cycles(t.events) if c.side == "L"]
    ref = time_normalise(t.outputs["LKneeMoment"][:, :1], sample_times(t),
                         np.array([c.start for c in cycles]), np.array([c.end for c in cycles]))
    ours = np.array([float(r["KneeMomentX"]) if r["KneeMomentX"] else np.nan
                     for r in rows if r["side"] == "L"]).reshape(len(cycles), 101)
    ok = np.isfinite(ours) & np.isfinite(ref[:, :, 0])
    assert ok.sum() > 100  # the second cycle's stance is off the plates: empty
    rng = np.nanmax(t.outputs["LKneeMoment"][:, 0]) - np.nanmin(t.outputs["LKneeMoment"][:, 0])
    assert np.abs(ours[ok] - ref[:, :, 0][ok]).max() <= 2e-3 * rng


def test_a_plate_given_by_hand_that_is_never_struck_warns() -> None:
    """plates='3=R' on the shipped trial, whose plate 3 is never loaded: the hand
    assignment does nothing, and a warning says so (it was silent); a struck plate
    given by hand does not warn that way."""
    import gaitangles as ga
    from gaitangles.errors import KineticsWarning

    t = ga.read_trial(ga.example_path(), analogs=True)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        r = compute_kinetics(t, plates="3=R")
    assert 3 not in {c.plate for c in r.contacts}
    said = [str(x.message) for x in w if issubclass(x.category, KineticsWarning)]
    assert any("plate 3 is never loaded" in m and "no effect" in m for m in said), said
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        compute_kinetics(t, plates="4=L")
    assert not any("never loaded" in str(x.message) for x in w)
    # a plate whose samples are all NaN is left out with a warning of its own: not also
    # "never loaded ... check the plate's number" (its number is right, its data missing)
    assert t.analogs is not None
    a = t.analogs.copy()
    a[:, np.asarray(t.force_plates[2].channels) - 1] = np.nan
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        compute_kinetics(t.with_changes(analogs=a), plates="3=R")
    said = [str(x.message) for x in w]
    assert any("force plate 3's analog channels are empty" in m for m in said), said
    assert not any("never loaded" in m for m in said), said
