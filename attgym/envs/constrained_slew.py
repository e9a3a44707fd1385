"""``attgym/ConstrainedSlew-v0``: constrained attitude slews as a graph walk (docs/design.md §7).

The agent walks the planner's MRP grid graph (:class:`attgym.model.mrp_grid.MRPGrid`) from the
start node to the goal node, one link per step; the reward is the paper's effort-A*
priority, telescoped, so that an episode's return is the (negated, scaled) extra cost of
its trajectory over the direct start-goal trajectory, the quantity A* minimises.
See :class:`ConstrainedSlewEnv` for the full specification.

This module holds the v0 environment, which ``attgym/ConstrainedSlew-v1``
(:mod:`attgym.envs.constrained_slew_v1`) subclasses; beside it,
:mod:`attgym.envs.instance` holds the per-instance set-up (cached by scenario hash),
:mod:`attgym.envs.transition` the compiled transition that every step calls (move,
cost, reward, mask, observation) and the slots of its arguments,
:mod:`attgym.envs.observation` and :mod:`attgym.envs.observation_kernels` the
observation's layout and compiled blocks, and :mod:`attgym.envs.spaces` the action
space and how an action is read. Their public names are re-exported here.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, ClassVar, Literal, SupportsFloat, SupportsInt

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from numpy.typing import NDArray

from attgym.constants import DEFAULT_COST, ENV_ID, OBJECTIVE_COSTS, CostName
from attgym.core.dynamics import c2_from_parts
from attgym.core.grid import N_SLOTS
from attgym.core.mrp import pair_distances
from attgym.envs import transition as tr
from attgym.envs.instance import (
    INSTANCE_CACHE_MIB,
    INSTANCE_CACHE_SIZE,
    ROLLOUT_SAMPLES,
    _Instance,
    _instance,
    clear_instance_cache,
)
from attgym.envs.observation import (
    CONE_FIELDS,
    MAX_WHEELS,
    _bounds,
    _Layout,
    observation_layout,
)
from attgym.envs.spaces import (
    SampledAction,
    SlotSpace,
    action_index,
    slot_description,
)
from attgym.model.limits import check_bool, is_finite_real, is_integer, short_repr
from attgym.model.objective import Objective
from attgym.model.scenario import Scenario
from attgym.scenarios.suites import Suite, get_suite

__all__ = [
    "CONE_FIELDS",
    "COSTS",
    "ENV_ID",
    "INSTANCE_CACHE_MIB",
    "INSTANCE_CACHE_SIZE",
    "MAX_STEPS",
    "MAX_WHEELS",
    "ROLLOUT_SAMPLES",
    "ConstrainedSlewEnv",
    "InvalidActionError",
    "SampledAction",
    "SlotSpace",
    "clear_instance_cache",
    "observation_layout",
]

FloatArray = NDArray[np.float64]

BoolArray = NDArray[np.bool_]

#: Reward costs accepted by the ``cost`` argument (those of an :class:`~attgym.Objective`).
COSTS = OBJECTIVE_COSTS

#: Largest ``max_steps`` (the episode arrays take about 32 bytes a step).
MAX_STEPS = 100_000


class InvalidActionError(ValueError):
    """A masked action (not a link of the current node) with ``invalid_action="raise"``."""


class ConstrainedSlewEnv(gym.Env[NDArray[np.float32], np.int64]):
    r"""Constrained spacecraft slew on the MRP grid graph (Calaon & Schaub, IAC-22).

    Description
    -----------
    One episode is one maneuver instance (:class:`~attgym.model.scenario.Scenario`: spacecraft
    and reaction wheels, keep-out / keep-in cones, start and goal attitudes and rates,
    initial wheel speeds, grid density ``N``). The agent sits on a node of the planner's
    MRP grid graph (:class:`~attgym.model.mrp_grid.MRPGrid` with the exact start and goal
    attitudes, docs/design.md §3) and each action moves it along one link to a neighbour.
    The visited nodes are the waypoints of a degree-4 B-spline attitude trajectory
    (docs/design.md §4) whose actuator effort (docs/design.md §5) is the objective: the same
    objective as effort A* (docs/design.md §6), so a policy and A* are scored on the same
    number.

    Action Space
    ------------
    ``Discrete(52)`` (:class:`SlotSpace`), the grid's link slots exactly: action
    ``s < 26`` moves to the node at key ``key + OFFSETS[s]``, action ``26 + s`` to the
    node at ``-key + OFFSETS[s]`` (a neighbour of the antipodal key, for boundary nodes
    on ``|sigma| = 1``; slots that repeat a regular link are masked), with ``OFFSETS``
    the 26 lattice offsets of :data:`attgym.core.grid.OFFSETS`. Every link of the
    current node is one action and every other action is masked: the mask is
    ``info["action_mask"]`` (bool, (52,)), :meth:`action_masks` (sb3-contrib
    ``MaskablePPO``) and observation entries 42-93. An action is a Python or NumPy
    integer (a 0-d integer array too); anything else (a float, a bool, a string) raises
    ``TypeError``. A masked action raises
    :class:`InvalidActionError` (``invalid_action="raise"``), or is a no-op costing
    ``invalid_action_penalty`` (``invalid_action="noop"``: the agent stays, the step
    counts towards truncation, ``info["invalid_action"]`` is True). An action outside
    ``0..51`` always raises ``ValueError``. ``action_space.sample()`` draws a valid
    action of the current node (:class:`SlotSpace`). Gymnasium's ``check_env`` steps an
    action sampled before a seeded reset, so run it with ``invalid_action="noop"``.

    Observation Space
    -----------------
    ``Box(low, high, (149 + 10 max_cones + 104 turn_features + 156 rollout_features,),
    float32)``, 229 entries by default; bounds are
    finite and fields without a natural bound are clipped to them. Frames: N inertial,
    B body at the current node, G body at the goal. ``H_ref = lambda_max(I_RW)
    omega_avg`` (N m s) and ``Omega_ref = H_ref / I_ws`` (rad/s) are the hub momentum of a
    slew at ``omega_avg`` and the wheel speed that stores it. Indices below are for the
    default ``max_cones = 8``; the cone rows start at 94 and the three progress entries
    follow them (:func:`observation_layout` gives the ranges for any ``max_cones``).

    =========  ====  ===================  =============================================  ===========
    Index      Size  Name                 Meaning (units, frame)                         Bounds
    =========  ====  ===================  =============================================  ===========
    0-2        3     ``sigma_BN``         attitude of the current node, MRP short set    [-1, 1]
    3-5        3     ``sigma_GB``         goal relative to current body, MRP short set   [-1, 1]
    6-8        3     ``sigma_BN_goal``    goal attitude, MRP short set                   [-1, 1]
    9-11       3     ``omega_BN_B``       body rate at the current node / omega_avg, B   [-20, 20]
    12-15      4     ``Omega``            wheel speeds / Omega_ref, 0-padded to 4        [-20, 20]
    16-18      3     ``omega_BN_B_goal``  goal body rate / omega_avg, G                  [-20, 20]
    19-22      4     ``wheel_present``    1 for each of the M wheels, then 0             [0, 1]
    23-34      12    ``Gs_B``             spin axis of wheel m at 23+3m, B, 0-padded     [-1, 1]
    35-40      6     ``inertia``          I_RW / lambda_max: xx, yy, zz, xy, xz, yz, B   [-1, 1]
    41         1     ``grid_step``        lattice spacing 1/(N-1), MRP units             [0, 1]
    42-93      52    ``action_mask``      1 where the action is a link (valid)           [0, 1]
    94-173     80    ``cones``            ``max_cones`` rows of 10, see below            [-1, 1]
    174        1     ``steps``            steps taken / step limit                       [0, 1]
    175        1     ``distance``         MRP distance d(current, goal) (design §3)      [0, 2]
    176        1     ``cost_to_date``     (p(n) - p(start)) / scale = -(return so far)   [-100, 100]
    177-228    52    ``slot_progress``    per action: (d(target, goal) - d(current,      [-4, 4]
                                          goal)) / grid_step, 0 where masked
    229-280    52    ``slot_turn``        only with ``turn_features``: per action, cos   [-1, 1]
                                          of the angle between the link's MRP step and
                                          the MRP rate at the node (0 at rest, masked)
    281-332    52    ``slot_goal_turn``   only with ``turn_features``: per action, cos   [-1, 1]
                                          of the angle between the link's step and the
                                          step from its target to the goal
    next 52    52    ``slot_rollout``     only with ``rollout_features``: per action,    [-100, 100]
                                          (R(a) - p(n)) / scale, 0 where not rated
    next 52    52    ``slot_rollout_rank``  only with ``rollout_features``: per action,  [0, 1]
                                          (R(a) - min R) / (max R - min R) over the
                                          rated actions (0 if all tie), 1 where not
    next 52    52    ``slot_rollout_best``  only with ``rollout_features``: 1 for the    [0, 1]
                                          rated action(s) of least R (within 1e-9
                                          relative: ties are all marked), 0 elsewhere
    =========  ====  ===================  =============================================  ===========

    ``R(a)``, the *rollout cost* of action ``a``, is the cost of the trajectory through
    ``{start, ..., n, target(a)}`` completed by the metric shortest path on the grid from
    ``target(a)`` to the goal (the graph distance of docs/design.md §3; the completion may cross
    visited nodes): the priority the path would have if it went on along the shortest
    path, a one-step rollout of the metric planner. It is evaluated like ``p`` but with
    :data:`ROLLOUT_SAMPLES` quadrature samples (``cost="metric"``: the path length plus
    the link plus the graph distance). The *rated* actions are the valid ones whose
    target is nearer the goal in graph distance than the current node (all valid actions
    if none is): a link away from the goal is never the first link of a shortest
    completion, and skipping them halves the work. The three blocks follow
    ``slot_goal_turn`` (or ``slot_progress`` without ``turn_features``) and cost one
    trajectory evaluation per rated action each step (about 0.1 ms a step on the
    near-shortest paths of a good policy, more on the long prefixes of a random walk:
    ``bench/bench_env.py``); at the goal no action is rated. Greedy on
    ``slot_rollout_rank`` matches effort A*'s C1 on the median ``test`` instance.

    ``omega_BN_B`` and ``Omega`` are the state at the current node's time on the
    intermediate trajectory ``{start, ..., current, goal}`` (the one that defines the
    reward); at the start they are the initial state. With ``cost="metric"`` no
    trajectory is fitted and both are 0. Cone row ``r`` (entries ``94 + 10 r + k``; one
    row per keep-out cone and per keep-in boresight, in the order of
    ``scenario.constraints``; unused rows are 0):

    ======  ======================  ================================================
    k       Name                    Meaning
    ======  ======================  ================================================
    0-2     ``boresight_B``         body-frame boresight (unit)
    3-5     ``direction_B``         object direction at the current node, ``[BN] d_N``
    6       ``cos_half_angle``      cos(beta)
    7       ``keep_in``             1 for a keep-in row, 0 for keep-out
    8       ``extra_boresight``     1 if a further boresight of the previous row's keep-in
    9       ``valid``               1 for a used row
    ======  ======================  ================================================

    A keep-out row is violated when ``boresight_B . direction_B >= cos_half_angle``; a
    keep-in (its rows together) holds when one of its rows has
    ``boresight_B . direction_B >= cos_half_angle``.

    Rewards
    -------
    ``r_t = -(p(n_{t+1}) - p(n_t)) / scale``, with ``p(n)`` the cost of the trajectory
    fitted through ``{start, ..., n, goal}`` (the goal not repeated when ``n`` is the goal;
    ``p(start)`` the direct ``{start, goal}`` trajectory), evaluated by
    :class:`~attgym.model.costs.CostModel`; the cost is ``cost``: ``"C1"`` (N m s, eq. 27),
    ``"C2"`` (J, eq. 29, at ``eta``), ``"C0"`` (N m s, eq. 26), or ``"metric"``:
    ``p(n)`` = path length so far + d(n, goal) (MRP distance, docs/design.md §3; for ablations).
    The return of an episode that reaches the goal is ``-(C(path) - C(direct)) / scale``
    exactly (``info["episode_return_check"]``); a truncated episode's return is
    ``-(p(n_T) - C(direct)) / scale``. ``scale = max(|C(direct)|, 0.01 C_ref)``, per
    instance (``info["scale"]``), with ``C_ref = H_ref`` for C0 and C1, ``H_ref^2 / I_ws``
    for C2 (the wheel energy of a slew at ``omega_avg``) and 1 for metric: returns are
    relative extra costs, comparable across instances, and the floor guards
    near-zero direct costs (C2 with initial wheel speeds can be near 0 or negative). A
    masked action with ``invalid_action="noop"`` gives ``-invalid_action_penalty``.
    ``cost="C2"`` with ``eta = 1`` is refused: C2(1) is fixed by the end states (docs/design.md §5).

    Starting State
    --------------
    The start node of the instance (its exact start attitude), with the instance's
    initial rate and wheel speeds. The instance is ``scenario``; or, from ``suite``,
    instance ``index``, or one drawn uniformly by the environment's ``np_random`` at each
    reset (``reset(seed=s)`` gives the same episode for the same ``s``). ``reset``
    options: ``{"scenario": Scenario}`` or ``{"index": i}`` (suite mode) for one episode.
    An instance whose goal is unreachable from its start is an error at its set-up.

    Episode End
    -----------
    Termination: the agent reaches the goal node (``info["is_success"]`` True;
    ``info["path_cost"]``, ``info["path_costs"]`` and ``info["episode_return_check"]``
    are then set). Truncation: ``max_steps`` steps without reaching the goal (no-op steps
    count); default ``4 (N - 1)`` per instance, 2.6 times the most links of a metric
    shortest path on the ``train``, ``test``, ``hard`` and ``paper`` suites
    (``1.5 (N - 1)``), so detours fit. The environment truncates itself (the id is
    registered without a ``TimeLimit``), so ``gymnasium.make`` and direct construction
    behave the same. Dead ends: with the default ``mask_visited=False`` every reachable
    node has a valid action (links are undirected and the goal is reachable), so none
    occur. With ``mask_visited=True`` the actions to visited nodes are masked too; at a
    node whose links all lead to visited nodes they are unmasked again (backtracking is
    allowed) and ``info["dead_end"]`` is True: a dead end never ends the episode.
    After the end (or before the first ``reset``), ``step`` raises
    :class:`gymnasium.error.ResetNeeded` (Gymnasium's convention): call ``reset`` first.
    The vector environments and Stable-Baselines3 reset automatically and never do this.

    Arguments
    ---------
    ===========================  ============  ================================================
    Argument                     Default       Meaning
    ===========================  ============  ================================================
    ``scenario``                 ``None``      fixed instance (a Scenario); excludes ``suite``
    ``suite``                    ``None``      suite name or Suite; None = "train" unless fixed
    ``suite_size``               ``None``      instances of the named suite (default its size)
    ``index``                    ``None``      fixed suite instance; None = drawn per reset
    ``cost``                     ``'C1'``      reward cost: "C1", "C2", "C0" or "metric"
    ``eta``                      ``None``      C2 regeneration efficiency; None = scenario's
    ``max_steps``                ``None``      step limit, 1..100000; None = 4 (N - 1)
    ``invalid_action``           ``'raise'``   masked action: "raise" or "noop" (penalised)
    ``invalid_action_penalty``   ``0.1``       reward cost of a no-op step (reward units)
    ``mask_visited``             ``False``     also mask links to visited nodes
    ``max_cones``                ``8``         cone rows of the observation
    ``turn_features``            ``False``     add the per-action turn cosines (104 entries)
    ``rollout_features``         ``False``     add the per-action rollout costs (156 entries)
    ``render_mode``              ``None``      None, "rgb_array" or "ansi"
    ===========================  ============  ================================================

    Info
    ----
    Every step and reset: ``node`` (int), ``action_mask`` (bool (52,)), ``cost`` (p of
    the current node), ``cost_direct``, ``scale``, ``steps``, ``dead_end``,
    ``invalid_action``, ``is_success``. Reset also: ``scenario_hash``, ``instance``
    (suite index, -1 otherwise), ``max_steps``. At the episode's end: ``node_path``
    (int array of visited nodes); on success also ``path_cost`` (C of the final
    trajectory, or its length for metric), ``path_costs`` (``{"C0", "C1", "C2",
    "length"}``) and ``episode_return_check`` = ``-(path_cost - cost_direct) / scale``.

    Attributes
    ----------
    objective : Objective
        ``cost`` and ``eta`` as one :class:`~attgym.model.objective.Objective`, with the
        feasibility rule of success: ``"waypoints"`` in v0 (the grid's nodes keep every
        constraint; the curve is not checked), ``"continuous"`` in v1 (margin 0).
        :attr:`cost` and :attr:`eta` are its fields.

    Version History
    ---------------
    * v0: initial release (attgym 0.1). Optional observation blocks added since, both off
      by default (the default environment is unchanged): ``turn_features``,
      ``rollout_features``.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array", "ansi"], "render_fps": 4}  # noqa: RUF012

    #: The feasibility rule of success (:attr:`objective`): v0 checks the waypoints only.
    feasibility: ClassVar[str] = "waypoints"

    objective: Objective
    cost: str
    eta: float | None
    index: int | None
    max_steps: int | None
    invalid_action: str
    invalid_action_penalty: float
    mask_visited: bool
    max_cones: int
    _layout: _Layout
    _mask: BoolArray
    _metric: bool
    _inst: _Instance | None
    _inst_index: int
    _wp: FloatArray
    _nodes: NDArray[np.int64]
    _visited: BoolArray
    _targets_row: NDArray[np.integer[Any]]
    _state: FloatArray
    _scenario: Scenario
    _fixed_hash: str
    _p0: int
    #: The episode's scalars (:mod:`attgym.envs.transition`'s ``IV_``/``FV_``/``CFG_``
    #: slots), read through the ``_node``, ``_p``, ... properties.
    _iv: NDArray[np.int64]
    _fv: FloatArray
    _cfg: NDArray[np.int64]
    _parts_buf: FloatArray
    #: The compiled transition's per-instance and per-episode structures.
    _I: tr.InstanceData
    _E: tr.EpisodeData | None
    #: v1's feasibility features (never set in v0): decision margins (rad) of the
    #: completions checked at the observation of path length ``_checks_at``, by link
    #: target: ``_known_m[:_n_known]`` for the nodes ``_known_j[:_n_known]``.
    _known_j: NDArray[np.int64]
    _known_m: FloatArray
    #: The rated candidates and rollout costs of the observation at path length
    #: ``IV_RATED_AT`` (fitted costs): ``_rated_c[:n]`` of ``_rated_j[:n]``.
    _rated_j: NDArray[np.int64]
    _rated_c: FloatArray

    def __init__(
        self,
        scenario: Scenario | None = None,
        suite: str | Suite | None = None,
        suite_size: int | None = None,
        index: int | None = None,
        cost: CostName = DEFAULT_COST,
        eta: float | None = None,
        max_steps: int | None = None,
        invalid_action: Literal["raise", "noop"] = "raise",
        invalid_action_penalty: float = 0.1,
        mask_visited: bool = False,
        max_cones: int = 8,
        turn_features: bool = False,
        rollout_features: bool = False,
        render_mode: str | None = None,
    ) -> None:
        objective = Objective(cost, eta, type(self).feasibility)
        if max_steps is not None and (not is_integer(max_steps) or not 1 <= max_steps <= MAX_STEPS):
            raise ValueError(
                f"max_steps={short_repr(max_steps)} must be None or an integer in [1, {MAX_STEPS}]"
            )
        if invalid_action not in ("raise", "noop"):
            raise ValueError(f"invalid_action={invalid_action!r} must be 'raise' or 'noop'")
        if not is_finite_real(invalid_action_penalty) or float(invalid_action_penalty) < 0.0:
            raise ValueError(
                f"invalid_action_penalty={invalid_action_penalty!r} must be a finite number >= 0"
            )
        check_bool("mask_visited", mask_visited)
        if not is_integer(max_cones) or not 1 <= max_cones <= 64:
            raise ValueError(f"max_cones={max_cones!r} must be an integer in [1, 64]")
        check_bool("turn_features", turn_features)
        check_bool("rollout_features", rollout_features)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode={render_mode!r} must be None or one of "
                f"{self.metadata['render_modes']}"
            )

        self._fixed: Scenario | None = None
        self._suite: Suite | None = None
        if scenario is not None:
            if not isinstance(scenario, Scenario):
                raise TypeError(
                    f"scenario must be an attgym.Scenario, got {type(scenario).__name__}"
                )
            if suite is not None or suite_size is not None or index is not None:
                raise ValueError(
                    "pass either scenario= (one fixed instance) or "
                    "suite=/suite_size=/index=, not both"
                )
            self._fixed = scenario
        else:
            if isinstance(suite, Suite):
                if suite_size is not None:
                    raise ValueError(
                        "suite_size applies to a suite given by name, not to a Suite object"
                    )
                self._suite = suite
            elif suite is None or isinstance(suite, str):
                self._suite = get_suite("train" if suite is None else suite, suite_size)
            else:
                raise TypeError(
                    f"suite must be a suite name or a Suite, got {type(suite).__name__}"
                )
            if index is not None:
                self._suite.check_index(index)  # raises on a bad index
                index = int(index) % len(self._suite)

        self.objective = objective
        self.cost = objective.cost
        self.eta = objective.eta
        self.index = index
        self.max_steps = None if max_steps is None else int(max_steps)
        self.invalid_action = invalid_action
        self.invalid_action_penalty = float(invalid_action_penalty)
        self.mask_visited = bool(mask_visited)
        self.max_cones = int(max_cones)
        self.turn_features = bool(turn_features)
        self.rollout_features = bool(rollout_features)
        self.render_mode = render_mode
        self._layout = _Layout(
            self.max_cones,
            self.turn_features,
            self.rollout_features,
            self._feasibility_obs(),
            self._link_margin_obs(),
        )
        self._p0 = self._layout.progress.start
        low, high = _bounds(self._layout)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space: SlotSpace = SlotSpace()
        self._mask = np.zeros(N_SLOTS, dtype=bool)
        self._known_j = np.zeros(2 * N_SLOTS + 1, dtype=np.int64)
        self._known_m = np.zeros(2 * N_SLOTS + 1)
        self._rated_j = np.zeros(N_SLOTS, dtype=np.int64)
        self._rated_c = np.zeros(N_SLOTS)
        self._parts_buf = np.zeros(4)
        self.action_space._live_mask = self._mask.view(np.int8)
        self._metric = objective.is_metric
        # The episode's scalars (attgym.envs.transition's IV_/FV_/CFG_ slots).
        self._iv = np.zeros(tr.IV_SIZE, dtype=np.int64)
        self._iv[[tr.IV_CHECKS_AT, tr.IV_RATED_AT]] = -1
        self._fv = np.zeros(tr.FV_SIZE)
        self._cfg = tr.new_config(self._layout, objective, self.mask_visited)
        self._inst: _Instance | None = None
        self._inst_index = -1
        self._source: tuple[str, int] | str = ""
        self._wp = np.empty((0, 3))
        self._nodes = np.empty(0, dtype=np.int64)
        self._visited = np.zeros(0, dtype=bool)
        self._state = np.zeros(0)
        self._E = None
        self._targets_row = np.full(N_SLOTS, -1, dtype=np.int16)
        self._ended: bool = True  # until the first reset
        self._started: bool = False
        if self._fixed is not None:
            self._fixed_hash = self._fixed.hash
            self._set_instance(self._fixed, self._fixed_hash, -1, "fixed")

    # -- set-up ------------------------------------------------------------------------------
    def _feasibility_obs(self) -> bool:
        """Whether the observation has the feasibility blocks (v0: never)."""
        return False

    def _link_margin_obs(self) -> bool:
        """Whether the observation has the ``slot_link_margin`` block (v0: never)."""
        return False

    def _set_instance(
        self, scenario: Scenario, key_hash: str, index: int, source: tuple[str, int] | str
    ) -> None:
        eta = self.objective.eta_for(scenario)
        inst = _instance(scenario, key_hash, eta, self._layout)
        self._inst = inst
        self._scenario = scenario
        self._source = source
        self._inst_index = index
        limit = inst.max_steps_default if self.max_steps is None else self.max_steps
        self._iv[tr.IV_LIMIT] = limit
        self._fv[tr.FV_P_DIRECT] = inst.p_direct(self.cost)
        self._fv[tr.FV_SCALE] = inst.scale(self.cost)
        self._I = inst.data
        # The episode arrays grow to the largest instance seen and are kept.
        grown = self._E is None
        if self._wp.shape[0] < limit + 2:
            self._wp = np.empty((limit + 2, 3))
            self._nodes = np.empty(limit + 1, dtype=np.int64)
            grown = True
        if self._visited.shape[0] < len(inst.sigma):
            self._visited = np.zeros(len(inst.sigma), dtype=bool)
            grown = True
        if self._state.shape[0] != inst.state0.shape[0]:
            self._state = np.zeros(inst.state0.shape[0])
            grown = True
        if grown:
            self._E = self._episode_data()

    def prepare_instances(self, indices: Iterable[int] | None = None) -> int:
        """Set up the instances this environment resets to now, so that no reset pays for it.

        Each instance's set-up (its problem graph, observation block and compiled
        arrays, about a millisecond) is kept in the process-wide instance cache
        (:data:`INSTANCE_CACHE_SIZE` instances, :data:`INSTANCE_CACHE_MIB` MiB), shared
        by every environment of the process. Training calls it once, so that its
        resident memory is flat from the start. Episodes are not affected.

        Parameters
        ----------
        indices : iterable of int, optional
            Suite indices (default the whole suite; an environment of one fixed
            scenario sets that one up).

        Returns
        -------
        int
            Instances set up (already cached ones included).
        """
        if self._suite is None:
            return 1  # the fixed scenario was set up by the constructor
        idx = range(len(self._suite)) if indices is None else indices
        n = 0
        for i in idx:
            j = self._suite.check_index(i)
            sc = self._suite[j]
            eta = self.objective.eta_for(sc)
            _instance(sc, self._suite.hash_of(j), eta, self._layout).data  # noqa: B018
            n += 1
        return n

    def _episode_data(self) -> tr.EpisodeData:
        """The compiled transition's view of this environment's episode arrays."""
        return tr.new_episode_data(
            self._wp, self._nodes, self._visited, self._mask, self._known_j, self._known_m,
            self._rated_j, self._rated_c, self._state, self._parts_buf, self._iv, self._fv,
            self._cfg,
        )  # fmt: skip

    # -- the episode's scalars (views of the compiled transition's arrays) -------------------
    @property
    def _node(self) -> int:
        return int(self._iv[tr.IV_NODE])

    @property
    def _n_path(self) -> int:
        return int(self._iv[tr.IV_N_PATH])

    @property
    def _steps(self) -> int:
        return int(self._iv[tr.IV_STEPS])

    @property
    def _limit(self) -> int:
        return int(self._iv[tr.IV_LIMIT])

    @property
    def _dead_end(self) -> bool:
        return bool(self._iv[tr.IV_DEAD_END])

    @property
    def _n_known(self) -> int:
        return int(self._iv[tr.IV_N_KNOWN])

    @property
    def _checks_at(self) -> int:
        return int(self._iv[tr.IV_CHECKS_AT])

    @property
    def _p(self) -> float:
        return float(self._fv[tr.FV_P])

    @property
    def _p_direct(self) -> float:
        return float(self._fv[tr.FV_P_DIRECT])

    @property
    def _scale(self) -> float:
        return float(self._fv[tr.FV_SCALE])

    @property
    def _parts(self) -> FloatArray | None:
        """The last fitted trajectory's full parts (None if only C1 was integrated)."""
        return self._parts_buf.copy() if self._iv[tr.IV_HAS_PARTS] else None

    def _choose(self, options: dict[str, Any] | None) -> None:
        if options:
            unknown = sorted(set(options) - {"scenario", "index"})
            if unknown:
                raise ValueError(f"unknown reset option(s) {unknown}; valid: 'scenario', 'index'")
            if "scenario" in options and "index" in options:
                raise ValueError("reset options 'scenario' and 'index' exclude each other")
            if "scenario" in options:
                sc = options["scenario"]
                if not isinstance(sc, Scenario):
                    raise TypeError(
                        f"options['scenario'] must be a Scenario, got {type(sc).__name__}"
                    )
                self._set_instance(sc, sc.hash, -1, "option")
                return
            if "index" in options:
                if self._suite is None:
                    raise ValueError(
                        "options['index'] needs a suite; this environment has a fixed scenario"
                    )
                i = self._suite.check_index(options["index"])
                self._set_instance(self._suite[i], self._suite.hash_of(i), i, ("index", i))
                return
        if self._fixed is not None:
            if self._source != "fixed":
                self._set_instance(self._fixed, self._fixed_hash, -1, "fixed")
            return
        assert self._suite is not None
        i = self.index if self.index is not None else int(self.np_random.integers(len(self._suite)))
        if self._source != ("index", i):
            self._set_instance(self._suite[i], self._suite.hash_of(i), i, ("index", i))

    # -- Gymnasium API -----------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start an episode at the instance's start node (see Starting State)."""
        super().reset(seed=seed)
        self._choose(options)
        inst = self._inst
        assert inst is not None
        self._ended = False
        self._started = True
        self._count_checks()
        obs, dead_end = tr.reset_episode(self._I, self._E)
        self._targets_row = inst.targets[inst.i_start]
        info = self._info(dead_end, False, False)
        info["scenario_hash"] = inst.key_hash
        info["instance"] = self._inst_index
        info["max_steps"] = self._limit
        return obs, info

    def step(
        self, action: SupportsInt
    ) -> tuple[NDArray[np.float32], SupportsFloat, bool, bool, dict[str, Any]]:
        """Move along the link ``action`` of the current node (see Action Space)."""
        if self._ended:
            raise ResetNeeded(
                "the episode has ended (terminated or truncated): call env.reset() before "
                "env.step()"
                if self._started
                else "call env.reset() before the first env.step()"
            )
        a = action_index(action)
        target = int(self._targets_row[a]) if 0 <= a < N_SLOTS else -1
        if target < 0 or not self._mask[a]:
            if type(action) is SampledAction:  # drawn at another node: same-ranked valid one
                valid = np.flatnonzero(self._mask)
                if valid.size:
                    a = int(valid[min(int(action.u * valid.size), valid.size - 1)])
                    return self._transition(int(self._targets_row[a]))
            return self._invalid(a)
        return self._transition(target)

    def _transition(
        self, target: int
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Advance to ``target`` (a valid link): the one transition of every execution path.

        :func:`attgym.envs.transition.transition` (compiled) moves, costs, masks and
        observes; this adds ``info`` and the episode-end entries.
        """
        obs, reward, at_goal, truncated, dead_end = tr.transition(self._I, self._E, target)
        self._targets_row = self._inst.targets[target]  # type: ignore[union-attr]
        info = self._info(dead_end, False, at_goal)
        if at_goal or truncated:
            reward = self._episode_end(info, reward, at_goal)
        return obs, reward, at_goal, truncated, info

    def _invalid(self, a: int) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        inst = self._inst
        assert inst is not None
        if not 0 <= a < N_SLOTS:
            raise ValueError(f"action {a} is not in the action space Discrete({N_SLOTS})")
        if self.invalid_action == "raise":
            key = tuple(int(x) for x in inst.keys[self._node])
            valid = np.flatnonzero(self._mask).tolist()
            why = (
                "it is not a link of the grid"
                if self._targets_row[a] < 0
                else "its target was already visited (mask_visited=True)"
            )
            raise InvalidActionError(
                f"action {a} (to {slot_description(a)}) is masked at node {self._node} "
                f"(key {key}): {why}. "
                f"Valid actions here: {valid}. Take actions from info['action_mask'] / "
                "env.action_masks() (MaskablePPO), or pass invalid_action='noop' to make masked "
                "actions a penalised no-op."
            )
        self._iv[tr.IV_STEPS] += 1
        truncated = self._steps >= self._limit
        info = self._info(self._dead_end, True, False)
        reward = -self.invalid_action_penalty
        if truncated:
            reward = self._episode_end(info, reward, False)
        return self._observe(), reward, False, truncated, info

    def _episode_end(
        self, info: dict[str, Any], reward: float, at_goal: bool, margin: float | None = None
    ) -> float:
        """End the episode: add the episode-end entries to ``info``; return the reward.

        ``margin``: v1's certified margin (rad) of the final trajectory if the caller
        computed it (the batched environment,
        :func:`attgym.envs.transition.batch_final_margins`).
        """
        self._ended = True
        self._finish(info, at_goal)
        return reward

    def _observe(self) -> NDArray[np.float32]:
        """The observation of the current node (:func:`attgym.envs.transition.observe`)."""
        return tr.observe(self._I, self._E)

    def _count_checks(self) -> None:
        """Add the episode's certified curve checks to the instance checker's count."""
        n = int(self._iv[tr.IV_CHECKS])
        if n and self._inst is not None:
            self._inst.curve_checker.checks += n
        self._iv[tr.IV_CHECKS] = 0

    def _known_margin(self, node: int, at: int) -> float | None:
        """The kept decision margin of the completion through ``node`` (or None).

        Only margins checked at the observation of path length ``at`` count.
        """
        if self._checks_at != at:
            return None
        known = self._known_j
        for q in range(self._n_known):  # a handful: a loop beats NumPy's call overhead
            if known[q] == node:
                return float(self._known_m[q])
        return None

    def _info(self, dead_end: bool, invalid: bool, success: bool) -> dict[str, Any]:
        return {
            "node": self._node,
            "action_mask": self._mask.copy(),
            "cost": self._p,
            "cost_direct": self._p_direct,
            "scale": self._scale,
            "steps": self._steps,
            "dead_end": dead_end,
            "invalid_action": invalid,
            "is_success": success,
        }

    def _finish(self, info: dict[str, Any], success: bool) -> None:
        """Episode-end entries of ``info``."""
        inst = self._inst
        assert inst is not None
        self._count_checks()
        nodes = self._nodes[: self._n_path].copy()
        info["node_path"] = nodes
        if not success:
            return
        parts = self._parts
        if parts is None or self._metric:
            parts, _ = inst.cost_model.parts(np.ascontiguousarray(inst.sigma[nodes]), 0)
        d = np.empty(nodes.size - 1)  # pair_distances: mrp_distance's bits, compiled
        pair_distances(inst.sigma[nodes[:-1]], inst.sigma[nodes[1:]], d)
        length = float(np.sum(d))
        info["path_costs"] = {
            "C0": float(parts[0]),
            "C1": float(parts[1]),
            "C2": float(c2_from_parts(parts[2], parts[3], inst.eta)),
            "length": length,
        }
        info["path_cost"] = self._p
        info["episode_return_check"] = -(self._p - self._p_direct) / self._scale

    def action_masks(self) -> BoolArray:
        """Valid actions at the current node, bool (52,) (sb3-contrib ``MaskablePPO``)."""
        return self._mask.copy()

    # -- accessors ---------------------------------------------------------------------------
    @property
    def scenario(self) -> Scenario:
        """The current instance."""
        if self._inst is None:
            raise RuntimeError("no instance yet: call reset() first")
        return self._scenario

    @property
    def node(self) -> int:
        """Current grid node index."""
        return int(self._node)

    @property
    def node_path(self) -> NDArray[np.int64]:
        """Visited nodes of the episode so far, start first."""
        return self._nodes[: self._n_path].copy()

    @property
    def waypoints(self) -> FloatArray:
        """Attitudes ``sigma_BN`` of the visited nodes, (k, 3)."""
        assert self._inst is not None
        return self._inst.sigma[self._nodes[: self._n_path]].copy()

    @property
    def start_goal_nodes(self) -> tuple[int, int]:
        """Grid node indices of the start and the goal of the current instance."""
        assert self._inst is not None
        return self._inst.i_start, self._inst.i_goal

    # -- rendering ---------------------------------------------------------------------------
    def render(self) -> NDArray[np.uint8] | str | None:
        """``"rgb_array"``: boresight path on the unit sphere; ``"ansi"``: a text summary."""
        if self.render_mode is None:
            gym.logger.warn(
                "render() called without a render_mode; pass render_mode='rgb_array' or 'ansi'"
            )
            return None
        if self._inst is None:
            raise RuntimeError("render() needs an episode: call reset() first")
        if self.render_mode == "ansi":
            return self._render_ansi()
        from attgym.envs.rendering import render_rgb

        nodes = self._nodes[: self._n_path]
        return render_rgb(
            self._scenario, self._inst.sigma[nodes], self._inst.sigma_goal, self._title()
        )

    def _title(self) -> str:
        inst = self._inst
        assert inst is not None
        name = self._scenario.name or inst.key_hash
        return f"{name}  step {self._steps}/{self._limit}  cost {self.cost} = {self._p:.6g}"

    def _render_ansi(self) -> str:
        inst = self._inst
        assert inst is not None
        key = tuple(int(x) for x in inst.keys[self._node])
        sig = ", ".join(f"{x:+.4f}" for x in inst.sigma[self._node])
        return (
            f"ConstrainedSlew-v0 | {self._title()}\n"
            f"  node {self._node} key {key} sigma_BN [{sig}]  "
            f"d(goal) {inst.d_goal[self._node]:.4f}\n"
            f"  start {inst.i_start} goal {inst.i_goal}  "
            f"path {self._nodes[: self._n_path].tolist()}\n"
            f"  return so far {-(self._p - self._p_direct) / self._scale:+.6f}  "
            f"(scale {self._scale:.6g}, direct {self._p_direct:.6g})  "
            f"valid actions {int(self._mask.sum())}/{N_SLOTS}\n"
        )

    # -- pickling ----------------------------------------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_E"] = state["_I"] = None  # numba structures: rebuilt from the arrays
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.action_space._live_mask = self._mask.view(np.int8)
        if self._inst is not None:
            self._I = self._inst.data
            self._E = self._episode_data()
