"""The statistics every multi-seed study reports: the interquartile mean, percentile-bootstrap intervals,
and the probability of improvement (rliable's aggregate measures, Agarwal et al., NeurIPS 2021)."""

from __future__ import annotations

import numpy as np
from scipy import stats


def iqm(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """Interquartile mean: the mean of the middle 50 % (scipy's 25 %-trimmed mean)."""
    return stats.trim_mean(x, 0.25, axis=axis)


def iqm_ci(x: np.ndarray, reps: int, seed: int = 0) -> tuple[float, float, float]:
    """IQM of the runs ``x`` and its 95 % percentile-bootstrap interval over runs."""
    x = np.asarray(x, dtype=float)
    if np.allclose(x, x[0]):
        return float(x[0]), float(x[0]), float(x[0])
    res = stats.bootstrap(
        (x,), iqm, n_resamples=reps, confidence_level=0.95, method="percentile", rng=np.random.default_rng(seed)
    )
    return float(iqm(x)), float(res.confidence_interval.low), float(res.confidence_interval.high)


def probability_of_improvement(a: np.ndarray, b: np.ndarray, reps: int, seed: int = 0) -> tuple[float, float, float]:
    """P(a run of ``a`` has a lower RMS than one of ``b``) (ties count half), with its bootstrap interval."""

    def p(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
        d = x[..., :, None] - y[..., None, :]
        return ((d < 0).astype(float) + 0.5 * (d == 0)).mean(axis=(-1, -2))

    a, b = np.asarray(a, float), np.asarray(b, float)
    res = stats.bootstrap(
        (a, b), p, n_resamples=reps, confidence_level=0.95, method="percentile", rng=np.random.default_rng(seed)
    )
    return float(p(a, b)), float(res.confidence_interval.low), float(res.confidence_interval.high)


def two_way_bootstrap(
    values: np.ndarray, statistic: object, reps: int = 2000, seed: int = 0, with_tasks: bool = False
) -> tuple[float, float, float]:
    """``statistic`` of a [seeds, tasks] matrix and its 95 % percentile interval when both the training
    seeds and the tasks are resampled (with replacement, independently): a benchmark's result varies with
    the tasks drawn as much as with the seeds. A deterministic controller is one row (its tasks resampled).
    ``with_tasks``: ``statistic(matrix, tasks)`` also gets the resample's task indices (a per-task reference
    moves with its task)."""
    v = np.asarray(values, dtype=float)
    if v.ndim != 2 or v.size == 0:
        raise ValueError(f"two_way_bootstrap: expected a [seeds, tasks] matrix, got shape {v.shape}")
    rng = np.random.default_rng(seed)
    s, t = v.shape

    def stat(m: np.ndarray, cols: np.ndarray) -> float:
        return statistic(m, cols) if with_tasks else statistic(m)  # type: ignore[operator]

    point = float(stat(v, np.arange(t)))
    out = np.empty(reps)
    for k in range(reps):
        rows = rng.integers(0, s, s)
        cols = rng.integers(0, t, t)
        out[k] = stat(v[np.ix_(rows, cols)], cols)
    finite = out[np.isfinite(out)]
    if len(finite) < reps:  # some resamples are infinite (lost vehicles beyond the trimmed quarter)
        hi = float("inf")
        lo = float(np.percentile(finite, 2.5)) if len(finite) else float("inf")
        return point, lo, hi
    return point, float(np.percentile(out, 2.5)), float(np.percentile(out, 97.5))
