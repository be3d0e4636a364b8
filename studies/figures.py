"""Figures of the paper's Section IV (Figs. 3-12) and of the chattering sweep."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from auv_formation_env.envs.render import COLORS

from .reporting import pyplot

AXES = {
    "consensus_position": (("e1_x [m]", "e1_y [m]", "e1_z [m]"), "e1", slice(0, 3)),
    "consensus_attitude": (("e1_phi [rad]", "e1_theta [rad]", "e1_psi [rad]"), "e1", slice(3, 6)),
    "control_translational": (("X [N]", "Y [N]", "Z [N]"), "tau", slice(0, 3)),
    "control_rotational": (("K [N m]", "M [N m]", "N [N m]"), "tau", slice(3, 6)),
}


def trajectory_figure(
    ep: Any,
    scenario: Any,
    title: str,
    path: Path,
    instants: tuple[float, ...] = (0, 4, 8, 12, 16, 20),
    links: bool = False,
    equal_axes: bool = False,
) -> None:
    """3-D paths of the vehicles and the reference centre, with the formation drawn at several instants.

    ``links`` draws the formation along the communication graph's edges (else as
    the closed polygon of the agents in index order, as the paper's Figs. 3 and 8).
    """
    plt = pyplot()
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    eta = ep.eta  # [T+1, N, 6], eta[0] initial
    times = np.concatenate([[0.0], ep.t])
    n = eta.shape[1]
    for i in range(n):
        ax.plot(eta[:, i, 0], eta[:, i, 1], eta[:, i, 2], color=COLORS[i % len(COLORS)], lw=1.2, label=f"AUV {i + 1}")
    ref = scenario.trajectory(times)[0]
    ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], "k--", lw=1, label="reference (centre)")
    if equal_axes:
        # one scale on all axes, so a flat path looks flat and a shape keeps its proportions
        pts = eta[:, :, :3].reshape(-1, 3)
        centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        half = 0.5 * float(np.max(pts.max(axis=0) - pts.min(axis=0)))
        for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
            setter(c - half, c + half)
    if links:  # the formation at each instant, drawn along the communication links
        pairs = [(i, j) for i, j, _ in scenario.graph.edges()]
    else:  # or as the closed polygon of the agents in order (the paper's square)
        pairs = [(i, (i + 1) % n) for i in range(n)]
    for tk in instants:
        k = int(np.argmin(np.abs(times - tk)))
        for i, j in pairs:
            seg = eta[k, [i, j], :3]
            ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color="0.4", lw=0.7)
        ax.scatter(eta[k, :, 0], eta[k, :, 1], eta[k, :, 2], c=[COLORS[i % len(COLORS)] for i in range(n)], s=12)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def signal_figure(ep: Any, kind: str, title: str, path: Path) -> None:
    """Three stacked panels (one per component), one line per AUV."""
    plt = pyplot()
    labels, key, sl = AXES[kind]
    data = getattr(ep, key)[..., sl]
    fig, axs = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    for c in range(3):
        for i in range(data.shape[1]):
            axs[c].plot(ep.t, data[:, i, c], color=COLORS[i % len(COLORS)], lw=0.9, label=f"AUV {i + 1}")
        axs[c].set_ylabel(labels[c])
        axs[c].grid(alpha=0.3)
    axs[0].legend(ncol=4, fontsize=8, loc="upper right")
    axs[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def chattering_map(
    phis: list[float], hs: list[float], smc_tv: np.ndarray, bio_tv: np.ndarray, lam_max: float, beta0: float, path: Path
) -> None:
    """Heat map of log10 total variation per second of the force (SMC over phi x h; bioinspired over h)."""
    plt = pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4.2), gridspec_kw={"width_ratios": [len(phis), 1.6]})
    vmin = np.log10(max(min(np.nanmin(smc_tv), np.nanmin(bio_tv)), 1e-3))
    vmax = np.log10(np.nanmax(smc_tv))
    im = ax.imshow(np.log10(smc_tv), origin="lower", aspect="auto", vmin=vmin, vmax=vmax, cmap="magma")
    ax.set_xticks(range(len(phis)), [f"{p:g}" for p in phis])
    ax.set_yticks(range(len(hs)), [f"{h * 1000:g}" for h in hs])
    ax.set_xlabel("SMC boundary layer phi")
    ax.set_ylabel("control period h [ms]")
    ax.set_title("Conventional SMC")
    for r in range(len(hs)):
        for c in range(len(phis)):
            chatter = hs[r] * beta0 * lam_max / phis[c] > 2
            ax.text(
                c,
                r,
                f"{smc_tv[r, c]:.0f}" + ("*" if chatter else ""),
                ha="center",
                va="center",
                color="w" if np.log10(smc_tv[r, c]) < (vmin + vmax) / 2 else "k",
                fontsize=8,
            )
    bx.imshow(np.log10(bio_tv)[:, None], origin="lower", aspect="auto", vmin=vmin, vmax=vmax, cmap="magma")
    bx.set_xticks([0], ["shunting"])
    bx.set_yticks(range(len(hs)), [f"{h * 1000:g}" for h in hs])
    bx.set_title("Bioinspired")
    for r in range(len(hs)):
        bx.text(0, r, f"{bio_tv[r]:.0f}", ha="center", va="center", color="w", fontsize=8)
    fig.colorbar(im, ax=[ax, bx], label="log10 TV of force per second [N/s], t in [10, 20] s")
    fig.suptitle("Chattering map (* : h beta0 lambda_max(H) / phi > 2)", fontsize=10)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
