"""Compiled observation blocks of :mod:`attgym.envs.constrained_slew` (the step's hot path).

The rollout block rates every rated link of the current node by the cost of the
trajectory that takes it and then follows the metric shortest-path tree to the goal,
and (v1's ``feasibility_features``) marks the least-cost links whose completion is
certified feasible. In Python it took about 40 NumPy calls a step; here it is one
compiled call. The arithmetic is that of the NumPy formulation it replaces, operation
for operation (float64, no fused multiply-add, stores rounded to float32), so the
observations keep their bits; ``tests/test_env_v1.py`` checks the block against its
definition from :class:`attgym.model.costs.CostModel` and
:class:`attgym.model.certification.CurveChecker`.

No input checks: the environment builds every argument.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from attgym.core import feasibility as fk
from attgym.core.dynamics import c2_mix
from attgym.core.feasibility import PackedCones
from attgym.core.mrp import SHADOW_EPS
from attgym.core.paths import CostArgs, PathParams, completion_costs

#: ``SHADOW_EPS**2``: below it a shadow term of :func:`node_block`'s distance is skipped.
SHADOW_EPS2 = SHADOW_EPS**2

__all__ = [
    "base_observation",
    "feasible_best",
    "link_margin_table",
    "node_block",
    "rollout_block",
    "rollout_fill",
    "slot_progress",
    "turns_kernel",
    "update_mask",
]


@njit(cache=True)
def rollout_fill(
    obs: np.ndarray,
    valid: np.ndarray,
    c: np.ndarray,
    p: float,
    scale: float,
    bound: float,
    a0: int,
    r0: int,
    b0: int,
    rtol: float,
) -> None:  # pragma: no cover - compiled
    """Write ``slot_rollout``, ``slot_rollout_rank`` and ``slot_rollout_best`` (see the env).

    ``obs[a0 + valid[k]] = clip((c[k] - p) / scale, -bound, bound)``; the rank
    ``(c - min) / (max - min)`` at ``r0`` (0 where every entry ties); 1 at ``b0`` for the
    entries within ``rtol`` of the least (:func:`attgym.core.ties.within_rtol_of_min`).
    """
    n = c.shape[0]
    lo = c[0]
    hi = c[0]
    for k in range(1, n):
        if c[k] < lo:
            lo = c[k]
        if c[k] > hi:
            hi = c[k]
    for k in range(n):
        v = (c[k] - p) / scale
        v = max(v, -bound)
        v = min(v, bound)
        obs[a0 + valid[k]] = v
    thr = lo + rtol * max(abs(lo), hi - lo)
    tied = True
    for k in range(n):
        if not c[k] <= thr:
            tied = False
    for k in range(n):
        obs[r0 + valid[k]] = 0.0 if tied else (c[k] - lo) / (hi - lo)
        if c[k] <= thr:
            obs[b0 + valid[k]] = 1.0


@njit(cache=True)
def feasible_best(
    valid: np.ndarray,
    cands: np.ndarray,
    c: np.ndarray,
    prefix: np.ndarray,
    sigma: np.ndarray,
    next_hop: np.ndarray,
    goal: int,
    checked: bool,
    omega_0: np.ndarray,
    omega_q: np.ndarray,
    par: PathParams,
    cones: PackedCones,
    mu: float,
    tol: float,
    rtol: float,
    known_j: np.ndarray,
    known_m: np.ndarray,
    n_known: int,
    found: np.ndarray,
) -> tuple[int, int]:  # pragma: no cover - compiled
    """Actions of least rollout cost whose completion is certified feasible.

    Checks the completions in ascending order of ``c`` (stable) and stops past the ties
    (``rtol`` of ``max(|c*|, spread of c)``) of the first feasible one; without
    constraints (``checked`` False) every completion is feasible and the tied least are
    marked. Decision margins are looked up in, and new ones appended to,
    ``known_j[:n_known]`` (node) / ``known_m`` (rad). Writes the actions to ``found``;
    returns ``(n_found, n_known)``.
    """
    n = c.shape[0]
    order = np.argsort(c, kind="mergesort")
    nf = 0
    if not checked:
        lo = c[order[0]]
        thr = lo + rtol * max(abs(lo), c[order[n - 1]] - lo)
        for i in range(n):
            k = order[i]
            if c[k] <= thr:
                found[nf] = valid[k]
                nf += 1
        return nf, n_known
    spread = c[order[n - 1]] - c[order[0]]
    limit = np.inf
    for i in range(n):
        k = order[i]
        if c[k] > limit:
            break
        j = cands[k]
        m = 0.0
        hit = False
        for q in range(n_known):
            if known_j[q] == j:
                m = known_m[q]
                hit = True
                break
        if not hit:
            m = fk.completion_margin(
                prefix, j, sigma, next_hop, goal, omega_0, omega_q, par, cones, mu, tol
            )
            known_j[n_known] = j
            known_m[n_known] = m
            n_known += 1
        if m > 0.0:
            if nf == 0:
                limit = c[k] + rtol * max(abs(c[k]), spread)
            found[nf] = valid[k]
            nf += 1
    return nf, n_known


@njit(cache=True)
def _rated_costs(
    prefix: np.ndarray,
    cands: np.ndarray,
    sigma: np.ndarray,
    next_hop: np.ndarray,
    goal: int,
    model: CostArgs,
    col: int,
    eta: float,
    inh_j: int,
    inh_c: float,
) -> np.ndarray:  # pragma: no cover - compiled
    """The rated cost of each completion: part ``col`` (0 C0, 1 C1), or C2 at ``eta`` (2).

    A candidate ``inh_j`` (-1: none) takes the cost ``inh_c`` without a fit: the caller
    knows it from the previous step, whose completion through the link taken is the
    same waypoint path (the same bits).
    """
    n = cands.shape[0]
    todo = np.empty(n, dtype=np.int64)
    m = 0
    for k in range(n):
        if cands[k] != inh_j:
            todo[m] = cands[k]
            m += 1
    parts = np.empty((m, 4))
    completion_costs(
        prefix, todo[:m], sigma, next_hop, goal, model, parts,
    )  # fmt: skip
    c = np.empty(n)
    i = 0
    for k in range(n):
        if cands[k] == inh_j:
            c[k] = inh_c
            continue
        if col < 2:
            c[k] = parts[i, col]
        else:
            c[k] = c2_mix(parts[i, 2], parts[i, 3], eta)
        i += 1
    return c


@njit(cache=True)
def rollout_block(
    obs: np.ndarray,
    mask: np.ndarray,
    targets_row: np.ndarray,
    node: int,
    d_graph_key: np.ndarray,
    prefix: np.ndarray,
    sigma: np.ndarray,
    next_hop: np.ndarray,
    goal: int,
    model: CostArgs,
    col: int,
    eta: float,
    p: float,
    scale: float,
    bound: float,
    a0: int,
    r0: int,
    b0: int,
    fb: int,
    rtol: float,
    checked: bool,
    check_par: PathParams,
    cones: PackedCones,
    mu: float,
    tol: float,
    known_j: np.ndarray,
    known_m: np.ndarray,
    n_known: int,
    rated_j: np.ndarray,
    rated_c: np.ndarray,
    n_rated: int,
) -> tuple[int, int]:  # pragma: no cover - compiled
    """The rollout blocks of a fitted cost; with ``fb >= 0`` also the feasibility block.

    The caller has set the ranks to 1, and ``node`` is not the goal. ``fb`` is the start
    of ``slot_rollout_feasible_best`` (-1: v0, or no ``feasibility_features``).

    The rated links are the valid ones whose target is nearer to the goal by the graph
    distance's tie key (all valid ones if none is). For the feasibility block, when no
    rated completion is feasible, the links away from the goal are rated for that block
    alone. ``model`` is the rollout cost model's arguments, ``check_par`` the certified
    check's settings.
    ``rated_j[:n_rated]`` / ``rated_c`` hold the previous step's rated candidates and
    costs (``n_rated`` 0 if that was not the step before); the completion through
    ``next_hop[node]`` is the previous one through ``node``, and its cost is reused. They
    are overwritten with this step's. Returns ``(n_known, n_rated)`` (see
    :func:`feasible_best`).
    """
    inh_j = -1
    inh_c = 0.0
    for q in range(n_rated):
        if rated_j[q] == node:
            inh_j = next_hop[node]
            inh_c = rated_c[q]
            break
    n_all = 0
    for a in range(mask.shape[0]):
        if mask[a]:
            n_all += 1
    all_valid = np.empty(n_all, dtype=np.int64)
    all_cands = np.empty(n_all, dtype=np.int64)
    nearer = np.empty(n_all, dtype=np.bool_)
    k = 0
    n_near = 0
    d0 = d_graph_key[node]
    for a in range(mask.shape[0]):
        if mask[a]:
            all_valid[k] = a
            all_cands[k] = targets_row[a]
            nearer[k] = d_graph_key[targets_row[a]] < d0
            if nearer[k]:
                n_near += 1
            k += 1
    if n_near > 0:
        valid = np.empty(n_near, dtype=np.int64)
        cands = np.empty(n_near, dtype=np.int64)
        k = 0
        for i in range(n_all):
            if nearer[i]:
                valid[k] = all_valid[i]
                cands[k] = all_cands[i]
                k += 1
    else:
        valid = all_valid
        cands = all_cands
    c = _rated_costs(
        prefix, cands, sigma, next_hop, goal, model, col, eta, inh_j, inh_c,
    )  # fmt: skip
    n_rated = cands.shape[0]
    for k in range(n_rated):
        rated_j[k] = cands[k]
        rated_c[k] = c[k]
    rollout_fill(obs, valid, c, p, scale, bound, a0, r0, b0, rtol)
    if fb < 0:
        return n_known, n_rated
    found = np.empty(n_all, dtype=np.int64)
    nf, n_known = feasible_best(
        valid, cands, c, prefix, sigma, next_hop, goal, checked, model.omega_0, model.omega_q,
        check_par, cones, mu, tol, rtol, known_j, known_m,
        n_known, found,
    )  # fmt: skip
    if nf == 0 and n_near > 0 and n_near < n_all:
        # no rated completion keeps the constraints: rate the links away from the goal
        n_away = n_all - n_near
        valid = np.empty(n_away, dtype=np.int64)
        cands = np.empty(n_away, dtype=np.int64)
        k = 0
        for i in range(n_all):
            if not nearer[i]:
                valid[k] = all_valid[i]
                cands[k] = all_cands[i]
                k += 1
        c = _rated_costs(
            prefix, cands, sigma, next_hop, goal, model, col, eta, -1, 0.0,
        )  # fmt: skip
        nf, n_known = feasible_best(
            valid, cands, c, prefix, sigma, next_hop, goal, checked, model.omega_0,
            model.omega_q, check_par, cones, mu, tol, rtol, known_j,
            known_m, n_known, found,
        )  # fmt: skip
    for i in range(nf):
        obs[fb + found[i]] = 1.0
    return n_known, n_rated


@njit(cache=True)
def _worst_on_segment(
    p: np.ndarray,
    q: np.ndarray,
    fractions: np.ndarray,
    cones: PackedCones,
    s: np.ndarray,
    C: np.ndarray,
    S: np.ndarray,
) -> float:  # pragma: no cover - compiled
    """Worst margin (rad) at the points ``(1 - f) p + f q``, ``f`` in ``fractions``.

    The point is two products and one sum, so swapping ``p`` and ``q`` with ``f`` and
    ``1 - f`` gives the same bits: the reverse link reuses the value.
    """
    worst = 1e300
    for f in fractions:
        g = 1.0 - f
        for c in range(3):
            s[c] = g * p[c] + f * q[c]
        m, _ = fk.margin_of(s, cones, C, S)
        if m < worst:
            worst = m
    return worst


@njit(cache=True)
def link_margin_table(
    sigma: np.ndarray,
    targets: np.ndarray,
    reverse_slot: np.ndarray,
    cones: PackedCones,
    fractions: np.ndarray,
    boundary_tol: float,
    scale_rad: float,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """The ``slot_link_margin`` table of an instance: every link's worst margin, scaled.

    ``out[i, a]`` (float32 (K, 52)) is the worst signed margin (rad) over ``cones`` at
    the target node ``j = targets[i, a]`` and at the points ``(1 - f) p + f q``, ``f`` in
    ``fractions`` (symmetric about 1/2), of the straight MRP segment from ``p`` to
    ``q``, divided by ``scale_rad`` and clipped to [-1, 1]; 0 where ``targets[i, a] < 0``
    (no link), 1 on every link when there are no cones. ``p, q = sigma[i], sigma[j]`` for
    a lattice slot (``a < 26``); an antipodal slot joins a boundary node to a neighbour
    of its antipode, and the segment starts from the boundary node's shadow set
    (``-sigma``, the same attitude): ``p, q = -sigma[i], sigma[j]`` when node ``i`` is on
    the boundary (``abs(|sigma| - 1) < boundary_tol``), else ``sigma[i], -sigma[j]``.
    The segment of lattice slot ``a`` from ``i`` is that of ``reverse_slot[a]`` from
    ``j`` and is evaluated once.
    """
    C = np.empty((3, 3))
    S = np.empty((3, 3))
    s = np.empty(3)
    p = np.empty(3)
    q = np.empty(3)
    K, n_slots = targets.shape
    n_lattice = reverse_slot.shape[0]
    if cones.dirs.shape[0] == 0:
        for i in range(K):
            for a in range(n_slots):
                out[i, a] = 1.0 if targets[i, a] >= 0 else 0.0
        return
    node_m = np.empty(K)
    for i in range(K):
        node_m[i], _ = fk.margin_of(sigma[i], cones, C, S)
    seg = np.full((K, n_slots), np.nan)
    for i in range(K):
        on_boundary = abs(np.sqrt(sigma[i, 0] ** 2 + sigma[i, 1] ** 2 + sigma[i, 2] ** 2) - 1.0)
        for a in range(n_slots):
            j = targets[i, a]
            if j < 0 or not np.isnan(seg[i, a]):
                continue
            if a < n_lattice:
                m = _worst_on_segment(sigma[i], sigma[j], fractions, cones, s, C, S)
                seg[i, a] = m
                seg[j, reverse_slot[a]] = m
            else:
                shadow_start = on_boundary < boundary_tol
                for c in range(3):
                    p[c] = -sigma[i, c] if shadow_start else sigma[i, c]
                    q[c] = sigma[j, c] if shadow_start else -sigma[j, c]
                seg[i, a] = _worst_on_segment(p, q, fractions, cones, s, C, S)
    for i in range(K):
        for a in range(n_slots):
            j = targets[i, a]
            if j < 0:
                out[i, a] = 0.0
            else:
                m = min(seg[i, a], node_m[j])
                out[i, a] = min(max(m / scale_rad, -1.0), 1.0)


@njit(cache=True)
def slot_progress(
    d_goal: np.ndarray,
    row: np.ndarray,
    node: int,
    inv_step: float,
    mask: np.ndarray,
    obs: np.ndarray,
    start: int,
    bound: float,
) -> None:  # pragma: no cover - compiled
    """Per action, the change of the graph distance to the goal if taken, in steps.

    ``obs[start + a]`` = (d(target_a, goal) - d(node, goal)) / step clipped to
    ``[-bound, bound]``, 0 if masked.
    """
    d0 = d_goal[node]
    for a in range(row.shape[0]):
        v = 0.0
        if mask[a]:
            v = (d_goal[row[a]] - d0) * inv_step
            v = min(max(v, -bound), bound)
        obs[start + a] = v


@njit(cache=True)
def turns_kernel(
    sigma: np.ndarray,
    node: int,
    row: np.ndarray,
    sigma_goal: np.ndarray,
    state: np.ndarray,
    turn: np.ndarray,
    goal_turn: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Per action: cosines of the turn at the node and of the turn towards the goal.

    ``turn[a]`` is the cosine between the MRP step of link ``a`` and the MRP rate
    ``sigma' = B(sigma) omega / 4`` (eq. 3) at the current node (0 at rest);
    ``goal_turn[a]`` the cosine between that step and the step from the link's target to
    the goal (0 at the goal). Steps across ``|sigma| = 1`` use the shadow set, as the
    trajectory does (docs/design.md §4). Links ``row[a] < 0`` get 0.
    """
    s0, s1, s2 = sigma[node, 0], sigma[node, 1], sigma[node, 2]
    ss = s0 * s0 + s1 * s1 + s2 * s2
    w0, w1, w2 = state[0], state[1], state[2]
    sw = s0 * w0 + s1 * w1 + s2 * w2
    # sigma' = B(sigma) omega / 4 (eq. 3)
    d0 = 0.25 * ((1.0 - ss) * w0 + 2.0 * (s1 * w2 - s2 * w1) + 2.0 * s0 * sw)
    d1 = 0.25 * ((1.0 - ss) * w1 + 2.0 * (s2 * w0 - s0 * w2) + 2.0 * s1 * sw)
    d2 = 0.25 * ((1.0 - ss) * w2 + 2.0 * (s0 * w1 - s1 * w0) + 2.0 * s2 * sw)
    n_sd = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    g0, g1, g2 = sigma_goal[0], sigma_goal[1], sigma_goal[2]
    gg = g0 * g0 + g1 * g1 + g2 * g2
    for a in range(row.shape[0]):
        turn[a] = 0.0
        goal_turn[a] = 0.0
        j = row[a]
        if j < 0:
            continue
        t0, t1, t2 = sigma[j, 0], sigma[j, 1], sigma[j, 2]
        e0, e1, e2 = t0 - s0, t1 - s1, t2 - s2
        if e0 * e0 + e1 * e1 + e2 * e2 > 1.0:  # across |sigma| = 1: the shadow set
            tt = t0 * t0 + t1 * t1 + t2 * t2
            t0, t1, t2 = -t0 / tt, -t1 / tt, -t2 / tt
            e0, e1, e2 = t0 - s0, t1 - s1, t2 - s2
        n_e = np.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        if n_e * n_sd > 1e-12:
            turn[a] = (e0 * d0 + e1 * d1 + e2 * d2) / (n_e * n_sd)
        h0, h1, h2 = g0 - t0, g1 - t1, g2 - t2
        if gg > 1e-16:  # the goal's other set, where it is nearer the target
            k0, k1, k2 = -g0 / gg - t0, -g1 / gg - t1, -g2 / gg - t2
            if k0 * k0 + k1 * k1 + k2 * k2 < h0 * h0 + h1 * h1 + h2 * h2:
                h0, h1, h2 = k0, k1, k2
        n_h = np.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
        if n_e * n_h > 1e-12:
            goal_turn[a] = (e0 * h0 + e1 * h1 + e2 * h2) / (n_e * n_h)


