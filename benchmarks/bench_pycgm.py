"""pyCGM 1.0 (pip install pycgm) vs gaitangles on the same trial, same process.

    python benchmarks/bench_pycgm.py [--no-kinetics] [--repeat 5]

pyCGM is a benchmark-only comparison: ``pip install pycgm`` into the environment you run
this from; it is not a dependency of gaitangles (not in pyproject.toml) and nothing else
imports it.

The trial is pyCGM's own test trial (../shared/data/pyCGM/Test_Files: Movement_trial.c3d,
323 frames at 120 Hz, with its Static_trial.c3d and Test.vsk; 4 force plates, 1080 Hz
analogs, and the CentreOfMass Nexus computed). Baseline (1.00x): pyCGM's
``calcAngles`` (its per-frame Python loop; full-body model, calibrated once beforehand,
not timed). Rows: gaitangles' 18 seed angles from the file's virtual markers, alone and
with the read (fast reader, and ezc3d). pyCGM computes more (upper body, axes), gaitangles
reuses Nexus's virtual markers: the comparison is of tools, not of equal work.

Kinetics (issue 12), baseline gaitangles' ``compute_kinetics`` (1.00x), the trial read
beforehand: the ground reactions of the 4 plates, the contacts, and Newton-Euler inverse
dynamics of foot, shank and thigh: ankle, knee and hip forces, moments and powers of both
legs, as Nexus computes them, from the leg bones Nexus stored. pyCGM's "kinetics"
(``pycgmCalc.calcKinetics`` = ``pycgmKinetics.getKinetics(joint_centres, body_mass)``) is
a whole-body centre of mass only: per frame in Python, 15 segments' centres of mass from
its joint centres and a table of Dempster's fractions, mass-weighted; no forces, no joint
moments or powers, no force plates (its docstring lists "Joint moments etc." as to do).
Timed alone (its input, the joint centres, from the ``calcAngles`` run above) and with
``calcAngles`` (the joint centres it needs). Nothing of ours overlaps (gaitangles computes
no whole-body centre of mass), so its values are compared with the CentreOfMass Nexus
stored in the same file. pyCGM 1.0's wheel does not ship the table ``getKinetics`` opens
(``segments.csv``: FileNotFoundError); the benchmark then writes pyCGM's own table (its
repository's ``pycgm/segments.csv``, 9 rows, values below) to a temporary folder and points
the module there.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
import warnings
from pathlib import Path
from typing import Any

import _synth
import numpy as np
from _timing import best_of, row
from bench_kinetics import interleaved

from gaitangles.io import read_trial
from gaitangles.io.c3d import read_c3d
from gaitangles.io.c3d_fast import read_c3d_fast
from gaitangles.pipeline import compute_angles

#: pyCGM's segment table (github.com/cadop/pyCGM, pycgm/segments.csv, MIT licence):
#: Dempster's centre of mass (fraction of the length from the distal end), mass (fraction
#: of body mass) and radii of gyration, as its getKinetics reads it. The pyCGM 1.0 wheel
#: omits the file.
PYCGM_SEGMENTS = """\
Segment,CoM (from distal end),Mass,Radius of Gyration X,Radius of Gyration Y,Radius of Gyration Z
Pelvis,0.5,0.142,0.31,0.31,0
Femur,0.567,0.1,0.329,0.329,0.149
Tibia,0.567,0.0465,0.255,0.249,0.124
Foot,0.5,0.0145,0.475,0.475,0
Humerus,0.564,0.028,0.322,0.322,0
Radius,0.57,0.016,0.303,0.303,0
Hand,0.5,0.006,0.223,0.223,0
Thorax,0.37,0.355,0.31,0.249,0.124
Head,0.506,0.081,0.495,0.495,0.495
"""


def quiet() -> contextlib.ExitStack:
    """pyCGM prints and warns as it goes: silence both."""
    stack = contextlib.ExitStack()
    stack.enter_context(warnings.catch_warnings())
    warnings.simplefilter("ignore")
    stack.enter_context(contextlib.redirect_stdout(io.StringIO()))
    return stack


def pycgm_kinetics(joint_centres: list[dict[str, Any]], body_mass: float,
                   tmp: Path) -> tuple[np.ndarray, str]:
    """pyCGM's whole-body centre of mass (n, 3) in mm, and how its table was found."""
    from pyCGM_Single import pycgmCalc, pycgmKinetics

    try:
        with quiet():
            return pycgmCalc.calcKinetics(joint_centres, body_mass), "as installed"
    except FileNotFoundError as exc:
        missing = Path(str(exc.filename)).name
    (tmp / "segments.csv").write_text(PYCGM_SEGMENTS)
    pycgmKinetics.__file__ = str(tmp / "pycgmKinetics.py")  # getKinetics opens dir/segments.csv
    with quiet():
        com = pycgmCalc.calcKinetics(joint_centres, body_mass)
    return com, (f"the wheel lacks {missing}: pyCGM's repository table supplied "
                 "(PYCGM_SEGMENTS)")


