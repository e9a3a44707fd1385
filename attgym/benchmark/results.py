"""Stored benchmark results: one record per instance, one file per solver run (docs/design.md §8).

A :class:`RunResult` is what one solver (A*, a learned policy, a heuristic) produced on
one versioned suite, with the provenance a report must record: suite version, environment
id, package version, seed, machine and creation time. It round-trips through strict JSON
(no NaN, no infinity) unchanged, and :meth:`RunResult.save` writes it atomically, so a
reader never sees a half-written file.

Instances are identified by ``(suite, index)`` and checked by ``instance_hash``
(:attr:`attgym.Scenario.hash`), so results of different solvers are only ever compared on
the same instances.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from attgym.constants import COST_NAMES, ENV_ID
from attgym.io import atomic_write_bytes, atomic_write_text, dist_version, load_json, machine_info
from attgym.model.limits import is_bool, is_integer
from attgym.records import field_names, key_problems, record_dict

__all__ = [
    "COST_NAMES",
    "RESULTS_SCHEMA_VERSION",
    "TIMING_PROTOCOL",
    "InstanceResult",
    "RunResult",
    "atomic_write_bytes",
    "atomic_write_text",
    "machine_info",
]

#: Version of the JSON layout written by :meth:`RunResult.to_json`.
RESULTS_SCHEMA_VERSION = 1

#: How :func:`attgym.benchmark.runner.run_side_by_side` times solvers (recorded in
#: :attr:`RunResult.timing` and in every report that prints a speed-up).
TIMING_PROTOCOL = (
    "all solvers of an instance timed back to back in one process on one machine, "
    "instance by instance, in an alternating order (ABBA: forward on even instances, "
    "reversed on odd ones) so that load drifts favour none; speed-ups are per-instance "
    "ratios within that session, summarised by their median"
)

#: The cost names of docs/design.md §5.
InstanceKey = tuple[str, int]


# --------------------------------------------------------------------------- helpers


def _package_version() -> str:
    v = dist_version("attgym")
    if v is None:  # pragma: no cover - attgym is installed in every supported setup
        from attgym.constants import __version__

        v = __version__
    return v


def _check_str(name: str, v: Any, allow_empty: bool = False) -> str:
    if not isinstance(v, str):
        raise TypeError(f"{name} must be a str, got {type(v).__name__}")
    if not allow_empty and not v:
        raise ValueError(f"{name} must not be empty")
    return v


def _check_int(name: str, v: Any, minimum: int | None = None) -> int:
    if not is_integer(v):
        raise TypeError(f"{name} must be an int, got {type(v).__name__}")
    if minimum is not None and v < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {v}")
    return int(v)


def _check_float(name: str, v: Any) -> float:
    if is_bool(v):
        raise TypeError(f"{name} must be a real number, got bool")
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a real number, got {type(v).__name__}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {x}")
    return x


# --------------------------------------------------------------------------- InstanceResult


@dataclass(frozen=True)
class InstanceResult:
    """What one solver produced on one instance.

    Parameters
    ----------
    suite : str
        Suite name (``"test"``, ``"hard"``, ...).
    index : int
        Position of the instance in the suite, >= 0.
    instance_hash : str
        :attr:`attgym.Scenario.hash` of the instance; checked whenever two results of the
        same ``(suite, index)`` are compared.
    solver : str
        Solver label, e.g. ``"astar-effort-C1"``, ``"maskable_ppo:reference"``, ``"greedy"``.
    success : bool
        Whether the solver reached the goal.
    costs : dict of str to float
        ``{"C0", "C1", "C2"}`` (docs/design.md §5) of the final trajectory when ``success``;
        empty when not. Always finite (never NaN).
    wall_time_s : float
        Planning time for this instance, s: policy inference for a learned policy, the
        search for A*. >= 0.
    min_margin_deg : float or None
        Worst constraint margin of the continuous curve, deg (<= 0 is a violation);
        ``None`` when the instance has no constraints or the solver failed.
    steps : int
        Path length in waypoints - 1 (for a failure: the steps taken before it).
    expansions : int or None
        Node expansions of a search; ``None`` for solvers that do not search.
    waypoints : list of list of float or None
        The waypoint path, ``(k, 3)`` MRPs, if stored.
    failure : str or None
        Why the solver failed (``"truncated"``, ``"dead_end"``, ``"error: ..."``); ``None``
        exactly when ``success``.

    Raises
    ------
    TypeError, ValueError
        On a field of the wrong type or an inconsistent record (costs on a failure, a
        failure reason on a success, NaN costs, unknown cost names, ...).
    """

    suite: str
    index: int
    instance_hash: str
    solver: str
    success: bool
    costs: dict[str, float] = field(default_factory=dict)
    wall_time_s: float = 0.0
    min_margin_deg: float | None = None
    steps: int = 0
    expansions: int | None = None
    waypoints: list[list[float]] | None = None
    failure: str | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        _check_str("suite", self.suite)
        set_(self, "index", _check_int("index", self.index, 0))
        _check_str("instance_hash", self.instance_hash)
        _check_str("solver", self.solver)
        if not is_bool(self.success):
            raise TypeError(f"success must be a bool, got {type(self.success).__name__}")
        set_(self, "success", bool(self.success))
        where = f"{self.solver} on {self.suite}[{self.index}]"
        if not isinstance(self.costs, Mapping):
            raise TypeError(f"costs must be a dict, got {type(self.costs).__name__}")
        unknown = sorted(set(self.costs) - set(COST_NAMES))
        if unknown:
            raise ValueError(f"{where}: unknown cost names {unknown}; expected {COST_NAMES}")
        costs = {
            k: _check_float(f"{where}: costs[{k!r}]", self.costs[k])
            for k in COST_NAMES
            if k in self.costs
        }
        set_(self, "costs", costs)
        if self.success:
            if self.failure is not None:
                raise ValueError(f"{where}: a success has no failure reason, got {self.failure!r}")
        else:
            if costs:
                raise ValueError(
                    f"{where}: a failed instance has no costs (got {sorted(costs)}); "
                    "costs are recorded only for trajectories that reach the goal"
                )
            if self.failure is None:
                raise ValueError(
                    f"{where}: a failed instance needs a failure reason "
                    "('truncated', 'dead_end', 'error: ...')"
                )
            _check_str("failure", self.failure)
        wt = _check_float(f"{where}: wall_time_s", self.wall_time_s)
        if wt < 0.0:
            raise ValueError(f"{where}: wall_time_s must be >= 0, got {wt}")
        set_(self, "wall_time_s", wt)
        if self.min_margin_deg is not None:
            set_(
                self,
                "min_margin_deg",
                _check_float(f"{where}: min_margin_deg", self.min_margin_deg),
            )
        set_(self, "steps", _check_int("steps", self.steps, 0))
        if self.expansions is not None:
            set_(self, "expansions", _check_int("expansions", self.expansions, 0))
        if self.waypoints is not None:
            wp = self.waypoints
            if hasattr(wp, "tolist"):
                wp = wp.tolist()
            rows: list[list[float]] = []
            for r, row in enumerate(wp):
                vals = [_check_float(f"{where}: waypoints[{r}]", x) for x in row]
                if len(vals) != 3:
                    raise ValueError(f"{where}: waypoints[{r}] has {len(vals)} entries, not 3")
                rows.append(vals)
            set_(self, "waypoints", rows)

    @property
    def key(self) -> InstanceKey:
        """``(suite, index)``, the identity used to match results of different solvers."""
        return (self.suite, self.index)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (all fields)."""
        return record_dict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> InstanceResult:
        """Inverse of :meth:`to_dict`; unknown keys are an error."""
        extra, _ = key_problems(d, field_names(cls))
        if extra:
            raise ValueError(f"unknown InstanceResult fields {extra}")
        return cls(**dict(d))