@njit(cache=True)
def base_observation(
    template: np.ndarray,
    node_row: np.ndarray,
    rows_cols: np.ndarray,
    fitted: bool,
    state: np.ndarray,
    state_scale: np.ndarray,
    rate_bound: float,
    mask: np.ndarray,
    mask_start: int,
    p0: int,
    step_frac: float,
    d_goal: np.ndarray,
    node: int,
    cost_frac: float,
    cost_bound: float,
    targets_row: np.ndarray,
    inv_step: float,
    progress_start: int,
    progress_bound: float,
    turn_start: int,
    sigma: np.ndarray,
    sigma_goal: np.ndarray,
    node_cols: int,
    state_start: int,
) -> np.ndarray:  # pragma: no cover - compiled
    """The observation without the rollout blocks (see the environment's table).

    A copy of the instance's ``template`` with the node's rows (``node_row``: sigma,
    sigma_rel, then the cone rows at ``rows_cols``), the clipped scaled state (fitted
    costs), the mask, the progress entries (``step_frac``, the clipped graph distance
    to the goal, the clipped ``cost_frac``), ``slot_progress`` and, with ``turn_start``
    >= 0, the two turn blocks (0 where masked). ``node_cols`` and ``state_start`` are
    the layout's: the node row's entries before the cone rows (``sigma_BN``,
    ``sigma_GB``) and where the state (``omega_BN_B``, ``Omega``) starts.
    """
    obs = template.copy()
    for i in range(node_cols):
        obs[i] = node_row[i]
    for i in range(rows_cols.shape[0]):
        obs[rows_cols[i]] = node_row[node_cols + i]
    if fitted:
        for i in range(state.shape[0]):
            x = state[i] * state_scale[i]
            x = min(x, rate_bound)
            x = max(x, -rate_bound)
            obs[state_start + i] = x
    n = mask.shape[0]
    for a in range(n):
        obs[mask_start + a] = 1.0 if mask[a] else 0.0
    obs[p0] = step_frac
    obs[p0 + 1] = min(d_goal[node], 2.0)
    obs[p0 + 2] = min(max(cost_frac, -cost_bound), cost_bound)
    slot_progress(d_goal, targets_row, node, inv_step, mask, obs, progress_start, progress_bound)
    if turn_start >= 0:
        turn = np.empty(n)
        goal_turn = np.empty(n)
        turns_kernel(sigma, node, targets_row, sigma_goal, state, turn, goal_turn)
        for a in range(n):
            obs[turn_start + a] = turn[a] if mask[a] else 0.0
            obs[turn_start + n + a] = goal_turn[a] if mask[a] else 0.0
    return obs


