"""Training configs: the TOML tables and ``--set`` overrides, and the envs they build (the training VecEnv,
the evaluation episode, the generalist's scenario draws, the residual scale)."""

from __future__ import annotations

from typing import Any

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib

from agents.smc import REFERENCE, check_observer_form, controller
from auv_formation_env import parallel_env, rung
from auv_formation_env._fields import check_residual_scale
from auv_formation_env.envs.sb3_vec_env import FormationVecEnv
from auv_formation_env.scenarios.sampling import ScenarioDistribution
from auv_formation_env.scenarios.scenario import make_scenario
from auv_formation_env.scenarios.splits import task_split

from . import marl
from .mixed import MixedVecEnv

#: Env options that define the policy's interface: the evaluation env and the expert share them (the
#: decision period and the physics substeps come from a rung or the evaluation scenario), and the env
#: version (each config pins the one its checkpoints were trained on).
INTERFACE_KEYS = (
    "action_type", "accel_max", "action_mode", "action_rate", "action_tau", "observe_action", "error_memory",
    "env_version",
)  # fmt: skip


def eval_env(cfg: dict[str, Any]) -> Any:
    """The evaluation episode: a ladder rung's own env (``rung = "..."``), or ``eval_scenario`` (default the
    paper; its own duration and start) with the ``[eval_options]`` table, or by default at the training
    env's action level."""
    env_cfg = cfg.get("env", {})
    if "rung" in cfg:
        return rung(cfg["rung"]).parallel_env(**{k: env_cfg[k] for k in INTERFACE_KEYS if k in env_cfg})
    if "eval_options" in cfg:  # the evaluation env spelled out (decision period, action scale, ...)
        return parallel_env(cfg.get("eval_scenario", "paper"), **cfg["eval_options"])
    return parallel_env(cfg.get("eval_scenario", "paper"), **{k: env_cfg[k] for k in INTERFACE_KEYS if k in env_cfg})


def prior_spec(cfg: dict[str, Any]) -> dict[str, Any] | None:
    """A residual run's controller prior, ``{"law": ..., "gains": {...}}`` (``[residual] controller`` and
    ``gains``; default the bioinspired SMC with its own gains), with ``"observer"`` for one of the law's
    observer forms (``[residual] observer = true``: 0.15's; ``"0.16"``: 0.16's), or None for a run without
    one. What ``actor.json``
    records, so :func:`agents.load_policy` rebuilds the same controller."""
    residual = cfg.get("residual", {})
    if not residual.get("enabled"):
        return None
    known = ["controller", "enabled", "gains", "observer", "scale"]
    unknown = sorted(set(residual) - set(known))
    if unknown:
        raise ValueError(f"[residual]: unknown key(s) {unknown}; known are {known}")
    spec = {"law": residual.get("controller", "bioinspired"), "gains": dict(residual.get("gains", {}))}
    if residual.get("observer", False) is not False:
        spec["observer"] = check_observer_form(residual["observer"], "[residual] observer")
    return spec


def residual_prior(cfg: dict[str, Any], scenario: Any) -> Any:
    """The residual's controller on ``scenario`` (its own raw env at the config's interface), or None."""
    spec = prior_spec(cfg)
    if spec is None:
        return None
    opts = env_options(cfg)
    interface = {k: opts[k] for k in (*INTERFACE_KEYS, "dt", "substeps") if k in opts}
    return controller(spec["law"], parallel_env(scenario, **interface), spec["gains"], spec.get("observer", False))


def score_reference(cfg: dict[str, Any]) -> str:
    """The reference controller of the validation score (``[scenarios] reference``, a name of
    ``agents.smc.REFERENCE``; default ``"bioinspired"``, the paper-gain bioinspired SMC, the benchmark's)."""
    name = (cfg.get("scenarios") or {}).get("reference", "bioinspired")
    if not isinstance(name, str) or name not in REFERENCE:
        raise ValueError(f"[scenarios] reference must be a reference controller {sorted(REFERENCE)}, got {name!r}")
    return name


def residual_scale(cfg: dict[str, Any]) -> float | tuple[float, ...]:
    """The residual formulation's scale (0 when the run is not residual): one default for env, eval and meta.
    ``[residual] scale`` is one bound for every channel, or a list of one per channel (6: the force or
    acceleration DOFs), in units of the action's full scale."""
    residual = cfg.get("residual", {})
    if not residual.get("enabled"):
        return 0.0
    return check_residual_scale(residual.get("scale", 0.3), "[residual] scale", 6)


