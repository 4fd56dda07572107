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
  untorsioned tibia); ``StaticPlantFlex = -E1``, ``StaticRotOff = -E2`` (left) / ``+E2``
  (right); the mean over the frames where both feet frames exist (frames with a gap are
  skipped, so a static with holes calibrates on the rest);
* ``L/RTibialTorsion``, ``L/RThighRotation``, ``L/RShankRotation``: passed through (the
  KAD / KAD-Med calibration that measures them is not implemented, see the docs).
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterable, Mapping

import numpy as np

from ..errors import DefaultParameterWarning, MissingMarkerError
from ..geometry import frame_from_zy
from ..trial import Trial
from .model import default_asis_trocanter, segment_frames

__all__ = ["calibrate", "calibrate_with_sources", "CALIBRATED"]

#: The values :func:`calibrate` measures (the rest of its result is passed through).
CALIBRATED: tuple[str, ...] = (
    "InterAsisDistance", "LAsisTrocanterDistance", "RAsisTrocanterDistance", "PelvisLength",
    "LStaticPlantFlex", "RStaticPlantFlex", "LStaticRotOff", "RStaticRotOff",
)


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
    """
    m = static.markers
    out = {k: float(v) for k, v in subject.items()}
    for k in ("LASI", "RASI"):
        if k not in m:
            raise MissingMarkerError(
                f"{static.name}: marker '{k}' is missing; the static calibration needs it "
                "for the inter-ASIS distance and the pelvis"
            )
    if not out.get("InterAsisDistance", 0.0) > 0.0:
        lasi, rasi = np.asarray(m["LASI"]), np.asarray(m["RASI"])
        both = np.isfinite(lasi).all(axis=1) & np.isfinite(rasi).all(axis=1)
        if not both.any():
            raise MissingMarkerError(
                f"{static.name}: no frame has both LASI and RASI; the inter-ASIS distance "
                "cannot be measured (give it with --subject InterAsisDistance=VALUE)"
            )
        # Nexus: the distance between the mean ASIS positions (checked to 2e-4 mm)
        out["InterAsisDistance"] = float(
            np.linalg.norm(lasi[both].mean(axis=0) - rasi[both].mean(axis=0))
        )
    for side, leg in (("L", "LLegLength"), ("R", "RLegLength")):
        key = f"{side}AsisTrocanterDistance"
        if not out.get(key, 0.0) > 0.0 and out.get(leg, 0.0) > 0.0:
            out[key] = default_asis_trocanter(out[leg])
    calib = dict(out)
    for side in "LR":  # the foot offsets are what the static measures
        calib[f"{side}StaticPlantFlex"] = 0.0
        calib[f"{side}StaticRotOff"] = 0.0
    with warnings.catch_warnings():
        # gap frames of a static trial are expected; degenerate ones are NaN and skipped
        warnings.simplefilter("ignore")
        f = segment_frames(m, calib)
    out["PelvisLength"] = float(np.nanmean(np.linalg.norm(f["LHJC"] - f["RHJC"], axis=1)))
    for side, sign in (("L", 1.0), ("R", -1.0)):
        toe = np.asarray(m[f"{side}TOE"], dtype=np.float64)
        if f"{side}HEE" not in m:
            raise MissingMarkerError(
                f"{static.name}: marker '{side}HEE' is missing; the static calibration "
                f"needs it for the {side} foot offsets (StaticPlantFlex, StaticRotOff)"
            )
        hee = np.array(m[f"{side}HEE"], dtype=np.float64)
        if _flag(out, side, "FootFlat"):
            hee[:, 2] = toe[:, 2] + float(out.get(f"{side}SoleDelta", 0.0))
        unc = f[f"{side}foot_uncorrected"]
        anat = frame_from_zy(hee - toe, f[f"{side}tibia"][:, :, 1])
        r = np.einsum("nki,nkj->nij", unc, anat)
        e1 = np.arctan2(r[:, 0, 2], r[:, 2, 2])
        e2 = np.arcsin(np.clip(-r[:, 1, 2], -1.0, 1.0))
        ok = np.isfinite(e1) & np.isfinite(e2)
        if not ok.any():
            raise MissingMarkerError(
                f"{static.name}: no frame has every marker of the {side} leg (ASIS, PSIS/SACR, "
                f"{side}THI, {side}KNE, {side}TIB, {side}ANK, {side}HEE, {side}TOE); the "
                f"{side} foot offsets cannot be calibrated"
            )
        out[f"{side}StaticPlantFlex"] = float(-np.mean(e1[ok]))
        out[f"{side}StaticRotOff"] = float(-sign * np.mean(e2[ok]))
    return out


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
    for k, v in later.items():
        if k not in out or (out[k] == 0.0 and v != 0.0 and k not in cli_map):
            out[k] = v
    out.update(cli_map)
    return out
