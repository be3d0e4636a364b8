"""Matplotlib rendering: rgb_array frames of the fleet, and the reproduction figures.

Imported lazily (only when something is drawn) so the environments do not
depend on matplotlib.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..scenarios.scenario import Scenario

COLORS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray"]


def pyplot(headless: bool = True) -> Any:
    """matplotlib.pyplot, on the Agg backend unless a window is wanted (imported only when something is drawn;
    without matplotlib, an error that says which extra installs it)."""
    try:
        import matplotlib
    except ModuleNotFoundError as exc:
        if exc.name != "matplotlib":
            raise
        raise ModuleNotFoundError(
            "drawing needs matplotlib, which this install lacks: pip install 'auv-formation-env[plot]' "
            "(or pip install matplotlib)",
            name="matplotlib",
        ) from None

    if headless:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


class FormationRenderer:
    """3-D view of vehicles (with body x-axis), their trails, graph edges and the reference centre."""

    def __init__(self, scenario: Scenario, human: bool = False, size: tuple[int, int] = (480, 480)) -> None:
        self.scenario = scenario
        self.human = human
        plt = pyplot(headless=not human)
        self.plt = plt
        dpi = 80
        self.fig = plt.figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
        self.ax = self.fig.add_subplot(projection="3d")

    def draw(self, eta: np.ndarray, trail: np.ndarray, ref_pose: np.ndarray, t: float) -> np.ndarray:
        from ..physics.dynamics import rotation_matrix

        ax = self.ax
        ax.cla()
        pos = eta[:, :3]
        for i in range(len(pos)):
            c = COLORS[i % len(COLORS)]
            if len(trail) > 1:
                ax.plot(trail[:, i, 0], trail[:, i, 1], trail[:, i, 2], color=c, lw=1, alpha=0.6)
            ax.scatter(*pos[i], color=c, s=30)
            head = rotation_matrix(eta[i, 3:])[:, 0] * 3.0
            ax.plot(*np.stack([pos[i], pos[i] + head], 1), color=c, lw=2)
        for i, j, _ in self.scenario.graph.edges():
            ax.plot(*np.stack([pos[i], pos[j]], 1), color="k", lw=0.8, ls="--")
        ax.scatter(*ref_pose[:3], color="k", marker="x", s=40)
        centre = pos.mean(axis=0)
        span = max(15.0, float(np.ptp(pos, axis=0).max()) * 0.75)
        for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=False):
            setter(c - span, c + span)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.set_title(f"t = {t:.2f} s")
        self.fig.canvas.draw()
        if self.human:
            self.plt.pause(0.001)
        buf = np.asarray(self.fig.canvas.buffer_rgba())
        return np.ascontiguousarray(buf[..., :3])

    def close(self) -> None:
        self.plt.close(self.fig)
