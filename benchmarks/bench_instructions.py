"""Instructions per trial on the real-trial archive, counted by valgrind (issue 15 item 1).

    python benchmarks/bench_instructions.py [--compare-src DIR] [--copies 1] [--rounds 2]
        [--steps floor,read,worker]

On a machine shared with other work, CPU and wall-clock times move by tens of percent
from run to run (other processes evict the caches; a virtual machine's stolen time); the
number of instructions a step executes does not. Each step of ``bench_trial_cost.py``
(``floor``, ``read``: batch's reading step, ``worker``: ``process_chunk`` over the chunks
one worker gets) is run ``--rounds`` times in a child process under ``valgrind
--tool=cachegrind --cache-sim=no``, after one warm-up of every step; a child that only
warms up is the baseline, and the difference, divided by the trials processed, is the
figure. ``--compare-src DIR`` counts another checkout's package too (``gaitangles_base``
in DIR, as ``bench_trial_cost.py --compare-src``) and prints base / now. Needs valgrind;
about 30 s per child on a quiet core (valgrind runs Python ~50x slower).

Instructions are not time (a cache miss costs more than an add): the CPU-time ratios of
``bench_trial_cost.py --cpu`` stay the figures; these say whether a change removed work.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def child(mod: str, step: str, rounds: int, copies: int) -> None:
    """Warm up every step, then run ``step`` ``rounds`` times (under valgrind)."""
    import importlib
    import warnings

    warnings.simplefilter("ignore")
    sys.path.insert(0, str(HERE))
    from bench_trial_cost import archive, floor_read

    batch = importlib.import_module(f"{mod}.batch")
    folder, files = archive(copies)
    chunks = batch.plan_chunks([(f, str(f.relative_to(folder))) for f in files], 1)

    def floor() -> None:
        for f in files:
            floor_read(f)

    def read() -> None:
        for f in files:
            try:
                batch._read(f, "seed", "fast")
            except Exception:  # noqa: BLE001 - statics without the seed's markers
                pass

    def worker() -> None:
        out = Path(tempfile.mkdtemp(prefix="gaitangles-ir-"))
        try:
            for chunk in chunks:
                batch.process_chunk(chunk, str(out), "seed", False, "fast")
        finally:
            shutil.rmtree(out, ignore_errors=True)

    steps = {"floor": floor, "read": read, "worker": worker}
    for fn in steps.values():
        fn()
    for _ in range(rounds if step in steps else 0):
        steps[step]()


def count(mod: str, step: str, rounds: int, copies: int, path: list[str]) -> int:
    """Instructions executed by a child process (valgrind's ``I refs``)."""
    env = {**os.environ, "PYTHONHASHSEED": "0",
           "PYTHONPATH": os.pathsep.join([*path, os.environ.get("PYTHONPATH", "")])}
    cmd = ["valgrind", "--tool=cachegrind", "--cache-sim=no",
           "--cachegrind-out-file=/dev/null", sys.executable, __file__, "--child",
           mod, step, str(rounds), str(copies)]
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    m = re.search(r"I\s+refs:\s+([\d,]+)", res.stderr)
    if m is None:
        raise RuntimeError(f"no instruction count in valgrind's output:\n{res.stderr[-2000:]}")
    return int(m.group(1).replace(",", ""))


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        mod, step, rounds, copies = sys.argv[2:6]
        child(mod, step, int(rounds), int(copies))
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--compare-src", type=Path, default=None)
    ap.add_argument("--copies", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--steps", default="floor,read,worker")
    args = ap.parse_args()
    if shutil.which("valgrind") is None:
        sys.exit("bench_instructions.py needs valgrind (apt-get install valgrind)")
    sys.path.insert(0, str(HERE))
    from bench_trial_cost import archive

    n = len(archive(args.copies)[1])
    steps = args.steps.split(",")
    trees = [("gaitangles", [])]
    if args.compare_src is not None:
        trees.append(("gaitangles_base", [str(args.compare_src)]))
    per: dict[tuple[str, str], float] = {}
    for mod, path in trees:
        base = count(mod, "none", 0, args.copies, path)
        for step in steps:
            if step == "floor" and mod != "gaitangles":
                continue  # the floor is the script's own code
            total = count(mod, step, args.rounds, args.copies, path)
            per[mod, step] = (total - base) / (args.rounds * n)
            print(f"{mod:16} {step:7} {per[mod, step] / 1e6:8.3f} M instructions per trial",
                  flush=True)
    floor = per.get(("gaitangles", "floor"))
    for step in steps:
        if step == "floor":
            continue
        now = per["gaitangles", step]
        line = f"{step}: {now / 1e6:.3f} M per trial"
        if floor:
            line += f", {now / floor:.2f}x the floor"
        if ("gaitangles_base", step) in per:
            line += f"; base / now = {per['gaitangles_base', step] / now:.2f}x"
        print(line)


if __name__ == "__main__":
    main()
