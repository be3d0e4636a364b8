"""auv-formation-env: multi-AUV consensus formation tracking as PettingZoo / Gymnasium environments.

Implements Yan, Xu & Yang, "Consensus Formation Tracking for Multiple AUV
Systems Using Distributed Bioinspired Sliding Mode Control" (arXiv:2206.08412),
with the paper's typos corrected (docs/model.md).
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from .envs.core import FormationSim
from .envs.kernel import TERMINATION_REASONS, split_observation, termination_reason
from .envs.ladder import LADDER, LADDER_NAMES, Rung, rung
from .envs.options import ACTION_TYPES, ENV_VERSION, ENV_VERSIONS, RewardWeights, StartDistribution
from .envs.parallel_env import AUVFormationParallelEnv, parallel_env
from .envs.task import FormationTask
from .physics.disturbance import SinusoidalDisturbance
from .physics.vehicle import VEHICLE_PRESETS, Thruster, VehicleParams
from .scenarios.conditions import Conditions
from .scenarios.formation import Formation
from .scenarios.graph import CommGraph
from .scenarios.scenario import PRESETS, Scenario, make_scenario
from .scenarios.splits import SPLIT_NAMES, task_split
from .scenarios.trajectory import Circle, Helix, Lawnmower, PaperTrajectory, StraightLine, Trajectory, WaypointPath

__version__ = "0.21.0"

__all__ = [
    "ACTION_TYPES",
    "AUVFormationParallelEnv",
    "ENV_VERSION",
    "ENV_VERSIONS",
    "StartDistribution",
    "TERMINATION_REASONS",
    "termination_reason",
    "auv_formation_v0",
    "auv_formation_v1",
    "auv_formation_v2",
    "auv_formation_v3",
    "Circle",
    "CommGraph",
    "Conditions",
    "Formation",
    "FormationSim",
    "FormationTask",
    "LADDER",
    "LADDER_NAMES",
    "Rung",
    "Helix",
    "Lawnmower",
    "PRESETS",
    "PaperTrajectory",
    "RewardWeights",
    "Scenario",
    "SinusoidalDisturbance",
    "StraightLine",
    "Trajectory",
    "Thruster",
    "VEHICLE_PRESETS",
    "VehicleParams",
    "WaypointPath",
    "make_scenario",
    "parallel_env",
    "rung",
    "split_observation",
    "SPLIT_NAMES",
    "task_split",
]

# each registered version fixes that release's defaults (env_version); v0 stays for reproducibility
for _version in ENV_VERSIONS:
    if f"AUVFormation-v{_version}" not in registry:
        register(
            id=f"AUVFormation-v{_version}",
            entry_point="auv_formation_env.envs.gym_env:make_env",
            vector_entry_point="auv_formation_env.envs.gym_env:make_vector_env",
            max_episode_steps=None,  # the env truncates itself at scenario.duration
            # the env passes Gymnasium's full check_env in the tests; its passive checker breaks after a
            # first reset that raised (it unpacks the None it kept instead of that reset's data)
            disable_env_checker=True,
            kwargs={"env_version": _version},
        )

# the task ladder's rungs (version-2 reward, 20 Hz; the acceleration level, then the BlueROV2 thrusters), easiest
# first: the latest version under gym_id, version 2 (what the ladder's checkpoints were trained on) under -v2
for _rung in LADDER:
    for _id, _extra in _rung.gym_ids.items():
        if _id not in registry:
            register(
                id=_id,
                entry_point="auv_formation_env.envs.gym_env:make_env",
                vector_entry_point="auv_formation_env.envs.gym_env:make_vector_env",
                max_episode_steps=None,
                disable_env_checker=True,
                kwargs={"scenario": _rung.scenario, **_rung.env_options, **_extra},
            )

from . import _moved, auv_formation_v0, auv_formation_v1, auv_formation_v2, auv_formation_v3  # noqa: E402 (PettingZoo's versioned modules)

_moved.install()  # the 0.14 module paths, for one release (auv_formation_env/_moved.py)
