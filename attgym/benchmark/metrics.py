"""Benchmark metrics: ratios against A*, robust summaries, bootstrap intervals (docs/design.md §8).

The unit of comparison is one instance of a suite, solved by a policy and by the
reference (A*). Per instance the score is the cost ratio ``C(policy) / C(reference)``:

* ``< 1`` - the policy found a cheaper trajectory than A* (possible: effort A* is not
  provably optimal, docs/design.md §6);
* ``inf`` - the policy failed where the reference succeeded;
* instances the reference failed are left out (and counted).

Summaries follow the recommendations of Agarwal et al., "Deep RL at the edge of the
statistical precipice" (NeurIPS 2021, the ``rliable`` library): the interquartile mean
(IQM) next to mean and median, and percentile intervals from a stratified bootstrap
that resamples instances within each stratum (for example instances with the same wheel
count and cone count), so every bootstrap sample has the suite's composition.

Everything here is NumPy/SciPy only, pure and deterministic (seeded). What a report
shows of one policy against the reference, gathered from these, is
:func:`attgym.benchmark.comparison.compare` (:mod:`attgym.benchmark.comparison`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats as sps

from attgym.benchmark.results import InstanceKey, InstanceResult, RunResult
from attgym.core.ties import TIE_RTOL
from attgym.model.limits import is_bool
from attgym.model.objective import Objective, trajectory_cost

__all__ = [
    "TIE_RTOL",
    "PairedCosts",
    "cost_ratios",
    "iqm",
    "paired_costs",
    "performance_profile",
    "stratified_bootstrap_ci",
    "stratified_bootstrap_indices",
    "summary",
]

FloatArray = NDArray[np.float64]

# A tie is ``|ratio - 1| <= TIE_RTOL`` (attgym.core.ties's tolerance, re-exported here);
# the policy beats A* when ``ratio < 1 - TIE_RTOL``.

Statistic = Literal["mean", "median", "iqm"] | Callable[..., Any]
StratumLabels = Sequence[Hashable] | NDArray[Any]


# --------------------------------------------------------------------------- matching


@dataclass(frozen=True)
class PairedCosts:
    """Policy and reference costs matched per instance (see :func:`paired_costs`).

    Attributes
    ----------
    cost : str
        ``"C0"``, ``"C1"`` or ``"C2"``.
    keys : tuple of (str, int)
        ``(suite, index)`` of the scored instances (the reference found a feasible
        trajectory: :func:`feasible_success`), sorted.
    policy_cost : ndarray, shape (n,)
        Policy cost; NaN where the policy failed (no feasible success: not at the goal,
        or a violating curve).
    reference_cost : ndarray, shape (n,)
        Reference cost (finite).
    ratios : ndarray, shape (n,)
        ``policy_cost / reference_cost``; ``inf`` where the policy failed.
    policy : tuple of InstanceResult
        The policy's results of the scored instances, aligned with ``keys``.
    reference : tuple of InstanceResult
        The reference's results of the scored instances, aligned with ``keys``.
    n_instances : int
        Instances in both runs.
    excluded_keys : tuple of (str, int)
        Instances without a feasible reference (left out of the ratios and of every
        solver's success rate, and counted; docs/design.md §8.1).
    policy_only_keys : tuple of (str, int)
        Of those, the instances the policy solved feasibly.
    """

    cost: str
    keys: tuple[InstanceKey, ...]
    policy_cost: FloatArray
    reference_cost: FloatArray
    ratios: FloatArray
    policy: tuple[InstanceResult, ...]
    reference: tuple[InstanceResult, ...]
    n_instances: int
    excluded_keys: tuple[InstanceKey, ...]
    policy_only_keys: tuple[InstanceKey, ...]

    @property
    def n_reference_failed(self) -> int:
        """Instances left out because the reference failed."""
        return len(self.excluded_keys)


def feasible_success(result: InstanceResult) -> bool:
    """Whether a result is a *feasible* success (the score's success).

    The goal reached, and the continuous curve certified to keep every constraint
    (``min_margin_deg > 0``, or no constraints).

    This is what "success" means in every score (docs/design.md §8.4); a result
    that reaches the goal through a violating curve is a failure with its violation
    depth reported (``compare(...).violations_policy``).
    """
    return bool(result.success) and (result.min_margin_deg is None or result.min_margin_deg > 0.0)


def _fmt_keys(keys: Iterable[InstanceKey], limit: int = 5) -> str:
    ks = sorted(keys)
    s = ", ".join(f"{k[0]}[{k[1]}]" for k in ks[:limit])
    return s + (f", ... ({len(ks)} in all)" if len(ks) > limit else "")


def paired_costs(policy: RunResult, reference: RunResult, cost: str | Objective) -> PairedCosts:
    """Match two runs instance by instance and pair their costs.

    Parameters
    ----------
    policy, reference : RunResult
        Runs on the same instances: the same ``(suite, index)`` set, and equal
        ``instance_hash`` for every pair.
    cost : {"C0", "C1", "C2"} or Objective
        The compared cost (an objective's cost).

    Returns
    -------
    PairedCosts

    Raises
    ------
    ValueError
        If the instance sets differ (the message names instances missing on either
        side), an instance hash disagrees, the suite versions differ, a successful result
        lacks ``cost``, or a ratio is undefined (reference cost <= 0 with a positive
        policy cost, or a negative policy cost).
    """
    cost = trajectory_cost(cost, "a cost ratio")
    if policy.suite == reference.suite and policy.suite_version != reference.suite_version:
        raise ValueError(
            f"suite {policy.suite!r}: the policy run is on version {policy.suite_version}, "
            f"the reference on version {reference.suite_version}; results of different suite "
            "versions are not comparable"
        )
    pol, ref = policy.by_key(), reference.by_key()
    only_p, only_r = set(pol) - set(ref), set(ref) - set(pol)
    if only_p or only_r:
        parts = []
        if only_r:
            parts.append(f"missing from {policy.solver!r}: {_fmt_keys(only_r)}")
        if only_p:
            parts.append(f"missing from {reference.solver!r}: {_fmt_keys(only_p)}")
        raise ValueError("the runs cover different instances; " + "; ".join(parts))
    keys_all = sorted(ref)
    bad = [k for k in keys_all if pol[k].instance_hash != ref[k].instance_hash]
    if bad:
        k = bad[0]
        raise ValueError(
            f"instance hashes disagree on {len(bad)} instance(s), first {k[0]}[{k[1]}]: "
            f"{policy.solver!r} has {pol[k].instance_hash}, {reference.solver!r} has "
            f"{ref[k].instance_hash}; the runs were made on different instances"
        )
    keys: list[InstanceKey] = []
    excluded: list[InstanceKey] = []
    policy_only: list[InstanceKey] = []
    pc: list[float] = []
    rc: list[float] = []
    for k in keys_all:
        p, r = pol[k], ref[k]
        for res, run in ((p, policy), (r, reference)):
            if res.success and cost not in res.costs:
                raise ValueError(
                    f"{run.solver!r} solved {k[0]}[{k[1]}] but recorded no {cost} "
                    f"(costs {sorted(res.costs)})"
                )
        if not feasible_success(r):
            excluded.append(k)
            if feasible_success(p):
                policy_only.append(k)
            continue
        keys.append(k)
        rc.append(r.costs[cost])
        pc.append(p.costs[cost] if feasible_success(p) else math.nan)
    p_arr = np.asarray(pc, dtype=float)
    r_arr = np.asarray(rc, dtype=float)
    ratios = np.full(p_arr.shape, np.inf)
    ok = ~np.isnan(p_arr)
    for i in np.flatnonzero(ok):
        k, a, b = keys[i], p_arr[i], r_arr[i]
        if a < 0.0 or b < 0.0 or (b == 0.0 and a > 0.0):
            raise ValueError(
                f"{cost} ratio undefined on {k[0]}[{k[1]}]: policy {a!r}, reference {b!r} "
                "(ratios need non-negative costs and a positive reference cost)"
            )
        ratios[i] = 1.0 if a == b else a / b
    return PairedCosts(
        cost=cost,
        keys=tuple(keys),
        policy_cost=p_arr,
        reference_cost=r_arr,
        ratios=ratios,
        policy=tuple(pol[k] for k in keys),
        reference=tuple(ref[k] for k in keys),
        n_instances=len(keys_all),
        excluded_keys=tuple(excluded),
        policy_only_keys=tuple(policy_only),
    )


def cost_ratios(policy: RunResult, reference: RunResult, cost: str | Objective) -> FloatArray:
    """Per-instance cost ratios ``C_policy / C_reference``.

    Parameters
    ----------
    policy, reference : RunResult
        Runs on the same instances (matched by ``(suite, index)``, checked by hash).
    cost : {"C0", "C1", "C2"} or Objective

    Returns
    -------
    ndarray, shape (n,)
        One ratio per instance the reference solved, in ``(suite, index)`` order;
        ``inf`` where the policy failed. Instances the reference failed are excluded;
        :func:`paired_costs` (and :func:`compare`) count them.

    Raises
    ------
    ValueError
        See :func:`paired_costs`.
    """
    return paired_costs(policy, reference, cost).ratios


# --------------------------------------------------------------------------- statistics


def iqm(x: ArrayLike, axis: int | None = -1) -> Any:
    """Interquartile mean: the mean of the middle 50 % (``scipy.stats.trim_mean(x, 0.25)``).

    Parameters
    ----------
    x : array_like
    axis : int or None
        Axis to reduce (default the last; ``None`` flattens).

    Returns
    -------
    float or ndarray
    """
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        a = a.reshape(1)
    return sps.trim_mean(a, 0.25, axis=axis)


def _ratios_1d(ratios: ArrayLike) -> FloatArray:
    r = np.asarray(ratios, dtype=float)
    if r.ndim != 1:
        raise ValueError(f"ratios must be 1-D, got shape {r.shape}")
    if np.isnan(r).any():
        raise ValueError("ratios must not contain NaN (a failure is inf)")
    if (r < 0).any():
        raise ValueError("ratios must be >= 0")
    return r


def summary(ratios: ArrayLike) -> dict[str, float | int]:
    """Summary statistics of cost ratios.

    Parameters
    ----------
    ratios : array_like, shape (n,)
        Per-instance ratios, ``inf`` for failures (as from :func:`cost_ratios`).

    Returns
    -------
    dict
        ``n`` (instances), ``n_solved`` (finite ratios), ``success_rate``
        (``n_solved / n``); ``mean``, ``median``, ``iqm``, ``min``, ``max`` over the solved
        instances (NaN when none is solved); ``beats`` (share of all ``n`` instances with
        ratio ``< 1 - TIE_RTOL``), ``ties`` (``|ratio - 1| <= TIE_RTOL``) and ``worse``
        (solved with ``ratio > 1 + TIE_RTOL``), all three over all ``n`` instances, so
        that ``beats + ties + worse = success_rate``. NaN everywhere for ``n = 0``.
    """
    r = _ratios_1d(ratios)
    n = int(r.size)
    fin = r[np.isfinite(r)]
    m = int(fin.size)
    nan = math.nan
    return {
        "n": n,
        "n_solved": m,
        "success_rate": m / n if n else nan,
        "mean": float(fin.mean()) if m else nan,
        "median": float(np.median(fin)) if m else nan,
        "iqm": float(iqm(fin)) if m else nan,
        "min": float(fin.min()) if m else nan,
        "max": float(fin.max()) if m else nan,
        "beats": float(np.sum(fin < 1.0 - TIE_RTOL)) / n if n else nan,
        "ties": float(np.sum(np.abs(fin - 1.0) <= TIE_RTOL)) / n if n else nan,
        "worse": float(np.sum(fin > 1.0 + TIE_RTOL)) / n if n else nan,
    }


# --------------------------------------------------------------------------- bootstrap


def _stratum_codes(strata: StratumLabels | None, n: int) -> NDArray[np.intp]:
    if strata is None:
        return np.zeros(n, dtype=np.intp)
    labels: list[Any] = strata.tolist() if isinstance(strata, np.ndarray) else list(strata)
    if len(labels) != n:
        raise ValueError(f"strata has {len(labels)} labels for {n} values")
    codes: dict[Any, int] = {}
    out = np.empty(n, dtype=np.intp)
    for i, lab in enumerate(labels):
        if isinstance(lab, list):
            lab = tuple(lab)
        out[i] = codes.setdefault(lab, len(codes))
    return out


def stratified_bootstrap_indices(
    strata: StratumLabels | None,
    n_boot: int,
    seed: int | np.random.Generator = 0,
    n: int | None = None,
) -> NDArray[np.intp]:
    """Bootstrap resamples that draw with replacement within each stratum.

    Parameters
    ----------
    strata : sequence of hashable, length n, or None
        Stratum label per item (tuples such as ``(wheels, cones)`` work); ``None`` puts
        all ``n`` items in one stratum.
    n_boot : int
        Number of resamples, >= 1.
    seed : int or numpy.random.Generator
    n : int, optional
        Number of items; required when ``strata`` is ``None``.

    Returns
    -------
    ndarray of int, shape (n_boot, n)
        Row ``b`` holds the item indices of resample ``b``. Columns keep the original
        positions of the strata: column ``j`` always draws from the stratum of item ``j``,
        so every row has exactly the original number of items from each stratum.
    """
    if strata is None:
        if n is None:
            raise ValueError("n is required when strata is None")
        codes = np.zeros(int(n), dtype=np.intp)
    else:
        m = len(strata)
        if n is not None and n != m:
            raise ValueError(f"strata has {m} labels for n = {n}")
        codes = _stratum_codes(strata, m)
    if is_bool(n_boot) or int(n_boot) != n_boot or n_boot < 1:
        raise ValueError(f"n_boot must be a positive int, got {n_boot!r}")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    out = np.empty((int(n_boot), codes.size), dtype=np.intp)
    for c in range(int(codes.max()) + 1 if codes.size else 0):
        members = np.flatnonzero(codes == c)
        draws = rng.integers(0, members.size, size=(int(n_boot), members.size))
        out[:, members] = members[draws]
    return out


def _statistic_fn(statistic: Statistic) -> Callable[[FloatArray], FloatArray]:
    if isinstance(statistic, str):
        table: dict[str, Callable[[FloatArray], FloatArray]] = {
            "mean": lambda a: np.mean(a, axis=-1),
            "median": lambda a: np.median(a, axis=-1),
            "iqm": lambda a: np.asarray(iqm(a, axis=-1)),
        }
        if statistic not in table:
            raise ValueError(f"statistic must be one of {sorted(table)} or a callable")
        return table[statistic]
    if not callable(statistic):
        raise TypeError(f"statistic must be a name or a callable, got {statistic!r}")
    return lambda a: np.asarray(statistic(a, axis=-1), dtype=float)


def stratified_bootstrap_ci(
    values: ArrayLike,
    strata: StratumLabels | None,
    statistic: Statistic,
    n_boot: int = 2000,
    alpha: float = 0.05,
    seed: int | np.random.Generator = 0,
) -> tuple[float, float]:
    """Percentile confidence interval from a stratified bootstrap.

    Each bootstrap sample resamples the values with replacement *within* each stratum
    (the stratified bootstrap of ``rliable``), keeping the stratum sizes fixed; the
    interval is the ``alpha/2`` and ``1 - alpha/2`` percentiles of the statistic over
    the samples.

    Parameters
    ----------
    values : array_like, shape (n,)
        Per-instance values (no NaN; ``inf`` is allowed where the statistic copes).
    strata : sequence of hashable, length n, or None
        Stratum per value (e.g. ``(wheel count, cone count)``); ``None``: one stratum
        (the ordinary bootstrap).
    statistic : {"mean", "median", "iqm"} or callable
        A callable is called as ``statistic(samples, axis=-1)`` on a 2-D array of shape
        ``(batch, n)`` and must reduce the last axis (``np.mean``, ``np.median`` and
        :func:`iqm` qualify).
    n_boot : int
        Bootstrap samples (default 2000).
    alpha : float
        1 - confidence level (default 0.05: a 95 % interval).
    seed : int or numpy.random.Generator
        Seed of the resampling; the same seed gives the same interval.

    Returns
    -------
    lo, hi : float
        The interval (NaN, NaN) for empty ``values``.
    """
    v = np.asarray(values, dtype=float)
    if v.ndim != 1:
        raise ValueError(f"values must be 1-D, got shape {v.shape}")
    if np.isnan(v).any():
        raise ValueError("values must not contain NaN")
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    fn = _statistic_fn(statistic)
    if v.size == 0:
        return (math.nan, math.nan)
    idx = stratified_bootstrap_indices(strata, n_boot, seed, n=v.size)
    # Evaluate in chunks of about 4M elements to bound memory.
    chunk = max(1, 4_000_000 // v.size)
    stats = np.concatenate(
        [fn(v[idx[i : i + chunk]]).reshape(-1) for i in range(0, idx.shape[0], chunk)]
    )
    if stats.size != idx.shape[0]:
        raise ValueError(
            f"statistic returned {stats.size} values for {idx.shape[0]} bootstrap samples; "
            "it must reduce the last axis"
        )
    return _percentile_interval(stats, alpha)


def _percentile_interval(stats: FloatArray, alpha: float) -> tuple[float, float]:
    if np.isnan(stats).any():
        return (math.nan, math.nan)
    s = np.sort(stats)
    out = []
    for q in (alpha / 2.0, 1.0 - alpha / 2.0):
        # Linear interpolation between order statistics (numpy's default), done by hand so
        # that two infinite neighbours give inf rather than NaN.
        h = (s.size - 1) * q
        lo_i = math.floor(h)
        hi_i = min(lo_i + 1, s.size - 1)
        a, b = float(s[lo_i]), float(s[hi_i])
        out.append(a if a == b else a + (h - lo_i) * (b - a))
    return (out[0], out[1])


# --------------------------------------------------------------------------- profiles


def performance_profile(
    ratios_by_solver: Mapping[str, ArrayLike], taus: ArrayLike
) -> dict[str, FloatArray]:
    """Dolan-Moré performance profiles against the reference.

    Parameters
    ----------
    ratios_by_solver : mapping of str to array_like
        Per-instance cost ratios of each solver against the reference (``inf`` for a
        failure).
    taus : array_like, shape (t,)
        Ratio thresholds; values below 1 are meaningful here, since a policy can beat A*.

    Returns
    -------
    dict of str to ndarray, shape (t,)
        ``rho_s(tau)``: the fraction of the solver's instances with ``ratio <= tau``; a
        failure (``inf``) never counts. Non-decreasing in ``tau``, within ``[0, 1]``.

    Notes
    -----
    Dolan & Moré (Math. Programming 91, 2002) normalise by the best solver of each
    instance; here every solver is normalised by the fixed reference, so curves of
    different solvers read on the same axis ("within tau of A*").
    """
    t = np.asarray(taus, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"taus must be a non-empty 1-D array, got shape {t.shape}")
    if np.isnan(t).any():
        raise ValueError("taus must not contain NaN")
    out: dict[str, FloatArray] = {}
    for name, rat in ratios_by_solver.items():
        r = _ratios_1d(rat)
        if r.size == 0:
            raise ValueError(f"solver {name!r} has no ratios")
        s = np.sort(r[np.isfinite(r)])
        out[name] = np.searchsorted(s, t, side="right").astype(float) / r.size
    return out
