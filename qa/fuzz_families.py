"""The four fuzz families of ``auv-formation fuzz --family scenario|file|lifecycle|checkpoint|all``.

Every case is drawn from its own seeded generator (``[seed, family, k]``), so a case can be rerun alone,
and ends in one outcome of :data:`OUTCOMES`. Only two are good:

* ``named_error``: a ValueError, TypeError, RuntimeError or FileNotFoundError (``CheckpointError`` is a
  ValueError) whose message names what was wrong (the field, keyword, file, agent or argument) and
  carries none of numpy's or Python's own phrasings (:data:`qa.fuzz.UNNAMED`);
* ``accepted_finite``: the input was valid, and the env (or the policy) built, reset and stepped with
  finite observations, rewards and infos (or actions).

The others must all be zero: ``unnamed_error``, ``non_finite``, ``hang`` (a case past its time limit),
``memory`` (past the memory cap), ``code_ran`` (a file made the package run code: a YAML tag or an
unpickled zip touched a marker file), ``bad_accepted`` (an input the family knows is bad went through),
``crash`` (any other exception).

Families:

* ``scenario``: a preset's description with one field replaced, deleted, scaled or added (the dicts of
  :mod:`qa.fuzz`), or a constructor keyword of a random front end set to a hostile value;
* ``file``: a scenario file whose text is mutated (alias bombs, deep nesting, huge integers, garbage,
  YAML tags) or whose path is special (a FIFO, a device, a folder, an empty file, a kernel pseudo-file, a
  name too long);
* ``lifecycle``: a random front end (PettingZoo parallel and AEC, Gymnasium single and vector, the SB3
  VecEnv) driven through a random sequence of operations with valid and hostile arguments;
* ``checkpoint``: a copy of a shipped checkpoint with one file mutated or replaced, loaded with
  ``load_policy`` under hostile names, envs and ``trusted`` values.

The command runs each family in a child process under a memory cap (3 GiB of address space) with a
time limit per case (10 s), so a hang or a blow-up is one counted case, not the end of the run.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from .fuzz import BAD_VALUES, UNNAMED, mutate, preset_dicts

FAMILIES = ("scenario", "file", "lifecycle", "checkpoint")
OUTCOMES = (
    "named_error",
    "accepted_finite",
    "upstream",
    "unnamed_error",
    "non_finite",
    "hang",
    "memory",
    "code_ran",
    "bad_accepted",
    "crash",
)
GOOD = ("named_error", "accepted_finite")
#: counted and shown, not this package's to fix: raised inside a third-party library before any of this
#: package's code ran (Gymnasium's make reads render_mode.endswith before calling the env)
UPSTREAM = ("upstream",)


def _deep(n: int) -> Any:
    x: Any = 1.0
    for _ in range(n):
        x = [x]
    return x


#: hostile values beyond the scenario dicts' (numpy arrays where scalars belong, a Fraction, integers
#: Python refuses to print, deep nesting, keys of mixed types)
HOSTILE: tuple[Any, ...] = (
    *BAD_VALUES,
    np.array(3),
    np.array([1.0, 2.0]),
    np.zeros((2, 2)),
    np.float64("nan"),
    np.float32(1.5),
    np.int64(7),
    np.bool_(True),
    Fraction(1, 3),
    10**5000,
    -(10**5000),
    _deep(2000),
    {1: 2, "a": 3},
    ["paper"],
    b"paper",
    object(),
    "paper",
    (1, 2, 3),
    1j,
)


class _Hang(Exception):
    pass


def _named(exc: BaseException, words: tuple[str, ...]) -> bool:
    """The error is one of the boundary's types and names one of ``words``, with no raw phrase."""
    from gymnasium.error import Error as GymnasiumError  # (Gymnasium's own wrappers' named errors: ResetNeeded)

    if not isinstance(
        exc, (ValueError, TypeError, RuntimeError, FileNotFoundError, ModuleNotFoundError, GymnasiumError)
    ):
        return False
    try:
        msg = str(exc)
    except Exception:  # noqa: BLE001 - a message that cannot be built is not a message
        return False
    if any(u in msg for u in UNNAMED) or len(msg) > 20_000:
        return False
    low = msg.lower()
    return not words or any(str(w).lower() in low for w in words if w)


_OURS = tuple(str(Path(__file__).resolve().parents[1] / pkg) for pkg in ("auv_formation_env", "agents", "baselines"))


