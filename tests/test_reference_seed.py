"""The seed definition on real Nexus files: against Vicon's stored angles, CSV vs C3D."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import data_file, shared_file
from seed_literal import literal_seed_angles

import gaitangles as ga
from gaitangles.angles import JOINT_OUTPUTS
from gaitangles.plugin_gait.nexus import vicon_outputs

pytestmark = pytest.mark.reference

# float Nexus files with tibial torsion 0 and knee flexion < 90 deg (docs/validation.md)
TORSION_ZERO = [
    "BTKData/PiG/PiG_Motion3_FF.c3d",
    "BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d",
    "BTKData/PiG/PiG_Motion-FlatFoot-One.c3d",
    "openma-data/plugingait/PiGKad_Motion.c3d",
    "openma-data/plugingait/PiG_Motion4_noFF_noHO.c3d",
    "pyCGM/ROM/Sample_Static.c3d",
]


@pytest.mark.parametrize("rel", TORSION_ZERO)
def test_seed_equals_vicon_within_1e3(rel):
    t = ga.read_trial(data_file(rel))
    ref = vicon_outputs(t)
    ours = ga.seed_angles(t.markers)
    for k in JOINT_OUTPUTS:
        assert np.nanmax(np.abs(ours[k] - ref[k])) <= 1e-3, k
        # and no frame where one side has a value and the other has none
        np.testing.assert_array_equal(np.isnan(ours[k]), np.isnan(ref[k]), err_msg=k)


def test_example_trial_within_its_documented_floor(example_c3d):
    """test_small.c3d: 3.5e-3 deg, a property of the file (../shared/PLUGIN-GAIT.md)."""
    t = ga.read_trial(example_c3d)
    ours = ga.seed_angles(t.markers)
    worst = max(np.nanmax(np.abs(ours[k] - t.outputs[k])) for k in JOINT_OUTPUTS)
    assert 1e-4 < worst <= 3.5e-3


def test_deep_knee_flexion_trial_not_folded():
    """Movement_trial reaches 103 deg of knee flexion: atan2 keeps it, arcsin would fold."""
    t = ga.read_trial(shared_file("pyCGM/Test_Files/Movement_trial.c3d"))
    ours = ga.seed_angles(t.markers)
    ref = vicon_outputs(t)
    assert np.nanmax(ref["LKneeAngles"][:, 0]) > 100
    for k in JOINT_OUTPUTS:
        assert np.nanmax(np.abs(ours[k] - ref[k])) <= 1e-3, k
    lit = literal_seed_angles(t.markers)
    assert np.nanmax(np.abs(lit["LKneeAngles"][:, 0] - ref["LKneeAngles"][:, 0])) > 5


def test_literal_formulas_differ_only_by_input_non_orthogonality(example_c3d):
    """On float32 data the seed's y_dir is not exactly perpendicular to z_dir.

    The literal formulas use y_dir as it is; we orthogonalise it (docs/conventions.md). The
    difference per frame is bounded by the worst deviation from 90 deg between any segment's
    y and z directions in that frame (measured: 1.09x; bound 1.5x), up to 3.2e-3 deg in
    this file, whose KNE-KJC is 0.003 deg off (../shared/PLUGIN-GAIT.md).
    """
    from gaitangles.angles import _SEED_SPEC

    t = ga.read_trial(example_c3d)
    m = t.markers
    ours, lit = ga.seed_angles(m), literal_seed_angles(m)
    dev = []
    for o, zt, yt, _ in _SEED_SPEC.values():
        z, y = m[zt] - m[o], m[yt] - m[o]
        c = np.sum(z * y, 1) / np.linalg.norm(z, axis=1) / np.linalg.norm(y, axis=1)
        dev.append(np.degrees(np.abs(np.arcsin(c))))
    bound = 1.5 * np.max(dev, axis=0) + 1e-9
    for k in JOINT_OUTPUTS:
        assert (np.abs(ours[k] - lit[k]).max(axis=1) <= bound).all(), k


def test_nexus_csv_and_c3d_of_the_same_trial_agree():
    c3d = ga.read_trial(shared_file("pyCGM/ROM/Sample_Static.c3d"))
    csv = ga.read_trial(shared_file("pyCGM/ROM/Sample_Static.csv"))
    assert csv.first_frame == c3d.first_frame and csv.n_frames == c3d.n_frames
    a, b = ga.seed_angles(c3d.markers), ga.seed_angles(csv.markers)
    for k in JOINT_OUTPUTS:
        assert np.nanmax(np.abs(a[k] - b[k])) <= 2e-3, k


def test_tibial_torsion_shows_up_only_in_seed_knee():
    t = ga.read_trial(data_file("biomechZoo/HC039A/Straight/HC039A17.c3d"))
    ref = vicon_outputs(t)
    ours = ga.seed_angles(t.markers)
    tt = np.degrees([abs(t.subject["LTibialTorsion"]), abs(t.subject["RTibialTorsion"])])
    for i, side in enumerate("LR"):
        err = np.nanmax(np.abs(ours[side + "KneeAngles"][:, 2] - ref[side + "KneeAngles"][:, 2]))
        assert err == pytest.approx(tt[i], rel=0.05)
        assert np.nanmax(np.abs(ours[side + "HipAngles"] - ref[side + "HipAngles"])) <= 1e-3
        assert np.nanmax(np.abs(ours[side + "AnkleAngles"] - ref[side + "AnkleAngles"])) <= 1.2e-3
