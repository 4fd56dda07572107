"""The registry of angle definitions and output families (issue 11 item 3).

The built-in entries give the pinned columns; a definition and an output family added here,
by a :func:`gaitangles.registry.register` call and nothing else, are picked up by the CLI's
``--definition`` choices, the pipeline, the frame and cycle tables, batch's tables and
compare.
"""

from __future__ import annotations

import ast
import csv
import io
from collections.abc import Iterator
from contextlib import redirect_stderr
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_file

from gaitangles import registry
from gaitangles.angles import ANGLE_COLUMNS, SEED_MARKERS, seed_angles
from gaitangles.errors import UnknownDefinitionError, UnsupportedParameterError
from gaitangles.io import read_trial
from gaitangles.pipeline import angle_table, compute_angles
from gaitangles.registry import AngleDefinition, OutputFamily, Variable

WALK = "gaitalytics/test_small.c3d"  # Nexus 2.10, bones, 13 events


# ------------------------------------------------------------------ the built-in entries
def test_builtin_definitions_give_the_pinned_columns() -> None:
    assert registry.definition_names()[:2] == ("seed", "nexus")
    seed, nexus = registry.get_definition("seed"), registry.get_definition("nexus")
    assert seed.frame_columns() == ANGLE_COLUMNS
    assert nexus.frame_columns() == ANGLE_COLUMNS + (
        "LPelvisTilt", "LPelvisObliquity", "LPelvisRotation",
        "RPelvisTilt", "RPelvisObliquity", "RPelvisRotation",
        "LFootProgressX", "LFootProgressY", "LFootProgressRotation",
        "RFootProgressX", "RFootProgressY", "RFootProgressRotation")
    joint = tuple(f"{j}{c}" for j in ("Hip", "Knee", "Ankle")
                  for c in ("Flexion", "Adduction", "Rotation"))
    assert seed.cycle_columns() == joint
    # the cycle table keeps only the transverse component of foot progression
    assert nexus.cycle_columns() == joint + ("PelvisTilt", "PelvisObliquity",
                                             "PelvisRotation", "FootProgressRotation")
    from gaitangles.plugin_gait.nexus import NEXUS_OUTPUTS

    assert nexus.outputs() == NEXUS_OUTPUTS
    assert set(seed.markers) == {m for ms in SEED_MARKERS.values() for m in ms}


def test_kinetics_family_is_the_pinned_kinetics_columns() -> None:
    cols = registry.KINETICS.frame_columns()
    assert len(cols) == 2 * (8 * 3 + 3)
    assert cols[:4] == ("LGroundReactionForceX", "LGroundReactionForceY",
                        "LGroundReactionForceZ", "LNormalisedGRFX")
    assert cols[24:28] == ("LAnklePower", "LKneePower", "LHipPower", "RGroundReactionForceX")
    assert cols[-1] == "RHipPower"
    # the cycle tables drop the side
    assert registry.KINETICS.cycle_columns() == tuple(c[1:] for c in cols[:27])


def test_plot_panels_and_scores_name_registered_cycle_columns() -> None:
    """Every column the plots draw and the scores read is one a registered family
    writes (no drift)."""
    from gaitangles.plotting import KINETIC_PANELS, MAP_LABELS, PANELS
    from gaitangles.scores import GPS_VARIABLES

    known = {c for f in (*registry.angle_families(), registry.KINETICS,
                           registry.DERIVED_KINETICS)
             for c in f.cycle_columns()}
    drawn = {p[0] for panels in (PANELS, KINETIC_PANELS) for row in panels.values()
             for p in row if p is not None} | set(MAP_LABELS) | set(GPS_VARIABLES)
    assert drawn <= known, drawn - known
    assert "NotAColumn" not in known


