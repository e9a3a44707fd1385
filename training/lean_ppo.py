"""sb3-contrib's MaskablePPO with the same arithmetic in fewer operations.

:class:`LeanMaskablePPO` is ``sb3_contrib.MaskablePPO`` with a leaner rollout
collection and update for the configuration attgym trains (a ``MaskableActorCriticPolicy``
with the flatten extractor and an ``MlpExtractor``, a discrete action space, no value
clipping, ``torch.optim.Adam``). Every floating-point operation that reaches the weights,
the rollout buffer or the random streams has the value sb3-contrib's has, computed in the
same order and on the same shapes, so a run gives the same weights bit for bit
(``tests/test_lean_ppo.py`` compares the two after several updates). What it leaves out:

* the distribution objects: sb3-contrib's ``MaskableCategorical`` normalises the logits
  three times, and the middle normalisation is discarded; the lean path computes the
  first and the last, the ones the result depends on;
* the minibatch copies: the rollout is converted to tensors once per update instead of
  once per minibatch (the same values, gathered by index);
* the per-call bookkeeping of ``optimizer.zero_grad``, ``clip_grad_norm_`` and the fused
  Adam step (the same kernels: ``torch._foreach_norm``, ``torch._foreach_mul_``,
  ``torch._fused_adam_``), and the per-environment mask list of ``get_action_masks``
  (the batched environment's masks in one array);
* the per-module call machinery of the networks (the lean path runs only where no
  module has hooks);
* the slow path of the exponential: the second normalisation's ``logsumexp`` takes
  ``exp`` of the masked logits (about -1e8), which underflow to 0 through the math
  library's slow special-case path (about 10x the time of ``exp`` of ordinary values on
  this kind of CPU); :class:`_MaskedLogSumExp` takes ``exp`` of 0 there and writes the
  0 itself, the same values and gradients as ``torch.logsumexp``;
* the boolean selects: ``torch.where(masks, x, -1e8)`` and ``torch.where(masks, x, 0)``
  become ``x * valid + fill`` and ``x * valid`` with 0/1 and 0/-1e8 float masks
  (:class:`_Masks`; the same values up to the sign of a zero, several times faster);
* the per-minibatch gathers: the rollout is permuted once an epoch and the minibatches
  are its consecutive slices (the same rows).

The policy may also be :class:`training.prior_policy.PriorActorCriticPolicy` (the MLP
with a learned prior on its logits): its raw logits are ``action_net(latent_pi) +
policy.prior_logits(obs)``, the policy's own sum. Any other configuration (another
policy class such as ``SlotActorCriticPolicy``, value clipping, a non-fused or non-Adam
optimiser, several parameter groups) runs sb3-contrib's own code unchanged. A model
saved by this class loads with ``sb3_contrib.MaskablePPO`` and the other way round.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import torch as th
import torch.nn.functional as F
from gymnasium import spaces
from sb3_contrib import MaskablePPO
from sb3_contrib.common.maskable.buffers import MaskableRolloutBuffer
from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy
from sb3_contrib.common.maskable.utils import get_action_masks, is_masking_supported
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.torch_layers import FlattenExtractor, MlpExtractor
from stable_baselines3.common.utils import explained_variance
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from training.prior_policy import PriorActorCriticPolicy

__all__ = ["LeanMaskablePPO"]


class _MaskedLogSumExp(th.autograd.Function):
    """``x.logsumexp(-1, keepdim=True)`` for rows whose masked entries underflow in ``exp``.

    The masked entries of ``x`` (``valid`` 0) are ``-1e8`` less a log-probability, so
    ``exp(x - max)`` is 0 there in float32; this computes ``torch.logsumexp``'s
    operations (``amax``, ``exp`` of the difference, ``sum``, ``log``, ``add``) with those
    zeros written directly (``exp`` of 0, times 0), and its backward is ``torch``'s
    (``grad * exp(x - result)``) with the same zeros. Every row needs a valid entry (the
    caller checks).
    """

    @staticmethod
    def forward(ctx: Any, x: th.Tensor, valid: th.Tensor) -> th.Tensor:
        top = x.amax(dim=-1, keepdim=True)
        e = ((x - top) * valid).exp_().mul_(valid)
        out = e.sum(dim=-1, keepdim=True).log_().add_(top)
        ctx.save_for_backward(x, out, valid)
        return out

    @staticmethod
    def backward(ctx: Any, grad: th.Tensor) -> tuple[th.Tensor, None]:
        x, out, valid = ctx.saved_tensors
        return grad * ((x - out) * valid).exp_().mul_(valid), None


class _Masks(NamedTuple):
    """Action masks as the lean arithmetic uses them.

    ``valid`` is 1.0 where an action is valid and 0.0 elsewhere, ``fill`` 0.0 and
    ``-1e8`` (sb3-contrib's masked logit): ``x * valid + fill`` is ``torch.where(masks,
    x, -1e8)`` and ``x * valid`` is ``torch.where(masks, x, 0)``, the same values (up to
    the sign of a zero) in a fraction of the time of a boolean select. ``complete``: every
    row has a valid action.
    """

    valid: th.Tensor
    fill: th.Tensor
    complete: bool

    @classmethod
    def of(cls, masks: th.Tensor) -> _Masks:
        """From boolean masks."""
        valid = masks.to(th.float32)
        return cls(valid, (valid - 1.0) * 1e8, bool(masks.any(dim=-1).all()))


def _batched_masks(env: VecEnv) -> Any:
    """The innermost environment's ``action_masks`` method when it gives the batch at once."""
    inner = env
    while isinstance(inner, VecEnvWrapper):
        inner = inner.venv
    fn = getattr(type(inner), "action_masks", None)
    return inner.action_masks if callable(fn) else None