def kinetics(motion: Any, cal: dict[str, Any], motion_path: Path, repeat: int) -> None:
    """The kinetics rows (see the module docstring)."""
    from pyCGM_Single import pycgmCalc

    from gaitangles.kinetics import compute_kinetics

    trial = read_trial(motion_path, analogs=True)
    body_mass = float(cal["Bodymass"])
    n = trial.n_frames
    with quiet():
        _, jcs = pycgmCalc.calcAngles(motion, vsk=cal, splitAnglesAxis=False,
                                      formatData=False, returnjoints=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ours = compute_kinetics(trial)
    with tempfile.TemporaryDirectory() as tmp:
        com, how = pycgm_kinetics(jcs, body_mass, Path(tmp))

        def ours_kinetics() -> None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                compute_kinetics(trial)

        def both() -> None:
            with quiet():
                _, j = pycgmCalc.calcAngles(motion, vsk=cal, splitAnglesAxis=False,
                                            formatData=False, returnjoints=True)
            pycgm_kinetics(j, body_mass, Path(tmp))

        # timed in turn, best of each over the rounds, so that the load slows all alike
        best = interleaved({"ours": ours_kinetics,
                            "com": lambda: pycgm_kinetics(jcs, body_mass, Path(tmp)),
                            "all": both}, repeat)
    base = best["ours"]
    print(f"\nkinetics ({n} frames, body mass {body_mass:g} kg; pyCGM's and Nexus's "
          f"{trial.subject.get('Bodymass')} kg; best of {repeat} interleaved rounds)")
    print(row("gaitangles compute_kinetics (baseline)", base, n, base))
    print(row("pyCGM 1.0 calcKinetics (centre of mass)", best["com"], n, base))
    print(row("pyCGM 1.0 calcAngles + calcKinetics", best["all"], n, base))
    print(f"pyCGM's segments.csv: {how}")
    print(f"gaitangles computes {len(ours.outputs)} outputs "
          f"({', '.join(sorted(ours.outputs)[:4])}...): forces, moments, powers of "
          "ankle, knee, hip and the ground reactions; pyCGM: 1 (the centre of mass)")
    vicon = trial.markers.get("CentreOfMass")
    if vicon is None:
        print("the file holds no CentreOfMass: pyCGM's values not compared")
        return
    d = np.asarray(com, dtype=np.float64) - vicon
    ok = np.isfinite(d).all(axis=1)
    dist = np.linalg.norm(d[ok], axis=1)
    mean, sd = d[ok].mean(axis=0), d[ok].std(axis=0)
    print(f"pyCGM's centre of mass - Nexus's CentreOfMass over {ok.sum()} frames: 3-D "
          f"median {np.median(dist):.1f} mm, max {dist.max():.1f} mm; per axis (lab X Y Z) "
          f"mean {mean[0]:+.1f} {mean[1]:+.1f} {mean[2]:+.1f} mm, "
          f"SD {sd[0]:.1f} {sd[1]:.1f} {sd[2]:.1f} mm")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--no-kinetics", action="store_true", help="the angles only")
    ap.add_argument("--repeat", type=int, default=5, help="rounds of the kinetics timing")
    args = ap.parse_args()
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
    if not args.no_kinetics:
        kinetics(motion, cal, motion_path, args.repeat)


if __name__ == "__main__":
    main()
