"""Run a command; print the wall-clock seconds and the CPU seconds of the command and of
every process it started, orphans included (Linux: this process is their subreaper, so
the forkserver and the workers it forked are reaped here and counted).

    python benchmarks/_cputree.py CMD [ARGS...]   ->   "wall 1.23 cpu 2.34"

CPU time is not inflated by other processes' turns on the cores, so on a shared machine
it shows the work a configuration costs where wall-clock time shows mostly the load.
"""

from __future__ import annotations

import ctypes
import os
import resource
import subprocess
import sys
import time

PR_SET_CHILD_SUBREAPER = 36


def main() -> None:
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_CHILD_SUBREAPER, 1)
    t0 = time.perf_counter()
    proc = subprocess.Popen(sys.argv[1:], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    proc.wait()
    wall = time.perf_counter() - t0
    while True:  # the orphans: reaped as they end
        try:
            os.waitpid(-1, 0)
        except ChildProcessError:
            break
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    print(f"wall {wall:.3f} cpu {use.ru_utime + use.ru_stime:.3f}")


if __name__ == "__main__":
    main()
