"""From a :class:`Trial` to angle tables: the steps the CLI and batch jobs share."""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .angles import ANGLE_COLUMNS, JOINT_OUTPUTS, SEED_MARKERS, seed_angles
from .errors import MissingMarkerError
from .trial import Trial

__all__ = ["compute_angles", "angle_table", "missing_seed_markers", "refuse_duplicate_labels",
           "Definition", "seed_knee_torsion", "warn_seed_torsion", "TORSION_WARN_DEG",
           "TORSION_NOTE"]

Definition = Literal["seed", "nexus"]

_SEGMENT_USE = {
    "pelvis": "both hips",
    "Lfemur": "the left hip and knee",
    "Rfemur": "the right hip and knee",
    "Ltibia": "the left knee and ankle",
    "Rtibia": "the right knee and ankle",
    "Lfoot": "the left ankle",
    "Rfoot": "the right ankle",
}


def missing_seed_markers(markers: Mapping[str, object]) -> dict[str, str]:
    """Markers the seed needs that are absent from ``markers``.

    Parameters
    ----------
    markers : mapping of str to array

    Returns
    -------
    dict of str to str
        Each missing label with what it is needed for (``"the left knee and ankle"``).
    """
    missing: dict[str, str] = {}
    for seg, labels in SEED_MARKERS.items():
        for lab in labels:
            if lab not in markers and lab not in missing:
                missing[lab] = _SEGMENT_USE[seg]
    return missing


def _missing_error(trial: Trial, missing: dict[str, str]) -> MissingMarkerError:
    parts = []
    # a marker the seed uses for something else (RTIO for a missing LTIO) is no typo
    needed = {m for labels in SEED_MARKERS.values() for m in labels}
    candidates = [m for m in trial.markers if m not in needed]
    for lab in missing:
        close = difflib.get_close_matches(lab, candidates, n=1, cutoff=0.7)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        parts.append(f"{lab}{hint}")
    from .plugin_gait.model import PHYSICAL_MARKERS

    if any(k in trial.markers for k in PHYSICAL_MARKERS):
        fix = ("these Plug-in Gait virtual markers come from Nexus, or pass "
               "static=STATIC.c3d to compute them from the physical markers")
    else:  # nothing to compute them from: asking for a static would be a dead end
        fix = ("the trial holds no physical marker to compute them from; export the trial "
               "again from Nexus with them")
    return MissingMarkerError(
        f"{trial.source or trial.name}: markers needed for the seed's angles are missing: "
        f"{', '.join(parts)}; {fix}"
    )


def refuse_duplicate_labels(trial: Trial, needed: Iterable[str]) -> None:
    """Refuse a trial in which a label a computation needs is stored more than once.

    The readers keep the first point of a repeated label (``trial.duplicate_labels``
    lists them); when the computation needs that label, which point is meant cannot be
    known (a marker relabelled by mistake), so nothing is computed.

    Raises
    ------
    InvalidFileError
        Naming the repeated labels.
    """
    if not trial.duplicate_labels:
        return
    wanted = set(needed)
    both = [lab for lab in trial.duplicate_labels if lab in wanted]
    if both:
        from .errors import InvalidFileError

        raise InvalidFileError(
            f"{trial.source or trial.name}: the label{'s' if len(both) > 1 else ''} "
            f"{', '.join(both)} appear{'' if len(both) > 1 else 's'} more than once in the "
            "trial and the angles need it; which marker is meant cannot be known: rename "
            "the wrong one (e.g. in Nexus) and export the trial again"
        )


def compute_angles(
    trial: Trial,
    definition: Definition = "seed",
    *,
    strict: bool = True,
    **options: object,
) -> dict[str, NDArray[np.float64]]:
    """Compute the joint angles of a trial.

    Parameters
    ----------
    trial : Trial
    definition : {"seed", "nexus"}
        ``"seed"``: the 18 angles by formulas (1)-(39) on Plug-in Gait's virtual markers
        (the knee against the torsioned tibia: knee rotation includes the tibial torsion,
        :func:`seed_knee_torsion`).
        ``"nexus"``: what Vicon Nexus writes (see :mod:`gaitangles.plugin_gait.nexus`).
    strict : bool
        Raise :class:`MissingMarkerError` when a needed marker is absent from the trial;
        otherwise the joints that need it are NaN.
    **options
        Passed to the nexus definition (``tibial_torsion``, ``progression``).

    Returns
    -------
    dict of str to ndarray, shape (n_frames, 3)
        Nexus labels (``LHipAngles`` ...) to angles in degrees.
    """
    refuse_duplicate_labels(trial, (m for labels in SEED_MARKERS.values() for m in labels))
    if definition == "nexus":
        from .plugin_gait.nexus import nexus_angles

        return nexus_angles(trial, strict=strict, **options)  # type: ignore[arg-type]
    if definition != "seed":
        raise ValueError(f"definition must be 'seed' or 'nexus', got {definition!r}")
    missing = missing_seed_markers(trial.markers)
    if missing and strict:
        raise _missing_error(trial, missing)
    return seed_angles(trial.markers, resolution=trial.resolution) if trial.markers else {
        k: np.full((trial.n_frames, 3), np.nan) for k in JOINT_OUTPUTS
    }


