"""Static calibration of Plug-in Gait: subject values measured on a static trial.

What a Nexus static trial computes, checked against the PROCESSING values Nexus wrote
(``docs/plugin_gait.md``):

* ``InterAsisDistance``: kept when given (> 0), else |mean LASI - mean RASI| over the
  frames that have both markers (not the mean of the per-frame distances);
* ``L/RAsisTrocanterDistance``: kept when given, else 0.1288 LegLength - 48.56;
* ``PelvisLength``: |LHJC - RHJC| (= InterAsisDistance - 2 C sin(theta));
* ``L/RStaticPlantFlex``, ``L/RStaticRotOff``: per frame, the Y-X-Z angles of the
  anatomical foot (z = unit(HEE - TOE), with the foot-flat option the heel taken at the
  toe's height plus ``SoleDelta``) in the uncorrected foot (z = unit(AJC - TOE), y from the
  untorsioned tibia; with a tibial torsion entered, the static's AJC is the chord with the
  knee axis as wand, turned by the torsion: ``segment_frames(..., static=True)``);
  ``StaticPlantFlex = -E1``, ``StaticRotOff = -E2`` (left) / ``+E2`` (right); the mean
  over the frames where both feet frames exist (frames with a gap are skipped, so a static
  with holes calibrates on the rest);
* KAD (markers ``xKAX``, ``xKD1``, ``xKD2`` in the static): the virtual knee marker is
  the triangle's centroid moved by (RMS side) / sqrt(6) along its normal, towards the hip
  (4e-5 mm from Nexus's ``LKNE``); KJC = chord(HJC, KNE, KAX), AJC = chord(KJC, ANK, KAX)
  (1.7e-5 mm); ``ThighRotation`` / ``ShankRotation`` are the mean angles of THI / TIB about
  the femur / tibia axis from the lateral direction (+ left, - right; match PROCESSING
  to 1e-5 rad). KAD-Med (``xMED``): AJC = ANK + (AnkleWidth + MarkerDiameter)/2 towards
  MED; with z = unit(KJC - AJC) and l = ANK - AJC projected on the plane perpendicular
  to z: ``TibialTorsion`` = the angle, about z, from the knee axis (KNE - KJC) to l, minus
  on the left; ``AnkleAbAdd`` = -asin(unit(ANK - AJC) . z) (the bimalleolar axis' tilt out
  of the transverse plane); ``ShankRotation`` = the angle of TIB about z from l (+ left,
  - right); the foot offsets use this AJC and the tibia y = +-l (all match PROCESSING to
  1e-7 rad). Otherwise ``TibialTorsion``, ``ThighRotation`` and ``AnkleAbAdd`` are passed
  through, and so is ``ShankRotation`` unless a tibial torsion is entered: then the static's
  ankle centre comes from the knee axis turned by the torsion and ``ShankRotation`` is the
  mean angle of TIB about the tibia from ANK (PROCESSING's value to 1e-5 rad on the
  biomechZoo statics).
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable, Iterable, Mapping

import numpy as np

from ..angles import cardan_yxz
from ..errors import CalibrationWarning, DefaultParameterWarning, MissingMarkerError
from ..geometry import angle_about, cross, dot, frame_from_zy, unit
from ..trial import Trial
from .model import _has_kad, chord, default_asis_trocanter, segment_frames

__all__ = ["calibrate", "calibrate_with_sources", "CALIBRATED", "static_motion",
           "STATIC_MOTION_MM", "FOOT_FLAT_MATCH_DEG"]

#: A standing static moves each of LASI, RASI, L/RHEE, L/RTOE less than this (mm, the
#: horizontal 5-95 % range): at most 30 mm on every static of ../shared/data, at least
#: 1240 mm on every walk there.
STATIC_MOTION_MM = 100.0

#: Stored foot offsets within this (deg) of a calibration variant were made with it (the
#: variant Nexus used matches to <= 1e-3 deg on every static of ../shared/data, the other
#: one is 0.6-5.8 deg away).
FOOT_FLAT_MATCH_DEG = 0.05

#: The values :func:`calibrate` measures (the rest of its result is passed through).
CALIBRATED: tuple[str, ...] = (
    "InterAsisDistance", "LAsisTrocanterDistance", "RAsisTrocanterDistance", "PelvisLength",
    "LStaticPlantFlex", "RStaticPlantFlex", "LStaticRotOff", "RStaticRotOff",
)


def kad_knee_marker(
    kax: np.ndarray, kd1: np.ndarray, kd2: np.ndarray, toward: np.ndarray
) -> np.ndarray:
    """Nexus's virtual knee marker from a knee alignment device, shape (n, 3), mm.

    The centroid of the three KAD markers moved by (RMS side length) / sqrt(6) along the
    triangle's normal, on the side of ``toward`` (the hip joint centre): the half height
    of a regular tetrahedron on the triangle, its side the root mean square of the three
    (1.5e-5 to 4e-5 mm from Nexus's ``LKNE``/``RKNE`` on the PiGKad/PiGKadMed statics).
    """
    cen = (kax + kd1 + kd2) / 3.0
    n = unit(cross(kd1 - kax, kd2 - kax))
    n = n * np.sign(dot(n, toward - cen))[:, None]
    # the root mean square of the three sides (the arithmetic mean is 9e-5 to 1.1e-3 mm
    # off Nexus's LKNE on these files, the RMS 1.5e-5 to 4e-5 mm)
    sq = (dot(kax - kd1, kax - kd1) + dot(kax - kd2, kax - kd2) + dot(kd1 - kd2, kd1 - kd2))
    side = np.sqrt(sq / 3.0)
    return cen + (side / np.sqrt(6.0))[:, None] * n


def _nanmean(a: np.ndarray, what: str, static: Trial) -> float:
    ok = np.isfinite(a)
    if not ok.any():
        raise MissingMarkerError(f"{static.name}: no frame has the markers needed for {what}")
    return float(np.mean(a[ok]))


def _kad(
    static: Trial, subj: dict[str, float], m: dict[str, np.ndarray]
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Measure the KAD offsets; put the KAD's KNE in ``m``.

    Thigh and shank rotation, and with KAD-Med (``xMED``) the tibial torsion and the
    ankle abduction offset. Returns, for each KAD-Med side, the static's ankle centre
    ``(n, 3)`` and tibia frame ``(n, 3, 3)`` (y = the bimalleolar axis projected on the
    transverse plane, Nexus's static ``xTI*`` bones), which the foot offsets use.
    """
    sides = [s for s in "LR" if all(f"{s}{k}" in m for k in ("KAX", "KD1", "KD2"))]
    medial: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    if not sides:
        return medial
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        base = dict(subj)
        for s in sides:
            base[f"{s}ThighRotation"] = base[f"{s}ShankRotation"] = 0.0
        f = segment_frames({**m, **{f"{s}KNE": m[f"{s}KAX"] for s in sides
                                    if f"{s}KNE" not in m}}, base)
    md = subj["MarkerDiameter"]
    for side in sides:
        # before: 'no frame has the markers needed for the L thigh rotation', naming none
        needs = ("LASI", "RASI", *(f"{side}{k}" for k in ("THI", "KAX", "KD1", "KD2", "ANK",
                                                           "TIB", "MED") if f"{side}{k}" in m))
        empty = [k for k in needs
                 if k in m and not np.isfinite(np.asarray(m[k])).all(axis=1).any()]
        if empty:
            raise MissingMarkerError(
                f"{static.name}: {', '.join(empty)} hold{'s' if len(empty) == 1 else ''} no "
                f"sample in any frame; the {side} knee alignment device calibration (thigh "
                f"and shank rotation) needs {', '.join(needs)}: calibrate on a static where "
                "they are seen"
            )
        sign = 1.0 if side == "L" else -1.0
        hjc = f[f"{side}HJC"]
        kax = np.asarray(m[f"{side}KAX"], dtype=np.float64)
        kne = kad_knee_marker(kax, np.asarray(m[f"{side}KD1"]), np.asarray(m[f"{side}KD2"]), hjc)
        m[f"{side}KNE"] = kne
        kjc = chord(hjc, kne, kax, (subj[f"{side}KneeWidth"] + md) / 2.0)
        thi = np.asarray(m[f"{side}THI"], dtype=np.float64)
        thr = angle_about(unit(hjc - kjc), unit(kne - kjc), thi - kjc)
        subj[f"{side}ThighRotation"] = sign * _nanmean(thr, f"the {side} thigh rotation", static)
        ank = np.asarray(m[f"{side}ANK"], dtype=np.float64)
        aw = (subj[f"{side}AnkleWidth"] + md) / 2.0
        med = m.get(f"{side}MED")
        tib = np.asarray(m[f"{side}TIB"], dtype=np.float64)
        if med is not None:  # KAD-Med: the malleoli give the ankle centre and the torsion
            ajc = ank + aw * unit(np.asarray(med, dtype=np.float64) - ank)
            z = unit(kjc - ajc)
            knee_axis = kne - kjc
            lat_k = unit(knee_axis - dot(knee_axis, z)[:, None] * z)
            tt = angle_about(z, lat_k, ank - ajc)
            subj[f"{side}TibialTorsion"] = -sign * _nanmean(tt, f"the {side} tibial torsion",
                                                            static)
            # the bimalleolar axis leaves the transverse plane by AnkleAbAdd (ANK below)
            bimal = ank - ajc
            abadd = -np.arcsin(np.clip(dot(unit(bimal), z), -1.0, 1.0))
            subj[f"{side}AnkleAbAdd"] = _nanmean(abadd, f"the {side} ankle abduction", static)
            lat_a = unit(bimal - dot(bimal, z)[:, None] * z)
            shr = angle_about(z, lat_a, tib - ajc)
            subj[f"{side}ShankRotation"] = sign * _nanmean(shr, f"the {side} shank rotation",
                                                           static)
            medial[side] = (ajc, frame_from_zy(z, sign * lat_a))
        else:
            ajc = chord(kjc, ank, kax, aw)
            shr = angle_about(unit(kjc - ajc), unit(ank - ajc), tib - ajc)
            subj[f"{side}ShankRotation"] = sign * _nanmean(shr, f"the {side} shank rotation",
                                                           static)
    return medial


def static_motion(static: Trial) -> tuple[float, str | None]:
    """How far the static's subject moves: the largest horizontal 5-95 % range (mm).

    Over LASI, RASI, L/RHEE and L/RTOE (so that walking on a treadmill counts too);
    returns the range and the marker, ``(0.0, None)`` with fewer than two frames.
    """
    best: tuple[float, str | None] = (0.0, None)
    for k in ("LASI", "RASI", "LHEE", "RHEE", "LTOE", "RTOE"):
        if k not in static.markers:
            continue
        xy = np.asarray(static.markers[k])[:, :2]
        xy = xy[np.isfinite(xy).all(axis=1)]
        if xy.shape[0] < 2:
            continue
        lo, hi = np.percentile(xy, [5, 95], axis=0)
        r = float(np.hypot(*(hi - lo)))
        if r > best[0]:
            best = (r, k)
    return best


def _warn_if_moving(static: Trial) -> None:
    moved, marker = static_motion(static)
    if moved > STATIC_MOTION_MM:
        warnings.warn(CalibrationWarning(
            f"{static.source or static.name}: the static trial moves: {marker} covers "
            f"{moved:.0f} mm over {static.n_frames / static.rate:.2f} s (a standing static "
            f"stays within {STATIC_MOTION_MM:.0f} mm): is it a walking trial? The offsets "
            "and the inter-ASIS distance are averaged over the motion; calibrate on the "
            "standing trial"), stacklevel=3)


#: A stored ShankRotation within this of the static's measurement is kept (radians).
SHANK_AGREEMENT_RAD = 1e-3


def _shank_rotation_from_torsion(
    static: Trial,
    m: Mapping[str, np.ndarray],
    calib: Mapping[str, float],
    f: Mapping[str, np.ndarray],
    out: dict[str, float],
) -> None:
    """With a tibial torsion entered (no KAD), measure ``ShankRotation`` in the static.

    The static's ankle centre comes from the knee axis turned by the torsion
    (:func:`segment_frames` with ``static=True``); the shank rotation is then the mean angle
    of the TIB wand about the tibia from the lateral direction (+ left, - right), which the
    dynamic trials' ankle chord uses (biomechZoo statics: PROCESSING's value to 1e-5 rad).
    """
    for side, sign in (("L", 1.0), ("R", -1.0)):
        if not float(calib.get(f"{side}TibialTorsion", 0.0)) or _has_kad(m, side):
            continue
        ajc, kjc = f[f"{side}AJC"], f[f"{side}KJC"]
        ank = np.asarray(m[f"{side}ANK"], dtype=np.float64)
        tib = np.asarray(m[f"{side}TIB"], dtype=np.float64)
        ang = angle_about(unit(kjc - ajc), unit(ank - ajc), tib - ajc)
        measured = sign * _nanmean(ang, f"the {side} shank rotation", static)
        stored = float(calib.get(f"{side}ShankRotation", 0.0) or 0.0)
        # a stored value this measurement confirms is kept (it is exact; ours carries the
        # float32 noise of the markers, 1e-6 rad)
        if not (stored and abs(measured - stored) < SHANK_AGREEMENT_RAD):
            out[f"{side}ShankRotation"] = measured


def _flag(subject: Mapping[str, float], side: str, name: str) -> bool:
    return bool(subject.get(f"{side}{name}", 0.0))


def calibrate(static: Trial, subject: Mapping[str, float]) -> dict[str, float]:
    """Calibrate the Plug-in Gait lower body on a static trial.

    Parameters
    ----------
    static : Trial
        A static trial with the physical markers (LASI, RASI, SACR or LPSI/RPSI, L/RTHI,
        L/RKNE, L/RTIB, L/RANK, L/RHEE, L/RTOE). Frames with gaps are skipped.
    subject : mapping of str to float
        Resolved subject parameters (:func:`gaitangles.subject.resolve_subject`), Nexus
        PROCESSING names; ``L/RFootFlat`` = 1 selects the foot-flat option,
        ``L/RSoleDelta`` (mm) raises the heel in it.

    Returns
    -------
    dict of str to float
        ``subject`` updated with :data:`CALIBRATED` (lengths mm, angles radians), ready for
        :func:`gaitangles.plugin_gait.apply_model`.

    Raises
    ------
    MissingMarkerError
        A needed marker is absent, or no frame has all the markers a value needs.

    Warns
    -----
    CalibrationWarning
        The static moves (:func:`static_motion` beyond :data:`STATIC_MOTION_MM`: a walking
        trial given as the static), or the static's own stored foot offsets (PROCESSING)
        match the other foot-flat option within :data:`FOOT_FLAT_MATCH_DEG` and the one
        asked for does not (both variants are computed).
    """
    m = dict(static.markers)
    out = {k: float(v) for k, v in subject.items()}
    for k in ("LASI", "RASI"):
        # a label without a sample in any frame is missing too (before: numpy's "Mean of
        # empty slice" and an error about the L leg only)
        if k not in m or not np.isfinite(np.asarray(m[k])).all(axis=1).any():
            raise MissingMarkerError(
                f"{static.name}: marker '{k}' is "
                f"{'missing' if k not in m else 'labelled but holds no sample in any frame'}; "
                "the static calibration needs it for the inter-ASIS distance and the pelvis"
            )
    if not out.get("InterAsisDistance", 0.0) > 0.0:
        lasi, rasi = np.asarray(m["LASI"]), np.asarray(m["RASI"])
        both = np.isfinite(lasi).all(axis=1) & np.isfinite(rasi).all(axis=1)
        if not both.any():
            raise MissingMarkerError(
                f"{static.name}: no frame has both LASI and RASI; the inter-ASIS distance "
                "cannot be measured (give it with subject={'InterAsisDistance': VALUE})"
            )
        # Nexus: the distance between the mean ASIS positions (checked to 2e-4 mm)
        out["InterAsisDistance"] = float(
            np.linalg.norm(lasi[both].mean(axis=0) - rasi[both].mean(axis=0))
        )
    for side, leg in (("L", "LLegLength"), ("R", "RLegLength")):
        key = f"{side}AsisTrocanterDistance"
        if not out.get(key, 0.0) > 0.0 and out.get(leg, 0.0) > 0.0:
            out[key] = default_asis_trocanter(out[leg])
    medial = _kad(static, out, m)
    calib = dict(out)
    for side in "LR":  # the foot offsets are what the static measures
        calib[f"{side}StaticPlantFlex"] = 0.0
        calib[f"{side}StaticRotOff"] = 0.0
    with warnings.catch_warnings():
        # gap frames of a static trial are expected; degenerate ones are NaN and skipped
        warnings.simplefilter("ignore")
        # the static's own construction (its ankle centre with a tibial torsion entered)
        f = segment_frames(m, calib, static=all(f"{s}HEE" in m for s in "LR"))
    out["PelvisLength"] = float(np.nanmean(np.linalg.norm(f["LHJC"] - f["RHJC"], axis=1)))
    if all(f"{s}HEE" in m for s in "LR"):
        _shank_rotation_from_torsion(static, m, calib, f, out)

    def offsets(side: str, foot_flat: bool) -> tuple[float, float]:
        sign = 1.0 if side == "L" else -1.0
        toe = np.asarray(m[f"{side}TOE"], dtype=np.float64)
        if f"{side}HEE" not in m:
            raise MissingMarkerError(
                f"{static.name}: marker '{side}HEE' is missing; the static calibration "
                f"needs it for the {side} foot offsets (StaticPlantFlex, StaticRotOff)"
            )
        hee = np.array(m[f"{side}HEE"], dtype=np.float64)
        if foot_flat:
            hee[:, 2] = toe[:, 2] + float(out.get(f"{side}SoleDelta", 0.0))
        if side in medial:  # KAD-Med: the static's ankle centre and (torsioned) tibia
            ajc, tibia = medial[side]
            unc = frame_from_zy(ajc - toe, tibia[:, :, 1])
        else:
            tibia = f[f"{side}tibia"]
            unc = f[f"{side}foot_uncorrected"]
        anat = frame_from_zy(hee - toe, tibia[:, :, 1])
        e1, e2, _e3 = cardan_yxz(unc, anat, degrees=False)  # anatomical in uncorrected
        ok = np.isfinite(e1) & np.isfinite(e2)
        if not ok.any():
            raise MissingMarkerError(
                f"{static.name}: no frame has every marker of the {side} leg (ASIS, PSIS/SACR, "
                f"{side}THI, {side}KNE, {side}TIB, {side}ANK, {side}HEE, {side}TOE); the "
                f"{side} foot offsets cannot be calibrated"
            )
        return float(-np.mean(e1[ok])), float(-sign * np.mean(e2[ok]))

    for side in "LR":
        pf, ro = offsets(side, _flag(out, side, "FootFlat"))
        out[f"{side}StaticPlantFlex"] = pf
        out[f"{side}StaticRotOff"] = ro
    _warn_if_moving(static)
    _check_foot_flat(static, out, offsets)
    return out


def _check_foot_flat(
    static: Trial, out: Mapping[str, float], offsets: Callable[[str, bool], tuple[float, float]]
) -> None:
    """Warn when the static's stored offsets match the other foot-flat option."""
    used: dict[str, float] = {}
    other: dict[str, float] = {}
    for side in "LR":
        stored = [static.subject.get(f"{side}{k}") for k in ("StaticPlantFlex", "StaticRotOff")]
        if any(v is None for v in stored) or not any(stored):
            continue  # nothing stored (or Nexus's zeros before calibration)
        st = np.asarray(stored, dtype=np.float64)
        mine = np.array([out[f"{side}StaticPlantFlex"], out[f"{side}StaticRotOff"]])
        alt = np.array(offsets(side, not _flag(out, side, "FootFlat")))
        used[side] = float(np.degrees(np.max(np.abs(mine - st))))
        other[side] = float(np.degrees(np.max(np.abs(alt - st))))
    wrong = [s for s in used if used[s] > FOOT_FLAT_MATCH_DEG >= other[s]]
    if not wrong:
        return
    names = {"L": "left", "R": "right"}
    flat = {s: _flag(out, s, "FootFlat") for s in wrong}
    parts = [f"{names[s]}: {'without' if flat[s] else 'with'} foot flat "
             f"{other[s]:.4f} deg apart, {'with' if flat[s] else 'without'} (as asked) "
             f"{used[s]:.2f} deg" for s in wrong]
    fix = ", ".join(f"{s}FootFlat={0 if flat[s] else 1}" for s in wrong)
    warnings.warn(CalibrationWarning(
        f"{static.source or static.name}: the static's own stored foot offsets (PROCESSING "
        f"StaticPlantFlex, StaticRotOff) match the other foot-flat option ({'; '.join(parts)})"
        f": was it processed with that option? Set the subject parameter(s) {fix} "
        f"(subject={{{', '.join(_quoted(fix))}}})"), stacklevel=3)


#: The calibration results a motion file's PROCESSING stores, compared with the static's.
MOTION_CALIBRATION: tuple[str, ...] = (
    "StaticPlantFlex", "StaticRotOff", "ShankRotation", "ThighRotation", "AnkleAbAdd")


def _check_motion_calibration(
    static: Trial, dynamic: Trial, out: Mapping[str, float], static_stored: Mapping[str, float],
    motion_stored: Mapping[str, float], cli_map: Mapping[str, float],
) -> None:
    """Warn when the motion and the static both store a calibration the static does not give.

    Nexus writes the results of a calibration into the PROCESSING of the trials it then
    processes. Where the motion file's stored offsets (:data:`MOTION_CALIBRATION`, both
    sides, units resolved) differ from what this static measures by more than
    :data:`FOOT_FLAT_MATCH_DEG` while the static's own PROCESSING holds the motion's
    values, Nexus calibrated on another static (or other markers) and processed both
    files with its values: biomechZoo HC040A (HC040A04 with HC040A14 / HC040A40, 0.3 to
    3.9 deg), whose walks give Nexus's bones to 6e-4 mm and its kinetics at the goal
    with their stored values (docs/validation-kinetics.md). A motion file whose stored
    offsets differ from its static's stored ones as well is not flagged: on PiG_Motion3_FF,
    -noFF and -FlatFoot-One they differ by up to 2.9 deg and the static's measurement is
    the one that reproduces Nexus's bones. Values given explicitly are not compared; a
    stored value equal to the measurement in degrees counts as equal (Workstation's
    FunctionalWalk / FunctionalStatic store them so).
    """
    parts = []
    for side in "LR":
        for stem in MOTION_CALIBRATION:
            key = side + stem
            d, st, m = motion_stored.get(key), static_stored.get(key), out.get(key)
            if d is None or st is None or m is None or key in cli_map or d == 0.0:
                continue
            tol = np.radians(FOOT_FLAT_MATCH_DEG)
            # Workstation stores these in degrees (FunctionalWalk: 12.7087 = 0.2218 rad)
            off = min(abs(float(d) - float(m)), abs(np.radians(float(d)) - float(m)))
            if off > tol and abs(float(d) - float(st)) <= tol:
                parts.append(f"{key} {float(d):.4f} stored, {float(m):.4f} measured "
                             f"({np.degrees(abs(float(d) - float(m))):.2f} deg)")
    if not parts:
        return
    warnings.warn(CalibrationWarning(
        f"{dynamic.source or dynamic.name}: the calibration it and "
        f"{static.source or static.name} store (PROCESSING) is not what that static's "
        f"markers measure: {'; '.join(parts)} (rad). Nexus calibrated on another static and "
        "processed both with its values: to reproduce Nexus's outputs leave the static out "
        "(the motion file's stored calibration is then used) or give the static Nexus "
        "calibrated on"), stacklevel=3)


def _quoted(assignments: str) -> list[str]:
    """``"LFootFlat=1, RFootFlat=1"`` -> ``["'LFootFlat': 1", "'RFootFlat': 1"]``."""
    return [f"'{k}': {v}" for k, _, v in (a.partition("=") for a in assignments.split(", "))]


def calibrate_with_sources(
    cli: Mapping[str, float] | Iterable[str] | None = None,
    vsk: str | os.PathLike[str] | Mapping[str, float] | None = None,
    mp: str | os.PathLike[str] | Mapping[str, float] | None = None,
    subject_file: str | os.PathLike[str] | Mapping[str, float] | None = None,
    static: Trial | None = None,
    dynamic: Trial | None = None,
) -> dict[str, float]:
    """Resolve the subject and, given a static trial, calibrate on it.

    Without ``static`` this is :func:`gaitangles.subject.resolve_subject`. With it, the
    calibration's inputs come from the CLI, subject file, VSK, MP and the *static's*
    PROCESSING; the dynamic trial's PROCESSING (the results of whatever calibration Nexus
    last ran, possibly on another static) only fills values still unset afterwards, and
    explicit CLI values win over measured ones.
    """
    from ..subject import REQUIRED_PARAMETERS, parse_assignments, resolve_subject

    cli_map: Mapping[str, float] = (
        parse_assignments(cli) if cli is not None and not isinstance(cli, Mapping) else (cli or {})
    )
    if static is None:
        return resolve_subject(cli=cli_map, vsk=vsk, mp=mp, subject_file=subject_file,
                               dynamic=dynamic)
    inputs = resolve_subject(cli=cli_map, vsk=vsk, mp=mp, subject_file=subject_file,
                             static=static, required=())
    later = {}
    if dynamic is not None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DefaultParameterWarning)
            later = resolve_subject(static=dynamic, required=())
        if not any(k in dynamic.subject for k in ("MarkerDiameter", "Marker Diameter")):
            later.pop("MarkerDiameter", None)
    for k in REQUIRED_PARAMETERS:
        if not inputs.get(k, 0.0) > 0.0 and later.get(k, 0.0) > 0.0:
            inputs[k] = later[k]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DefaultParameterWarning)  # warned once above
        resolve_subject(cli=inputs, required=REQUIRED_PARAMETERS)  # names what is missing
    out = calibrate(static, inputs)
    if dynamic is not None:
        _check_motion_calibration(static, dynamic, out, inputs, later, cli_map)
    for k, v in later.items():
        if k not in out or (out[k] == 0.0 and v != 0.0 and k not in cli_map):
            out[k] = v
    out.update(cli_map)
    return out
