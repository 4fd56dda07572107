"""The batch workers' forkserver: the modules it imports once, and an early start.

Kept free of heavy imports so that ``gaitangles batch`` can start the server (a new
interpreter importing numpy, pyarrow and gaitangles, ~0.3-0.5 s) before it imports
those modules itself: the two imports then overlap instead of adding up.

The Dask local cluster's workers fork from the same server (one per Python process),
with ``distributed`` preloaded too when the server is started for it
(:func:`start` with ``dask=True``), instead of being spawned as fresh interpreters that
each import distributed, numpy, pyarrow and gaitangles again.
"""

from __future__ import annotations

from typing import Any

#: Modules the forkserver imports before it forks the workers: everything a worker's
#: first chunk of an angle batch imports (measured with ``sys.modules`` in a worker;
#: tests/test_batch.py keeps it so): the cycles and events, the gait parameters
#: (``--gait-params``, and the ``numpy.ma`` they use), the model, ``report.subject_of``
#: for the trial rows, and ``pyarrow.compute``, which the trial column's ``cast``
#: imports (45 ms alone). No worker
#: pays them again: a fresh worker's first chunk took 88-117 ms against 6-9 ms for its
#: second, and a one-file run 0.10 s against 0.04 s now. The kinetics' scipy is not
#: preloaded (0.9-1.3 s more for the server of every batch, most without ``--kinetics``).
PRELOAD = ["gaitangles.batch", "gaitangles.io.c3d_fast", "gaitangles.pipeline",
           "gaitangles.cycles", "gaitangles.events", "gaitangles.gait_params",
           "gaitangles.plugin_gait", "gaitangles.plugin_gait.nexus", "gaitangles.report",
           "numpy.ma", "pyarrow.parquet", "pyarrow.compute"]
#: Also imported by the server when it starts for a Dask local cluster.
DASK_PRELOAD = ["distributed"]


def context(dask: bool = False) -> Any:
    """The multiprocessing context of the batch workers (forkserver where available).

    ``dask``: the server, if this call is the one that will start it, also preloads
    :data:`DASK_PRELOAD` (a server already running is reused as it is: its workers then
    import distributed after the fork).
    """
    import multiprocessing as mp

    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD + DASK_PRELOAD if dask else PRELOAD)
        return ctx
    return mp.get_context("spawn")  # pragma: no cover - Windows


def start(dask: bool = False) -> None:
    """Start the forkserver now, without waiting for it (its imports run meanwhile)."""
    ctx = context(dask)
    if ctx.get_start_method() == "forkserver":
        from multiprocessing import forkserver

        forkserver.ensure_running()
