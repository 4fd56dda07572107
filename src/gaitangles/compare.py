"""Agreement with Vicon: our angles against the outputs Nexus stored in the same file."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .angles import wrap_deg
from .errors import GaitAnglesError, NoViconOutputsError
from .pipeline import Definition, compute_angles
from .plugin_gait.nexus import NEXUS_OUTPUTS, vicon_outputs
from .registry import definition_names, get_definition
from .trial import Trial

__all__ = [
    "NoViconOutputsError",
    "difference_stats",
    "compare_trial",
    "compare_with_notes",
    "output_unit",
    "KINETIC_UNITS",
    "units_scale",
]

COMPONENTS = ("X", "Y", "Z")


def difference_stats(
    ours: NDArray[np.float64], theirs: NDArray[np.float64], *, wrap: bool = True
) -> dict[str, dict[str, Any]]:
    """Per component: frames compared (both finite), max abs and RMS difference (deg).

    Parameters
    ----------
    ours, theirs : ndarray, shape (n, 3)
        Degrees.
    wrap : bool
        Wrap the differences into (-180, 180] (for principal values); False compares the
        values as they are (Nexus's continuous pelvis and foot progression angles, where a
        360 deg difference is a disagreement).

    Returns
    -------
    dict
        ``{"X": {"max_abs": float, "rms": float, "n": int}, "Y": ..., "Z": ...}``.
        With ``wrap``, differences are wrapped into (-180, 180] first, so 179 vs -179
        counts as 2 deg;
        ``max_abs`` and ``rms`` are None when no frame has both values.
    """
    out: dict[str, dict[str, Any]] = {}
    for k, comp in enumerate(COMPONENTS):
        a, b = ours[:, k], theirs[:, k]
        ok = np.isfinite(a) & np.isfinite(b)
        n = int(ok.sum())
        if n:
            d = np.abs(wrap_deg(a[ok] - b[ok]) if wrap else a[ok] - b[ok])
            out[comp] = {"max_abs": float(d.max()), "rms": float(np.sqrt(np.mean(d**2))), "n": n}
        else:
            out[comp] = {"max_abs": None, "rms": None, "n": 0}
    return out


#: RMS difference (deg) of the hip angles and of knee flexion and adduction above which,
#: for every definition, the stored outputs are said not to look like Plug-in Gait's:
#: Plug-in Gait's agree to 2e-4 deg from the bones, 0.1 deg RMS on integer-format files,
#: 1.5e-2 on KAD-Med statics. Knee rotation is left out: it carries the tibial torsion,
#: which a file without bones or PROCESSING does not give.
NOT_PLUGIN_GAIT_RMS_DEG = 0.3

#: A units rewrite is recognised when our angles / the stored ones = the marker scale
#: factor (e.g. 1000 for POINT:UNITS m) within this relative tolerance.
UNITS_SCALE_RTOL = 0.02

_JUDGED = ("LHipAngles", "LKneeAngles", "RHipAngles", "RKneeAngles")


def _stats(
    ours: Mapping[str, NDArray[np.float64]],
    ref: Mapping[str, NDArray[np.float64]],
    definition: str,
) -> dict[str, dict[str, dict[str, Any]]]:
    continuous = get_definition(definition).continuous
    return {
        # a definition whose outputs are continuous beyond +-180 deg (nexus: what Nexus
        # stores) is compared as it is
        label: difference_stats(ours[label], ref[label], wrap=not continuous)
        for label in NEXUS_OUTPUTS
        if label in ref and label in ours
    }


def _worst_hip_knee_rms(result: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> float | None:
    vals = [c["rms"] for k in _JUDGED if k in result for comp, c in result[k].items()
            if c["rms"] is not None and not (k.endswith("KneeAngles") and comp == "Z")]
    return max(vals) if vals else None


def units_scale(
    trial: Trial,
    ours: Mapping[str, NDArray[np.float64]],
    ref: Mapping[str, NDArray[np.float64]],
) -> float:
    """The factor a units rewrite divided the stored angles by, else 1.0.

    A file whose markers were rewritten from mm to another unit (``POINT:UNITS`` m, cm ...)
    by a tool that scaled every POINT entry, angles included (Kinetics Toolkit's example
    files: m, angles / 1000), stores angles that are ``1 / factor`` of degrees. It is
    recognised when the least-squares ratio of our hip and knee angles to the stored ones
    equals the marker factor within :data:`UNITS_SCALE_RTOL`.
    """
    from .io._common import UNIT_TO_MM

    factor = float(UNIT_TO_MM.get(trial.point_units.lower(), 1.0))
    if factor == 1.0:
        return 1.0
    num = den = 0.0
    for k in _JUDGED:
        if k in ours and k in ref:
            ok = np.isfinite(ours[k]) & np.isfinite(ref[k])
            num += float(np.sum(ours[k][ok] * ref[k][ok]))
            den += float(np.sum(ref[k][ok] ** 2))
    if den == 0.0:
        return 1.0
    ratio = num / den
    return factor if abs(ratio / factor - 1.0) <= UNITS_SCALE_RTOL else 1.0


def compare_with_notes(
    trial: Trial, definition: Definition = "seed", *,
    parameters: Mapping[str, object] | None = None,
) -> tuple[dict[str, dict[str, dict[str, Any]]], list[str]]:
    """:func:`compare_trial` and what the comparison says about the stored outputs.

    Returns
    -------
    result : dict
        As :func:`compare_trial`.
    notes : list of str
        One sentence each, naming the cause: the stored angles were scaled with the markers
        by a units rewrite (they are then compared multiplied back, not as they are); the
        stored angles do not look like Plug-in Gait's (no definition comes within
        :data:`NOT_PLUGIN_GAIT_RMS_DEG` RMS of the hip angles and knee flexion/adduction).

    Raises
    ------
    NoViconOutputsError
        As :func:`compare_trial`.
    """
    name = trial.source or trial.name
    ref = vicon_outputs(trial)
    if not ref:
        raise NoViconOutputsError(
            f"{name}: stores no Vicon angle outputs (LHipAngles ... "
            "RFootProgressAngles); compare needs a trial processed with Plug-in Gait in Nexus"
        )
    ours = compute_angles(trial, definition, strict=False, parameters=parameters)
    notes: list[str] = []
    scale = units_scale(trial, ours, ref)
    if scale != 1.0:
        ref = {k: v * scale for k, v in ref.items()}
        notes.append(
            f"{name}: the stored angles were scaled with the markers by a units rewrite "
            f"(POINT:UNITS {trial.point_units}): they are 1/{scale:g} of degrees; they are "
            f"compared here multiplied by {scale:g}"
        )
    result = _stats(ours, ref, definition)
    if not any(c["n"] for comps in result.values() for c in comps.values()):
        raise NoViconOutputsError(
            f"{name}: Vicon stored {', '.join(ref)}, but the {definition} "
            "definition could compute none of them from the markers in the file"
        )
    worst = _worst_hip_knee_rms(result)
    if worst is not None and worst > NOT_PLUGIN_GAIT_RMS_DEG:
        best = worst
        for other in definition_names():
            if other == definition:
                continue
            try:
                alt = _stats(compute_angles(trial, other, strict=False), ref, other)
            except GaitAnglesError:
                alt = {}
            alt_worst = _worst_hip_knee_rms(alt)
            best = best if alt_worst is None else min(best, alt_worst)
        if best > NOT_PLUGIN_GAIT_RMS_DEG:
            soft = f" (the file says {trial.software})" if trial.software else ""
            names = definition_names()
            every = "both" if len(names) == 2 else "all"
            notes.append(
                f"{name}: the stored angles do not look like Plug-in Gait's{soft}: the hip "
                f"angles and knee flexion/adduction differ from {every} definitions "
                f"({', '.join(names)}) by up to {best:.3g} deg RMS, where Plug-in Gait's "
                "agree to 2e-4 deg from the bones (0.1 deg on integer files); they may come "
                "from another model (e.g. CGM2.x written by pyCGM2 into a Nexus file) or "
                "belong to other bones"
            )
    return result, notes


def compare_trial(
    trial: Trial, definition: Definition = "seed", *,
    parameters: Mapping[str, object] | None = None,
) -> dict[str, dict[str, dict[str, Any]]]:
    """Compare our angles with every Vicon output stored in ``trial``.

    Parameters
    ----------
    trial : Trial
    definition : str
        A registered definition (:func:`gaitangles.registry.definition_names`).
    parameters : mapping, optional
        The definition's parameters (``{"tibial_torsion": ...}`` for nexus), as
        :func:`gaitangles.pipeline.compute_angles` takes them; one it does not take raises
        :class:`~gaitangles.errors.UnsupportedParameterError`.

    Returns
    -------
    dict
        ``{"LHipAngles": {"X": {"max_abs": .., "rms": .., "n": ..}, "Y": .., "Z": ..}, ...}``
        for each output both Vicon stored and the definition computes, in Nexus order.
        Angles a units rewrite scaled with the markers are compared multiplied back
        (:func:`units_scale`); each note of :func:`compare_with_notes` is also issued as a
        :class:`~gaitangles.errors.StoredOutputsWarning`.

    Raises
    ------
    NoViconOutputsError
        The trial stores none of Vicon's lower-limb angle outputs.
    """
    import warnings

    from .errors import StoredOutputsWarning

    result, notes = compare_with_notes(trial, definition, parameters=parameters)
    for note in notes:
        warnings.warn(StoredOutputsWarning(note), stacklevel=2)
    return result


#: The unit of each kinetic output's differences (Nexus's units), by the end of its name.
KINETIC_UNITS: tuple[tuple[str, str], ...] = (
    ("NormalisedGRF", "%BW"), ("GroundReactionForce", "N/kg"), ("Force", "N/kg"),
    ("Moment", "N.mm/kg"), ("Power", "W/kg"),
)


def output_unit(label: str) -> str:
    """The unit of an output's differences: ``deg`` for the angles, Nexus's units for the
    kinetics (``LNormalisedGRF`` %BW, ``LKneeForce`` N/kg, ``LKneeMoment`` N.mm/kg,
    ``LKneePower`` W/kg)."""
    return next((unit for end, unit in KINETIC_UNITS if label.endswith(end)), "deg")


def format_comparison(result: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> str:
    """A plain-text table of :func:`compare_trial`'s result.

    Parameters
    ----------
    result : mapping
        As returned by :func:`compare_trial` (kinetic outputs too).

    Returns
    -------
    str
        One line per output and component: frames, max abs and RMS difference, and their
        unit (:func:`output_unit`: deg, N/kg, %BW, N.mm/kg, W/kg).
    """
    lines = [f"{'output':<22}{'comp':<6}{'frames':>7}{'max abs':>15}{'rms':>13}  unit"]
    for label, comps in result.items():
        unit = output_unit(label)
        for comp, s in comps.items():
            ma = "-" if s["max_abs"] is None else f"{s['max_abs']:.3e}"
            rms = "-" if s["rms"] is None else f"{s['rms']:.3e}"
            lines.append(f"{label:<22}{comp:<6}{s['n']:>7}{ma:>15}{rms:>13}  {unit}")
    return "\n".join(lines)
