"""The comparison of one policy with the reference: :func:`compare` and its records.

:func:`compare` pairs a policy's run with the reference's instance by instance
(:func:`attgym.benchmark.metrics.paired_costs`) and gathers everything a report shows:
success rate, cost ratios and wall times with stratified bootstrap intervals
(:mod:`attgym.benchmark.metrics`), constraint violations, per-stratum statistics and the
per-instance rows. It returns a :class:`Comparison`, a frozen record whose
:meth:`~Comparison.to_dict` is the JSON of ``attgym evaluate``'s ``*-compare.json`` and of
a report's ``runs[*].compare``; the nested records (:class:`Estimate`,
:class:`RatioStats`, :class:`TimeStats`, :class:`WallTimes`, :class:`ViolationStats`,
:class:`StratumStats`, :class:`InstanceComparison`) read back with ``from_dict``.
:func:`wheel_cone_strata` gives the usual strata ``(wheel count, cone count)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from attgym.benchmark.metrics import (
    Statistic,
    _fmt_keys,
    iqm,
    paired_costs,
    stratified_bootstrap_ci,
    summary,
)
from attgym.benchmark.results import InstanceKey, InstanceResult, RunResult
from attgym.core.ties import TIE_RTOL
from attgym.model.objective import Objective
from attgym.records import from_fields, record_dict

__all__ = [
    "Comparison",
    "Estimate",
    "InstanceComparison",
    "RatioStats",
    "StratumStats",
    "TimeStats",
    "ViolationStats",
    "WallTimes",
    "compare",
    "wheel_cone_strata",
]

FloatArray = NDArray[np.float64]

Strata = Mapping[InstanceKey, Hashable] | Callable[[InstanceResult], Hashable]


def wheel_cone_strata(suite: str, scenarios: Iterable[Any]) -> dict[InstanceKey, tuple[int, int]]:
    """Strata ``(wheel count, cone count)`` of a suite's instances, for :func:`compare`.

    Parameters
    ----------
    suite : str
        Suite name (the ``suite`` of the results).
    scenarios : iterable of Scenario
        The suite's instances in index order (an :class:`attgym.scenarios.Suite` works).

    Returns
    -------
    dict
        ``{(suite, index): (spacecraft.M, len(constraints))}``.
    """
    return {
        (suite, i): (int(sc.spacecraft.M), len(sc.constraints)) for i, sc in enumerate(scenarios)
    }


def _labels(strata: Strata | None, results: Sequence[InstanceResult]) -> list[Hashable] | None:
    if strata is None:
        return None
    if callable(strata):
        return [strata(r) for r in results]
    missing = [r.key for r in results if r.key not in strata]
    if missing:
        raise ValueError(f"strata has no label for {_fmt_keys(missing)}")
    return [strata[r.key] for r in results]


def _f(x: float) -> float | None:
    """A JSON-friendly float: NaN and infinities become None."""
    x = float(x)
    return x if math.isfinite(x) else None


# --------------------------------------------------------------------------- the comparison


Interval = tuple[float | None, float | None]


def _interval(x: Sequence[Any]) -> Interval:
    lo, hi = x
    return (lo, hi)


@dataclass(frozen=True)
class Estimate:
    """A statistic and its bootstrap confidence interval (``None`` where undefined)."""

    value: float | None
    ci: Interval

    def to_dict(self) -> dict[str, Any]:
        """``{"value", "ci"}`` (the interval as a list)."""
        return record_dict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Estimate:
        """Inverse of :meth:`to_dict`."""
        return from_fields(cls, d, {"ci": _interval})


@dataclass(frozen=True)
class RatioStats:
    """Cost ratios over the solved instances: mean, median, IQM (with CIs), min, max."""

    mean: Estimate
    median: Estimate
    iqm: Estimate
    min: float | None
    max: float | None

    def to_dict(self) -> dict[str, Any]:
        """JSON form (keys as the attributes)."""
        return record_dict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RatioStats:
        """Inverse of :meth:`to_dict`."""
        return from_fields(cls, d, dict.fromkeys(("mean", "median", "iqm"), Estimate.from_dict))


@dataclass(frozen=True)
class TimeStats:
    """Statistics of per-instance wall times, s (all None without times)."""

    median: float | None
    mean: float | None
    p90: float | None
    max: float | None
    total: float | None

    @classmethod
    def of(cls, t: FloatArray) -> TimeStats:
        """The statistics of the times ``t``."""
        if t.size == 0:
            return cls(None, None, None, None, None)
        return cls(
            _f(np.median(t)), _f(t.mean()), _f(np.percentile(t, 90)), _f(t.max()), _f(t.sum())
        )

    def to_dict(self) -> dict[str, Any]:
        """``{"median", "mean", "p90", "max", "total"}``."""
        return record_dict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TimeStats:
        """Inverse of :meth:`to_dict`."""
        return from_fields(cls, d)


@dataclass(frozen=True)
class WallTimes:
    """Planning times of the policy and of the side-by-side timed reference, speed-up."""

    policy: TimeStats
    reference: TimeStats
    speedup_median: float | None
    speedup_ci: Interval
    timing: Mapping[str, Any] | None

    def to_dict(self) -> dict[str, Any]:
        """JSON form (keys as the attributes)."""
        return record_dict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> WallTimes:
        """Inverse of :meth:`to_dict`."""
        return from_fields(
            cls,
            d,
            {
                "policy": TimeStats.from_dict,
                "reference": TimeStats.from_dict,
                "speedup_ci": _interval,
            },
        )


@dataclass(frozen=True)
class ViolationStats:
    """Goal reached through a continuous curve that violates a constraint (a failure)."""

    count: int
    share_of_solved: float | None
    worst_margin_deg: float | None
    instances: tuple[InstanceKey, ...]

    @classmethod
    def of(cls, results: Sequence[InstanceResult]) -> ViolationStats:
        """The violations among ``results``."""
        solved = [r for r in results if r.success]
        margins = [r.min_margin_deg for r in solved if r.min_margin_deg is not None]
        bad = [r.key for r in solved if r.min_margin_deg is not None and r.min_margin_deg <= 0.0]
        return cls(
            len(bad),
            len(bad) / len(solved) if solved else None,
            min(margins) if margins else None,
            tuple(bad),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON form (``instances`` as ``[suite, index]`` lists)."""
        return record_dict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ViolationStats:
        """Inverse of :meth:`to_dict`."""
        return from_fields(
            cls, d, {"instances": lambda v: tuple((str(k[0]), int(k[1])) for k in v)}
        )


