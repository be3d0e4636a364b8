"""PPO with CAPS smoothness regularisation (Mysore et al., "Regularizing action policies for smooth
control with reinforcement learning", ICRA 2021).

A policy trained for accuracy alone learns to act near bang-bang: at a 20 Hz decision rate its force
alternates at 10 Hz with no cost to the return the reward can see. CAPS adds two terms to the PPO loss,
both on the policy's deterministic action ``mu(s)`` (the mean of the Gaussian):

* temporal, ``lambda_T * E || mu(s_t) - mu(s_{t+1}) ||_2`` over consecutive states of one episode in the
  rollout: successive commands should be close;
* spatial, ``lambda_S * E || mu(s) - mu(s + sigma eps) ||_2`` with ``eps ~ N(0, I)``: nearby states (here
  the body features, of order one) should map to nearby commands, so noise does not become chatter.

Only the loss changes; rollouts, advantages, clipping and the value function are SB3's PPO. docs/benchmark.md
reports what each term does to accuracy and force variation.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.utils import explained_variance
from torch.nn import functional as F


class CapsPPO(PPO):
    """SB3 PPO whose loss adds the CAPS temporal and spatial terms (``caps_temporal``, ``caps_spatial``
    weights; ``caps_sigma`` the spatial perturbation's std in observation units). With both weights 0 the
    update is PPO's (same minibatches, same loss)."""

    def __init__(
        self, *args: Any, caps_temporal: float = 0.0, caps_spatial: float = 0.0, caps_sigma: float = 0.05, **kw: Any
    ) -> None:
        for name, value in (
            ("caps_temporal", caps_temporal),
            ("caps_spatial", caps_spatial),
            ("caps_sigma", caps_sigma),
        ):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0:
                raise ValueError(f"CapsPPO: {name} must be a finite number >= 0, got {value!r}")
        self.caps_temporal = float(caps_temporal)
        self.caps_spatial = float(caps_spatial)
        self.caps_sigma = float(caps_sigma)
        super().__init__(*args, **kw)
        if not isinstance(self.action_space, spaces.Box):
            raise ValueError("CapsPPO: the CAPS terms compare continuous actions (a Box action space)")

    def _mean_action(self, obs: th.Tensor) -> th.Tensor:
        return self.policy.get_distribution(obs).mode()

    def _temporal_pairs(self) -> tuple[th.Tensor, th.Tensor] | None:
        """(s_t, s_{t+1}) of the rollout where both lie in one episode (the buffer before it is flattened)."""
        buf = self.rollout_buffer
        obs = np.asarray(buf.observations)  # [n_steps, n_envs, D]
        starts = np.asarray(buf.episode_starts)  # [n_steps, n_envs]: 1 where s_t began a new episode
        if obs.ndim != 3 or obs.shape[0] < 2:
            return None
        same = starts[1:] == 0  # s_{t+1} continues s_t's episode
        if not same.any():
            return None
        t, e = np.nonzero(same)
        return th.as_tensor(obs[t, e], device=self.device), th.as_tensor(obs[t + 1, e], device=self.device)

    def train(self) -> None:
        """PPO's update with the CAPS terms added to each minibatch's loss."""
        if self.caps_temporal == 0 and self.caps_spatial == 0:
            return super().train()
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        clip_vf = None if self.clip_range_vf is None else self.clip_range_vf(self._current_progress_remaining)  # type: ignore[operator]
        pairs = self._temporal_pairs() if self.caps_temporal > 0 else None  # (before get() flattens the buffer)
        rng = np.random.default_rng(int(self.num_timesteps))
        logs: dict[str, list[float]] = {k: [] for k in ("pg", "vf", "ent", "kl", "clip", "caps_t", "caps_s")}
        keep_going = True
        loss = th.zeros(())
        for _ in range(self.n_epochs):
            for data in self.rollout_buffer.get(self.batch_size):
                values, log_prob, entropy = self.policy.evaluate_actions(data.observations, data.actions)
                values = values.flatten()
                adv = data.advantages
                if self.normalize_advantage and len(adv) > 1:
                    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                ratio = th.exp(log_prob - data.old_log_prob)
                pg = -th.min(adv * ratio, adv * th.clamp(ratio, 1 - clip_range, 1 + clip_range)).mean()
                pred = (
                    values
                    if clip_vf is None
                    else data.old_values + th.clamp(values - data.old_values, -clip_vf, clip_vf)
                )
                vf = F.mse_loss(data.returns, pred)
                ent = -th.mean(-log_prob) if entropy is None else -th.mean(entropy)
                loss = pg + self.ent_coef * ent + self.vf_coef * vf
                if pairs is not None:
                    k = rng.integers(0, len(pairs[0]), size=min(len(data.observations), len(pairs[0])))
                    idx = th.as_tensor(k, device=self.device)
                    a, b = self._mean_action(pairs[0][idx]), self._mean_action(pairs[1][idx])
                    caps_t = th.linalg.vector_norm(a - b, dim=-1).mean()
                    loss = loss + self.caps_temporal * caps_t
                    logs["caps_t"].append(caps_t.item())
                if self.caps_spatial > 0:
                    obs = data.observations
                    near = obs + self.caps_sigma * th.randn_like(obs)
                    caps_s = th.linalg.vector_norm(self._mean_action(obs) - self._mean_action(near), dim=-1).mean()
                    loss = loss + self.caps_spatial * caps_s
                    logs["caps_s"].append(caps_s.item())
                with th.no_grad():
                    log_ratio = log_prob - data.old_log_prob
                    kl = th.mean((th.exp(log_ratio) - 1) - log_ratio).item()
                logs["pg"].append(pg.item())
                logs["vf"].append(vf.item())
                logs["ent"].append(ent.item())
                logs["kl"].append(kl)
                logs["clip"].append(th.mean((th.abs(ratio - 1) > clip_range).float()).item())
                if self.target_kl is not None and kl > 1.5 * self.target_kl:
                    keep_going = False
                    break
                self.policy.optimizer.zero_grad()
                loss.backward()
                th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
                self.policy.optimizer.step()
            self._n_updates += 1
            if not keep_going:
                break
        ev = explained_variance(self.rollout_buffer.values.flatten(), self.rollout_buffer.returns.flatten())
        for key, name in (("pg", "policy_gradient_loss"), ("vf", "value_loss"), ("ent", "entropy_loss"),
                          ("kl", "approx_kl"), ("clip", "clip_fraction"), ("caps_t", "caps_temporal"),
                          ("caps_s", "caps_spatial")):  # fmt: skip
            if logs[key]:
                self.logger.record(f"train/{name}", float(np.mean(logs[key])))
        self.logger.record("train/loss", loss.item())
        self.logger.record("train/explained_variance", ev)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)
