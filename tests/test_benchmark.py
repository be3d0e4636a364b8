"""The benchmark study's pieces: its metrics of an episode, the two-way bootstrap, P(better), the
aggregation over (seed, task), the median-seed selection, and a controller row end to end on one task."""

import json

import numpy as np
import pytest

from auv_formation_env import parallel_env, task_split
from auv_formation_env.envs.rollout import rollout
from studies import benchmark, protocol
from studies.stats import iqm, two_way_bootstrap


def test_episode_row_of_a_controller_and_of_a_lost_fleet():
    sc = task_split("test", 1)[0].replace(duration=4.0)
    from agents import BioinspiredSMC

    env = parallel_env(sc)
    ep = rollout(env, BioinspiredSMC(env), seed=0)
    row = benchmark.episode_row(ep, sc.duration)
    assert row["survived"] == 1.0 and 0 < row["rms"] < 1.0 and row["tv"] > 0 and row["energy"] > 0
    assert 0 <= row["attitude"] < 0.1 and row["moment_tv"] > 0
    assert 0 <= row["force_hf"] <= 1 and 0 <= row["action_hf"] <= 1 and row["action_caps"] > 0
    # the raw action of a force-level controller is its force over tau_max: its TV is the force's / tau_max
    from auv_formation_env.metrics import control_metrics

    raw = control_metrics(ep.t, ep.action, ep.dt, 1.0, sc.duration / 2)
    assert raw["tv"] * ep.tau_max == pytest.approx(row["tv"] + row["moment_tv"], rel=1e-3)
    ep.termination_reason = "pitch_singularity"
    assert benchmark.episode_row(ep, sc.duration) == {**dict.fromkeys(benchmark.METRICS, np.inf), "survived": 0.0}


def test_attitude_metrics_wrap_unwrapped_angles():
    from auv_formation_env.metrics import attitude_metrics, wrap_angle

    np.testing.assert_allclose(wrap_angle(np.array([0.1, 2 * np.pi + 0.1, -4 * np.pi - 0.2, 54.7])),
                               [0.1, 0.1, -0.2, 54.7 - 18 * np.pi], atol=1e-12)  # fmt: skip
    t = np.arange(10) * 0.1
    eta = np.zeros((10, 2, 6))
    eta[:, 0, 3] = 2 * np.pi + 0.3  # a roll that went once round: 0.3 rad
    eta[:, 1, 4] = -0.4
    m = attitude_metrics(t, eta, t0=0.5)
    assert m["roll_max"] == pytest.approx(0.3) and m["pitch_max"] == pytest.approx(0.4)
    assert m["roll_rms"] == pytest.approx(np.sqrt(0.09 / 2)) and m["attitude_rms"] == pytest.approx(0.5 / np.sqrt(2))


def test_two_way_bootstrap_brackets_the_iqm_and_shrinks_with_data():
    rng = np.random.default_rng(0)
    small = rng.lognormal(size=(5, 8))
    big = rng.lognormal(size=(5, 200))

    def stat(v):
        return float(iqm(v.reshape(-1)))

    p, lo, hi = two_way_bootstrap(small, stat, reps=500)
    assert lo <= p <= hi and p == pytest.approx(stat(small))
    _, lo2, hi2 = two_way_bootstrap(big, stat, reps=500)
    assert hi2 - lo2 < hi - lo
    with_lost = small.copy()
    with_lost[:, :4] = np.inf  # half the tasks lost by every seed: the IQM itself is infinite
    assert two_way_bootstrap(with_lost, stat, reps=200)[0] == np.inf
    with pytest.raises(ValueError, match="seeds, tasks"):
        two_way_bootstrap(np.ones(4), stat)


def test_probability_of_improvement_counts_pairs_on_the_same_task():
    rms = np.array([[0.1, 0.5, 0.3], [0.2, 0.6, 0.1]])
    ref = np.array([0.15, 0.4, 0.2])
    p, lo, hi = benchmark._p_boot(rms, ref, reps=300)
    assert p == pytest.approx(2 / 6) and 0 <= lo <= p <= hi <= 1  # (0.1 < 0.15 and 0.1 < 0.2)


def _data(rows):
    """episodes.json-shaped data: rows {name: [seeds][tasks] rms}, the other metrics derived."""
    out = {"splits": benchmark.SPLIT_SIZES, "rows": {}}
    for name, rms in rows.items():
        rms = np.asarray(rms, float)
        seeds = ["controller"] if name in benchmark.CONTROLLERS else [str(s) for s in range(len(rms))]
        entry = {"seeds": seeds, "splits": {}}
        for split in benchmark.ROLLED:
            n = benchmark.SPLIT_SIZES[split]
            entry["splits"][split] = {
                s: {str(k): {**dict.fromkeys(benchmark.METRICS, 0.01), "rms": float(rms[i, k % rms.shape[1]]),
                             "tv": 10.0 * (i + 1), "moment_tv": 1.0 * (i + 1),
                             "survived": float(np.isfinite(rms[i, k % rms.shape[1]]))}
                    for k in range(n)}
                for i, s in enumerate(seeds)
            }  # fmt: skip
        out["rows"][name] = entry
    return out


