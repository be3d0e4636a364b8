"""One home per concern, importing only downward: environment <- agents <- baselines <- studies, with the
benchmarks and the fuzzer above all; inside the environment, physics <- scenarios <- envs; no circles (type
hints included); rooms of a readable size; acting (every shipped checkpoint, the memory policy included) without
torch or stable-baselines3."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = {"auv_formation_env": 0, "agents": 1, "baselines": 2, "studies": 3, "benchmarks": 4, "qa": 3}
#: the environment package's rooms, bottom up (its top-level modules: _fields below them all, the rest above)
ROOMS = {"physics": 0, "scenarios": 1, "envs": 2}
#: third-party packages a layer may not import at module level (a function may, for an optional path:
#: the trusted loader's SB3, the renderer's matplotlib)
HEAVY = {"torch", "stable_baselines3", "ray", "tensorboard"}


def _module(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path, type_hints: bool = False) -> list[tuple[str, bool]]:
    """(imported module, at module level?) of every import in ``path``, relative ones resolved; with
    ``type_hints`` the imports under ``if TYPE_CHECKING:`` too (a circle there is still a circle to a reader)."""
    tree = ast.parse(path.read_text())
    me = _module(path).split(".")
    package = me if path.name == "__init__.py" else me[:-1]
    top_level = {id(n) for n in tree.body}
    skip: set[int] = set()
    for node in tree.body:  # try/except and if blocks at module level are module level; TYPE_CHECKING is not run
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test) and not type_hints:
            skip |= {id(n) for n in ast.walk(node)}
        elif isinstance(node, (ast.If, ast.Try)):
            top_level |= {id(n) for n in ast.walk(node)}
    out = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out += [(a.name, id(node) in top_level) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            out.append((target, id(node) in top_level))
            out += [(f"{target}.{a.name}", id(node) in top_level) for a in node.names]  # (from pkg import module)
    return out


def _files() -> list[Path]:
    return [p for pkg in LAYERS for p in sorted((ROOT / pkg).rglob("*.py"))]


def _graph() -> dict[str, set[str]]:
    modules = {_module(p) for p in _files()}
    graph: dict[str, set[str]] = {}
    for p in _files():
        graph[_module(p)] = {m for m, _ in _imports(p, type_hints=True) if m in modules and m != _module(p)}
    return graph


def test_every_import_points_down_the_layers():
    wrong = []
    for p in _files():
        mine = LAYERS[_module(p).split(".")[0]]
        for target, _ in _imports(p):
            layer = LAYERS.get(target.split(".")[0])
            if layer is not None and layer > mine:
                wrong.append(f"{_module(p)} imports {target}")
    assert not wrong, wrong


def test_the_environment_rooms_import_only_downward():
    """physics knows no scenario and no env; a scenario description knows no env (type hints included)."""
    wrong = []
    for p in sorted((ROOT / "auv_formation_env").rglob("*.py")):
        parts = _module(p).split(".")
        room = ROOMS.get(parts[1]) if len(parts) > 2 else None
        if room is None:
            continue
        for target, _ in _imports(p, type_hints=True):
            t = target.split(".")
            if t[0] == "auv_formation_env" and len(t) > 1 and ROOMS.get(t[1], -1) > room:
                wrong.append(f"{_module(p)} imports {target}")
    assert not wrong, wrong


def test_the_house_has_rooms_of_a_readable_size():
    """At most 12 modules directly in the environment package, none over 700 lines in the four packages,
    and the fuzzer on the tooling side (qa/), not among the studies."""
    top = sorted(p.name for p in (ROOT / "auv_formation_env").glob("*.py"))
    assert len(top) <= 12, top
    long = {
        str(p.relative_to(ROOT)): n
        for pkg in ("auv_formation_env", "agents", "baselines", "studies", "qa")
        for p in (ROOT / pkg).rglob("*.py")
        if (n := len(p.read_text().splitlines())) > 700
    }
    assert not long, long
    assert not [p.name for p in (ROOT / "studies").glob("*fuzz*")]


def test_the_old_module_paths_import_with_a_warning_naming_the_new_one():
    code = (
        "import warnings, auv_formation_env.envs.task as new\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    import auv_formation_env.task as old\n"
        "    from auv_formation_env.scenario import Scenario\n"
        "assert old is new and Scenario is __import__('auv_formation_env').Scenario\n"
        "print('|'.join(str(x.message) for x in w if x.category is DeprecationWarning))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "auv_formation_env.task moved to auv_formation_env.envs.task" in out.stdout
    assert "auv_formation_env.scenario moved to auv_formation_env.scenarios.scenario" in out.stdout


def test_the_environment_and_the_agents_import_no_training_library_at_module_level():
    wrong = []
    for p in _files():
        if LAYERS[_module(p).split(".")[0]] > 1 or _module(p) == "auv_formation_env.envs.sb3_vec_env":
            continue  # (the SB3 front end is an SB3 VecEnv; only its users import it, never the package)
        wrong += [f"{_module(p)} imports {t}" for t, top in _imports(p) if top and t.split(".")[0] in HEAVY]
    assert not wrong, wrong


def test_no_circles_in_the_import_graph():
    graph = _graph()
    # (a package's __init__ re-exporting its own modules is not a circle: drop edges into a parent package)
    for m, targets in graph.items():
        graph[m] = {t for t in targets if not m.startswith(t + ".")}
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for t in sorted(graph.get(m, ())):
            if state.get(t) == 1:
                cycles.append(stack[stack.index(t) :] + [t])
            elif t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert not cycles, cycles[:5]


def test_every_shipped_checkpoint_acts_without_torch_or_sb3():
    """In a fresh interpreter where importing torch or stable-baselines3 fails, as in a venv without them."""
    code = r"""
import sys
sys.modules["torch"] = None
sys.modules["stable_baselines3"] = None
import numpy as np
import auv_formation_env as afe
from baselines import load_policy  # the published import keeps working
from agents import policy_env
from agents.policy import shipped_checkpoints
names = shipped_checkpoints()
assert "memory" in names and "scratch/paper" in names, names
for name in names:
    env = policy_env(name, **({"conditions": {"delay_steps": 5}} if name == "memory" else {}))
    policy = load_policy(name, env)
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        obs, *_ = env.step(policy(obs))
    assert all(np.isfinite(o).all() for o in obs.values()), name
print(len(names), sorted(m for m in ("torch", "stable_baselines3") if sys.modules.get(m) is not None))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-3000:]
    n, loaded = out.stdout.split(maxsplit=1)
    assert int(n) >= 15 and loaded.strip() == "[]", out.stdout
