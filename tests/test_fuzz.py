"""Seeded mutation fuzzing of the readers (the engine is ``scripts/fuzz.py``).

Every mutated real file must end in a valid result (exit 0) or the clean one-line exit-1
message, within 5 s, without killing the interpreter: each case runs in a worker
subprocess, so a segfault or hang in ezc3d is seen as ``crash`` / ``hang`` and fails here.
CI runs a few hundred cases; ``python scripts/fuzz.py --cases 10000`` is the long run
(figures in docs/reliability.md).
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
from conftest import REPO, TESTS_DATA

import gaitangles
from gaitangles.errors import InvalidFileError, TruncatedFileError
from gaitangles.io.c3d import check_c3d_layout, parameter_lookup

ezc3d = pytest.importorskip("ezc3d")


def _load_fuzz():
    spec = importlib.util.spec_from_file_location("gaitangles_fuzz", REPO / "scripts" / "fuzz.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["gaitangles_fuzz"] = mod
    spec.loader.exec_module(mod)
    return mod


fuzz = _load_fuzz()

CI_CASES = 400


@pytest.fixture(scope="module")
def results() -> list[dict[str, object]]:
    for name in fuzz.C3D_FILES + fuzz.CSV_FILES:
        if not (TESTS_DATA / name).exists():
            pytest.skip(f"tests/data/{name} absent")
    return fuzz.run_fuzz(CI_CASES, seed=20261212)


def test_every_case_ends_cleanly(results: list[dict[str, object]]) -> None:
    bad = [r for r in results if r["outcome"] not in fuzz.GOOD_OUTCOMES]
    assert not bad, "\n".join(
        f"{r['kind']} {r['source']} ({r['mutation']}): {r['outcome']}: {r['message']}"
        for r in bad[:10]
    )
    assert len(results) == CI_CASES


def test_every_mutation_kind_is_exercised(results: list[dict[str, object]]) -> None:
    kinds = Counter(str(r["kind"]) for r in results)
    expected = set(fuzz.c3d_mutations()) | set(fuzz.csv_mutations())
    assert set(kinds) == expected, expected - set(kinds)
    # truncations are always refused with the reader's message, naming the file
    cuts = [r for r in results if r["kind"] == "truncate_block"]
    assert cuts and all(r["outcome"] == "error" for r in cuts)
    assert all("case" in str(r["message"]) and "truncated" in str(r["message"]) for r in cuts)


def test_truncation_at_every_block_boundary_is_an_error(tmp_path: Path) -> None:
    """Cut at each 512-byte boundary of a small real file: always the truncated message."""
    src = TESTS_DATA / "gait-pig.c3d"
    raw = src.read_bytes()
    for k in range(1, len(raw) // 512):
        cut = tmp_path / f"cut{k}.c3d"
        cut.write_bytes(raw[: k * 512])
        with pytest.raises(TruncatedFileError, match="truncated"):
            gaitangles.read_trial(cut)


def _cut_inside_the_data(tmp_path: Path) -> Path:
    """PiG_Motion3_FF.c3d (293 frames) cut after 50 frames and 7 bytes of the 51st."""
    src = TESTS_DATA / "PiG_Motion3_FF.c3d"
    layout = check_c3d_layout(src)
    assert layout.n_frames == 293
    cut = tmp_path / "cut.c3d"
    keep = (layout.data_start_block - 1) * 512 + 50 * layout.frame_bytes
    cut.write_bytes(src.read_bytes()[:keep] + b"\x00" * 7)
    return cut


def test_a_file_cut_inside_its_data_is_refused(tmp_path: Path) -> None:
    """gaitangles refuses it, or with allow_truncated reads its complete frames, warning."""
    cut = _cut_inside_the_data(tmp_path)
    with pytest.raises(TruncatedFileError, match=r"293 frames declared but only 50 complete"):
        gaitangles.read_trial(cut)
    with pytest.warns(gaitangles.errors.GaitAnglesWarning, match="50 complete frames of 293"):
        t = gaitangles.read_trial(cut, allow_truncated=True)
    assert t.n_frames == 50


@pytest.mark.ezc3d_bug
def test_ezc3d_reads_a_truncated_file_silently(tmp_path: Path) -> None:
    """Why gaitangles checks the length itself: ezc3d returns a file cut inside its data
    as if complete."""
    cut = _cut_inside_the_data(tmp_path)
    ez = ezc3d.c3d(str(cut), extract_forceplat_data=False)  # no error, no warning
    # ezc3d rewrites its own header and POINT:FRAMES to the frames it found, so the object
    # looks like a complete 50-frame trial: nothing says 243 frames were lost
    assert ez["data"]["points"].shape[2] == 50
    assert ez["header"]["points"]["last_frame"] - ez["header"]["points"]["first_frame"] == 49
    assert int(ez["parameters"]["POINT"]["FRAMES"]["value"][0]) == 50


def _without_analog_scale(tmp_path: Path) -> Path:
    src = TESTS_DATA / "PiG_Motion3_FF.c3d"
    raw = bytearray(src.read_bytes())
    rec = parameter_lookup(check_c3d_layout(src).records)["ANALOG"]["SCALE"]
    raw[(raw[0] - 1) * 512 + rec.pos + 2] = ord("Q")  # rename ANALOG:SCALE -> QCALE
    bad = tmp_path / "noscale.c3d"
    bad.write_bytes(bytes(raw))
    return bad


def test_missing_analog_scale_is_a_clean_error(tmp_path: Path) -> None:
    bad = _without_analog_scale(tmp_path)
    with pytest.raises(InvalidFileError, match="ANALOG:SCALE holds 0 values"):
        gaitangles.read_trial(bad)


@pytest.mark.ezc3d_bug
@pytest.mark.skipif(ezc3d.__version__ != "1.7.2", reason="crash seen with ezc3d 1.7.2")
def test_ezc3d_segfaults_without_analog_scale(tmp_path: Path) -> None:
    """Why gaitangles checks before calling ezc3d: ezc3d 1.7.2 kills the interpreter."""
    bad = _without_analog_scale(tmp_path)
    code = f"import ezc3d; ezc3d.c3d({str(bad)!r}, extract_forceplat_data=False)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=60)
    assert proc.returncode < 0  # killed by a signal (SIGSEGV)


def test_worker_reports_crash_and_hang(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The harness itself: a worker that dies or stalls is reported, not waited on."""
    pool = fuzz.WorkerPool("gaitangles")
    try:
        bad = _without_analog_scale(tmp_path)
        assert pool.run(bad)["outcome"] == "error"
        assert pool.proc is not None
        pool.proc.kill()  # as a segfault would
        pool.proc.wait()
        # a dead worker is restarted for the next case
        assert pool.run(TESTS_DATA / "gait-pig.c3d")["outcome"] in fuzz.GOOD_OUTCOMES
        fifo = tmp_path / "stall.c3d"
        import os

        os.mkfifo(fifo)  # opening it blocks forever: a hang
        res = pool.run(fifo, timeout=1.0)
        assert res["outcome"] == "hang"
    finally:
        pool.close()


