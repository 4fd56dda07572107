"""gaitangles.analyse: the library call every command makes, equal to the CLI's output.

Issue 11 item 4: choosing the model, resolving the subject and reading the static are the
library's (``gaitangles.analysis``); a command only turns flags into that call. The CLI's
Parquet output holds the float64 arrays as computed, so the library's arrays must equal
it exactly (no tolerance) for each model mode on real files.
"""

from __future__ import annotations

import ast
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_file

import gaitangles as ga
from gaitangles.cli import main
from gaitangles.errors import (
    GaitAnglesWarning,
    MissingDependencyError,
    MissingMarkerError,
    SubjectUsageError,
)

STATIC = "pyCGM/Test_Files/Static_trial.c3d"
DYNAMIC = "pyCGM/Test_Files/Movement_trial.c3d"
SRC = Path(ga.__file__).parent


def _cli(argv: list[object], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main([str(a) for a in argv])
    return code, capsys.readouterr().err


def _quiet_analyse(*args: object, **kwargs: object) -> ga.Results:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ga.analyse(*args, **kwargs)  # type: ignore[arg-type]


def _assert_same_as_cli(res: ga.Results, argv: list[object], tmp_path: Path,
                        capsys: pytest.CaptureFixture[str]) -> None:
    import pandas as pd

    out = tmp_path / "cli.parquet"
    code, err = _cli(["angles", *argv, "-o", out], capsys)
    assert code == 0, err
    cli = pd.read_parquet(out)
    lib = res.to_dataframe()
    assert list(lib.columns) == list(cli.columns)
    for col in cli.columns:  # exactly the same numbers, NaN where the CLI has NaN
        np.testing.assert_array_equal(lib[col].to_numpy(), cli[col].to_numpy(), err_msg=col)


# --------------------------------------------------------------------------- each model mode
@pytest.mark.reference
@pytest.mark.parametrize("definition", ["seed", "nexus"])
def test_bones_auto_equals_the_cli(definition: str, tmp_path: Path,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    path = shared_file("gaitalytics/test_small.c3d")
    res = _quiet_analyse(path, definition)
    assert not res.model_ran and res.subject == {}
    assert res.trial.n_frames == 337
    assert len(res.angles) == {"seed": 6, "nexus": 10}[definition]
    _assert_same_as_cli(res, [path, "--definition", definition], tmp_path, capsys)


@pytest.mark.reference
def test_plugingait_with_static_equals_the_cli(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    static, dynamic = shared_file(STATIC), shared_file(DYNAMIC)
    res = _quiet_analyse(dynamic, "nexus", model="plugingait", static=static,
                         subject={"MarkerDiameter": 14})
    assert res.model_ran and res.static is not None
    assert res.subject_sources["MarkerDiameter"] == "subject="
    assert res.subject_sources["InterAsisDistance"] == f"calibrated on {static}"
    assert res.subject_sources["LLegLength"] == f"PROCESSING of {static}"
    # the model's virtual markers are on the prepared trial: Vicon's own to 1e-3 mm
    stored = ga.read_trial(dynamic).markers
    np.testing.assert_allclose(res.trial.markers["LFEO"], stored["LFEO"], atol=1e-3)
    _assert_same_as_cli(res, [dynamic, "--definition", "nexus", "--model", "plugingait",
                              "--static", static, "--subject", "MarkerDiameter=14"],
                        tmp_path, capsys)


@pytest.fixture
def bare_c3d(tmp_path: Path) -> Path:
    """Movement_trial with only the physical markers: no bones, no outputs."""
    from gaitangles.analysis import BONES
    from gaitangles.commands.markers import write_markers_c3d

    virtual = [f"{s}{k}" for s in (*BONES, "LTO", "RTO") for k in "OALP"]
    t = ga.read_trial(shared_file(DYNAMIC)).without(virtual, outputs=True)
    p = tmp_path / "bare.c3d"
    write_markers_c3d(t, dict(t.markers), p)
    return p


@pytest.mark.reference
def test_auto_runs_the_model_without_bones_and_equals_the_cli(
    bare_c3d: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    static = shared_file(STATIC)
    subject_file = tmp_path / "s.json"
    assert _cli(["calibrate", static, "-o", subject_file], capsys)[0] == 0
    res = _quiet_analyse(bare_c3d, "seed", subject=subject_file)  # a path: a subject file
    assert res.model_ran and res.static is None
    assert res.subject_sources["LStaticPlantFlex"] == f"subject_file={subject_file}"
    _assert_same_as_cli(res, [bare_c3d, "--subject-file", subject_file], tmp_path, capsys)
    # the same values given as a static: the same angles (the file holds the calibration)
    again = _quiet_analyse(bare_c3d, "seed", static=static)
    for k, v in res.angles.items():
        np.testing.assert_array_equal(again.angles[k], v, err_msg=k)


@pytest.mark.reference
def test_openma_static_and_motion(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """openma-data's KAD static + motion: the model with a static, library = CLI."""
    static = shared_file("openma-data/plugingait/PiGKad_Calibration.c3d")
    motion = shared_file("openma-data/plugingait/PiGKad_Motion.c3d")
    res = _quiet_analyse(motion, "nexus", model="plugingait", static=static)
    assert res.model_ran
    _assert_same_as_cli(res, [motion, "--definition", "nexus", "--model", "plugingait",
                              "--static", static], tmp_path, capsys)


@pytest.mark.reference
def test_bones_mode_never_runs_the_model(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    dynamic = shared_file(DYNAMIC)
    with pytest.warns(GaitAnglesWarning, match="static= ignored") as rec:
        res = ga.analyse(dynamic, "nexus", model="bones", static=shared_file(STATIC))
    message = str(rec[0].message)
    assert "--" not in message and "model='plugingait'" in message
    assert not res.model_ran and any("static= ignored" in str(w) for w in res.warnings)
    _assert_same_as_cli(res, [dynamic, "--definition", "nexus", "--model", "bones"],
                        tmp_path, capsys)
    # the CLI says the same in flags
    code, err = _cli(["angles", dynamic, "--model", "bones", "--static", shared_file(STATIC),
                      "-o", tmp_path / "x.csv"], capsys)
    assert code == 0 and "--static ignored" in err and "--model plugingait" in err


@pytest.mark.reference
def test_cli_warning_names_the_flags(tmp_path: Path) -> None:
    import subprocess

    dynamic, static = shared_file(DYNAMIC), shared_file(STATIC)
    out = subprocess.run([sys.executable, "-m", "gaitangles", "angles", str(dynamic),
                          "--static", str(static), "-o", str(tmp_path / "x.csv")],
                         capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
    line = next(x for x in out.stderr.splitlines() if "ignored" in x)
    assert "--static ignored" in line and "--model plugingait" in line
    assert "static=" not in line and "model=" not in line


# --------------------------------------------------------------------------- the table
@pytest.mark.reference
def test_to_dataframe_columns_are_the_csv_columns(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    import pandas as pd

    path = ga.example_path()
    for definition in ("seed", "nexus"):
        out = tmp_path / f"{definition}.csv"
        assert _cli(["angles", path, "--definition", definition, "-o", out], capsys)[0] == 0
        csv = pd.read_csv(out)
        df = _quiet_analyse(path, definition).to_dataframe()
        assert list(df.columns) == list(csv.columns)
        # the CSV holds the same numbers, as text (round trip to the last digit written)
        np.testing.assert_allclose(df.to_numpy(float), csv.to_numpy(float), rtol=0,
                                   atol=1e-6, equal_nan=True)


def test_to_dataframe_without_pandas_names_what_to_install(
    monkeypatch: pytest.MonkeyPatch
) -> None:
    res = ga.analyse(ga.example_path(), "seed")
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas fails
    with pytest.raises(MissingDependencyError, match="to_dataframe.*pandas.*pip install"):
        res.to_dataframe()
    assert len(res.table()) == 2 + 18  # the table itself needs no pandas


def test_repr_is_short() -> None:
    res = ga.analyse(ga.example_path(), "nexus")
    assert len(repr(res)) < 200 and "model_ran=False" in repr(res)


def test_a_trial_object_gives_the_same_as_its_path() -> None:
    path = ga.example_path()
    a, b = ga.analyse(path, "nexus"), ga.analyse(ga.read_trial(path), "nexus")
    assert a.angles.keys() == b.angles.keys()
    for k in a.angles:
        np.testing.assert_array_equal(a.angles[k], b.angles[k])


# --------------------------------------------------------------------------- the words
def test_library_errors_name_parameters_the_cli_names_flags(
    capsys: pytest.CaptureFixture[str]
) -> None:
    path = ga.example_path()
    with pytest.raises(SubjectUsageError) as exc:
        ga.analyse(path, subject=["LeftLegLength"])
    assert "--" not in str(exc.value) and "subject={'LeftLegLength': 920}" in str(exc.value)
    code, err = _cli(["angles", "--example", "--subject", "LeftLegLength"], capsys)
    assert code == 2 and "--subject LeftLegLength=920" in err and "subject={" not in err


def test_missing_markers_name_static_not_the_flag(capsys: pytest.CaptureFixture[str]) -> None:
    trial = ga.read_trial(ga.example_path())
    gone = trial.without({"LKNE", "LFEO", "LFEA", "LFEL", "LFEP"})
    with pytest.raises(MissingMarkerError) as exc:
        ga.analyse(gone, "seed", model="bones")
    assert "--" not in str(exc.value)


def test_library_messages_name_no_flag() -> None:
    """No string in the library (outside commands/ and cli.py) tells the user a flag:
    every '--word' in a message literal is a parameter in the library's words."""
    import re

    flag = re.compile(r"(?<![\w-])--[a-z][a-z-]+")
    found = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC)
        if rel.parts[0] == "commands" or rel.name == "cli.py":
            continue
        tree = ast.parse(path.read_text())
        docs = {id(n.body[0].value) for n in ast.walk(tree)  # type: ignore[attr-defined]
                if isinstance(n, ast.Module | ast.FunctionDef | ast.ClassDef
                              | ast.AsyncFunctionDef)
                and n.body and isinstance(n.body[0], ast.Expr)
                and isinstance(n.body[0].value, ast.Constant)}
        for node in ast.walk(tree):
            if (isinstance(node, ast.Constant) and isinstance(node.value, str)
                    and id(node) not in docs and flag.search(node.value)):
                found.append(f"{rel}:{node.lineno}: {node.value.strip()[:60]}")
    assert not found, found


# --------------------------------------------------------------------------- the layers
def _imports(path: Path) -> set[str]:
    """Absolute names of the gaitangles modules a file imports (relative ones resolved)."""
    rel = path.relative_to(SRC.parent).with_suffix("")
    package = list(rel.parts[:-1]) if rel.name != "__init__" else list(rel.parts[:-1])
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.add(mod)
            out.update(f"{mod}.{a.name}" for a in node.names)
    return {m for m in out if m.startswith("gaitangles")}


def test_no_library_module_imports_the_command_layer() -> None:
    """The layers of docs/architecture.md: only cli.py and commands/ import commands."""
    offenders = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC)
        if rel.parts[0] == "commands" or rel.name in ("cli.py", "__main__.py"):
            continue
        bad = sorted(m for m in _imports(path)
                     if m == "gaitangles.commands" or m.startswith("gaitangles.commands.")
                     or m == "gaitangles.cli")
        if bad:
            offenders.append(f"{rel}: {bad}")
    assert not offenders, offenders


def test_the_import_check_sees_relative_imports() -> None:
    """The checker itself finds relative imports, at module level and inside functions,
    from a subpackage and from the top package (so the test above can fail)."""
    names = _imports(SRC / "commands" / "angles.py")
    assert "gaitangles.analysis" in names and "gaitangles.commands._model" in names
    assert "gaitangles.analysis.prepare" in _imports(SRC / "batch.py")
    assert "gaitangles.commands._shared" in _imports(SRC / "cli.py")


@pytest.mark.reference
def test_batch_session_equals_analyse_with_the_static(tmp_path: Path) -> None:
    """batch's sessions (a folder's static calibrates its trials) make the same library
    call as ``analyse(..., model='plugingait', static=STATIC)``: the same numbers."""
    import shutil

    import pandas as pd

    from gaitangles.sessions import run_sessions

    folder = tmp_path / "archive" / "S1"
    folder.mkdir(parents=True)
    for name in ("PiG_Calibration3_FF.c3d", "PiG_Motion3_FF.c3d"):
        shutil.copy(shared_file(f"BTKData/PiG/{name}"), folder)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run_sessions([folder.parent], tmp_path / "ds", static_glob="*Calibration*",
                              workers=1, definition="nexus", progress=False)
    assert [o.status for o in result.outcomes] == ["ok"]
    frames = pd.read_parquet(tmp_path / "ds" / "frames")
    lib = _quiet_analyse(folder / "PiG_Motion3_FF.c3d", "nexus", model="plugingait",
                         static=folder / "PiG_Calibration3_FF.c3d").to_dataframe()
    angle_columns = [c for c in lib.columns if c not in ("frame", "time")]
    assert len(angle_columns) == 30 and set(angle_columns) <= set(frames.columns)
    for col in angle_columns:
        np.testing.assert_array_equal(frames[col].to_numpy(float), lib[col].to_numpy(),
                                      err_msg=col)


@pytest.mark.reference
def test_angles_descends_into_the_library_once(tmp_path: Path) -> None:
    """scripts/layer_trace.py on ``angles DYNAMIC --static S --model plugingait``: the
    computation (read, static, subject, model, angles) is one library call; the other
    descents are the output's checks and writes (docs/architecture.md gives the figures)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "gaitangles_layer_trace", SRC.parents[1] / "scripts" / "layer_trace.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    got = module.trace(["angles", str(shared_file(DYNAMIC)), "--static",
                        str(shared_file(STATIC)), "--definition", "nexus", "--model",
                        "plugingait", "-o", str(tmp_path / "a.csv")])
    assert got["code"] == 0
    callees = [down for _, down in got["descents"]]
    assert callees == ["gaitangles.io.writers.check_output_path",
                       "gaitangles.analysis.analyse", "gaitangles.analysis.table",
                       "gaitangles.io.writers.write_table"]
    assert "gaitangles.plugin_gait.model" in got["modules"]  # the model did run


@pytest.mark.reference
@pytest.mark.parametrize("definition", ["seed", "nexus"])
def test_batch_equals_analyse_on_the_bones(definition: str, tmp_path: Path) -> None:
    """batch's chunked angles (the seed's one call over a chunk) are analyse()'s."""
    import shutil

    import pandas as pd

    from gaitangles.batch import run_batch

    folder = tmp_path / "archive"
    folder.mkdir()
    names = ["gaitalytics/test_small.c3d", "BTKData/PiG/PiG_Motion3_FF.c3d"]
    for name in names:
        shutil.copy(shared_file(name), folder)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run_batch([folder], tmp_path / "ds", workers=1, definition=definition,
                           progress=False)
    assert [o.status for o in result.outcomes] == ["ok", "ok"]
    frames = pd.read_parquet(tmp_path / "ds" / "frames")
    for name in names:
        file = folder / Path(name).name
        lib = _quiet_analyse(file, definition).to_dataframe()
        rows = frames[frames["trial"] == file.name].sort_values("frame")
        assert len(rows) == len(lib)
        for col in (c for c in lib.columns if c not in ("frame", "time")):
            np.testing.assert_array_equal(rows[col].to_numpy(float), lib[col].to_numpy(),
                                          err_msg=f"{name} {col}")


def test_warnings_before_an_error_are_still_said() -> None:
    """A trial without subject values: the default marker diameter is warned about, then
    the missing leg length is an error naming subject= (not --subject)."""
    from gaitangles.errors import DefaultParameterWarning, MissingParameterError

    bare = ga.read_trial(ga.example_path()).with_changes(subject={})
    with pytest.warns(DefaultParameterWarning, match="MarkerDiameter"), \
            pytest.raises(MissingParameterError) as exc:
        ga.analyse(bare, "nexus", model="plugingait")
    assert "subject={'" in str(exc.value) and "--" not in str(exc.value)


def test_exception_classes_live_in_errors_py() -> None:
    """Every public exception and warning class of the library is defined in errors.py
    (commands/ may define the CLI's own UsageError; private subclasses that only add a
    built-in base, like io's _NotFound, may stay beside their use). kinetics/ keeps its
    three classes until its own rework moves them (issue 11 item 4; not this change)."""
    found = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC)
        if rel.name == "errors.py" or rel.parts[0] in ("commands", "kinetics"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.ClassDef) and not node.name.startswith("_")
                    and node.name.endswith(("Error", "Warning"))):
                found.append(f"{rel}: {node.name}")
    assert not found, found
