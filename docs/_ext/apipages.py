"""Sphinx extension: the API reference, written from the docstrings into MyST pages (``api/<module>.md``).

The package's docstrings are Markdown-flavoured (pipe tables, ``## `` sections in the env classes) with
a few reST roles; autodoc would read them as reST. This writes each public module's classes, functions
and their signatures with the docstring converted as the environment pages are (:mod:`envpages`), so
the reference is the docstrings and builds without a warning. Build outputs (git-ignored).
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import inspect
import re
from pathlib import Path
from typing import Any

from envpages import to_markdown

#: module -> the names documented (None: the module's ``__all__``)
MODULES: dict[str, tuple[str, ...] | None] = {
    "auv_formation_env": None,
    "auv_formation_env.envs.task": ("FormationTask",),
    "auv_formation_env.envs.options": ("RewardWeights", "StartDistribution", "StepResult"),
    "auv_formation_env.scenarios.scenario": ("Scenario", "make_scenario"),
    "auv_formation_env.scenarios.conditions": ("Conditions",),
    "auv_formation_env.envs.observation": ("body_features", "symlog"),
    "auv_formation_env.envs.rollout": ("rollout", "rollout_batch", "Episode"),
    "auv_formation_env.metrics": ("episode_metrics",),
    "auv_formation_env.physics.t200": ("t200_thrust", "t200_limits"),
    "auv_formation_env.envs.sb3_vec_env": ("FormationVecEnv",),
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


class _SourceObject:
    """A class or function read from the source (its module needs an optional package, e.g. the SB3 VecEnv
    needs stable-baselines3, which a ``.[docs]``-only install lacks): name, docstring, signature, methods."""

    def __init__(self, node: ast.AST, is_class: bool) -> None:
        self.node, self.is_class = node, is_class
        self.__doc__ = ast.get_docstring(node)  # type: ignore[arg-type]

    def signature(self) -> str:
        fn = self.node
        if self.is_class:
            fn = next((n for n in self.node.body if isinstance(n, ast.FunctionDef) and n.name == "__init__"), None)  # type: ignore[attr-defined]
            if fn is None:
                return "(...)"
        args = ast.unparse(fn.args)  # type: ignore[attr-defined]
        if self.is_class:
            args = re.sub(r"^self,?\s*", "", args)
        ret = f" -> {ast.unparse(fn.returns)}" if getattr(fn, "returns", None) is not None and not self.is_class else ""  # type: ignore[attr-defined]
        return f"({args}){ret}"

    def methods(self) -> list[tuple[str, Any]]:
        return [(n.name, _SourceObject(n, False)) for n in self.node.body if isinstance(n, ast.FunctionDef)]  # type: ignore[attr-defined]


class _SourceModule:
    """What :func:`page` reads of a module, parsed from its file instead of imported."""

    def __init__(self, module: str) -> None:
        spec = importlib.util.find_spec(module)
        if spec is None or spec.origin is None:
            raise ModuleNotFoundError(module)
        tree = ast.parse(Path(spec.origin).read_text())
        self.__doc__ = ast.get_docstring(tree)
        self.objects = {
            n.name: _SourceObject(n, isinstance(n, ast.ClassDef))
            for n in tree.body
            if isinstance(n, (ast.ClassDef, ast.FunctionDef))
        }


def page(module: str, names: tuple[str, ...] | None) -> str:
    try:
        mod: Any = importlib.import_module(module)
    except ModuleNotFoundError as exc:  # an optional package the module needs is not installed: read the source
        if exc.name and exc.name.split(".")[0] == module.split(".")[0]:
            raise
        return _source_page(module, names)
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


def _source_page(module: str, names: tuple[str, ...] | None) -> str:
    """The page of a module read from its source (:class:`_SourceModule`), the same layout as :func:`page`."""
    mod = _SourceModule(module)
    out = [f"# `{module}`", "", _demote(to_markdown(mod.__doc__ or ""), 1), ""]
    for name in names or ():
        obj = mod.objects.get(name)
        if obj is None:
            raise AttributeError(f"{module}.{name} is listed in the API reference but does not exist")
        kind = "class" if obj.is_class else "function"
        out += [f"## `{name}` ({kind})", "", "```python", f"{name}{obj.signature()}", "```", ""]
        out += [_demote(to_markdown(obj.__doc__ or "(no docstring)"), 1), ""]
        if obj.is_class:
            for meth, fn in sorted(obj.methods()):
                if meth.startswith("_") or not fn.__doc__:
                    continue
                out += [f"### `{name}.{meth}`", "", "```python", f"{meth}{fn.signature()}", "```", ""]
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