@dataclass(frozen=True)
class StratumStats:
    """One stratum's instances, success rate and ratios."""

    n: int
    success_rate: float | None
    median_ratio: float | None
    iqm_ratio: float | None

    def to_dict(self) -> dict[str, Any]:
        """JSON form (keys as the attributes)."""
        return record_dict(self)


@dataclass(frozen=True)
class InstanceComparison:
    """One scored instance: the policy's and the reference's cost and time."""

    suite: str
    index: int
    instance_hash: str
    success: bool
    ratio: float | None
    policy_cost: float | None
    reference_cost: float | None
    policy_wall_time_s: float | None
    reference_wall_time_s: float | None
    policy_min_margin_deg: float | None
    failure: str | None

    def to_dict(self) -> dict[str, Any]:
        """JSON form (keys as the attributes, in this order)."""
        return record_dict(self)


#: Where :meth:`Comparison.to_dict` writes the fields not under their own name.
_COMPARISON_KEYS = {
    "violations_policy": ("violations", "policy"),
    "violations_reference": ("violations", "reference"),
}


@dataclass(frozen=True)
class Comparison:
    """What :func:`compare` finds about one policy against the reference.

    :meth:`to_dict` is the JSON of ``attgym evaluate``'s ``*-compare.json`` and of the
    report's ``runs[*].compare`` (its keys are described in :func:`compare`);
    :meth:`from_dict` reads it back. ``comparison["key"]`` reads the JSON form's entry
    (for readers of the former dict).
    """

    solver: str
    reference_solver: str
    suite: str
    suite_version: int
    cost: str
    n_instances: int
    n_reference_failed: int
    n_policy_only: int
    n_scored: int
    n_solved: int
    success_rate: Estimate
    compliant_success_rate: Estimate
    beats: Estimate
    ties: Estimate
    ratio: RatioStats
    wall_time_s: WallTimes
    violations_policy: ViolationStats
    violations_reference: ViolationStats
    strata: Mapping[str, StratumStats]
    bootstrap: Mapping[str, Any]
    instances: tuple[InstanceComparison, ...]

    def to_dict(self) -> dict[str, Any]:
        """The JSON-able dict (undefined numbers are ``None``).

        The keys are the attributes', except that the two violation statistics are
        grouped under ``"violations": {"policy", "reference"}``.
        """
        return record_dict(self, keys=_COMPARISON_KEYS)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Comparison:
        """Inverse of :meth:`to_dict` (e.g. a report's ``runs[*].compare``)."""
        return from_fields(
            cls,
            d,
            {
                **dict.fromkeys(
                    ("success_rate", "compliant_success_rate", "beats", "ties"), Estimate.from_dict
                ),
                "ratio": RatioStats.from_dict,
                "wall_time_s": WallTimes.from_dict,
                "violations_policy": ViolationStats.from_dict,
                "violations_reference": ViolationStats.from_dict,
                "strata": lambda v: {k: StratumStats(**s) for k, s in v.items()},
                "bootstrap": dict,
                "instances": lambda v: tuple(InstanceComparison(**i) for i in v),
            },
            keys=_COMPARISON_KEYS,
        )

    def __getitem__(self, key: str) -> Any:
        return self.to_dict()[key]


