"""Every table of numbers that a command produces, in the README and the docs pages, stands between
markers that name the command and its output file, and each of its lines is a line of that file: a
number in the README cannot drift from what the command wrote (it did: episode returns of an older
reward stood in the README after the command's output had changed)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK = re.compile(r"<!-- ([\w-]+): begin \((.+?)\) from (\S+) -->\n(.*?)<!-- \1: end -->", re.S)
#: tables that document the package (layouts, options, limits) rather than report a command's output,
#: recognised by their header row
DOCUMENTATION_TABLES = (
    "| index | name | meaning |",
    "| limit | value | bounds |",
    "| field | unit | what it does |",
    "| | bioinspired SMC | conventional SMC (phi = 1) |",
    "| checkpoint | what it is | config |",
    "| | | |",
    "| | |",
    "| layer | package | what |",
    "| index | feature |",
    "| kernel | scales sigma | argument |",
    "| weight | v2 default |",
    "| weight | v1 default | v0 |",
    "| rung | gym id | what it asks | target (steady RMS, held out) |",
    "| kind | what it varies |",
    "| quantity | value | source |",
    "| split | what for | drawn from |",
    "| varied | in range (train, validation, test) | extrapolation |",
    "| metric | definition |",
    "| option | where | what it does |",
    "| room | folder | what lives there | where new things go |",
)


def blocks(text: str) -> list[tuple[str, str, str, str]]:
    return BLOCK.findall(text)


def test_every_marked_block_comes_line_by_line_from_its_output_file():
    found = 0
    for page in PAGES:
        for name, command, source, body in blocks(page.read_text()):
            path = ROOT / source
            assert path.is_file(), f"{page.name}: block {name!r} names {source}, which does not exist"
            lines = set(path.read_text().splitlines())
            stale = [ln for ln in body.splitlines() if ln.strip() and not ln.startswith("```") and ln not in lines]
            assert not stale, f"{page.name}: block {name!r} ({command}) has lines not in {source}: {stale[:3]}"
            found += 1
    assert found >= 10


def test_every_table_of_results_is_inside_a_marked_block():
    for page in PAGES:
        text = page.read_text()
        inside = "".join(body for *_, body in blocks(text))
        lines = text.splitlines()
        for k, line in enumerate(lines):
            is_header = line.startswith("|") and (k == 0 or not lines[k - 1].startswith("|"))
            if not is_header or line.strip() in DOCUMENTATION_TABLES:
                continue
            rows = []
            for ln in lines[k:]:
                if not ln.startswith("|"):
                    break
                rows.append(ln)
            assert "\n".join(rows) in inside, (
                f"{page.name}:{k + 1}: a results table outside a marked block: {line[:80]}"
            )
