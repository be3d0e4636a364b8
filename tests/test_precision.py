"""precision = "bfloat16": PPO's update with the hidden layers' matrix products in bfloat16 (torch's CPU
autocast), the heads, the rollout and the parameters in float32; the same update within rounding."""

import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO

from auv_formation_env.envs.sb3_vec_env import FormationVecEnv
from baselines.caps import CapsPPO
from baselines.learning import Bf16CapsPPO, Bf16PPO, _make_model

HP = {"n_steps": 16, "batch_size": 64, "n_epochs": 2, "learning_rate": 1e-3}


def _venv():
    return FormationVecEnv(num_fleets=2, scenario="paper", observation_type="body", duration=0.1, seed=0)


def _cfg(**extra):
    return {"algo": "ppo", "hyperparameters": dict(HP), **extra}


def test_the_config_builds_the_bfloat16_learner_and_names_bad_values(tmp_path):
    model, info = _make_model(_cfg(precision="bfloat16"), _venv(), 0, tmp_path, None)
    assert type(model) is Bf16PPO and info["precision"] == "bfloat16"
    model, _ = _make_model(_cfg(precision="bfloat16", caps={"temporal": 0.1}), _venv(), 0, tmp_path, None)
    assert type(model) is Bf16CapsPPO and isinstance(model, CapsPPO)
    model, info = _make_model(_cfg(), _venv(), 0, tmp_path, None)
    assert type(model) is PPO and "precision" not in info
    for bad in ("bf16", 16, None):
        with pytest.raises(ValueError, match="precision must be one of \\['float32', 'bfloat16'\\]"):
            _make_model(_cfg(precision=bad), _venv(), 0, tmp_path, None)
    with pytest.raises(ValueError, match="precision = 'bfloat16' is PPO's update; this config has algo = 'sac'"):
        _make_model({"algo": "sac", "precision": "bfloat16"}, _venv(), 0, tmp_path, None)


def test_the_update_runs_the_hidden_layers_in_bfloat16_and_the_rest_in_float32(tmp_path):
    model, _ = _make_model(_cfg(precision="bfloat16"), _venv(), 0, tmp_path, None)
    pol = model.policy
    hidden = [m for m in pol.mlp_extractor.modules() if isinstance(m, th.nn.Linear)]
    seen: dict[str, set] = {"hidden": set(), "head": set()}
    hooks = [m.register_forward_hook(lambda m, i, o: seen["hidden"].add(o.dtype)) for m in hidden]
    hooks += [
        m.register_forward_hook(lambda m, i, o: seen["head"].add(o.dtype)) for m in (pol.action_net, pol.value_net)
    ]
    model.learn(16 * 8 * 2)  # two rollouts, two updates
    assert seen == {"hidden": {th.float32, th.bfloat16}, "head": {th.float32}}  # (float32: the rollout's passes)
    seen = {"hidden": set(), "head": set()}
    with th.no_grad():
        model.policy(th.zeros(3, 33))
    assert seen == {"hidden": {th.float32}, "head": {th.float32}}  # acting is float32
    for h in hooks:
        h.remove()
    assert all(p.dtype == th.float32 for p in pol.parameters())


def test_the_bfloat16_update_moves_the_weights_as_the_float32_one(tmp_path):
    """From the same start and the same rollout, one update in each precision: every layer's weight change
    points the same way (cosine > 0.99) with the same size (within 5 %)."""
    moves = {}
    for precision in ("float32", "bfloat16"):
        th.manual_seed(0)
        model, _ = _make_model(_cfg(precision=precision), _venv(), 0, tmp_path, None)
        before = {k: v.clone() for k, v in model.policy.state_dict().items()}
        model.learn(16 * 8)
        moves[precision] = {k: (v - before[k]).flatten() for k, v in model.policy.state_dict().items()}
    for key, a in moves["float32"].items():
        b = moves["bfloat16"][key]
        if a.norm() == 0:
            continue
        cos = float(a @ b / (a.norm() * b.norm()))
        assert cos > 0.99, (key, cos)
        assert abs(float(b.norm() / a.norm()) - 1) < 0.05, key


def test_a_bfloat16_model_saves_and_loads_as_plain_ppo(tmp_path):
    model, _ = _make_model(_cfg(precision="bfloat16"), _venv(), 0, tmp_path, None)
    model.learn(16 * 8)
    model.save(tmp_path / "m.zip")
    plain = PPO.load(tmp_path / "m.zip", device="cpu")
    x = np.random.default_rng(0).uniform(-2, 2, (20, 33)).astype(np.float32)
    np.testing.assert_allclose(plain.predict(x, deterministic=True)[0], model.predict(x, deterministic=True)[0],
                               atol=1e-6)  # fmt: skip
    again = Bf16PPO.load(tmp_path / "m.zip", env=_venv(), device="cpu")  # resuming keeps the float32 heads
    assert again.policy.action_net.forward.__func__.__name__ == "_float32_head"
