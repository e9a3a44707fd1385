"""The timing protocol of the bench scripts: timed calls, interleaved rounds, medians, ratios.

Every figure a bench script prints is a median over repeated runs in one process, and
two things compared are timed in the same rounds, interleaved, so that a drift in the
machine's load hits both alike:

* :func:`timed` - the seconds of one call, and its result;
* :func:`median_time` - the median seconds of repeated calls (after a warm-up call);
* :func:`per_call` - the median over runs of the mean seconds per call of ``n`` calls
  (garbage collection off while timing);
* :func:`interleaved` - rounds in which every measurement runs once (or twice, ``abba``),
  in a fixed, alternating, ABBA or rotating order;
* :func:`median`, :func:`median_ratio`, :func:`ratio_of_medians` - the summaries.

The scripts import it as ``_timing`` (``bench/`` is on ``sys.path`` when a script in it
runs).
"""

from __future__ import annotations

import gc
import statistics
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Literal, TypeVar

__all__ = [
    "interleaved",
    "median",
    "median_ratio",
    "median_time",
    "per_call",
    "ratio_of_medians",
    "timed",
]

T = TypeVar("T")

#: The orders of :func:`interleaved`.
Order = Literal["fixed", "alternate", "abba", "rotate"]


def median(values: Iterable[float]) -> float:
    """The median of ``values`` (of an even count: the mean of the two middle ones).

    Parameters
    ----------
    values : iterable of float

    Returns
    -------
    float
    """
    return statistics.median(values)


def median_ratio(num: Sequence[float], den: Sequence[float]) -> float:
    """The median of the paired ratios ``num[i] / den[i]`` (one per round or instance).

    Parameters
    ----------
    num, den : sequence of float
        Of the same length.

    Returns
    -------
    float
    """
    return median(a / b for a, b in zip(num, den, strict=True))


def ratio_of_medians(num: Iterable[float], den: Iterable[float]) -> float:
    """``median(num) / median(den)``.

    Parameters
    ----------
    num, den : iterable of float

    Returns
    -------
    float
    """
    return median(num) / median(den)


def timed(fn: Callable[[], T]) -> tuple[float, T]:
    """One call of ``fn``: its wall time in seconds and its result.

    Parameters
    ----------
    fn : callable

    Returns
    -------
    seconds : float
    result : object
    """
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def median_time(fn: Callable[[], T], repeats: int, *, warmup: bool = True) -> tuple[float, T]:
    """The median wall time of ``repeats`` calls of ``fn``, s, and the last call's result.

    Parameters
    ----------
    fn : callable
    repeats : int
        Timed calls, >= 1.
    warmup : bool
        Call ``fn`` once first, untimed (compilation, caches).

    Returns
    -------
    seconds : float
    result : object
    """
    if warmup:
        fn()
    times = []
    for _ in range(repeats):
        t, out = timed(fn)
        times.append(t)
    return median(times), out


def per_call(
    fn: Callable[[], object], n: int, repeats: int = 1, *, warmup: bool = True, gc_off: bool = True
) -> float:
    """The median over ``repeats`` runs of the mean wall time per call of ``n`` calls, s.

    Parameters
    ----------
    fn : callable
    n : int
        Calls a run.
    repeats : int
        Runs.
    warmup : bool
        Call ``fn`` once first, untimed.
    gc_off : bool
        Disable the garbage collector during each run.

    Returns
    -------
    float
    """
    if warmup:
        fn()
    runs = []
    for _ in range(repeats):
        if gc_off:
            gc.disable()
        try:
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            runs.append((time.perf_counter() - t0) / n)
        finally:
            if gc_off:
                gc.enable()
    return median(runs)


def interleaved(
    measures: Mapping[str, Callable[[int], T]], rounds: int, order: Order = "fixed"
) -> dict[str, list[T]]:
    """Run every measurement once a round (twice for ``"abba"``), interleaved.

    Parameters
    ----------
    measures : mapping of str to callable
        Name -> measurement, a function of the round ``r`` (e.g. for a seed) that
        returns what is collected (seconds, a rate, a tuple).
    rounds : int
    order : {"fixed", "alternate", "abba", "rotate"}
        The order within round ``r``: the mapping's every round; the mapping's on even
        rounds and the reverse on odd ones; the mapping's then the reverse (A B B A);
        the mapping's rotated left by ``r``.

    Returns
    -------
    dict of str to list
        Name -> what its measurement returned, in the order of the runs.
    """
    names = list(measures)
    out: dict[str, list[T]] = {k: [] for k in names}
    for r in range(rounds):
        if order == "fixed":
            seq = names
        elif order == "alternate":
            seq = names if r % 2 == 0 else names[::-1]
        elif order == "abba":
            seq = names + names[::-1]
        elif order == "rotate":
            k = r % len(names)
            seq = names[k:] + names[:k]
        else:
            raise ValueError(f"order={order!r} is not one of fixed, alternate, abba, rotate")
        for name in seq:
            out[name].append(measures[name](r))
    return out
