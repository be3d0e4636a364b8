"""Both reference controllers' observer forms on the BlueROV2 presets as a marine engineer would test them:
currents from eight headings and varying, measurement noise, actuator and neighbour delays.

    python -m studies.real_vehicle --seeds 3 --jobs 2 --out docs/results/real_vehicle
    python -m studies.real_vehicle --start    # the start-up check: a reference that ramps in (start.md)

Each cell flies a preset (the presets' gains, 50 Hz, through the 8 lagged thrusters) with one law in one
observer form: 0.11-0.15's (``agents.smc.OBSERVER_0_15``), the same with roll and pitch held level by
each vehicle (``level``), that with the thrust model and the delay predictor (its lead still 0.15's),
that with the sliding variable low-passed (0.2 s) before the switching, and 0.16's (``OBSERVER_0_16``: level, the lead bounded, the applied force
through the vehicle's own allocation, a predictor for the known actuator delay; docs/controllers.md). Per cell, over episode seeds 21, 22, ...:
the steady formation RMS (second half of the 90 s), the achieved force TV, the share of steps with a
saturated thruster, and the lost runs with their termination reasons; each target of the commissioning
checklist (:data:`TARGETS`) is checked in ``targets.md``.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from agents.observer import LeadFilter
from agents.smc import OBSERVER_0_15, OBSERVER_0_16, BioinspiredSMC, ConventionalSMC
from auv_formation_env.envs.rollout import rollout_batch
from auv_formation_env.metrics import episode_metrics
from baselines.helptext import command_parser

from .reporting import lost_cell, median_range, table_study, write_blocks
from .study_runs import RESULTS_VERSION

PRESETS = ("square4_bluerov2_lawnmower", "ring6_bluerov2_helix")
LAWS = {"smc": ConventionalSMC, "bioinspired": BioinspiredSMC}
FORMS = {
    "0.15": OBSERVER_0_15,
    "0.15 + level": OBSERVER_0_15 | {"level": True},
    "0.15 + level + predictor": OBSERVER_0_15 | {"level": True, "thrust_model": True, "actuator_delay": None},
    "0.15 + level + predictor + filtered s": OBSERVER_0_15
    | {"level": True, "thrust_model": True, "actuator_delay": None, "switching_filter": 0.2},
    "0.16": OBSERVER_0_16,
}
#: the episode seeds' first (the cells use FIRST_SEED, FIRST_SEED + 1, ...)
FIRST_SEED = 21


def towards(speed: float, heading_deg: float, down: float = 0.0) -> tuple[float, float, float]:
    """A current of ``speed`` [m/s] flowing towards ``heading_deg`` (0: +x, the survey's first leg; 90: +y)."""
    a = np.radians(heading_deg)
    return (round(speed * np.cos(a), 6), round(speed * np.sin(a), 6), down)


#: name -> conditions of each cell (``[conditions]`` fields); the top speed of the vehicle is 0.91 m/s
CONDITIONS: dict[str, dict[str, Any]] = {
    "still water": {},
    **{f"0.3 m/s towards {h}°": {"current": towards(0.3, h)} for h in range(0, 360, 45)},
    "0.3 m/s towards 0° + 0.05 m/s Gauss-Markov (10 s)": {
        "current": towards(0.3, 0), "current_variation": 0.05, "current_time_constant": 10.0,
    },
    "0.3 m/s towards 0° + 0.1 m/s Gauss-Markov (10 s)": {
        "current": towards(0.3, 0), "current_variation": 0.1, "current_time_constant": 10.0,
    },
    "0.3 m/s towards 0°, 0.1 m/s down": {"current": towards(0.3, 0, down=0.1)},
    "0.4 m/s towards 0°": {"current": towards(0.4, 0)},
    "0.4 m/s towards 180°": {"current": towards(0.4, 180)},
    "0.5 m/s towards 0°": {"current": towards(0.5, 0)},
    "0.5 m/s towards 180°": {"current": towards(0.5, 180)},
    "noise 2 cm / 0.01 rad / 0.02 m/s": {"noise_position": 0.02, "noise_attitude": 0.01, "noise_velocity": 0.02},
    "noise 5 cm / 0.01 rad / 0.02 m/s (robustness level)": {
        "noise_position": 0.05, "noise_attitude": 0.01, "noise_velocity": 0.02,
    },
    "actuator delay 20 ms": {"actuator_delay": 0.02},
    "actuator delay 40 ms": {"actuator_delay": 0.04},
    "actuator delay 100 ms": {"actuator_delay": 0.1},
    "neighbour delay 3 steps (60 ms)": {"delay_steps": 3},
    "neighbour delay 10 steps (200 ms)": {"delay_steps": 10},
}  # fmt: skip
HEADINGS = [f"0.3 m/s towards {h}°" for h in range(0, 360, 45)]
#: the commissioning checklist: (what, conditions, per-law RMS bound [m] or None (survival only))
TARGETS: tuple[tuple[str, list[str], dict[str, float | None]], ...] = (
    ("0.3 m/s from every heading", HEADINGS, {"smc": 0.10, "bioinspired": 0.15}),
    ("0.3 m/s + 0.05 m/s Gauss-Markov", ["0.3 m/s towards 0° + 0.05 m/s Gauss-Markov (10 s)"],
     {"smc": 0.3, "bioinspired": 0.3}),
    ("actuator delay 40 ms", ["actuator delay 40 ms"], {"smc": 0.15, "bioinspired": 0.15}),
    ("actuator delay 100 ms (survive; aim 0.3 m)", ["actuator delay 100 ms"], {"smc": None, "bioinspired": None}),
)  # fmt: skip


def _fly(preset: str, law: str, form: dict[str, Any], conditions: dict[str, Any], seeds: list[int]) -> dict[str, Any]:
    """``law``'s observer form ``form`` on ``preset`` under ``conditions``, one episode per seed: the
    surviving runs' steady RMS and achieved force TV, every run's saturated share, the runs lost."""
    eps = rollout_batch(
        preset, lambda env: LAWS[law](env, observer=True, form=dict(form)), seeds, conditions=conditions,
        env_version=RESULTS_VERSION,
    )  # fmt: skip
    ms = [episode_metrics(ep) for ep in eps if ep.termination_reason is None]
    return {
        "rms": [m["formation_pos_rms"] for m in ms],
        "achieved_tv": [m.get("achieved_force_tv", m["force_tv"]) for m in ms],
        "saturated": [float(ep.saturated.any(axis=-1).mean()) for ep in eps],
        "lost": dict(Counter(ep.termination_reason for ep in eps if ep.termination_reason is not None)),
    }


def run_cell(preset: str, law: str, form: str, condition: str, seeds: list[int]) -> dict[str, Any]:
    """One (preset, law, observer form, condition) cell over ``seeds``."""
    cell = {"preset": preset, "law": law, "form": form, "condition": condition, "seeds": seeds}
    return cell | _fly(preset, law, FORMS[form], CONDITIONS[condition], seeds)


def _run_job(job: tuple[Any, ...]) -> dict[str, Any]:
    return run_cell(*job)


def markdown(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| preset | controller | form | condition | formation RMS [m] | achieved force TV [N/s] | saturated steps | lost |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| `{r['preset']}` | {r['law']} | {r['form']} | {r['condition']} | {median_range(r['rms'], '.3f')} | "
            f"{median_range(r['achieved_tv'], '.1f')} | {100 * float(np.mean(r['saturated'])):.0f} % | "
            f"{lost_cell(r['lost'], len(r['seeds']))} |"
        )
    return "\n".join(lines) + "\n"


def _cell(rows: list[dict[str, Any]], preset: str, law: str, form: str, condition: str) -> dict[str, Any] | None:
    return next(
        (r for r in rows if (r["preset"], r["law"], r["form"], r["condition"]) == (preset, law, form, condition)), None
    )


def targets_markdown(rows: list[dict[str, Any]]) -> str:
    """Each target of :data:`TARGETS` and the noise and still-water ones, per preset, law and form: met or
    missed, with the worst figure it saw."""
    lines = ["| target | preset | controller | form | worst RMS [m] | lost | met |", "|---|---|---|---|---|---|---|"]
    for what, conds, bound in TARGETS:
        for preset in PRESETS:
            for law in LAWS:
                for form in FORMS:
                    cells = [c for c in (_cell(rows, preset, law, form, k) for k in conds) if c]
                    if not cells:
                        continue
                    lost = sum(sum(c["lost"].values()) for c in cells)
                    worst = max((max(c["rms"]) for c in cells if c["rms"]), default=float("nan"))
                    limit = bound[law]
                    met = lost == 0 and (limit is None or worst <= limit)
                    lines.append(
                        f"| {what} | `{preset}` | {law} | {form} | {worst:.3f} | {lost} | "
                        f"{'yes' if met else 'no'}{'' if limit is None else f' (≤ {limit:g} m)'} |"
                    )
    noise = "noise 2 cm / 0.01 rad / 0.02 m/s"
    for preset in PRESETS:
        for law in LAWS:
            for form in FORMS:
                calm, noisy = _cell(rows, preset, law, form, "still water"), _cell(rows, preset, law, form, noise)
                if not (calm and noisy and calm["rms"]):
                    continue
                lost = sum(noisy["lost"].values())
                rms = max(noisy["rms"], default=float("nan")) / max(calm["rms"])
                tv = max(noisy["achieved_tv"], default=float("nan")) / max(calm["achieved_tv"])
                met = lost == 0 and rms <= 2 and tv <= 5
                lines.append(
                    f"| noise 2 cm / 0.01 rad / 0.02 m/s: RMS ≤ 2x, TV ≤ 5x still water | `{preset}` | {law} | "
                    f"{form} | {max(noisy['rms'], default=float('nan')):.3f} ({rms:.1f}x; TV {tv:.1f}x) | {lost} | "
                    f"{'yes' if met else 'no'} |"
                )
    return "\n".join(lines) + "\n"


#: the summary's columns: label -> the conditions it spans (both presets)
SUMMARY: dict[str, list[str]] = {
    "still water": ["still water"],
    "0.3 m/s, 8 headings": HEADINGS,
    "+ 0.05 m/s Gauss-Markov": ["0.3 m/s towards 0° + 0.05 m/s Gauss-Markov (10 s)"],
    "noise 2 cm": ["noise 2 cm / 0.01 rad / 0.02 m/s"],
    "actuator delay 40 ms": ["actuator delay 40 ms"],
    "actuator delay 100 ms": ["actuator delay 100 ms"],
}


def summary_markdown(rows: list[dict[str, Any]]) -> str:
    """Per law and form, over both presets: the worst steady RMS of each :data:`SUMMARY` column and the
    runs lost there (``worst m (lost/runs)``)."""
    out = []
    for law in LAWS:
        for form in FORMS:
            cells = []
            for conds in SUMMARY.values():
                got = [r for r in rows if r["law"] == law and r["form"] == form and r["condition"] in conds]
                runs = sum(len(r["seeds"]) for r in got)
                lost = sum(sum(r["lost"].values()) for r in got)
                worst = max((max(r["rms"]) for r in got if r["rms"]), default=float("nan"))
                shown = "—" if worst != worst else f"{worst:.3f}"  # (none survived)
                cells.append(f"{shown} ({lost}/{runs} lost)" if runs else "—")
            out.append((f"{law}, {form}", cells))
    return _row_table("controller, observer form", list(SUMMARY), out)


def _row_table(first: str, columns: list[str], rows: list[tuple[str, list[str]]]) -> str:
    """A markdown table: a header of ``first`` and ``columns``, then each (label, cells) row."""
    lines = [f"| {first} | " + " | ".join(columns) + " |", "|---|" + "---|" * len(columns)]
    lines += [f"| {label} | " + " | ".join(cells) + " |" for label, cells in rows]
    return "\n".join(lines) + "\n"


def lead_gains() -> str:
    """The command-to-wanted gain of the 0.15 lead and of 0.16's bounded lead at 1, 5, 12.5 and 25 Hz
    (50 Hz, the T200's 0.15 s lag)."""
    dt, lag = 0.02, 0.15
    freqs = (1.0, 5.0, 12.5, 25.0)
    wh = 2 * np.pi * np.array(freqs) * dt
    old, new = LeadFilter(dt, lag, 0.0).gain(wh), LeadFilter(dt, lag, lag / 3).gain(wh)
    return _row_table("lead", [f"{f:g} Hz" for f in freqs], [
        ("0.15: the one-period inverse of the lag", [f"{g:.2f}" for g in old]),
        ("0.16: (T s + 1) / (T/3 s + 1)", [f"{g:.2f}" for g in new]),
    ])  # fmt: skip


def modes_markdown(speeds: tuple[float, ...] = (0.1, 0.25, 0.5, 0.7, 0.9)) -> str:
    """The BlueROV2 Heavy's open-loop growth rates at a straight cruise (auv_formation_env.physics.linear)."""
    from auv_formation_env.physics.linear import pitch_mode, yaw_sway_mode
    from auv_formation_env.physics.vehicle import VehicleParams

    v = VehicleParams.preset("bluerov2_heavy")
    return _row_table("surge [m/s]", [f"{u:g}" for u in speeds], [
        ("yaw-sway mode [1/s]", [f"{yaw_sway_mode(v, u):+.3f}" for u in speeds]),
        ("pitch mode [1/s]", [f"{pitch_mode(v, u):+.3f}" for u in speeds]),
    ])  # fmt: skip


#: the start-up check (``--start``): 0.15's form, without level, with a reference that ramps in over
#: these many seconds (``form["ramp"]``), into a current against the survey's first leg
RAMPS = (0.0, 5.0, 10.0)
START_CURRENTS = {"0.3 m/s towards 180°": towards(0.3, 180), "0.4 m/s towards 180°": towards(0.4, 180)}


def start_study(seeds: list[int], out: Path) -> None:
    """Whether a start that ramps in keeps 0.15's form upright where the current from behind pitches it
    over: both laws on the survey, each ramp of :data:`RAMPS`."""
    preset = PRESETS[0]
    rows = []
    lines = ["| controller | ramp [s] | current | formation RMS [m] | lost |", "|---|---|---|---|---|"]
    for law in LAWS:
        for ramp in RAMPS:
            for name, current in START_CURRENTS.items():
                flown = _fly(preset, law, OBSERVER_0_15 | {"ramp": ramp}, {"current": current}, seeds)
                rows.append({"law": law, "ramp": ramp, "current": name, "rms": flown["rms"], "lost": flown["lost"]})
                lines.append(
                    f"| {law} | {ramp:g} | {name} | {median_range(flown['rms'], '.3f')} | "
                    f"{lost_cell(flown['lost'], len(seeds))} |"
                )
                print(lines[-1], flush=True)
    out.mkdir(parents=True, exist_ok=True)
    (out / "start.json").write_text(json.dumps({"rows": rows, "preset": preset, "seeds": seeds}, indent=1) + "\n")
    text = "\n".join(lines) + "\n"
    (out / "start.md").write_text(text)
    write_blocks("real_vehicle_start", text)


def main(argv: list[str] | None = None) -> None:
    ap = command_parser("python -m studies.real_vehicle", __doc__)
    ap.add_argument("--seeds", type=int, default=3, help="episodes per cell (seeds 21, 22, ...)")
    ap.add_argument("--out", type=Path, default=Path("docs/results/real_vehicle"))
    ap.add_argument("--presets", nargs="+", default=list(PRESETS), choices=PRESETS)
    ap.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=list(CONDITIONS), metavar="NAME")
    ap.add_argument("--jobs", type=int, default=1, help="cells run in this many processes (one core each)")
    ap.add_argument("--report", action="store_true", help="only rewrite the tables from OUT/real_vehicle.json")
    ap.add_argument("--start", action="store_true", help="only the start-up check: 0.15's form with a ramp (start.md)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, text in (("lead", lead_gains()), ("modes", modes_markdown())):
        (args.out / f"{name}.md").write_text(text)
        write_blocks(f"real_vehicle_{name}", text)
    if args.report:
        report(json.loads((args.out / "real_vehicle.json").read_text())["rows"], args.out)
        return
    if args.start:
        start_study(list(range(FIRST_SEED, FIRST_SEED + args.seeds)), args.out)
        return
    seeds = list(range(FIRST_SEED, FIRST_SEED + args.seeds))
    start = time.perf_counter()
    jobs = [(p, law, f, c, seeds) for p in args.presets for c in args.conditions for law in LAWS for f in FORMS]
    if args.jobs > 1:  # each cell is one batched roll-out; the table is the same whichever order they end in
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            done = list(pool.map(_run_job, jobs))
        cells = [(lambda r=r: r) for r in done]
    else:
        cells = [(lambda j=j: _run_job(j)) for j in jobs]

    def note(_: float) -> str:
        wall = time.perf_counter() - start
        return (
            f"Median [range] over the surviving seeds of {seeds[0]}-{seeds[-1]}, second half of each 90 s "
            f"episode; `python -m studies.real_vehicle --seeds {args.seeds} --jobs {args.jobs}` ({wall:.0f} s on this "
            "machine).\n\n"
        )

    rows = table_study(args.out, "real_vehicle", cells, markdown, note)
    report(rows, args.out)


def report(rows: list[dict[str, Any]], out: Path) -> None:
    """The checklist and the summary from the cells' rows, into ``out`` and the pages' blocks."""
    for name, text in (("targets", targets_markdown(rows)), ("summary", summary_markdown(rows))):
        (out / f"{name}.md").write_text(text)
        write_blocks(f"real_vehicle_{name}", text)
    table = out / "real_vehicle.md"
    if table.exists():  # (the cells' table under its note line)
        table.write_text(table.read_text().split("\n\n", 1)[0] + "\n\n" + markdown(rows))


if __name__ == "__main__":
    main()
