"""Sphinx extension: one page per registered environment, written from the env's own docstring.

As Gymnasium's and PettingZoo's sites do, an environment's docstring *is* its documentation: the
sections ``Description``, ``Action Space``, ``Observation Space``, ``Rewards``, ``Starting State``,
``Episode End``, ``Arguments`` and ``Version History`` (plus ``Info``). At ``builder-inited`` this writes
``envs/<id>.md`` for every Gymnasium id the package registers (the rungs of the task ladder with the
rung's description and options first) and ``envs/auv_formation_vN.md`` for each PettingZoo module,
converting the docstrings' reST roles to Markdown code spans. The pages are build outputs (git-ignored).
"""

from __future__ import annotations

import inspect
import re
from pathlib import Path
from typing import Any

SECTIONS = (
    "Description",
    "Action Space",
    "Observation Space",
    "Rewards",
    "Starting State",
    "Episode End",
    "Arguments",
    "Version History",
)


def to_markdown(doc: str) -> str:
    """A docstring (Markdown sections, reST roles and double backticks) as MyST Markdown."""
    text = inspect.cleandoc(doc)
    text = re.sub(
        r":(?:class|func|meth|mod|data|attr|exc):`~?([^`]+)`", lambda m: f"`{m.group(1).split('.')[-1]}`", text
    )
    return text


def sections(doc: str) -> list[str]:
    return re.findall(r"^## (.+?)\s*$", inspect.cleandoc(doc), flags=re.M)


def pages() -> dict[str, str]:
    """name -> Markdown of every environment page."""
    import auv_formation_env
    from auv_formation_env import LADDER
    from auv_formation_env.envs.gym_env import AUVFormationEnv, AUVFormationVectorEnv
    from auv_formation_env.envs.parallel_env import AUVFormationParallelEnv

    out: dict[str, str] = {}
    results = Path(__file__).resolve().parents[1] / "results"

    def picture(scenario: str) -> str:
        """The scenario's gallery figure (the paper's trajectories for the paper), as Gymnasium's env pages
        open with one; '' where the gallery has none."""
        name = "fig03_bioinspired_trajectories.png" if scenario == "paper" else f"gallery/{scenario}.png"
        if not (results / name).is_file():
            return ""
        return f"![{scenario} under the bioinspired SMC](../results/{name})\n\n"

    gym_doc = to_markdown(AUVFormationEnv.__doc__ or "")
    vec_doc = to_markdown(AUVFormationVectorEnv.__doc__ or "").split("\n", 1)[1]
    for version in auv_formation_env.ENV_VERSIONS:
        gid = f"AUVFormation-v{version}"
        out[gid] = (
            f'# {gid}\n\n{picture("paper")}`gymnasium.make("{gid}")`: the centralised view of env version {version} (joint '
            f'observation and action of every agent, mean reward); `gymnasium.make_vec("{gid}", num_envs=B, '
            f'vectorization_mode="vector_entry_point")` batches it.\n\n'
            + gym_doc.split("\n", 1)[1]
            + "\n\n## Vector form\n\n"
            + _demote(vec_doc)
            + "\n"
        )
    ids = [(rung, i, e) for rung in LADDER for i, e in rung.gym_ids.items()]
    for r, gid, extra in ids:
        opts = ", ".join(f"`{k}={v!r}`" for k, v in {**r.env_options, **extra}.items())
        out[gid] = (
            f"# {gid}\n\n{picture(r.scenario)}Rung `{r.name}` of the task ladder: {r.description.rstrip('.')}. Target: steady formation RMS "
            f'below {r.target:g} m on held-out episodes. Registered with `scenario="{r.scenario}"` and {opts}; '
            + (
                f"`{r.gym_id}` builds it on the latest version. "
                if extra
                else f"{' and '.join(f'`{i}`' for i in r.earlier_gym_ids)} builds the same rung on version 2 "
                "(the version the ladder's checkpoints were trained on). "
            )
            + "Everything else is the centralised view below.\n\n"
            + gym_doc.split("\n", 1)[1]
            + "\n"
        )
    par = to_markdown(AUVFormationParallelEnv.__doc__ or "").split("\n", 1)[1]
    for version in auv_formation_env.ENV_VERSIONS:
        name = f"auv_formation_v{version}"
        out[name] = (
            f"# {name} (PettingZoo)\n\n`from auv_formation_env import {name}`: `{name}.parallel_env()` (the "
            f"ParallelEnv below, env version {version}), `{name}.env()` (its AEC form with the boundary "
            "checked), `raw_env()`.\n\n" + par + "\n"
        )
    return out


def _demote(text: str) -> str:
    return re.sub(r"^## ", "### ", text, flags=re.M)


def write(srcdir: Path) -> list[str]:
    folder = srcdir / "envs"
    folder.mkdir(exist_ok=True)
    written = []
    for name, text in pages().items():
        path = folder / f"{name}.md"
        if not path.exists() or path.read_text() != text:  # (unchanged pages keep their mtime: no rebuild)
            path.write_text(text)
        written.append(name)
    index = ["# Environments", "", "One page per registered environment, written from its docstring.", "",
             "```{toctree}", ":maxdepth: 1", "", *written, "```", ""]  # fmt: skip
    (folder / "index.md").write_text("\n".join(index))
    return written


def _on_init(app: Any) -> None:
    write(Path(app.srcdir))


def setup(app: Any) -> dict[str, Any]:
    app.connect("builder-inited", _on_init)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
