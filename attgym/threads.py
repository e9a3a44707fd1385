"""One thread budget for the compiled environment (numba) and the learner (torch).

On a machine of ``n`` cores the batched environment steps its sub-environments on
``n`` numba threads, and training alternates between collecting (numba) and updating
the networks (torch), so the default budget is:

============================  ======================  ====================================
phase                         numba threads           torch threads
============================  ======================  ====================================
collection (batched env)      ``n`` (busy)            1 (one forward pass a step)
update (gradient steps)       ``n`` (asleep)          1 (:func:`set_thread_budget`)
============================  ======================  ====================================

so at most ``n`` threads compute at any time. Importing :mod:`attgym` sets
``OMP_WAIT_POLICY=PASSIVE`` (unless the variable is already set): numba's OpenMP
threads then sleep when a parallel step ends instead of spinning for the next one.
Spinning threads took the cores from torch during the updates: a ``tanh`` of a 256 x 256
batch took 10x longer after a parallel step (``bench/bench_training.py`` measures the
training loop with both settings).
"""

from __future__ import annotations

import os

#: The OpenMP wait policy attgym runs numba's threads with (unless set by the user).
OMP_WAIT_POLICY = "PASSIVE"

os.environ.setdefault("OMP_WAIT_POLICY", OMP_WAIT_POLICY)

__all__ = ["OMP_WAIT_POLICY", "set_thread_budget"]


def set_thread_budget(torch_threads: int = 1, numba_threads: int | None = None) -> dict[str, int]:
    """Set the threads of torch (if imported) and numba; return the budget in force.

    Parameters
    ----------
    torch_threads : int
        Intra-op threads of torch, ``>= 1`` (default 1: the networks are small, and
        their updates alternate with the environment's steps).
    numba_threads : int, optional
        Threads of the batched environment's parallel step, ``1..cores`` (default all
        the cores numba was started with).

    Returns
    -------
    dict
        ``{"cores", "numba_threads", "torch_threads"}``.

    Raises
    ------
    ValueError
        On a thread count outside its range.
    """
    import sys

    import numba

    from attgym.model.limits import is_integer

    cores = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
    nt = cores if numba_threads is None else numba_threads
    for name, v, hi in (("torch_threads", torch_threads, cores), ("numba_threads", nt, cores)):
        if not is_integer(v, numpy=False) or not 1 <= v <= hi:
            raise ValueError(f"{name}={v!r} must be an integer in [1, {hi}] (the cores)")
    numba.set_num_threads(nt)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(torch_threads)
    return {"cores": cores, "numba_threads": nt, "torch_threads": torch_threads}
