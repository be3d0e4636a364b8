"""Communication graph: weighted undirected adjacency plus pinning gains.

The paper's Assumption 1 (connected undirected graph, at least one agent
pinned to the reference) is what makes ``H = L + B`` positive definite, and
hence what makes the consensus errors meaningful. It is checked here, at
construction, so a bad graph never reaches the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._fields import check_int, check_real, limit, real_array, short


@dataclass(frozen=True, eq=False)
class CommGraph:
    """Adjacency ``a_ij`` (N x N) and pinning gains ``b_i`` (N).

    Raises ``ValueError`` naming the problem if the adjacency is not square,
    finite, non-negative, symmetric with a zero diagonal, if the graph is
    disconnected, or if no agent is pinned.
    """

    adjacency: np.ndarray
    pinning: np.ndarray

    def __post_init__(self) -> None:
        a = np.array(self.adjacency, dtype=float)
        b = np.array(self.pinning, dtype=float).reshape(-1)
        if a.ndim != 2 or a.shape[0] != a.shape[1]:
            raise ValueError(f"CommGraph: adjacency must be a square matrix, got shape {a.shape}")
        n = a.shape[0]
        if n < 1:
            raise ValueError("CommGraph: need at least one agent")
        if not np.all(np.isfinite(a)):
            raise ValueError("CommGraph: adjacency contains non-finite weights")
        if np.any(a < 0):
            i, j = np.argwhere(a < 0)[0]
            raise ValueError(f"CommGraph: negative weight a[{i},{j}] = {a[i, j]}")
        if np.any(np.diag(a) != 0):
            i = int(np.flatnonzero(np.diag(a))[0])
            raise ValueError(f"CommGraph: self-loop a[{i},{i}] = {a[i, i]}; the diagonal must be zero")
        if not np.allclose(a, a.T, rtol=0, atol=1e-12):
            i, j = np.argwhere(~np.isclose(a, a.T, rtol=0, atol=1e-12))[0]
            raise ValueError(
                f"CommGraph: adjacency must be symmetric (undirected graph); "
                f"a[{i},{j}] = {a[i, j]} but a[{j},{i}] = {a[j, i]}"
            )
        if b.shape != (n,):
            raise ValueError(f"CommGraph: pinning must have one gain per agent ({n}), got {b.shape[0]}")
        if not np.all(np.isfinite(b)) or np.any(b < 0):
            raise ValueError(f"CommGraph: pinning gains must be finite and >= 0, got {b.tolist()}")
        if not np.any(b > 0):
            raise ValueError("CommGraph: no agent is pinned to the reference (all b_i = 0)")
        comps = _components(a)
        if len(comps) > 1:
            raise ValueError(f"CommGraph: the graph is disconnected; components (agent indices) {comps}")
        a.setflags(write=False)
        b.setflags(write=False)
        object.__setattr__(self, "adjacency", a)
        object.__setattr__(self, "pinning", b)

    # ------------------------------------------------------------------
    @property
    def n_agents(self) -> int:
        return self.adjacency.shape[0]

    @property
    def degree(self) -> np.ndarray:
        return self.adjacency.sum(axis=1)

    @property
    def laplacian(self) -> np.ndarray:
        return np.diag(self.degree) - self.adjacency

    @property
    def H(self) -> np.ndarray:
        """H = L + B, positive definite under Assumption 1."""
        return self.laplacian + np.diag(self.pinning)

    @property
    def max_degree(self) -> int:
        """Largest number of neighbours (the number of neighbour slots)."""
        return int((self.adjacency > 0).sum(axis=1).max())

    def neighbours(self, i: int) -> np.ndarray:
        return np.flatnonzero(self.adjacency[i] > 0)

    def neighbour_table(self) -> tuple[np.ndarray, np.ndarray]:
        """Padded neighbour indices (-1 = empty slot) and weights, each [N, K]."""
        n, k = self.n_agents, max(self.max_degree, 1)
        idx = -np.ones((n, k), dtype=np.int64)
        w = np.zeros((n, k))
        for i in range(n):
            nbrs = self.neighbours(i)
            idx[i, : len(nbrs)] = nbrs
            w[i, : len(nbrs)] = self.adjacency[i, nbrs]
        return idx, w

    def edges(self) -> list[tuple[int, int, float]]:
        iu = np.argwhere(np.triu(self.adjacency) > 0)
        return [(int(i), int(j), float(self.adjacency[i, j])) for i, j in iu]

    # ------------------------------------------------------------------
    @classmethod
    def from_edges(cls, n: int, edges: list[tuple[int, int]] | list[tuple[int, int, float]], pinning: Any) -> CommGraph:
        """Undirected graph from ``(i, j)`` or ``(i, j, weight)`` edges and a gain vector ``pinning`` (length n)."""
        n = check_int(n, "graph: n_agents", 1, limit("n_agents"))
        a = np.zeros((n, n))
        for k, e in enumerate(edges):
            if not isinstance(e, (list, tuple)) or len(e) not in (2, 3):
                raise ValueError(f"graph.edges[{k}]: an edge is (i, j) or (i, j, weight), got {short(e)}")
            i = check_int(e[0], f"graph.edges[{k}][0] (agent index)", 0, n - 1)
            j = check_int(e[1], f"graph.edges[{k}][1] (agent index)", 0, n - 1)
            w = check_real(e[2], f"graph.edges[{k}][2] (weight)", 0.0) if len(e) == 3 else 1.0
            if i == j:
                raise ValueError(f"graph.edges[{k}] = {short(list(e))} joins agent {i} to itself (no self-loops)")
            a[i, j] = a[j, i] = w
        return cls(a, real_array(pinning, "graph.pinning"))

    @classmethod
    def path(cls, n: int, pinned: Any = (0,)) -> CommGraph:
        return cls.from_edges(n, [(i, i + 1) for i in range(n - 1)], pinned_gains(n, pinned))

    @classmethod
    def ring(cls, n: int, pinned: Any = (0,)) -> CommGraph:
        edges = [(i, (i + 1) % n) for i in range(n)] if n > 2 else [(0, 1)]
        return cls.from_edges(n, edges, pinned_gains(n, pinned))

    @classmethod
    def star(cls, n: int, pinned: Any = (0,)) -> CommGraph:
        return cls.from_edges(n, [(0, i) for i in range(1, n)], pinned_gains(n, pinned))

    @classmethod
    def complete(cls, n: int, pinned: Any = (0,)) -> CommGraph:
        return cls.from_edges(n, [(i, j) for i in range(n) for j in range(i + 1, n)], pinned_gains(n, pinned))

    @classmethod
    def random_connected(cls, n: int, extra_edge_prob: float = 0.2, seed: int = 0, pinned: Any = (0,)) -> CommGraph:
        """A random spanning tree plus each other edge with ``extra_edge_prob``."""
        rng = np.random.default_rng(seed)
        order = rng.permutation(n)
        edges = {tuple(sorted((int(order[k]), int(order[rng.integers(0, k)])))) for k in range(1, n)}
        for i in range(n):
            for j in range(i + 1, n):
                if rng.random() < extra_edge_prob:
                    edges.add((i, j))
        return cls.from_edges(n, sorted(edges), pinned_gains(n, pinned))

    @classmethod
    def preset(cls, name: str, n: int, pinned: Any = (0,), seed: int = 0, extra_edge_prob: float = 0.2) -> CommGraph:
        """A preset by name: path, ring, star, complete or random (connected, from ``seed``)."""
        if not isinstance(name, str) or name not in GRAPH_PRESETS:
            raise ValueError(f"graph: unknown preset {short(name)}; known presets are {sorted(GRAPH_PRESETS)}")
        check_int(n, "graph: n_agents", 1, limit("n_agents"))
        if name == "random":
            check_int(seed, "graph.seed", 0, 2**63 - 1)
            check_real(extra_edge_prob, "graph.extra_edge_prob", 0.0, 1.0)
            return cls.random_connected(n, extra_edge_prob=extra_edge_prob, seed=seed, pinned=pinned)
        return getattr(cls, name)(n, pinned=pinned)

    def to_dict(self) -> dict[str, Any]:
        return {"edges": [list(e) for e in self.edges()], "pinning": self.pinning.tolist()}


GRAPH_PRESETS = ("path", "ring", "star", "complete", "random")


def pinned_gains(n: int, pinned: Any, gain: float = 1.0) -> np.ndarray:
    """Gain vector with ``gain`` at the listed agent indices and 0 elsewhere."""
    b = np.zeros(n)
    items = list(pinned) if isinstance(pinned, (list, tuple, np.ndarray)) else [pinned]
    for i in items:
        b[check_int(i, "graph.pinned (agent index)", 0, n - 1)] = gain
    return b


def _components(a: np.ndarray) -> list[list[int]]:
    n = a.shape[0]
    seen = np.zeros(n, dtype=bool)
    comps = []
    for s in range(n):
        if seen[s]:
            continue
        stack, comp = [s], []
        seen[s] = True
        while stack:
            i = stack.pop()
            comp.append(i)
            for j in np.flatnonzero(a[i] > 0):
                if not seen[j]:
                    seen[j] = True
                    stack.append(int(j))
        comps.append(sorted(comp))
    return comps
