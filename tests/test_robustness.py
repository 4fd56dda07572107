"""Gaps, degenerate geometry, tiny and odd trials; outputs never lost.

Oracle for the angle tests: the same real trial unmodified. Every angle is a per-frame
function of the markers, so a frame whose markers are untouched must give bit-identical
values, and a frame whose needed marker is missing or degenerate must be NaN for exactly
the joints that need it (``angles.SEED_MARKERS``).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import TESTS_DATA

import gaitangles
from gaitangles.angles import JOINT_OUTPUTS
from gaitangles.cli import main
from gaitangles.errors import GapWarning
from gaitangles.pipeline import compute_angles

ezc3d = pytest.importorskip("ezc3d")

#: Which seed outputs need each segment (seed equations (19)-(39)).
NEEDS = {
    "LKNE": {"LHipAngles", "LKneeAngles"},
    "LFEO": {"LHipAngles", "LKneeAngles", "LAnkleAngles"},
    "LFEP": {"LHipAngles", "LKneeAngles"},
    "PELO": {"LHipAngles", "RHipAngles"},
    "RANK": {"RKneeAngles", "RAnkleAngles"},
}


@pytest.fixture(scope="module")
def base() -> tuple[gaitangles.Trial, dict[str, np.ndarray]]:
    t = gaitangles.read_trial(gaitangles.example_path())
    return t, compute_angles(t, "seed")


def _with(trial: gaitangles.Trial, label: str, rows: np.ndarray, value=np.nan) -> gaitangles.Trial:  # type: ignore[no-untyped-def]
    markers = {k: np.array(v) for k, v in trial.markers.items()}
    markers[label][rows] = value
    return trial.with_changes(markers=markers)


def _check(base_angles: dict, got: dict, affected: set[str], rows: np.ndarray) -> None:
    n = next(iter(base_angles.values())).shape[0]
    hit = np.zeros(n, bool)
    hit[rows] = True
    for k in JOINT_OUTPUTS:
        b, g = base_angles[k], got[k]
        expect_nan = np.isnan(b).any(axis=1) | (hit if k in affected else False)
        assert np.array_equal(np.isnan(g).any(axis=1), expect_nan), k
        assert np.isnan(g[expect_nan]).all(), k  # all three components
        np.testing.assert_array_equal(g[~expect_nan], b[~expect_nan], err_msg=k)


def test_marker_missing_for_all_frames(base) -> None:
    t, a = base
    rows = np.arange(t.n_frames)
    _check(a, compute_angles(_with(t, "LKNE", rows)), NEEDS["LKNE"], rows)


@pytest.mark.parametrize("where", ["first", "last"])
def test_marker_missing_first_or_last_frames(base, where: str) -> None:
    t, a = base
    rows = np.arange(25) if where == "first" else np.arange(t.n_frames - 25, t.n_frames)
    _check(a, compute_angles(_with(t, "LFEO", rows)), NEEDS["LFEO"], rows)


def test_many_short_gaps(base, rng: np.random.Generator) -> None:
    t, a = base
    starts = rng.choice(t.n_frames - 3, size=40, replace=False)
    rows = np.unique(np.concatenate([s + np.arange(rng.integers(1, 4)) for s in starts]))
    _check(a, compute_angles(_with(t, "PELO", rows)), NEEDS["PELO"], rows)


def test_coincident_markers_are_nan(base) -> None:
    """LFEP on LFEO: the femur has no z axis in those frames."""
    t, a = base
    rows = np.arange(5, 10)
    markers = {k: np.array(v) for k, v in t.markers.items()}
    markers["LFEP"][rows] = markers["LFEO"][rows]
    _check(a, compute_angles(t.with_changes(markers=markers)), NEEDS["LFEP"], rows)


def test_collinear_markers_are_nan(base) -> None:
    """LKNE on the LFEO-LFEP line: the femur's y target is parallel to its z axis."""
    t, a = base
    rows = np.arange(20, 25)
    markers = {k: np.array(v) for k, v in t.markers.items()}
    o, p = markers["LFEO"][rows], markers["LFEP"][rows]
    markers["LKNE"][rows] = o + 0.25 * (p - o)
    _check(a, compute_angles(t.with_changes(markers=markers)), NEEDS["LKNE"], rows)


def test_one_frame_trial_cut_from_a_walk(base) -> None:
    t, a = base
    k = 100
    one = t.with_changes(
        markers={m: v[k : k + 1] for m, v in t.markers.items()},
        outputs={m: v[k : k + 1] for m, v in t.outputs.items()},
        n_frames=1,
        first_frame=t.first_frame + k,
    )
    got = compute_angles(one)
    for name in JOINT_OUTPUTS:
        np.testing.assert_array_equal(got[name], a[name][k : k + 1])


def test_real_one_frame_static_without_events() -> None:
    """BTK PiG_Calibration-FlatFoot-One: a 1-frame static, no events; seed vs Vicon."""
    t = gaitangles.read_trial(TESTS_DATA / "PiG_Calibration-FlatFoot-One.c3d")
    assert t.n_frames == 1 and t.events == ()
    got = compute_angles(t)
    for name in JOINT_OUTPUTS:
        # float-format Nexus file: self-consistency 4e-5 deg (SOURCES.md section 3)
        np.testing.assert_allclose(got[name], t.outputs[name], atol=1e-4, rtol=0, err_msg=name)
    out = io_run(["angles", str(TESTS_DATA / "PiG_Calibration-FlatFoot-One.c3d")])
    assert out[0] == 0 and len(out[1].strip().splitlines()) == 2  # header + 1 frame


