"""The gcv-spline's search for ``p`` is GCVSPL's own: against GCVSPL.FOR's outputs.

tests/data/gcvspl_reference.json holds what Woltring's GCVSPL.FOR (1986-05-12, compiled with
gfortran; mode 2, M = 3, unit weights, knots at the frames 0..n-1) returned and evaluated on
the 132 centres of mass (3 segments x 2 sides x 22 files) of docs/validation-kinetics.md,
computed from Nexus's stored bones, and on nine synthetic series built from the formula
below. GCVSPL's GCV values and ours agree to 1e-10 (relative) down to p = 1e-6; below it
both are rounding noise (GCVSPL's to 1e-7, ours worse: the banded normal equations), so
where GCVSPL's walk went past p = 1e-6 towards interpolation ours must stop at its end,
:data:`~gaitangles.kinetics.dynamics.GCV_P_MIN`, and interpolate.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import REPO, shared_file

REFERENCE = json.loads((REPO / "tests" / "data" / "gcvspl_reference.json").read_text())


def _synthetic(n: int, noise: float) -> np.ndarray:
    i = np.arange(n, dtype=np.float64)
    base = np.stack([100 * np.sin(i / 23.0), 80 * np.cos(i / 31.0),
                     50 * np.sin(i / 17.0 + 1.0)], axis=1)
    wobble = np.stack([np.sin(i * i * 0.7), np.sin(i * i * 1.3 + 0.5),
                       np.sin(i * i * 2.1 + 1.0)], axis=1)
    return base + noise * wobble


def _check(ours: float, gcvspl: float | None) -> None:
    from gaitangles.kinetics.dynamics import GCV_P_MIN

    floor = float(np.log10(GCV_P_MIN))
    if gcvspl is None or gcvspl < floor:  # GCVSPL walked on into the rounding noise
        assert ours < floor + 0.5, (ours, gcvspl)
    else:
        assert ours == pytest.approx(gcvspl, abs=1e-3)


def test_start_is_gcvspl_norm_ratio() -> None:
    """GCVSPL starts at p = 1 / EL; EL as GCVSPL.FOR computed it, n = 6 to 5000."""
    from gaitangles.kinetics.dynamics import gcvspl_start

    for n, el in REFERENCE["el"].items():
        assert gcvspl_start(int(n)) == pytest.approx(1.0 / el, rel=1e-12), n


@pytest.mark.parametrize("case", REFERENCE["synthetic"], ids=lambda c: f"{c['n']}-{c['noise']}")
def test_search_equals_gcvspl_synthetic(case: dict) -> None:
    from gaitangles.kinetics.dynamics import gcv_log10p

    _check(gcv_log10p(_synthetic(case["n"], case["noise"])), case["log10p"])


def _centre_of_mass(rel: str, segment: str) -> np.ndarray:
    import gaitangles as ga
    from gaitangles.kinetics import _model_foot_scale
    from gaitangles.kinetics.dynamics import leg_geometry

    trial = ga.read_trial(shared_file(rel))
    side, seg = segment[0], segment[1:]
    return leg_geometry(trial.markers, side, _model_foot_scale(trial, side))["c_" + seg]


def test_search_equals_gcvspl_on_every_centre_of_mass() -> None:
    """All 132 series: our ``log10 p`` is GCVSPL's to 1e-3 wherever GCVSPL's p >= 1e-6
    (56 series; measured: 2e-4 at most), and at interpolation where GCVSPL went there."""
    from gaitangles.kinetics.dynamics import gcv_log10p

    by_file: dict[str, list[dict]] = {}
    for s in REFERENCE["series"]:
        by_file.setdefault(s["file"], []).append(s)
    compared = 0
    for rel, series in by_file.items():
        for s in series:
            c = _centre_of_mass(rel, s["segment"])
            y = c[s["first"]: s["first"] + s["n"]]
            assert np.isfinite(y).all() and len(y) == s["n"]
            _check(gcv_log10p(y), s["log10p"])
            compared += s["log10p"] is not None and s["log10p"] >= -6.0
    assert compared >= 50


def test_search_evaluates_gcvspl_sequence(monkeypatch: pytest.MonkeyPatch) -> None:
    """The control flow itself: on PiG_Motion-FlatFoot-Full's feet our search evaluates GCV
    at GCVSPL's own sequence of p (start, the doubling / halving walk, the golden section),
    the left foot (a local minimum) to its end; the right foot (two minima: GCVSPL walks
    towards interpolation) up to the walk's end at p = 1e-6."""
    import math

    import gaitangles.kinetics.dynamics as dyn
    from gaitangles.kinetics.dynamics import GCV_P_MIN

    seq = REFERENCE["sequence"]
    for segment in ("Lfoot", "Rfoot"):
        c = _centre_of_mass(seq["file"], segment)
        ok = np.isfinite(c).all(axis=1)
        y = c[ok]
        seen: list[float] = []
        original = dyn.gcvspl_search

        def spy(gcv, n, refine=None, _seen=seen, _orig=original):  # type: ignore[no-untyped-def]
            def logged(logp: float) -> float:
                _seen.append(10.0**logp)
                return float(gcv(logp))
            return _orig(logged, n, refine="golden")

        monkeypatch.setattr(dyn, "gcvspl_search", spy)
        best = dyn._gcv_search(y)[0]
        monkeypatch.undo()
        # GCVSPL's last call is the final spline at the result, which ours takes from the
        # evaluations already made
        want = seq[segment][:-1] if segment == "Lfoot" else [
            p for p in seq[segment] if p >= GCV_P_MIN / 2.0]
        if segment == "Lfoot":
            assert best == pytest.approx(math.log10(seq[segment][-1]), abs=1e-5)
        else:  # GCVSPL goes on below our floor: ours stops there
            assert seen[-1] < GCV_P_MIN and len(want) < len(seq[segment])
        assert len(seen) == len(want), segment
        # equal p for p, until the golden section's bracket is so narrow (relative width
        # ~4e-6, the 29th evaluation of the left foot) that GCV differs between its points
        # by less than the two implementations' rounding (5e-12 relative); from there on
        # within GCVSPL's own tolerance
        same = [math.isclose(a, b, rel_tol=1e-9) for a, b in zip(seen, want, strict=True)]
        k = same.index(False) if False in same else len(same)
        assert k >= min(25, len(same)), (segment, k)
        for a, b in zip(seen[k:], want[k:], strict=True):
            assert math.isclose(a, b, rel_tol=1e-5), (segment, a, b)


