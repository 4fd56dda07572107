"""Vicon's stored kinetic outputs and the difference of ours from them."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..trial import Trial
from . import KINETIC_OUTPUTS, KINETIC_POWERS, KineticsResult

__all__ = ["vicon_kinetics", "kinetic_differences"]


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


def compare_kinetics(trial: Trial) -> dict[str, dict[str, dict[str, Any]]]:
    """Our kinetics against every kinetic output Vicon stored in ``trial``.

    Returns ``{}`` when the file stores no kinetics or kinetics cannot be computed (no
    plates, no body mass, no bones, no contact): comparing them is then not possible.
    """
    import warnings

    from ..errors import GaitAnglesError
    from . import compute_kinetics

    reference = vicon_kinetics(trial)
    if not reference:
        return {}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = compute_kinetics(trial)
    except GaitAnglesError:
        return {}
    return kinetic_differences(result, reference)
