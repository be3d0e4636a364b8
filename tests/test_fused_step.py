"""The fused step (one compiled call under ideal conditions) gives the general path's bits: the same
kernels in the same order. Both paths run side by side on the same actions, every output compared."""

from __future__ import annotations

import numpy as np
import pytest

from auv_formation_env.envs.task import FormationTask

CASES = [
    ("paper", {}),
    ("paper", {"action_type": "acceleration"}),
    ("paper", {"action_type": "acceleration", "accel_max": (4, 4, 4, 1, 1, 1), "dt": 0.05, "substeps": 5}),
    ("paper", {"env_version": 1, "start": {"scenario": 0.2, "near": 0.4, "offset": 0.4}}),
    ("paper", {"conditions": {"current": (0.5, 0.3, 0.0), "model_uncertainty": 0.2}}),
    ("ring6_hexagon_helix", {}),
    ("path4_line_lawnmower", {"action_type": "acceleration"}),
    ("random8_cube_waypoints", {}),
]


@pytest.mark.parametrize(("preset", "opts"), CASES)
def test_fused_and_general_steps_are_bit_identical(preset, opts):
    B = 3
    fused = FormationTask.build(preset, B, autoreset=True, duration=1.0, **opts)
    general = FormationTask.build(preset, B, autoreset=True, duration=1.0, **opts)
    assert fused._fused
    general._fused = False
    np.testing.assert_array_equal(fused.reset(seeds=[1, 2, 3]), general.reset(seeds=[1, 2, 3]))
    rng = np.random.default_rng(0)
    for k in range(150):  # past an autoreset (1 s episodes), with saturating actions
        a = rng.uniform(-1.5, 1.5, (B, fused.n_agents, 6))
        if k == 40:
            a[1] = 50.0  # a fleet driven hard: clipped, saturated
        rf, rg = fused.step(a), general.step(a)
        for name in ("obs", "reward", "terminated", "truncated", "termination_code", "e1", "e1_dot",
                     "formation_error", "tau", "saturated", "t"):  # fmt: skip
            np.testing.assert_array_equal(getattr(rf, name), getattr(rg, name), err_msg=f"{name} at step {k}")
        assert (rf.final_ids is None) == (rg.final_ids is None)
        if rf.final_ids is not None:
            np.testing.assert_array_equal(rf.final_obs, rg.final_obs)
    np.testing.assert_array_equal(fused.sim.eta, general.sim.eta)


def test_the_fused_path_is_taken_only_where_nothing_runs_between_the_kernels():
    assert FormationTask.build("paper", 1, autoreset=False)._fused
    assert not FormationTask.build("paper_rough_sea", 1, autoreset=False)._fused
    assert not FormationTask.build("paper", 1, autoreset=False, conditions={"rate_limit": 3000.0})._fused
    assert not FormationTask.build("paper", 1, autoreset=False, conditions={"random_force": 1.0})._fused
    assert FormationTask.build("paper", 4, autoreset=False, threads=2)._fused  # (step_ideal_threaded)
