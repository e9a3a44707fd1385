"""The local process pools of the suite runners: detached workers, stopping a pool at once.

:func:`attgym.benchmark.runner.run_side_by_side` and
:func:`attgym.benchmark.references.run_astar` share their instances over a
:class:`~concurrent.futures.ProcessPoolExecutor` whose workers call
:func:`detach_worker` first; on an interruption or an error the runner ends the pool
with :func:`stop_pool`.
"""

from __future__ import annotations

import contextlib
import os
import time
from concurrent.futures import ProcessPoolExecutor

__all__ = ["PARENT_POLL_S", "detach_worker", "stop_pool"]

#: Seconds between a pool worker's checks that the process that started it is alive.
PARENT_POLL_S = 0.25


def detach_worker() -> None:
    """In a pool worker: leave Ctrl-C to the parent, and exit with it.

    A worker ignores SIGINT (the parent stops the pool and says how to resume) and
    watches its parent from a daemon thread: when the parent is gone (killed with
    SIGKILL, it could not stop the pool) the worker exits at once instead of waiting
    for work that never comes.
    """
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="attgym-watch-parent", daemon=True).start()


def stop_pool(ex: ProcessPoolExecutor) -> None:
    """Cancel the pending tasks and end the workers now (an interruption or an error)."""
    procs = list((getattr(ex, "_processes", None) or {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for proc in procs:  # running tasks would otherwise finish first
        with contextlib.suppress(Exception):
            proc.terminate()
    for proc in procs:
        with contextlib.suppress(Exception):
            proc.join(timeout=5.0)
