"""From a :class:`Trial` to angle tables: the steps the CLI and batch jobs share."""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping, Sequence
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .angles import ANGLE_COLUMNS, JOINT_OUTPUTS, SEED_MARKERS, seed_angles
from .errors import MissingMarkerError
from .registry import label_columns
from .trial import Trial

__all__ = ["compute_angles", "angle_table", "missing_seed_markers", "refuse_duplicate_labels",
           "Definition", "seed_trial_angles", "seed_angles_together", "seed_knee_torsion",
           "warn_seed_torsion", "warn_knee_torsion", "TORSION_WARN_DEG", "TORSION_NOTE"]

#: The name of a registered angle definition (:mod:`gaitangles.registry`).
Definition = str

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


def seed_trial_angles(trial: Trial, *, strict: bool = True) -> dict[str, NDArray[np.float64]]:
    """The seed definition's 18 angles of a trial (formulas (1)-(39)).

    Parameters
    ----------
    trial : Trial
    strict : bool
        Raise :class:`MissingMarkerError` when a marker of :data:`SEED_MARKERS` is absent;
        otherwise the joints that need it are NaN.

    Returns
    -------
    dict of str to ndarray, shape (n_frames, 3)
        ``LHipAngles`` ... ``RAnkleAngles``, degrees.
    """
    missing = missing_seed_markers(trial.markers)
    if missing and strict:
        raise _missing_error(trial, missing)
    return seed_angles(trial.markers, resolution=trial.resolution) if trial.markers else {
        k: np.full((trial.n_frames, 3), np.nan) for k in JOINT_OUTPUTS
    }


def seed_angles_together(trials: Sequence[Trial]) -> list[dict[str, NDArray[np.float64]]] | None:
    """The seed angles of several trials from one call on their concatenated markers.

    The seed's angles are a function of each frame alone (no filtering, no unwrapping:
    :func:`gaitangles.angles.seed_angles`), so one vectorised call over all frames of a
    batch chunk gives each trial's angles while paying numpy's per-call overhead once
    instead of per trial (it dominates for typical 300-frame trials). Returns None when a
    trial lacks a marker, or the call warns or fails, so that the caller computes trial by
    trial and attributes the warning or error to its trial.
    """
    import warnings

    needed = sorted({m for labels in SEED_MARKERS.values() for m in labels})
    if any(not all(m in t.markers for m in needed) for t in trials):
        return None
    # the storage resolution is an argument of the kernel: the trials are joined per
    # resolution (float files: 0; each integer scale its own call), so that one integer
    # file does not send a whole chunk trial by trial
    groups: dict[float, list[int]] = {}
    for i, t in enumerate(trials):
        groups.setdefault(getattr(t, "resolution", 0.0), []).append(i)
    out: list[dict[str, NDArray[np.float64]]] = [{}] * len(trials)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for resolution, members in groups.items():
            try:
                joined = {m: np.concatenate([trials[i].markers[m] for i in members])
                          for m in needed}
                angles = seed_angles(joined, resolution=resolution)
            except Exception:
                return None
            bounds = np.cumsum([0, *(trials[i].n_frames for i in members)])
            for i, a, b in zip(members, bounds[:-1], bounds[1:], strict=True):
                out[i] = {k: v[a:b] for k, v in angles.items()}
    return out


