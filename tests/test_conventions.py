"""The ecosystem's own test suites on every shipped preset, a vector-env check, and the README's code."""

from __future__ import annotations

import re
from functools import partial
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test, render_test

from auv_formation_env import PRESETS, auv_formation_v2

README = Path(__file__).parent.parent / "README.md"


@pytest.mark.parametrize("preset", PRESETS)
def test_pettingzoo_suites_on_every_preset(preset):
    parallel_api_test(auv_formation_v2.parallel_env(preset), num_cycles=30)
    parallel_seed_test(partial(auv_formation_v2.parallel_env, preset, init_pos_noise=0.5), num_cycles=30)


@pytest.mark.parametrize("preset", PRESETS)
def test_pettingzoo_render_test(preset):
    render_test(partial(auv_formation_v2.env, preset))


def check_vector_env(venv: gym.vector.VectorEnv, steps: int = 50) -> None:
    """What a vector-env client relies on: batched spaces, shapes and dtypes, seeding, autoreset metadata."""
    B = venv.num_envs
    assert venv.observation_space.shape[0] == B and venv.action_space.shape[0] == B
    assert venv.single_observation_space.shape == venv.observation_space.shape[1:]
    assert "autoreset_mode" in venv.metadata
    o1, info = venv.reset(seed=3)
    assert isinstance(info, dict) and o1.dtype == venv.single_observation_space.dtype
    assert venv.observation_space.contains(o1)
    o2, _ = venv.reset(seed=3)
    np.testing.assert_array_equal(o1, o2)
    venv.action_space.seed(0)
    for _ in range(steps):
        obs, rew, term, trunc, info = venv.step(venv.action_space.sample() * 0.05)
        assert obs.shape == venv.observation_space.shape and obs.dtype == np.float32
        assert rew.shape == (B,) and np.issubdtype(rew.dtype, np.floating) and np.isfinite(rew).all()
        assert term.shape == trunc.shape == (B,) and term.dtype == trunc.dtype == np.bool_
        for k, v in info.items():
            if not k.startswith("_"):
                assert len(v) == B and info[f"_{k}"].shape == (B,), k


@pytest.mark.parametrize("mode", ["NEXT_STEP", "SAME_STEP"])
def test_vector_env_check(mode):
    venv = gym.make_vec(
        "AUVFormation-v2", num_envs=3, vectorization_mode="vector_entry_point", autoreset_mode=mode, duration=0.2
    )
    check_vector_env(venv)


def test_gymnasium_single_env_lifecycle():
    env = gym.make("AUVFormation-v2", duration=0.05)
    with pytest.raises(RuntimeError, match="before reset"):
        env.unwrapped.step(np.zeros(24))
    env.reset(seed=1)
    done = False
    while not done:
        *_, term, trunc, _ = env.step(np.zeros(24, dtype=np.float32))
        done = term or trunc
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.unwrapped.step(np.zeros(24))
    for bad in ("0.1" * 24, np.full(24, 1j), {"a": 1}):
        with pytest.raises(ValueError, match="action"):
            env.reset(seed=1)
            env.unwrapped.step(bad)
    with pytest.raises(TypeError, match="seed must be an int"):
        env.reset(seed="7")


#: extras that cannot share the test venv (BenchMARL pins an older TorchRL): their README blocks run there
OPTIONAL_ELSEWHERE = {"benchmarl"}


def _python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


DOC_PAGES = [README, *sorted((README.parent / "docs").glob("*.md"))]
BLOCKS = [(page, k) for page in DOC_PAGES for k in range(len(_python_blocks(page.read_text())))]


@pytest.mark.parametrize(("page", "k"), BLOCKS, ids=[f"{p.name}:{k}" for p, k in BLOCKS])
def test_readme_code_blocks_run_as_written(page, k, tmp_path, monkeypatch):
    """Every Python block of the README and the docs pages runs (in a fresh namespace, in a temporary folder)."""
    block = _python_blocks(page.read_text())[k]
    if "my_mission" in block:  # refers to the user's own files: write them first
        from auv_formation_env import Scenario

        Scenario.paper().to_file(tmp_path / "my_mission.yaml")
        (tmp_path / "my_mission.toml").write_text(
            (Path(__file__).parent.parent / "auv_formation_env" / "scenarios" / "star5_wedge_line.toml").read_text()
        )
    monkeypatch.chdir(tmp_path)
    try:
        exec(compile(block, f"{page.name} block {k}", "exec"), {"__name__": "__readme__"})
    except ModuleNotFoundError as exc:
        if exc.name not in OPTIONAL_ELSEWHERE:
            raise
        pytest.skip(f"{page.name} block {k} needs {exc.name}, installed in a venv of its own")
