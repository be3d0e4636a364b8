"""The ``checkpoint`` fuzz family: a copy of a shipped checkpoint with one file mutated or replaced, loaded
with ``load_policy`` under hostile names, envs and ``trusted`` values (outcomes as in :mod:`qa.fuzz_families`)."""

from __future__ import annotations

import json
import os
import shutil
import struct
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .fuzz_families import HOSTILE, _classify, _short

# ---------------------------------------------------------------------------------------------------
# checkpoint: a shipped actor's folder, mutated
# ---------------------------------------------------------------------------------------------------
BASE_CHECKPOINT = "pure_acceleration/seed_0"
TRUSTED_VALUES: tuple[Any, ...] = (False, "False", "True", "no", 1, 0, np.bool_(True), np.bool_(False), None, [True])


def _malicious_zip(path: Path, marker: Path) -> None:
    """An SB3-shaped zip whose 'data' unpickles into a call that touches ``marker``."""
    import pickle
    import zipfile

    class _Touch:
        def __reduce__(self) -> tuple[Any, ...]:
            return (Path.touch, (marker,))

    with zipfile.ZipFile(path, "w") as z:
        z.writestr("data", pickle.dumps({"policy_class": _Touch()}))
        z.writestr("policy.pth", b"")


def _jsonable(value: Any) -> Any:
    """``value`` as JSON would carry it (a deep list stays deep; what JSON cannot hold becomes a string)."""
    try:
        return json.loads(json.dumps(value))
    except (TypeError, ValueError, RecursionError):
        return _short(value)


def checkpoint_case(rng: np.random.Generator) -> tuple[str, Callable[[], tuple[str, str]]]:
    """A copy of a shipped checkpoint with one mutation, loaded by ``load_policy``."""
    from baselines.policy import CHECKPOINTS

    folder = Path(tempfile.mkdtemp(prefix="auvfuzz_ckpt_"))
    marker = folder / "marker"
    run_dir = folder / "run"
    shutil.copytree(CHECKPOINTS / BASE_CHECKPOINT, run_dir, ignore=shutil.ignore_patterns("*.zip", "tb", "*.csv"))
    _malicious_zip(run_dir / "best_model.zip", marker)
    name: Any = str(run_dir)
    trusted: Any = False
    env_kind = "acceleration"
    bad = True
    kind = int(rng.integers(12))
    desc_path, w_path = run_dir / "actor.json", run_dir / "actor.safetensors"
    desc = json.loads(desc_path.read_text())
    if kind == 0:
        key = str(rng.choice(sorted(desc)))
        value = HOSTILE[int(rng.integers(len(HOSTILE)))]
        desc[key] = _jsonable(value)
        desc_path.write_text(json.dumps(desc))
        what, bad = f"actor.json {key} = {_short(value)}", None
    elif kind == 1:
        reuse = int(rng.choice([2, 1000, 100_000]))
        desc["layers"] = [desc["layers"][0]] * reuse
        desc_path.write_text(json.dumps(desc))
        what = f"actor.json reuses a layer {reuse} times"
    elif kind == 2:
        text = str(rng.choice(["{", "[1, 2]", '{"format": ' + "9" * 5000 + "}", "[" * 5000 + "]" * 5000, "\x00\x01"]))
        desc_path.write_text(text)
        what = f"actor.json is {_short(text)}"
    elif kind == 3:
        target = desc_path if rng.random() < 0.5 else w_path
        target.unlink()
        choice = int(rng.integers(3))
        if choice == 0:
            os.mkfifo(target)
        elif choice == 1:
            os.symlink("/dev/zero", target)
        else:
            target.mkdir()
        what = f"{target.name} is a {['FIFO', 'link to /dev/zero', 'folder'][choice]}"
    elif kind == 4:
        raw = w_path.read_bytes()
        choice = int(rng.integers(4))
        if choice == 0:
            w_path.write_bytes(raw[: int(rng.integers(1, 64))])
        elif choice == 1:
            w_path.write_bytes(struct.pack("<Q", 1 << 40) + raw[8:])
        elif choice == 2:
            header = {f"t{k}": {"dtype": "F32", "shape": [1], "data_offsets": [0, 4]} for k in range(200_000)}
            h = json.dumps(header).encode()
            w_path.write_bytes(struct.pack("<Q", len(h)) + h + b"\x00" * 4)
        else:
            (n,) = struct.unpack("<Q", raw[:8])
            header = json.loads(raw[8 : 8 + n])
            first = next(k for k in header if k != "__metadata__")
            header[first]["dtype"] = str(rng.choice(["BF16", "F64", "I8", "X"]))
            h = json.dumps(header).encode()
            w_path.write_bytes(struct.pack("<Q", len(h)) + h + raw[8 + n :])
        what = f"actor.safetensors mutated ({['truncated', 'a 1 TB header length', '200,000 entries', 'another dtype'][choice]})"
    elif kind == 5:
        seeds = folder / "multi"
        seeds.mkdir()
        shutil.move(str(run_dir), seeds / "seed_0")
        text = str(
            rng.choice(
                [
                    "garbage",
                    "[1]",
                    "{}",
                    '{"seed_folder": 3}',
                    '{"seed_folder": "../run"}',
                    '{"seed_folder": "seed_9"}',
                    '{"seed_folder": "/etc"}',
                ]
            )
        )
        (seeds / "selected.json").write_text(text)
        name, what = str(seeds), f"selected.json is {text}"
    elif kind == 6:
        name = [123, None, b"x", ["a"], "a" * 5000, "bad\x00name", 10**5000][int(rng.integers(7))]
        what = f"name {_short(name)}"
    elif kind == 7:
        env_kind = str(rng.choice(["gym", "none", "force"]))
        what = f"env {env_kind}"
    elif kind in (8, 9):
        trusted = TRUSTED_VALUES[int(rng.integers(len(TRUSTED_VALUES)))]
        what, bad = f"trusted={_short(trusted)}", trusted is not False
    elif kind == 10:
        meta = json.loads((run_dir / "meta.json").read_text())
        key = str(rng.choice(sorted(meta)))
        meta[key] = _jsonable(HOSTILE[int(rng.integers(len(HOSTILE)))])
        (run_dir / "meta.json").write_text(json.dumps(meta))
        what, bad = f"meta.json {key} mutated", None
    else:
        what, bad = "unchanged", False

    def run() -> bool:
        from auv_formation_env import parallel_env
        from baselines import load_policy

        if env_kind == "gym":
            import gymnasium as gym

            env: Any = gym.make("AUVFormation-v2", action_type="acceleration")
        elif env_kind == "none":
            env = None
        else:
            env = parallel_env("paper", action_type=env_kind)
        policy = load_policy(name, env, trusted=trusted)
        obs, _ = env.reset(seed=0)
        actions = policy(obs)
        return all(np.isfinite(a).all() for a in actions.values())

    def classify() -> tuple[str, str]:
        outcome = _classify(run, ("checkpoint", "trusted", "policy", "parallelenv", "name", "path", "env"), bool(bad))
        if marker.exists():
            outcome = ("code_ran", "")
        if outcome[0] == "bad_accepted" and bad is None:
            outcome = ("accepted_finite", "")
        shutil.rmtree(folder, ignore_errors=True)
        return outcome

    return what, classify
