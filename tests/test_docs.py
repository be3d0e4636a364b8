"""The documentation site: one page per registered environment, written from its docstring with
Gymnasium's sections, and the whole site building without a warning (sphinx-build -W)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest

import auv_formation_env  # noqa: F401  (registers the ids)

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs" / "_ext"))  # (the site's own extensions: envpages, apipages)

import envpages  # noqa: E402


def test_every_registered_environment_has_a_page_with_gymnasiums_sections():
    pages = envpages.pages()
    ids = [i for i, spec in gym.registry.items() if str(spec.entry_point).startswith("auv_formation_env")]
    assert len(ids) >= 8
    for gid in ids:
        assert gid in pages, gid
        heads = [h.split(" (")[0] for h in envpages.sections(pages[gid])]
        missing = [s for s in envpages.SECTIONS if s not in heads]
        assert not missing, (gid, missing)
    for version in auv_formation_env.ENV_VERSIONS:
        heads = envpages.sections(pages[f"auv_formation_v{version}"])
        assert all(s in heads for s in envpages.SECTIONS), heads
    assert ":class:" not in "".join(pages.values())  # (reST roles converted to Markdown)


def test_the_site_builds_without_a_warning(tmp_path):
    pytest.importorskip("sphinx")
    pytest.importorskip("furo")
    pytest.importorskip("myst_parser")
    # as a `.[docs]`-only install builds it: stable-baselines3 and torch cannot be imported
    blocked = (
        "import sys\n"
        "class _Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('stable_baselines3', 'torch'):\n"
        "            raise ModuleNotFoundError(f'No module named {name!r} (blocked by the test)', name=name)\n"
        "sys.meta_path.insert(0, _Block())\n"
        "from sphinx.cmd.build import main\n"
        "raise SystemExit(main(sys.argv[1:]))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", blocked, "-W", "-q", "-b", "html", str(ROOT / "docs"), str(tmp_path / "html")],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    for page in ("envs/AUVFormation-v2", "model", "scenarios", "controllers", "baselines", "marl", "robustness",
                 "speed", "reliability", "benchmark", "api/agents", "api/auv_formation_env.envs.task",
                 "api/auv_formation_env.envs.sb3_vec_env"):  # fmt: skip
        assert (tmp_path / "html" / f"{page}.html").exists(), page


def test_the_api_reference_lists_what_it_names():
    import apipages

    for module, names in apipages.MODULES.items():
        text = apipages.page(module, names)
        for name in names or ():
            assert f"## `{name}`" in text, (module, name)


def _slugs(text: str) -> set[str]:
    import re

    out = set()
    for h in re.findall(r"^#{1,6} (.+?)\s*$", text, flags=re.M):
        s = re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-")
        out.add(s)
    return out


def test_every_relative_link_of_the_readme_and_the_pages_resolves():
    """A link to a file that does not exist, or to an anchor its page lacks, fails (the site's build
    leaves links into the repository, which are not pages, to this test)."""
    import re

    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    broken = []
    for page in pages:
        text = page.read_text()
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if target.startswith(("http://", "https://", "mailto:")):
                continue
            path, _, anchor = target.partition("#")
            dest = (page.parent / path).resolve() if path else page
            if not dest.exists():
                broken.append(f"{page.name}: {target} (no such file)")
            elif anchor and dest.suffix == ".md" and anchor not in _slugs(dest.read_text()):
                broken.append(f"{page.name}: {target} (no such heading)")
    assert not broken, broken