def test_summarise_reports_every_row_against_both_tuned_controllers():
    data = _data({
        "conventional_tuned": [[0.02, 0.03]],
        "bioinspired_tuned": [[0.1, 0.2]],
        "ppo": [[0.05, 0.5], [0.04, 0.6], [0.06, np.inf]],
    })  # fmt: skip
    s = benchmark.summarise(data, reps=200)
    test = s["ppo"]["test"]
    assert s["ppo"]["seeds"] == 3
    assert test["survived"][0] < test["survived"][1]  # one seed lost every other task
    assert test["p_better_bioinspired_tuned"][0] == pytest.approx(0.5)  # the first task only, every seed
    assert test["p_better_conventional_tuned"][0] == 0.0
    assert "p_better_bioinspired_tuned" not in s["bioinspired_tuned"]["test"]
    assert s["conventional_tuned"]["test"]["rms"][0] == pytest.approx(0.025)
    # the front: the conventional row dominates the bioinspired one (lower RMS at the same TVs)
    assert s["conventional_tuned"]["test"]["on_front"] and not s["bioinspired_tuned"]["test"]["on_front"]
    assert s["conventional_tuned"]["test"]["hypervolume"] > s["bioinspired_tuned"]["test"]["hypervolume"] > 0


def test_the_hypervolume_and_the_front():
    hv = benchmark.hypervolume
    assert hv([[1.0, 1e4, 1e3]]) == pytest.approx(1.0)  # one decade below the reference on each axis
    assert hv([[1.0, 1e4, 1e3], [1.0, 1e4, 1e3]]) == pytest.approx(1.0)  # a copy adds nothing
    assert hv([[1.0, 1e4, 1e3], [10**0.5, 1e3, 1e3]]) == pytest.approx(1.5)  # union: 1 + 1 - 0.5
    assert hv([[np.inf, 1.0, 1.0], [20.0, 1.0, 1.0]]) == 0.0  # lost, or beyond the reference
    front = benchmark.pareto_front({"a": [1, 2, 3], "b": [2, 2, 3], "c": [0.5, 5, 5], "d": [np.inf, 1, 1]})
    assert front == {"a", "c"}


def test_the_shipped_seed_is_the_median_smoothness_aware_validation_score(tmp_path, monkeypatch):
    monkeypatch.setattr(protocol, "CHECKPOINTS", tmp_path)
    monkeypatch.setitem(benchmark.METHODS, "x", benchmark.Method("x", "c.toml", (), 1, "x"))
    (tmp_path / "x").mkdir()
    # five seeds, each RMS 0.1 (the reference's): seed k's force and moment TVs are (k + 1) times the
    # reference's, so seeds 0 and 1 are within the 2x budget (score 1) and seeds 2-4 score 1.5^2, 2^2, 2.5^2
    data = _data({"bioinspired_smc": [[0.1]], "x": [[0.1]] * 5})
    benchmark.write_selected("x", data)
    sel = json.loads((tmp_path / "x" / "selected.json").read_text())
    assert sel["validation_scores"]["seed_4"] == pytest.approx(6.25)
    assert sel["seed_folder"] == "seed_2"  # sorted 1, 1, 2.25, 4, 6.25: the median is seed 2's


def test_a_controller_row_end_to_end_on_one_task():
    row, seed, split, k, metrics = benchmark._evaluate(("bioinspired_smc", None, "test", 2))
    assert (row, seed, split, k) == ("bioinspired_smc", None, "test", 2)
    assert metrics["survived"] == 1.0 and np.isfinite(metrics["rms"])


def test_run_rolls_out_only_finished_runs_and_knows_a_retrained_seed(tmp_path, monkeypatch):
    monkeypatch.setattr(protocol, "CHECKPOINTS", tmp_path)
    monkeypatch.setitem(benchmark.METHODS, "x", benchmark.Method("x", "c.toml", (), 1, "x"))
    folder = tmp_path / "x" / "seed_0"
    folder.mkdir(parents=True)
    assert not benchmark._ready("x", 0)  # no checkpoint yet
    (folder / "actor.json").write_text("{}")
    (folder / "actor.safetensors").write_bytes(b"weights-1")
    (folder / "meta.json").write_text(json.dumps({"status": "running"}))
    assert not benchmark._ready("x", 0)  # a running run's best so far is not its result
    (folder / "meta.json").write_text(json.dumps({"status": "done"}))
    assert benchmark._ready("x", 0)
    first = benchmark.fingerprint("x", 0)
    (folder / "actor.safetensors").write_bytes(b"weights-2")
    assert benchmark.fingerprint("x", 0) != first
    assert benchmark.fingerprint("bioinspired_smc", None) == benchmark.controller_label("bioinspired_smc")


