"""The environment's transition in one compiled call: the single and the batched paths.

:class:`~attgym.envs.constrained_slew.ConstrainedSlewEnv` keeps, per instance, the
read-only arrays of its set-up in an :class:`InstanceData` and, per environment, the
episode's mutable arrays in an :class:`EpisodeData`: numba structures that a compiled
function receives as one pointer each. :func:`reset_episode`, :func:`transition` and
:func:`observe` are the whole episode logic below the Gymnasium API (the move along a
link, the cost and reward, the mask, the observation with its rollout and feasibility
blocks); the environment's ``reset``/``step`` validate the action, call one of them and
build ``info``, and the batched environment calls the same functions for each of its
instances. They call the kernels the Python step called before, in the same order with
the same arguments, so the observations, rewards and infos keep their bits.

The episode's scalars live in three small arrays that the environment reads as NumPy
views: ``iv`` (int64, the ``IV_*`` slots), ``fv`` (float64, ``FV_*``) and ``cfg``
(int64, ``CFG_*``: the environment's arguments and observation layout, fixed while
the arrays are).

No input checks: the environment builds every argument and validates actions first.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit, prange, types
from numba.experimental import structref
from numpy.typing import NDArray

from attgym.core import feasibility as fk
from attgym.core.dynamics import c2_mix
from attgym.core.mrp import mrp_dist
from attgym.core.paths import path_costs
from attgym.core.ties import TIE_RTOL
from attgym.envs import observation_kernels as ok
from attgym.envs.observation import COST_BOUND, RATE_BOUND, SLOT_PROGRESS_BOUND, _Layout

if TYPE_CHECKING:
    from attgym.model.objective import Objective

__all__ = [
    "EpisodeData",
    "InstanceData",
    "batch_final_margins",
    "batch_gather",
    "batch_goal_distances",
    "batch_targets",
    "batch_transition",
    "new_config",
    "observe",
    "reset_episode",
    "transition",
]

# -- slots of EpisodeData.iv (int64) --------------------------------------------------------
IV_NODE = 0  #: current node
IV_N_PATH = 1  #: nodes on the path so far (start included)
IV_STEPS = 2  #: steps taken (no-op steps included)
IV_LIMIT = 3  #: step limit of the episode
IV_N_KNOWN = 4  #: decision margins kept (known_j / known_m)
IV_CHECKS_AT = 5  #: path length of the observation that checked them (-1: none)
IV_N_RATED = 6  #: rated candidates kept (rated_j / rated_c)
IV_RATED_AT = 7  #: path length of the observation that rated them (-1: none)
IV_DEAD_END = 8  #: 1 if the current node is a dead end (mask_visited)
IV_HAS_PARTS = 9  #: 1 if ``parts`` holds the last trajectory's full parts
IV_CHECKS = 10  #: certified curve checks not yet counted on the instance's checker
IV_SIZE = 11

# -- slots of EpisodeData.fv (float64) ------------------------------------------------------
FV_P = 0  #: priority p(n) of the current node (the path cost so far, see Rewards)
FV_LENGTH = 1  #: metric length of the path so far
FV_P_DIRECT = 2  #: p of the start node
FV_SCALE = 3  #: reward scale
FV_SIZE = 4

# -- slots of EpisodeData.cfg (int64) -------------------------------------------------------
CFG_METRIC = 0  #: 1 for cost "metric"
CFG_COL = 1  #: the cost, Objective.cost_index: 0 C0, 1 C1 (parts 0, 1), 2 C2, 3 metric
CFG_MASK_VISITED = 2
CFG_MASK_START = 3  #: observation layout offsets ...
CFG_P0 = 4
CFG_PROGRESS_START = 5
CFG_TURN_START = 6  #: -1 without turn_features
CFG_NODE_COLS = 7
CFG_STATE_START = 8
CFG_ROLLOUT = 9  #: 1 with rollout_features
CFG_A0 = 10
CFG_R0 = 11
CFG_B0 = 12
CFG_FB = 13  #: start of slot_rollout_feasible_best, -1 without feasibility_features
CFG_LM = 14  #: start of slot_link_margin, -1 without link_margin_features
CFG_SIZE = 15


def new_config(lay: _Layout, objective: Objective, mask_visited: bool) -> NDArray[np.int64]:
    """The ``cfg`` slots (``CFG_*``) of an environment: its arguments and layout offsets."""
    cfg = np.zeros(CFG_SIZE, dtype=np.int64)
    cfg[CFG_METRIC] = objective.is_metric
    cfg[CFG_COL] = objective.cost_index
    cfg[CFG_MASK_VISITED] = mask_visited
    cfg[CFG_MASK_START] = lay.mask.start
    cfg[CFG_P0] = lay.progress.start
    cfg[CFG_PROGRESS_START] = lay.slot_progress.start
    cfg[CFG_TURN_START] = lay.slot_turn.start if lay.turns else -1
    cfg[CFG_NODE_COLS] = lay.sigma_rel.stop
    cfg[CFG_STATE_START] = lay.omega.start
    cfg[CFG_ROLLOUT] = lay.rollout
    cfg[CFG_A0] = lay.slot_rollout.start
    cfg[CFG_R0] = lay.slot_rollout_rank.start
    cfg[CFG_B0] = lay.slot_rollout_best.start
    cfg[CFG_FB] = lay.slot_rollout_feasible_best.start if lay.feasible else -1
    cfg[CFG_LM] = lay.slot_link_margin.start if lay.margins else -1
    return cfg


@structref.register
class InstanceDataType(types.StructRef):
    """numba type of :class:`InstanceData`."""

    def preprocess_fields(self, fields: Any) -> Any:
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class InstanceData(structref.StructRefProxy):
    """Read-only per-instance arrays of the compiled transition (one per cached instance).

    Fields: ``sigma`` (K, 3) node attitudes, ``sigma_goal`` (3,), ``targets`` (K, 52)
    link table, ``d_goal`` (K,) distance to the goal, ``d_graph``/``d_graph_key``/
    ``next_hop`` (K,) the metric shortest-path tree (rollout features), ``template``
    (D,) float32 observation template, ``node_obs`` (K, c) per-node observation rows,
    ``rows_cols`` their cone columns, ``link_margin`` (K, 52) float32 the
    ``slot_link_margin`` rows ((0, 52) without ``link_margin_features``), ``state0`` and
    ``state_scale`` (3 + M,), the
    scalars ``i_start``, ``i_goal``, ``inv_step``, ``eta``; the cost models' kernel
    arguments ``full`` and ``c1`` (:class:`attgym.core.paths.CostArgs`, all parts and
    C1 alone), ``roll0``/``roll1``/``roll2`` (the rollout models of C0, C1 and all
    parts); ``has_checker`` (the rollout block certifies its completions: v1's
    ``feasibility_features`` and constraints), ``end_check`` (the scenario has
    constraints) and the certified checker's ``check_par``, ``cones``, ``mu``, ``tol``.
    """


INSTANCE_FIELDS = (
    "sigma", "sigma_goal", "targets", "d_goal", "d_graph", "d_graph_key", "next_hop",
    "template", "node_obs", "rows_cols", "link_margin", "state0", "state_scale", "i_start",
    "i_goal", "inv_step", "eta", "full", "c1", "roll0", "roll1", "roll2", "has_checker",
    "end_check", "check_par", "cones", "mu", "tol",
)  # fmt: skip
structref.define_proxy(InstanceData, InstanceDataType, list(INSTANCE_FIELDS))


@njit(cache=True)
def new_instance_data(*fields: Any) -> InstanceData:  # pragma: no cover - compiled
    """An :class:`InstanceData` of ``fields`` (:data:`INSTANCE_FIELDS`), cached compiled."""
    return InstanceData(*fields)


@structref.register
class EpisodeDataType(types.StructRef):
    """numba type of :class:`EpisodeData`."""

    def preprocess_fields(self, fields: Any) -> Any:
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class EpisodeData(structref.StructRefProxy):
    """Mutable per-environment episode arrays of the compiled transition.

    Fields: ``wp`` (L + 2, 3) waypoints, ``nodes`` (L + 1,) path, ``visited`` (K,),
    ``mask`` (52,), the kept margins ``known_j``/``known_m`` and rated costs
    ``rated_j``/``rated_c``, ``state`` (3 + M,) [omega_BN_B, Omega] at the current
    node, ``parts`` (4,) the last fitted trajectory's parts, and the scalar arrays
    ``iv``, ``fv``, ``cfg`` (module docstring). The environment holds the same arrays.
    """


EPISODE_FIELDS = (
    "wp", "nodes", "visited", "mask", "known_j", "known_m", "rated_j", "rated_c", "state",
    "parts", "iv", "fv", "cfg",
)  # fmt: skip
structref.define_proxy(EpisodeData, EpisodeDataType, list(EPISODE_FIELDS))


@njit(cache=True)
def new_episode_data(*fields: Any) -> EpisodeData:  # pragma: no cover - compiled
    """An :class:`EpisodeData` of ``fields`` (:data:`EPISODE_FIELDS`), cached compiled."""
    return EpisodeData(*fields)


@njit(cache=True)
def reset_episode(I: Any, E: Any) -> tuple[np.ndarray, bool]:  # pragma: no cover - compiled
    """Start an episode at the start node; returns ``(observation, dead_end)``."""
    iv = E.iv
    i0 = I.i_start
    iv[IV_NODE] = i0
    E.nodes[0] = i0
    iv[IV_N_PATH] = 1
    iv[IV_STEPS] = 0
    iv[IV_N_KNOWN] = 0
    iv[IV_CHECKS_AT] = -1
    iv[IV_N_RATED] = 0
    iv[IV_RATED_AT] = -1
    iv[IV_HAS_PARTS] = 0
    E.fv[FV_LENGTH] = 0.0
    E.fv[FV_P] = E.fv[FV_P_DIRECT]
    for k in range(3):
        E.wp[0, k] = I.sigma[i0, k]
    E.visited[:] = False
    E.visited[i0] = True
    for k in range(E.state.shape[0]):
        E.state[k] = I.state0[k]
    dead_end = ok.update_mask(I.targets[i0], E.visited, E.mask, E.cfg[CFG_MASK_VISITED] != 0)
    iv[IV_DEAD_END] = 1 if dead_end else 0
    return observe(I, E), dead_end


@njit(cache=True)
def transition(
    I: Any, E: Any, target: int
) -> tuple[np.ndarray, float, bool, bool, bool]:  # pragma: no cover - compiled
    """Move along a valid link to ``target``.

    The cost of the new path (the priority ``p``: the metric length plus the distance
    to go, or the cost of the trajectory through the path and straight on to the goal;
    at the goal the final trajectory's, with every part kept for ``info``), the reward
    ``(p_before - p) / scale``, the mask of the new node and its observation. Returns
    ``(observation, reward, at_goal, truncated, dead_end)``.
    """
    iv, fv, cfg = E.iv, E.fv, E.cfg
    node = iv[IV_NODE]
    L = iv[IV_N_PATH]
    E.nodes[L] = target
    iv[IV_N_PATH] = L + 1
    iv[IV_STEPS] += 1
    at_goal = target == I.i_goal
    if cfg[CFG_METRIC] != 0:
        fv[FV_LENGTH] += mrp_dist(I.sigma[node], I.sigma[target])
        p = fv[FV_LENGTH] + I.d_goal[target]
    else:
        wp = E.wp
        for k in range(3):
            wp[L, k] = I.sigma[target, k]
        if at_goal:
            n = L + 1
        else:
            for k in range(3):
                wp[L + 1, k] = I.sigma_goal[k]
            n = L + 2
        c = cfg[CFG_COL]
        if c == 1 and not at_goal:  # C1 and the state alone (the same bits)
            path_costs(wp[:n], I.c1, L, E.parts, E.state)
            iv[IV_HAS_PARTS] = 0
        else:  # every part (at the goal: the final trajectory's, for info)
            path_costs(wp[:n], I.full, L, E.parts, E.state)
            iv[IV_HAS_PARTS] = 1
        if c < 2:  # C0 or C1: a part
            p = E.parts[c]
        else:
            p = c2_mix(E.parts[2], E.parts[3], I.eta)
    reward = (fv[FV_P] - p) / fv[FV_SCALE]
    fv[FV_P] = p
    iv[IV_NODE] = target
    E.visited[target] = True
    truncated = (not at_goal) and iv[IV_STEPS] >= iv[IV_LIMIT]
    dead_end = ok.update_mask(I.targets[target], E.visited, E.mask, cfg[CFG_MASK_VISITED] != 0)
    iv[IV_DEAD_END] = 1 if dead_end else 0
    return observe(I, E), reward, at_goal, truncated, dead_end


@njit(cache=True)
def observe(I: Any, E: Any) -> np.ndarray:  # pragma: no cover - compiled
    """The observation of the current node (see the environment's table)."""
    iv, fv, cfg = E.iv, E.fv, E.cfg
    node = iv[IV_NODE]
    obs = ok.base_observation(
        I.template, I.node_obs[node], I.rows_cols, cfg[CFG_METRIC] == 0, E.state,
        I.state_scale, RATE_BOUND, E.mask, cfg[CFG_MASK_START], cfg[CFG_P0],
        iv[IV_STEPS] / iv[IV_LIMIT], I.d_goal, node,
        (fv[FV_P] - fv[FV_P_DIRECT]) / fv[FV_SCALE], COST_BOUND, I.targets[node],
        I.inv_step, cfg[CFG_PROGRESS_START], SLOT_PROGRESS_BOUND, cfg[CFG_TURN_START],
        I.sigma, I.sigma_goal, cfg[CFG_NODE_COLS], cfg[CFG_STATE_START],
    )  # fmt: skip
    if cfg[CFG_ROLLOUT] != 0:
        _rollout(I, E, obs)
    lm = cfg[CFG_LM]
    if lm >= 0:
        row = I.link_margin[node]
        for a in range(row.shape[0]):
            obs[lm + a] = row[a]
    return obs


@njit(cache=True)
def _rollout(I: Any, E: Any, obs: np.ndarray) -> None:  # pragma: no cover - compiled
    """Fill the ``slot_rollout`` and ``slot_rollout_rank`` blocks (and v1's feasibility).

    The rated links are the valid ones whose target is nearer to the goal by the graph
    distance's tie key (all valid ones if none is). Metric: the cost of a link is the
    path length through it plus the graph distance to go. Fitted costs:
    :func:`attgym.envs.observation_kernels.rollout_block`, with the decision margins
    kept for one step (``known_j``, ``known_m``): the next hop of the completion of the
    link taken has the same curve, so an agent that follows the marked action checks
    few new ones, and the end-of-episode check reuses the last.
    """
    iv, fv, cfg = E.iv, E.fv, E.cfg
    node = iv[IV_NODE]
    a0, r0, b0 = cfg[CFG_A0], cfg[CFG_R0], cfg[CFG_B0]
    n_slots = E.mask.shape[0]
    for a in range(n_slots):
        obs[r0 + a] = 1.0
    if node == I.i_goal:
        return
    row = I.targets[node]
    if cfg[CFG_METRIC] != 0:
        n_all = 0
        n_near = 0
        d0 = I.d_graph_key[node]
        for a in range(n_slots):
            if E.mask[a]:
                n_all += 1
                if I.d_graph_key[row[a]] < d0:
                    n_near += 1
        near_only = n_near > 0
        n = n_near if near_only else n_all
        valid = np.empty(n, dtype=np.int64)
        c = np.empty(n)
        k = 0
        length = fv[FV_LENGTH]
        for a in range(n_slots):
            if E.mask[a]:
                j = row[a]
                if near_only and not I.d_graph_key[j] < d0:
                    continue
                valid[k] = a
                c[k] = length + mrp_dist(I.sigma[node], I.sigma[j]) + I.d_graph[j]
                k += 1
        ok.rollout_fill(obs, valid, c, fv[FV_P], fv[FV_SCALE], COST_BOUND, a0, r0, b0, TIE_RTOL)
        return
    col = cfg[CFG_COL]
    if col == 0:
        model = I.roll0
    elif col == 1:
        model = I.roll1
    else:
        model = I.roll2
    fb = cfg[CFG_FB]
    n_known = 0
    n_path = iv[IV_N_PATH]
    if fb >= 0:
        if iv[IV_CHECKS_AT] == n_path - 1:  # the link taken: its completion's check, one hop on
            for q in range(iv[IV_N_KNOWN]):
                if E.known_j[q] == node:
                    m_prev = E.known_m[q]
                    E.known_j[0] = I.next_hop[node]
                    E.known_m[0] = m_prev
                    n_known = 1
                    break
        iv[IV_CHECKS_AT] = n_path
    n_rated = iv[IV_N_RATED] if iv[IV_RATED_AT] == n_path - 1 else 0
    iv[IV_RATED_AT] = n_path
    n_new, iv[IV_N_RATED] = ok.rollout_block(
        obs, E.mask, row, node, I.d_graph_key, E.wp[:n_path], I.sigma, I.next_hop,
        I.i_goal, model, col, I.eta, fv[FV_P], fv[FV_SCALE], COST_BOUND, a0, r0, b0, fb,
        TIE_RTOL, I.has_checker, I.check_par, I.cones, I.mu, I.tol, E.known_j, E.known_m,
        n_known, E.rated_j, E.rated_c, n_rated,
    )  # fmt: skip
    if fb >= 0:
        if I.has_checker:
            iv[IV_CHECKS] += n_new - n_known
        iv[IV_N_KNOWN] = n_new


# -- the batched path: the same functions, one call for many instances -----------------------
@njit(cache=True)
def batch_targets(
    Is: Any, Es: Any, idx: np.ndarray, actions: np.ndarray, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    """``out[k]`` = the target of action ``actions[k]`` of sub-environment ``idx[k]``.

    -1 where the action is masked (no link, or a visited target with ``mask_visited``).
    The actions are in ``[0, 52)`` (checked by the caller).
    """
    for k in range(idx.shape[0]):
        b = idx[k]
        E = Es[b]
        a = actions[k]
        j = Is[b].targets[E.iv[IV_NODE], a]
        out[k] = j if (j >= 0 and E.mask[a]) else -1


@njit(cache=True, parallel=True)
def batch_transition(
    Is: Any,
    Es: Any,
    idx: np.ndarray,
    targets: np.ndarray,
    obs: np.ndarray,
    rewards: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
    dead_end: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """:func:`transition` of sub-environment ``idx[k]`` to ``targets[k]``, for every ``k``.

    The sub-environments run in parallel (numba ``prange``, the machine's threads); each
    writes only its own episode arrays and its row of the outputs.
    """
    for k in prange(idx.shape[0]):
        b = idx[k]
        o, r, g, t, d = transition(Is[b], Es[b], targets[k])
        obs[b, :] = o
        rewards[b] = r
        terminated[b] = g
        truncated[b] = t
        dead_end[b] = d


@njit(cache=True)
def batch_gather(
    Es: Any, iv: np.ndarray, fv: np.ndarray, mask: np.ndarray
) -> None:  # pragma: no cover - compiled
    """Copy every sub-environment's ``iv``, ``fv`` and ``mask`` into row ``b`` of the outputs."""
    for b in range(len(Es)):
        E = Es[b]
        iv[b, :] = E.iv
        fv[b, :] = E.fv
        mask[b, :] = E.mask


@njit(cache=True)
def batch_goal_distances(Is: Any, Es: Any, out: np.ndarray) -> None:  # pragma: no cover
    """``out[b]`` = the distance d of sub-environment ``b``'s current node to its goal."""
    for b in range(len(Es)):
        out[b] = Is[b].d_goal[Es[b].iv[IV_NODE]]


@njit(cache=True)
def _final_path(I: Any, E: Any, at_goal: bool) -> np.ndarray:  # pragma: no cover - compiled
    """The waypoints of the final trajectory: the path, then the goal if it was truncated."""
    n = E.iv[IV_N_PATH]
    raw = np.empty((n if at_goal else n + 1, 3))
    for i in range(n):
        for c in range(3):
            raw[i, c] = I.sigma[E.nodes[i], c]
    if not at_goal:
        for c in range(3):
            raw[n, c] = I.sigma_goal[c]
    return raw


@njit(cache=True, parallel=True)
def batch_final_margins(
    Is: Any, Es: Any, idx: np.ndarray, at_goal: np.ndarray, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    """The certified worst margin (rad) of each ended episode's final trajectory.

    ``out[k]`` for sub-environment ``idx[k]``, whose episode reached the goal if
    ``at_goal[k]`` (the path) or was truncated (the path, then the goal), computed as
    v1's ``_final_margin`` computes it, in parallel over the episodes: the decision
    margin at 0 (kept from the last observation's check of the completion through the
    goal, else :func:`attgym.core.feasibility.path_margin`, stopping early) where it is
    positive, else the depth as :meth:`attgym.model.certification.CurveChecker.reported_margin_deg`
    brackets it (in rad); ``inf`` without constraints.
    """
    for k in prange(idx.shape[0]):
        b = idx[k]
        I = Is[b]
        E = Es[b]
        if not I.end_check:
            out[k] = np.inf
            continue
        n = E.iv[IV_N_PATH]
        found = False
        q = 0.0
        if at_goal[k] and E.iv[IV_CHECKS_AT] == n - 1:
            for j in range(E.iv[IV_N_KNOWN]):
                if E.known_j[j] == I.i_goal:
                    q = E.known_m[j]
                    found = True
                    break
        w0, wq, par = I.full.omega_0, I.full.omega_q, I.check_par
        res = np.empty(5)
        raw = _final_path(I, E, at_goal[k])
        if not found:
            fk.path_margin(raw, w0, wq, par, -1, I.cones, I.mu, I.tol, 1, res)
            q = res[fk.RES_LO] if res[fk.RES_HI] > I.mu else res[fk.RES_HI]
            E.iv[IV_CHECKS] += 1
        if q > 0.0:
            out[k] = q
            continue
        fk.path_margin(raw, w0, wq, par, -1, I.cones, np.inf, I.tol, 0, res)
        hi, lo = res[fk.RES_HI], res[fk.RES_LO]
        out[k] = lo
        if lo <= 0.0 < hi:  # straddles 0: decide at 0
            fk.path_margin(raw, w0, wq, par, -1, I.cones, 0.0, I.tol, 1, res)
            if res[fk.RES_HI] > 0.0 and res[fk.RES_LO] > 0.0:
                out[k] = hi
