"""Fleets on several numba threads give bit-identical results to one thread (any chunking)."""

import numba
import numpy as np
import pytest

from auv_formation_env import FormationTask, make_scenario
from auv_formation_env._fields import default_threads

pytestmark = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 cores")


@pytest.mark.parametrize(
    "scenario, changes",
    [
        ("paper", {"init_pos_noise": 2.0}),
        ("paper_rough_sea", {}),  # every condition: noise, delay, loss, current, loads, rate limit
        ("random8_cube_waypoints", {"substeps": 2}),
    ],
)
def test_threads_are_bit_identical(scenario, changes):
    sc = make_scenario(scenario, **changes)
    runs = []
    for threads in (1, 2):
        task = FormationTask(sc, num_envs=13, threads=threads, autoreset=True)  # 13: uneven chunks
        obs = [task.reset(seeds=list(range(13)))]
        rng = np.random.default_rng(0)
        out = []
        for _ in range(150):
            r = task.step(rng.uniform(-1, 1, (13, sc.n_agents, 6)))
            out.append((r.obs.copy(), r.reward.copy(), task.sim.eta.copy(), task.sim.nu.copy(), r.terminated.copy()))
        runs.append((obs, out))
    for a, b in zip(runs[0][1], runs[1][1], strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


def test_every_constructor_defaults_to_one_thread_and_threads_are_checked():
    import gymnasium as gym

    import auv_formation_env  # noqa: F401
    from auv_formation_env.envs.sb3_vec_env import FormationVecEnv

    venv = gym.make_vec("AUVFormation-v2", num_envs=2, vectorization_mode="vector_entry_point")
    assert venv.unwrapped.task.threads == 1
    assert FormationVecEnv(num_fleets=2).task.threads == 1
    k = default_threads()
    assert (
        gym.make_vec(
            "AUVFormation-v2", num_envs=2, vectorization_mode="vector_entry_point", threads=k
        ).unwrapped.task.threads
        == k
    )
    assert FormationTask(make_scenario("paper")).threads == 1
    with pytest.raises(ValueError, match="threads = 1000 is above the limit"):
        FormationTask(make_scenario("paper"), num_envs=2, threads=1000)
    with pytest.raises(ValueError, match="threads: expected an integer"):
        FormationTask(make_scenario("paper"), num_envs=2, threads=1.5)
