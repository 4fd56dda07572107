"""The faster event detection and stance masks against frozen copies of the old code.

tests/events_reference_impl.py holds the code as it was (main 0d737b7); every result here
must be exactly equal to it (the events are integers, the masks booleans)."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from conftest import shared_file
from events_reference_impl import (
    old_detect_events,
    old_detected_stances,
    old_extrema,
    old_fill_gaps,
    old_first,
    old_progression_signals,
    old_stance_without_plate,
    old_stances,
    old_walking_motion,
)
from test_events import EVENT_FILES
from test_plausibility import STATICS, WALKS

import gaitangles as ga
from gaitangles.errors import MissingMarkerError
from gaitangles.events import (
    _extrema,
    _fill_gaps,
    _first,
    _window_max,
    detect_events,
    progression_signals,
    walking_motion,
)
from gaitangles.kinetics import _detected_stances, _stance_without_plate, _stances
from gaitangles.trial import Event


def _signal(rng: np.random.Generator, n: int) -> np.ndarray:
    """A gait-like signal with noise, plateaus, NaN runs and single NaN samples."""
    t = np.arange(n)
    x = 300 * np.sin(2 * np.pi * t / rng.uniform(40, 140)) + rng.normal(0, 5, n)
    x = np.round(x, int(rng.integers(-1, 2)))  # coarse rounding: equal neighbours
    for _ in range(int(rng.integers(0, 6))):
        a = int(rng.integers(0, n))
        x[a : a + int(rng.integers(1, 30))] = np.nan
    x[rng.random(n) < 0.01] = np.nan
    if rng.random() < 0.2:
        x[int(rng.integers(0, n))] = np.inf
    return x


@pytest.mark.parametrize("seed", range(40))
def test_extrema_as_before(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 3000))
    x = _signal(rng, n)
    for half in (0, 1, 2, 7, 25, 60):
        for guard in (1, 3):
            for maxima in (True, False):
                new = _extrema(x, half, maxima, guard)
                assert np.array_equal(new, old_extrema(x, half, maxima, guard))
                assert new.dtype == np.int64


@pytest.mark.parametrize("seed", range(20))
def test_window_max_is_the_window_maximum(seed: int) -> None:
    """Literal formula: the max of every centred window, cut at the ends."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 400))
    z = rng.normal(size=n)
    z[rng.random(n) < 0.1] = -np.inf
    for half in range(0, 40, 3):
        want = np.array([z[max(i - half, 0) : i + half + 1].max() for i in range(n)])
        assert np.array_equal(_window_max(z, half), want)


def test_first_and_fill_gaps_as_before() -> None:
    rng = np.random.default_rng(3)
    a = rng.normal(size=(50, 3))
    b = a.copy()
    b[0] = np.nan
    c = np.full((50, 3), np.nan)
    c[30, :] = 1.0
    d = np.full((50, 3), np.nan)
    d[:, 0] = 1.0
    m = {"A": a, "B": b, "C": c, "D": d, "E": np.zeros((0, 3))}
    for names in (("A",), ("B",), ("C",), ("D",), ("E",), ("D", "C"), ("X", "E", "B")):
        assert _first(m, names) == old_first(m, names)
    for x in (a, b, c, d):
        for gap in (0, 3, 100):
            assert np.array_equal(_fill_gaps(x, gap), old_fill_gaps(x, gap), equal_nan=True)
    e = a.copy()
    e[10:14] = np.nan
    filled = _fill_gaps(e, 5)
    assert np.isnan(e[10:14]).all()  # the input is not written over
    assert np.isfinite(filled).all()


def _trials() -> list[str]:
    return sorted({*EVENT_FILES, *WALKS, *STATICS})


@pytest.mark.parametrize("rel", _trials())
def test_detect_events_as_before(rel: str) -> None:
    """Every walk and every static of ../shared/data: the same events, signals, motion."""
    t = ga.read_trial(shared_file(rel))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for method in ("zeni-velocity", "zeni"):
            assert detect_events(t, method=method) == old_detect_events(t, method=method)
        try:
            old = old_progression_signals(t)
        except MissingMarkerError:
            with pytest.raises(MissingMarkerError):
                progression_signals(t)
            return
        sig = progression_signals(t)
        assert walking_motion(t, sig) == old_walking_motion(t, old)
        assert sig.keys() == old.keys()
        for k in sig:
            assert np.array_equal(sig[k], old[k], equal_nan=sig[k].dtype != object), k


def test_detect_events_with_gaps_as_before() -> None:
    """The shipped trial, tiled, with marker gaps short (filled) and long (kept)."""
    t = ga.read_trial(ga.example_path())
    reps = 8
    rng = np.random.default_rng(11)
    markers = {}
    for k, v in t.markers.items():
        a = np.tile(v, (reps, 1))
        for _ in range(6):
            s = int(rng.integers(0, a.shape[0]))
            a[s : s + int(rng.integers(1, 40))] = np.nan
        markers[k] = a
    tt = t.with_changes(markers=markers, n_frames=reps * t.n_frames, events=(), outputs={},
                        output_types={})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        new = detect_events(tt)
        assert new == old_detect_events(tt)
    assert len(new) > 4 * reps


