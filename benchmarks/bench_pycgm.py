"""pyCGM 1.0 (pip install pycgm) vs gaitangles on the same trial, same process.

    python benchmarks/bench_pycgm.py

The trial is pyCGM's own test trial (../shared/data/pyCGM/Test_Files: Movement_trial.c3d,
323 frames at 120 Hz, with its Static_trial.c3d and Test.vsk). Baseline (1.00x): pyCGM's
``calcAngles`` (its per-frame Python loop; full-body model, calibrated once beforehand,
not timed). Rows: gaitangles' 18 seed angles from the file's virtual markers, alone and
with the read (fast reader, and ezc3d). pyCGM computes more (upper body, axes), gaitangles
reuses Nexus's virtual markers: the comparison is of tools, not of equal work.
"""

from __future__ import annotations

import contextlib
import io
import warnings

import _synth
from _timing import best_of, row

from gaitangles.io.c3d import read_c3d
from gaitangles.io.c3d_fast import read_c3d_fast
from gaitangles.pipeline import compute_angles


def main() -> None:
    folder = _synth.REAL_DATA / "pyCGM" / "Test_Files"
    motion_path = folder / "Movement_trial.c3d"
    if not motion_path.exists():
        print(f"{motion_path} not found: ../shared/data is absent")
        return
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            from pyCGM_Single import pycgmCalc, pycgmIO, pycgmStatic
    except ImportError as exc:
        print(f"pyCGM 1.0 is not installed (pip install pycgm): {exc}")
        return
    with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
        warnings.simplefilter("ignore")
        motion = pycgmIO.loadData(str(motion_path))
        static = pycgmIO.loadData(str(folder / "Static_trial.c3d"))
        vsk = pycgmIO.loadVSK(str(folder / "Test.vsk"), dict=False)
        cal = pycgmStatic.getStatic(static, vsk, flat_foot=False)

    def pycgm() -> None:
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            pycgmCalc.calcAngles(motion, vsk=cal, splitAnglesAxis=False, formatData=False)

    n = len(motion)
    print(f"{motion_path.name}: {n} frames")
    base = best_of(pycgm, repeat=3)
    print(row("pyCGM 1.0 calcAngles (baseline)", base, n, base))
    trial = read_c3d_fast(motion_path, labels=_synth.SEED)
    t = best_of(lambda: compute_angles(trial), repeat=20)
    print(row("gaitangles 18 seed angles", t, n, base))
    t = best_of(lambda: compute_angles(read_c3d_fast(motion_path, labels=_synth.SEED)),
                repeat=20)
    print(row("gaitangles fast read + angles", t, n, base))
    t2 = best_of(lambda: compute_angles(read_c3d(motion_path)), repeat=5)
    print(row("gaitangles ezc3d read + angles", t2, n, base))
    print(f"pyCGM 1.0: {n / base:.0f} frames/s; gaitangles fast read + angles is "
          f"{base / t:.0f}x faster, with ezc3d {base / t2:.0f}x")


if __name__ == "__main__":
    main()