def test_brent_refinement_gives_the_golden_sections_accelerations(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The default refinement (Brent on log10 p inside GCVSPL's own bracket, the same
    walk) and GCVSPL's golden section give the same accelerations on all 132 centres of
    mass: to 1e-6 of each series' range (measured: 3e-8; the two land within 1e-4 in
    log10 p of each other except where GCV is flat to 1e-12 near interpolation,
    p < 1e-5, where the spline is the interpolating one either way), in fewer
    evaluations (measured: 2580 against 3227 in all, the walks included)."""
    import gaitangles.kinetics.dynamics as dyn

    original = dyn.gcvspl_search
    counts = {"brent": 0, "golden": 0}

    def counting(gcv, n, refine="brent"):  # type: ignore[no-untyped-def]
        def counted(logp: float) -> float:
            counts[refine] += 1
            return float(gcv(logp))
        return original(counted, n, refine=refine)

    monkeypatch.setattr(dyn, "gcvspl_search", counting)
    by_file: dict[str, list[dict]] = {}
    for s in REFERENCE["series"]:
        by_file.setdefault(s["file"], []).append(s)
    seen, worst = 0, 0.0
    for rel, series in by_file.items():
        for s in series:
            c = _centre_of_mass(rel, s["segment"])
            y = c[s["first"]: s["first"] + s["n"]]
            acc = {}
            for how in counts:
                monkeypatch.setattr(dyn, "GCV_REFINE", how)
                acc[how] = dyn.gcv_spline_second_derivative(y, 100.0)
            span = float(np.ptp(acc["golden"], axis=0).max())
            worst = max(worst, float(np.abs(acc["brent"] - acc["golden"]).max()) / span)
            seen += 1
    assert seen == 132
    assert worst < 1e-6, worst
    assert counts["brent"] < 0.85 * counts["golden"], counts