@njit(cache=True)
def update_mask(
    row: np.ndarray, visited: np.ndarray, mask: np.ndarray, mask_visited: bool
) -> bool:  # pragma: no cover - compiled
    """Set ``mask`` to the links of ``row``; return whether it is a dead end.

    ``row`` holds the link targets (-1 for none). With ``mask_visited`` the links to
    visited nodes are dropped unless that leaves none: then it is a dead end, and the
    mask keeps the visited targets.
    """
    n = row.shape[0]
    for a in range(n):
        mask[a] = row[a] >= 0
    if not mask_visited:
        return False
    open_any = False
    for a in range(n):
        if mask[a] and not visited[row[a]]:
            open_any = True
            break
    if not open_any:
        return True
    for a in range(n):
        if mask[a] and visited[row[a]]:
            mask[a] = False
    return False


@njit(cache=True, inline="always")
def _mrp_dcm(s0: float, s1: float, s2: float) -> tuple[float, ...]:  # pragma: no cover
    """``[BN]`` of one MRP, row by row (9 floats, ``C00, C01, ..., C22``).

    ``[BN] = I + (8 [s~]^2 - 4 (1 - s^2) [s~]) / (1 + s^2)^2`` (docs/design.md §2) with
    ``S = [s~] = [[0, -s2, s1], [s2, 0, -s0], [-s1, s0, 0]]``, entry by entry:
    ``delta_ij + (8 (S_i0 S_0j + S_i1 S_1j + S_i2 S_2j) - a S_ij) / (1 + q)^2`` with
    ``q = s0^2 + s1^2 + s2^2`` and ``a = 4 (1 - q)``, summed left to right. Every product
    is kept, zeros included (``0.0 + x`` and ``a * 0.0`` keep the sign of a zero).
    """
    q = s0 * s0 + s1 * s1 + s2 * s2
    a = 4.0 * (1.0 - q)
    den = (1.0 + q) * (1.0 + q)
    m0, m1, m2 = -s0, -s1, -s2
    return (
        1.0 + (8.0 * (0.0 * 0.0 + m2 * s2 + s1 * m1) - a * 0.0) / den,
        0.0 + (8.0 * (0.0 * m2 + m2 * 0.0 + s1 * s0) - a * m2) / den,
        0.0 + (8.0 * (0.0 * s1 + m2 * m0 + s1 * 0.0) - a * s1) / den,
        0.0 + (8.0 * (s2 * 0.0 + 0.0 * s2 + m0 * m1) - a * s2) / den,
        1.0 + (8.0 * (s2 * m2 + 0.0 * 0.0 + m0 * s0) - a * 0.0) / den,
        0.0 + (8.0 * (s2 * s1 + 0.0 * m0 + m0 * 0.0) - a * m0) / den,
        0.0 + (8.0 * (m1 * 0.0 + s0 * s2 + 0.0 * m1) - a * m1) / den,
        0.0 + (8.0 * (m1 * m2 + s0 * 0.0 + 0.0 * s0) - a * s0) / den,
        1.0 + (8.0 * (m1 * s1 + s0 * m0 + 0.0 * 0.0) - a * 0.0) / den,
    )