def test_registry_sits_in_the_models_layer() -> None:
    """Importing the registry imports no output or command module, and no definition's
    module until it computes."""
    import subprocess
    import sys

    code = ("import sys, gaitangles.registry as r; "
            "print(sorted(m for m in sys.modules if m.startswith('gaitangles.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    loaded = ast.literal_eval(out)  # a printed list of module names
    assert "gaitangles.registry" in loaded
    for banned in ("gaitangles.commands", "gaitangles.cli", "gaitangles.cycles",
                   "gaitangles.batch", "gaitangles.plotting", "gaitangles.report",
                   "gaitangles.compare", "gaitangles.plugin_gait.nexus"):
        assert not any(m == banned or m.startswith(banned + ".") for m in loaded), banned


# ------------------------------------------------------------------ parameters
def test_unsupported_parameter_raises_naming_it_and_the_definition() -> None:
    t = read_trial(shared_file(WALK))
    with pytest.raises(UnsupportedParameterError, match=r"tibial_torsion: not a parameter "
                       r"of the seed definition \(it takes no parameter\); the nexus "
                       r"definition takes it"):
        compute_angles(t, "seed", tibial_torsion={"L": 0.0, "R": 0.0})
    with pytest.raises(TypeError, match="bogus: not a parameter of the nexus definition"):
        compute_angles(t, "nexus", parameters={"bogus": 1})
    with pytest.raises(UnknownDefinitionError, match="definition must be one of 'seed', "
                       "'nexus'.*got 'sed'"):
        compute_angles(t, "sed")
    with pytest.raises(ValueError):  # UnknownDefinitionError is a ValueError
        registry.get_definition("sed")


def test_nexus_parameters_reach_the_definition() -> None:
    from gaitangles.plugin_gait.nexus import nexus_angles

    t = read_trial(shared_file(WALK))
    torsion = {"L": 0.2, "R": -0.2}  # rad, not the file's
    got = compute_angles(t, "nexus", tibial_torsion=torsion, progression="-Y")
    ref = nexus_angles(t, tibial_torsion=torsion, progression="-Y")
    default = nexus_angles(t)
    assert set(got) == set(ref)
    for k in ref:
        np.testing.assert_array_equal(got[k], ref[k])
    # the parameters reached it: the ankle is measured against the tibia turned by them,
    # the pelvis against another progression axis
    assert np.nanmax(np.abs(got["LAnkleAngles"] - default["LAnkleAngles"])) > 1.0
    assert np.nanmax(np.abs(got["LPelvisAngles"] - default["LPelvisAngles"])) > 1.0


# ------------------------------------------------------------------ a new definition
#: A new output family: hip flexion velocity (deg/s), only the first component written.
HIP_VELOCITY = OutputFamily(
    "hip flexion velocity",
    (Variable("HipVelocity", ("HipFlexionVelocity", "", "")),),
    unit="deg/s",
)


def _toy(trial, *, strict: bool = True, offset: float = 0.0):  # type: ignore[no-untyped-def]
    """Hip flexion only (the seed's pelvis and femur frames), plus its velocity."""
    need = SEED_MARKERS["pelvis"] + SEED_MARKERS["Lfemur"] + SEED_MARKERS["Rfemur"]
    missing = [m for m in need if m not in trial.markers]
    if missing and strict:
        from gaitangles.errors import MissingMarkerError

        raise MissingMarkerError(f"{trial.name}: the toy needs {', '.join(missing)}")
    seed = seed_angles({m: trial.markers[m] for m in need if m in trial.markers})
    out = {}
    for side in "LR":
        hip = np.full((trial.n_frames, 3), np.nan)
        hip[:, 0] = seed[f"{side}HipAngles"][:, 0] + offset
        vel = np.full((trial.n_frames, 3), np.nan)
        vel[:, 0] = np.gradient(hip[:, 0], trial.times)
        out[f"{side}HipAngles"] = hip
        out[f"{side}HipVelocity"] = vel
    return out


TOY = AngleDefinition(
    name="toy",
    compute=_toy,
    families=(registry.JOINT_ANGLES, HIP_VELOCITY),
    markers=tuple(SEED_MARKERS["pelvis"] + SEED_MARKERS["Lfemur"] + SEED_MARKERS["Rfemur"]),
    parameters=("offset",),
    summary="hip flexion only (a test's definition)",
)


@pytest.fixture
def toy() -> Iterator[AngleDefinition]:
    registry.register(TOY)
    try:
        yield TOY
    finally:
        registry.unregister("toy")
    assert "toy" not in registry.definition_names()


def test_registering_twice_or_badly_is_refused(toy: AngleDefinition) -> None:
    import dataclasses

    with pytest.raises(ValueError, match="registered already"):
        registry.register(TOY)
    for change, words in (({"name": "two words"}, "one word"),
                          ({"name": "other", "families": ()}, "no output family"),
                          ({"name": "other", "parameters": ("strict",)}, "'strict'")):
        with pytest.raises(ValueError, match=words):
            registry.register(dataclasses.replace(TOY, **change))
    assert "other" not in registry.definition_names()


def test_new_definition_in_the_pipeline(toy: AngleDefinition) -> None:
    t = read_trial(shared_file(WALK))
    seed = compute_angles(t, "seed")
    got = compute_angles(t, "toy")
    assert set(got) == {"LHipAngles", "RHipAngles", "LHipVelocity", "RHipVelocity"}
    np.testing.assert_array_equal(got["LHipAngles"][:, 0], seed["LHipAngles"][:, 0])
    shifted = compute_angles(t, "toy", parameters={"offset": 10.0})
    np.testing.assert_allclose(shifted["RHipAngles"][:, 0], seed["RHipAngles"][:, 0] + 10.0,
                               rtol=0, atol=1e-12)
    with pytest.raises(UnsupportedParameterError, match="tibial_torsion.*toy definition "
                       r"\(it takes offset\)"):
        compute_angles(t, "toy", tibial_torsion={"L": 0.0, "R": 0.0})
    # the frame table: the 18 angle columns, then the new family's, named by the registry
    table = angle_table(t, got)
    assert list(table) == ["frame", "time", *ANGLE_COLUMNS, "LHipFlexionVelocity",
                           "RHipFlexionVelocity"]
    assert list(table)[2:] == list(toy.frame_columns())
    np.testing.assert_array_equal(table["LHipFlexion"], seed["LHipAngles"][:, 0])
    assert np.isnan(table["LKneeFlexion"]).all() and np.isnan(table["LHipAdduction"]).all()
    # the velocity is the derivative of the flexion over the capture times
    np.testing.assert_allclose(
        table["RHipFlexionVelocity"], np.gradient(seed["RHipAngles"][:, 0], t.times),
        rtol=0, atol=1e-9)


def test_new_definition_in_the_cli(toy: AngleDefinition, tmp_path: Path) -> None:
    from gaitangles.cli import build_parser, main

    parser = build_parser("angles")
    sub = next(a for a in parser._actions if a.dest == "command")
    opt = next(a for a in sub.choices["angles"]._actions  # type: ignore[index]
               if a.dest == "definition")
    assert tuple(opt.choices) == ("seed", "nexus", "toy")
    assert "toy: hip flexion only" in opt.help
    out = tmp_path / "toy.csv"
    err = io.StringIO()
    with redirect_stderr(err):
        assert main(["angles", str(shared_file(WALK)), "--definition", "toy",
                     "-o", str(out)]) == 0
    rows = list(csv.reader(out.read_text().splitlines()))
    assert rows[0] == ["frame", "time", *ANGLE_COLUMNS, "LHipFlexionVelocity",
                       "RHipFlexionVelocity"]
    seed = compute_angles(read_trial(shared_file(WALK)), "seed")
    flex = np.array([float(r[2]) for r in rows[1:]])
    np.testing.assert_allclose(flex, seed["LHipAngles"][:, 0], rtol=0, atol=5e-7)
    # a name not registered is a usage error (exit code 2) naming the choices
    with redirect_stderr(err), pytest.raises(SystemExit) as exc:
        main(["angles", str(shared_file(WALK)), "--definition", "toys", "-o", str(out)])
    assert exc.value.code == 2 and "'toy'" in err.getvalue()


def test_new_definition_in_the_cycle_tables(toy: AngleDefinition) -> None:
    from gaitangles.batch import cycle_columns, frame_columns, trial_tables
    from gaitangles.cycles import cycle_table, gait_cycles
    from gaitangles.events import trial_events

    path = shared_file(WALK)
    t = read_trial(path)
    cycles = gait_cycles(trial_events(t), name=t.name)
    assert cycles
    table = cycle_table(t, compute_angles(t, "toy"), cycles)
    ref = cycle_table(t, compute_angles(t, "seed"), cycles)
    assert "HipFlexionVelocity" in table and "PelvisTilt" not in table
    np.testing.assert_array_equal(table["HipFlexion"], ref["HipFlexion"])
    assert np.isnan(table["KneeFlexion"]).all()
    # batch's tables: the columns the registry declares, in order
    assert frame_columns("toy") == ["trial", "frame", "time", *ANGLE_COLUMNS,
                                    "LHipFlexionVelocity", "RHipFlexionVelocity"]
    assert cycle_columns("toy")[4:14] == [c for _, _, c in
                                          registry.JOINT_ANGLES.cycle_variables()] + [
                                              "HipFlexionVelocity"]
    frames, cyc = trial_tables(path, "walk", "toy", True, "fast")
    assert list(frames) == frame_columns("toy")
    assert cyc is not None and list(cyc) == cycle_columns("toy")
    np.testing.assert_array_equal(cyc["HipFlexionVelocity"], table["HipFlexionVelocity"])


def test_new_definition_in_compare(toy: AngleDefinition) -> None:
    from gaitangles.compare import compare_with_notes

    t = read_trial(shared_file(WALK))
    res, notes = compare_with_notes(t, "toy")
    seed, _ = compare_with_notes(t, "seed")
    assert list(res) == ["LHipAngles", "RHipAngles"] and notes == []
    for k in res:
        # flexion is the seed's, compared frame for frame; the rest was not computed
        assert res[k]["X"] == seed[k]["X"] and seed[k]["X"]["n"] == t.n_frames
        assert res[k]["Y"]["n"] == 0 and res[k]["Z"]["n"] == 0


def test_new_definition_in_batch_workers(toy: AngleDefinition, tmp_path: Path) -> None:
    """batch computes in worker processes, which import only the built-in definitions:
    the toy goes to them with the work."""
    pytest.importorskip("pyarrow")
    pd = pytest.importorskip("pandas")
    import shutil

    from gaitangles.batch import frame_columns, run_batch

    src = tmp_path / "in"
    src.mkdir()
    shutil.copy(shared_file(WALK), src / "walk.c3d")
    out = tmp_path / "ds"
    result = run_batch([src], out, workers=1, definition="toy", cycles=True)
    assert result.n_done == 1 and not result.failed
    df = pd.read_parquet(out / "frames")
    assert list(df.columns) == frame_columns("toy")
    seed = compute_angles(read_trial(src / "walk.c3d"), "seed")
    np.testing.assert_array_equal(df["LHipFlexion"].to_numpy(), seed["LHipAngles"][:, 0])
    assert df["LKneeFlexion"].isna().all()
    cyc = pd.read_parquet(out / "cycles")
    assert "HipFlexionVelocity" in cyc.columns and cyc["HipFlexionVelocity"].notna().any()
