"""``batch --kinetics``: the ``kinetics/`` table of the dataset against ``gaitangles kinetics``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_file

from gaitangles.cli import main
from gaitangles.kinetics import kinetic_columns


def test_batch_kinetics_table(tmp_path: Path) -> None:
    import pandas as pd

    from gaitangles.batch import DatasetMismatchError, run_batch

    small = shared_file("gaitalytics/test_small.c3d")
    flat = shared_file("BTKData/PiG/PiG_Motion-FlatFoot-Full.c3d")
    bare = shared_file("pyCGM/ROM/Sample_Static.csv")  # a Nexus CSV: no force plates
    src = tmp_path / "in"
    src.mkdir()
    for f in (small, flat, bare):
        (src / f.name).symlink_to(f)
    out = tmp_path / "ds"
    result = run_batch([src], out, workers=1, kinetics=True)
    assert {o.status for o in result.outcomes} == {"ok"}
    no_plates = next(o for o in result.outcomes if o.trial == bare.name)
    assert any("no kinetics rows" in w and "no force plates" in w for w in no_plates.warnings)
    table = pd.read_parquet(out / "kinetics")
    assert list(table.columns) == ["trial", "frame", "time", *kinetic_columns()]
    assert set(table["trial"]) == {small.name, flat.name}
    frames = pd.read_parquet(out / "frames")
    assert bare.name in set(frames["trial"])  # its angles are kept
    # the oracle: `gaitangles kinetics` of each trial, cell for cell
    for f in (small, flat):
        ref_path = tmp_path / f"{f.stem}.parquet"
        assert main(["kinetics", str(f), "-o", str(ref_path)]) == 0
        ref = pd.read_parquet(ref_path)
        rows = table[table["trial"] == f.name].reset_index(drop=True)
        assert len(rows) == len(ref) > 300
        for col in ref.columns:
            a = rows[col].to_numpy(dtype=float)
            b = ref[col].to_numpy(dtype=float)
            np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=col)
            # the same computation, but not always the same bits across processes: the
            # GCV search stops within its tolerance (1e-6 relative in p, GCVSPL's), and a
            # last-bit difference in GCV (numpy's reductions round by the buffers' memory
            # alignment; BLAS threads) can stop it at another point of that width, which
            # moves the outputs by up to ~1e-6 of their range; any other computation is
            # far off
            span = float(np.nanmax(b) - np.nanmin(b)) if np.isfinite(b).any() else 0.0
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-6 * span + 1e-12,
                                       equal_nan=True, err_msg=col)
    # resuming skips every trial; a dataset made without kinetics is refused
    again = run_batch([src], out, workers=1, kinetics=True)
    assert again.skipped == 3
    plain = tmp_path / "plain"
    run_batch([small], plain, workers=1)
    with pytest.raises(DatasetMismatchError, match="kinetics=True"):
        run_batch([small], plain, workers=1, kinetics=True)


def test_batch_kinetics_cli(tmp_path: Path) -> None:
    import pandas as pd

    small = shared_file("gaitalytics/test_small.c3d")
    p = subprocess.run([sys.executable, "-m", "gaitangles", "batch", str(small), "-o",
                        str(tmp_path / "cli"), "--kinetics", "--no-progress", "--workers", "1"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    kin = pd.read_parquet(tmp_path / "cli" / "kinetics")
    assert len(kin) == 337 and np.isfinite(kin["LKneeMomentX"]).sum() > 100
    # a killed run's leftovers are cleaned: a kinetics part without its frames part goes
    from gaitangles.batch import done_trials

    orphan = tmp_path / "cli" / "kinetics" / "part-0000000000000000.parquet"
    orphan.write_bytes(b"x")
    done_trials(tmp_path / "cli", "seed", False, kinetics=True)
    assert not orphan.exists()
