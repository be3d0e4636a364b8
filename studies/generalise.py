"""Zero-shot evaluation on every shipped preset: ``python -m studies.generalise``.

Runs each training seed of the generalist (``baselines/checkpoints/generalist/seed_<k>/``,
written by ``python -m baselines.train --config baselines/configs/generalist.toml --seed k
--out baselines/checkpoints/generalist/seed_k``), the paper-only specialist
``pure_acceleration`` and the bioinspired controller (at both action levels) on
every preset in ``auv_formation_env.PRESETS`` with the same episode seeds, and writes

* ``docs/results/rl/generalist.md`` / ``generalist.json``: per preset, the steady
  formation RMS (second half of the episode, the gallery's window) of each policy,
  the generalist's ratio to the better bioinspired level (median [min, max] over
  training seeds) and whether every episode survived;
* ``docs/results/rl/generalist_curves.png``: the validation curves of the seeds;
* ``baselines/checkpoints/generalist/selected.json``: the shipped seed, the one with
  the median *validation* score (drawn scenarios): the presets never choose it.

None of the presets is in the training distribution's draws: those are drawn
scenarios (``ScenarioDistribution``), the presets hand-written files; the target
is "every episode survives, steady RMS within 2x the bioinspired controller's".
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from agents import BioinspiredSMC
from agents.policy import CHECKPOINTS, load_policy
from auv_formation_env.envs.rollout import rollout_batch
from auv_formation_env.metrics import episode_metrics
from auv_formation_env.scenarios.scenario import PRESETS, Scenario
from baselines.helptext import command_parser

from .reporting import pyplot, save_figure, write_blocks
from .study_runs import results_options

NAME = "generalist"
EPISODE_SEEDS = (0, 1, 2)
TARGET_RATIO = 2.0


def seed_runs(name: str = NAME) -> list[Path]:
    """The finished seed folders (DAgger runs are ``bc_only``, DAgger + PPO runs ``done``)."""
    runs = (p for p in (CHECKPOINTS / name).glob("seed_*") if (p / "meta.json").exists())
    status = ("done", "bc_only")
    return sorted(p for p in runs if json.loads((p / "meta.json").read_text()).get("status") in status)


def validation_score(run: Path) -> float:
    """The checkpoint's validation score: the best RL evaluation of a DAgger + PPO run, the start's of a
    DAgger-only run (its learning curve's first row)."""
    meta = json.loads((run / "meta.json").read_text())
    if meta.get("status") == "done":
        return float(meta.get("best_eval_score", np.inf))
    rows = list(csv.DictReader((run / "learning_curve.csv").open()))
    return float(rows[0]["score"])


def _cell(preset: str, level: str, make: Any, seeds: tuple[int, ...]) -> dict[str, Any]:
    """Mean over the episode seeds (nan if any episode was lost) and the number lost; every seed's
    episode in one batched rollout (the same episodes as one at a time)."""
    rms, tv = [], []
    for ep in rollout_batch(preset, make, list(seeds), **results_options({"action_type": level})):
        if ep.termination_reason is not None:
            rms.append(float("nan"))
            tv.append(float("nan"))
            continue
        m = episode_metrics(ep, t0=float(ep.t[-1]) / 2)
        rms.append(m["formation_pos_rms"])
        tv.append(m["force_tv"])
    arr = np.array(rms)
    return {
        "formation_pos_rms": float(np.mean(arr)),
        "force_tv": float(np.mean(tv)),
        "lost": int(np.sum(~np.isfinite(arr))),
        "per_seed": arr.tolist(),
    }


def run(
    out: Path, presets: list[str] | None = None, seeds: tuple[int, ...] = EPISODE_SEEDS, name: str = NAME
) -> dict[str, Any]:
    """The zero-shot table of checkpoint family ``name`` (``generalist``, ``generalist_envelope``):
    ``out/<name>.md``, ``.json``, ``_curves.png``, and its ``selected.json``."""
    out.mkdir(parents=True, exist_ok=True)
    runs = seed_runs(name)
    if not runs:
        raise FileNotFoundError(f"no finished run under {CHECKPOINTS / name} (train one first: see the docstring)")
    presets = presets or list(PRESETS)
    result: dict[str, Any] = {"episode_seeds": list(seeds), "window": "second half of each episode", "presets": {}}
    for preset in presets:
        row: dict[str, Any] = {
            "bioinspired_force": _cell(preset, "force", BioinspiredSMC, seeds),
            "bioinspired_acceleration": _cell(preset, "acceleration", BioinspiredSMC, seeds),
            "pure_acceleration": _cell(preset, "acceleration", lambda e: load_policy("pure_acceleration", e), seeds),
        }
        ref = min(row["bioinspired_force"]["formation_pos_rms"], row["bioinspired_acceleration"]["formation_pos_rms"])
        row["reference_rms"] = ref
        row["generalist"] = []
        for r in runs:
            cell = _cell(preset, "acceleration", lambda e, r=r: load_policy(str(r), e), seeds)
            cell["seed"] = json.loads((r / "meta.json").read_text())["seed"]
            cell["ratio"] = cell["formation_pos_rms"] / ref if cell["lost"] == 0 else float("inf")
            row["generalist"].append(cell)
        row["pure_acceleration"]["ratio"] = (
            row["pure_acceleration"]["formation_pos_rms"] / ref if row["pure_acceleration"]["lost"] == 0 else np.inf
        )
        result["presets"][preset] = row
        print(f"  {preset}: ref {ref:.4f}, generalist {[g['formation_pos_rms'] for g in row['generalist']]}",
              file=sys.stderr)  # fmt: skip
    # the shipped seed: median validation score (drawn scenarios, never a preset)
    scores = np.array([validation_score(r) for r in runs])
    pick = int(np.argsort(scores)[(len(scores) - 1) // 2])
    selected = {"seed_folder": runs[pick].name, "rule": "median validation score over seeds (drawn scenarios)"}
    (CHECKPOINTS / name / "selected.json").write_text(json.dumps(selected, indent=2) + "\n")
    result["shipped"] = runs[pick].name
    result["validation_scores"] = scores.tolist()
    result["runs"] = [json.loads((r / "meta.json").read_text()) for r in runs]
    (out / f"{name}.json").write_text(json.dumps(result, indent=2, default=float) + "\n")
    (out / f"{name}.md").write_text(_table(result))
    write_blocks(f"{name}_table", _table(result))  # the documentation shows the table as written here
    ppo = sorted((out / "ablations" / "generalist_ppo").glob("seed_*")) if name == NAME else []
    _plot(runs, ppo, out / f"{name}_curves.png")
    return result


def _rms(c: dict[str, Any]) -> str:
    return f"{c['formation_pos_rms']:.3g}" if c["lost"] == 0 else f"lost {c['lost']}/{len(c['per_seed'])}"


def _table(result: dict[str, Any]) -> str:
    runs = result["runs"]
    n_seeds = len(runs)
    lines = [
        f"Zero-shot on every shipped preset: steady formation RMS [m] over the second half of each episode, "
        f"mean over episode seeds {result['episode_seeds']}. Generalist: median [min, max] over {n_seeds} "
        "training seeds; ratio = generalist / the better bioinspired level (target <= 2, every episode "
        "survives). No preset is in the training draws; the shipped seed "
        f"(`{result['shipped']}`, median validation score) was chosen on drawn validation scenarios.",
        "",
        "| preset | bioinspired (force) | bioinspired (acceleration) | pure_acceleration (paper-only) | ratio "
        "| generalist | generalist ratio | episodes lost (all seeds) | target met |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    met_all = True
    for preset, row in result["presets"].items():
        g = row["generalist"]
        rms = np.array([c["formation_pos_rms"] for c in g])
        ratio = np.array([c["ratio"] for c in g])
        lost = sum(c["lost"] for c in g)
        met = lost == 0 and float(np.median(ratio)) <= TARGET_RATIO
        met_all &= met
        pa = row["pure_acceleration"]
        lines.append(
            f"| `{preset}` | {_rms(row['bioinspired_force'])} | {_rms(row['bioinspired_acceleration'])} "
            f"| {_rms(pa)} | {pa['ratio']:.3g} "
            f"| {np.nanmedian(rms):.3g} [{np.nanmin(rms):.3g}, {np.nanmax(rms):.3g}] "
            f"| {np.median(ratio):.3g} [{ratio.min():.3g}, {ratio.max():.3g}] | {lost} | {'yes' if met else 'no'} |"
        )
    walls = [r.get("wall_s", float("nan")) for r in runs]
    dagger = all(r.get("status") == "bc_only" for r in runs)
    budget = (
        f"DAgger only, {int(np.median([r['bc_samples'] for r in runs])):,} samples per seed"
        if dagger
        else f"{int(np.median([r['agent_steps'] for r in runs])):,} agent-steps per seed"
    )
    lines += [
        "",
        f"Target met on every preset (median seed): {'yes' if met_all else 'no'}. Training: {budget}, "
        f"wall {np.min(walls):.0f}-{np.max(walls):.0f} s per run (two at a time on 2 cores); validation "
        f"scores {', '.join(f'{x:.3f}' for x in result['validation_scores'])}.",
    ]
    return "\n".join(lines) + "\n"


def _plot(runs: list[Path], ppo: list[Path], path: Path) -> None:
    """Validation score of the shipped DAgger runs (one point each) and of the DAgger + PPO attempt."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for r in ppo:
        rows = [q for q in csv.DictReader((r / "learning_curve.csv").open()) if q["phase"] != "rl_not_updated"]
        x = np.array([int(q["agent_steps"]) for q in rows])
        y = np.array([float(q["score"]) for q in rows])
        ax.plot(x, np.where(np.isfinite(y), y, np.nan), "o-", ms=3, lw=1, label=f"DAgger + PPO, {r.name}")
    for r in runs:
        ax.plot([0], [validation_score(r)], "k*", ms=10)
    ax.plot([], [], "k*", ms=10, label="shipped: DAgger only (each seed)")
    ax.axhline(1.0, color="tab:red", ls="--", label="bioinspired SMC (ratio 1)")
    ax.axhline(TARGET_RATIO, color="grey", ls=":", label=f"target ({TARGET_RATIO:g}x)")
    ax.set_xlabel("PPO agent-steps after DAgger (0.5 M critic warm-up first)")
    ax.set_ylabel("validation: geo. mean RMS / bioinspired")
    ax.set_title("Generalist on 6 drawn validation scenarios")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    save_figure(fig, path)


#: one change at a time to ``random8_cube_waypoints``, to find what its gap comes from
VARIANTS: dict[str, dict[str, Any]] = {
    "as shipped": {},
    "line reference, 1.5 m/s": {"trajectory": {"kind": "line", "start": [0.0, 0.0, 10.0], "velocity": [1.5, 0.0, 0.0]}},
    "ring graph": {"graph": {"preset": "ring", "pinned": [0]}},
    "polygon formation": {"formation": {"preset": "polygon", "spacing": 8.0}},
    "no initial spread": {"init_pos_noise": 0.0},
}


def variants(out: Path, preset: str = "random8_cube_waypoints") -> str:
    """The shipped generalist and the bioinspired SMC (acceleration level, episode seed 0) on ``preset``
    with one field changed at a time; writes ``generalist_variants.md``."""
    import tomllib

    from auv_formation_env.scenarios.scenario import _PRESET_DIR

    base = tomllib.loads((_PRESET_DIR / f"{preset}.toml").read_text())
    lines = [
        f"`{preset}` with one field changed at a time: steady formation RMS [m] (second half), episode seed 0,",
        "acceleration level; the shipped generalist against the bioinspired SMC.",
        "",
        "| variant | bioinspired | generalist | ratio |",
        "|---|---|---|---|",
    ]
    for label, change in VARIANTS.items():
        sc = Scenario.from_dict(base | change)
        rms = [
            _cell(sc, "acceleration", make, (0,))["formation_pos_rms"]
            for make in (BioinspiredSMC, lambda e: load_policy(NAME, e))
        ]
        lines.append(f"| {label} | {rms[0]:.3f} | {rms[1]:.3f} | {rms[1] / rms[0]:.2f} |")
    text = "\n".join(lines) + "\n"
    (out / "generalist_variants.md").write_text(text)
    return text


def main(argv: list[str] | None = None) -> int:
    ap = command_parser("python -m studies.generalise", __doc__)
    ap.add_argument("--out", type=Path, default=Path("docs/results/rl"))
    ap.add_argument("--presets", nargs="*", default=None, help="a subset of the presets (default: all)")
    ap.add_argument("--variants", action="store_true", help="only the one-change-at-a-time study of random8")
    ap.add_argument("--name", default=NAME, help="the checkpoint family: generalist (default) or generalist_envelope")
    args = ap.parse_args(argv)
    if args.variants:
        print(variants(args.out))
        return 0
    run(args.out, args.presets, name=args.name)
    print((args.out / f"{args.name}.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
