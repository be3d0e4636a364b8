"""The robustness command: Monte Carlo over policies x conditions x seeds, in parallel processes."""

import json

import numpy as np
import pytest

from studies.cli import gallery, main
from studies.robustness import CONDITION_LEVELS, run_robustness, summarise

SHORT = """
n_agents = 4
duration = 4.0
initial_eta = [[3.0, 3.0, 3.0, 0.3, 0.0, 0.2], [2.5, 3.5, 3.0, 0.2, 0.0, 0.25], [2.0, 3.0, 3.0, 0.3, 0.0, 0.2], [3.0, 3.0, 2.0, 0.3, 0.0, 0.2]]
[graph]
preset = "path"
pinned = [0]
[formation]
preset = "square"
[trajectory]
kind = "paper"
"""


def test_robustness_study_in_parallel_processes(tmp_path):
    spec = tmp_path / "short.toml"
    spec.write_text(SHORT)
    res = run_robustness(
        tmp_path / "out", ["bioinspired", "smc"], ["ideal", "noise"], seeds=2, scenario=str(spec), workers=2, quiet=True
    )
    assert {p.name for p in (tmp_path / "out").iterdir()} == {"robustness.md", "robustness.json", "robustness.png"}
    runs = res["runs"]
    assert len(runs) == 8 and {r["seed"] for r in runs} == {0, 1}
    # seeds differ (initial poses drawn from the seed), and the table is the mean/std of the runs
    bio = [r["formation_pos_rms"] for r in runs if r["policy"] == "bioinspired" and r["condition"] == "noise"]
    assert bio[0] != bio[1]
    assert res["summary"]["noise/bioinspired"]["formation_pos_rms"] == pytest.approx([np.mean(bio), np.std(bio)])
    saved = json.loads((tmp_path / "out" / "robustness.json").read_text())
    assert saved["settings"]["levels"]["noise"]["noise_position"] == CONDITION_LEVELS["noise"][1].noise_position
    assert "| noise |" in (tmp_path / "out" / "robustness.md").read_text()
    # one process gives the same numbers as two
    again = run_robustness(
        tmp_path / "one", ["bioinspired"], ["noise"], seeds=2, scenario=str(spec), workers=1, quiet=True
    )
    assert [r["formation_pos_rms"] for r in again["runs"]] == bio


def test_failures_are_counted_not_averaged():
    rows = [
        {"condition": "rate", "policy": "smc", "seed": 0, "failed": True, "formation_pos_rms": float("nan")},
        {"condition": "rate", "policy": "smc", "seed": 1, "failed": False, "formation_pos_rms": 2.0},
        {"condition": "rate", "policy": "smc", "seed": 2, "failed": False, "formation_pos_rms": 4.0},
    ]
    for r in rows:
        for k in ("formation_pos_final", "consensus_pos_rms", "force_tv", "force_effort", "attitude_rms"):
            r[k] = r["formation_pos_rms"]
    s = summarise(rows, ["smc"], ["rate"])["rate/smc"]
    assert (s["runs"], s["failed"]) == (3, 1)
    assert s["formation_pos_rms"] == [3.0, 1.0]


def test_bad_robustness_arguments(tmp_path):
    with pytest.raises(ValueError, match="unknown condition.*storm.*known are"):
        run_robustness(tmp_path, ["bioinspired"], ["storm"], seeds=1)
    with pytest.raises(ValueError, match="seeds must be >= 1"):
        run_robustness(tmp_path, ["bioinspired"], ["ideal"], seeds=0)


def test_gallery_and_cli(tmp_path, capsys):
    rows = gallery(tmp_path, ["star5_wedge_line"], quiet=True)
    assert rows["star5_wedge_line"]["formation_pos_final"] < 0.1  # the bioinspired controller holds the wedge
    assert (tmp_path / "star5_wedge_line.png").stat().st_size > 10_000
    assert main(["gallery", "--out", str(tmp_path / "g"), "--presets", "star5_wedge_line", "--quiet"]) == 0
    assert "star5_wedge_line" in capsys.readouterr().out


def test_every_console_command_in_a_small_setting(tmp_path, capsys):
    """auv-formation reproduce / sweep / robust run end to end on small settings and write their files."""
    assert main(["reproduce", "--out", str(tmp_path / "r"), "--quiet"]) == 0
    assert "RMS formation error" in (tmp_path / "r" / "metrics.md").read_text()
    assert len(list((tmp_path / "r").glob("fig*.png"))) == 10
    assert main(["sweep", "--out", str(tmp_path / "s"), "--phis", "1", "3", "--hs", "0.01", "--quiet"]) == 0
    assert (tmp_path / "s" / "chattering_map.png").exists()
    args = ["robust", "--out", str(tmp_path / "b"), "--policies", "bioinspired", "--conditions", "ideal"]
    assert main([*args, "--seeds", "1", "--workers", "1", "--quiet"]) == 0
    assert "bioinspired" in (tmp_path / "b" / "robustness.md").read_text()
    capsys.readouterr()


