"""Reporting helpers every study and table of the project shares: number formats, progress, headless plots."""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from auv_formation_env.envs.render import pyplot

__all__ = ["Progress", "fmt", "fmt_pm", "pyplot"]


def fmt(v: float, nan: str = "—") -> str:
    """A table cell: thousands separated, two decimals from 1 on, three significant digits below."""
    if v != v:  # NaN
        return nan
    if abs(v) >= 1000:
        return f"{v:,.0f}"
    if abs(v) >= 1:
        return f"{v:.2f}"
    return f"{v:.3g}"


def fmt_pm(mean_std: Any, nan: str = "—") -> str:
    """``mean ± std`` of a (mean, std) pair."""
    m, s = mean_std
    if m != m:
        return nan
    if abs(m) >= 1000:
        return f"{m:,.0f} ± {s:,.0f}"
    return f"{m:.3g} ± {s:.2g}"


class Progress:
    """Minimal progress line on stderr (no dependency)."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.last = -1

    def __call__(self, k: int, n: int) -> None:
        pct = int(100 * k / n)
        if pct != self.last and (pct % 10 == 0 or k == n):
            self.last = pct
            print(f"\r  {self.label}: {pct:3d}%", end="" if k < n else "\n", file=sys.stderr, flush=True)


def write_between_markers(path: Path, name: str, text: str) -> None:
    """Replace what stands between ``<!-- name: begin ... -->`` and ``<!-- name: end -->`` in ``path``
    (a README or docs page keeps a command's table in step with the command's output)."""
    page = path.read_text()
    begin = page.index(f"<!-- {name}: begin")
    begin = page.index("-->", begin) + 3
    end = page.index(f"<!-- {name}: end -->")
    path.write_text(page[:begin] + "\n" + text.strip("\n") + "\n" + page[end:])


def save_figure(fig: Any, path: Path, dpi: int = 110) -> None:
    """Lay out, write and close a matplotlib figure (every study's figures end the same way)."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def write_blocks(name: str, text: str) -> list[Path]:
    """Write ``text`` into every page (the README and docs/*.md) that has the block ``name``: a command's
    table stands the same wherever the documentation shows it. Returns the pages written."""
    root = Path(__file__).resolve().parents[1]
    written = []
    for page in (root / "README.md", *sorted((root / "docs").glob("*.md"))):
        if f"<!-- {name}: begin" in page.read_text():
            write_between_markers(page, name, text)
            written.append(page)
    return written


def lost_cell(lost: dict[str, int], runs: int) -> str:
    """A table cell of the runs lost: ``lost/runs``, and the termination reasons where any were lost."""
    why = ", ".join(f"{n} {k}" for k, n in sorted(lost.items()))
    return f"{sum(lost.values())}/{runs}{f' ({why})' if why else ''}"


def median_range(values: list[float], fmt: str, empty: str = "—") -> str:
    """A table cell of per-seed values: ``median [min, max]``, or ``empty`` where none survived."""
    if not values:
        return empty
    import numpy as np

    v = np.asarray(values)
    return f"{np.median(v):{fmt}} [{v.min():{fmt}}, {v.max():{fmt}}]"


def table_study(
    out: Path,
    name: str,
    cells: Iterable[Callable[[], dict[str, Any]]],
    markdown: Callable[[list[dict[str, Any]]], str],
    note: Callable[[float], str],
) -> list[dict[str, Any]]:
    """Run each cell (a call that returns one table row), printing its line as it comes; then write
    ``out/<name>.json`` (the rows and the wall time), ``out/<name>.md`` (``note(wall)`` and the table)
    and the table into every page with the block ``name``. The small vehicle studies share this."""
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    start = time.perf_counter()
    for cell in cells:
        rows.append(cell())
        print(markdown(rows[-1:]).splitlines()[-1], flush=True)
    wall = time.perf_counter() - start
    (out / f"{name}.json").write_text(json.dumps({"rows": rows, "wall_s": wall}, indent=1) + "\n")
    (out / f"{name}.md").write_text(note(wall) + markdown(rows))
    pages = write_blocks(name, markdown(rows))
    print(f"wrote {out / f'{name}.md'} and the tables in {[p.name for p in pages]} ({wall:.0f} s)")
    return rows
