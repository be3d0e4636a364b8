"""The three constructors of a versioned PettingZoo module, for one env version."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec

from ..scenarios.scenario import ScenarioLike
from .frontend import array_action, check_seed
from .options import check_env_version
from .parallel_env import AUVFormationParallelEnv


class CheckedAECWrapper(wrappers.BaseWrapper):
    """The AEC env's boundary: each action checked as the ParallelEnv checks it (real, finite, shape (6,),
    named by agent) before PettingZoo's buffer holds it, ``None`` for an agent that is done (PettingZoo's
    rule, said in words), ``step()``, ``last()`` and ``observe()`` before ``reset()`` and bad seeds named. Out-of-range values are
    clipped by the env, which reports them (``infos[agent]["saturated"]``)."""

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        self._started = False

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> None:
        check_seed(seed)
        super().reset(seed=seed, options=options)
        self._started = True

    def render(self) -> Any:
        if not self._started:
            raise RuntimeError("render() called before reset(): there is no state to draw yet; call reset() first")
        return super().render()

    def last(self, observe: bool = True) -> Any:
        if not self._started:
            raise RuntimeError("last() called before reset(): no agent has acted or observed yet; call reset() first")
        return super().last(observe)

    def observe(self, agent: str) -> Any:
        if not self._started:
            raise RuntimeError("observe() called before reset(): there is no observation yet; call reset() first")
        return super().observe(agent)

    def step(self, action: Any) -> None:
        if not self._started:
            raise RuntimeError("step() called before reset(): no episode has started; call reset() first")
        if not self.env.agents:
            return super().step(action)  # (PettingZoo's own warning: a step after the episode ended)
        agent = self.env.agent_selection
        if self.env.terminations[agent] or self.env.truncations[agent]:
            if action is not None:
                raise ValueError(f"{agent} is done (terminated or truncated): step it with None, PettingZoo's rule")
            return super().step(None)
        return super().step(array_action(action, self.env.action_space(agent).shape, f"action of {agent}"))


def versioned_module(version: int) -> tuple[Callable[..., Any], Callable[..., Any], Callable[..., Any]]:
    """(parallel_env, raw_env, env) of env version ``version``.

    ``parallel_env`` is the native ParallelEnv; ``raw_env`` its AEC form
    (PettingZoo's ``parallel_to_aec``); ``env`` the AEC form with its boundary checked
    (:class:`CheckedAECWrapper`) and PettingZoo's order enforced.
    """

    def parallel_env(scenario: ScenarioLike = "paper", **options: Any) -> AUVFormationParallelEnv:
        if "env_version" in options and check_env_version(options["env_version"]) != version:
            raise ValueError(f"auv_formation_v{version} builds env_version={version}, got {options['env_version']}")
        return AUVFormationParallelEnv(scenario, **{**options, "env_version": version})

    def raw_env(scenario: ScenarioLike = "paper", **options: Any) -> Any:
        return parallel_to_aec(parallel_env(scenario, **options))

    def env(scenario: ScenarioLike = "paper", **options: Any) -> Any:
        return CheckedAECWrapper(wrappers.OrderEnforcingWrapper(raw_env(scenario, **options)))

    parallel_env.__doc__ = f"The ParallelEnv, version {version} (options of AUVFormationParallelEnv)."
    raw_env.__doc__ = f"The AEC env (PettingZoo's parallel_to_aec), version {version}."
    env.__doc__ = f"The AEC env with its boundary checked (CheckedAECWrapper), version {version}."
    return parallel_env, raw_env, env
