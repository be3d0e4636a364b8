"""What the thrusters' limits and lag do to the reference controllers on the BlueROV2 presets.

Each preset is flown by both SMCs (their preset gains), as the paper gives them and with their current and
disturbance observer (``observer=True``), with three actuators of the same vehicle:
``ideal`` (the generalized force applied directly, clipped at tau_max: the paper's actuator), ``limits``
(the 8 thrusters, allocation and their limits, no lag) and ``thrusters`` (limits and the 0.15 s lag:
the preset). Metrics over the second half of each episode, median and range over the seeds: the
formation error's RMS [m], the commanded force's total variation per second [N/s] (chattering) and
that of the force the actuators gave, the share of steps in which some DOF was saturated, and the
attitude RMS (wrapped roll and pitch, as ``episode_metrics``'s ``attitude_rms``).

    python -m studies.actuators --seeds 4 --out docs/results/actuators
    python -m studies.actuators --lags       # the thrusters' time constant, 0.05-0.3 s (lag.md)
    python -m studies.actuators --voltages   # the T200s' supply voltage, 12-18 V (voltage.md)
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from agents.smc import REFERENCE
from auv_formation_env import parallel_env
from auv_formation_env.envs.task import FormationTask
from auv_formation_env.metrics import wrap_angle
from auv_formation_env.physics.t200 import t200_limits
from auv_formation_env.scenarios.scenario import make_scenario
from baselines.helptext import command_parser

from .reporting import median_range, table_study
from .study_runs import RESULTS_VERSION

PRESETS = ("square4_bluerov2_lawnmower", "ring6_bluerov2_helix")
LAWS = {
    "smc": REFERENCE["smc"],
    "bioinspired": REFERENCE["bioinspired"],
    "smc + observer": REFERENCE["smc_observer"],
    "bioinspired + observer": REFERENCE["bioinspired_observer"],
}
#: the paper's laws: the sensitivity studies fly these (the main table adds the observer forms)
PAPER_LAWS = ("smc", "bioinspired")


def actuator_variants(preset: str) -> dict[str, Any]:
    """The preset's vehicles with each actuator model (``ideal``, ``limits``, ``thrusters``)."""
    v = make_scenario(preset).vehicles[0]
    return {"ideal": dataclasses.replace(v, thrusters=()), "limits": with_lag(preset, 0.0), "thrusters": v}


#: the thruster time constants of the lag sensitivity study [s]: the preset's 0.15 s is a simulator's value
#: (MarineGym's T200 model), not a measurement
LAGS = (0.05, 0.1, 0.15, 0.2, 0.3)


def _with_thrusters(preset: str, **fields: float) -> Any:
    """The preset's vehicle with ``fields`` set on every thruster."""
    v = make_scenario(preset).vehicles[0]
    return dataclasses.replace(v, thrusters=tuple(dataclasses.replace(t, **fields) for t in v.thrusters))


def with_lag(preset: str, lag: float) -> Any:
    """The preset's vehicle with every thruster's time constant set to ``lag``."""
    return _with_thrusters(preset, time_constant=lag)


#: the T200 supply voltages of the voltage sensitivity study [V]: 14.8 V is a 4-cell pack's nominal, the
#: preset's limits are the 16 V data sheet's, and a discharging pack sags towards 12 V
VOLTAGES = (12.0, 14.0, 14.8, 16.0, 18.0)


def with_voltage(preset: str, voltage: float) -> Any:
    """The preset's vehicle with every T200's limits at ``voltage`` (``auv_formation_env.physics.t200``), as
    ``vehicles = {preset = "bluerov2_heavy", voltage = ...}`` gives them."""
    fwd, rev = t200_limits(voltage)
    return _with_thrusters(preset, max_forward=fwd, max_reverse=rev)


