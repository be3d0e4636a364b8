"""Regression tests of the independent fuzz round's findings at the boundary: each input gets an error
that names the field and the problem, never a bare numpy or Python error."""

import numpy as np
import pytest

import auv_formation_env as afe
from auv_formation_env import auv_formation_v3


def _deep(n):
    x = 1.0
    for _ in range(n):
        x = [x]
    return x


def test_a_rate_too_small_to_move_the_command_is_refused():
    with pytest.raises(ValueError, match=r"action_rate = .* too little to act"):
        afe.parallel_env("paper", action_mode="rate", action_rate=5e-324)
    afe.parallel_env("paper", action_mode="rate", action_rate=1e-6)  # (slow, but it moves the command)


@pytest.mark.parametrize("extra", [{"voltage": 14.8}, {"water": "sea"}, {}])
def test_a_vehicle_preset_that_is_not_a_string_is_named(extra):
    with pytest.raises(ValueError, match="VehicleParams.preset must be a preset name"):
        afe.parallel_env("paper", vehicles={"preset": ["bluerov2_heavy"], **extra})


def test_task_split_names_bad_arguments_without_printing_them_whole():
    with pytest.raises(ValueError, match="task_split: name must be one of") as exc:
        afe.task_split(_deep(5000), 3)
    assert len(str(exc.value)) < 400
    with pytest.raises(ValueError, match="task_split: n must be an integer") as exc:
        afe.task_split("train", 10**4300)
    assert len(str(exc.value)) < 400


def test_a_deep_list_as_a_keyword_override_is_named():
    with pytest.raises((ValueError, TypeError), match="conditions"):
        afe.parallel_env("paper", conditions=_deep(5000))


def test_the_versioned_module_checks_the_version_it_is_given():
    with pytest.raises(ValueError, match="env_version"):
        auv_formation_v3.parallel_env(env_version=np.array([3, 3]))
    with pytest.raises(ValueError, match="auv_formation_v3 builds env_version=3, got 2"):
        auv_formation_v3.parallel_env(env_version=2)
    assert auv_formation_v3.parallel_env(env_version=3).task.env_version == 3


def test_a_preset_typo_gets_a_suggestion():
    with pytest.raises(ValueError, match="did you mean 'paper'"):
        afe.parallel_env("papr")


def test_a_trajectory_table_without_kind_says_the_key_is_missing():
    from auv_formation_env.scenarios.trajectory import trajectory_from_dict

    with pytest.raises(ValueError, match="trajectory: missing required key 'kind'"):
        trajectory_from_dict({"speed": 1.0})
