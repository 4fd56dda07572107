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


# --- issue 12: the force plates and the plate assignment made faster, the same figures ---


def _noisy_channels(rng: np.random.Generator, n: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Quantised samples with runs at the rails, long plateaus at an extreme, NaN."""
    q = float(rng.choice([0.5, 1.0, 7.0]))
    x = np.round(rng.normal(size=(n, k)) * rng.choice([3.0, 30.0, 300.0]) / q) * q
    lim = np.stack([np.full(k, -rng.choice([10.0, 50.0, 500.0])),
                    np.full(k, rng.choice([10.0, 50.0, 500.0]))], axis=1)
    lim[rng.random(k) < 0.2] = np.nan
    if rng.random() < 0.7:
        x = np.clip(x, lim[:, 0] - rng.random() * 1e-5, lim[:, 1])
    for _ in range(int(rng.integers(0, 6))):
        if n > 60:
            j, a, run = int(rng.integers(k)), int(rng.integers(n - 50)), int(rng.integers(3, 40))
            col = x[:, j][np.isfinite(x[:, j])]  # a channel without rails is all NaN here
            if col.size:
                x[a : a + run, j] = col.max() if rng.random() < 0.5 else col.min()
    if rng.random() < 0.2:
        x[rng.random((n, k)) < 0.02] = np.nan
    return x, lim


@pytest.mark.parametrize("seed", range(40))
def test_saturation_rules_as_on_main(seed: int) -> None:
    """clipped_samples, plateau_samples and saturated_samples give main's masks, and
    saturated_runs exactly their runs, on channels that clip, plateau and hold NaN, in
    both memory layouts and across the extremes' blocks."""
    from kinetics_reference_impl import main_clipped_samples, main_plateau_samples

    from gaitangles.io.analog import (
        EXTREME_BLOCK,
        clipped_samples,
        plateau_samples,
        saturated_runs,
        saturated_samples,
    )

    rng = np.random.default_rng(seed)
    n = int(rng.integers(0, 12 * EXTREME_BLOCK))
    x, lim = _noisy_channels(rng, n, int(rng.integers(1, 8)))
    if seed % 3 == 0:
        x = np.asfortranarray(x)
    if seed % 5 == 0:
        x = np.hstack([x, x])[:, 1 : x.shape[1] + 1]  # a strided view
        lim = np.vstack([lim, lim])[1 : x.shape[1] + 1]
    rate = float(rng.choice([100.0, 1000.0, 2000.0]))
    clip, plat = main_clipped_samples(x, lim), main_plateau_samples(x, rate)
    assert np.array_equal(clipped_samples(x, lim), clip)
    assert np.array_equal(plateau_samples(x, rate), plat)
    assert np.array_equal(saturated_samples(x, lim, rate), clip | plat)
    mask = np.zeros(x.shape, dtype=bool)
    for j, a, b in saturated_runs(x, lim, rate).tolist():
        mask[a : b + 1, j] = True
    assert np.array_equal(mask, clip | plat)


def test_saturation_rules_catch_something() -> None:
    """The fuzz above is not vacuous: its channels clip and plateau."""
    from kinetics_reference_impl import main_clipped_samples, main_plateau_samples

    hits = [0, 0]
    for seed in range(40):
        rng = np.random.default_rng(seed)
        n = int(rng.integers(0, 12 * 128))
        x, lim = _noisy_channels(rng, n, int(rng.integers(1, 8)))
        hits[0] += bool(main_clipped_samples(x, lim).any())
        hits[1] += bool(main_plateau_samples(x, 1000.0).any())
    assert hits[0] >= 10 and hits[1] >= 5


@pytest.mark.parametrize("seed", range(30))
def test_sample_pass_is_frame_means_extremes_and_lever_counts(seed: int) -> None:
    """The one pass over the samples gives frame_means' frames bit for bit (the trial's
    ends and the last block included), the channels' extremes, and moment_scale's counts,
    whatever the chunk size."""
    from gaitangles.io.analog import ChannelExtremes
    from gaitangles.kinetics import forceplate as fp

    rng = np.random.default_rng(seed)
    spf = int(rng.choice([1, 2, 3, 8, 9, 10, 20]))
    n_frames = int(rng.integers(1, 400))
    n = max(n_frames * spf + int(rng.integers(-3 * spf, 3 * spf)), 0)
    rows = (rng.normal(size=(n, 30)) * 1e3)[:, 3:11]  # a row-major view, as analogs
    rows[rng.random(rows.shape) < 0.01] = np.nan
    old = fp._CHUNK_SAMPLES
    try:
        fp._CHUNK_SAMPLES = int(rng.choice([1, 300, 4096]))
        sp = fp._sample_pass(rows, spf, n_frames, lever_force=500.0,
                             levers=[(2, 3, 4), (5, 6, 7)])
    finally:
        fp._CHUNK_SAMPLES = old
    assert sp.means is not None
    assert _same(sp.means, fp.frame_means(rows, spf, n_frames))
    want = ChannelExtremes.of(np.asfortranarray(rows))
    for a, b in zip(sp.extremes, want, strict=True):
        assert _same(a, b)
    for (cz, cx, cy), got in zip([(2, 3, 4), (5, 6, 7)], sp.lever, strict=True):
        fz = np.abs(rows[:, cz])
        with np.errstate(invalid="ignore"):
            on = fz > 500.0
            lever = np.hypot(rows[on, cx], rows[on, cy]) / fz[on]
            assert got == (int(on.sum()), int((~np.isnan(lever)).sum()),
                           int((lever < 1.0).sum()))


@pytest.mark.parametrize("seed", range(200))
def test_median_below_is_the_median(seed: int) -> None:
    """moment_scale's decision from counts is nanmedian's, ties and NaN included."""
    from gaitangles.kinetics.forceplate import _median_below

    rng = np.random.default_rng(seed)
    v = rng.choice([0.25, 0.5, 0.9999999999999999, 1.0, 1.0000000000000002, 3.0, np.nan],
                   size=int(rng.integers(1, 12)))
    v[0] = v[0] if np.isfinite(v).any() else 1.0  # all NaN: nanmedian's own warning
    assert _median_below(v, 1.0) == (float(np.nanmedian(v)) < 1.0)


@pytest.mark.parametrize("seed", range(20))
def test_saturated_frames_as_on_main(seed: int) -> None:
    """The frames marked saturated from the runs are main's, from its per-sample mask."""
    from kinetics_reference_impl import main_saturated_frames

    from gaitangles.kinetics.forceplate import _saturated

    rng = np.random.default_rng(100 + seed)
    spf = int(rng.choice([1, 2, 3, 10, 20]))
    n_frames = int(rng.integers(1, 200))
    x, lim = _noisy_channels(rng, n_frames * spf, 6)
    got = _saturated(x, lim, spf, n_frames, 1000.0)
    assert np.array_equal(got, main_saturated_frames(x, lim, spf, n_frames, 1000.0))


def test_joint_pass_is_each_plates_own() -> None:
    """plate_reactions' one pass over every plate's channels gives what each plate's
    ground_reaction and moment_scale give alone, on the tiled real trial with clipped
    channels, a plateau and a NaN sample."""
    from gaitangles.kinetics.forceplate import ground_reaction, moment_scale

    t = read_trial(shared_file(REAL[2]), analogs=True)
    assert t.analogs is not None
    a = np.tile(t.analogs, (7, 1))
    limits = np.stack([a.min(axis=0) - 100.0, a.max(axis=0) + 100.0], axis=1)
    a[1000:1008, 2] = limits[2, 1]
    a[5005:5100, 14] = a[:, 14].max()
    a[9000, 20] = np.nan
    n = t.n_frames * 7
    rs = plate_reactions(t.force_plates, a, t.analog_rate, t.rate, n, limits=limits,
                         units=t.analog_units)
    assert sum(r.saturated.any() for r in rs) >= 2
    for r in rs:
        p = r.plate
        alone = ground_reaction(p, a, 10, n, limits=limits, analog_rate=t.analog_rate,
                                moment_scale=moment_scale(p, a, t.analog_units))
        for field in ("force", "cop", "free_moment", "loaded", "saturated"):
            assert _same(getattr(r, field), getattr(alone, field)), (p.number, field)


@pytest.mark.parametrize("rel", ["openma-data/plugingait/PiGKadMed_Motion2.c3d",
                                 "gaitalytics/test_small.c3d",
                                 "pyCGM/Test_Files/Movement_trial.c3d"])
def test_plate_geometry_on_fewer_frames_as_on_main(rel: str) -> None:
    """The ankle over a plate (asked near the plate's box only) and the foot markers'
    distances (on the strikes' frames only) are main's, frame for frame, with markers
    lifted above ANKLE_HEIGHT and lost on some frames (main's quirk kept: a marker too
    high is the largest float away, a lost one infinitely far)."""
    from kinetics_reference_impl import main_nearest_foot, main_over

    from gaitangles.kinetics.assign import _nearest_foot, _over
    from gaitangles.kinetics.dynamics import leg_geometry

    t = read_trial(shared_file(rel), analogs=True)
    rng = np.random.default_rng(3)
    lifted, lost = rng.random(t.n_frames) < 0.2, rng.random(t.n_frames) < 0.1
    markers = {}
    for name, v in t.markers.items():
        v = np.array(v)
        if name[1:] in ("HEE", "TOE", "ANK", "FOO", "FOP", "FOA", "FOL", "TIO", "TIA", "TIL",
                        "TIP"):
            v[lifted, 2] += 350.0
            v[lost, 0] = np.nan  # seen from above, nowhere
        markers[name] = v
    quirks = [False, False]
    ajc = {s: leg_geometry(markers, s)["ajc"] for s in "LR"}
    frames = np.sort(rng.choice(t.n_frames, size=t.n_frames // 3, replace=False))
    for p in t.force_plates:
        for s in "LR":
            assert np.array_equal(_over(ajc[s], p.corners), main_over(ajc[s], p.corners))
        best, name, side = _nearest_foot(markers, ajc, p.corners, frames)
        b0, n0, s0 = main_nearest_foot(markers, ajc, p.corners, 0, t.n_frames)
        assert _same(best, b0[frames]) and (name == n0[frames]).all()
        assert (side == s0[frames]).all()
        quirks[0] |= bool((b0 == np.finfo(np.float64).max).any())
        quirks[1] |= bool(np.isinf(b0).any())
    assert quirks == [True, True]


def test_plate_reactions_raw_bits_where_fz_is_an_arithmetic_nan() -> None:
    """A plate whose Fz samples alternate +inf and -inf (their mean an arithmetic NaN):
    the centre of pressure and the free moment hold the old code's NaNs to the raw bits
    (+NaN; the faster code's in-place division kept the arithmetic -NaN: second review)."""
    import gaitangles as ga

    t = read_trial(ga.example_path(), analogs=True)
    assert t.analogs is not None
    a = t.analogs.copy()
    fz = int(np.asarray(t.force_plates[0].channels)[2]) - 1
    a[0::2, fz] = np.inf
    a[1::2, fz] = -np.inf
    import warnings

    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the units check has no loaded sample to go by
        new = plate_reactions(t.force_plates, a, t.analog_rate, t.rate, t.n_frames)
        old = old_plate_reactions(t.force_plates, a, t.analog_rate, t.rate, t.n_frames)
    for field in ("force", "cop", "free_moment"):
        x, y = getattr(new[0], field), getattr(old[0], field)
        assert np.isnan(x).any()
        assert x.tobytes() == y.tobytes(), field
