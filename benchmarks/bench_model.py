"""Speed of the Plug-in Gait dynamic model (physical markers -> virtual markers -> angles).

Run from the repository root::

    pip install pycgm          # optional: the pyCGM 1.0 baseline (module pyCGM_Single)
    python benchmarks/bench_model.py [--shared ../shared/data]

It tiles pyCGM's Test_Files/Movement_trial (323 frames, 120 Hz, Nexus 2.6.1) to 1e3 and
1e5 frames and prints frames/s of

* ``virtual_markers`` (the model alone, pure function on arrays),
* ``apply_model`` + ``compute_angles(..., "nexus")`` (model and the 30 angle outputs),

and, when pyCGM 1.0 imports, its ``calcAngles`` on the same 323 frames in the same
process (static calibration excluded on both sides), with the ratio.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
VIRTUAL = tuple(f"{s}{k}" for s in ("PEL", "LFE", "RFE", "LTI", "RTI", "LFO", "RFO", "LTO", "RTO")
                for k in "OALP")


def _best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def _tile(trial, n: int):
    reps = -(-n // trial.n_frames)
    markers = {k: np.tile(v, (reps, 1))[:n] for k, v in trial.markers.items()}
    return trial.with_changes(markers=markers, n_frames=n, outputs={}, output_types={})


def _pycgm(static_path: Path, dynamic_path: Path, vsk_path: Path, repeat: int):
    try:
        from pyCGM_Single import pycgmCalc, pycgmIO, pycgmStatic
    except ImportError as exc:
        return None, f"pyCGM 1.0 not importable ({exc}); pip install pycgm"
    try:
        import contextlib
        import io

        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            motion = pycgmIO.loadData(str(dynamic_path))
            static = pycgmIO.loadData(str(static_path))
            vsk = pycgmIO.loadVSK(str(vsk_path), dict=False)
            cal = pycgmStatic.getStatic(static, vsk, flat_foot=False)
            t = _best(lambda: pycgmCalc.calcAngles(motion, vsk=cal, splitAnglesAxis=False,
                                                   formatData=False), repeat)
        return len(motion) / t, None
    except Exception as exc:  # report, do not fail the benchmark
        return None, f"pyCGM 1.0 failed: {type(exc).__name__}: {exc}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", type=Path, default=REPO.parent / "shared" / "data")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)

    import gaitangles as ga
    from gaitangles.pipeline import compute_angles
    from gaitangles.plugin_gait import apply_model, calibrate_with_sources, virtual_markers

    base = args.shared / "pyCGM" / "Test_Files"
    static_p, dyn_p = base / "Static_trial.c3d", base / "Movement_trial.c3d"
    vsk_p = base / "Test.vsk"
    if not dyn_p.exists():
        print(f"{dyn_p} not found; pass --shared", file=sys.stderr)
        return 1
    static, dynamic = ga.read_trial(static_p), ga.read_trial(dyn_p)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        subject = calibrate_with_sources(cli={"MarkerDiameter": 14.0}, static=static,
                                         dynamic=dynamic)
    bare = dynamic.without(VIRTUAL, outputs=True)
    print(f"trial: {dyn_p.name}, {dynamic.n_frames} frames, tiled; best of {args.repeat}")
    ours: dict[int, float] = {}
    for n in (dynamic.n_frames, 1_000, 100_000):
        t = _tile(bare, n)
        tm = _best(lambda t=t: virtual_markers(t.markers, subject), args.repeat)
        ta = _best(lambda t=t: compute_angles(apply_model(t, subject), "nexus"), args.repeat)
        ours[n] = n / ta
        print(f"  {n:>7} frames: virtual_markers {n / tm:12,.0f} frames/s; "
              f"model + 30 angles {n / ta:12,.0f} frames/s")
    rate, why = _pycgm(static_p, dyn_p, vsk_p, max(1, args.repeat - 1))
    if rate is None:
        print(f"  baseline: {why}")
    else:
        print(f"  pyCGM 1.0 calcAngles (same trial, {dynamic.n_frames} frames): "
              f"{rate:,.0f} frames/s")
        for n, r in ours.items():
            print(f"  ratio model + 30 angles at {n} frames / pyCGM 1.0: {r / rate:,.0f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
