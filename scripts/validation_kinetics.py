"""Regenerate docs/validation-kinetics.md and docs/validation-kinetics.json from ../shared/data.

Usage::

    python scripts/validation_kinetics.py [--data ../shared/data]

For every C3D in the data folder that stores Vicon's kinetics with force plates, a body
mass and events, this computes our Plug-in Gait kinetics from Nexus's stored bones and,
for each output, the max |ours - Vicon| over the frames both define, relative to Vicon's
range of that output over the trial (the worst side and component). Acceptance: 1e-2;
goal: 1e-3 (the float32 floor). Every file above the goal names its measured cause.
tests/test_validation_kinetics.py recomputes every figure and fails when the code and the
table disagree.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parent.parent
DEFAULT_DATA = REPO.parent / "shared" / "data"

ACCEPT = 1e-2
GOAL = 1e-3
#: Frames at each end of the range Vicon defines that the "interior" column leaves out.
EDGE = 3
#: A component whose range over the trial is below this (output units) is not compared:
#: relative to nothing (HC039A31's left ankle moment Y is 2e-14 on every frame).
RANGE_FLOOR = 1e-6

#: Output families in table order (each: both sides, three components; powers: Z).
FAMILIES = (
    "GroundReactionForce", "NormalisedGRF", "AnkleForce", "KneeForce", "HipForce",
    "AnkleMoment", "KneeMoment", "HipMoment", "AnklePower", "KneePower", "HipPower",
)
SHORT = {
    "GroundReactionForce": "GRF", "NormalisedGRF": "norm. GRF", "AnkleForce": "ankle F",
    "KneeForce": "knee F", "HipForce": "hip F", "AnkleMoment": "ankle M",
    "KneeMoment": "knee M", "HipMoment": "hip M", "AnklePower": "ankle P",
    "KneePower": "knee P", "HipPower": "hip P",
}

#: (file, plates by hand, why) - the files Vicon's kinetics were computed on.
FILES: tuple[tuple[str, str | None, str], ...] = (
    ("gaitalytics/test_small.c3d", None, ""),
    ("BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d", None, ""),
    ("BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d", None, ""),
    ("BTKData/PiG/PiG_Motion-FlatFoot-One.c3d", None, ""),
    ("BTKData/PiG/PiG_Motion3_FF.c3d", None, ""),
    ("BTKData/PiG/PiG_Motion3_FF_N18.c3d", None, ""),
    ("BTKData/PiG/PiG_Motion3_noFF.c3d", None, ""),
    ("BTKData/others/FunctionalWalk.c3d", None, ""),
    ("openma-data/plugingait/PiGKad_Motion.c3d", None, ""),
    ("openma-data/plugingait/PiGKad_Motion_FootFlat.c3d", None, ""),
    ("openma-data/plugingait/PiGKadMed_Motion.c3d", None, ""),
    ("openma-data/plugingait/PiGKadMed_Motion2.c3d", None, ""),
    ("openma-data/plugingait/PiG_Motion4_noFF_noHO.c3d", None, ""),
    ("pyCGM/Test_Files/Movement_trial.c3d", "2=-,3=-",
     "stairs (four treads 195 mm apart, walked down): Nexus used plates 1 (floor) and 4 "
     "(top) and rejected the middle treads 2 and 3. Measured on the four strikes, nothing "
     "in the file separates them: on each a foot marker is over the plate on every loaded "
     "frame (the rule that rejects PiGKadMed_Motion2's plates 4 and 5), the toe marker "
     "overhangs the tread's edge by 28-72 mm on kept and rejected treads alike, the other "
     "foot passes over the plate 118-180 mm above it on all four, and the centre of pressure "
     "stays between heel and toe (0.29-0.89 of their distance) on all four; so plates 2 and 3 are set by hand "
     "(automatically they go to the foot on them)"),
    ("biomechZoo/HC002D/Straight/HC002D06.c3d", None, ""),
    ("biomechZoo/HC030A/Straight/HC030A05.c3d", None, ""),
    ("biomechZoo/HC039A/Straight/HC039A17.c3d", None, ""),
    ("biomechZoo/HC040A/Straight/HC040A14.c3d", None, ""),
    ("biomechZoo/HC002D/Turn/HC002D25.c3d", None, ""),
    ("biomechZoo/HC030A/Turn/HC030A22.c3d", None, ""),
    ("biomechZoo/HC039A/Turn/HC039A31.c3d", None, ""),
    ("biomechZoo/HC040A/Turn/HC040A40.c3d", None, ""),
)

#: Files that store Vicon kinetics but cannot be compared, and why.
LEFT_OUT: tuple[tuple[str, str], ...] = (
    ("c3d.org/sample03/gait-pig.c3d", "no Bodymass (pre-Nexus VCM file, integer storage)"),
    ("c3d.org/sample03/gait-pig-nz.c3d", "no Bodymass"),
    ("c3d.org/sample09/PlugInC3D.c3d", "no Bodymass (Workstation 4.4, integer storage)"),
    ("c3d.org/sample23/Vicon_analysis.c3d", "no Bodymass"),
)


def _rel(entry: dict[str, Any]) -> float | None:
    if entry["max_abs"] is None or not entry["range"]:
        return None
    return float(entry["max_abs"] / entry["range"])


#: Plates set by hand per dynamic trial (the reasons are in FILES).
MANUAL = {rel: plates for rel, plates, _ in FILES if plates}


#: Static/dynamic pairs for the kinetics beyond tests/plugin_gait/pairs.py (which the angle
#: validation shares): each turning walk with its subject's static and the straight walk's
#: settings (SOURCES.md), FunctionalWalk with its static (Workstation: ``Marker Diameter``
#: 14 and foot flat stored in the static).
EXTRA_PAIRS: dict[str, tuple[str, dict[str, float], dict[str, float]]] = {
    **{
        f"biomechZoo/{s}/Turn/{d}.c3d": (
            f"biomechZoo/{s}/Static/{st}.c3d", {"MarkerDiameter": 14.0},
            {"MarkerDiameter": 10.0, "LeftFootFlat": 1.0, "RightFootFlat": 1.0})
        for s, st, d in (("HC002D", "HC002D02", "HC002D25"), ("HC030A", "HC030A01", "HC030A22"),
                         ("HC039A", "HC039A01", "HC039A31"), ("HC040A", "HC040A04", "HC040A40"))
    },
    "BTKData/others/FunctionalWalk.c3d": (
        "BTKData/others/FunctionalStatic.c3d", {"MarkerDiameter": 14.0},
        {"LeftFootFlat": 1.0, "RightFootFlat": 1.0}),
}

#: Measured causes of the physical-marker rows that are not those of the bones' rows.
PAIR_NOTES: dict[str, str] = {
    "biomechZoo/HC040A/Straight/HC040A14.c3d":
        "the static is not the one Nexus calibrated this walk on (docs/validation.md): our "
        "static offsets, hence the foot axes, differ from Nexus's",
    "biomechZoo/HC040A/Turn/HC040A40.c3d":
        "the same static as HC040A14, not the one Nexus calibrated this subject's walks on "
        "(docs/validation.md): our static offsets, hence the foot axes, differ from Nexus's",
}


def _static_for(rel: str) -> tuple[str | None, dict[str, float], dict[str, float]]:
    """(static, settings, static-only settings) of a dynamic trial; no static: None."""
    sys.path.insert(0, str(REPO / "tests" / "plugin_gait"))
    import pairs

    for pair in pairs.PAIRS:
        if pair.dynamic == rel:
            return pair.static, dict(pair.settings), dict(pair.static_settings)
    if rel in EXTRA_PAIRS:
        st, settings, static_settings = EXTRA_PAIRS[rel]
        return st, dict(settings), dict(static_settings)
    return None, {}, {}


def _bone_differences(nexus: Any, ours: Any) -> tuple[float, float]:
    """(max |joint centre| difference in mm, max segment axis difference in deg) of our
    model's leg bones against Nexus's stored ones, both sides, frames both define."""
    centre, axes = 0.0, 0.0
    for side in "LR":
        for point in ("TIO", "FEO", "FEP"):
            a, b = nexus.get(side + point), ours.get(side + point)
            if a is not None and b is not None:
                d = np.linalg.norm(np.asarray(a) - np.asarray(b), axis=1)
                if np.isfinite(d).any():
                    centre = max(centre, float(np.nanmax(d)))
        for seg in ("FO", "TI", "FE"):
            for k in "ALP":
                names = (side + seg + "O", side + seg + k)
                if not all(n in nexus and n in ours for n in names):
                    continue
                u = np.asarray(nexus[names[1]]) - np.asarray(nexus[names[0]])
                v = np.asarray(ours[names[1]]) - np.asarray(ours[names[0]])
                with np.errstate(invalid="ignore"):
                    c = np.einsum("ni,ni->n", u, v) / (
                        np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))
                    d = np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))
                if np.isfinite(d).any():
                    axes = max(axes, float(np.nanmax(d)))
    return centre, axes


def pair_rows(data: Path, bones: list[dict[str, Any]] | None = None) -> list[dict[str, Any]]:
    """Kinetics from the physical-marker model on every file of the bones' table: the
    dynamic's virtual markers (bones) and Vicon outputs deleted and rebuilt by our model,
    calibrated on the matching static (tests/plugin_gait/pairs.py, :data:`EXTRA_PAIRS`), or,
    where the data has no static, with the subject parameters stored in the dynamic's
    PROCESSING; against Vicon's stored kinetics. ``bones``: the rows of :func:`build`, to
    say per file whether the figures are those of the bones."""
    sys.path.insert(0, str(REPO / "tests" / "plugin_gait"))
    import pairs

    import gaitangles as ga
    from gaitangles.errors import CalibrationWarning
    from gaitangles.kinetics import compute_kinetics
    from gaitangles.kinetics.reference import vicon_kinetics
    from gaitangles.plugin_gait import apply_model, calibrate_with_sources

    by_file = {r["file"]: r for r in bones or []}
    rows = []
    for rel, plates, _ in FILES:
        if not (data / rel).exists():
            continue
        static, settings, static_settings = _static_for(rel)
        if static is not None and not (data / static).exists():
            continue
        td = ga.read_trial(data / rel, analogs=True)
        reference = vicon_kinetics(td)
        if not td.force_plates or not reference:
            continue
        told: list[str] = []
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            if static is not None:
                ts_full = ga.read_trial(data / static)
                kad = [f"{s}KNE" for s in "LR"
                       if all(f"{s}{k}" in ts_full.markers for k in ("KAX", "KD1", "KD2"))]
                ts = ts_full.without(list(pairs.VIRTUAL) + kad, outputs=True)
                subj = calibrate_with_sources(cli={**settings, **static_settings},
                                              static=ts, dynamic=td)
                subj.update(settings)
            else:
                subj = calibrate_with_sources(cli=settings, dynamic=td)
            told = [str(w.message) for w in caught if issubclass(w.category, CalibrationWarning)
                    and "is not what that static's markers measure" in str(w.message)]
            bare = td.without(list(pairs.VIRTUAL), outputs=True)
            model = apply_model(bare, subj)
            result = compute_kinetics(model, plates=plates)
            motion = None
            if told:  # the warning's advice: the motion file's stored calibration
                m_model = apply_model(bare, calibrate_with_sources(cli=settings, dynamic=td))
                m_worst = _figures(m_model, compute_kinetics(m_model, plates=plates),
                                   reference)[0]
                m_centre, m_axes = _bone_differences(td.markers, m_model.markers)
                motion = {"worst": m_worst, "bones_mm": m_centre, "bones_deg": m_axes}
        worst, interior, where, vicon_only, ours_only = _figures(model, result, reference)
        centre, axes = _bone_differences(td.markers, model.markers)
        row = {
            "file": rel,
            "static": static,
            "plates": plates or "auto",
            "worst": worst,
            "interior": interior,
            "where": where,
            "vicon_only": vicon_only,
            "ours_only": ours_only,
            "bones_mm": centre,
            "bones_deg": axes,
            "motion_calibration": motion,
        }
        row["causes"] = pair_causes(row, by_file.get(rel))
        rows.append(row)
    return rows


def pair_causes(row: dict[str, Any], bones: dict[str, Any] | None) -> list[str]:
    """Why a physical-marker row is above the goal: the bones' own cause where its figures
    are those of the bones (within 25 % or 5e-4 of the range), else the measured difference
    of our model's bones from Nexus's."""
    above = [f for f, v in row["worst"].items() if v is not None and v > GOAL]
    if not above:
        return []
    out = ["above the goal: " + ", ".join(
        f"{SHORT[f]} {row['worst'][f]:.1e} at {row['where'].get(f, '?')}" for f in above)]
    worse = [f for f in above if bones is None or bones["worst"].get(f) is None
             or row["worst"][f] > max(1.25 * bones["worst"][f], bones["worst"][f] + 5e-4)]
    same = [f for f in above if f not in worse]
    if same:
        out.append(f"{', '.join(SHORT[f] for f in same)} as from Nexus's bones (the cause "
                   "given in the table above)")
    if worse:
        vs = ", ".join(
            f"{SHORT[f]} {row['worst'][f]:.1e} against {fmt(bones['worst'].get(f))}"
            if bones else SHORT[f] for f in worse)
        note = PAIR_NOTES.get(row["file"])
        out.append(
            f"worse than from the bones ({vs}): our model's leg bones differ from Nexus's "
            f"by up to {row['bones_mm']:.1e} mm (joint centres) and {row['bones_deg']:.1e} deg "
            "(segment axes), differentiated twice" + (f"; {note}" if note else ""))
    motion = row.get("motion_calibration")
    if motion is not None:
        best = _max(motion["worst"])
        out.append(
            "calibrate_with_sources warns (CalibrationWarning) that this motion file and its "
            "static store a calibration the static's markers do not give; with the motion "
            "file's stored calibration instead, as the warning advises (no static), the "
            f"bones are Nexus's to {motion['bones_mm']:.1e} mm / {motion['bones_deg']:.1e} deg "
            f"and every output to {fmt(best)} of the range"
            + (" (the goal)" if best is not None and best <= GOAL else ""))
    return out


def _figures(trial: Any, result: Any, reference: dict[str, Any]) -> tuple[dict, dict, dict, int]:
    worst: dict[str, float | None] = {}
    interior: dict[str, float | None] = {}
    where: dict[str, str] = {}
    vicon_only = 0
    ours_only = 0
    for fam in FAMILIES:
        best: float | None = None
        best_in: float | None = None
        for side in "LR":
            name = side + fam
            if name not in reference:
                continue
            ours, ref = result.outputs[name], reference[name]
            comps = (2,) if fam.endswith("Power") else (0, 1, 2)
            for k in comps:
                a, b = ours[:, k], ref[:, k]
                both = np.isfinite(a) & np.isfinite(b)
                vicon_only += int((np.isfinite(b) & ~np.isfinite(a)).sum())
                if fam != "NormalisedGRF":  # Nexus 1.4 stores it off the plates too
                    ours_only += int((np.isfinite(a) & ~np.isfinite(b)).sum())
                finite = b[np.isfinite(b)]
                rng = float(finite.max() - finite.min()) if finite.size else 0.0
                if not both.any() or rng <= RANGE_FLOOR:
                    continue  # nothing to compare (e.g. a moment Nexus stores as 1e-14)
                d = np.where(both, np.abs(a - b), 0.0) / rng
                i = int(np.argmax(d))
                if best is None or d[i] > best:
                    best = float(d[i])
                    where[fam] = f"{side}{'XYZ'[k]} frame {int(trial.frames[i])}"
                idx = np.flatnonzero(np.isfinite(b))
                inner = d.copy()
                inner[: idx[0] + EDGE] = 0.0
                inner[idx[-1] - EDGE + 1 :] = 0.0
                if best_in is None or inner.max() > best_in:
                    best_in = float(inner.max())
        worst[fam] = best
        interior[fam] = best_in
    return worst, interior, where, vicon_only, ours_only


def _side_figure(result: Any, reference: dict[str, Any], name: str) -> float | None:
    """max |ours - Vicon| / Vicon's range of one side's output over its components."""
    if name not in reference:
        return None
    best: float | None = None
    for k in ((2,) if name.endswith("Power") else (0, 1, 2)):
        a, b = result.outputs[name][:, k], reference[name][:, k]
        both = np.isfinite(a) & np.isfinite(b)
        finite = b[np.isfinite(b)]
        rng = float(finite.max() - finite.min()) if finite.size else 0.0
        if both.any() and rng > RANGE_FLOOR:
            v = float(np.abs(a[both] - b[both]).max() / rng)
            best = v if best is None else max(best, v)
    return best


def _foot_smoothing(trial: Any, result: Any, reference: dict[str, Any],
                    side: str) -> tuple[float, float] | None:
    """``log10 p`` of the foot's centre of mass: the one GCV chooses (the default) and the
    one whose Woltring-spline acceleration fits Nexus's best (Nexus's acceleration
    recovered from its ankle force, a force equation with the exact GRF)."""
    from scipy.interpolate import BSpline
    from scipy.optimize import minimize_scalar

    from gaitangles.kinetics import _model_foot_scale
    from gaitangles.kinetics.dynamics import (
        DEMPSTER,
        OUTPUT_AXES,
        _woltring_coefficients,
        gcv_log10p,
        leg_geometry,
    )

    name = side + "AnkleForce"
    if name not in reference:
        return None
    g = leg_geometry(trial.markers, side, _model_foot_scale(trial, side))
    c = g["c_foot"]
    ok = np.isfinite(c).all(axis=1)
    if not ok.any():
        return None
    i0, i1 = np.flatnonzero(ok)[[0, -1]]
    if not ok[i0:i1 + 1].all():
        return None
    y = c[i0:i1 + 1]
    n = len(y)
    knots = np.concatenate((np.zeros(6), np.arange(1.0, n - 1.0), np.full(6, n - 1.0)))
    rate = trial.rate

    def accel(logp: float) -> Any:
        coef = _woltring_coefficients(y, 10.0**logp)
        return BSpline(knots, coef, 5)(np.arange(n, dtype=np.float64), 2) * rate * rate

    lp = gcv_log10p(y)
    diff = (result.outputs[name] - reference[name])[i0:i1 + 1]
    local = np.zeros_like(diff)
    for j, (axis, sign) in enumerate(OUTPUT_AXES[name]):
        local[:, axis] = sign * diff[:, j]
    lab = np.einsum("nij,nj->ni", g["R_foot"][i0:i1 + 1], local)
    nexus = accel(lp) - lab / DEMPSTER["foot"][0] * 1000.0  # mm/s^2
    use = np.isfinite(nexus).all(axis=1)
    if use.sum() < 10:
        return None

    def err(logp: float) -> float:
        return float(np.abs(accel(logp) - nexus)[use].max())

    grid = np.arange(-6.0, 3.0001, 0.25)
    j = int(np.argmin([err(float(v)) for v in grid]))
    res = minimize_scalar(err, bounds=(float(grid[max(j - 1, 0)]),
                                       float(grid[min(j + 1, len(grid) - 1)])),
                          method="bounded", options={"xatol": 0.01})
    return lp, float(res.x)


def row_for(data: Path, rel: str, plates: str | None) -> dict[str, Any]:
    """The figures of one file (see the module docstring), with the default (gcv-spline)
    accelerations and, to compare, the five-point and interpolating-spline ones."""
    import gaitangles as ga
    from gaitangles.kinetics import compute_kinetics
    from gaitangles.kinetics.reference import vicon_kinetics

    trial = ga.read_trial(data / rel, analogs=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = compute_kinetics(trial, plates=plates)
        five = compute_kinetics(trial, plates=plates, acceleration="five-point")
        spline = compute_kinetics(trial, plates=plates, acceleration="quintic-spline")
    reference = vicon_kinetics(trial)
    worst, interior, where, vicon_only, ours_only = _figures(trial, result, reference)
    worst_five = _figures(trial, five, reference)[0]
    worst_spline = _figures(trial, spline, reference)[0]
    smoothing = {side: _foot_smoothing(trial, result, reference, side) for side in "LR"}
    return {
        "file": rel,
        "software": trial.software,
        "plates": plates or "auto",
        "contacts": [c.describe(trial.first_frame) for c in result.contacts],
        "worst": worst,
        "interior": interior,
        "where": where,
        "vicon_only": vicon_only,
        "ours_only": ours_only,
        "worst_five": worst_five,
        "worst_spline": worst_spline,
        "ankle_force": {side: [_side_figure(r, reference, side + "AnkleForce")
                               for r in (result, five, spline)]
                        for side in "LR"},
        "foot_log10p": {side: (None if v is None else [round(v[0], 2), round(v[1], 2)])
                        for side, v in smoothing.items()},
    }


#: Measured causes of the files whose differences are not at the goal (see docs/kinetics.md).
NOTES: dict[str, str] = {
    "BTKData/PiG/PiG_Motion-FlatFoot-Hole.c3d":
        "the hip force (1.1e-3) adds the thigh's acceleration to the knee force (2.8e-4); "
        "the feet reach 9.5e-5 / "
        "6.8e-5 (five-point 2.7e-2 / 0.14, the interpolating spline 9.5e-5 / 0.62: GCV "
        "smooths the right foot, whose stored trajectory is rough, and not the left)",
}

#: The cause of the rows above the goal with none in NOTES: GCV's ``p`` is not Nexus's.
SMOOTHING_CAUSE = (
    "the smoothing GCV picks on the stored bones' centres of mass is not Nexus's (the "
    "foot's log10 p below: fitted to Nexus's ankle force it is 0.7 to 4 above GCV's): on "
    "trajectories this smooth GCV's choice depends on the stored bones' last digits, and "
    "they are not Nexus's internal trajectories (our model's bones differ from them by "
    "1e-3 - 3e-3 mm). From the physical markers (our model, second table) the same GCV "
    "takes this file to the goal, its joint forces within 1e-5 of the range (measured on "
    "the four files this cause names): Nexus's smoothing is GCV's on its own trajectories")


def causes(row: dict[str, Any]) -> list[str]:
    """The figures above the goal with where they are, and the measured cause."""
    out: list[str] = []
    above = [f for f, v in row["worst"].items() if v is not None and v > GOAL]
    if not above:
        return out
    parts = [
        f"{SHORT[f]} {row['worst'][f]:.1e} at {row['where'].get(f, '?')} "
        f"({EDGE} frames in from each end: {row['interior'][f] or 0.0:.1e})"
        for f in above
    ]
    out.append("above the goal: " + ", ".join(parts))
    out.append(NOTES.get(row["file"], SMOOTHING_CAUSE))
    lp = row["foot_log10p"]
    out.append(
        "the foot's log10 p, GCV / fitted to Nexus's ankle force: "
        + ", ".join(f"{side} " + ("-" if lp[side] is None else
                                  f"{lp[side][0]:.2f} / {lp[side][1]:.2f}")
                    for side in "LR"))
    af = row["ankle_force"]
    out.append(
        "ankle force (a force equation with the exact GRF) gcv-spline / five-point / "
        "interpolating-spline accelerations: "
        + ", ".join(f"{side} " + " / ".join(fmt(v) for v in af[side]) for side in "LR"))
    if row["vicon_only"]:
        out.append(f"{row['vicon_only']} values Vicon defines are empty here (see contacts)")
    return out


def _max(worst: dict[str, float | None]) -> float | None:
    vals = [v for v in worst.values() if v is not None]
    return max(vals) if vals else None


def build(data: Path) -> list[dict[str, Any]]:
    rows = []
    for rel, plates, why in FILES:
        if not (data / rel).exists():
            continue
        row = row_for(data, rel, plates)
        row["note"] = why
        row["causes"] = causes(row)
        rows.append(row)
    return rows


def fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.1e}"


def status(row: dict[str, Any]) -> str:
    vals = [v for v in row["worst"].values() if v is not None]
    worst = max(vals) if vals else 0.0
    if worst <= GOAL:
        return "goal"
    return "accepted" if worst <= ACCEPT else "above acceptance"


def markdown(rows: list[dict[str, Any]], pairs: list[dict[str, Any]] | None = None) -> str:
    head = [
        "# Kinetics against Vicon's stored outputs",
        "",
        "Generated by `python scripts/validation_kinetics.py` from `../shared/data` (do not edit "
        "by hand; `tests/test_validation_kinetics.py` recomputes every figure). For each "
        "output family, the largest |ours - Vicon| over both sides, the three components "
        "(powers: Z) and the frames both define, **relative to Vicon's range of that output "
        "over the trial**. Our kinetics are computed from Nexus's stored bones. Acceptance "
        f"{ACCEPT:g}, goal {GOAL:g} (float32 floor). The centres of mass are "
        "differentiated with Woltring's quintic smoothing spline, its smoothing chosen by "
        "GCV for each segment (the default, `acceleration='gcv-spline'`, the row's "
        "figures); the last two columns give the largest of the row's figures with the "
        "five-point differences applied twice (`'five-point'`, the default before) and "
        "with the natural quintic spline through the samples (`'quintic-spline'`).",
        "",
        "| file | plates | " + " | ".join(SHORT[f] for f in FAMILIES)
        + " | status | all, five-point | all, quintic spline |",
        "|---|---|" + "---|" * len(FAMILIES) + "---|---|---|",
    ]
    lines = list(head)
    for r in rows:
        cells = " | ".join(fmt(r["worst"][f]) for f in FAMILIES)
        lines.append(f"| {r['file']} | {r['plates']} | {cells} | {status(r)} | "
                     f"{fmt(_max(r['worst_five']))} | {fmt(_max(r['worst_spline']))} |")
    lines += ["", "## Causes, per file", ""]
    for r in rows:
        text = "; ".join(([r["note"]] if r["note"] else []) + r["causes"]) or "at the goal"
        lines.append(f"- **{r['file']}** ({r['software'] or 'unknown software'}): {text}.")
        lines.append(f"  Contacts: {'; '.join(r['contacts'])}. Values on frames only one "
                     f"side defines (all outputs and components): ours {r['ours_only']}, "
                     f"Vicon's {r['vicon_only']}.")
    lines += ["", "## Files left out", ""]
    lines += [f"- {rel}: {why}." for rel, why in LEFT_OUT]
    if pairs is not None:
        lines += pairs_markdown(pairs)
    return _summary(lines, rows)


def pairs_markdown(pairs: list[dict[str, Any]]) -> list[str]:
    lines = [
        "",
        "## From the physical markers (no Nexus bones)",
        "",
        "Every file above, its virtual markers (Nexus's bones) and Vicon outputs deleted and "
        "rebuilt by our Plug-in Gait model from the physical markers, calibrated on the "
        "matching static (the pairs of tests/plugin_gait/pairs.py, the turning walks with "
        "their subject's static, FunctionalWalk with FunctionalStatic); where the data has "
        "no static, with the subject parameters stored in the dynamic's PROCESSING. Then "
        "kinetics (same plates by hand as above), same figures. The foot length, which the "
        "model's bones do not carry, is estimated from the heel and toe markers "
        "(`kinetics.dynamics.foot_length`). `bones`: the largest difference of our model's "
        "joint centres (mm) and segment axes (deg) from Nexus's stored bones.",
        "",
        "| file | static | " + " | ".join(SHORT[f] for f in FAMILIES)
        + " | bones mm / deg | status |",
        "|---|---|" + "---|" * len(FAMILIES) + "---|---|",
    ]
    for r in pairs:
        cells = " | ".join(fmt(r["worst"][f]) for f in FAMILIES)
        static = Path(r["static"]).name if r["static"] else "none (PROCESSING)"
        lines.append(f"| {r['file']} | {static} | {cells} | "
                     f"{r['bones_mm']:.1e} / {r['bones_deg']:.1e} | {status(r)} |")
    lines += ["", "### Causes, physical markers", ""]
    for r in pairs:
        text = "; ".join(r["causes"]) or "at the goal"
        lines.append(f"- **{r['file']}**: {text}.")
    n_goal = sum(1 for r in pairs if status(r) == "goal")
    n_acc = sum(1 for r in pairs if status(r) == "accepted")
    lines += ["", f"{len(pairs)} files from the physical markers; {n_goal} at the goal, "
              f"{n_acc} within the acceptance only, {len(pairs) - n_goal - n_acc} above it."]
    warned = [r for r in pairs if r.get("motion_calibration")]
    if warned:
        lines.append(
            f"{len(warned)} of them ({', '.join(Path(r['file']).name for r in warned)}) with "
            "the CalibrationWarning that their static is not the one Nexus calibrated on; "
            "with the motion file's stored calibration, as it advises: "
            + ", ".join(f"{Path(r['file']).name} {fmt(_max(r['motion_calibration']['worst']))}"
                        for r in warned) + ".")
    return lines


def _summary(lines: list[str], rows: list[dict[str, Any]]) -> str:
    n_goal = sum(1 for r in rows if status(r) == "goal")
    n_acc = sum(1 for r in rows if status(r) == "accepted")
    grf = max((r["worst"]["GroundReactionForce"] or 0.0) for r in rows) if rows else 0.0
    ngrf = max((r["worst"]["NormalisedGRF"] or 0.0) for r in rows) if rows else 0.0
    lines += [
        "",
        "## Summary",
        "",
        f"- {len(rows)} files; {n_goal} at the goal, {n_acc} within the acceptance only, "
        f"{len(rows) - n_goal - n_acc} above it.",
        "- With the five-point differences (the default before): "
        f"{sum(1 for r in rows if (_max(r['worst_five']) or 0) <= GOAL)} at the goal, "
        f"{sum(1 for r in rows if GOAL < (_max(r['worst_five']) or 0) <= ACCEPT)} within "
        "the acceptance only; with the interpolating spline: "
        f"{sum(1 for r in rows if (_max(r['worst_spline']) or 0) <= GOAL)} and "
        f"{sum(1 for r in rows if GOAL < (_max(r['worst_spline']) or 0) <= ACCEPT)}.",
        f"- Ground reaction: GRF to {grf:.1e} and NormalisedGRF to {ngrf:.1e} of the range on "
        "every file (the float32 floor).",
        "",
    ]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    args = ap.parse_args()
    if not args.data.exists():
        print(f"{args.data}: not found; pass --data", file=sys.stderr)
        return 1
    rows = build(args.data)
    pairs = pair_rows(args.data, rows)
    (REPO / "docs" / "validation-kinetics.json").write_text(
        json.dumps({"files": rows, "pairs": pairs}, indent=1) + "\n")
    (REPO / "docs" / "validation-kinetics.md").write_text(markdown(rows, pairs))
    print(f"wrote docs/validation-kinetics.md and docs/validation-kinetics.json ({len(rows)} rows)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