def io_run(argv: list[str]) -> tuple[int, str]:
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(argv)
    return rc, buf.getvalue()


def test_trial_in_metres_gives_the_same_angles(base, tmp_path: Path) -> None:
    t, a = base
    from c3d_builders import write_in_metres

    path = write_in_metres(gaitangles.example_path(), tmp_path / "metres.c3d")
    tm = gaitangles.read_trial(path)
    assert tm.point_units == "m"
    got = compute_angles(tm)
    for name in JOINT_OUTPUTS:
        # markers differ by float32 rounding of metres (<= 2.5e-4 mm) over segment
        # lengths >= ~40 mm: below 1e-3 deg
        np.testing.assert_allclose(got[name], a[name], atol=1e-3, rtol=0, err_msg=name)


def test_cli_warns_about_frames_without_a_value(
    base, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    t, _ = base
    gappy = _with(t, "RANK", np.arange(10, 30))
    import gaitangles.io  # the library's analyse() reads the input

    monkeypatch.setattr(gaitangles.io, "read_trial", lambda *a, **k: gappy)
    assert main(["angles", "--example"]) == 0
    err = capsys.readouterr().err
    assert "gaitangles: warning:" in err
    assert "RKneeAngles 20/337" in err and "RAnkleAngles 20/337" in err
    assert "LKneeAngles" not in err


def test_library_reports_truncation_as_a_warning(tmp_path: Path) -> None:
    with pytest.warns(gaitangles.errors.GaitAnglesWarning, match="complete frames"):
        gaitangles.read_trial(_truncated_copy(tmp_path), allow_truncated=True)
    assert issubclass(GapWarning, gaitangles.errors.GaitAnglesWarning)


# ----------------------------------------------------------------------------- never lose work
SUFFIXES = [".csv", ".parquet", ".c3d"]


def _truncated_copy(tmp_path: Path) -> Path:
    raw = gaitangles.example_path().read_bytes()
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(raw[: len(raw) - 5000])
    return cut


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_existing_output_untouched_when_input_is_bad(tmp_path: Path, suffix: str) -> None:
    out = tmp_path / f"out{suffix}"
    out.write_bytes(b"previous results")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rc = main(["angles", str(_truncated_copy(tmp_path)), "-o", str(out), "--prefix", "ga"])
    assert rc == 1
    assert out.read_bytes() == b"previous results"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.c3d", f"out{suffix}"]


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_existing_output_untouched_when_writing_fails(
    tmp_path: Path, suffix: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The rename is the last step: a failure just before it leaves the old file and no
    temporary file behind."""
    out = tmp_path / f"out{suffix}"
    out.write_bytes(b"previous results")

    def fail(src: object, dst: object) -> None:
        assert Path(str(src)).stat().st_size > 0  # the new file was complete
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", fail)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rc = main(["angles", "--example", "-o", str(out), "--prefix", "ga"])
    assert rc == 1
    assert out.read_bytes() == b"previous results"
    assert [p.name for p in tmp_path.iterdir()] == [f"out{suffix}"]


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_output_replaced_when_run_succeeds(tmp_path: Path, suffix: str) -> None:
    out = tmp_path / f"out{suffix}"
    out.write_bytes(b"previous results")
    assert main(["angles", "--example", "-o", str(out), "--prefix", "ga"]) == 0
    assert out.read_bytes() != b"previous results"
    assert [p.name for p in tmp_path.iterdir()] == [f"out{suffix}"]
    if suffix == ".c3d":
        assert "gaLKneeAngles" in gaitangles.read_trial(out).outputs


def test_interrupt_while_writing_leaves_no_partial_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import gaitangles.io.writers as writers

    out = tmp_path / "out.csv"
    out.write_text("previous results")
    real = writers.table_to_csv_text

    def interrupted(columns):  # type: ignore[no-untyped-def]
        real(columns)
        raise KeyboardInterrupt

    monkeypatch.setattr(writers, "table_to_csv_text", interrupted)
    assert main(["angles", "--example", "-o", str(out)]) == 130
    assert out.read_text() == "previous results"
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]


def test_broken_pipe_is_quiet(capsys: pytest.CaptureFixture[str], monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """``gaitangles angles --example | head``: the reader closing the pipe is not an error."""
    import gaitangles.commands._output as output

    def closed(*a: object, **k: object) -> None:
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(output, "write_table", closed)
    assert main(["angles", "--example"]) == 0
    assert capsys.readouterr().err == ""


def test_broken_pipe_real_pipe() -> None:
    """The real thing: a child process whose stdout is closed after a few bytes."""
    import subprocess
    import sys

    code = "import sys; from gaitangles.cli import main; sys.exit(main(['angles', '--example']))"
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.read(100)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert proc.wait() == 0
    assert "Error" not in err and "Traceback" not in err, err


def test_cli_allow_truncated_uses_complete_frames_and_reports(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cut = _truncated_copy(tmp_path)
    assert main(["angles", str(cut)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "truncated C3D" in err and "--allow-truncated" in err
    out = tmp_path / "out.csv"
    assert main(["angles", str(cut), "--allow-truncated", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "complete frames of 337 declared" in err
    n_rows = len(out.read_text().strip().splitlines()) - 1
    assert 0 < n_rows < 337
