"""A static that is not the one Nexus calibrated the motion on is said (CalibrationWarning).

biomechZoo HC040A: the walks HC040A14 / HC040A40 and the static HC040A04 store the same
calibration in PROCESSING, and HC040A04's markers measure another one (0.3 - 3.9 deg); with
the motion file's stored values our model gives Nexus's bones and kinetics
(docs/validation-kinetics.md, tests/test_validation_kinetics.py). Where only the motion's
stored values differ (PiG_Motion3_FF, -noFF, -FlatFoot-One) the static's measurement is the
one that reproduces Nexus, and nothing is said.
"""

from __future__ import annotations

import sys
import warnings

import pytest
from conftest import REPO, shared_file


def _said(dynamic: str, static: str, settings: dict[str, float]) -> list[str]:
    import gaitangles as ga
    from gaitangles.errors import CalibrationWarning
    from gaitangles.plugin_gait import calibrate_with_sources

    sys.path.insert(0, str(REPO / "tests" / "plugin_gait"))
    import pairs

    td = ga.read_trial(shared_file(dynamic))
    ts = ga.read_trial(shared_file(static)).without(list(pairs.VIRTUAL), outputs=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        calibrate_with_sources(cli=settings, static=ts, dynamic=td)
    return [str(w.message) for w in caught if issubclass(w.category, CalibrationWarning)
            and "is not what that static's markers measure" in str(w.message)]


@pytest.mark.parametrize("walk", ["biomechZoo/HC040A/Straight/HC040A14.c3d",
                                  "biomechZoo/HC040A/Turn/HC040A40.c3d"])
def test_hc040a_static_is_said_with_both_values(walk: str) -> None:
    said = _said(walk, "biomechZoo/HC040A/Static/HC040A04.c3d",
                 {"MarkerDiameter": 10.0, "LFootFlat": 1.0, "RFootFlat": 1.0})
    assert len(said) == 1
    msg = said[0]
    assert "HC040A04.c3d" in msg and walk.rsplit("/", 1)[1] in msg
    assert "LStaticRotOff 0.0126 stored, 0.0509 measured (2.19 deg)" in msg
    assert "RShankRotation 0.0449 stored, -0.0170 measured (3.54 deg)" in msg
    assert "leave the static out" in msg


@pytest.mark.parametrize(("walk", "static", "settings"), [
    ("BTKData/PiG/PiG_Motion3_FF.c3d", "BTKData/PiG/PiG_Calibration3_FF.c3d",
     {"LFootFlat": 1.0, "RFootFlat": 1.0}),
    ("BTKData/PiG/PiG_Motion3_noFF.c3d", "BTKData/PiG/PiG_Calibration3_noFF.c3d", {}),
    ("BTKData/others/FunctionalWalk.c3d", "BTKData/others/FunctionalStatic.c3d",
     {"MarkerDiameter": 14.0, "LFootFlat": 1.0, "RFootFlat": 1.0}),
    ("biomechZoo/HC030A/Straight/HC030A05.c3d", "biomechZoo/HC030A/Static/HC030A01.c3d",
     {"MarkerDiameter": 10.0, "LFootFlat": 1.0, "RFootFlat": 1.0}),
])
def test_the_static_nexus_used_is_not_said(walk: str, static: str,
                                           settings: dict[str, float]) -> None:
    assert _said(walk, static, settings) == []


def test_a_value_given_is_not_compared() -> None:
    given = {"MarkerDiameter": 10.0, **{f"{s}{k}": 0.1 for s in "LR"
                                        for k in ("StaticPlantFlex", "StaticRotOff",
                                                  "ShankRotation")}}
    assert _said("biomechZoo/HC040A/Straight/HC040A14.c3d",
                 "biomechZoo/HC040A/Static/HC040A04.c3d", given) == []
