"""Batch splits a long trial into frame ranges: rows equal the unsplit computation.

Oracles: the unsplit batch of the same files and the single-trial pipeline
(``read_trial`` + ``compute_angles`` + ``angle_table``), compared for exact equality
(NaN where NaN); resume, errors.csv and duplicates checked against the rules the
unsplit batch keeps (``tests/test_batch.py``).
"""

from __future__ import annotations

import json
import os
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED_DATA

from gaitangles.angles import ANGLE_COLUMNS
from gaitangles.batch import META_RANGE, plan_chunks, run_batch
from gaitangles.errors import BadPartWarning
from gaitangles.io import read_trial
from gaitangles.io.c3d_range import piece_bounds, read_c3d_piece
from gaitangles.pipeline import angle_table, compute_angles

pd = pytest.importorskip("pandas")
pq = pytest.importorskip("pyarrow.parquet")

#: Frames of the tiled trial: several of the angle kernel's 4096-frame blocks, so that
#: range bounds fall inside blocks.
N_TILED = 10_000


def _tile(src: Path, dst: Path, n_frames: int) -> Path:
    """The real trial ``src`` tiled to ``n_frames`` (every point, gaps kept; ezc3d)."""
    import ezc3d

    c = ezc3d.c3d(str(src))
    labels = list(c["parameters"]["POINT"]["LABELS"]["value"])
    pts = np.asarray(c["data"]["points"])
    reps = -(-n_frames // pts.shape[2])
    data = np.tile(pts, (1, 1, reps))[:, :, :n_frames].copy()
    data[3] = np.where(np.isnan(data[0]), -1.0, 0.0)
    out = ezc3d.c3d()
    out["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    out["parameters"]["POINT"]["LABELS"]["value"] = labels
    out["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    out["data"]["points"] = data
    out.write(str(dst))
    return dst


@pytest.fixture(scope="module")
def tiled(tmp_path_factory: pytest.TempPathFactory) -> Path:
    import gaitangles

    d = tmp_path_factory.mktemp("tiled")
    return _tile(gaitangles.example_path(), d / "long.c3d", N_TILED)


def _frames(out: Path) -> pd.DataFrame:
    df = pd.read_parquet(out / "frames")
    return df.sort_values(["trial", "frame"]).reset_index(drop=True)


def _ranges(out: Path) -> list[dict[str, int]]:
    spans = []
    for part in sorted((out / "frames").glob("part-*.parquet")):
        meta = pq.read_metadata(part).metadata or {}
        if META_RANGE in meta:
            spans.append(json.loads(meta[META_RANGE]))
    return sorted(spans, key=lambda r: r["start"])


def test_piece_bounds_tile_the_frames() -> None:
    for n, k in [(10, 3), (1, 4), (0, 2), (10_000, 7)]:
        spans = [piece_bounds(n, i, k) for i in range(k)]
        assert spans[0][0] == 0 and spans[-1][1] == n
        assert all(a[1] == b[0] for a, b in zip(spans, spans[1:], strict=False))
    with pytest.raises(ValueError, match="piece"):
        piece_bounds(10, 3, 3)


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))


def _check_pieces(path: Path, k: int) -> None:
    whole = read_trial(path, engine="fast")
    got: dict[str, list[np.ndarray]] = {}
    for i in range(k):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the file's own warnings, as the full read
            part, start, total = read_c3d_piece(path, i, k)
        assert total == whole.n_frames
        assert (start, start + part.n_frames) == piece_bounds(total, i, k)
        assert part.first_frame == whole.first_frame + start
        assert part.events == whole.events and part.subject == whole.subject
        assert set(part.markers) == set(whole.markers)
        for m, arr in part.markers.items():
            got.setdefault(m, []).append(arr)
        for m, arr in part.outputs.items():
            assert _same(arr, whole.outputs[m][start: start + part.n_frames]), (path, m)
    for m, arrs in got.items():
        assert _same(np.concatenate(arrs), whole.markers[m]), (path, m)


def test_read_c3d_piece_equals_the_whole_read_sliced(tiled: Path) -> None:
    for k in (1, 3, 7):
        _check_pieces(tiled, k)


@pytest.mark.reference
def test_read_c3d_piece_on_every_real_c3d() -> None:
    """Every C3D of ../shared/data: float and integer storage, every processor type."""
    files = sorted(SHARED_DATA.rglob("*.c3d")) if SHARED_DATA.is_dir() else []
    if not files:
        pytest.skip("../shared/data is absent on this machine")
    checked = 0
    for path in files:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                read_trial(path, engine="fast")
        except Exception:  # noqa: BLE001 - a file the fast reader refuses: not a case here
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _check_pieces(path, 3)
        checked += 1
    assert checked >= 30


def _oracle(path: Path, name: str) -> pd.DataFrame:
    trial = read_trial(path)
    table = angle_table(trial, compute_angles(trial, "seed"))
    df = pd.DataFrame({k: table[k] for k in ["frame", "time", *ANGLE_COLUMNS]})
    df.insert(0, "trial", name)
    return df


def test_split_trial_rows_equal_the_unsplit_computation(tiled: Path, tmp_path: Path,
                                                        example_c3d: Path) -> None:
    src = tmp_path / "in"
    src.mkdir()
    shutil.copy(tiled, src / "long.c3d")
    shutil.copy(example_c3d, src / "short.c3d")
    size = (src / "long.c3d").stat().st_size
    split = run_batch([src], tmp_path / "split", workers=2, piece_bytes=size // 4 + 1)
    whole = run_batch([src], tmp_path / "whole", workers=2, piece_bytes=10 * size)
    assert [r["start"] for r in _ranges(tmp_path / "split")] == [
        piece_bounds(N_TILED, i, 4)[0] for i in range(4)]
    assert _ranges(tmp_path / "whole") == []
    a, b = _frames(tmp_path / "split"), _frames(tmp_path / "whole")
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    oracle = _oracle(src / "long.c3d", "long.c3d")
    pd.testing.assert_frame_equal(a[a.trial == "long.c3d"].reset_index(drop=True), oracle,
                                  check_exact=True)
    assert not a.duplicated(["trial", "frame"]).any()
    ta = pd.read_parquet(tmp_path / "split" / "trials").sort_values("trial")
    tb = pd.read_parquet(tmp_path / "whole" / "trials").sort_values("trial")
    pd.testing.assert_frame_equal(ta.reset_index(drop=True), tb.reset_index(drop=True))
    oa = {o.trial: o for o in split.outcomes}
    ob = {o.trial: o for o in whole.outcomes}
    assert oa == ob  # n_frames, n_gap_frames, warnings: one outcome per trial


@pytest.mark.parametrize("option", ["cycles", "gait_params", "filter_spec", "fill_gaps",
                                    "nexus"])
def test_options_needing_neighbouring_frames_keep_the_trial_whole(
        tiled: Path, tmp_path: Path, option: str) -> None:
    """Cycles, gait parameters, filters, gap filling (and the nexus definition) need
    the whole trial: it is computed unsplit, its rows equal those without splitting."""
    src = tmp_path / "in"
    src.mkdir()
    shutil.copy(tiled, src / "long.c3d")
    size = (src / "long.c3d").stat().st_size
    kw: dict[str, object] = {"cycles": {"cycles": True}, "gait_params": {"gait_params": True},
                             "filter_spec": {"filter_spec": "butterworth:6"},
                             "fill_gaps": {"fill_gaps": 10},
                             "nexus": {"definition": "nexus"}}[option]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # filling / cycles warnings about the tiled trial
        small = run_batch([src], tmp_path / "a", workers=2, piece_bytes=size // 3, **kw)
        big = run_batch([src], tmp_path / "b", workers=2, piece_bytes=10 * size, **kw)
    assert small.outcomes == big.outcomes
    assert _ranges(tmp_path / "a") == []
    assert len(list((tmp_path / "a" / "frames").glob("part-*.parquet"))) == 1
    pd.testing.assert_frame_equal(_frames(tmp_path / "a"), _frames(tmp_path / "b"),
                                  check_exact=True)


def test_plan_chunks_splits_only_large_c3d(tmp_path: Path) -> None:
    files = []
    for name, size in [("big.c3d", 10_000_000), ("big.csv", 10_000_000), ("s.c3d", 1000)]:
        p = tmp_path / name
        with open(p, "wb") as fh:
            fh.truncate(size)
        files.append((p, name))
    chunks = plan_chunks(files, 2, split=True, piece_bytes=3_000_000)
    pieces = [c.piece for c in chunks if hasattr(c, "piece")]
    assert sorted(pieces) == [(i, 4) for i in range(4)]
    flat = [n for c in chunks for _, n in c]
    assert sorted(flat) == ["big.c3d"] * 4 + ["big.csv", "s.c3d"]
    assert not any(hasattr(c, "piece") for c in plan_chunks(files, 2, piece_bytes=3_000_000))


def _piece_of(part: Path) -> tuple[str, int | None]:
    """The trial a frames part holds and the first frame of its range (None: whole)."""
    meta = pq.read_metadata(part).metadata or {}
    (trial, *_) = json.loads(meta[b"gaitangles.trials"])
    span = json.loads(meta[META_RANGE]) if META_RANGE in meta else None
    return trial, None if span is None else span["start"]


def _split_archive(tmp_path: Path, tiled: Path, example_c3d: Path) -> Path:
    src = tmp_path / "in"
    src.mkdir()
    shutil.copy(tiled, src / "long.c3d")
    shutil.copy(tiled, src / "long2.c3d")
    shutil.copy(example_c3d, src / "short.c3d")
    raw = tiled.read_bytes()
    (src / "cut.c3d").write_bytes(raw[: len(raw) * 2 // 3])  # truncated: every piece fails
    return src


def test_split_resume_errors_and_no_duplicates(tiled: Path, tmp_path: Path,
                                               example_c3d: Path) -> None:
    src = _split_archive(tmp_path, tiled, example_c3d)
    out = tmp_path / "ds"
    piece = tiled.stat().st_size // 4 + 1  # 4 pieces of 2500 frames
    first = run_batch([src], out, workers=2, piece_bytes=piece)
    # one outcome and one errors.csv row per trial, however many pieces
    assert sorted(o.trial for o in first.outcomes) == ["cut.c3d", "long.c3d", "long2.c3d",
                                                       "short.c3d"]
    (fail,) = first.failed
    assert fail.trial == "cut.c3d" and fail.error_type == "TruncatedFileError"
    errors = (out / "errors.csv").read_text().splitlines()
    assert len(errors) == 2 and "cut.c3d" in errors[1]
    assert not list((out / "frames").glob(".*"))  # no staged piece of the failed trial left
    reference = _frames(out)
    assert len(reference) == 2 * N_TILED + read_trial(example_c3d).n_frames
    # a run stopped while committing long.c3d's pieces: one of its frames parts is missing
    (lost,) = [p for p in (out / "frames").glob("part-*.parquet") if _piece_of(p) == (
        "long.c3d", 0)]
    lost.unlink()
    with pytest.warns(BadPartWarning, match="long.c3d, whose parts cover 7500 of its 10000"):
        again = run_batch([src], out, workers=2, piece_bytes=piece)
    assert again.skipped == 2  # long2 and short
    assert sorted(o.trial for o in again.outcomes) == ["cut.c3d", "long.c3d"]
    assert len(list((out / "bad-parts" / "frames").glob("*.parquet"))) == 3
    pd.testing.assert_frame_equal(_frames(out), reference, check_exact=True)
    trials = pd.read_parquet(out / "trials")
    assert sorted(trials["trial"]) == ["long.c3d", "long2.c3d", "short.c3d"]
    assert trials.set_index("trial").loc["long.c3d", "frames"] == N_TILED
    # a copied piece (a duplicate range) sets the trial's pieces aside; it is redone once
    part = next(p for p in (out / "frames").glob("part-*.parquet")
                if _piece_of(p)[0] == "long2.c3d")
    shutil.copy(part, part.with_name("part-copy000000000000.parquet"))
    with pytest.warns(BadPartWarning, match="long2.c3d, whose parts cover 12500"):
        third = run_batch([src], out, workers=1, piece_bytes=piece)
    assert sorted(o.trial for o in third.outcomes) == ["cut.c3d", "long2.c3d"]
    pd.testing.assert_frame_equal(_frames(out), reference, check_exact=True)
    # a trial whole in one part and in pieces in others: the pieces go
    whole = tmp_path / "whole"
    run_batch([src / "long.c3d"], whole, workers=1, piece_bytes=10 * piece)
    (wpart,) = (whole / "frames").glob("part-*.parquet")
    shutil.copy(wpart, out / "frames" / "part-whole00000000000.parquet")
    with pytest.warns(BadPartWarning, match="which another part holds whole"):
        fourth = run_batch([src], out, workers=1, piece_bytes=piece)
    assert [o.trial for o in fourth.outcomes] == ["cut.c3d"]
    pd.testing.assert_frame_equal(_frames(out), reference, check_exact=True)


def test_a_worker_dying_on_a_piece_fails_its_trial_once(tiled: Path, tmp_path: Path,
                                                        example_c3d: Path) -> None:
    from gaitangles.batch import TEST_HOOK_ENV

    src = tmp_path / "in"
    src.mkdir()
    shutil.copy(tiled, src / "long@crash-SIGSEGV.c3d")
    shutil.copy(tiled, src / "long.c3d")
    shutil.copy(example_c3d, src / "short.c3d")
    piece = tiled.stat().st_size // 2
    os.environ[TEST_HOOK_ENV] = "1"
    try:
        res = run_batch([src], tmp_path / "ds", workers=2, piece_bytes=piece)
    finally:
        del os.environ[TEST_HOOK_ENV]
    (fail,) = res.failed
    assert fail.trial == "long@crash-SIGSEGV.c3d" and fail.error_type == "WorkerDiedError"
    df = _frames(tmp_path / "ds")
    assert sorted(df["trial"].unique()) == ["long.c3d", "short.c3d"]
    assert len(df[df.trial == "long.c3d"]) == N_TILED


@pytest.mark.slow
def test_dask_keeps_what_the_pool_keeps_with_split_trials(tiled: Path, tmp_path: Path,
                                                          example_c3d: Path) -> None:
    """--scheduler local with split trials: rows equal the pool's, one errors.csv row per
    failed trial, a re-run resumes (a lost piece redoes its trial), no duplicates."""
    pytest.importorskip("dask.distributed")
    src = _split_archive(tmp_path, tiled, example_c3d)
    piece = tiled.stat().st_size // 4 + 1
    pool = run_batch([src], tmp_path / "pool", workers=2, piece_bytes=piece)
    out = tmp_path / "dask"
    dask = run_batch([src], out, workers=2, piece_bytes=piece, scheduler="local")
    assert sorted(dask.outcomes, key=lambda o: o.trial) == sorted(pool.outcomes,
                                                                  key=lambda o: o.trial)
    assert (out / "errors.csv").read_text() == (tmp_path / "pool" / "errors.csv").read_text()
    reference = _frames(tmp_path / "pool")
    pd.testing.assert_frame_equal(_frames(out), reference, check_exact=True)
    lost = next(p for p in (out / "frames").glob("part-*.parquet")
                if _piece_of(p)[0] == "long.c3d")
    lost.unlink()
    with pytest.warns(BadPartWarning, match="long.c3d, whose parts cover"):
        again = run_batch([src], out, workers=2, piece_bytes=piece, scheduler="local")
    assert again.skipped == 2
    assert sorted(o.trial for o in again.outcomes) == ["cut.c3d", "long.c3d"]
    df = _frames(out)
    assert not df.duplicated(["trial", "frame"]).any()
    pd.testing.assert_frame_equal(df, reference, check_exact=True)


def test_join_pieces_all_or_none(tmp_path: Path) -> None:
    """A split trial's outcome: the sum of its pieces, or its first failure, whose
    staged parts (and those of the pieces that succeeded) are removed."""
    from gaitangles.batch import TrialOutcome, _join_pieces

    staged = []
    for i in range(3):
        tmp = tmp_path / f".part-{i}.parquet.1.tmp"
        tmp.write_bytes(b"x")
        staged.append((str(tmp), str(tmp_path / f"part-{i}.parquet")))
    ok = [TrialOutcome("t", "p", "ok", n_frames=10 + i, n_gap_frames=i,
                       warnings=("w", f"w{i % 2}")) for i in range(3)]
    (joined,), parts = _join_pieces([([o], [s]) for o, s in zip(ok, staged, strict=True)])
    assert (joined.n_frames, joined.n_gap_frames) == (33, 3)
    assert joined.warnings == ("w", "w0", "w1") and parts == staged
    bad = TrialOutcome("t", "p", "failed", error_type="WorkerDiedError", message="died")
    (out,), parts = _join_pieces([([ok[0]], [staged[0]]), ([bad], []),
                                  ([ok[2]], [staged[2]])])
    assert out == bad and parts == []
    assert not Path(staged[0][0]).exists() and not Path(staged[2][0]).exists()


def test_one_long_trial_starts_every_worker(tiled: Path, tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """An archive of one file that is split: the pool has every worker, not one."""
    import gaitangles.batch as batch

    sizes: list[int] = []
    init = batch._Pool.__init__

    def spy(self: object, n: int) -> None:
        sizes.append(n)
        init(self, n)  # type: ignore[arg-type]

    monkeypatch.setattr(batch._Pool, "__init__", spy)
    piece = tiled.stat().st_size // 4 + 1
    run_batch([tiled], tmp_path / "split", workers=2, piece_bytes=piece)
    run_batch([tiled], tmp_path / "whole", workers=2, piece_bytes=10 * piece)
    assert sizes == [2, 1]