def test_new_mutation_kinds_and_outcomes_are_checked(tmp_path: Path) -> None:
    """The harness's own oracles: an exit-0 result unlike the intact file's is
    ``differs``, readers that disagree are ``disagree``; both are failures."""
    assert {"param_type", "param_ndim", "disagree", "duplicate_label"} <= set(
        fuzz.c3d_mutations())
    assert "differs" not in fuzz.GOOD_OUTCOMES and "disagree" not in fuzz.GOOD_OUTCOMES
    assert fuzz.compares_to_intact("disagree", "header points +1") is True
    assert fuzz.compares_to_intact("labels_odd", "3 odd bytes") == "trial"
    assert fuzz.compares_to_intact("data_flip", "data bytes 1") is False
    src = TESTS_DATA / "PiG_Motion3_FF.c3d"
    ref = fuzz._read_quietly(str(src))
    assert fuzz._same_samples(ref, ref) is None
    shifted = ref.with_changes(first_frame=ref.first_frame + 1)
    assert fuzz._same_samples(shifted, ref) == f"first_frame {ref.first_frame + 1}"
    assert fuzz._readers_agree(str(src)) is None
    # a file the fast reader reads and ezc3d decodes differently is a disagreement: here
    # the checks cannot be bypassed, so check the comparison on a trial pair directly
    moved = dict(ref.markers)
    moved["LASI"] = moved["LASI"] + 1.0
    assert fuzz._same_samples(ref.with_changes(markers=moved), ref) == "markers LASI"
