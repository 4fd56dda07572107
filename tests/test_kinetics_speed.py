"""The faster kinetics code computes the same figures, bit for bit, as before.

The oracle is a frozen copy of the code as it was (tests/kinetics_reference_impl.py),
run on real trials and on synthetic clipped channels.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_file
from kinetics_reference_impl import old_plate_reactions

from gaitangles import read_trial
from gaitangles.kinetics.forceplate import plate_reactions

REAL = ["pyCGM/Test_Files/Movement_trial.c3d", "biomechZoo/HC039A/Straight/HC039A17.c3d",
        "gaitalytics/test_small.c3d"]


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)


@pytest.mark.parametrize("rel", REAL)
def test_plate_reactions_as_before(rel: str) -> None:
    t = read_trial(shared_file(rel), analogs=True)
    assert t.analogs is not None
    new = plate_reactions(t.force_plates, t.analogs, t.analog_rate, t.rate, t.n_frames)
    old = old_plate_reactions(t.force_plates, t.analogs, t.analog_rate, t.rate, t.n_frames)
    assert len(new) == len(old) > 0
    for a, b in zip(new, old, strict=True):
        assert a.plate is b.plate
        for field in ("force", "cop", "free_moment", "loaded", "saturated"):
            assert _same(getattr(a, field), getattr(b, field)), (rel, a.plate.number, field)


def test_plate_reactions_as_before_clipped_and_long() -> None:
    """A real trial tiled past one BLAS block (4096 rows), with clipped channels."""
    t = read_trial(shared_file(REAL[2]), analogs=True)
    assert t.analogs is not None
    a = np.tile(t.analogs, (15, 1))
    # rails just outside the recorded range; two channels held at one for a few samples
    limits = np.stack([a.min(axis=0) - 100.0, a.max(axis=0) + 100.0], axis=1)
    a[1000:1008, 2] = limits[2, 1]  # plate 1 Fz clipped
    a[20000:20004, 7] = limits[7, 0]
    n = t.n_frames * 15
    new = plate_reactions(t.force_plates, a, t.analog_rate, t.rate, n, limits=limits)
    old = old_plate_reactions(t.force_plates, a, t.analog_rate, t.rate, n, limits=limits)
    assert old[0].saturated.any() and old[1].saturated.any()
    for x, y in zip(new, old, strict=True):
        for field in ("force", "cop", "free_moment", "loaded", "saturated"):
            assert _same(getattr(x, field), getattr(y, field)), (x.plate.number, field)


def _by_plate(per_side):  # type: ignore[no-untyped-def]
    """Each foot's frames per plate (the union, as compute_kinetics uses them), in the
    order the plates first appear."""
    out: dict[str, list[tuple[int, np.ndarray]]] = {}
    for side, items in per_side.items():
        merged: dict[int, np.ndarray] = {}
        for r, frames in items:
            k = r.plate.number
            merged[k] = frames.copy() if k not in merged else merged[k] | frames
        out[side] = list(merged.items())
    return out


@pytest.mark.parametrize(("rel", "manual"), [
    ("pyCGM/Test_Files/Movement_trial.c3d", None),
    ("biomechZoo/HC039A/Straight/HC039A17.c3d", None),
    ("openma-data/plugingait/PiGKadMed_Motion.c3d", None),  # the other foot takes frames
    ("BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d", None),
    ("openma-data/plugingait/PiGKadMed_Motion.c3d", {1: "L", 2: "R", 3: None}),
    ("gaitalytics/test_small.c3d", {1: "R", 2: "R", 4: "L"}),
])
def test_assignment_as_before(rel: str, manual: dict[int, str | None] | None) -> None:
    from kinetics_reference_impl import old_assign_contacts

    from gaitangles.kinetics.assign import assign_contacts
    from gaitangles.kinetics.dynamics import leg_geometry

    t = read_trial(shared_file(rel), analogs=True)
    assert t.analogs is not None
    reactions = plate_reactions(t.force_plates, t.analogs, t.analog_rate, t.rate, t.n_frames)
    ajc = {s: leg_geometry(t.markers, s)["ajc"] for s in "LR"}
    new_c, new_p = assign_contacts(reactions, t.markers, ajc, manual)
    old_c, old_p = old_assign_contacts(reactions, t.markers, ajc, manual)
    # the same contacts; the frames the other foot takes are a field of the new Contact
    # (printed as capture frames), a 0-based text in the old reason
    assert [c.describe(0) for c in new_c] == [c.describe(0) for c in old_c]
    assert [c.window for c in new_c] == [c.window for c in old_c] and len(old_c) > 0
    a, b = _by_plate(new_p), _by_plate(old_p)
    assert [k for k, _ in a["L"]] == [k for k, _ in b["L"]]
    assert [k for k, _ in a["R"]] == [k for k, _ in b["R"]]
    for side in "LR":
        for (_, x), (_, y) in zip(a[side], b[side], strict=True):
            assert np.array_equal(x, y)
    if rel.endswith("PiGKadMed_Motion.c3d") and manual is None:
        assert any("on frames" in c.reason for c in old_c)


@pytest.mark.parametrize("rel", ["pyCGM/Test_Files/Movement_trial.c3d",
                                 "openma-data/plugingait/PiGKadMed_Motion.c3d"])
def test_compute_kinetics_as_before(rel: str) -> None:
    """The whole path against the old assembly: the frozen reactions and assignment, each
    side's kinetics computing its own pelvis velocity and progression, NaN defaults."""
    import warnings

    from kinetics_reference_impl import old_assign_contacts

    from gaitangles.kinetics import (
        KINETIC_OUTPUTS,
        KINETIC_POWERS,
        _model_foot_scale,
        _side_kinetics,
        compute_kinetics,
    )
    from gaitangles.kinetics.dynamics import leg_geometry

    t = read_trial(shared_file(rel), analogs=True)
    assert t.analogs is not None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        new = compute_kinetics(t)
    reactions = old_plate_reactions(t.force_plates, t.analogs, t.analog_rate, t.rate,
                                    t.n_frames)
    geo = {s: leg_geometry(t.markers, s, _model_foot_scale(t, s)) for s in "LR"}
    _, per_side = old_assign_contacts(reactions, t.markers,
                                      {s: geo[s]["ajc"] for s in "LR"}, None)
    old: dict[str, np.ndarray] = {side + name: np.full((t.n_frames, 3), np.nan)
                                  for side in "LR" for name in KINETIC_OUTPUTS + KINETIC_POWERS}
    for side in "LR":
        _side_kinetics(t, side, geo[side], per_side[side], float(t.subject["Bodymass"]), old)
    assert list(new.outputs) == list(old)
    for k in old:
        assert _same(new.outputs[k], old[k]), (rel, k)
    assert np.isfinite(new.outputs["LKneeMoment"]).any()


