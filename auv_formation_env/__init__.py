"""auv-formation-env: multi-AUV consensus formation tracking as PettingZoo / Gymnasium environments.

Implements Yan, Xu & Yang, "Consensus Formation Tracking for Multiple AUV
Systems Using Distributed Bioinspired Sliding Mode Control" (arXiv:2206.08412),
with the corrections of MODEL-NOTES (Fossen's J1 and C_A signs).
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from .conditions import Conditions
from .core import FormationSim
from .disturbance import SinusoidalDisturbance
from .formation import Formation
from .graph import CommGraph
from .parallel_env import AUVFormationParallelEnv, parallel_env
from .scenario import PRESETS, Scenario, make_scenario
from .task import FormationTask, RewardWeights, split_observation
from .trajectory import Circle, Helix, Lawnmower, PaperTrajectory, StraightLine, Trajectory, WaypointPath
from .vehicle import VehicleParams

__version__ = "0.2.0"

__all__ = [
    "AUVFormationParallelEnv",
    "Circle",
    "CommGraph",
    "Conditions",
    "Formation",
    "FormationSim",
    "FormationTask",
    "Helix",
    "Lawnmower",
    "PRESETS",
    "PaperTrajectory",
    "RewardWeights",
    "Scenario",
    "SinusoidalDisturbance",
    "StraightLine",
    "Trajectory",
    "VehicleParams",
    "WaypointPath",
    "make_scenario",
    "parallel_env",
    "split_observation",
]

if "AUVFormation-v0" not in registry:
    register(
        id="AUVFormation-v0",
        entry_point="auv_formation_env.gym_env:AUVFormationEnv",
        vector_entry_point="auv_formation_env.gym_env:AUVFormationVectorEnv",
        max_episode_steps=None,  # the env truncates itself at scenario.duration
    )
