"""Vicon's stored kinetic outputs and the difference of ours from them."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..trial import Trial
from . import KINETIC_OUTPUTS, KINETIC_POWERS, KineticsResult

__all__ = ["vicon_kinetics", "kinetic_differences", "compare_kinetics",
           "compare_kinetics_with_notes"]


def vicon_kinetics(trial: Trial) -> dict[str, NDArray[np.float64]]:
    """Vicon's kinetic outputs in the trial, by our names (``LKneeMoment``...).

    Vicon's own labels win: ``LViconKneeMoment`` (PiG_Motion4) and ``LKneeMomentV`` over
    a plain label. Powers are (n, 3) with the total in Z.
    """
    out: dict[str, NDArray[np.float64]] = {}
    for side in "LR":
        for name in KINETIC_OUTPUTS + KINETIC_POWERS:
            for label in (f"{side}Vicon{name}", f"{side}{name}V", f"{side}{name}"):
                if label in trial.outputs:
                    out[side + name] = np.asarray(trial.outputs[label], dtype=np.float64)
                    break
    return out


def kinetic_differences(
    result: KineticsResult, reference: dict[str, NDArray[np.float64]]
) -> dict[str, dict[str, dict[str, Any]]]:
    """``{"LKneeMoment": {"X": {"max_abs", "rms", "n", "range", "n_ours_only",
    "n_vicon_only"}, ...}}`` over the frames both define; powers give only ``Z``.
    ``range`` is Vicon's range over the trial; ``n_ours_only`` counts the frames where we
    have a value and Vicon none, ``n_vicon_only`` the reverse (``vicon_only``, its older
    name, is kept)."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for name, ref in reference.items():
        ours = result.outputs.get(name)
        if ours is None:
            continue
        comps = ("Z",) if name.endswith("Power") else ("X", "Y", "Z")
        entry: dict[str, dict[str, Any]] = {}
        for comp in comps:
            k = "XYZ".index(comp)
            a, b = ours[:, k], ref[:, k]
            both = np.isfinite(a) & np.isfinite(b)
            n = int(both.sum())
            finite = b[np.isfinite(b)]
            rng = float(finite.max() - finite.min()) if finite.size else None
            ours_only = int((np.isfinite(a) & ~np.isfinite(b)).sum())
            vicon_only = int((np.isfinite(b) & ~np.isfinite(a)).sum())
            if n:
                d = np.abs(a[both] - b[both])
                entry[comp] = {"max_abs": float(d.max()), "rms": float(np.sqrt(np.mean(d**2))),
                               "n": n}
            else:
                entry[comp] = {"max_abs": None, "rms": None, "n": 0}
            entry[comp].update({"range": rng, "n_ours_only": ours_only,
                                "n_vicon_only": vicon_only, "vicon_only": vicon_only})
        out[name] = entry
    return out


def compare_kinetics(trial: Trial, *, plates: Any = None, body_mass: float | None = None
                     ) -> dict[str, dict[str, dict[str, Any]]]:
    """Our kinetics against every kinetic output Vicon stored in ``trial``; ``{}`` when
    it stores none or they cannot be computed (:func:`compare_kinetics_with_notes` says
    why)."""
    return compare_kinetics_with_notes(trial, plates=plates, body_mass=body_mass)[0]


def compare_kinetics_with_notes(
    trial: Trial, *, plates: Any = None, body_mass: float | None = None
) -> tuple[dict[str, dict[str, dict[str, Any]]], list[str]]:
    """Our kinetics against every kinetic output Vicon stored in ``trial``, and the notes
    saying why they are not compared when they cannot be.

    Parameters
    ----------
    trial : Trial
        Read with its analogs (``read_trial(path, analogs=True)``).
    plates, body_mass
        As :func:`gaitangles.kinetics.compute_kinetics` (kg; default PROCESSING:Bodymass).

    Returns
    -------
    (differences, notes)
        ``{"LKneeMoment": {"X": {"max_abs", "rms", "n", ...}}}`` for every stored output
        (:func:`kinetic_differences`; powers with their Z), and a list of sentences:
        empty when compared (or nothing stored), else one naming the stored outputs left
        out, the cause (no body mass, no force plates, no contact...) and its fix. The
        kinetics' warnings are not caught: they reach the caller as the angles' do.

    Raises
    ------
    PlateSpecError
        ``plates`` names a plate the file has not (the caller's mistake, not the file's).
    """
    from ..errors import GaitAnglesError, PlateSpecError
    from . import compute_kinetics

    reference = vicon_kinetics(trial)
    if not reference:
        given = [k for k, v in (("body_mass", body_mass), ("plates", plates)) if v is not None]
        return {}, ([f"{' and '.join(k + '=' for k in given)} not used: the file stores no "
                     "kinetic outputs (LKneeMoment...) to compare with"] if given else [])
    try:
        result = compute_kinetics(trial, plates=plates, body_mass=body_mass)
    except PlateSpecError:
        raise
    except GaitAnglesError as exc:
        where = str(trial.source or trial.name)
        names = sorted(reference)
        shown = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
        why = " ".join(str(exc).split())
        why = why[len(where) + 2:] if why.startswith(f"{where}: ") else why
        return {}, [f"{where}: the kinetic outputs the file stores ({shown}) are not "
                    f"compared: {why}"]
    return kinetic_differences(result, reference), []
