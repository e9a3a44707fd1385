"""The natively batched environment: B instances stepped in one compiled, threaded call.

``gymnasium.make_vec("attgym/ConstrainedSlew-v1", num_envs=B)`` (and ``-v0``) returns a
:class:`ConstrainedSlewVectorEnv`: it holds B single environments
(:class:`~attgym.envs.constrained_slew.ConstrainedSlewEnv`) for their arguments, random
generators, instance draws and episode-end bookkeeping, and steps all of them with one
call of :func:`attgym.envs.transition.batch_transition`, which runs the single
environment's own compiled transition for each sub-environment over the machine's
threads. There is no second copy of the dynamics, the reward or the observation.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numba.typed import List
from numpy.typing import NDArray

from attgym.core.grid import N_SLOTS
from attgym.envs import transition as tr
from attgym.envs.constrained_slew import ConstrainedSlewEnv, InvalidActionError
from attgym.envs.constrained_slew_v1 import ConstrainedSlewEnvV1
from attgym.envs.constrained_slew_v2 import ConstrainedSlewEnvV2
from attgym.model.limits import is_integer

__all__ = [
    "ConstrainedSlewVectorEnv",
    "ConstrainedSlewVectorEnvV1",
    "ConstrainedSlewVectorEnvV2",
    "sub_info",
]

_MODES = {AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP}


def sub_info(infos: dict[str, Any], b: int) -> dict[str, Any]:
    """Sub-environment ``b``'s entries of a vector ``info`` (Gymnasium's arrays + ``_key`` masks).

    The inverse of the batching: the dict the single environment gave (nested dicts
    such as ``path_costs`` and ``final_info`` recursively).
    """
    out: dict[str, Any] = {}
    for k, v in infos.items():
        if k.startswith("_") or not infos[f"_{k}"][b]:
            continue
        out[k] = sub_info(v, b) if isinstance(v, dict) else v[b]
    return out


class ConstrainedSlewVectorEnv(VectorEnv):
    """``attgym/ConstrainedSlew-v0`` batched: B sub-environments in one compiled call.

    Description
    -----------
    ``num_envs`` independent copies of :class:`ConstrainedSlewEnv` built with the same
    arguments; sub-environment ``i`` gives, for the same seed, instances and actions,
    exactly the observations, rewards, terminations, truncations and infos of a single
    environment reset with seed ``seed + i`` (``tests/test_env_batched.py``). A step
    validates the B actions, then runs every sub-environment's transition in one call
    (:func:`attgym.envs.transition.batch_transition`, threads over the machine's cores:
    ``numba.set_num_threads`` sets how many), then resets the ended ones (autoreset).

    Action Space
    ------------
    ``MultiDiscrete([52] * num_envs)``: one link slot per sub-environment
    (``single_action_space`` is ``Discrete(52)``). :meth:`action_masks` gives the valid
    ones, shape (B, 52), also in ``info["action_mask"]``.

    Observation Space
    -----------------
    The single environment's ``Box`` batched: shape (B, D), float32, row ``i`` the
    observation of sub-environment ``i`` (table in :class:`ConstrainedSlewEnv`).

    Rewards
    -------
    As the single environment, per sub-environment (float64, shape (B,)); 0 on a
    next-step autoreset step.

    Starting State
    --------------
    ``reset(seed=s)`` resets sub-environment ``i`` with seed ``s + i`` (a list of B
    seeds is used as given); ``options`` go to every sub-environment.

    Episode End
    -----------
    Per sub-environment, as the single environment: termination at the goal node,
    truncation at ``max_steps``. Autoreset (Gymnasium 1.x, ``metadata["autoreset_mode"]``):
    ``"NextStep"`` (default) resets an ended sub-environment on the next ``step``, whose
    action for it is ignored and whose reward is 0; ``"SameStep"`` resets it in the step
    that ended it and returns the last observation and info in ``info["final_obs"]`` and
    ``info["final_info"]``. ``info`` is Gymnasium's dict of arrays with ``_key`` masks;
    episode-end entries are present only for the sub-environments that ended (arrays of
    different lengths, such as ``node_path``, are object arrays).

    Arguments
    ---------
    ======================  ================  ==============================================
    Argument                Default           Meaning
    ======================  ================  ==============================================
    ``num_envs``            ``1``             sub-environments (B >= 1)
    ``autoreset_mode``      ``'NextStep'``    ``"NextStep"`` or ``"SameStep"`` (or the enum)
    ``**kwargs``                              the single environment's arguments, except
                                              ``render_mode``
    ======================  ================  ==============================================

    Raises
    ------
    ValueError
        On ``num_envs < 1``, an unknown ``autoreset_mode``, a ``render_mode``, or an
        action batch of the wrong shape, dtype (NaN included) or range.
    InvalidActionError
        On a masked action with ``invalid_action="raise"``, naming the sub-environment
        and the action; no sub-environment has moved (``invalid_action="noop"`` makes it
        the single environment's penalised no-op instead).

    Notes
    -----
    It pickles and deep-copies as the single environment does: the copy holds copies
    of the sub-environments (instances, random generators, episodes in progress) and
    rebuilds the compiled structures, so it continues bit-identically.

    Version History
    ---------------
    * v0, v1: introduced with the batched environment (attgym 0.2); each sub-environment
      is the single environment of the same version.
    """

    env_class: type[ConstrainedSlewEnv] = ConstrainedSlewEnv
    envs: list[ConstrainedSlewEnv]
    env_kwargs: dict[str, Any]
    autoreset_mode: AutoresetMode
    _obs: NDArray[np.float32]
    _rew: NDArray[np.float64]
    _term: NDArray[np.bool_]
    _trunc: NDArray[np.bool_]
    _dead: NDArray[np.bool_]
    _iv: NDArray[np.int64]
    _fv: NDArray[np.float64]
    _mask: NDArray[np.bool_]
    _targets: NDArray[np.int64]
    _ended: NDArray[np.bool_]
    _Is: Any
    _Es: Any
    _bound: list[tuple[Any, Any]]
    _started: bool
    _v1: bool
    metadata: dict[str, Any] = {  # noqa: RUF012 (Gymnasium's class attribute)
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": [],
    }

    def __init__(
        self,
        num_envs: int = 1,
        *,
        autoreset_mode: str | AutoresetMode = "NextStep",
        **kwargs: Any,
    ) -> None:
        if not is_integer(num_envs) or int(num_envs) < 1:
            raise ValueError(f"num_envs={num_envs!r} must be an integer >= 1")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            mode = None
        if mode not in _MODES:
            raise ValueError(
                f"autoreset_mode={autoreset_mode!r} must be 'NextStep' or 'SameStep' "
                "(gymnasium.vector.AutoresetMode)"
            )
        if kwargs.get("render_mode") is not None:
            raise ValueError(
                "the batched environment does not render; build a single environment with "
                f"render_mode={kwargs['render_mode']!r} to watch an episode"
            )
        kwargs.pop("render_mode", None)
        B = int(num_envs)
        self.num_envs = B
        self.envs: list[ConstrainedSlewEnv] = [self.env_class(**kwargs) for _ in range(B)]
        self.env_kwargs = dict(kwargs)
        e0 = self.envs[0]
        self.single_observation_space = e0.observation_space
        self.single_action_space = gym.spaces.Discrete(N_SLOTS)
        self.observation_space = batch_space(self.single_observation_space, B)
        self.action_space = batch_space(self.single_action_space, B)
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.autoreset_mode = mode
        self.render_mode = None
        shape = self.single_observation_space.shape
        assert shape is not None  # a Box of one dimension
        D = int(shape[0])
        self._obs = np.zeros((B, D), dtype=np.float32)
        self._rew = np.zeros(B)
        self._term = np.zeros(B, dtype=bool)
        self._trunc = np.zeros(B, dtype=bool)
        self._dead = np.zeros(B, dtype=bool)
        self._iv = np.zeros((B, tr.IV_SIZE), dtype=np.int64)
        self._fv = np.zeros((B, tr.FV_SIZE))
        self._mask = np.zeros((B, N_SLOTS), dtype=bool)
        self._targets = np.zeros(B, dtype=np.int64)
        self._ended = np.zeros(B, dtype=bool)  # next step resets them (NextStep)
        self._Is: Any = None  # numba typed Lists of the sub-environments' structures
        self._Es: Any = None
        self._bound: list[tuple[Any, Any]] = []
        self._started = False
        self._v1 = isinstance(e0, ConstrainedSlewEnvV1)

    # -- Gymnasium VectorEnv API -------------------------------------------------------------
    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset every sub-environment (sub-environment ``i`` with seed ``seed + i``)."""
        B = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * B
        elif is_integer(seed):
            seeds = [int(seed) + i for i in range(B)]
        elif isinstance(seed, list | tuple) and len(seed) == B:
            seeds = list(seed)
        else:
            raise ValueError(f"seed={seed!r} must be None, an int or a list of {B} seeds")
        infos: dict[str, Any] = {}
        for b, env in enumerate(self.envs):
            self._obs[b], info = env.reset(seed=seeds[b], options=options)
            infos = self._add_info(infos, info, b)
        self._bind()
        self._ended[:] = False
        self._started = True
        return self._obs.copy(), infos

    def step(
        self, actions: Any
    ) -> tuple[
        NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict
    ]:
        """Step every sub-environment with its action (autoreset per ``autoreset_mode``)."""
        if not self._started:
            raise gym.error.ResetNeeded("call reset() before the first step()")
        a = self._check_actions(actions)
        envs = self.envs
        next_step = self.autoreset_mode is AutoresetMode.NEXT_STEP
        resetting = np.flatnonzero(self._ended) if next_step else np.zeros(0, dtype=np.int64)
        stepping = np.flatnonzero(~self._ended) if next_step else np.arange(self.num_envs)
        targets = self._targets[: stepping.size]
        tr.batch_targets(self._Is, self._Es, stepping, a[stepping], targets)
        bad = targets < 0
        if bad.any():
            if envs[0].invalid_action == "raise":
                k = int(np.flatnonzero(bad)[0])
                b = int(stepping[k])
                self._sync_row(b)
                try:
                    envs[b]._invalid(int(a[b]))
                except InvalidActionError as exc:
                    raise InvalidActionError(f"sub-environment {b}: {exc}") from None
            good = stepping[~bad]
            noop = stepping[bad]
        else:
            good, noop = stepping, stepping[:0]
        self._rew[:] = 0.0
        self._term[:] = False
        self._trunc[:] = False
        tr.batch_transition(
            self._Is, self._Es, good, targets[~bad] if bad.any() else targets, self._obs,
            self._rew, self._term, self._trunc, self._dead,
        )  # fmt: skip
        infos: dict[str, Any] = {}
        extra: list[tuple[int, dict[str, Any]]] = []  # (b, info) merged over the arrays
        for b in noop.tolist():
            env = self._sync_row(b)
            self._obs[b], r, term, trunc, info = env._invalid(int(a[b]))
            self._rew[b], self._term[b], self._trunc[b] = r, term, trunc
            extra.append((b, info))
        done = good[self._term[good] | self._trunc[good]]
        margins: list[float | None] = [None] * done.size
        if self._v1 and done.size:  # the final trajectories' certified checks, in parallel
            m = np.empty(done.size)
            tr.batch_final_margins(self._Is, self._Es, done, self._term[done], m)
            margins = list(m.tolist())
        for k, b in enumerate(done.tolist()):
            env = envs[b]
            at_goal = bool(self._term[b])
            info = env._info(bool(self._dead[b]), False, at_goal)
            self._rew[b] = env._episode_end(info, float(self._rew[b]), at_goal, margins[k])
            extra.append((b, info))
        ended = self._term | self._trunc
        if next_step:
            for b in resetting.tolist():
                self._obs[b], info = envs[b].reset()
                extra.append((b, info))
            self._ended[:] = ended
        else:
            for b, info in list(extra):
                if ended[b]:
                    infos = self._add_info(
                        infos, {"final_obs": self._obs[b].copy(), "final_info": info}, b
                    )
            extra = [(b, info) for b, info in extra if not ended[b]]
            for b in np.flatnonzero(ended).tolist():
                self._obs[b], info = envs[b].reset()
                extra.append((b, info))
        if resetting.size or ended.any():
            self._bind(np.flatnonzero(ended).tolist() + resetting.tolist())
        infos = self._step_infos(infos)
        for b, info in extra:
            infos = self._add_info(infos, info, b)
        return self._obs.copy(), self._rew.copy(), self._term.copy(), self._trunc.copy(), infos

    def action_masks(self) -> NDArray[np.bool_]:
        """Valid actions of every sub-environment, bool (B, 52) (sb3-contrib MaskablePPO)."""
        return np.stack([env._mask for env in self.envs])

    def goal_distances(self) -> NDArray[np.float64]:
        """Distance ``d`` (docs/design.md §3) of every sub-environment's node to its goal, (B,).

        From each instance's table of node distances (``d_goal``, computed once per
        instance by :func:`attgym.core.mrp.mrp_distance`); for reward shaping.
        """
        out = np.empty(self.num_envs)
        tr.batch_goal_distances(self._Is, self._Es, out)
        return out

    def close_extras(self, **kwargs: Any) -> None:
        """Close the sub-environments."""
        for env in self.envs:
            env.close()

    # -- pickling ----------------------------------------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_Is"] = state["_Es"] = None  # numba typed lists: rebuilt from the sub-envs
        state["_bound"] = []
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)  # the sub-environments rebuilt their compiled state
        if self._started:
            self._bind()

    # -- internals ---------------------------------------------------------------------------
    def _bind(self, which: list[int] | None = None) -> None:
        """Point the typed lists at the sub-environments' compiled structures.

        ``which``: the sub-environments that were reset (default all); a reset may draw
        a new instance (a new :class:`~attgym.envs.transition.InstanceData`) or grow the
        episode arrays (a new :class:`~attgym.envs.transition.EpisodeData`).
        """
        if self._Is is None:
            self._Is = List([env._I for env in self.envs])
            self._Es = List([env._E for env in self.envs])
            self._bound = [(env._I, env._E) for env in self.envs]
            return
        for b in range(self.num_envs) if which is None else which:
            env = self.envs[b]
            I_, E_ = self._bound[b]
            if I_ is not env._I:
                self._Is[b] = env._I
            if E_ is not env._E:
                self._Es[b] = env._E
            self._bound[b] = (env._I, env._E)

    def _sync_row(self, b: int) -> ConstrainedSlewEnv:
        """Sub-environment ``b`` with its link row set (the batched step skips it)."""
        env = self.envs[b]
        env._targets_row = env._inst.targets[env._node]  # type: ignore[union-attr]
        return env

    def _check_actions(self, actions: Any) -> NDArray[np.int64]:
        """The actions as int64 (B,), or a ValueError naming the rule."""
        B = self.num_envs
        a = np.asarray(actions)
        if a.shape != (B,):
            raise ValueError(
                f"actions must have shape ({B},), one link slot per sub-environment; got shape "
                f"{a.shape}"
            )
        if a.dtype.kind not in "iu":
            if a.dtype.kind == "f" and np.isnan(a).any():
                b = int(np.flatnonzero(np.isnan(a))[0])
                raise ValueError(f"actions[{b}] is NaN; actions must be integers in [0, 52)")
            raise ValueError(f"actions must be integers in [0, 52), got dtype {a.dtype}")
        bad = np.flatnonzero((a < 0) | (a >= N_SLOTS))
        if bad.size:
            b = int(bad[0])
            raise ValueError(
                f"actions[{b}] = {a[b]} is not in the action space Discrete({N_SLOTS}) of "
                f"sub-environment {b}"
            )
        return a.astype(np.int64, copy=False)

    def _step_infos(self, infos: dict[str, Any]) -> dict[str, Any]:
        """The entries every sub-environment has on every step, as arrays (masks all True)."""
        tr.batch_gather(self._Es, self._iv, self._fv, self._mask)
        iv, fv = self._iv, self._fv
        B = self.num_envs
        cols: dict[str, NDArray[Any]] = {
            "node": iv[:, tr.IV_NODE].copy(),
            "action_mask": self._mask.copy(),
            "cost": fv[:, tr.FV_P].copy(),
            "cost_direct": fv[:, tr.FV_P_DIRECT].copy(),
            "scale": fv[:, tr.FV_SCALE].copy(),
            "steps": iv[:, tr.IV_STEPS].copy(),
            "dead_end": iv[:, tr.IV_DEAD_END].astype(bool),
            "invalid_action": np.zeros(B, dtype=bool),
            "is_success": np.zeros(B, dtype=bool),
        }
        if self._v1:
            cols["constraint_cost"] = np.zeros(B)
            cols["reached_goal"] = np.zeros(B, dtype=bool)
        for k, v in cols.items():
            infos[k] = v
            infos[f"_{k}"] = np.ones(B, dtype=bool)
        return infos

    def _add_info(
        self, vector_infos: dict[str, Any], env_info: dict[str, Any], env_num: int
    ) -> dict[str, Any]:
        """Gymnasium's merge, with arrays of different shapes kept in object arrays."""
        for key, value in env_info.items():
            have = vector_infos.get(key)
            if (
                isinstance(value, np.ndarray)
                and isinstance(have, np.ndarray)
                and have.dtype != object
                and have.shape[1:] != value.shape
            ):
                obj = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(vector_infos[f"_{key}"]):
                    obj[i] = have[i]
                vector_infos[key] = obj
        return super()._add_info(vector_infos, env_info, env_num)


class ConstrainedSlewVectorEnvV1(ConstrainedSlewVectorEnv):
    """``attgym/ConstrainedSlew-v1`` batched (sub-environments :class:`ConstrainedSlewEnvV1`).

    As :class:`ConstrainedSlewVectorEnv` in every section; the sub-environments are v1's
    (feasible success, the constraint signal ``info["constraint_cost"]``, the
    ``violation``, ``violation_penalty`` and ``feasibility_features`` arguments).
    """

    env_class = ConstrainedSlewEnvV1


class ConstrainedSlewVectorEnvV2(ConstrainedSlewVectorEnvV1):
    """``attgym/ConstrainedSlew-v2`` batched (sub-environments :class:`ConstrainedSlewEnvV2`).

    As :class:`ConstrainedSlewVectorEnvV1`; the sub-environments are v2's (the per-link
    turn and margin blocks in the default observation).
    """

    env_class = ConstrainedSlewEnvV2