#: A tibial torsion beyond this (deg) makes the seed's knee rotation read differently from
#: Nexus's by that much (the CLI warns).
TORSION_WARN_DEG = 1.0


def seed_knee_torsion(trial: Trial) -> dict[str, tuple[float, str]]:
    """The tibial torsion the seed's knee rotation includes, per side.

    The seed's tibia is built from ANK (formulas (28)-(33)): it is Plug-in Gait's
    *torsioned* tibia, so the seed's knee rotation is Nexus's plus (about) the torsion.
    With the tibia bones (``xTIO/L/P``) and ``xANK`` the torsion is measured from them
    (:func:`gaitangles.plugin_gait.nexus.tibial_torsion_from_markers`: exactly the angle
    between the two tibiae), else it is ``PROCESSING:L/RTibialTorsion``.

    Parameters
    ----------
    trial : Trial

    Returns
    -------
    dict
        ``{"L": (degrees, source), "R": ...}`` with source ``"measured from the bones"`` or
        ``"PROCESSING"``; a side with neither is absent.
    """
    from .plugin_gait.nexus import tibial_torsion_from_markers

    out: dict[str, tuple[float, str]] = {}
    for side in "LR":
        with np.errstate(invalid="ignore"):
            rec = tibial_torsion_from_markers(trial.markers, side)
        if rec is not None:
            out[side] = (float(np.degrees(rec)), "measured from the bones")
        elif f"{side}TibialTorsion" in trial.subject:
            out[side] = (float(np.degrees(trial.subject[f"{side}TibialTorsion"])),
                         "PROCESSING")
    return out


#: The words of the batch's per-trial torsion note (the batch command counts them).
TORSION_NOTE = "knee rotation includes the tibial torsion"


def warn_seed_torsion(trial: Trial, definition: str) -> None:
    """With ``definition="seed"``, warn once when a tibial torsion exceeds 1 deg.

    Warns
    -----
    TorsionWarning
        Naming each side's torsion (:func:`seed_knee_torsion`) and the fix, the nexus
        definition.
    """
    if definition != "seed":
        return
    big = {s: v for s, v in seed_knee_torsion(trial).items() if abs(v[0]) > TORSION_WARN_DEG}
    if not big:
        return
    import warnings

    from .errors import TorsionWarning

    sides = ", ".join(f"{'left' if s == 'L' else 'right'} {v[0]:+.1f} deg ({v[1]})"
                      for s, v in sorted(big.items()))
    warnings.warn(TorsionWarning(
        f"{trial.source or trial.name}: tibial torsion {sides}: with the seed definition the "
        f"{TORSION_NOTE} (seed = Nexus's knee rotation + torsion), which can turn an "
        "internal knee rotation into an external one; the nexus definition "
        "(definition='nexus') gives the knee rotation Nexus writes"), stacklevel=2)


def angle_table(
    trial: Trial, angles: Mapping[str, NDArray[np.float64]]
) -> dict[str, NDArray[np.generic]]:
    """The output table: ``frame``, ``time`` then the 18 angle columns (and any extra).

    Parameters
    ----------
    trial : Trial
    angles : mapping of str to ndarray, shape (n_frames, 3)
        From :func:`compute_angles`.

    Returns
    -------
    dict of str to ndarray, shape (n_frames,)
        ``frame`` (capture frame), ``time`` (s from the first exported frame), then
        :data:`~gaitangles.angles.ANGLE_COLUMNS` in degrees; extra outputs (pelvis, foot
        progression of the nexus definition) follow, named ``LPelvisTilt`` ... as
        documented in ``docs/conventions.md``.
    """
    table: dict[str, NDArray[np.generic]] = {
        "frame": trial.frames,
        "time": np.round(trial.times, 9),
    }
    n = trial.n_frames
    missing = np.full(n, np.nan)
    names = iter(ANGLE_COLUMNS)
    for label in JOINT_OUTPUTS:  # columns straight from the arrays: no (n, 18) copy
        arr = angles.get(label)
        for j in range(3):
            table[next(names)] = missing if arr is None else arr[:, j]
    for label, arr in angles.items():
        if label in JOINT_OUTPUTS:
            continue
        for comp, col in zip(EXTRA_COMPONENTS.get(label, ("X", "Y", "Z")), arr.T, strict=True):
            table[f"{label.replace('Angles', '')}{comp}"] = col
    return table


#: Column names of the extra (nexus definition) outputs.
EXTRA_COMPONENTS: dict[str, tuple[str, str, str]] = {
    "LPelvisAngles": ("Tilt", "Obliquity", "Rotation"),
    "RPelvisAngles": ("Tilt", "Obliquity", "Rotation"),
    "LFootProgressAngles": ("X", "Y", "Rotation"),
    "RFootProgressAngles": ("X", "Y", "Rotation"),
}
