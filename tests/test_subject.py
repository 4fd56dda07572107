"""Subject parameters: names, units of each source, precedence, defaults and errors."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from conftest import shared_file

import gaitangles as ga
from gaitangles.errors import DefaultParameterWarning, InvalidFileError, MissingParameterError
from gaitangles.subject import (
    REQUIRED_PARAMETERS,
    canonical_name,
    parse_assignments,
    read_mp,
    read_subject_file,
    read_vsk,
    resolve_subject,
    write_subject_file,
)

# plausible mm values (a leg length of 100 mm is now refused as a unit mistake)
LEGS = {k: {"LegLength": 900.0, "KneeWidth": 100.0, "AnkleWidth": 70.0}[k[1:]]
        for k in REQUIRED_PARAMETERS}


@pytest.mark.parametrize(
    "raw, name",
    [("LeftLegLength", "LLegLength"), ("RightKneeWidth", "RKneeWidth"),
     ("$LTibialTorsion", "LTibialTorsion"), ("Marker Diameter", "MarkerDiameter"),
     ("Left Foot Flat", "LFootFlat"), ("InterAsisDistance", "InterAsisDistance"),
     ("LeftFootFlat", "LFootFlat"), ("Leftover", "Leftover")],
)
def test_canonical_name(raw: str, name: str) -> None:
    assert canonical_name(raw) == name


def test_parse_assignments_and_errors() -> None:
    assert parse_assignments(["LeftLegLength=920", "MarkerDiameter=16"]) == {
        "LLegLength": 920.0, "MarkerDiameter": 16.0}
    with pytest.raises(InvalidFileError, match="NAME=VALUE"):
        parse_assignments(["LeftLegLength"])
    with pytest.raises(InvalidFileError, match="not a number"):
        parse_assignments(["LeftLegLength=long"])


def test_vsk_angles_are_radians_like_processing() -> None:
    vsk = read_vsk(shared_file("pyCGM/Test_Files/Test.vsk"))
    static = ga.read_trial(shared_file("pyCGM/Test_Files/Static_trial.c3d"))
    for k in ("LStaticPlantFlex", "RStaticRotOff", "LLegLength", "RKneeWidth"):
        assert vsk[k] == pytest.approx(static.subject[k], abs=1e-7), k
    assert "LTibialTorsion" not in vsk  # no VALUE in the file: unset, not 0


def test_mp_angles_are_degrees_and_converted() -> None:
    """42798.mp says LTibialTorsion = -19: the trial's own bones give -18.96 deg."""
    from gaitangles.plugin_gait.nexus import tibial_torsion_from_markers

    mp = read_mp(shared_file("c3d.org/sample09/42798.mp"))
    assert mp["LLegLength"] == 1040.0
    assert mp["LTibialTorsion"] == pytest.approx(math.radians(-19.0))
    trial = ga.read_trial(shared_file("c3d.org/sample09/PlugInC3D.c3d"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tt = tibial_torsion_from_markers(trial.markers, "L")
    assert tt is not None and abs(tt - mp["LTibialTorsion"]) < math.radians(0.2)


def test_bad_files(tmp_path) -> None:
    bad = tmp_path / "x.vsk"
    bad.write_text("<not xml")
    with pytest.raises(InvalidFileError, match="x.vsk"):
        read_vsk(bad)
    mp = tmp_path / "x.mp"
    mp.write_text("nothing here\n")
    with pytest.raises(InvalidFileError, match="MP"):
        read_mp(mp)
    js = tmp_path / "s.json"
    js.write_text("[1, 2]")
    with pytest.raises(InvalidFileError, match="JSON"):
        read_subject_file(js)


def test_precedence_cli_file_vsk_mp_static_dynamic() -> None:
    base = dict(LEGS, MarkerDiameter=14.0)
    layers = dict(
        cli={"X": 1.0}, subject_file={"X": 2.0, "Y": 2.0}, vsk={"X": 3.0, "Y": 3.0, "Z": 3.0},
        mp={"X": 4.0, "Y": 4.0, "Z": 4.0, "W": 4.0},
        static={"X": 5.0, "Y": 5.0, "Z": 5.0, "W": 5.0, "V": 5.0},
        dynamic=dict(base, X=6.0, Y=6.0, Z=6.0, W=6.0, V=6.0, U=6.0),
    )
    out = resolve_subject(**layers)
    assert [out[k] for k in "XYZWVU"] == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]


def test_processing_zero_means_unset_but_explicit_zero_is_kept() -> None:
    dyn = dict(LEGS, MarkerDiameter=14.0, InterAsisDistance=227.0, LStaticPlantFlex=0.2)
    out = resolve_subject(static={"InterAsisDistance": 0.0, "LStaticPlantFlex": 0.0},
                          dynamic=dyn)
    assert out["InterAsisDistance"] == 227.0 and out["LStaticPlantFlex"] == 0.2
    out = resolve_subject(cli={"LStaticPlantFlex": 0.0}, dynamic=dyn)
    assert out["LStaticPlantFlex"] == 0.0


def test_marker_diameter_default_warns() -> None:
    with pytest.warns(DefaultParameterWarning, match="14 mm"):
        out = resolve_subject(cli=LEGS)
    assert out["MarkerDiameter"] == 14.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert resolve_subject(cli=dict(LEGS, MarkerDiameter=10))["MarkerDiameter"] == 10.0


def test_marker_diameter_default_names_the_trial() -> None:
    """A batch or a report prints many trials' warnings: the default's names its trial
    (the dynamic's, else the static's), and says nothing of one when none is given."""
    from types import SimpleNamespace

    walk = SimpleNamespace(source="lab/walk01.c3d", subject={})
    still = SimpleNamespace(source="lab/static.c3d", subject={})
    with pytest.warns(DefaultParameterWarning, match=r"^lab/walk01\.c3d: MarkerDiameter"):
        resolve_subject(cli=LEGS, static=still, dynamic=walk)
    with pytest.warns(DefaultParameterWarning, match=r"^lab/static\.c3d: MarkerDiameter"):
        resolve_subject(cli=LEGS, static=still)
    with pytest.warns(DefaultParameterWarning, match=r"^MarkerDiameter is not given"):
        resolve_subject(cli=LEGS)


def test_missing_parameter_names_it_and_its_sources() -> None:
    legs = dict(LEGS, MarkerDiameter=14.0)
    del legs["RAnkleWidth"]
    with pytest.raises(MissingParameterError,
                       match=r"RAnkleWidth.*subject=\{'RightAnkleWidth': VALUE\}.*vsk=.*mp="):
        resolve_subject(cli=legs)
    with pytest.raises(KeyError):  # also the natural built-in
        resolve_subject(cli=legs)


def test_subject_file_round_trip(tmp_path) -> None:
    vals = {"LLegLength": 920.0, "LStaticPlantFlex": 0.146773, "MarkerDiameter": 14.0}
    p = tmp_path / "subject.json"
    write_subject_file(vals, p, source="static.c3d")
    assert read_subject_file(p) == vals
    assert np.isclose(resolve_subject(subject_file=p, required=())["LStaticPlantFlex"], 0.146773)
