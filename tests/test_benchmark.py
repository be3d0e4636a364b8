"""The benchmark study's pieces: its metrics of an episode, the two-way bootstrap, P(better), the
aggregation over (seed, task), the median-seed selection, and a controller row end to end on one task."""

import json

import numpy as np
import pytest

from auv_formation_env import parallel_env, task_split
from auv_formation_env.rollout import rollout
from studies import benchmark
from studies.stats import iqm, two_way_bootstrap


def test_episode_row_of_a_controller_and_of_a_lost_fleet():
    sc = task_split("test", 1)[0].replace(duration=4.0)
    from agents import BioinspiredSMC

    env = parallel_env(sc)
    ep = rollout(env, BioinspiredSMC(env), seed=0)
    row = benchmark.episode_row(ep, sc.duration)
    assert row["survived"] == 1.0 and 0 < row["rms"] < 1.0 and row["tv"] > 0 and row["energy"] > 0
    assert 0 <= row["attitude"] < 0.1
    ep.termination_reason = "pitch_singularity"
    assert benchmark.episode_row(ep, sc.duration) == {
        "rms": np.inf, "tv": np.inf, "energy": np.inf, "attitude": np.inf, "survived": 0.0
    }  # fmt: skip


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
        for split in benchmark.REPORTED:
            n = benchmark.SPLIT_SIZES[split]
            entry["splits"][split] = {
                s: {str(k): {"rms": float(rms[i, k % rms.shape[1]]), "tv": 10.0 * (i + 1), "energy": 1.0,
                             "attitude": 0.01, "survived": float(np.isfinite(rms[i, k % rms.shape[1]]))}
                    for k in range(n)}
                for i, s in enumerate(seeds)
            }  # fmt: skip
        out["rows"][name] = entry
    return out


def test_summarise_reports_every_row_against_both_controllers():
    data = _data({
        "conventional_smc": [[0.02, 0.03]],
        "bioinspired_smc": [[0.1, 0.2]],
        "ppo": [[0.05, 0.5], [0.04, 0.6], [0.06, np.inf]],
    })  # fmt: skip
    s = benchmark.summarise(data, reps=200)
    test = s["ppo"]["test"]
    assert s["ppo"]["seeds"] == 3
    assert test["survived"][0] < test["survived"][1]  # one seed lost every other task
    assert test["p_better_bioinspired_smc"][0] == pytest.approx(0.5)  # the first task only, every seed
    assert test["p_better_conventional_smc"][0] == 0.0
    assert "p_better_bioinspired_smc" not in s["bioinspired_smc"]["test"]
    assert s["conventional_smc"]["test"]["rms"][0] == pytest.approx(0.025)


def test_the_shipped_seed_is_the_median_on_validation(tmp_path, monkeypatch):
    monkeypatch.setattr(benchmark, "CHECKPOINTS", tmp_path)
    method = benchmark.Method("x", "c.toml", (), 1, "x")
    monkeypatch.setitem(benchmark.METHODS, "x", method)
    for seed, score in zip(benchmark.SEEDS, [3.0, 1.0, 5.0, 2.0, 4.0], strict=True):
        d = tmp_path / "x" / f"seed_{seed}"
        d.mkdir(parents=True)
        (d / "actor.json").write_text("{}")
        (d / "meta.json").write_text(json.dumps({"status": "done", "best_eval_score": score}))
    benchmark.write_selected("x")
    sel = json.loads((tmp_path / "x" / "selected.json").read_text())
    assert sel["seed_folder"] == "seed_0"  # scores sorted 1, 2, 3, 4, 5: the median 3.0 is seed 0's


def test_a_controller_row_end_to_end_on_one_task():
    row, seed, split, k, metrics = benchmark._evaluate(("bioinspired_smc", None, "test", 2))
    assert (row, seed, split, k) == ("bioinspired_smc", None, "test", 2)
    assert metrics["survived"] == 1.0 and np.isfinite(metrics["rms"])


def test_run_rolls_out_only_finished_runs_and_knows_a_retrained_seed(tmp_path, monkeypatch):
    monkeypatch.setattr(benchmark, "CHECKPOINTS", tmp_path)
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
    assert benchmark.fingerprint("bioinspired_smc", None) == benchmark.CONTROLLERS["bioinspired_smc"]


EPISODES = benchmark.RESULTS / "episodes.json"


@pytest.mark.parametrize("row", ["bioinspired_smc", "conventional_smc", "scratch_general"])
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
        sel = json.loads((benchmark.CHECKPOINTS / benchmark.METHODS[row].folder / "selected.json").read_text())
        key = sel["seed_folder"].removeprefix("seed_")
        seed = int(key)
    want = data["rows"][row]["splits"]["test"][key]["5"]
    got = benchmark._evaluate((row, seed, "test", 5))[-1]
    for metric in ("rms", "tv", "attitude", "survived"):
        assert got[metric] == pytest.approx(want[metric], rel=1e-9, abs=1e-12), metric