def compare(
    policy: RunResult,
    reference: RunResult,
    cost: str | Objective,
    strata: Strata | None = None,
    n_boot: int = 2000,
    alpha: float = 0.05,
    seed: int = 0,
    timing_reference: RunResult | None = None,
) -> Comparison:
    """Everything a report needs about one policy against the reference.

    Parameters
    ----------
    policy, reference : RunResult
        Runs on the same instances (see :func:`paired_costs`).
    cost : {"C0", "C1", "C2"} or Objective
        The compared cost (an objective's cost).
    strata : mapping or callable, optional
        Stratum of each instance for the bootstrap: a mapping ``(suite, index) -> label``
        (e.g. :func:`wheel_cone_strata`) or a callable of the policy's
        :class:`InstanceResult`. Default: one stratum.
    n_boot, alpha, seed
        Bootstrap settings (:func:`stratified_bootstrap_ci`).
    timing_reference : RunResult, optional
        The reference solver timed side by side with the policy in the same session
        (:func:`attgym.benchmark.runner.run_side_by_side`); the speed-up divides its
        times by the policy's. Without it (or from another session) no speed-up is
        computed: the timing protocol never divides a fresh time by a stored one.

    Returns
    -------
    Comparison
        Whose :meth:`~Comparison.to_dict` is JSON-able (undefined numbers are ``None``):

        - ``solver``, ``reference_solver``, ``suite``, ``suite_version``, ``cost``;
        - ``n_instances`` (in both runs), ``n_reference_failed`` (left out),
          ``n_policy_only`` (solved by the policy where the reference failed), ``n_scored``
          (reference solved), ``n_solved`` (of those, solved by the policy);
        - ``success_rate`` (feasible success,
          :func:`~attgym.benchmark.metrics.feasible_success`),
          ``compliant_success_rate`` (the same number, kept for old readers),
          ``beats``, ``ties``: ``{"value", "ci"}`` over the scored instances;
        - ``ratio``: ``{"mean", "median", "iqm"}`` each ``{"value", "ci"}`` over the
          solved instances, plus ``min``, ``max``;
        - ``wall_time_s``: ``{"policy", "reference"}`` statistics (median, mean, p90,
          max, total) over the scored instances (``reference`` from
          ``timing_reference``, all None without it), ``speedup_median`` (median over
          instances of ``t_reference / t_policy``) with its ``ci`` (None without a
          timing reference), and ``timing`` (the session and protocol, or None);
        - ``violations``: policy and reference counts of instances where the goal was
          reached through a continuous curve that violates a constraint
          (``min_margin_deg <= 0``; these are failures), their share of the goal
          reached, and the worst margin (the depth);
        - ``strata``: per stratum ``n``, ``success_rate``, ``median_ratio``;
        - ``bootstrap``: ``n_boot``, ``alpha``, ``seed``, ``n_strata``;
        - ``instances``: per scored instance ``suite``, ``index``, ``ratio`` (``None``
          for a failure), ``success``, policy and reference cost and wall time.
    """
    pc = paired_costs(policy, reference, cost)
    cost = pc.cost
    r = pc.ratios
    n = r.size
    s = summary(r)
    labels = _labels(strata, pc.policy)
    solved = np.isfinite(r)
    sol_labels = (
        None if labels is None else [lab for lab, ok in zip(labels, solved, strict=True) if ok]
    )
    boot = {"n_boot": n_boot, "alpha": alpha, "seed": seed}

    def ci(values: FloatArray, lab: Sequence[Hashable] | None, stat: Statistic) -> Interval:
        if values.size == 0:
            return (None, None)
        lo, hi = stratified_bootstrap_ci(values, lab, stat, n_boot=n_boot, alpha=alpha, seed=seed)
        return (_f(lo), _f(hi))

    fin = r[solved]
    compliant = np.array(
        [
            ok and (p.min_margin_deg is None or p.min_margin_deg > 0.0)
            for ok, p in zip(solved, pc.policy, strict=True)
        ],
        dtype=float,
    )
    beats = (r < 1.0 - TIE_RTOL).astype(float)
    ties = (np.abs(r - 1.0) <= TIE_RTOL).astype(float)

    t_pol = np.array([p.wall_time_s for p in pc.policy], dtype=float)
    timed = timing_reference is not None
    if timing_reference is not None:
        if not policy.timed_with(timing_reference):
            raise ValueError(
                f"{policy.solver} and the timing reference {timing_reference.solver} were not "
                "timed in the same session: a speed-up needs both timings from one run "
                "(attgym.benchmark.runner.run_side_by_side)"
            )
        by_key = timing_reference.by_key()
        missing = [k for k in pc.keys if k not in by_key]
        if missing:
            raise ValueError(
                f"the timing reference {timing_reference.solver} lacks {_fmt_keys(missing)}"
            )
        t_ref = np.array([by_key[k].wall_time_s for k in pc.keys], dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            speed = np.where(t_pol > 0, t_ref / np.where(t_pol > 0, t_pol, 1.0), np.inf)
        speed = np.where((t_pol == 0) & (t_ref == 0), 1.0, speed)
    else:
        t_ref = np.zeros(0)
        speed = np.zeros(0)

    per_stratum: dict[str, StratumStats] = {}
    if labels is not None:
        uniq = list(dict.fromkeys(labels))
        try:
            uniq = sorted(uniq)  # type: ignore[type-var]
        except TypeError:  # labels of mixed types keep their first-appearance order
            pass
        for lab in uniq:
            m = np.array([x == lab for x in labels])
            fr = r[m][np.isfinite(r[m])]
            per_stratum[str(lab)] = StratumStats(
                n=int(m.sum()),
                success_rate=_f(fr.size / m.sum()),
                median_ratio=_f(np.median(fr)) if fr.size else None,
                iqm_ratio=_f(iqm(fr)) if fr.size else None,
            )

    def stat_block(name: str) -> Estimate:
        return Estimate(_f(s[name]), ci(fin, sol_labels, name))  # type: ignore[arg-type]

    return Comparison(
        solver=policy.solver,
        reference_solver=reference.solver,
        suite=reference.suite,
        suite_version=reference.suite_version,
        cost=cost,
        n_instances=pc.n_instances,
        n_reference_failed=pc.n_reference_failed,
        n_policy_only=len(pc.policy_only_keys),
        n_scored=n,
        n_solved=int(solved.sum()),
        success_rate=Estimate(_f(s["success_rate"]), ci(solved.astype(float), labels, "mean")),
        compliant_success_rate=Estimate(
            _f(compliant.mean()) if n else None, ci(compliant, labels, "mean")
        ),
        beats=Estimate(_f(s["beats"]), ci(beats, labels, "mean")),
        ties=Estimate(_f(s["ties"]), ci(ties, labels, "mean")),
        ratio=RatioStats(
            mean=stat_block("mean"),
            median=stat_block("median"),
            iqm=stat_block("iqm"),
            min=_f(s["min"]),
            max=_f(s["max"]),
        ),
        wall_time_s=WallTimes(
            policy=TimeStats.of(t_pol),
            reference=TimeStats.of(t_ref),
            speedup_median=_f(np.median(speed)) if n and timed else None,
            speedup_ci=ci(speed, labels, "median") if timed else (None, None),
            timing=None if timing_reference is None else timing_reference.timing,
        ),
        violations_policy=ViolationStats.of(pc.policy),
        violations_reference=ViolationStats.of(pc.reference),
        strata=per_stratum,
        bootstrap={**boot, "n_strata": len(per_stratum) if labels is not None else 1},
        instances=tuple(
            InstanceComparison(
                suite=k[0],
                index=k[1],
                instance_hash=p.instance_hash,
                success=p.success,
                ratio=_f(r[i]),
                policy_cost=_f(pc.policy_cost[i]),
                reference_cost=_f(pc.reference_cost[i]),
                policy_wall_time_s=p.wall_time_s,
                reference_wall_time_s=float(t_ref[i]) if timed else None,
                policy_min_margin_deg=p.min_margin_deg,
                failure=p.failure,
            )
            for i, (k, p) in enumerate(zip(pc.keys, pc.policy, strict=True))
        ),
    )