@njit(cache=True, inline="always")
def _dcm_mrp_short(
    C00: float,
    C01: float,
    C02: float,
    C10: float,
    C11: float,
    C12: float,
    C20: float,
    C21: float,
    C22: float,
) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """Short MRP of a DCM given row by row: Sheppard's quaternion, then the short set.

    The operations of :func:`attgym.core.mrp.dcm_to_mrp` followed by
    :func:`attgym.core.mrp.mrp_switch`.
    """
    tr = C00 + C11 + C22
    qk = (1.0 + tr) / 4.0
    q1 = (1.0 + 2.0 * C00 - tr) / 4.0
    q2 = (1.0 + 2.0 * C11 - tr) / 4.0
    q3 = (1.0 + 2.0 * C22 - tr) / 4.0
    k = 0
    if q1 > qk:
        k, qk = 1, q1
    if q2 > qk:
        k, qk = 2, q2
    if q3 > qk:
        k, qk = 3, q3
    c01 = (C12 - C21) / 4.0
    c02 = (C20 - C02) / 4.0
    c03 = (C01 - C10) / 4.0
    c12 = (C01 + C10) / 4.0
    c13 = (C20 + C02) / 4.0
    c23 = (C12 + C21) / 4.0
    bk = np.sqrt(max(qk, 0.0))
    if k == 0:
        b0, b1, b2, b3 = bk, c01 / bk, c02 / bk, c03 / bk
    elif k == 1:
        b0, b1, b2, b3 = c01 / bk, bk, c12 / bk, c13 / bk
    elif k == 2:
        b0, b1, b2, b3 = c02 / bk, c12 / bk, bk, c23 / bk
    else:
        b0, b1, b2, b3 = c03 / bk, c13 / bk, c23 / bk, bk
    if b0 < 0.0:
        b0, b1, b2, b3 = b0 * -1.0, b1 * -1.0, b2 * -1.0, b3 * -1.0
    n = np.sqrt(b0 * b0 + b1 * b1 + b2 * b2 + b3 * b3)
    b0, b1, b2, b3 = b0 / n, b1 / n, b2 / n, b3 / n
    if b0 < 0.0:
        b0, b1, b2, b3 = b0 * -1.0, b1 * -1.0, b2 * -1.0, b3 * -1.0
    o0, o1, o2 = b1 / (1.0 + b0), b2 / (1.0 + b0), b3 / (1.0 + b0)
    q = o0 * o0 + o1 * o1 + o2 * o2
    if q > 1.0:
        d = q if q > 0.0 else 1.0
        o0, o1, o2 = -o0 / d, -o1 / d, -o2 / d
    return o0, o1, o2