def _ours(exc: BaseException) -> bool:
    """Whether any frame of the exception's traceback is in this package's code."""
    import traceback

    return any(f.filename.startswith(_OURS) for f in traceback.extract_tb(exc.__traceback__))


def _where(exc: BaseException) -> str:
    import traceback

    frames = traceback.extract_tb(exc.__traceback__)[-2:]
    return ", ".join(f"{Path(f.filename).name}:{f.lineno}" for f in frames)


def _safe_str(exc: BaseException) -> str:
    try:
        return str(exc)
    except Exception:  # noqa: BLE001
        return "<a message that cannot be printed>"


def _classify(fn: Callable[[], bool], words: tuple[str, ...], bad: bool) -> tuple[str, str]:
    """Run ``fn`` (True: finite outputs) and classify it; ``bad``: the input is known to be invalid."""
    try:
        finite = fn()
    except _Hang:
        return "hang", ""
    except MemoryError:
        return "memory", ""
    except RecursionError as exc:
        return "unnamed_error", f"RecursionError: {str(exc)[:200]}"
    except Exception as exc:  # noqa: BLE001 - every exception is classified
        if _named(exc, words):
            return "named_error", str(exc)[:300]
        if not _ours(exc):  # raised inside a library before this package's code ran
            return "upstream", f"{type(exc).__name__}: {_safe_str(exc)[:200]} (at {_where(exc)})"
        kind = "unnamed_error" if isinstance(exc, (ValueError, TypeError, RuntimeError, OSError, KeyError)) else "crash"
        return kind, f"{type(exc).__name__}: {_safe_str(exc)[:300]} (at {_where(exc)})"
    if bad:
        return "bad_accepted", ""
    return ("accepted_finite", "") if finite else ("non_finite", "")


def _finite_tree(x: Any) -> bool:
    if isinstance(x, dict):
        return all(_finite_tree(v) for v in x.values())
    if isinstance(x, (list, tuple)):
        return all(_finite_tree(v) for v in x)
    if isinstance(x, np.ndarray) and x.dtype.kind in "fc":
        return bool(np.isfinite(x).all())
    if isinstance(x, float):
        return bool(np.isfinite(x))
    return True


# ---------------------------------------------------------------------------------------------------
# scenario: dicts and constructor keywords
# ---------------------------------------------------------------------------------------------------
def has_sb3() -> bool:
    """Whether the SB3 front end can be fuzzed: it is an SB3 VecEnv, so it needs the rl extra."""
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        return False
    return True


#: what a family leaves out on an install without the rl extra
SKIPPED_WITHOUT_RL = "the SB3 front end (FormationVecEnv) needs the rl extra: pip install 'auv-formation-env[rl]'"


def _kinds(*kinds: str) -> list[str]:
    """The front ends to draw from: all of them, less the SB3 one without stable-baselines3."""
    return [k for k in kinds if k != "sb3" or has_sb3()]


def _front_end(kind: str, scenario: Any, **options: Any) -> Any:
    import gymnasium as gym

    import auv_formation_env  # noqa: F401  (the gym ids)
    from auv_formation_env import parallel_env

    if kind == "parallel":
        return parallel_env(scenario, **options)
    if kind == "gym":
        return gym.make("AUVFormation-v2", scenario=scenario, **options)
    if kind == "vector":
        return gym.make_vec(
            "AUVFormation-v2", num_envs=2, vectorization_mode="vector_entry_point", scenario=scenario, **options
        )
    from auv_formation_env.envs.sb3_vec_env import FormationVecEnv

    return FormationVecEnv(num_fleets=2, scenario=scenario, **options)


def _drive(env: Any, kind: str, steps: int = 3) -> bool:
    """Reset and step ``env`` (of front end ``kind``) with random in-range actions; True if all finite."""
    rng = np.random.default_rng(0)
    if kind == "parallel":
        obs, infos = env.reset(seed=0)
        ok = _finite_tree(obs) and _finite_tree(infos)
        for _ in range(steps):
            if not env.agents:
                break
            out = env.step({a: rng.uniform(-1, 1, 6).astype(np.float32) for a in env.agents})
            ok &= _finite_tree(out[0]) and _finite_tree(out[1]) and _finite_tree(out[4])
        return ok
    if kind == "sb3":
        obs = env.reset()
        ok = _finite_tree(obs)
        for _ in range(steps):
            out = env.step(rng.uniform(-1, 1, (env.num_envs, 6)).astype(np.float32))
            ok &= _finite_tree(out[0]) and _finite_tree(out[1])
        return ok
    obs, info = env.reset(seed=0)
    ok = _finite_tree(obs) and _finite_tree(info)
    for _ in range(steps):
        out = env.step(env.action_space.sample())
        ok &= _finite_tree(out[0]) and _finite_tree(out[1]) and _finite_tree(out[4])
        if kind == "gym" and (out[2] or out[3]):
            break
    return ok


