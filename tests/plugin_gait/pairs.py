"""The Nexus static/dynamic pairs of ../shared/data and their subject settings.

Settings not stored in the files come from OpenMA's regression tests (table in
``../shared/data/SOURCES.md``). Run ``python tests/plugin_gait/pairs.py`` to print the
validation table of ``docs/plugin_gait.md``.
"""

from __future__ import annotations

import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

BONE_SEGMENTS = ("PEL", "LFE", "RFE", "LTI", "RTI", "LFO", "RFO")
VIRTUAL = tuple(f"{s}{k}" for s in BONE_SEGMENTS + ("LTO", "RTO") for k in "OALP")


@dataclass(frozen=True)
class Pair:
    name: str
    static: str
    dynamic: str
    settings: dict[str, float] = field(default_factory=dict)
    note: str = ""
    #: overrides for the static calibration only (sessions processed differently)
    static_settings: dict[str, float] = field(default_factory=dict)
    #: expected static results when the static's PROCESSING is all zeros (OpenMA's tests)
    expected: dict[str, float] = field(default_factory=dict)


def _ff(md: float, leg: float, kw: tuple[float, float], aw: tuple[float, float], ff: bool):
    d = {"MarkerDiameter": md, "LeftLegLength": leg, "RightLegLength": leg,
         "LeftKneeWidth": kw[0], "RightKneeWidth": kw[1],
         "LeftAnkleWidth": aw[0], "RightAnkleWidth": aw[1]}
    if ff:
        d.update(LeftFootFlat=1.0, RightFootFlat=1.0)
    return d


P = "BTKData/PiG/"
OM = "openma-data/plugingait/"
PAIRS: tuple[Pair, ...] = (
    Pair("PiG3_noFF", P + "PiG_Calibration3_noFF.c3d", P + "PiG_Motion3_noFF.c3d",
         _ff(14, 920, (102, 102), (70, 70), False)),
    Pair("PiG3_FF", P + "PiG_Calibration3_FF.c3d", P + "PiG_Motion3_FF.c3d",
         _ff(14, 920, (102, 102), (70, 70), True)),
    Pair("PiG3_FF_N18", P + "PiG_Calibration3_FF_N18.c3d", P + "PiG_Motion3_FF_N18.c3d",
         _ff(14, 920, (102, 102), (70, 70), True)),
    Pair("FlatFoot-Full", P + "PiG_Calibration-FlatFoot-Full.c3d",
         P + "PiG_Motion-FlatFoot-Full.c3d", _ff(16, 800, (105, 105), (55, 55), True),
         expected={"LStaticPlantFlex": 0.115969, "RStaticPlantFlex": 0.162755,
                   "LStaticRotOff": 0.00446829, "RStaticRotOff": -0.0163829}),
    Pair("FlatFoot-Hole", P + "PiG_Calibration-FlatFoot-Hole.c3d",
         P + "PiG_Motion-FlatFoot-Hole.c3d", _ff(16, 940, (110, 120), (70, 70), True),
         expected={"LStaticPlantFlex": 0.197419, "RStaticPlantFlex": 0.209483,
                   "LStaticRotOff": 0.0178294, "RStaticRotOff": -0.0183813}),
    Pair("FlatFoot-One", P + "PiG_Calibration-FlatFoot-One.c3d",
         P + "PiG_Motion-FlatFoot-One.c3d", _ff(16, 940, (110, 120), (70, 70), True)),
    Pair("PiG4", OM + "PiG_Calibration4.c3d", OM + "PiG_Motion4_noFF_noHO.c3d",
         _ff(14, 780, (90, 95), (70, 70), False)),
    *(
        Pair(f"biomechZoo {d}", f"biomechZoo/{s}/Static/{st}.c3d",
             f"biomechZoo/{s}/Straight/{d}.c3d", {"MarkerDiameter": 14.0},
             "static: MarkerDiameter 10 and foot flat; dynamic: MarkerDiameter 14 "
             "(PROCESSING says 10), measured on Nexus's bones",
             {"MarkerDiameter": 10.0, "LeftFootFlat": 1.0, "RightFootFlat": 1.0})
        for s, st, d in (("HC002D", "HC002D02", "HC002D06"), ("HC030A", "HC030A01", "HC030A05"),
                         ("HC039A", "HC039A01", "HC039A17"), ("HC040A", "HC040A04", "HC040A14"))
    ),
    Pair("Test_Files", "pyCGM/Test_Files/Static_trial.c3d",
         "pyCGM/Test_Files/Movement_trial.c3d", {"MarkerDiameter": 14.0}),
    Pair("PiGKad", OM + "PiGKad_Calibration.c3d", OM + "PiGKad_Motion.c3d", {}),
    Pair("PiGKad_FootFlat", OM + "PiGKad_Calibration_FootFlat.c3d",
         OM + "PiGKad_Motion_FootFlat.c3d", {"LeftFootFlat": 1.0, "RightFootFlat": 1.0}),
    Pair("PiGKadMed", OM + "PiGKadMed_Calibration.c3d", OM + "PiGKadMed_Motion.c3d", {}),
    Pair("PiGKadMed2", OM + "PiGKadMed_Calibration2.c3d", OM + "PiGKadMed_Motion2.c3d",
         {"MarkerDiameter": 25.0},
         "MarkerDiameter 25 (OpenMA's test; the motion bones have |ANK - AJC| = "
         "(AnkleWidth + 25) / 2)"),
)


