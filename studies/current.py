"""Both reference controllers on the BlueROV2 presets in a current, with and without their observer.

    python -m studies.current --seeds 4 --out docs/results/current
    python -m studies.current --leads   # the observer forms' lag_lead sweep (lead.md)

Each preset is flown by both SMCs (the presets' gains, 50 Hz, through the 8 lagged thrusters) as the
paper gives them and with ``observer=True`` (each vehicle estimates the current and the remaining
disturbance from its own measurements: docs/controllers.md, "Observer"), in still water and in a
0.3 m/s current along x (the survey's legs) and across them at 45 degrees. Per cell: the steady
formation RMS (second half), the attitude RMS (roll and pitch), the achieved force TV/s, median and
range over the surviving seeds, and the lost episodes with their termination reasons.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

from agents.smc import LAG_LEAD, BioinspiredSMC, ConventionalSMC
from auv_formation_env.envs.rollout import rollout_batch
from auv_formation_env.metrics import episode_metrics
from baselines.helptext import command_parser

from .reporting import lost_cell, median_range, table_study
from .study_runs import RESULTS_VERSION

PRESETS = ("square4_bluerov2_lawnmower", "ring6_bluerov2_helix")
LAWS = {"smc": ConventionalSMC, "bioinspired": BioinspiredSMC}
CURRENTS = {"none": (0.0, 0.0, 0.0), "0.3 m/s along x": (0.3, 0.0, 0.0), "0.3 m/s at 45°": (0.212, 0.212, 0.0)}


#: the lead study's conditions on the survey (``--leads``): the current, and the two imperfections of the
#: robustness study where the lead hurts the conventional form (its ``small`` levels)
LEAD_CONDITIONS = {
    "0.3 m/s along x": {"current": CURRENTS["0.3 m/s along x"]},
    "noise 5 cm / 0.01 rad / 0.02 m/s": {"noise_position": 0.05, "noise_attitude": 0.01, "noise_velocity": 0.02},
    "force rate limit 500 N/s": {"rate_limit": 500.0},
}
LEADS = (0.0, 0.25, 0.5, 0.75, 1.0)


def run_cell(
    preset: str, law: str, observer: bool, current: str, seeds: list[int], lead: float = LAG_LEAD,
    conditions: dict[str, Any] | None = None,
) -> dict[str, Any]:  # fmt: skip
    """Both laws' runs of one cell: in ``current`` (a key of :data:`CURRENTS`), or under ``conditions``
    (then ``current`` is only the cell's label); the observer forms with ``lag_lead = lead``."""
    options = {"lag_lead": lead} if observer else {}
    eps = rollout_batch(
        preset, lambda env: LAWS[law](env, observer=observer, **options), seeds,
        conditions={"current": CURRENTS[current]} if conditions is None else conditions, env_version=RESULTS_VERSION,
    )  # fmt: skip
    ok = [ep for ep in eps if ep.termination_reason is None]
    ms = [episode_metrics(ep) for ep in ok]
    return {
        "preset": preset,
        "law": law,
        "observer": observer,
        "lead": lead,
        "current": current,
        "seeds": seeds,
        "rms": [m["formation_pos_rms"] for m in ms],
        "attitude": [m["attitude_rms"] for m in ms],
        "achieved_tv": [m.get("achieved_force_tv", m["force_tv"]) for m in ms],
        "lost": dict(Counter(ep.termination_reason for ep in eps if ep.termination_reason is not None)),
    }


def _metric_cells(r: dict[str, Any]) -> str:
    return (
        f"{median_range(r['rms'], '.3f')} | {median_range(r['attitude'], '.3f')} | {median_range(r['achieved_tv'], '.1f')} | "
        f"{lost_cell(r['lost'], len(r['seeds']))} |"
    )


_METRIC_HEADS = "formation RMS [m] | attitude RMS [rad] | achieved force TV [N/s] | lost |"


def markdown(rows: list[dict[str, Any]]) -> str:
    lines = [f"| preset | controller | observer | current | {_METRIC_HEADS}", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| `{r['preset']}` | {r['law']} | {'on' if r['observer'] else 'off'} | {r['current']} | {_metric_cells(r)}"
        )
    return "\n".join(lines) + "\n"


def lead_markdown(rows: list[dict[str, Any]]) -> str:
    lines = [f"| controller + observer | lag_lead | condition | {_METRIC_HEADS}", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['law']} | {r['lead']:g} | {r['current']} | {_metric_cells(r)}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = command_parser("python -m studies.current", __doc__)
    ap.add_argument("--seeds", type=int, default=4, help="episodes per cell (seeds 0..n-1)")
    ap.add_argument("--out", type=Path, default=Path("docs/results/current"))
    ap.add_argument("--leads", action="store_true", help="the observer forms' lag_lead sweep instead (lead.md)")
    args = ap.parse_args(argv)
    seeds = list(range(args.seeds))
    if args.leads:
        lead_study(seeds, args.out)
        return
    cells = [
        (lambda p=preset, law=law, o=observer, c=current: run_cell(p, law, o, c, seeds))
        for preset in PRESETS
        for law in LAWS
        for observer in (False, True)
        for current in CURRENTS
    ]

    def note(wall: float) -> str:
        return (
            f"Median [range] over the surviving seeds of {seeds[0]}-{seeds[-1]}, second half of each 90 s "
            f"episode; `python -m studies.current --seeds {args.seeds}` ({wall:.0f} s on this machine).\n\n"
        )

    table_study(args.out, "current", cells, markdown, note)


def lead_study(seeds: list[int], out: Path) -> None:
    """Both observer forms on the survey at each ``lag_lead`` of :data:`LEADS`, under each of
    :data:`LEAD_CONDITIONS`."""
    preset = PRESETS[0]
    cells = [
        (lambda law=law, lead=lead, c=c: run_cell(preset, law, True, c, seeds, lead, LEAD_CONDITIONS[c]))
        for law in LAWS
        for c in LEAD_CONDITIONS
        for lead in LEADS
    ]

    def note(wall: float) -> str:
        return (
            f"`{preset}`, median [range] over the surviving seeds of {seeds[0]}-{seeds[-1]}, second half of "
            f"each 90 s episode; `python -m studies.current --leads --seeds {len(seeds)}` ({wall:.0f} s on this "
            "machine).\n\n"
        )

    table_study(out, "lead", cells, lead_markdown, note)


if __name__ == "__main__":
    main()
