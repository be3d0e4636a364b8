"""The BenchMARL task (the benchmarl extra, in its own venv: BenchMARL pins an older TorchRL than the dev
extra's): MAPPO and IPPO run a few iterations on a preset; skipped where BenchMARL is absent."""

from __future__ import annotations

import pytest

benchmarl = pytest.importorskip("benchmarl")


def _run(algorithm_config, tmp_path, preset: str = "PAPER", **options):  # noqa: ANN001, ANN202
    import torch
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    from baselines.benchmarl_task import AUVFormationTask

    torch.set_num_threads(1)
    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_iters = 2
    cfg.on_policy_collected_frames_per_batch = 200
    cfg.on_policy_n_envs_per_worker = 2
    cfg.on_policy_n_minibatch_iters = 1
    cfg.on_policy_minibatch_size = 100
    cfg.evaluation = False
    cfg.render = False
    cfg.loggers = []
    cfg.create_json = False
    cfg.checkpoint_at_end = False
    cfg.save_folder = str(tmp_path)
    cfg.sampling_device = cfg.train_device = "cpu"
    task = getattr(AUVFormationTask, preset).get_task({"scenario": preset.lower(), "duration": 1.0, **options})
    exp = Experiment(
        task=task,
        algorithm_config=algorithm_config,
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=cfg,
    )
    exp.run()
    return exp


def test_every_preset_has_a_task():
    from auv_formation_env import PRESETS
    from baselines.benchmarl_task import AUVFormationTask

    assert {m.lower() for m in AUVFormationTask.__members__} == set(PRESETS)
    assert AUVFormationTask.RING6_HEXAGON_HELIX.get_task().config["scenario"] == "ring6_hexagon_helix"


def test_mappo_and_ippo_run_on_a_preset(tmp_path):
    from benchmarl.algorithms import IppoConfig, MappoConfig

    for algo in (MappoConfig.get_from_yaml(), IppoConfig.get_from_yaml()):
        exp = _run(algo, tmp_path)
        assert exp.n_iters_performed == 2 and exp.total_frames == 400


def test_a_bad_option_is_named_before_training(tmp_path):
    from benchmarl.algorithms import MappoConfig

    with pytest.raises(TypeError, match="unexpected keyword argument 'action_typ'.*did you mean 'action_type'"):
        _run(MappoConfig.get_from_yaml(), tmp_path, action_typ="force")