EPISODES = benchmark.RESULTS / "episodes.json"


@pytest.mark.parametrize(
    "row", ["bioinspired_smc", "conventional_tuned", "scratch_general", "scratch_general_v1", "residual_general"]
)
def test_the_committed_leaderboard_reproduces(row):
    """Golden: one test task's episode of each headline row, rolled out again, gives the number that
    docs/results/benchmark/episodes.json holds (the shipped seed for the learned row). Locks the
    checkpoint, the tasks and the controllers together."""
    if not EPISODES.is_file():
        pytest.fail("docs/results/benchmark/episodes.json is missing (python -m studies.benchmark run)")
    data = json.loads(EPISODES.read_text())
    if row in benchmark.CONTROLLERS:
        seed, key = None, "controller"
    else:
        sel = json.loads((protocol.CHECKPOINTS / benchmark.METHODS[row].folder / "selected.json").read_text())
        key = sel["seed_folder"].removeprefix("seed_")
        seed = int(key)
    want = data["rows"][row]["splits"]["test"][key]["5"]
    got = benchmark._evaluate((row, seed, "test", 5))[-1]
    for metric in (*benchmark.METRICS, "survived"):
        assert got[metric] == pytest.approx(want[metric], rel=1e-9, abs=1e-12), metric


@pytest.mark.parametrize("row", list(benchmark.CONTROLLERS))
def test_every_controller_row_states_the_gains_its_object_uses(row):
    """The label is read back from the object the row flies (earlier releases' label said beta0 = 10 for
    a conventional SMC that ran the class default 100)."""
    from agents.smc import gains_text

    env = parallel_env(task_split("test", 1)[0])
    obj = benchmark.controller(row, env)
    label = benchmark.controller_label(row)
    assert gains_text(obj.gains) in label
    for name, value in benchmark.CONTROLLERS[row].gains.items():
        assert np.all(np.asarray(obj.gains[name]) == value)  # the row's gains reached the object
    if row == "conventional_smc":
        assert "beta0 = 100," in label and "phi = 3" in label


def test_the_budget_score_is_a_tv_capped_rms_ratio():
    from auv_formation_env.metrics import budget_ratios, budget_score

    ref = ([0.1, 0.2], [5.0, 5.0], [1.0, 1.0])
    assert budget_score(*ref, *ref) == pytest.approx(1.0)
    # within twice the reference's TV the score is the RMS ratio, however smooth
    assert budget_score([0.05, 0.1], [10.0, 0.1], [2.0, 0.1], *ref) == pytest.approx(0.5)
    # beyond it, the excess multiplies: 4x the budget on the force is worth a 4x larger error
    r = budget_ratios([0.05], [40.0], [1.0], [0.1], [5.0], [1.0])
    assert r[0] == pytest.approx(0.5 * 4)
    assert budget_score([np.inf, 0.1], [1.0, 1.0], [1.0, 1.0], *ref) == np.inf  # a lost episode


def test_a_pilot_episode_reproduces():
    """Golden: the CAPS pilot the recipe took, re-flown on validation task 2, gives what pilots.json holds."""
    from studies import pilots, score

    want = json.loads((benchmark.RESULTS / "pilots.json").read_text())["caps_0.1_10M"]["2"]
    folder = str(pilots.PILOTS / "caps_0.1_10M")
    opts = json.dumps(score.env_options(folder, None))
    got = score._episode((folder, opts, False, "validation", 2))[-1]
    for metric in (*benchmark.METRICS, "survived"):
        assert got[metric] == pytest.approx(want[metric], rel=1e-9, abs=1e-12), metric


def test_score_flies_a_checkpoint_with_every_interface_option_its_run_recorded(tmp_path):
    """A run of 0.20 on records ``error_memory`` among its env options; ``studies.score`` takes every
    interface option the env declares (it refused that one) and still refuses what is not one."""
    from studies import score

    folder = "docs/results/benchmark/scratch_thrusters_pilots/J"  # trained with an error memory of 5 s
    opts = score.env_options(folder, None)
    assert opts["error_memory"] == 5.0 and opts["action_type"] == "thrusters"
    with pytest.raises(ValueError, match="not interface options"):
        score.env_options(str(tmp_path / "model.zip"), {"error_memory": 5.0, "duration": 3.0})
