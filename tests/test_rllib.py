"""RLlib path: a shared policy trained on the PettingZoo env for a few iterations, evaluated by our metrics.

Runs where the ``rllib`` extra is installed (RLlib pins its own Gymnasium, so the default test
install leaves it out; ``pip install -e ".[dev,rl,rllib]"`` then ``pytest tests/test_rllib.py``).
"""

import json

import numpy as np
import pytest

pytest.importorskip("ray.rllib")
pytest.importorskip("safetensors")

from baselines.rllib_train import FeatureParallelEnv, main  # noqa: E402


def test_feature_env_passes_the_pettingzoo_api():
    from pettingzoo.test import parallel_api_test

    env = FeatureParallelEnv(action_type="acceleration", duration=0.5)
    parallel_api_test(env, num_cycles=20)
    obs, _ = env.reset(seed=0)
    assert all(o.shape == (33,) and o.dtype == np.float32 for o in obs.values())


def test_rllib_trains_a_shared_policy_and_it_is_evaluated(tmp_path):
    assert main(["--iterations", "2", "--env-runners", "1", "--train-batch", "2000", "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["iterations"] == 2 and result["history"][-1]["env_steps"] > 0
    ev = result["paper_episode"]
    assert "formation_pos_rms" in ev or "lost" in ev  # evaluated either way; 2 iterations learn little
    assert (tmp_path / "checkpoint").is_dir()
