"""The single-file CLI as whole processes: ``gaitangles angles FILE -o out.csv``.

    python benchmarks/bench_cli.py [--rounds 15] [--file F.c3d] [--big-frames 33700]
                                   [--compare-src DIR]

Baseline (1.00x): ``python -c "import numpy"``, run interleaved with the commands in the
same loop (medians of ``--rounds`` rounds), so a busy machine moves both. Rows:

* ``angles`` -- the command as shipped (C3D read by the fast reader);
* ``angles, ezc3d reader`` -- the same command with ``read_trial``'s default engine set to
  ezc3d (what the CLI used before), everything else equal;
* ``angles, DIR`` -- with ``--compare-src DIR``, the command from another source tree
  (e.g. ``git archive main src | tar -x -C /tmp/main`` then ``--compare-src /tmp/main/src``).

Each row also gives the peak RSS of the process, and whether pandas and ezc3d were
imported. ``--big-frames`` adds the same rows on a tiled trial of that many frames with
every point of ``test_small.c3d`` (33 700 frames: a 103 MB C3D), for
the memory. Interpreters run with byte-code caching on (in a temporary cache folder, warmed
once), as an installed package would.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
DEFAULT_FILE = REPO.parent / "shared" / "data" / "pyCGM" / "Test_Files" / "Movement_trial.c3d"

#: A driver that runs the CLI with ezc3d as read_trial's default engine.
_EZC3D_DRIVER = (
    "import sys, functools, gaitangles.io as io; "
    "io.read_trial = functools.partial(io.read_trial, engine='ezc3d'); "
    "import gaitangles.commands.angles as a; a.read_trial = io.read_trial; "
    "from gaitangles.cli import main; rc = main(sys.argv[1:]); "
    "print('MODULES', 'pandas' in sys.modules, 'ezc3d' in sys.modules, file=sys.stderr); "
    "sys.exit(rc)"
)
_DRIVER = (
    "import sys; from gaitangles.cli import main; rc = main(sys.argv[1:]); "
    "print('MODULES', 'pandas' in sys.modules, 'ezc3d' in sys.modules, file=sys.stderr); "
    "sys.exit(rc)"
)


def _env(src: Path, cache: Path) -> dict[str, str]:
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env["PYTHONPYCACHEPREFIX"] = str(cache)
    env["PYTHONPATH"] = str(src)
    return env


def _run(argv: list[str], env: dict[str, str]) -> tuple[float, float, str]:
    """Wall seconds, peak RSS (MB) and the MODULES line of one process."""
    import time

    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    assert proc.stderr is not None
    _, status, usage = os.wait4(proc.pid, 0)
    dt = time.perf_counter() - t0
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"{argv} failed ({proc.returncode}): {err[-500:]}")
    mods = next((line for line in err.splitlines() if line.startswith("MODULES")), "")
    return dt, usage.ru_maxrss / 1024.0, mods


def bench(path: Path, rounds: int, compare: Path | None, cache: Path, out: Path) -> list[str]:
    src = REPO / "src"
    py = sys.executable
    args = ["angles", str(path), "-o", str(out)]
    variants: dict[str, tuple[list[str], dict[str, str]]] = {
        "python -c 'import numpy' (baseline)": ([py, "-c", "import numpy"], _env(src, cache)),
        "angles": ([py, "-c", _DRIVER, *args], _env(src, cache)),
        "angles, ezc3d reader": ([py, "-c", _EZC3D_DRIVER, *args], _env(src, cache)),
    }
    if compare is not None:
        variants[f"angles, {compare}"] = ([py, "-c", _DRIVER, *args],
                                          _env(compare, cache / "compare"))
    times: dict[str, list[float]] = {k: [] for k in variants}
    rss: dict[str, float] = {}
    mods: dict[str, str] = {}
    for argv, env in variants.values():  # warm the byte-code cache and the page cache
        _run(argv, env)
    for _ in range(rounds):
        for name, (argv, env) in variants.items():
            dt, mb, m = _run(argv, env)
            times[name].append(dt)
            rss[name] = max(rss.get(name, 0.0), mb)
            mods[name] = m
    base = statistics.median(times["python -c 'import numpy' (baseline)"])
    lines = [f"{path.name} ({path.stat().st_size / 1e6:.1f} MB), median of {rounds} rounds",
             f"{'':<44} {'median':>9} {'ratio':>7} {'peak RSS':>9}  pandas ezc3d"]
    for name in variants:
        med = statistics.median(times[name])
        flags = mods[name].split()[1:] if mods.get(name) else ["-", "-"]
        lines.append(f"{name:<44} {med * 1e3:7.0f} ms {med / base:6.2f}x {rss[name]:7.0f} MB"
                     f"  {' '.join(f'{f:>6}' for f in flags)}")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--file", type=Path, default=DEFAULT_FILE)
    ap.add_argument("--big-frames", type=int, default=0,
                    help="also time a tiled trial of this many frames (33700: 103 MB)")
    ap.add_argument("--compare-src", type=Path, default=None)
    args = ap.parse_args()
    from _common import machine

    print(machine())
    with tempfile.TemporaryDirectory(prefix="gaitangles-bench-cli-") as tmp:
        cache, out = Path(tmp) / "pyc", Path(tmp) / "out.csv"
        print("\n".join(bench(args.file, args.rounds, args.compare_src, cache, out)))
        if args.big_frames:
            import _synth

            big = _synth.tiled_trial(args.big_frames, None)
            print()
            print("\n".join(bench(big, max(3, args.rounds // 5), args.compare_src, cache,
                                  out)))


if __name__ == "__main__":
    main()