def compute_angles(
    trial: Trial,
    definition: Definition = "seed",
    *,
    strict: bool = True,
    tibial_torsion: Mapping[str, float] | None = None,
    progression: NDArray[np.float64] | str | None = None,
    prefer: Literal["bones", "reduced"] | None = None,
    parameters: Mapping[str, object] | None = None,
) -> dict[str, NDArray[np.float64]]:
    """Compute the joint angles of a trial.

    Parameters
    ----------
    trial : Trial
    definition : str
        A registered definition (:func:`gaitangles.registry.definition_names`):
        ``"seed"``: the 18 angles by formulas (1)-(39) on Plug-in Gait's virtual markers
        (the knee against the torsioned tibia: knee rotation includes the tibial torsion,
        :func:`seed_knee_torsion`).
        ``"nexus"``: what Vicon Nexus writes (see :mod:`gaitangles.plugin_gait.nexus`).
    strict : bool
        Raise :class:`MissingMarkerError` when a needed marker is absent from the trial;
        otherwise the joints that need it are NaN.
    tibial_torsion, progression, prefer : optional
        Parameters of the nexus definition
        (:func:`gaitangles.plugin_gait.nexus.nexus_angles`); None: not given.
    parameters : mapping of str to object, optional
        Other parameters of the definition (one registered with its own).

    Returns
    -------
    dict of str to ndarray, shape (n_frames, 3)
        Nexus labels (``LHipAngles`` ...) to angles in degrees.

    Raises
    ------
    UnknownDefinitionError
        ``definition`` is not registered.
    UnsupportedParameterError
        A parameter given that the definition does not take (``tibial_torsion`` with the
        seed): nothing is silently ignored.
    """
    from .registry import get_definition

    d = get_definition(definition)
    given: dict[str, object] = {k: v for k, v in (("tibial_torsion", tibial_torsion),
                                                  ("progression", progression),
                                                  ("prefer", prefer)) if v is not None}
    given.update(parameters or {})
    d.check_parameters(given)
    refuse_duplicate_labels(trial, d.markers)
    return dict(d.compute(trial, strict=strict, **given))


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
    markers = trial.markers
    for side in "LR":
        rec = None
        # without the bones there is nothing to measure (and no errstate to pay per
        # trial: a batch calls this for every trial)
        if all(k in markers for k in (f"{side}TIO", f"{side}TIL", f"{side}TIP", f"{side}ANK")):
            with np.errstate(invalid="ignore"):
                rec = tibial_torsion_from_markers(markers, side)
        if rec is not None:
            out[side] = (float(np.degrees(rec)), "measured from the bones")
        elif f"{side}TibialTorsion" in trial.subject:
            out[side] = (float(np.degrees(trial.subject[f"{side}TibialTorsion"])),
                         "PROCESSING")
    return out


#: The words of the batch's per-trial torsion note (the batch command counts them).
TORSION_NOTE = "knee rotation includes the tibial torsion"


def warn_seed_torsion(trial: Trial, definition: str) -> None:
    """The warnings ``definition``'s results call for (its registered ``check``): with
    ``definition="seed"``, :func:`warn_knee_torsion`.

    Warns
    -----
    TorsionWarning
        As :func:`warn_knee_torsion`.
    """
    from .registry import get_definition

    check = get_definition(definition).check
    if check is not None:
        check(trial)


def warn_knee_torsion(trial: Trial) -> None:
    """Warn once when a tibial torsion that the seed's knee rotation includes exceeds 1 deg.

    Warns
    -----
    TorsionWarning
        Naming each side's torsion (:func:`seed_knee_torsion`) and the fix, the nexus
        definition.
    """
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
        "(definition='nexus') gives the knee rotation Nexus writes"), stacklevel=4)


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
        progression of the nexus definition) follow, named by their family in
        :mod:`gaitangles.registry` (``LPelvisTilt`` ..., docs/conventions.md).
    """
    table: dict[str, NDArray[np.generic]] = {
        "frame": trial.frames,
        "time": np.round(trial.times, 9),
    }
    missing: NDArray[np.float64] | None = None  # one NaN column for the absent joints
    names = iter(ANGLE_COLUMNS)
    for label in JOINT_OUTPUTS:  # columns straight from the arrays: no (n, 18) copy
        arr = angles.get(label)
        if arr is None:
            if missing is None:
                missing = np.full(trial.n_frames, np.nan)
            for _ in range(3):
                table[next(names)] = missing
            continue
        for j in range(3):
            table[next(names)] = arr[:, j]
    for label, arr in angles.items():
        if label in JOINT_OUTPUTS:
            continue
        cols = label_columns(label)
        if cols is None:  # a label no family declares: X, Y, Z
            cols = tuple((k, f"{label.replace('Angles', '')}{c}") for k, c in enumerate("XYZ"))
        for k, col in cols:
            table[col] = arr[:, k]
    return table