@njit(cache=True, inline="always")
def _clip1(x: float) -> float:  # pragma: no cover - compiled
    """``x`` clipped to ``[-1, 1]``."""
    return min(max(x, -1.0), 1.0)


@njit(cache=True, inline="always")
def _dist3(
    a0: float, a1: float, a2: float, b0: float, b1: float, b2: float
) -> float:  # pragma: no cover - compiled
    """``|a - b|`` of two 3-vectors, the squares summed left to right."""
    x, y, z = a0 - b0, a1 - b1, a2 - b2
    return np.sqrt(x * x + y * y + z * z)


@njit(cache=True)
def node_block(
    sigma: np.ndarray, i_goal: int, d_N: np.ndarray, node_obs: np.ndarray, d_goal: np.ndarray
) -> None:  # pragma: no cover - compiled
    """Per-node observation block and distance to the goal of every node.

    Parameters
    ----------
    sigma : ndarray, shape (K, 3)
        Node attitudes ``sigma_BN`` (short sets; the endpoints exact).
    i_goal : int
        Goal node.
    d_N : ndarray, shape (R, 3)
        Inertial direction of every cone row.
    node_obs : ndarray of float32, shape (K, 6 + 3 R)
        Out: ``[sigma_BN, sigma_GB (short set), [BN] d_N of every row]``, clipped to
        ``[-1, 1]``.
    d_goal : ndarray, shape (K,)
        Out: shadow-aware distance ``d(sigma_k, sigma_goal)`` (docs/design.md §3).

    Notes
    -----
    ``[GB] = [GN] [BN]^T`` entry by entry (``sum_k G_ik C_jk`` left to right) from the DCMs
    of :func:`_mrp_dcm`; the relative MRP by the operations of
    :func:`attgym.core.mrp.dcm_to_mrp` and ``mrp_switch``, the distance by those of
    ``mrp_distance``. On scalars: the matrices stay in registers.
    """
    K = sigma.shape[0]
    R = d_N.shape[0]
    g0, g1, g2 = sigma[i_goal, 0], sigma[i_goal, 1], sigma[i_goal, 2]
    G00, G01, G02, G10, G11, G12, G20, G21, G22 = _mrp_dcm(g0, g1, g2)
    gg = g0 * g0 + g1 * g1 + g2 * g2
    h0, h1, h2 = g0, g1, g2  # the goal's shadow set, where it has one
    if gg > SHADOW_EPS2:
        h0, h1, h2 = -g0 / gg, -g1 / gg, -g2 / gg
    for k in range(K):
        s0, s1, s2 = sigma[k, 0], sigma[k, 1], sigma[k, 2]
        C00, C01, C02, C10, C11, C12, C20, C21, C22 = _mrp_dcm(s0, s1, s2)
        r0, r1, r2 = _dcm_mrp_short(
            G00 * C00 + G01 * C01 + G02 * C02,
            G00 * C10 + G01 * C11 + G02 * C12,
            G00 * C20 + G01 * C21 + G02 * C22,
            G10 * C00 + G11 * C01 + G12 * C02,
            G10 * C10 + G11 * C11 + G12 * C12,
            G10 * C20 + G11 * C21 + G12 * C22,
            G20 * C00 + G21 * C01 + G22 * C02,
            G20 * C10 + G21 * C11 + G22 * C12,
            G20 * C20 + G21 * C21 + G22 * C22,
        )
        node_obs[k, 0] = _clip1(s0)
        node_obs[k, 1] = _clip1(s1)
        node_obs[k, 2] = _clip1(s2)
        node_obs[k, 3] = _clip1(r0)
        node_obs[k, 4] = _clip1(r1)
        node_obs[k, 5] = _clip1(r2)
        for r in range(R):
            e0, e1, e2 = d_N[r, 0], d_N[r, 1], d_N[r, 2]
            node_obs[k, 6 + 3 * r] = _clip1(C00 * e0 + C01 * e1 + C02 * e2)
            node_obs[k, 7 + 3 * r] = _clip1(C10 * e0 + C11 * e1 + C12 * e2)
            node_obs[k, 8 + 3 * r] = _clip1(C20 * e0 + C21 * e1 + C22 * e2)
        # shadow-aware distance, the four terms in mrp_distance's order
        a2 = s0 * s0 + s1 * s1 + s2 * s2
        t0, t1, t2 = s0, s1, s2
        if a2 > SHADOW_EPS2:
            t0, t1, t2 = -s0 / a2, -s1 / a2, -s2 / a2
        d = _dist3(s0, s1, s2, g0, g1, g2)
        d = min(d, _dist3(s0, s1, s2, h0, h1, h2))
        d = min(d, _dist3(t0, t1, t2, g0, g1, g2))
        d_goal[k] = min(d, _dist3(t0, t1, t2, h0, h1, h2))