def scenario_case(rng: np.random.Generator) -> tuple[str, Callable[[], tuple[str, str]]]:
    """A preset's dict mutated (the dicts of qa.fuzz), or a hostile constructor keyword."""
    from auv_formation_env.envs.options import TASK_OPTIONS
    from auv_formation_env.scenarios.scenario import Scenario

    if rng.random() < 0.6:
        bases = preset_dicts()
        name = sorted(bases)[int(rng.integers(len(bases)))]
        data, path, what = mutate(bases[name], rng)
        words = tuple(str(k) for k in path if isinstance(k, str))
        return f"{name}: {what}", lambda: _classify(
            lambda: _drive(_front_end("parallel", Scenario.from_dict(data)), "parallel"), words, False
        )
    kind = str(rng.choice(_kinds("parallel", "gym", "vector", "sb3")))
    keys = [*TASK_OPTIONS, *Scenario.__dataclass_fields__, "render_mode", "actoin_type", "frameskip"]
    if kind == "vector":
        keys.append("autoreset_mode")
    if kind == "sb3":
        keys += ["residual_scale", "seed"]
    key = keys[int(rng.integers(len(keys)))]
    value = HOSTILE[int(rng.integers(len(HOSTILE)))]
    what = f"{kind}({key}={_short(value)})"

    def run() -> bool:
        return _drive(_front_end(kind, "paper", duration=0.2, **{key: value}), kind)  # (not copied: 2000 deep)

    return what, lambda: _classify(run, (key,), False)


def _short(value: Any) -> str:
    from auv_formation_env._fields import short

    return short(value, 60)


# ---------------------------------------------------------------------------------------------------
# file: scenario files
# ---------------------------------------------------------------------------------------------------
ALIAS_BOMB = "".join(
    [
        "graph: {preset: path, pinned: [0]}\nformation: {preset: line}\nn_agents: 4\n",
        "a: &a [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]\n",
        *(f"{c}: &{c} [{', '.join([f'*{p}'] * 9)}]\n" for p, c in zip("abcdefg", "bcdefgh", strict=False)),
    ]
)


def _file_text(rng: np.random.Generator, yaml_form: bool) -> tuple[str, str]:
    """(description, text) of one mutated scenario file."""
    import yaml

    bases = preset_dicts()
    name = sorted(bases)[int(rng.integers(len(bases)))]
    data, _, what = mutate(bases[name], rng)
    kind = int(rng.integers(9))
    if kind == 0:
        field = str(rng.choice(["initial_eta", "name", "trajectory", "vehicles", "graph"]))
        return f"alias bomb into {field}", ALIAS_BOMB + f"{field}: *h\n" if yaml_form else ALIAS_BOMB
    if kind == 1:
        depth = int(rng.choice([100, 1000, 5000]))
        return f"nested {depth} deep", (
            "initial_nu: " + "[" * depth + "]" * depth + "\n"
            if yaml_form
            else "x = " + "[" * depth + "]" * depth + "\n"
        )
    if kind == 2:
        big = "9" * int(rng.choice([4400, 50_000]))
        return "an integer of thousands of digits", (f"n_agents: {big}\n" if yaml_form else f"n_agents = {big}\n")
    if kind == 3:
        return "binary garbage", rng.integers(0, 256, 300).astype(np.uint8).tobytes().decode("latin-1")
    if kind == 4:
        return "a python tag", "!!python/object/apply:os.system ['touch {marker}']\n" if yaml_form else "x = 1\n"
    if kind == 5:
        return "duplicate keys", "duration: 3\nduration: 4\n" if yaml_form else "duration = 3\nduration = 4\n"
    try:
        text = yaml.safe_dump(data) if yaml_form else _toml_dump(data)
    except Exception:  # noqa: BLE001 - a mutation TOML cannot hold (None): write it as YAML
        text, yaml_form = yaml.safe_dump(data), True
    if kind == 6:
        cut = int(rng.integers(1, max(len(text), 2)))
        return f"{what}, truncated at {cut}", text[:cut]
    return what, text