def test_inside_plate_as_before() -> None:
    from kinetics_reference_impl import old_inside_plate

    from gaitangles.kinetics.assign import inside_plate

    rng = np.random.default_rng(7)
    corners = np.array([[250.0, 300.0, 0.0], [-250.0, 300.0, 0.0], [-250.0, -300.0, 0.0],
                        [250.0, -300.0, 0.0]]) + rng.normal(size=(4, 3))
    pts = rng.uniform(-400, 400, size=(20_000, 3))
    pts[::97] = np.nan
    pts[5, :2] = corners[0, :2]  # on a corner
    for margin in (0.0, 12.5):
        old = old_inside_plate(pts, corners, margin)
        assert np.array_equal(inside_plate(pts, corners, margin), old)
        assert 0 < old.sum() < old.size


@pytest.mark.parametrize("seed", range(30))
def test_frame_means_of_column_major_as_before(seed: int) -> None:
    """The column-major copy of the channels is averaged to frames as the row-major view
    was, the trial's ends and the last block (summed row by row) included."""
    from kinetics_reference_impl import old_frame_means

    from gaitangles.kinetics.forceplate import frame_means

    rng = np.random.default_rng(seed)
    spf = int(rng.choice([1, 2, 3, 9, 10, 20]))
    n_frames = int(rng.integers(1, 80))
    n = max(n_frames * spf + int(rng.integers(-spf + 1, 3 * spf)), 1)
    view = (rng.normal(size=(n, 30)) * 1e3)[:, 3:9]
    assert np.array_equal(frame_means(np.asfortranarray(view), spf, n_frames),
                          old_frame_means(view, spf, n_frames), equal_nan=True)


@pytest.mark.parametrize("kind", [1, 2, 3, 4])
def test_every_plate_type_and_zero_baseline_as_before(tmp_path, kind: int) -> None:  # type: ignore[no-untyped-def]
    from dataclasses import replace

    from kinetics_builders import write_plate_c3d
    from kinetics_reference_impl import old_ground_reaction

    from gaitangles.kinetics.forceplate import ground_reaction

    write_plate_c3d(tmp_path / f"type{kind}.c3d", kind, n_frames=60)
    t = read_trial(tmp_path / f"type{kind}.c3d", analogs=True)
    assert t.analogs is not None
    rng = np.random.default_rng(kind)
    analogs = t.analogs + rng.normal(size=t.analogs.shape) * 0.37  # no exact sums
    for zero in ((1, 0), (1, 7), (3, 40)):
        plate = replace(t.force_plates[0], zero=zero)
        a = ground_reaction(plate, analogs, 10, 60)
        b = old_ground_reaction(plate, analogs, 10, 60)
        for field in ("force", "cop", "free_moment", "loaded", "saturated"):
            assert _same(getattr(a, field), getattr(b, field)), (kind, zero, field)