def _forward(seq: th.nn.Sequential, x: th.Tensor) -> th.Tensor:
    """``seq(x)`` without the per-module call machinery (the lean path has no hooks)."""
    for m in seq:
        x = m.forward(x)
    return x


#: The policy classes the lean path reproduces (exactly these, not their subclasses).
_LEAN_POLICIES = (MaskableActorCriticPolicy, PriorActorCriticPolicy)


class LeanMaskablePPO(MaskablePPO):  # type: ignore[misc]
    """``sb3_contrib.MaskablePPO``, bit for bit, with a leaner collection and update.

    Takes exactly ``MaskablePPO``'s arguments; see the module docstring for what differs
    (nothing in the results) and when sb3-contrib's own code runs instead.
    """

    # -- which path --------------------------------------------------------------------------
    def _lean(self) -> bool:
        """Whether this model's configuration is the one the lean path reproduces."""
        p = self.policy
        if type(p) not in _LEAN_POLICIES or not p.share_features_extractor:
            return False
        if not isinstance(self.action_space, spaces.Discrete):
            return False
        if not isinstance(self.observation_space, spaces.Box):
            return False
        if self.observation_space.dtype != np.float32:
            return False
        if type(p.features_extractor) is not FlattenExtractor:
            return False
        if type(p.mlp_extractor) is not MlpExtractor or self.clip_range_vf is not None:
            return False
        if any(m._forward_hooks or m._forward_pre_hooks for m in p.modules()):
            return False
        if type(self.rollout_buffer) is not MaskableRolloutBuffer:
            return False
        opt = p.optimizer
        if type(opt) is not th.optim.Adam or len(opt.param_groups) != 1:
            return False
        g = opt.param_groups[0]
        return bool(
            g["fused"]
            and not g["amsgrad"]
            and not g["maximize"]
            and not g["capturable"]
            and not g["differentiable"]
            and not g.get("decoupled_weight_decay", False)
            and not isinstance(g["lr"], th.Tensor)
            and all(q.device.type == "cpu" and q.dtype == th.float32 for q in g["params"])
        )

    # -- the policy's arithmetic -----------------------------------------------------------
    def _logits(
        self, latent_pi: th.Tensor, masks: _Masks, obs: th.Tensor | None = None
    ) -> th.Tensor:
        """Masked, normalised logits (``MaskableCategorical`` after ``apply_masking``).

        ``obs`` (B, obs_dim) is needed by a :class:`PriorActorCriticPolicy` (its prior).
        """
        n = int(self.action_space.n)
        p = self.policy
        raw = p.action_net.forward(latent_pi)
        if type(p) is PriorActorCriticPolicy:
            if obs is None:
                raise ValueError("the logits of a PriorActorCriticPolicy need the observation")
            raw = raw + p.prior_logits(obs)
        raw = raw.view(-1, n)
        first = raw - raw.logsumexp(dim=-1, keepdim=True)
        masked = first * masks.valid + masks.fill
        if not masks.complete:  # a row without a valid action: torch's own logsumexp
            return masked - masked.logsumexp(dim=-1, keepdim=True)
        return masked - _MaskedLogSumExp.apply(masked, masks.valid)

    def _act(self, obs: th.Tensor, masks: _Masks) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Sampled actions, values and log-probabilities (the policy's ``forward``)."""
        p = self.policy
        latent_pi = _forward(p.mlp_extractor.policy_net, obs)
        latent_vf = _forward(p.mlp_extractor.value_net, obs)
        values = p.value_net.forward(latent_vf)
        logits = self._logits(latent_pi, masks, obs)
        probs = F.softmax(logits, dim=-1)
        actions = th.multinomial(probs, 1, True).T.reshape(-1)
        log_prob = logits.gather(-1, actions.long().unsqueeze(-1)).squeeze(-1)
        return actions, values, log_prob

    def _evaluate(
        self, obs: th.Tensor, actions: th.Tensor, masks: _Masks
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Values, log-probabilities and entropies (the policy's ``evaluate_actions``)."""
        p = self.policy
        latent_pi = _forward(p.mlp_extractor.policy_net, obs)
        latent_vf = _forward(p.mlp_extractor.value_net, obs)
        logits = self._logits(latent_pi, masks, obs)
        log_prob = logits.gather(-1, actions.unsqueeze(-1)).squeeze(-1)
        values = p.value_net.forward(latent_vf)
        p_log_p = logits * F.softmax(logits, dim=-1) * masks.valid
        return values, log_prob, -p_log_p.sum(-1)

    def _value(self, obs: np.ndarray) -> th.Tensor:
        """The critic's value of one observation (the policy's ``predict_values``)."""
        p = self.policy
        x = th.as_tensor(np.array(obs).reshape((-1, *self.observation_space.shape)))
        return p.value_net.forward(_forward(p.mlp_extractor.value_net, x))

    # -- collection --------------------------------------------------------------------------
    def collect_rollouts(  # type: ignore[override]
        self,
        env: VecEnv,
        callback: BaseCallback,
        rollout_buffer: RolloutBuffer,
        n_rollout_steps: int,
        use_masking: bool = True,
    ) -> bool:
        """Fill the rollout buffer (sb3-contrib's ``collect_rollouts``, the same values)."""
        if not (use_masking and self._lean()):
            done = super().collect_rollouts(
                env, callback, rollout_buffer, n_rollout_steps, use_masking
            )
            return bool(done)
        assert isinstance(rollout_buffer, MaskableRolloutBuffer)
        assert self._last_obs is not None, "No previous observation was provided"
        if not is_masking_supported(env):
            raise ValueError(
                "Environment does not support action masking. Consider using ActionMasker wrapper"
            )
        batched = _batched_masks(env)
        self.policy.set_training_mode(False)
        n_steps = 0
        rollout_buffer.reset()
        callback.on_rollout_start()
        new_obs: Any = self._last_obs
        dones: Any = self._last_episode_starts
        while n_steps < n_rollout_steps:
            action_masks = np.asarray(batched()) if batched is not None else get_action_masks(env)
            with th.no_grad():
                obs_tensor = th.as_tensor(self._last_obs)
                masks = _Masks.of(
                    th.as_tensor(action_masks, dtype=th.bool).reshape(
                        env.num_envs, int(self.action_space.n)
                    )
                )
                actions_t, values, log_probs = self._act(obs_tensor, masks)
            actions = actions_t.numpy()
            new_obs, rewards, dones, infos = env.step(actions)
            self.num_timesteps += env.num_envs
            callback.update_locals(locals())
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            n_steps += 1
            actions = actions.reshape(-1, 1)
            for idx in np.flatnonzero(dones).tolist():
                info = infos[idx]
                if info.get("terminal_observation") is not None and info.get(
                    "TimeLimit.truncated", False
                ):
                    with th.no_grad():
                        terminal_value = self._value(info["terminal_observation"])[0]
                    rewards[idx] += self.gamma * terminal_value
            rollout_buffer.add(
                self._last_obs,
                actions,
                rewards,
                self._last_episode_starts,
                values,
                log_probs,
                action_masks=action_masks,
            )
            self._last_obs = new_obs
            self._last_episode_starts = dones
        with th.no_grad():
            values = self.policy.predict_values(th.as_tensor(new_obs))
        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)
        callback.on_rollout_end()
        return True

    # -- update ------------------------------------------------------------------------------
    def _adam_step(self, params: list[th.Tensor], max_grad_norm: float) -> None:
        """``clip_grad_norm_`` then the fused Adam step, with torch's own kernels."""
        grads = [q.grad for q in params]
        if any(g is None for g in grads):  # a frozen or unused parameter: torch's own path
            th.nn.utils.clip_grad_norm_(params, max_grad_norm)
            self.policy.optimizer.step()
            return
        norms = th._foreach_norm(grads, 2.0)
        total = th.linalg.vector_norm(th.stack(list(norms)), 2.0)
        th._foreach_mul_(grads, th.clamp(max_grad_norm / (total + 1e-6), max=1.0))
        opt = self.policy.optimizer
        g = opt.param_groups[0]
        state = [opt.state[q] for q in params]
        if any(len(s) == 0 for s in state):  # the first step creates Adam's state
            opt.step()
            return
        steps = [s["step"] for s in state]
        beta1, beta2 = g["betas"]
        th._foreach_add_(steps, 1)
        th._fused_adam_(
            params,
            grads,
            [s["exp_avg"] for s in state],
            [s["exp_avg_sq"] for s in state],
            [],
            steps,
            amsgrad=False,
            lr=g["lr"],
            beta1=float(beta1),
            beta2=float(beta2),
            weight_decay=g["weight_decay"],
            eps=g["eps"],
            maximize=False,
            grad_scale=None,
            found_inf=None,
        )

    def train(self) -> None:
        """One PPO update on the rollout buffer (sb3-contrib's ``train``, the same values)."""
        if not self._lean():
            super().train()
            return
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        buf = self.rollout_buffer
        assert isinstance(buf, MaskableRolloutBuffer) and buf.full
        n = buf.buffer_size * buf.n_envs
        params = list(self.policy.optimizer.param_groups[0]["params"])
        data: dict[str, th.Tensor] | None = None
        complete = True
        entropy_losses: list[th.Tensor] = []
        pg_losses: list[th.Tensor] = []
        value_losses: list[th.Tensor] = []
        clip_fractions: list[th.Tensor] = []
        approx_kl_divs: list[th.Tensor] = []
        continue_training = True
        loss = th.zeros(())
        for epoch in range(self.n_epochs):
            approx_kl_divs = []
            # the buffer's own draw, once an epoch, from numpy's global stream as SB3 seeds it
            perm = th.from_numpy(np.random.permutation(n))  # noqa: NPY002
            if data is None:
                data, complete = self._flat_rollout(buf)
            shuffled = {k: v.index_select(0, perm) for k, v in data.items()}
            for start in range(0, n, self.batch_size):
                part = {k: v[start : start + self.batch_size] for k, v in shuffled.items()}
                actions = part["actions"].long().flatten()
                masks = _Masks(part["valid"], part["fill"], complete)
                values, log_prob, entropy = self._evaluate(part["observations"], actions, masks)
                values = values.flatten()
                advantages = part["advantages"]
                if self.normalize_advantage:
                    advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
                old_log_prob = part["log_probs"]
                ratio = th.exp(log_prob - old_log_prob)
                policy_loss_1 = advantages * ratio
                policy_loss_2 = advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range)
                policy_loss = -th.min(policy_loss_1, policy_loss_2).mean()
                pg_losses.append(policy_loss.detach())
                clip_fractions.append(th.mean((th.abs(ratio - 1) > clip_range).float()))
                value_loss = F.mse_loss(part["returns"], values)
                value_losses.append(value_loss.detach())
                entropy_loss = -th.mean(entropy)
                entropy_losses.append(entropy_loss.detach())
                loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss
                with th.no_grad():
                    log_ratio = log_prob - old_log_prob
                    approx_kl_div = th.mean((th.exp(log_ratio) - 1) - log_ratio).cpu().numpy()
                    approx_kl_divs.append(approx_kl_div)
                if self.target_kl is not None and approx_kl_div > 1.5 * self.target_kl:
                    continue_training = False
                    if self.verbose >= 1:
                        print(
                            f"Early stopping at step {epoch} due to reaching max kl: "
                            f"{approx_kl_div:.2f}"
                        )
                    break
                for q in params:
                    q.grad = None
                loss.backward()
                self._adam_step(params, float(self.max_grad_norm))
            self._n_updates += 1
            if not continue_training:
                break
        explained_var = explained_variance(buf.values.flatten(), buf.returns.flatten())

        def mean(xs: list[th.Tensor]) -> float:
            return float(np.mean(th.stack(xs).tolist())) if xs else float("nan")

        self.logger.record("train/entropy_loss", mean(entropy_losses))
        self.logger.record("train/policy_gradient_loss", mean(pg_losses))
        self.logger.record("train/value_loss", mean(value_losses))
        self.logger.record("train/approx_kl", np.mean(approx_kl_divs))
        self.logger.record("train/clip_fraction", mean(clip_fractions))
        self.logger.record("train/loss", loss.item())
        self.logger.record("train/explained_variance", explained_var)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)

    def _flat_rollout(self, buf: MaskableRolloutBuffer) -> tuple[dict[str, th.Tensor], bool]:
        """The rollout as flat tensors, in the buffer's own (env-major) order.

        Also returns whether every step had a valid action (:class:`_Masks`).
        """
        if not buf.generator_ready:
            for name in (
                "observations",
                "actions",
                "values",
                "log_probs",
                "advantages",
                "returns",
                "action_masks",
            ):
                buf.__dict__[name] = buf.swap_and_flatten(buf.__dict__[name])
            buf.generator_ready = True
        masks = _Masks.of(th.as_tensor(buf.action_masks.reshape(-1, buf.mask_dims), dtype=th.bool))
        return {
            "observations": th.as_tensor(buf.observations),
            "actions": th.as_tensor(buf.actions),
            "log_probs": th.as_tensor(buf.log_probs.reshape(-1)),
            "advantages": th.as_tensor(buf.advantages.reshape(-1)),
            "returns": th.as_tensor(buf.returns.reshape(-1)),
            "valid": masks.valid,
            "fill": masks.fill,
        }, masks.complete