def run_cell(preset: str, law: str, actuator: str, seeds: list[int], vehicle: Any = None) -> dict[str, Any]:
    """One batched rollout (a fleet per seed) of ``law`` on ``preset`` with ``actuator`` (or ``vehicle``)."""
    vehicle = actuator_variants(preset)[actuator] if vehicle is None else vehicle
    env = parallel_env(preset, vehicles=vehicle, env_version=RESULTS_VERSION)
    policy = LAWS[law](env)
    task = FormationTask(env.scenario, num_envs=len(seeds), env_version=RESULTS_VERSION)
    obs = task.reset(seeds=seeds)
    policy.reset()
    steps, dt = task.max_steps, task.scenario.dt
    err = np.zeros((steps, len(seeds)))
    att = np.zeros((steps, len(seeds)))  # roll and pitch, wrapped, mean square over the fleet
    cmd = np.zeros((steps, len(seeds), task.n_agents, 6))
    got = np.zeros_like(cmd)
    sat = np.zeros((steps, len(seeds)))
    ended = np.zeros(len(seeds), dtype=bool)
    for k in range(steps):
        r = task.step(policy.act(obs))
        obs = r.obs
        ended |= r.terminated
        err[k] = np.linalg.norm(r.formation_error[..., :3], axis=-1).mean(axis=1)
        cmd[k] = r.tau
        got[k] = r.tau if r.tau_achieved is None else r.tau_achieved
        sat[k] = r.saturated.any(axis=(1, 2))
        att[k] = (wrap_angle(task.sim.eta[..., 3:5]) ** 2).sum(axis=-1).mean(axis=1)
        if ended.all():
            break
    half = slice(steps // 2, steps)

    def tv(x: np.ndarray) -> np.ndarray:  # [steps, B, N, 6] -> N/s per fleet: mean over agents of sum |dF|
        return np.abs(np.diff(x[half, ..., :3], axis=0)).sum(axis=(0, 3)).mean(axis=1) / (steps / 2 * dt)

    ok = ~ended
    rms = np.sqrt((err[half] ** 2).mean(axis=0))
    return {
        "preset": preset,
        "law": law,
        "actuator": actuator,
        "seeds": seeds,
        "failed": int(ended.sum()),
        "rms": rms[ok].tolist(),
        "tv_cmd": tv(cmd)[ok].tolist(),
        "tv_applied": tv(got)[ok].tolist(),
        "saturated": sat[half].mean(axis=0)[ok].tolist(),
        "attitude": np.sqrt(att[half].mean(axis=0))[ok].tolist(),
    }


def _cell(values: list[float], fmt: str) -> str:
    return median_range(values, fmt, empty="all failed")


def markdown(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| preset | controller | actuator | formation RMS [m] | commanded force TV/s [N/s] | applied force TV/s [N/s] "
        "| steps saturated | attitude RMS [rad] | failed |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| `{r['preset']}` | {r['law']} | {r['actuator']} | {_cell(r['rms'], '.3f')} | {_cell(r['tv_cmd'], '.1f')} "
            f"| {_cell(r['tv_applied'], '.1f')} | {_cell(r['saturated'], '.2f')} | {_cell(r['attitude'], '.3f')} "
            f"| {r['failed']}/{len(r['seeds'])} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = command_parser("python -m studies.actuators", __doc__)
    ap.add_argument("--seeds", type=int, default=4, help="episodes per cell (seeds 0..n-1)")
    ap.add_argument("--out", type=Path, default=Path("docs/results/actuators"))
    study = ap.add_mutually_exclusive_group()
    study.add_argument("--lags", action="store_true", help="the lag sensitivity study instead (lag.md)")
    study.add_argument("--voltages", action="store_true", help="the supply voltage sensitivity study (voltage.md)")
    args = ap.parse_args(argv)
    if args.lags or args.voltages:
        sensitivity_study("lag" if args.lags else "voltage", args.seeds, args.out)
        return
    seeds = list(range(args.seeds))
    cells = [
        (lambda p=preset, law=law, a=actuator: run_cell(p, law, a, seeds))
        for preset in PRESETS
        for law in LAWS
        for actuator in ("ideal", "limits", "thrusters")
    ]
    table_study(args.out, "actuators", cells, markdown, lambda wall: _note(seeds, f"--seeds {args.seeds}", wall))


def _note(seeds: list[int], flags: str, wall: float) -> str:
    return (
        f"Median [range] over seeds {seeds[0]}-{seeds[-1]}, second half of each episode; "
        f"`python -m studies.actuators {flags}` ({wall:.0f} s on this machine).\n\n"
    )


def sensitivity_study(name: str, n_seeds: int, out: Path) -> None:
    """Both controllers on both presets at each value of one actuator parameter: ``"lag"`` (every
    thruster's time constant in :data:`LAGS`) or ``"voltage"`` (every T200's limits at each supply
    voltage of :data:`VOLTAGES`)."""
    values, label, vehicle, flag = {
        "lag": (LAGS, "lag {:g} s", with_lag, "--lags"),
        "voltage": (VOLTAGES, "{:g} V", with_voltage, "--voltages"),
    }[name]
    seeds = list(range(n_seeds))
    cells = [
        (lambda p=preset, law=law, x=x: run_cell(p, law, label.format(x), seeds, vehicle=vehicle(p, x)))
        for preset in PRESETS
        for law in PAPER_LAWS
        for x in values
    ]
    table_study(out, name, cells, markdown, lambda wall: _note(seeds, f"{flag} --seeds {n_seeds}", wall))


if __name__ == "__main__":
    main()