def _events(rng: np.random.Generator, n: int, first: int, k: int) -> tuple[Event, ...]:
    out = []
    for _ in range(k):
        frame = int(rng.integers(first - 20, first + n + 20))
        out.append(Event(label=str(rng.choice(["Foot Strike", "Foot Off", "General"])),
                         context=str(rng.choice(["Left", "Right", "General"])),
                         time=(frame - 1) / 100.0, frame=frame))
    return tuple(out)


@pytest.mark.parametrize("seed", range(60))
def test_stance_masks_as_before(seed: int) -> None:
    """Random events (duplicates, outside the trial, other labels) and plate windows."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 600))
    first = int(rng.integers(1, 300))
    t = ga.read_trial(ga.example_path())
    events = _events(rng, n, first, int(rng.integers(0, 40)))
    if seed % 5 == 0:  # the file's events reach over the whole trial
        events += (Event("Foot Strike", "Left", (first - 2) / 100.0, first - 1),
                   Event("Foot Off", "Left", (first + n) / 100.0, first + n + 1))
    detected = _events(rng, n, first, int(rng.integers(0, 60)))
    tt = dataclasses.replace(t, markers={}, outputs={}, output_types={}, n_frames=n,
                             first_frame=first, events=events)
    defined = np.zeros(n, dtype=bool)
    for _ in range(int(rng.integers(0, 5))):
        a = int(rng.integers(0, n))
        defined[a : a + int(rng.integers(1, 80))] = True
    for side in "LR":
        new = _stances(tt, side, detected)
        assert new.shape[1:] == (2,)
        assert [tuple(x) for x in new.tolist()] == old_stances(tt, side, detected)
        for fn, old in ((_stance_without_plate, old_stance_without_plate),
                        (_detected_stances, old_detected_stances)):
            got = fn(tt, side, defined, detected)
            assert got.dtype == bool and got.shape == (n,)
            assert np.array_equal(got, old(tt, side, defined, detected)), fn.__name__


def _lost_frames_inputs(rel: str) -> tuple:  # type: ignore[type-arg]
    from gaitangles.kinetics import _model_foot_scale, compute_kinetics
    from gaitangles.kinetics.dynamics import leg_geometry

    path = ga.example_path() if rel == "example" else shared_file(rel)
    t = ga.read_trial(path, analogs=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = compute_kinetics(t, body_mass=70.0)
    sides = [s for s in "LR" if f"{s}FOO" in t.markers]
    ajc = {s: leg_geometry(t.markers, s, _model_foot_scale(t, s))["ajc"] for s in sides}
    return t, sides, r.contacts, r.reactions, r.outputs, ajc


def _lost_frames_run(fn, *args) -> tuple[list[str], str | None]:  # type: ignore[no-untyped-def]
    from gaitangles.errors import NoKineticsError

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            fn("f.c3d", *args)
            raised = None
        except NoKineticsError as exc:
            raised = str(exc)
    return [str(w.message) for w in caught], raised


@pytest.mark.parametrize("rel", ["example", "BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d",
                                 "BTKData/PiG/PiG_Calibration-FlatFoot-Hole.c3d",
                                 "openma-data/plugingait/PiGKadMed_Motion.c3d"])
@pytest.mark.parametrize("seed", range(4))
def test_check_lost_frames_as_before(rel: str, seed: int) -> None:
    """The lost-frame and off-plate warnings (or the error) on real contacts, with frames
    of the outputs and of the ankle centres emptied at random (seed 0: as computed)."""
    from events_reference_impl import old_check_lost_frames

    from gaitangles.kinetics import _check_lost_frames

    t, sides, contacts, reactions, outputs, ajc = _lost_frames_inputs(rel)
    rng = np.random.default_rng(seed)
    n = t.n_frames
    outputs = {k: v.copy() for k, v in outputs.items()}
    ajc = {k: v.copy() for k, v in ajc.items()}
    if seed:
        for k in outputs:
            if k.endswith(("AnkleMoment", "GroundReactionForce")):
                for _ in range(3):
                    a = int(rng.integers(0, n))
                    outputs[k][a : a + int(rng.integers(1, 20))] = np.nan
        for s in ajc:
            a = int(rng.integers(0, n))
            ajc[s][a : a + int(rng.integers(1, 30)), int(rng.integers(0, 3))] = np.nan
    new = _lost_frames_run(_check_lost_frames, t, sides, contacts, reactions, outputs, ajc)
    old = _lost_frames_run(old_check_lost_frames, t, sides, contacts, reactions, outputs, ajc)
    assert new == old
    if rel == "BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d" and seed == 0:
        assert any("but not its force" in m for m in new[0])  # the off-plate path runs
    assert _lost_frames_run(_check_lost_frames, t, sides, contacts, reactions, outputs,
                            None) == _lost_frames_run(old_check_lost_frames, t, sides,
                                                      contacts, reactions, outputs, None)