def test_rl_comparison_command_in_a_small_setting(tmp_path):
    pytest.importorskip("stable_baselines3")
    from studies.evaluate import main as evaluate_main

    assert evaluate_main(["--out", str(tmp_path), "--checkpoints", "residual", "--random", "0"]) == 0
    table = (tmp_path / "comparison.md").read_text()
    assert "| residual |" in table and "| bioinspired |" in table
    assert (tmp_path / "comparison_overlay.png").exists()


def test_robustness_runs_each_policy_at_its_action_level(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents import action_level

    assert action_level("bioinspired") == "force" and action_level("pure_acceleration") == "acceleration"
    res = run_robustness(tmp_path, ["pure_acceleration"], ["ideal"], seeds=1, workers=1, quiet=True)
    assert res is not None
    assert "pure_acceleration" in (tmp_path / "robustness.md").read_text()
    assert "0/1" in (tmp_path / "robustness.md").read_text()  # the episode survived at its own level


def test_robustness_runs_ladder_and_benchmark_policies_at_their_interface(tmp_path):
    """``scratch/<rung>`` (20 Hz, accel 4 / 1, from before meta.json recorded its interface) and
    ``scratch_general`` (filtered, observed commands) run in every cell; a delay keeps its time in seconds."""
    pytest.importorskip("safetensors")
    from agents.registry import policy_env_options

    ladder = policy_env_options("scratch/paper")
    assert ladder["dt"] == 0.05 and list(ladder["accel_max"]) == [4.0, 4.0, 4.0, 1.0, 1.0, 1.0]
    general = policy_env_options("scratch_general")
    assert general["action_mode"] == "filter" and general["observe_action"] is True
    assert policy_env_options("bioinspired") == {"action_type": "force"}
    res = run_robustness(
        tmp_path, ["scratch/paper", "scratch_general"], ["ideal", "delay"], seeds=1, workers=1, quiet=True
    )
    assert len(res["runs"]) == 4 and not any(r["failed"] for r in res["runs"] if r["condition"] == "ideal")


def test_robustness_on_a_local_ray_instance_equals_the_local_path(tmp_path):
    """The cells as Ray tasks (a local instance, 2 CPUs) give the rows of the process-pool path."""
    pytest.importorskip("ray")
    from studies.robustness import run_robustness

    kw = {"policies": ["bioinspired", "smc_phi3"], "conditions": ["ideal", "delay"], "seeds": 2, "quiet": True}
    local = run_robustness(tmp_path / "local", workers=1, **kw)
    on_ray = run_robustness(tmp_path / "ray", workers=2, ray_address="local", **kw)
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]  # noqa: E731
    assert strip(on_ray["runs"]) == strip(local["runs"])
    assert on_ray["settings"]["ray"] == "local"
    assert (tmp_path / "ray" / "robustness.md").read_text().splitlines()[2:] == (
        tmp_path / "local" / "robustness.md"
    ).read_text().splitlines()[2:]


def test_training_runs_as_ray_tasks_skip_what_is_done_and_return_the_worst_rc(tmp_path):
    """studies.benchmark train --ray (and the ladder's): each run not yet done is one Ray task."""
    pytest.importorskip("ray")
    import json as _json

    from studies.study_runs import run_queue

    folders = {k: tmp_path / f"run_{k}" for k in range(3)}
    folders[0].mkdir()
    (folders[0] / "meta.json").write_text(_json.dumps({"status": "done"}))  # (done: not run again)

    def run(k):  # noqa: ANN001, ANN202  (pickled by value into the Ray worker)
        import json
        import os

        out = folders[k]
        out.mkdir(exist_ok=True)
        (out / "meta.json").write_text(json.dumps({"status": "done", "pid": os.getpid()}))
        return 3 if k == 2 else 0

    assert run_queue(list(folders), lambda k: folders[k], run, 2, True, ray_address="local") == 3
    metas = {k: _json.loads((f / "meta.json").read_text()) for k, f in folders.items()}
    assert "pid" not in metas[0] and all("pid" in metas[k] for k in (1, 2))
    assert {metas[1]["pid"], metas[2]["pid"]}.isdisjoint({__import__("os").getpid()})  # (ran in Ray workers)
