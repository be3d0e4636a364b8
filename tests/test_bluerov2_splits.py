"""The reference controllers' table on the BlueROV2 task splits: a cell re-flown gives what the shipped
results hold, and the docs' table is the command's output."""

import json

import pytest

from studies import bluerov2_splits as study

RESULTS = study.OUT / "splits.json"


def _data():
    if not RESULTS.is_file():
        pytest.fail("docs/results/bluerov2_splits/splits.json is missing (python -m studies.bluerov2_splits)")
    return json.loads(RESULTS.read_text())


def _rows():
    return _data()["rows"]


@pytest.mark.parametrize(
    "job",
    [("bioinspired_observer_0_16", "test", 5), ("smc_observer", "test_extrapolation", 0),
     ("residual_thrusters/seed_0", "test", 3), ("smc_observer_tuned_bluerov2", "test", 7),
     ("bioinspired_observer_tuned_bluerov2", "test_extrapolation", 2), ("scratch_thrusters/seed_0", "test", 1),
     ("bioinspired_observer_scheduled_bluerov2", "test", 9), ("bioinspired_tuned_bluerov2", "test", 4)],
)  # fmt: skip
def test_a_shipped_cell_reproduces(job):
    want = next(r for r in _rows() if (r["policy"], r["split"], r["task"]) == job)
    got = study.fly(job)
    assert got["lost"] == want["lost"] and got["name"] == want["name"]
    for key in ("rms", "moment_tv", "action_hf", "achieved_tv", "thrust_tv", "saturated", "energy_wh"):
        if key in want:
            assert got[key] == pytest.approx(want[key], rel=1e-9, abs=1e-12), key


def test_the_docs_table_is_the_commands_output():
    text = study.markdown(_rows(), _data()["shipped"])
    assert (study.OUT / "splits.md").read_text() == text
    page = (study.ROOT / "docs" / "benchmark.md").read_text()
    begin = page.index("<!-- bluerov2_splits: begin")
    block = page[page.index("-->", begin) + 3 : page.index("<!-- bluerov2_splits: end -->")].strip("\n")
    assert block == text.strip("\n")
    learned = [f"{name}/seed_{s}" for name in study.LEARNED_ROWS for s in study.seeds(name)]
    assert {r["policy"] for r in _rows()} == {*study.POLICIES, *learned}
    assert len(_rows()) == (len(study.POLICIES) + len(learned)) * 18
    assert all(len(study.seeds(name)) >= 5 for name in study.LEARNED_ROWS)
    for name in study.LEARNED_ROWS:  # every learned row is labelled with its kind (a hybrid as one)
        assert f"`{name}` ({study.LEARNED_ROWS[name]}, shipped " in text


def test_every_learned_episode_was_flown_with_the_shipped_checkpoint(tmp_path, monkeypatch):
    """Each learned seed's episodes record the digest of the actor they were flown with, and it is the
    shipped one's; a replaced weight file changes the digest, so --reuse re-flies that seed."""
    for r in _rows():
        assert r["actor"] == study._identity(r["policy"]), r["policy"]
    assert study._identity("bioinspired_observer_0_16") is None
    seed = tmp_path / "residual_thrusters" / "seed_0"
    seed.mkdir(parents=True)
    for f in ("actor.json", "actor.safetensors"):
        (seed / f).write_bytes((study._folder("residual_thrusters/seed_0") / f).read_bytes())
    monkeypatch.setattr(study, "_folder", lambda name: tmp_path / name)
    before = study._identity("residual_thrusters/seed_0")
    data = bytearray((seed / "actor.safetensors").read_bytes())
    data[-1] ^= 1
    (seed / "actor.safetensors").write_bytes(bytes(data))
    assert study._identity("residual_thrusters/seed_0") != before


def test_the_shipped_hybrid_is_the_median_seed_on_validation_and_loads_on_a_test_task():
    from agents import load_policy, policy_env
    from agents.smc import TUNED_BLUEROV2
    from auv_formation_env import task_split

    sel = json.loads((study.CHECKPOINTS / "selected.json").read_text())
    scores = sel["validation_scores"]
    order = sorted(scores, key=lambda k: (scores[k], int(k[5:])))
    assert sel["seed_folder"] == order[(len(order) - 1) // 2] == _data()["shipped"]["residual_thrusters"]
    own = json.loads((study.ROOT / "baselines/checkpoints/scratch_thrusters/selected.json").read_text())
    assert _data()["shipped"]["scratch_thrusters"] == own["seed_folder"]  # its own selection's, on the presets
    sc = task_split("test", 1, vehicle="bluerov2_heavy")[0].replace(duration=0.2)
    pol = load_policy("residual_thrusters", policy_env("residual_thrusters", sc))
    assert pol.prior.form["level"] and pol.residual_scale == (0.01, 0.01, 0.01, 0.001, 0.001, 0.001)  # 0.16's form
    chosen = TUNED_BLUEROV2["bioinspired_observer_0_16_scheduled"]  # its base: the scheduled tuned law
    assert {k: pol.prior.gains[k] for k in chosen} == chosen


def test_the_paper_gain_law_loses_a_bluerov2_validation_fleet_the_scores_reference_keeps():
    """Why residual_thrusters' validation score is relative to bioinspired_observer_0_16, not to the
    benchmark's paper-gain bioinspired SMC: without an observer that law loses this 6-vehicle fleet in its
    current (a roll-over), so an RMS ratio to it is undefined; the observer form keeps every vehicle."""
    from agents import make_policy
    from auv_formation_env import task_split
    from auv_formation_env.envs.rollout import rollout_batch

    sc = task_split("validation", 8, vehicle="bluerov2_heavy")[2]
    lost = rollout_batch(sc, lambda env: make_policy("bioinspired", env), [0])[0]
    kept = rollout_batch(sc, lambda env: make_policy("bioinspired_observer_0_16", env), [0])[0]
    assert lost.termination_reason == "roll_limit" and kept.termination_reason is None
