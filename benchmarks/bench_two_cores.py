"""What two cores allow on the real-trial archive, without any pool (issue 15 item 2).

Usage::

    python benchmarks/bench_two_cores.py [--copies 5] [--repeat 3]

The archive's chunks (``batch.plan_chunks`` for one worker, as the pool gets them) are
processed with ``batch.process_chunk`` in fresh processes: one process doing all of them,
then two processes given the even and the odd chunks, first one after the other, then at
the same time. Prints the best of ``--repeat`` rounds of each and the ratios: all / the
slower half run alone (the halves' imbalance), the slower half together / alone (what a
second busy core costs the first) and all / the slower half together, the most two
workers can gain over one on this machine with this work before any cost of the pool
(``bench_batch.py``'s 2 / 1 is measured against it). No timed assertion anywhere.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

from _common import machine

CHILD = r"""
import sys, tempfile, time, warnings
from pathlib import Path
import gaitangles.batch as B
warnings.simplefilter("ignore")
folder = Path(sys.argv[1]); part = int(sys.argv[2])
items = [(f, str(f.relative_to(folder))) for f in sorted(folder.rglob("*.c3d"))]
chunks = B.plan_chunks(items, 1)
with tempfile.TemporaryDirectory() as d:
    for c in chunks[:2]:
        B.process_chunk(c, d + "/warm")
    mine = [c for i, c in enumerate(chunks) if part == 0 or i % 2 == part - 1]
    sys.stdout.write("ready\n"); sys.stdout.flush(); sys.stdin.readline()
    t0 = time.perf_counter()
    for c in mine:
        B.process_chunk(c, d + "/out")
    print(time.perf_counter() - t0, len(mine), len(chunks))
"""


def _run(folder: Path, parts: list[int]) -> list[float]:
    """Start one child per part, let them warm up, then release them together."""
    procs = [subprocess.Popen([sys.executable, "-c", CHILD, str(folder), str(p)],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
             for p in parts]
    for p in procs:
        assert p.stdout is not None and p.stdout.readline().strip() == "ready"
    for p in procs:
        assert p.stdin is not None
        p.stdin.write("go\n")
        p.stdin.flush()
    out = [float(p.communicate()[0].split()[0]) for p in procs]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--copies", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    from bench_batch import real_archive

    folder = real_archive(args.copies)
    print(machine())
    best: dict[str, float] = {}
    for _ in range(args.repeat):
        rounds = {"all": _run(folder, [0])[0], "even alone": _run(folder, [1])[0],
                  "odd alone": _run(folder, [2])[0]}
        even, odd = _run(folder, [1, 2])
        rounds["even together"], rounds["odd together"] = even, odd
        for k, v in rounds.items():
            best[k] = min(best.get(k, v), v)
        time.sleep(0.1)
    for k, v in best.items():
        print(f"  {k:<14} {v:.3f} s")
    slow_alone = max(best["even alone"], best["odd alone"])
    slow_together = max(best["even together"], best["odd together"])
    print(f"all / slower half alone     {best['all'] / slow_alone:.2f} (the halves' balance)")
    print(f"slower half together / alone {slow_together / slow_alone:.2f} (a second busy core)")
    print(f"all / slower half together  {best['all'] / slow_together:.2f} "
          "(the most 2 workers can gain over 1 here, before the pool's own costs)")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))
    raise SystemExit(main())
