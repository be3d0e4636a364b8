"""One call builds the env a shipped policy acts in (agents.policy_env), the wrong-env error names every
mismatch at once, and a checkpoint's recorded interface is checked for its JSON types before use."""

import json
import shutil

import numpy as np
import pytest

from agents import load_policy, policy_env
from agents.actor import CheckpointError
from agents.policy import CHECKPOINTS, checkpoint_meta, shipped_checkpoints
from auv_formation_env import parallel_env

GENERAL = CHECKPOINTS / "scratch_general" / "seed_0"


def _copy(tmp_path, **meta_changes):
    folder = tmp_path / "ckpt"
    shutil.copytree(GENERAL, folder, ignore=shutil.ignore_patterns("tb", "*.zip", "*.csv", "final", "*.log"))
    meta = json.loads((folder / "meta.json").read_text())
    for key, value in meta_changes.items():
        if key.startswith("env_options."):
            meta["env_options"][key.split(".", 1)[1]] = value
        else:
            meta[key] = value
    (folder / "meta.json").write_text(json.dumps(meta))
    return folder


def test_every_shipped_policy_loads_and_acts_in_its_policy_env_on_another_scenario():
    names = shipped_checkpoints()
    assert "scratch_general" in names and "memory" in names
    for name in names:
        meta = checkpoint_meta(name)
        thrusters = (meta.get("env_options") or {}).get("action_type") == "thrusters"
        scenario = "square4_bluerov2_lawnmower" if thrusters else "ring6_hexagon_helix"
        extra = {"conditions": {"delay_steps": 5}} if name == "memory" else {}
        env = policy_env(name, scenario, duration=0.5, **extra)
        assert env.scenario.name == scenario
        if meta.get("env_version") is not None:
            assert env.task.env_version == meta["env_version"], name
        policy = load_policy(name, env)
        obs, _ = env.reset(seed=0)
        obs, *_ = env.step(policy(obs))
        assert all(np.isfinite(o).all() for o in obs.values()), name


def test_the_wrong_env_error_names_every_mismatch_and_the_call_that_fixes_it():
    with pytest.raises(ValueError) as exc:
        load_policy("scratch_general", parallel_env("paper"))
    msg = str(exc.value)
    for key in ("dt = 0.05", "action_type = 'acceleration'", "accel_max = ", "action_mode = 'filter'",
                "observe_action = True", "env_version = 2 (this env: 3;",
                "policy_env('scratch_general', scenario)"):  # fmt: skip
        assert key in msg, (key, msg)
    # the version is part of what the policy was trained on
    with pytest.raises(
        ValueError, match=r"env_version = 2 \(this env: 3; before 3 and from it the raw observation differs\)"
    ):
        load_policy("scratch_general", _v3_env())


def _v3_env():
    opts = checkpoint_meta("scratch_general")["env_options"]
    return parallel_env("paper", **{**opts, "env_version": 3})


def test_policy_env_keeps_the_policys_own_options_and_names_a_missing_policy():
    with pytest.raises(ValueError, match=r"\['dt'\] are the policy's own env options"):
        policy_env("scratch_general", dt=0.1)
    with pytest.raises(FileNotFoundError, match="no policy or checkpoint 'nope'"):
        policy_env("nope")
    assert policy_env("bioinspired", "paper").task.action_type == "force"


@pytest.mark.parametrize(
    "key, value, match",
    [
        ("env_options.dt", "0.05", "env_options.dt must be a positive number"),
        ("env_options.dt", None, "env_options.dt must be a positive number"),
        ("env_options.dt", [], "env_options.dt must be a positive number"),
        ("env_options.dt", [0.05, 0.05], "env_options.dt must be a positive number"),
        ("env_options.dt", True, "env_options.dt must be a positive number"),
        ("env_options.action_tau", {}, "env_options.action_tau must be a positive number"),
        ("env_options.action_rate", [10.0] * 10, "env_options.action_rate must be a positive number"),
        ("env_options.accel_max", [[4.0] * 6], "env_options.accel_max must be a list of 6 positive numbers"),
        ("env_options.accel_max", [4.0] * 5, "env_options.accel_max must be a list of 6 positive numbers"),
        ("env_options.observe_action", 1, "env_options.observe_action must be true or false"),
        ("env_options.substeps", 10**19, "env_options.substeps must be an integer"),
        ("env_options.action_mode", None, "env_options.action_mode must be a string"),
        ("env_options.colour", "red", r"unknown key\(s\) \['colour'\]"),
        ("env_options", {"colour": "red"}, r"unknown key\(s\) \['colour'\]"),
        ("env_options", [], "env_options must be a table"),
    ],
)
def test_a_checkpoints_env_options_are_checked_for_their_json_types(tmp_path, key, value, match):
    folder = _copy(tmp_path, **{key: value})
    env = parallel_env("paper", **checkpoint_meta("scratch_general")["env_options"])
    with pytest.raises(CheckpointError, match=match):
        load_policy(str(folder), env)


def test_an_actor_that_observes_its_command_is_refused_an_env_that_does_not_show_it(tmp_path):
    folder = _copy(tmp_path)
    meta = json.loads((folder / "meta.json").read_text())
    for key in ("observe_action", "action_mode", "action_tau"):  # (a meta.json that does not say it: the actor does)
        meta["env_options"].pop(key)
    (folder / "meta.json").write_text(json.dumps(meta))
    opts = {**meta["env_options"], "env_version": meta["env_version"]}
    with pytest.raises(ValueError, match=r"observes its last command \(actor.json command_inputs = 6\)"):
        load_policy(str(folder), parallel_env("paper", **opts))


def test_the_policy_catalogue_lists_every_name_and_is_the_commands_output():
    from agents.smc import REFERENCE
    from studies.catalogue import catalogue_markdown
    from studies.cli import main

    text = catalogue_markdown()
    for name in [*REFERENCE, *shipped_checkpoints()]:
        assert f"| `{name}` |" in text, name
    assert "| `scratch_general` | learned | acceleration, filter mode | 20 Hz | 2 |" in text
    assert "| `residual_general` | hybrid | force | 100 Hz | 2 |" in text
    assert (
        "| `residual` | hybrid | force | 100 Hz | 0 |" in text
        and "| `bioinspired` | controller | force | 100 Hz | any |" in text
    )
    root = CHECKPOINTS.parents[1]
    assert (root / "docs" / "results" / "policies" / "policies.md").read_text() == text, (
        "rerun: auv-formation policies --write"
    )
    assert text in (root / "docs" / "policies.md").read_text()
    assert main(["policies"]) == 0
