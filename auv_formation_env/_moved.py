"""The import paths of 0.14 and earlier, kept for one release: ``auv_formation_env.dynamics`` and the
other modules that now live in the ``physics``, ``scenarios`` and ``envs`` subpackages still import, as
the module at its new path, with a DeprecationWarning that names that path (CHANGELOG.md, 0.15.0). This
also keeps pickles and registrations written by older releases loadable."""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings
from types import ModuleType

#: old module (under auv_formation_env) -> its path from 0.15 on
MOVED: dict[str, str] = {
    "dynamics": "physics.dynamics",
    "vehicle": "physics.vehicle",
    "t200": "physics.t200",
    "disturbance": "physics.disturbance",
    "scenario": "scenarios.scenario",
    "formation": "scenarios.formation",
    "graph": "scenarios.graph",
    "consensus": "scenarios.consensus",
    "trajectory": "scenarios.trajectory",
    "conditions": "scenarios.conditions",
    "sampling": "scenarios.sampling",
    "splits": "scenarios.splits",
    "core": "envs.core",
    "kernel": "envs.kernel",
    "task": "envs.task",
    "observation": "envs.observation",
    "frontend": "envs.frontend",
    "parallel_env": "envs.parallel_env",
    "gym_env": "envs.gym_env",
    "sb3_vec_env": "envs.sb3_vec_env",
    "rollout": "envs.rollout",
    "render": "envs.render",
    "_versioned": "envs._versioned",
    "ladder": "envs.ladder",
}
_PACKAGE = __name__.rpartition(".")[0]


class _Alias(importlib.abc.Loader):
    """Loads an old path as the module at its new one (the same object: one implementation)."""

    def __init__(self, new: str) -> None:
        self.new = new

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        warnings.warn(
            f"{spec.name} moved to {self.new} in auv-formation-env 0.15; the old path goes in 0.16",
            DeprecationWarning,
            stacklevel=2,
        )
        return importlib.import_module(self.new)

    def exec_module(self, module: ModuleType) -> None:
        pass  # (already executed at its new path)


class _MovedFinder(importlib.abc.MetaPathFinder):
    def find_spec(
        self, fullname: str, path: object = None, target: object = None
    ) -> importlib.machinery.ModuleSpec | None:
        package, _, name = fullname.rpartition(".")
        if package != _PACKAGE or name not in MOVED:
            return None
        return importlib.machinery.ModuleSpec(fullname, _Alias(f"{_PACKAGE}.{MOVED[name]}"))


def install() -> None:
    """Put the finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _MovedFinder) for f in sys.meta_path):
        sys.meta_path.append(_MovedFinder())
