"""Command line of auv-formation-env: the paper reproduction and the studies on the reference policies.

auv-formation            the paper scenario with both reference controllers: Figs. 3-12 and a
                         metrics table (the same as 'auv-formation reproduce')
auv-formation sweep      the chattering map over the SMC boundary layer phi and the control period h
auv-formation gallery    the bioinspired controller on every shipped scenario preset
auv-formation robust     the Monte Carlo robustness study: policies x imperfect conditions x seeds
auv-formation fuzz       mutated scenario descriptions: every outcome must be a named error or a finite run
auv-formation policies   the catalogue of policies: level, rate, what each was trained on, its figure

'auv-formation COMMAND -h' lists a command's options.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from auv_formation_env.envs.parallel_env import parallel_env
from auv_formation_env.envs.rollout import rollout, rollout_batch
from auv_formation_env.metrics import episode_metrics

from .reporting import Progress, fmt
from .study_runs import RESULTS_VERSION

TABLE_COLUMNS = [
    ("formation_pos_final", "final formation error, worst AUV [m]"),
    ("formation_pos_rms", "RMS formation error [m]"),
    ("consensus_pos_rms", "RMS consensus pos. error [m]"),
    ("consensus_att_rms", "RMS consensus att. error [rad]"),
    ("consensus_pos_settling", "settling (e1 pos < 0.1 m) [s]"),
    ("force_effort", "force effort ∫‖u‖² dt [N² s]"),
    ("force_peak", "peak force component [N]"),
    ("force_sat_frac", "force saturated (steady)"),
    ("force_tv", "force TV/s [N/s]"),
    ("moment_tv", "moment TV/s [N m/s]"),
    ("force_hf", "force HF energy (> 5 Hz)"),
    ("force_reversals", "force reversals/s"),
    ("return", "episode return"),
]


def metrics_markdown(rows: dict[str, dict[str, float]], note: str = "") -> str:
    names = list(rows)
    lines = ["| metric | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for key, label in TABLE_COLUMNS:
        if all(key in rows[n] for n in names):
            lines.append(f"| {label} | " + " | ".join(fmt(rows[n][key], nan="not settled") for n in names) + " |")
    return "\n".join(lines) + ("\n\n" + note if note else "") + "\n"


def reproduce(
    out: Path, phi: float = 1.0, dt: float = 0.01, t0: float = 10.0, quiet: bool = False
) -> dict[str, dict[str, float]]:
    """Paper scenario, both controllers: Figs. 3-12 and metrics (Markdown + JSON) in ``out``."""
    from agents import BioinspiredSMC, ConventionalSMC

    from .figures import signal_figure, trajectory_figure

    out.mkdir(parents=True, exist_ok=True)
    env = parallel_env("paper", dt=dt, env_version=RESULTS_VERSION)  # (the version docs/results was flown on)
    sc = env.unwrapped.scenario
    controllers = {
        "bioinspired": (BioinspiredSMC(env), 3, "bioinspired SMC"),
        "smc": (ConventionalSMC(env, phi=phi), 8, f"conventional SMC (phi = {phi:g})"),
    }
    rows: dict[str, dict[str, float]] = {}
    for name, (policy, fig0, label) in controllers.items():
        start = time.perf_counter()
        ep = rollout(env, policy, seed=0, progress=None if quiet else Progress(label))
        rows[name] = episode_metrics(ep, t0=t0)
        rows[name]["wall_s"] = time.perf_counter() - start
        trajectory_figure(
            ep, sc, f"Fig. {fig0}: trajectories and formation, {label}", out / f"fig{fig0:02d}_{name}_trajectories.png"
        )
        for k, kind in enumerate(
            ("consensus_position", "consensus_attitude", "control_translational", "control_rotational")
        ):
            title = f"Fig. {fig0 + 1 + k}: {kind.replace('_', ' ')}, {label}"
            signal_figure(ep, kind, title, out / f"fig{fig0 + 1 + k:02d}_{name}_{kind}.png")
        ep.save(str(out / f"episode_{name}.npz"))
    note = f"Paper scenario, h = {dt:g} s, SMC phi = {phi:g}, steady window t >= {t0:g} s, inertia reading '{sc.vehicles[0].inertia_reading}'."
    (out / "metrics.md").write_text(metrics_markdown(rows, note))
    (out / "metrics.json").write_text(
        json.dumps({"settings": {"dt": dt, "phi": phi, "t0": t0}, "metrics": rows}, indent=2)
    )
    return rows


def sweep(out: Path, phis: list[float], hs: list[float], t0: float = 10.0, quiet: bool = False) -> dict[str, Any]:
    """Chattering map: SMC over phi x h, the bioinspired controller over h (force TV/s in the steady window)."""
    from agents import BioinspiredSMC, ConventionalSMC

    from .figures import chattering_map

    out.mkdir(parents=True, exist_ok=True)
    smc = np.zeros((len(hs), len(phis)))
    bio = np.zeros(len(hs))
    err_smc = np.zeros_like(smc)
    err_bio = np.zeros_like(bio)
    for r, h in enumerate(hs):
        env = parallel_env("paper", dt=h, env_version=RESULTS_VERSION)
        for c, phi in enumerate(phis):
            m = episode_metrics(rollout(env, ConventionalSMC(env, phi=phi)), t0=t0)
            smc[r, c], err_smc[r, c] = m["force_tv"], m["formation_pos_rms"]
            if not quiet:
                print(
                    f"  SMC h={h:g} phi={phi:g}: TV/s={m['force_tv']:.0f} rms={m['formation_pos_rms']:.3f}",
                    file=sys.stderr,
                )
        m = episode_metrics(rollout(env, BioinspiredSMC(env)), t0=t0)
        bio[r], err_bio[r] = m["force_tv"], m["formation_pos_rms"]
        if not quiet:
            print(f"  bio h={h:g}: TV/s={m['force_tv']:.0f} rms={m['formation_pos_rms']:.3f}", file=sys.stderr)
    lam = float(np.linalg.eigvalsh(env.unwrapped.scenario.graph.H).max())
    chattering_map(phis, hs, smc, bio, lam, 100.0, out / "chattering_map.png")
    res = {
        "phis": phis,
        "hs": hs,
        "smc_force_tv": smc.tolist(),
        "bio_force_tv": bio.tolist(),
        "smc_formation_rms": err_smc.tolist(),
        "bio_formation_rms": err_bio.tolist(),
        "lambda_max_H": lam,
    }
    (out / "chattering.json").write_text(json.dumps(res, indent=2))
    lines = [
        "| h [ms] | " + " | ".join(f"SMC phi={p:g}" for p in phis) + " | bioinspired |",
        "|---|" + "---|" * (len(phis) + 1),
    ]
    for r, h in enumerate(hs):
        lines.append(
            f"| {h * 1000:g} | " + " | ".join(f"{smc[r, c]:,.0f}" for c in range(len(phis))) + f" | {bio[r]:,.0f} |"
        )
    (out / "chattering.md").write_text(
        "Force total variation per second [N/s], t in [10, 20] s, paper scenario.\n\n" + "\n".join(lines) + "\n"
    )
    return res


def gallery(out: Path, presets: list[str] | None = None, quiet: bool = False) -> dict[str, dict[str, float]]:
    """Bioinspired SMC on each scenario preset (seed 0): a 3-D figure each and a table (gallery.md)."""
    from agents import BioinspiredSMC
    from auv_formation_env.scenarios.scenario import PRESETS

    from .figures import trajectory_figure

    out.mkdir(parents=True, exist_ok=True)
    rows: dict[str, dict[str, float]] = {}
    lines = [
        "| scenario | N | graph edges | trajectory | final formation error, worst AUV [m] | steady RMS [m] | force TV/s [N/s] "
        "| attitude RMS [rad] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in presets or [p for p in PRESETS if p != "paper"]:
        env = parallel_env(name, env_version=RESULTS_VERSION)
        sc = env.unwrapped.scenario
        start = time.perf_counter()
        progress = None if quiet else Progress(name)
        ep = rollout_batch(name, BioinspiredSMC, [0], progress=progress, env_version=RESULTS_VERSION)[0]
        m = episode_metrics(ep, t0=sc.duration / 2)
        m["wall_s"] = time.perf_counter() - start
        rows[name] = m
        instants = tuple(float(x) for x in np.linspace(0.0, sc.duration, 4))
        title = f"{name}: N = {sc.n_agents}, bioinspired SMC (grey: links)"
        trajectory_figure(ep, sc, title, out / f"{name}.png", instants=instants, links=True, equal_axes=True)
        lines.append(
            f"| `{name}` | {sc.n_agents} | {len(sc.graph.edges())} | {sc.trajectory.kind} | "
            f"{m['formation_pos_final']:.3f} | {m['formation_pos_rms']:.3f} | {m['force_tv']:.1f} | "
            f"{m['attitude_rms']:.3f}{'' if ep.termination_reason is None else ' (' + ep.termination_reason + ')'} |"
        )
    (out / "gallery.md").write_text("\n".join(lines) + "\n")
    return rows


def _number(cast: type, minimum: float, strict: bool, what: str) -> Any:
    """An argparse type: ``cast(text)`` finite and >= ``minimum`` (> with ``strict``), or argparse's
    one-line error naming ``what`` was expected."""

    def parse(text: str) -> Any:
        try:
            value = cast(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not np.isfinite(value) or value < minimum or (strict and value == minimum):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text if cast is float else value}")
        return value

    return parse


_positive_int = _number(int, 1, False, "a positive integer")
_seed = _number(int, 0, False, "a non-negative integer")
_positive_float = _number(float, 0.0, True, "a positive finite number")
_non_negative_float = _number(float, 0.0, False, "a finite number >= 0")


def policy_choices() -> tuple[list[str], list[str]]:
    """(reference controllers, shipped checkpoints) the studies accept by name (a checkpoint folder's path too)."""
    from agents.registry import REFERENCE

    try:
        from baselines.policy import shipped_checkpoints
    except ImportError:  # the rl extra (safetensors) is part of the base install; guard a broken one
        return sorted(REFERENCE), []
    return sorted(REFERENCE), shipped_checkpoints()


def check_policies(names: list[str]) -> None:
    """Refuse an unknown policy before any work (or output folder) starts, listing what is known."""
    reference, shipped = policy_choices()
    unknown = [n for n in names if n not in reference and n not in shipped and not Path(n).is_dir()]
    if unknown:
        raise ValueError(
            f"unknown policy {', '.join(repr(n) for n in unknown)}: reference controllers are "
            f"{', '.join(reference)}; shipped checkpoints are {', '.join(shipped)}; or a checkpoint folder's path"
        )


def build_parser() -> argparse.ArgumentParser:
    from .robustness import CONDITION_LEVELS

    ap = argparse.ArgumentParser(
        prog="auv-formation", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = ap.add_subparsers(dest="cmd", metavar="COMMAND")
    rp = sub.add_parser("reproduce", help="paper scenario with both controllers (the default)")
    sw = sub.add_parser("sweep", help="chattering map over SMC phi and control period h")
    quiet = "no progress output"
    for p in (ap, rp, sw):
        p.add_argument("--out", type=Path, default=Path("results"), help="output folder (default: results)")
        p.add_argument("--quiet", action="store_true", help=quiet)
    for p in (ap, rp):
        p.add_argument("--phi", type=_positive_float, default=1.0, help="SMC boundary layer (default 1.0)")
        p.add_argument("--dt", type=_positive_float, default=0.01, help="control period h [s] (default 0.01)")
    ga = sub.add_parser("gallery", help="bioinspired SMC on every shipped scenario preset")
    ga.add_argument(
        "--out", type=Path, default=Path("results/gallery"), help="output folder (default: results/gallery)"
    )
    ga.add_argument("--presets", nargs="+", default=None, help="preset names (default: all but paper)")
    ga.add_argument("--quiet", action="store_true", help=quiet)
    ro = sub.add_parser("robust", help="Monte Carlo robustness study (policies x conditions x seeds)")
    ro.add_argument(
        "--out", type=Path, default=Path("results/robustness"), help="output folder (default: results/robustness)"
    )
    ro.add_argument("--scenario", default="paper", help="preset name or scenario file (default: paper)")
    reference, shipped = policy_choices()
    ro.add_argument(
        "--policies",
        nargs="+",
        default=["bioinspired", "smc"],
        metavar="POLICY",
        help=f"reference controllers ({', '.join(reference)}), shipped checkpoints ({', '.join(shipped)}) "
        "or a checkpoint folder's path (default: bioinspired smc)",
    )
    ro.add_argument(
        "--conditions",
        nargs="+",
        default=None,
        choices=list(CONDITION_LEVELS),
        metavar="CONDITION",
        help=f"condition levels: {', '.join(CONDITION_LEVELS)} (default: all)",
    )
    ro.add_argument(
        "--levels",
        choices=["paper", "small"],
        default="paper",
        help="condition levels at the paper vehicle's scale (default) or a BlueROV2-class vehicle's (small)",
    )
    ro.add_argument("--seeds", type=_positive_int, default=8, help="episodes per (policy, condition) cell (default 8)")
    ro.add_argument("--workers", type=_positive_int, default=None, help="processes (default: one per core)")
    ro.add_argument("--init-pos-noise", type=_non_negative_float, default=1.0, help="initial position spread +- [m]")
    ro.add_argument("--init-att-noise", type=_non_negative_float, default=0.05, help="initial attitude spread +- [rad]")
    ro.add_argument("--quiet", action="store_true", help=quiet)
    ro.add_argument(
        "--ray",
        nargs="?",
        const="local",
        default=None,
        metavar="ADDRESS",
        help="run the cells as Ray tasks: on the cluster at ADDRESS, or on a local Ray instance (no ADDRESS)",
    )
    po = sub.add_parser(
        "policies",
        help="the catalogue of every policy name; --write puts it in docs/policies.md (and docs/results/policies/)",
    )
    po.add_argument(
        "--write", action="store_true", help="write docs/results/policies/policies.md and docs/policies.md's table"
    )
    fz = sub.add_parser(
        "fuzz", help="hostile inputs in four families; every outcome must be a named error or a finite run"
    )
    fz.add_argument(
        "--family",
        choices=["scenario", "file", "lifecycle", "checkpoint", "all"],
        default="all",
        help="scenario (dicts and keywords), file (scenario files and paths), lifecycle (every front end), "
        "checkpoint (load_policy on mutated checkpoints), or all four (default)",
    )
    fz.add_argument("--cases", type=_positive_int, default=2000, help="cases per family (default 2000)")
    fz.add_argument("--seed", type=_seed, default=0, help="seed of the cases (default 0)")
    fz.add_argument("--out", type=Path, default=None, help="also write the counts as JSON here (and a table as .md)")
    fz.add_argument("--quiet", action="store_true", help=quiet)
    sw.add_argument(
        "--phis", type=_positive_float, nargs="+", default=[0.03, 0.1, 0.3, 1.0, 3.0, 10.0],
        help="SMC boundary layers phi (default 0.03 0.1 0.3 1 3 10)",
    )  # fmt: skip
    sw.add_argument(
        "--hs", type=_positive_float, nargs="+", default=[0.001, 0.002, 0.005, 0.01],
        help="control periods h [s] (default 0.001 0.002 0.005 0.01)",
    )  # fmt: skip
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        _check_inputs(args)
    except (ValueError, TypeError, FileNotFoundError) as exc:  # bad input, before any work: one line, status 2
        _parser_of(ap, getattr(args, "cmd", None)).error(str(exc))
    return _run(args)


def _parser_of(ap: argparse.ArgumentParser, cmd: str | None) -> argparse.ArgumentParser:
    """The subcommand's own parser (its usage line is the one an error should show), or the top one."""
    for action in ap._subparsers._group_actions if ap._subparsers else ():  # noqa: SLF001 (argparse keeps them here)
        if isinstance(action, argparse._SubParsersAction) and cmd in action.choices:  # noqa: SLF001
            return action.choices[cmd]
    return ap


def _check_inputs(args: argparse.Namespace) -> None:
    """Everything a command reads, checked before it starts; then its output folder, made (an unwritable
    one is named here, not by a traceback at the first file written)."""
    from auv_formation_env import make_scenario

    if args.cmd == "robust":
        check_policies(args.policies)
        make_scenario(args.scenario)
    elif args.cmd == "gallery" and args.presets:
        for name in args.presets:
            make_scenario(name)

    out = getattr(args, "out", None)
    if out is not None:
        folder = Path(out).parent if args.cmd == "fuzz" else Path(out)  # (fuzz's --out names a file)
        try:
            folder.mkdir(parents=True, exist_ok=True)
            probe = folder / ".auv-formation-write-test"
            probe.write_text("")
            probe.unlink()
        except (OSError, ValueError) as exc:
            raise ValueError(
                f"--out {str(out)[:200]!r}: cannot write there ({getattr(exc, 'strerror', None) or exc})"
            ) from None


def _run(args: argparse.Namespace) -> int:
    if getattr(args, "quiet", False):  # (the library's one-line notice of a first compilation, silenced)
        os.environ["AUV_FORMATION_QUIET"] = "1"
    start = time.perf_counter()
    if args.cmd == "gallery":
        gallery(args.out, args.presets, quiet=args.quiet)
        print((args.out / "gallery.md").read_text())
        print(f"gallery written to {args.out}/ ({time.perf_counter() - start:.1f} s)")
    elif args.cmd == "robust":
        from .robustness import CONDITION_LEVELS, run_robustness

        run_robustness(
            args.out,
            args.policies,
            args.conditions or list(CONDITION_LEVELS),
            seeds=args.seeds,
            scenario=args.scenario,
            workers=args.workers,
            init_pos_noise=args.init_pos_noise,
            init_att_noise=args.init_att_noise,
            quiet=args.quiet,
            ray_address=args.ray,
            levels=args.levels,
        )
        print((args.out / "robustness.md").read_text())
        print(f"robustness study written to {args.out}/ ({time.perf_counter() - start:.1f} s)")
    elif args.cmd == "policies":
        from .catalogue import catalogue_markdown, write_catalogue

        print(write_catalogue(Path(__file__).resolve().parents[1]) if args.write else catalogue_markdown(), end="")
    elif args.cmd == "fuzz":
        from qa.fuzz_families import FAMILIES, GOOD
        from qa.fuzz_run import families_markdown, run_family

        families = list(FAMILIES) if args.family == "all" else [args.family]
        results = [run_family(f, args.cases, seed=args.seed, quiet=args.quiet) for f in families]
        print(json.dumps(results, indent=2))
        for r in results:  # (an install without the rl extra fuzzes every front end but the SB3 one)
            for note in r["skipped"]:
                print(f"fuzz {r['family']}: skipped {note}", file=sys.stderr)
        command = f"auv-formation fuzz --family {args.family} --cases {args.cases} --seed {args.seed}"
        if args.out is not None:  # the counts as JSON, and as the README's table next to it (.md)
            args.out.parent.mkdir(parents=True, exist_ok=True)
            args.out.write_text(json.dumps({"command": command, "families": results}, indent=2) + "\n")
            args.out.with_suffix(".md").write_text(families_markdown(results, command))
        bad = sum(n for r in results for o, n in r["counts"].items() if o not in GOOD)
        return 1 if bad else 0
    elif args.cmd == "sweep":
        sweep(args.out, args.phis, args.hs, quiet=args.quiet)
        print(f"chattering map written to {args.out / 'chattering_map.png'} ({time.perf_counter() - start:.1f} s)")
    else:
        rows = reproduce(args.out, phi=args.phi, dt=args.dt, quiet=args.quiet)
        print((args.out / "metrics.md").read_text())
        print(f"figures and metrics written to {args.out}/ ({time.perf_counter() - start:.1f} s)")
        del rows
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
