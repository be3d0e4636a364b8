"""IPPO and MAPPO on SB3: one shared decentralised actor, a local or a centralised critic.

Each sub-environment row carries the agent's 33 local features followed by the
critic's privileged columns (:func:`baselines.features.critic_features`: every
vehicle's formation error and velocity, the reference velocity and the agent's
one-hot identity, computed from the global state). :class:`SplitCriticPolicy`
feeds the actor the first 33 columns only, always, and the critic either the
same 33 (``critic = "local"``: IPPO with parameter sharing) or every column
(``critic = "central"``: MAPPO). The env, the actor, its start and every PPO
setting are then the same in both, so a difference between them is the critic's.

Why SB3 and not TorchRL's or BenchMARL's MAPPO: the project's batched simulator
steps every agent of every fleet in one call and SB3 trains on it directly (one
row per agent); TorchRL's multi-agent PPO would re-batch it through its own env
interface and keep a second copy of the training loop, evaluation and export the
other checkpoints already use. The change MAPPO needs is only which columns the
value network reads, ~60 lines here. docs/marl.md has the study.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from .features import FEATURE_DIM, critic_dim, critic_features

CRITICS = ("local", "central")


class Columns(BaseFeaturesExtractor):
    """The observation's columns ``[start, stop)``."""

    def __init__(self, observation_space: spaces.Box, start: int, stop: int) -> None:
        super().__init__(observation_space, stop - start)
        self.start, self.stop = start, stop

    def forward(self, obs: th.Tensor) -> th.Tensor:
        return obs[..., self.start : self.stop]


def _mlp(width_in: int, arch: list[int], act: type[th.nn.Module]) -> th.nn.Sequential:
    layers: list[th.nn.Module] = []
    for w in arch:
        layers += [th.nn.Linear(width_in, w), act()]
        width_in = w
    return th.nn.Sequential(*layers)


class SplitMlpExtractor(th.nn.Module):
    """SB3's MlpExtractor with separate input widths for the actor and the critic."""

    def __init__(self, pi_dim: int, vf_dim: int, net_arch: dict[str, list[int]], act: type[th.nn.Module]) -> None:
        super().__init__()
        self.policy_net = _mlp(pi_dim, net_arch["pi"], act)
        self.value_net = _mlp(vf_dim, net_arch["vf"], act)
        self.latent_dim_pi = net_arch["pi"][-1] if net_arch["pi"] else pi_dim
        self.latent_dim_vf = net_arch["vf"][-1] if net_arch["vf"] else vf_dim

    def forward(self, features: tuple[th.Tensor, th.Tensor]) -> tuple[th.Tensor, th.Tensor]:
        return self.forward_actor(features[0]), self.forward_critic(features[1])

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        return self.policy_net(features)

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        return self.value_net(features)


class SplitCriticPolicy(ActorCriticPolicy):
    """Actor on the first ``actor_dim`` columns; critic on those (``critic="local"``) or on all (``"central"``)."""

    def __init__(self, *args: Any, critic: str = "local", actor_dim: int = FEATURE_DIM, **kwargs: Any) -> None:
        if critic not in CRITICS:
            raise ValueError(f"critic must be one of {CRITICS}, got {critic!r}")
        self.critic_kind, self.actor_dim = critic, int(actor_dim)
        kwargs["share_features_extractor"] = False
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        width = int(self.observation_space.shape[0])
        self.pi_features_extractor = Columns(self.observation_space, 0, self.actor_dim)
        stop = width if self.critic_kind == "central" else self.actor_dim
        self.vf_features_extractor = Columns(self.observation_space, 0, stop)
        self.features_extractor = self.pi_features_extractor
        arch = self.net_arch if isinstance(self.net_arch, dict) else {"pi": self.net_arch, "vf": self.net_arch}
        self.mlp_extractor = SplitMlpExtractor(self.actor_dim, stop, arch, self.activation_fn)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(critic=self.critic_kind, actor_dim=self.actor_dim)
        return data


def state_transform(offsets: np.ndarray) -> Any:
    """The critic's columns for a fleet with these formation slots (FormationVecEnv's ``state_transform``)."""
    offsets = np.asarray(offsets, dtype=float)

    def transform(states: np.ndarray) -> np.ndarray:
        return critic_features(states, offsets)

    return transform


def observation_space(n_agents: int) -> spaces.Box:
    """A row: the actor's 33 features, then the critic's columns for a fleet of ``n_agents``."""
    return spaces.Box(-10.0, 10.0, (FEATURE_DIM + critic_dim(n_agents),), np.float32)


def load_actor_weights(model: Any, folder: Any, new_inputs: int = 0) -> None:
    """Copy a shipped actor (``actor.safetensors``) into ``model``'s actor: its policy MLP and action head.

    ``new_inputs``: the model's observation has that many columns after the actor's (an error memory the
    actor was not trained with); their first-layer weights start at zero, so the model acts as the actor
    did until training gives them weight."""
    from pathlib import Path

    from .actor import read_actor

    actor, _ = read_actor(Path(folder))
    linears = [m for m in model.policy.mlp_extractor.policy_net if isinstance(m, th.nn.Linear)]
    linears.append(model.policy.action_net)
    if len(linears) != len(actor.layers):
        raise ValueError(f"{folder}: actor has {len(actor.layers)} layers, the model's actor {len(linears)}")
    with th.no_grad():
        for k, (lin, (w, b)) in enumerate(zip(linears, actor.layers, strict=True)):
            want = (w.shape[0], w.shape[1] + (new_inputs if k == 0 else 0))
            if tuple(lin.weight.shape) != want:
                extra = f" and {new_inputs} new input(s)" if k == 0 and new_inputs else ""
                raise ValueError(
                    f"{folder}: layer {tuple(w.shape)}{extra} does not fit the model's {tuple(lin.weight.shape)}"
                )
            lin.weight.zero_()
            lin.weight[:, : w.shape[1]] = th.as_tensor(w)
            lin.bias.copy_(th.as_tensor(b))
