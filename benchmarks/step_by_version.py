"""Step rates by reward version: ``python benchmarks/step_by_version.py`` prints one JSON line.

The batched task (B = 1024 and 4096 fleets of the paper scenario, one numba thread, autoreset) and the single
PettingZoo env, each with the default env version (3 from 0.17: labelled ``default``), with
``env_version=2`` and with ``env_version=1``, zero actions; each figure the median of five timed runs. To time a
change against an older commit, run it alternately on both trees, e.g.
``git worktree add /tmp/old <commit>`` then ``PYTHONPATH=/tmp/old python benchmarks/step_by_version.py``
and ``python benchmarks/step_by_version.py``, three times each (the CHANGELOG's 0.6.0 figures).
"""

from __future__ import annotations

import json
import time

import numpy as np

from auv_formation_env import parallel_env
from auv_formation_env.envs.task import FormationTask

#: timed runs per figure (their median is printed)
REPEATS = 5


def main() -> None:
    out = {}
    for label, opts in (("default", {}), ("v2", {"env_version": 2}), ("v1", {"env_version": 1})):
        for B, n in ((1024, 200), (4096, 60)):
            task = FormationTask.build("paper", B, autoreset=True, threads=1, **opts)
            task.reset(seeds=list(range(B)))
            a = np.zeros((B, 4, 6))
            for _ in range(10):
                task.step(a)
            rates = []
            for _ in range(REPEATS):  # (the median of repeats: one timed run swung by a third here)
                t = time.perf_counter()
                for _ in range(n):
                    task.step(a)
                rates.append(n * B * 4 / (time.perf_counter() - t))
            out[f"batched{B}_{label}_agent_steps_per_s"] = round(float(np.median(rates)))
        env = parallel_env("paper", **opts)
        env.reset(seed=0)
        act = {ag: np.zeros(6, np.float32) for ag in env.possible_agents}
        for _ in range(50):
            env.step(act)
        rates, n = [], 1500
        for _ in range(REPEATS):
            t = time.perf_counter()
            for _ in range(n):
                env.step(act)
                if not env.agents:
                    env.reset(seed=0)
            rates.append(n / (time.perf_counter() - t))
        out[f"single_{label}_env_steps_per_s"] = round(float(np.median(rates)))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