def axis_angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between row directions, degrees, shape (n,)."""
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=1), -1.0, 1.0)))


def vm_errors(nexus: dict, ours: dict) -> tuple[float, float]:
    """(max |position| error in mm over non-foot bones, max foot axis error in deg)."""
    pos, ang = 0.0, 0.0
    for seg in BONE_SEGMENTS:
        for k in "OALP":
            lab = seg + k
            if seg.endswith("FO"):
                if k != "O":
                    d = axis_angle_deg(nexus[lab] - nexus[seg + "O"], ours[lab] - ours[seg + "O"])
                    ang = max(ang, float(np.nanmax(d)))
            else:
                pos = max(pos, float(np.nanmax(np.abs(nexus[lab] - ours[lab]))))
    return pos, ang


def evaluate(pair: Pair, data: Path, *, nexus_params: bool = False) -> dict[str, object]:
    """Run calibration + dynamic model on a pair and compare with Nexus.

    ``nexus_params=True`` skips our calibration and uses the dynamic trial's
    PROCESSING values (isolates the dynamic model).
    """
    import gaitangles as ga
    from gaitangles.pipeline import compute_angles
    from gaitangles.plugin_gait import apply_model, calibrate_with_sources
    from gaitangles.plugin_gait.nexus import vicon_outputs
    from gaitangles.subject import resolve_subject

    ts_full = ga.read_trial(data / pair.static)
    td = ga.read_trial(data / pair.dynamic)
    # the static as a lab without Nexus has it: no bones, no outputs, and with a KAD no
    # knee marker (Nexus computes LKNE/RKNE from the KAD)
    kad = [f"{s}KNE" for s in "LR"
           if all(f"{s}{k}" in ts_full.markers for k in ("KAX", "KD1", "KD2"))]
    ts = ts_full.without(list(VIRTUAL) + kad, outputs=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if nexus_params:
            subj = resolve_subject(cli=pair.settings, static=td, dynamic=ts)
        else:
            subj = calibrate_with_sources(cli={**pair.settings, **pair.static_settings},
                                          static=ts, dynamic=td)
            subj.update(pair.settings)
        bare = td.without(VIRTUAL, outputs=True)
        model = apply_model(bare, subj)
        angles = compute_angles(model, "nexus")
    vic = vicon_outputs(td)
    ang_err = {k: float(np.nanmax(np.abs(angles[k] - vic[k]))) for k in vic if k in angles}
    pos, foot = vm_errors(td.markers, model.markers)
    off = {}
    ref = {k: v for k, v in ts.subject.items()}
    ref.update(pair.expected)
    measured = ["LStaticPlantFlex", "RStaticPlantFlex", "LStaticRotOff", "RStaticRotOff"]
    if kad:
        measured += ["LThighRotation", "RThighRotation"]
        if not any(f"{s}MED" in ts.markers for s in "LR"):
            measured += ["LShankRotation", "RShankRotation"]
        else:
            measured += ["LTibialTorsion", "RTibialTorsion"]
    for k in measured:
        if ref.get(k):
            off[k] = abs(subj[k] - ref[k])
    return {
        "vm_mm": pos, "foot_deg": foot, "angles": ang_err,
        "angle_max": max(ang_err.values()) if ang_err else float("nan"),
        "offsets": off, "offset_max": max(off.values()) if off else float("nan"),
        "subject": subj,
    }


if __name__ == "__main__":  # pragma: no cover - prints the docs table
    here = Path(__file__).resolve().parents[2]
    data = Path(sys.argv[1]) if len(sys.argv) > 1 else here.parent / "shared" / "data"
    print("| pair | VM max mm | foot axes deg | 30 angles max deg | worst output "
          "| offsets max rad |")
    print("|---|---|---|---|---|---|")
    for pr in PAIRS:
        try:
            r = evaluate(pr, data)
        except Exception as exc:  # report, keep going
            print(f"| {pr.name} | error: {type(exc).__name__}: {exc} |")
            continue
        worst = max(r["angles"], key=r["angles"].get) if r["angles"] else "-"
        print(f"| {pr.name} | {r['vm_mm']:.1e} | {r['foot_deg']:.1e} | {r['angle_max']:.1e} "
              f"| {worst} {r['angles'].get(worst, float('nan')):.1e} | {r['offset_max']:.1e} |")