def _toml_dump(data: dict[str, Any]) -> str:
    """A small TOML writer for the presets' shapes (tables of scalars, lists and nested tables)."""

    def val(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(float(v)) if isinstance(v, float) else str(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{json.dumps(str(k))} = {val(x)}" for k, x in v.items()) + "}"
        raise TypeError(type(v).__name__)

    return "".join(f"{json.dumps(str(k))} = {val(v)}\n" for k, v in data.items())


def file_case(rng: np.random.Generator) -> tuple[str, Callable[[], tuple[str, str]]]:
    """A scenario file with mutated text, or a special path, loaded through a random entry point."""
    folder = Path(tempfile.mkdtemp(prefix="auvfuzz_"))
    marker = folder / "marker"
    suffix = str(rng.choice([".yaml", ".toml", ".yml"]))
    special = int(rng.integers(10))
    path = folder / f"scenario{suffix}"
    bad = True
    if special == 0:
        os.mkfifo(path)
        what = "a FIFO"
    elif special == 1:
        os.symlink("/dev/zero", path)
        what = "a link to /dev/zero"
    elif special == 2:
        path.mkdir()
        what = "a folder"
    elif special == 3:
        path.write_text("")
        what = "an empty file"
    elif special == 4:
        os.symlink("/proc/self/status", path)
        what = "a link to a kernel pseudo-file"
    elif special == 5:
        path = folder / ("s" * 300 + suffix)
        what = "a name of 300 characters"
    else:
        what, text = _file_text(rng, suffix != ".toml")
        path.write_text(text.replace("{marker}", str(marker)), encoding="utf-8", errors="surrogateescape")
        bad = None  # (a mutation may still be a valid scenario)
    entry = str(rng.choice(["from_file", "parallel", "gym", "make_scenario"]))

    def run() -> bool:
        from auv_formation_env import make_scenario
        from auv_formation_env.scenarios.scenario import Scenario

        try:
            if entry == "from_file":
                sc = Scenario.from_file(path)
                return _drive(_front_end("parallel", sc, duration=0.2), "parallel")
            if entry == "make_scenario":
                return _drive(_front_end("parallel", make_scenario(path), duration=0.2), "parallel")
            return _drive(_front_end(entry, str(path), duration=0.2), entry)
        finally:
            if marker.exists():
                raise _CodeRan()

    def classify() -> tuple[str, str]:
        try:
            outcome = _classify(run, ("scenario", path.name[:40]), bool(bad))
        except _CodeRan:
            outcome = ("code_ran", "")
        if marker.exists():
            outcome = ("code_ran", "")
        shutil.rmtree(folder, ignore_errors=True)
        return outcome

    return f"{what} via {entry}", classify


class _CodeRan(Exception):
    pass


# ---------------------------------------------------------------------------------------------------
# lifecycle: every front end, valid and hostile arguments in random order
# ---------------------------------------------------------------------------------------------------
BAD_ACTIONS: tuple[Any, ...] = (
    None,
    "0.1",
    [0.0] * 5,
    np.full(6, np.nan),
    np.full(6, np.inf),
    np.zeros(7),
    np.full(6, 1j),
    [[0.0] * 6],
    {"a": 1},
    [None] * 6,
    [[0.0, 0.0], [0.0]],
)
BAD_SEEDS: tuple[Any, ...] = (1.5, True, "7", -1, float("nan"), np.float64(3.0), [1], {}, 10**40 * -1, b"1")
BAD_AGENTS: tuple[Any, ...] = (["auv_0"], 5, None, "auv_99", ("auv_0",), {"auv_0"})


def lifecycle_case(rng: np.random.Generator) -> tuple[str, Callable[[], tuple[str, str]]]:
    """A front end and a sequence of operations; the case's outcome is its worst operation's."""
    kind = str(rng.choice(_kinds("parallel", "aec", "gym", "vector", "sb3")))
    ops = [
        str(
            rng.choice(
                [
                    "step",
                    "step",
                    "step",
                    "reset",
                    "bad_action",
                    "bad_seed",
                    "space",
                    "bad_space",
                    "split",
                    "render",
                    "close",
                ]
            )
        )
        for _ in range(8)
    ]
    if rng.random() < 0.3:
        ops.insert(0, "step")  # before any reset
    picks = [int(rng.integers(1000)) for _ in ops]

    def run_all() -> tuple[str, str]:
        env = _lifecycle_env(kind)
        started, worst = False, ("accepted_finite", "")
        for op, pick in zip(ops, picks, strict=True):
            outcome = _lifecycle_op(env, kind, op, pick, started)
            if op == "reset" and outcome[0] == "accepted_finite":
                started = True
            if op == "bad_seed" and outcome[0] == "accepted_finite":
                started = True
            if outcome[0] not in GOOD:
                return (outcome[0], f"{op}: {outcome[1]}")
            if outcome[0] == "named_error":
                worst = outcome  # (the case counts as named if any of its operations was refused, by name)
            if op == "close":
                break
        return worst

    return f"{kind}: {' '.join(ops)}", run_all


def _lifecycle_env(kind: str) -> Any:
    if kind == "aec":
        from auv_formation_env import auv_formation_v2

        return auv_formation_v2.env(duration=0.05)
    return _front_end(kind, "paper", duration=0.05)


def _lifecycle_op(env: Any, kind: str, op: str, pick: int, started: bool) -> tuple[str, str]:
    rng = np.random.default_rng(pick)

    def valid_action() -> Any:
        if kind == "parallel":
            return {a: rng.uniform(-1, 1, 6).astype(np.float32) for a in env.agents}
        if kind == "aec":
            agent = env.agent_selection
            return None if (env.terminations[agent] or env.truncations[agent]) else rng.uniform(-1, 1, 6)
        if kind == "sb3":
            return rng.uniform(-1, 1, (env.num_envs, 6)).astype(np.float32)
        return env.action_space.sample()

    def step(action: Any) -> bool:
        if kind == "sb3":
            out = env.step(action)
            return _finite_tree(out[0]) and _finite_tree(out[1])
        if kind == "aec":
            env.step(action)
            return True
        out = env.step(action)
        if kind == "parallel":
            return _finite_tree(out[0]) and _finite_tree(out[1]) and _finite_tree(out[4])
        return _finite_tree(out[0]) and _finite_tree(out[1])

    def ended() -> bool:
        if kind == "parallel":
            return not env.agents
        if kind == "aec":
            return not env.agents
        return False

    if op == "reset":
        return _classify(lambda: _finite_tree(env.reset() if kind == "sb3" else env.reset(seed=pick)), (), False)
    if op == "bad_seed":
        seed = BAD_SEEDS[pick % len(BAD_SEEDS)]
        if kind == "sb3":
            return _classify(lambda: (env.seed(seed), True)[1], ("seed",), True)
        return _classify(lambda: (env.reset(seed=seed), True)[1], ("seed",), True)
    if op == "step":
        if not started or ended():  # (an AEC env stepped after its end warns, as PettingZoo's envs do)
            bad = not (started and kind == "aec")
            return _classify(
                lambda: step(valid_action() if started else _zero_action(env, kind)), ("reset", "ended", "episode"), bad
            )
        return _classify(lambda: step(valid_action()), (), False)
    if op == "bad_action":
        if not started or ended():
            return ("named_error", "")
        bad = BAD_ACTIONS[pick % len(BAD_ACTIONS)]
        if kind == "parallel":
            action = {a: bad for a in env.agents} if pick % 3 else {"auv_9": np.zeros(6)}
        elif kind in ("gym", "vector", "sb3", "aec"):
            action = bad
        return _classify(lambda: step(action), ("action",), True)
    if op == "space":
        if kind in ("parallel", "aec"):
            return _classify(lambda: (env.observation_space("auv_0"), env.action_space("auv_1"), True)[2], (), False)
        return ("accepted_finite", "")
    if op == "bad_space":
        if kind not in ("parallel", "aec"):
            return ("named_error", "")
        agent = BAD_AGENTS[pick % len(BAD_AGENTS)]
        return _classify(lambda: (env.action_space(agent), True)[1], ("agent",), True)
    if op == "split":
        if kind not in ("parallel", "gym"):
            return ("accepted_finite", "")
        base = env.unwrapped
        bad = [np.zeros(7), np.zeros((3, 5)), "x", None, np.full(83, 1j)][pick % 5]
        return _classify(lambda: (base.split_observation(bad), True)[1], ("split_observation", "observation"), True)
    if op == "render":
        return _classify(lambda: (env.render(), True)[1], ("render", "reset"), False)
    return _classify(lambda: (env.close(), True)[1], (), False)


def _zero_action(env: Any, kind: str) -> Any:
    if kind == "parallel":
        return {a: np.zeros(6, np.float32) for a in env.possible_agents}
    if kind == "aec":
        return np.zeros(6, np.float32)
    if kind == "sb3":
        return np.zeros((env.num_envs, 6), np.float32)
    return np.zeros(env.action_space.shape, np.float32)
