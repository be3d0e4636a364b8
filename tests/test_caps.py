"""CAPS in PPO's loss: temporal pairs never cross an episode, the terms are in the update and shrink what
they penalise, bad weights are named, and a config's [caps] table builds it."""

import numpy as np
import pytest
import torch as th

from auv_formation_env.envs.sb3_vec_env import FormationVecEnv
from baselines.caps import CapsPPO
from baselines.learning import _make_model


def _venv(seed=0):
    return FormationVecEnv(num_fleets=2, scenario="paper", observation_type="body", duration=0.1, seed=seed)


def _model(**caps):
    return CapsPPO("MlpPolicy", _venv(), n_steps=16, batch_size=64, n_epochs=2, seed=0, device="cpu", verbose=0, **caps)


def test_temporal_pairs_stay_within_an_episode():
    model = _model(caps_temporal=1.0)
    model.learn(16 * 8)  # one rollout; the buffer is kept
    buf = model.rollout_buffer
    n_steps, n_envs = buf.buffer_size, buf.n_envs
    # rebuild what _temporal_pairs reads, before get() flattened it: a fresh rollout into the same buffer
    model._last_obs = model.env.reset()
    model.collect_rollouts(model.env, model._setup_learn(0)[1], buf, n_steps)
    s, s_next = model._temporal_pairs()
    starts = buf.episode_starts
    obs = buf.observations
    expected = [(t, e) for t in range(n_steps - 1) for e in range(n_envs) if starts[t + 1, e] == 0]
    assert len(s) == len(expected) < (n_steps - 1) * n_envs  # the 0.1 s episodes (10 steps) end inside it
    t, e = expected[3]
    np.testing.assert_array_equal(s[3].numpy(), obs[t, e])
    np.testing.assert_array_equal(s_next[3].numpy(), obs[t + 1, e])


def test_the_caps_terms_shrink_what_they_penalise():
    """A large temporal weight makes consecutive mean actions closer than plain PPO's after the same
    updates from the same initialisation (the PPO terms are the same in both)."""

    def gap(model):
        s, s_next = model._temporal_pairs()
        with th.no_grad():
            return float(th.linalg.vector_norm(model._mean_action(s) - model._mean_action(s_next), dim=-1).mean())

    plain, caps = _model(), _model(caps_temporal=50.0, caps_spatial=50.0)
    for m in (plain, caps):
        m.learn(16 * 8 * 6)
        m._last_obs = m.env.reset()
        m.collect_rollouts(m.env, m._setup_learn(0)[1], m.rollout_buffer, m.n_steps)
    assert gap(caps) < 0.5 * gap(plain)


@pytest.mark.parametrize("bad", [{"caps_temporal": -1.0}, {"caps_spatial": float("nan")}, {"caps_sigma": "0.1"}])
def test_bad_weights_are_named(bad):
    with pytest.raises(ValueError, match="CapsPPO: caps_"):
        _model(**bad)


def test_a_config_caps_table_builds_caps_ppo(tmp_path):
    cfg = {
        "algo": "ppo",
        "caps": {"temporal": 0.2, "spatial": 0.1},
        "hyperparameters": {"n_steps": 16, "batch_size": 64},
    }
    model, _ = _make_model(cfg, _venv(), 0, tmp_path, None)
    assert isinstance(model, CapsPPO) and model.caps_temporal == 0.2 and model.caps_spatial == 0.1
    with pytest.raises(ValueError, match=r"\[caps\]: unknown key\(s\) \['weight'\]"):
        _make_model({**cfg, "caps": {"weight": 1.0}}, _venv(), 0, tmp_path, None)
    with pytest.raises(ValueError, match="needs algo = 'ppo'"):
        _make_model({**cfg, "algo": "sac"}, _venv(), 0, tmp_path, None)


def test_a_lipschitz_actor_keeps_its_bound_through_learning_and_export(tmp_path):
    """[lipschitz] bound = k: every actor layer's spectral norm capped (1 for the hidden layers, k for the
    head). At the start the head keeps SB3's small weights (a cap, not a normalisation); after PPO
    updates the exported actor's layers are still within 1, 1 and k, so its mean action is at most
    k-Lipschitz in the features; the critic is free."""
    from baselines.actor import sb3_actor_tensors

    cfg = {"algo": "ppo", "lipschitz": {"bound": 0.5}, "hyperparameters": {"n_steps": 16, "batch_size": 64}}
    model, info = _make_model(cfg, _venv(), 0, tmp_path, None)
    assert info["lipschitz_bound"] == 0.5
    head = np.linalg.norm(sb3_actor_tensors(model)[0]["layer2.weight"], 2)
    assert head < 0.05  # SB3's 0.01-gain head, untouched by the cap
    with th.no_grad():  # push every weight past its cap: the cap holds
        for p in model.policy.parameters():
            p.mul_(50.0)
    model.learn(16 * 8 * 3)
    tensors, _ = sb3_actor_tensors(model)
    norms = [np.linalg.norm(tensors[f"layer{k}.weight"], 2) for k in range(3)]
    np.testing.assert_allclose(norms, [1.0, 1.0, 0.5], rtol=1e-4)
    critic = [m for m in model.policy.mlp_extractor.value_net if isinstance(m, th.nn.Linear)]
    assert not any(hasattr(m, "parametrizations") for m in critic)


@pytest.mark.parametrize(
    "table, match",
    [({"bound": 0.0}, "finite number > 0"), ({"bound": True}, "finite number > 0"),
     ({"bound": 1.0, "k": 2}, "takes one key")],
)  # fmt: skip
def test_bad_lipschitz_tables_are_named(tmp_path, table, match):
    cfg = {"algo": "ppo", "lipschitz": table, "hyperparameters": {"n_steps": 16, "batch_size": 64}}
    with pytest.raises(ValueError, match=match):
        _make_model(cfg, _venv(), 0, tmp_path, None)
    with pytest.raises(ValueError, match="constrains a fresh PPO actor"):
        _make_model({**cfg, "lipschitz": {"bound": 1.0}, "init_actor": "x"}, _venv(), 0, tmp_path, None)