def sampled_scenarios(cfg: dict[str, Any], which: str) -> list[Any]:
    """The config's ``[scenarios]`` draws: ``"train"`` (count, seed), ``"bc"`` (bc_count, seed + 1) or
    ``"validation"`` (eval_count, eval_seed): three disjoint draws of one distribution. ``split =
    "benchmark"`` takes the benchmark's task splits instead, and ``presets = [...]`` named scenarios (the
    same for training and validation: validation episodes start from the scenario's own seeded start,
    training episodes from the training-start mix)."""
    sc = cfg["scenarios"]
    if "presets" in sc:  # named presets: train and validate on the same scenarios (other episode seeds)
        if which == "bc":
            raise ValueError("[scenarios] presets has no cloning draw (its methods learn from scratch)")
        names = sc["presets"]
        if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
            raise ValueError(f"[scenarios] presets must be a non-empty list of scenario names, got {names!r}")
        return [make_scenario(n) for n in names]
    if "split" in sc:  # the benchmark's task splits: train on "train", select on "validation"
        if sc["split"] != "benchmark":
            raise ValueError(
                f"[scenarios] split must be 'benchmark' (auv_formation_env.task_split), got {sc['split']!r}"
            )
        if which == "bc":
            raise ValueError(
                "[scenarios] split = 'benchmark' has no cloning draw (the benchmark's methods learn from scratch)"
            )
        count, seed = (sc.get("count", 32), sc.get("seed", 0)) if which == "train" else (sc.get("eval_count", 8), 0)
        return task_split(which, count, seed, vehicle=sc.get("vehicle", "paper"))  # ([scenarios] vehicle)
    dist = ScenarioDistribution.from_dict(sc.get("distribution", {}))
    count, seed = {
        "train": (sc.get("count", 16), sc.get("seed", 0)),
        "bc": (sc.get("bc_count", sc.get("count", 16)), sc.get("seed", 0) + 1),
        "validation": (sc.get("eval_count", 6), sc.get("eval_seed", 10_000)),
    }[which]
    return dist.sample_many(count, seed, prefix=which)


def env_options(cfg: dict[str, Any], *drop: str) -> dict[str, Any]:
    """The ``[env]`` table as env options: without ``num_fleets`` (a training size) and ``drop``, and one
    numba thread unless ``[env] threads`` says otherwise (two training processes share the machine).
    With ``rung = "..."`` the rung's scenario, options and training starts come first ([env] overrides them)."""
    base: dict[str, Any] = {"threads": 1}
    if "rung" in cfg:
        r = rung(cfg["rung"])
        base |= {"scenario": r.scenario, **r.env_options, "start": r.train_start}
    opts = base | {k: v for k, v in cfg.get("env", {}).items() if k != "num_fleets"}
    return {k: v for k, v in opts.items() if k not in drop}


def _parts(
    cfg: dict[str, Any], scenarios: list[Any], fleets: int, seed: int, priors: list[Any] | None = None, **kw: Any
) -> list[FormationVecEnv]:
    """One FormationVecEnv per scenario, ``fleets`` fleets each, part k seeded ``seed + 1000 k`` (with
    ``priors``, part k a residual on ``priors[k]``)."""
    env_cfg = env_options(cfg, "scenario") | kw
    priors = priors or [None] * len(scenarios)
    scale = residual_scale(cfg)
    return [
        FormationVecEnv(num_fleets=fleets, scenario=sc, seed=seed + 1000 * k, prior=p, residual_scale=scale, **env_cfg)
        for k, (sc, p) in enumerate(zip(scenarios, priors, strict=True))
    ]


def make_vec_env(cfg: dict[str, Any], seed: int) -> FormationVecEnv | MixedVecEnv:
    fleets = cfg.get("env", {}).get("num_fleets", 8)
    residual = cfg.get("residual", {})
    if "scenarios" in cfg:  # the generalist: many drawn scenarios side by side (a residual: one prior each)
        scenarios = sampled_scenarios(cfg, "train")
        priors = [residual_prior(cfg, sc) for sc in scenarios]
        return MixedVecEnv(_parts(cfg, scenarios, fleets, seed, priors, observation_type="body"))
    if "critic" in cfg:  # IPPO / MAPPO: the critic's privileged columns follow the actor's features
        scenario = make_scenario(env_options(cfg).get("scenario", "paper"))
        return FormationVecEnv(
            num_fleets=fleets,
            observation_type="body",
            observation_space=marl.observation_space(scenario.n_agents),
            state_transform=marl.state_transform(scenario.formation.offsets),
            seed=seed,
            **env_options(cfg),
        )
    prior = None
    if residual.get("enabled"):
        prior = residual_prior(cfg, eval_env(cfg).scenario)
    return FormationVecEnv(
        num_fleets=fleets,
        observation_type="body",  # the actor's features (the prior, if any, acts on the raw observation)
        prior=prior,
        residual_scale=residual_scale(cfg),
        seed=seed,
        **env_options(cfg),
    )


def with_overrides(cfg: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """``cfg`` with ``section.key=value`` entries replaced (values in TOML syntax), for ablations from one config."""
    for item in overrides:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--set {item!r}: expected KEY=VALUE")
        try:
            parsed = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            parsed = value  # a bare string
        *path, last = key.strip().split(".")
        node = cfg
        for part in path:
            node = node.setdefault(part, {})
        node[last] = parsed
    return cfg
