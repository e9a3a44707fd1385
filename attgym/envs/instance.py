"""The per-instance set-up of the environment, cached by scenario hash.

Per-instance constants (the link table, the per-node observation block, the compiled
:class:`~attgym.model.costs.CostModel`, the direct cost) are kept in a process-wide LRU
cache keyed by scenario hash, bounded by :data:`INSTANCE_CACHE_SIZE` instances and
:data:`INSTANCE_CACHE_MIB` MiB, so resets on the instances of a suite are cheap after
their first use. The grid, its endpoints and its
reachability come from the scenario's problem graph (:func:`attgym.model.problem.problem_graph`).
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np
import scipy.sparse.csgraph
from numpy.typing import NDArray

from attgym.constants import COST_NAMES
from attgym.core.feasibility import PackedCones
from attgym.core.grid import BOUNDARY_TOL, N_SLOTS, OFFSETS
from attgym.core.ties import tie_round_array
from attgym.envs.observation import (
    CONE_BORESIGHT,
    CONE_COS,
    CONE_DIRECTION,
    CONE_EXTRA,
    CONE_FIELDS,
    CONE_KEEP_IN,
    CONE_VALID,
    LINK_MARGIN_FRACTIONS,
    LINK_MARGIN_SCALE_DEG,
    MAX_WHEELS,
    _bounds,
    _Layout,
)
from attgym.envs.observation_kernels import link_margin_table, node_block
from attgym.envs.transition import InstanceData, new_instance_data
from attgym.model.certification import CurveChecker
from attgym.model.constraints import KeepOut
from attgym.model.costs import CostModel
from attgym.model.problem import problem_graph
from attgym.model.scenario import Scenario

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


#: Stand-in cone arrays for the compiled rollout block of a scenario without constraints.
NO_CONES = PackedCones(
    np.zeros((0, 3)),
    np.zeros(0),
    np.zeros(0, dtype=np.int64),
    np.zeros((0, 3)),
    np.zeros(1, dtype=np.int64),
)

#: The lattice slot of the opposite offset: slot ``s`` from a node and
#: ``REVERSE_SLOT[s]`` from its target are the same link.
REVERSE_SLOT = np.array(
    [int(np.flatnonzero((OFFSETS == -o).all(axis=1))[0]) for o in OFFSETS], dtype=np.int64
)
REVERSE_SLOT.flags.writeable = False

#: Most instances the process-wide set-up cache keeps.
INSTANCE_CACHE_SIZE = 8192

#: Most memory the process-wide set-up cache keeps, MiB (:attr:`_Instance.nbytes`: about
#: 0.17 MiB an instance of ``train``, so its 3000 instances take about 500 MiB; measured
#: by ``bench/bench_reset.py``). Past either bound the least recently used instance is
#: evicted.
INSTANCE_CACHE_MIB = 1024.0

#: Relative floor of the reward scale (times the reference cost, see the Rewards section).
SCALE_FLOOR = 0.01

#: Quadrature samples of the trajectories behind the ``rollout_features`` block (the
#: reward keeps the scenario's own ``samples``). Measured: a candidate's evaluation takes
#: about 20 us at 100 samples and 8-10 us at 20-30, and a greedy one-step lookahead on C1
#: chose paths of the same median cost on ``test`` at 12, 30 and 100 samples.
ROLLOUT_SAMPLES = 20


class _Instance:
    """Per-scenario constants of the environment (cached; read-only after set-up)."""

    def __init__(self, scenario: Scenario, key_hash: str, eta: float, lay: _Layout) -> None:
        sc = scenario.spacecraft
        self.scenario_constraints = tuple(scenario.constraints)
        self.key_hash = key_hash
        self.layout = lay
        if sc.M > MAX_WHEELS:
            raise ValueError(
                f"the observation holds at most {MAX_WHEELS} wheels; this spacecraft has {sc.M}"
            )
        rows: list[
            tuple[tuple[float, float, float], tuple[float, float, float], float, bool, bool]
        ] = []
        for c in scenario.constraints:
            if isinstance(c, KeepOut):
                rows.append((c.boresight_B, c.direction_N, c.half_angle, False, False))
            else:
                for m, b in enumerate(c.boresights_B):
                    rows.append((b, c.direction_N, c.half_angle, True, m > 0))
        if len(rows) > lay.max_cones:
            raise ValueError(
                f"scenario {scenario.name or scenario.hash!r} has {len(rows)} cone rows (one per "
                f"keep-out cone and per keep-in boresight); the observation holds "
                f"max_cones={lay.max_cones}: pass a larger max_cones"
            )
        pg = problem_graph(scenario)
        grid, i0, i1 = pg.grid, pg.i_start, pg.i_goal
        if not pg.reachable:
            raise ValueError(
                f"scenario {scenario.name or scenario.hash!r}: the goal node is not reachable from "
                f"the start node in the constrained grid (N={scenario.N}); the episode could "
                "never succeed (relax the constraints or change N)"
            )
        K = len(grid)
        self.scenario = scenario
        self.i_start, self.i_goal = int(i0), int(i1)
        self.sigma: FloatArray = np.ascontiguousarray(grid.sigma, dtype=np.float64)
        self.sigma_goal: FloatArray = self.sigma[i1].copy()
        self.keys = grid.keys
        # int16 for every instance (one compiled type): K <= 32399 nodes at N_MAX = 20;
        # the grid's own (read-only), built from its free flags without its links
        self.targets = grid.slot_table()
        # Per-node observation block [sigma_BN, sigma_GB, d_B of every cone row] and the
        # distance of every node to the goal, in one compiled pass.
        d_N = np.array([r[1] for r in rows], dtype=np.float64).reshape(-1, 3)
        self.node_obs = np.empty((K, 6 + 3 * len(rows)), dtype=np.float32)
        self.d_goal: FloatArray = np.empty(K)
        node_block(self.sigma, self.i_goal, d_N, self.node_obs, self.d_goal)
        self.n_rows = len(rows)
        self.d_direct = float(self.d_goal[i0])
        self.inv_step = float(scenario.N - 1)  # 1 / grid_step
        self.N = scenario.N
        self.max_steps_default = 4 * (scenario.N - 1)

        # References: hub momentum and wheel energy of a slew at omega_avg.
        lam = float(np.linalg.eigvalsh(sc.I_RW).max())
        self.omega_avg = scenario.omega_avg
        self.H_ref = lam * scenario.omega_avg
        self.E_ref = self.H_ref**2 / sc.I_ws
        self.Omega_ref = self.H_ref / sc.I_ws
        self.eta = eta
        self.cost_model = CostModel(scenario, eta=eta)
        self._curve_checker: CurveChecker | None = None  # curve_checker, built on first use
        #: The step's model for a C1 reward: C1 and the state alone (the same bits).
        self.c1_model = CostModel(scenario, eta=eta, alone="C1")
        #: The direct start-goal path, shape (2, 3); its cost is fitted on first use
        #: (:meth:`p_direct`), by the model of the cost asked for.
        self.direct: FloatArray = np.ascontiguousarray(self.sigma[[i0, i1]])
        self._p_direct: dict[str, float] = {}
        self.M = sc.M
        self.state0: FloatArray = np.array(
            list(scenario.omega_BN_B_start) + list(scenario.Omega_start or ())
        )
        #: Observation units of the state [omega_BN_B (3), Omega (M)]: 1/omega_avg, 1/Omega_ref.
        self.state_scale: FloatArray = np.array(
            [1.0 / scenario.omega_avg] * 3 + [sc.I_ws / (lam * scenario.omega_avg)] * sc.M
        )

        # Scenario-constant part of the observation (dynamic fields left at zero).
        t = np.zeros(lay.size, dtype=np.float64)
        t[lay.sigma_goal] = self.sigma_goal
        t[lay.omega_goal] = np.array(scenario.omega_BN_B_goal) / scenario.omega_avg
        t[lay.wheel_present.start : lay.wheel_present.start + sc.M] = 1.0
        Gs = sc.Gs_B_array
        for m in range(sc.M):
            t[lay.spin_axes.start + 3 * m : lay.spin_axes.start + 3 * m + 3] = Gs[:, m]
        J = sc.I_RW / lam
        t[lay.inertia] = (J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2])
        t[lay.grid_step] = 1.0 / (scenario.N - 1)
        for r, (b_B, _, beta, keep_in, extra) in enumerate(rows):
            a = lay.cones.start + CONE_FIELDS * r
            row = t[a : a + CONE_FIELDS]  # a view
            row[CONE_BORESIGHT] = b_B
            row[CONE_COS] = math.cos(beta)
            row[CONE_KEEP_IN] = float(keep_in)
            row[CONE_EXTRA] = float(extra)
            row[CONE_VALID] = 1.0
        low, high = _bounds(lay)
        self.template = np.clip(t, low, high).astype(np.float32)
        self.rows_cols = np.array(
            [
                lay.cones.start + CONE_FIELDS * r + k
                for r in range(len(rows))
                for k in range(CONE_DIRECTION.start, CONE_DIRECTION.stop)
            ],
            dtype=np.intp,
        )

        # link_margin_features: every link's worst margin along its straight MRP segment.
        self.link_margin = np.zeros((K if lay.margins else 0, N_SLOTS), dtype=np.float32)
        if lay.margins:
            # the checker's packed cones (it is built for every instance with constraints)
            cones = self.curve_checker.cones if self.scenario_constraints else NO_CONES
            link_margin_table(
                self.sigma, self.targets, REVERSE_SLOT, cones,
                np.array(LINK_MARGIN_FRACTIONS), BOUNDARY_TOL,
                math.radians(LINK_MARGIN_SCALE_DEG), self.link_margin,
            )  # fmt: skip

        # rollout_features: the metric shortest-path tree towards the goal (next hop and
        # graph distance of every node) and a cheaper cost model for the completions.
        self.next_hop = np.zeros(0, dtype=np.int64)
        self.d_graph = np.zeros(0)
        self.d_graph_key = np.zeros(0)  # tie keys of d_graph, for "nearer" (no float ==)
        self.rollout_model: CostModel | None = None
        #: The rollout model of each trajectory cost, by
        #: :attr:`~attgym.model.objective.Objective.cost_index` (0 C0, 1 C1, 2 C2): the
        #: cost alone where the kernel integrates it alone (the same bits); C2's is
        #: :attr:`rollout_model` (every part).
        self.rollout_models: dict[int, CostModel] = {}
        #: Certified check of the rollout completions (v1's feasibility_features), or None.
        self.rollout_checker: CurveChecker | None = None
        self._data: InstanceData | None = None
        if lay.feasible and scenario.constraints:
            self.rollout_checker = self.curve_checker
        if lay.rollout:
            dist, pred = scipy.sparse.csgraph.dijkstra(
                grid.adjacency(), directed=False, indices=i1, return_predecessors=True
            )
            pred[i1] = i1
            self.next_hop = np.ascontiguousarray(pred, dtype=np.int64)
            self.d_graph = np.ascontiguousarray(dist, dtype=np.float64)
            self.d_graph_key = tie_round_array(self.d_graph)
            fast = scenario.replace(samples=min(scenario.samples, ROLLOUT_SAMPLES))
            self.rollout_models = {
                k: CostModel(fast, eta=eta, alone=name) for k, name in enumerate(COST_NAMES)
            }
            self.rollout_model = self.rollout_models[COST_NAMES.index("C2")]  # every part

    @property
    def curve_checker(self) -> CurveChecker:
        """Certified check of this instance's curves (built once, on first use)."""
        if self._curve_checker is None:
            self._curve_checker = self.cost_model.curve_checker(self.scenario_constraints)
        return self._curve_checker

    @property
    def data(self) -> InstanceData:
        """The arrays of the compiled transition (:mod:`attgym.envs.transition`), built once."""
        if self._data is None:
            c1 = self.c1_model.args
            roll = self.rollout_models
            # The certified checker of the instance's curves (None without constraints):
            # the rollout block checks with it when the layout has feasibility_features
            # (rollout_checker), the batched episode end always.
            chk = self.curve_checker if self.scenario_constraints else None

            def f64(a: FloatArray) -> FloatArray:
                return np.ascontiguousarray(a, dtype=np.float64)

            self._data = new_instance_data(
                self.sigma, self.sigma_goal, self.targets, self.d_goal, f64(self.d_graph),
                f64(self.d_graph_key), self.next_hop, self.template, self.node_obs,
                self.rows_cols, self.link_margin, f64(self.state0), f64(self.state_scale),
                self.i_start, self.i_goal, self.inv_step, float(self.eta),
                self.cost_model.args, c1,
                roll[0].args if roll else c1, roll[1].args if roll else c1,
                roll[2].args if roll else c1,
                self.rollout_checker is not None, chk is not None,
                chk.par if chk is not None else c1.par,
                chk.cones if chk is not None else NO_CONES,
                chk.mu if chk is not None else 0.0, chk.tol if chk is not None else 0.0,
            )  # fmt: skip
        return self._data

    def __reduce__(self) -> tuple[object, ...]:
        # Pickled by its arguments: unpickling gives the process's cached instance (built
        # again where absent, the same numbers), whose arrays have the read-only flags, and
        # so the compiled types, of every other instance; copied arrays would lose them.
        return (_instance, (self.scenario, self.key_hash, self.eta, self.layout))

    def p_direct(self, cost: str) -> float:
        """Priority of the start node: cost of the direct start-goal trajectory (or distance).

        Fitted once per cost: C1 by the C1 model (C1 alone, the same bits), the others by
        the model of every part.
        """
        if cost == "metric":
            return self.d_direct
        p = self._p_direct.get(cost)
        if p is None:
            model = self.c1_model if cost == "C1" else self.cost_model
            parts, _ = model.parts(self.direct, 0)
            p = self._p_direct[cost] = float(self.cost_model.select(parts, cost))
        return p

    def scale(self, cost: str) -> float:
        """Reward scale: ``max(|p_direct|, SCALE_FLOOR * reference)``."""
        ref = {"C0": self.H_ref, "C1": self.H_ref, "C2": self.E_ref, "metric": 1.0}[cost]
        return max(abs(self.p_direct(cost)), SCALE_FLOOR * ref)

    @property
    def nbytes(self) -> int:
        """Bytes of the instance's own arrays (those it shares with its grid excluded)."""
        own = (
            self.sigma,
            self.targets,
            self.d_goal,
            self.node_obs,
            self.template,
            self.link_margin,
        )
        extra = (self.next_hop, self.d_graph, self.d_graph_key)
        return sum(int(a.nbytes) for a in own + extra)


