"""Sphinx extension: the API reference, written from the docstrings into MyST pages (``api/<module>.md``).

The package's docstrings are Markdown-flavoured (pipe tables, ``## `` sections in the env classes) with
a few reST roles; autodoc would read them as reST. This writes each public module's classes, functions
and their signatures with the docstring converted as the environment pages are (:mod:`envpages`), so
the reference is the docstrings and builds without a warning. Build outputs (git-ignored).
"""

from __future__ import annotations

import importlib
import inspect
import re
from pathlib import Path
from typing import Any

from envpages import to_markdown

#: module -> the names documented (None: the module's ``__all__``)
MODULES: dict[str, tuple[str, ...] | None] = {
    "auv_formation_env": None,
    "auv_formation_env.task": ("FormationTask", "RewardWeights", "StartDistribution", "StepResult"),
    "auv_formation_env.scenario": ("Scenario", "make_scenario"),
    "auv_formation_env.conditions": ("Conditions",),
    "auv_formation_env.observation": ("body_features", "symlog"),
    "auv_formation_env.rollout": ("rollout", "rollout_batch", "Episode"),
    "auv_formation_env.metrics": ("episode_metrics",),
    "auv_formation_env.sb3_vec_env": ("FormationVecEnv",),
    "agents": None,
    "agents.actor": ("NumpyActor", "read_actor", "CheckpointError"),
    "agents.memory": ("MemoryPolicy", "History", "extra_inputs"),
}


def _demote(text: str, levels: int) -> str:
    return re.sub(r"^(#+) ", lambda m: "#" * min(len(m.group(1)) + levels, 6) + " ", text, flags=re.M)


def _signature(obj: Any) -> str:
    try:
        return str(inspect.signature(obj))
    except (TypeError, ValueError):
        return "(...)"


def page(module: str, names: tuple[str, ...] | None) -> str:
    mod = importlib.import_module(module)
    names = tuple(names or getattr(mod, "__all__", ()))
    out = [f"# `{module}`", "", _demote(to_markdown(mod.__doc__ or ""), 1), ""]
    for name in names:
        obj = getattr(mod, name, None)
        if obj is None:
            raise AttributeError(f"{module}.{name} is listed in the API reference but does not exist")
        if not (inspect.isclass(obj) or inspect.isfunction(obj)):
            continue
        kind = "class" if inspect.isclass(obj) else "function"
        out += [f"## `{name}` ({kind})", "", "```python", f"{name}{_signature(obj)}", "```", ""]
        out += [_demote(to_markdown(obj.__doc__ or "(no docstring)"), 1), ""]
        if inspect.isclass(obj):
            for meth, fn in sorted(vars(obj).items()):
                if meth.startswith("_") or not inspect.isfunction(fn) or not fn.__doc__:
                    continue
                out += [f"### `{name}.{meth}`", "", "```python", f"{meth}{_signature(fn)}", "```", ""]
                out += [_demote(to_markdown(fn.__doc__), 2), ""]
    return "\n".join(out)


def write(srcdir: Path) -> list[str]:
    folder = srcdir / "api"
    folder.mkdir(exist_ok=True)
    for module, names in MODULES.items():
        text = page(module, names)
        path = folder / f"{module}.md"
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
    index = ["# API reference", "", "Written from the docstrings.", "", "```{toctree}", ":maxdepth: 1", "",
             *MODULES, "```", ""]  # fmt: skip
    (folder / "index.md").write_text("\n".join(index))
    return list(MODULES)


def _on_init(app: Any) -> None:
    write(Path(app.srcdir))


def setup(app: Any) -> dict[str, Any]:
    app.connect("builder-inited", _on_init)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
