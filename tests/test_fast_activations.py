"""The training-time tanh (baselines.learning.FastTanh): tanh's values and gradients, swapped in place,
and a saved checkpoint that still names nn.Tanh."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402

from auv_formation_env.envs.sb3_vec_env import FormationVecEnv  # noqa: E402
from baselines.actor import sb3_actor_tensors  # noqa: E402
from baselines.learning import FastTanh, fast_activations  # noqa: E402


def test_values_and_gradient_are_tanhs() -> None:
    x = torch.linspace(-12.0, 12.0, 200_001, dtype=torch.float32, requires_grad=True)
    y = FastTanh()(x)
    assert float((y - torch.tanh(x)).abs().max()) < 2.5e-7  # float32 rounding, not another function
    assert float(y.min()) >= -1.0 and float(y.max()) <= 1.0
    (g,) = torch.autograd.grad(y.sum(), x)
    assert float((g - (1.0 - torch.tanh(x.detach()) ** 2)).abs().max()) < 1e-6
    x64 = torch.linspace(-3.0, 3.0, 101, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(FastTanh(), (x64,))


def test_swap_keeps_the_checkpoint_plain(tmp_path) -> None:  # noqa: ANN001
    venv = FormationVecEnv(num_fleets=2, duration=2.0, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, seed=0, device="cpu")
    obs = venv.reset()
    before = model.predict(obs, deterministic=True)[0]
    state = {k: v.clone() for k, v in model.policy.state_dict().items()}
    assert fast_activations(model.policy) == 4  # two per branch of the 64 x 64 actor and critic
    assert not any(type(m) is torch.nn.Tanh for m in model.policy.modules())
    assert state.keys() == model.policy.state_dict().keys()
    np.testing.assert_allclose(model.predict(obs, deterministic=True)[0], before, atol=1e-6)
    assert sb3_actor_tensors(model)[1]["activation"] == "tanh"  # the export reads it as tanh
    model.save(tmp_path / "m.zip")
    loaded = PPO.load(tmp_path / "m.zip", device="cpu")
    assert sum(type(m) is torch.nn.Tanh for m in loaded.policy.modules()) == 4  # plain SB3 again
    np.testing.assert_allclose(loaded.predict(obs, deterministic=True)[0], before, atol=1e-6)


def test_training_builds_and_resumes_with_the_fast_tanh(tmp_path) -> None:  # noqa: ANN001
    from baselines.learning import _make_model

    cfg = {"algo": "ppo", "hyperparameters": {"n_steps": 16, "batch_size": 32}}
    model, _ = _make_model(cfg, FormationVecEnv(num_fleets=2, duration=2.0, seed=0), 0, tmp_path, None)
    assert sum(type(m) is FastTanh for m in model.policy.modules()) == 4
    model.save(tmp_path / "m.zip")
    resumed, _ = _make_model(cfg, FormationVecEnv(num_fleets=2, duration=2.0, seed=0), 0, tmp_path, tmp_path / "m.zip")
    assert sum(type(m) is FastTanh for m in resumed.policy.modules()) == 4