_CACHE: OrderedDict[tuple[str, float, _Layout], _Instance] = OrderedDict()
_CACHE_BYTES = [0]


def _instance(scenario: Scenario, key_hash: str, eta: float, lay: _Layout) -> _Instance:
    key = (key_hash, eta, lay)
    inst = _CACHE.get(key)
    if inst is None:
        inst = _Instance(scenario, key_hash, eta, lay)
        _CACHE[key] = inst
        _CACHE_BYTES[0] += inst.nbytes
        limit = INSTANCE_CACHE_MIB * 2**20
        while len(_CACHE) > 1 and (len(_CACHE) > INSTANCE_CACHE_SIZE or _CACHE_BYTES[0] > limit):
            _, old = _CACHE.popitem(last=False)
            _CACHE_BYTES[0] -= old.nbytes
    else:
        _CACHE.move_to_end(key)
    return inst


def instance_cache_info() -> dict[str, float]:
    """Instances and MiB the process-wide instance cache holds, and its bounds."""
    return {
        "instances": len(_CACHE),
        "mib": _CACHE_BYTES[0] / 2**20,
        "max_instances": INSTANCE_CACHE_SIZE,
        "max_mib": INSTANCE_CACHE_MIB,
    }


def clear_instance_cache() -> None:
    """Empty the process-wide instance cache."""
    _CACHE.clear()
    _CACHE_BYTES[0] = 0
