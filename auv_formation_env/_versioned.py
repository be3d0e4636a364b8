"""The three constructors of a versioned PettingZoo module, for one env version."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec

from .parallel_env import AUVFormationParallelEnv
from .scenario import ScenarioLike


def versioned_module(version: int) -> tuple[Callable[..., Any], Callable[..., Any], Callable[..., Any]]:
    """(parallel_env, raw_env, env) of env version ``version``.

    ``parallel_env`` is the native ParallelEnv; ``raw_env`` its AEC form
    (PettingZoo's ``parallel_to_aec``); ``env`` the AEC form with out-of-range
    actions clipped, as PettingZoo's continuous-action envs are wrapped.
    """

    def parallel_env(scenario: ScenarioLike = "paper", **options: Any) -> AUVFormationParallelEnv:
        if options.get("env_version", version) != version:
            raise ValueError(f"auv_formation_v{version} builds env_version={version}, got {options['env_version']}")
        return AUVFormationParallelEnv(scenario, **{**options, "env_version": version})

    def raw_env(scenario: ScenarioLike = "paper", **options: Any) -> Any:
        return parallel_to_aec(parallel_env(scenario, **options))

    def env(scenario: ScenarioLike = "paper", **options: Any) -> Any:
        return wrappers.OrderEnforcingWrapper(wrappers.ClipOutOfBoundsWrapper(raw_env(scenario, **options)))

    parallel_env.__doc__ = f"The ParallelEnv, version {version} (options of AUVFormationParallelEnv)."
    raw_env.__doc__ = f"The AEC env (PettingZoo's parallel_to_aec), version {version}."
    env.__doc__ = f"The AEC env with out-of-range actions clipped, version {version}."
    return parallel_env, raw_env, env
