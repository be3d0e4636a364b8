"""The formation task for BenchMARL (the ``benchmarl`` extra): MAPPO, IPPO and BenchMARL's other
algorithms on any scenario preset in a few lines.

BenchMARL's own PettingZoo tasks build their envs with ``max_cycles`` (an MPE option) and read their
configs from BenchMARL's YAML folder; this task class builds the PettingZoo env of this package
through TorchRL's ``PettingZooWrapper`` instead, with the body-frame observation
(``observation_type="body"``, bounded) and the global state for centralised critics::

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    from baselines.benchmarl_task import AUVFormationTask

    task = AUVFormationTask.PAPER.get_task()  # or get_task({"scenario": "ring6_hexagon_helix", "dt": 0.05})
    Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(), model_config=MlpConfig.get_from_yaml(),
               critic_model_config=MlpConfig.get_from_yaml(), seed=0, config=ExperimentConfig.get_from_yaml()).run()

A task's config is a dict of env options: ``scenario`` (a preset name or a scenario file) and any
option of :func:`auv_formation_env.parallel_env` (``action_type``, ``accel_max``, ``dt``,
``conditions`` ...); ``observation_type`` defaults to ``"body"``. BenchMARL pins an older TorchRL than
the dev extra's, so it lives in its own virtual environment (``pip install -e ".[benchmarl]"``).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

from benchmarl.environments.common import Task
from benchmarl.environments.pettingzoo.common import PettingZooClass
from torchrl.envs import EnvBase
from torchrl.envs.libs.pettingzoo import PettingZooWrapper

from auv_formation_env import parallel_env

#: what a task's config holds unless it says otherwise
DEFAULT_OPTIONS: dict[str, Any] = {"observation_type": "body"}


class AUVFormationClass(PettingZooClass):
    """BenchMARL's task logic for this package's PettingZoo env (continuous actions, a global state)."""

    def get_env_fun(
        self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any
    ) -> Callable[[], EnvBase]:
        if not continuous_actions:
            raise ValueError("the AUV formation task has continuous actions only (a force or acceleration per DOF)")
        options = DEFAULT_OPTIONS | copy.deepcopy(self.config)
        scenario = options.pop("scenario", self.name.lower())
        parallel_env(scenario, **options)  # every option checked here, in the caller's process

        def make() -> EnvBase:
            return PettingZooWrapper(
                parallel_env(scenario, **options),
                return_state=True,
                use_mask=False,
                categorical_actions=False,
                seed=seed,
                device=device,
            )

        return make

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_state(self) -> bool:
        return True

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return int(env._env.unwrapped.scenario.max_steps)

    @staticmethod
    def env_name() -> str:
        return "auv_formation"


class AUVFormationTask(Task):
    """One BenchMARL task per scenario preset of :data:`auv_formation_env.PRESETS` (the enum member is the
    preset's name in upper case); ``get_task(config)`` takes env options, ``get_task()`` the preset's defaults."""

    PAPER = None
    PAPER_ROUGH_SEA = None
    RING6_HEXAGON_HELIX = None
    COMPLETE4_TETRAHEDRON_CIRCLE = None
    PATH4_LINE_LAWNMOWER = None
    RANDOM8_CUBE_WAYPOINTS = None
    STAR5_WEDGE_LINE = None
    LADDER1_SINGLE_LINE = None
    LADDER2_SINGLE_PAPER = None
    LADDER3_SQUARE_LINE = None

    @staticmethod
    def associated_class() -> type[AUVFormationClass]:
        return AUVFormationClass

    def get_from_yaml(self, path: str | None = None) -> AUVFormationClass:
        """The preset with the default options (this task ships no YAML in BenchMARL's folder), or a YAML
        file of env options at ``path``."""
        if path is None:
            return self.get_task({"scenario": self.name.lower()})
        from benchmarl.utils import _read_yaml_config

        return self.get_task({"scenario": self.name.lower(), **_read_yaml_config(path)})