# --------------------------------------------------------------------------- RunResult


@dataclass(frozen=True)
class RunResult:
    """All results of one solver on one suite, with provenance.

    Parameters
    ----------
    solver : str
        Solver label; every result carries the same one.
    suite : str
        Suite name; every result carries the same one.
    suite_version : int
        Version of the suite (:attr:`attgym.scenarios.Suite.version`).
    env_id : str
        Environment id, e.g. ``"attgym/ConstrainedSlew-v0"``.
    package_version : str
        attgym version that produced the results.
    seed : int or None
        Seed of the run (policy sampling, tie breaking); ``None`` for deterministic
        solvers.
    machine : dict
        :func:`machine_info` of the machine the run was timed on.
    created : str
        ISO 8601 creation time (UTC).
    results : tuple of InstanceResult
        One per instance, unique ``index``; stored sorted by index.
    timing : dict or None
        The timing session the run's wall times belong to (:data:`TIMING_PROTOCOL`):
        ``{"session": id, "protocol": text, "solvers": [...]}``. Two runs' times are
        divided (a speed-up) only when they share a session: timed in the same run on
        the same machine, interleaved (docs/design.md §8). ``None``: the times
        stand alone (e.g. a stored reference's), never divided by another run's.

    Notes
    -----
    Build a fresh run with :meth:`new`, which fills ``package_version``, ``machine`` and
    ``created``.
    """

    solver: str
    suite: str
    suite_version: int
    env_id: str
    package_version: str
    seed: int | None
    machine: dict[str, Any]
    created: str
    results: tuple[InstanceResult, ...]
    timing: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        _check_str("solver", self.solver)
        _check_str("suite", self.suite)
        object.__setattr__(self, "suite_version", _check_int("suite_version", self.suite_version))
        _check_str("env_id", self.env_id)
        _check_str("package_version", self.package_version)
        if self.seed is not None:
            object.__setattr__(self, "seed", _check_int("seed", self.seed))
        if not isinstance(self.machine, Mapping):
            raise TypeError(f"machine must be a dict, got {type(self.machine).__name__}")
        object.__setattr__(self, "machine", dict(self.machine))
        _check_str("created", self.created)
        res = tuple(self.results)
        seen: set[int] = set()
        for r in res:
            if not isinstance(r, InstanceResult):
                raise TypeError(f"results must be InstanceResult, got {type(r).__name__}")
            if r.solver != self.solver:
                raise ValueError(
                    f"result {r.suite}[{r.index}] is from solver {r.solver!r}, "
                    f"not the run's {self.solver!r}"
                )
            if r.suite != self.suite:
                raise ValueError(
                    f"result {r.suite}[{r.index}] belongs to suite {r.suite!r}, "
                    f"not the run's {self.suite!r}"
                )
            if r.index in seen:
                raise ValueError(f"{self.solver}: two results for {self.suite}[{r.index}]")
            seen.add(r.index)
        object.__setattr__(self, "results", tuple(sorted(res, key=lambda r: r.index)))
        if self.timing is not None:
            if not isinstance(self.timing, Mapping) or not isinstance(
                self.timing.get("session"), str
            ):
                raise TypeError(
                    f"timing must be a dict with a 'session' string, got {self.timing!r}"
                )
            object.__setattr__(self, "timing", dict(self.timing))

    def timed_with(self, other: RunResult) -> bool:
        """Whether this run's wall times and ``other``'s come from one timing session."""
        return (
            self.timing is not None
            and other.timing is not None
            and self.timing["session"] == other.timing["session"]
        )

    @classmethod
    def new(
        cls,
        solver: str,
        suite: str,
        suite_version: int,
        results: Sequence[InstanceResult],
        env_id: str = ENV_ID,
        seed: int | None = None,
        timing: Mapping[str, Any] | None = None,
    ) -> RunResult:
        """A run made now on this machine (fills version, machine and creation time)."""
        return cls(
            solver=solver,
            suite=suite,
            suite_version=suite_version,
            env_id=env_id,
            package_version=_package_version(),
            seed=seed,
            machine=machine_info(),
            created=datetime.now(UTC).isoformat(timespec="seconds"),
            results=tuple(results),
            timing=None if timing is None else dict(timing),
        )

    def __len__(self) -> int:
        return len(self.results)

    def by_key(self) -> dict[InstanceKey, InstanceResult]:
        """The results keyed by ``(suite, index)``."""
        return {r.key: r for r in self.results}

    @property
    def success_rate(self) -> float:
        """Share of instances solved (NaN for an empty run)."""
        if not self.results:
            return math.nan
        return sum(r.success for r in self.results) / len(self.results)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict, with the layout version under ``"schema"`` (``timing`` if set)."""
        return {"schema": RESULTS_SCHEMA_VERSION, **record_dict(self, omit_none=("timing",))}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RunResult:
        """Inverse of :meth:`to_dict`."""
        d = dict(d)
        schema = d.pop("schema", None)
        if schema != RESULTS_SCHEMA_VERSION:
            raise ValueError(
                f"unsupported results schema {schema!r}; this attgym reads {RESULTS_SCHEMA_VERSION}"
            )
        results = tuple(InstanceResult.from_dict(r) for r in d.pop("results"))
        return cls(results=results, **d)

    def to_json(self, indent: int | None = 1) -> str:
        """Strict JSON text (``allow_nan=False``: NaN or infinity can not slip in)."""
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False, sort_keys=False)

    @classmethod
    def from_json(cls, text: str) -> RunResult:
        """Inverse of :meth:`to_json`."""
        return cls.from_dict(load_json(text))

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write :meth:`to_json` to ``path`` atomically (temporary file + ``os.replace``)."""
        return atomic_write_text(path, self.to_json() + "\n")

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> RunResult:
        """Read a file written by :meth:`save`."""
        return cls.from_json(Path(path).read_text(encoding="utf-8"))
