"""Imported by the workers' fork server, never by the server itself: importing it warms up.

:class:`app.jobs.executors.process.ProcessExecutor` starts its workers from a fork server
that preloads this module (``multiprocessing``'s ``forkserver`` start method, Linux): the
solver stack (routing, OR-Tools, numba's compiled kernels, the presets' optima) is imported
and loaded once, in that single-threaded process, and every worker forked from it starts
warm in milliseconds instead of importing for seconds of CPU each (issue 18: three workers
importing side by side were most of ``serve``'s time to ``/readyz``).

Each worker still runs its own warm-up before it says ready (cheap once preloaded), which is
where a broken install is reported; so a failure here is swallowed: the fork server must
come up whatever happens (its ``preload`` tolerates only ``ImportError``).
"""

from __future__ import annotations

import contextlib
import gc

# The collector would walk the growing heap again and again while it is being imported.
gc.disable()
try:
    with contextlib.suppress(Exception):
        from app.jobs.executors.process import default_warm_up

        default_warm_up()
finally:
    gc.enable()
    gc.collect()
    # What was preloaded lives as long as every worker: out of the collector's sight, so a
    # worker's collections neither walk it nor write to (and so copy) its pages after fork.
    gc.freeze()
