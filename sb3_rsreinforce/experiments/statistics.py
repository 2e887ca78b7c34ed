"""Per-run metrics and their summaries over seeds: IQM with 95% bootstrap intervals (SciPy), as in rliable."""

from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy import stats

from sb3_rsreinforce.experiments.paper import THRESHOLD, group_key, group_label


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over the last ``window`` values (fewer at the start), along the last axis."""
    values = np.asarray(values, dtype=np.float64)
    cumulative = np.cumsum(values, axis=-1)
    shifted = np.concatenate([np.zeros((*values.shape[:-1], window)), cumulative[..., :-window]], axis=-1)
    counts = np.minimum(np.arange(1, values.shape[-1] + 1), window)
    return (cumulative - shifted[..., : values.shape[-1]]) / counts


def episodes_to_threshold(returns: np.ndarray, threshold: float, window: int = 100) -> int | None:
    """:return: the first episode (1-based) at which the mean of the last ``window`` returns reaches ``threshold``"""
    returns = np.asarray(returns, dtype=np.float64)
    if len(returns) < window:
        return None
    means = np.convolve(returns, np.ones(window) / window, mode="valid")
    reached = np.flatnonzero(means >= threshold)
    return int(reached[0]) + window if len(reached) else None


def iqm(values: np.ndarray, axis: int = -1) -> np.ndarray:
    """Interquartile mean: the mean of the middle 50%."""
    return stats.trim_mean(values, 0.25, axis=axis)


def iqm_with_interval(values: Sequence[float | int | None], seed: int = 0) -> dict[str, float]:
    """IQM over seeds, and its 95% bootstrap interval over seeds (percentile method, 2000 resamples)."""
    array = np.asarray(values, dtype=np.float64)
    point = float(iqm(array))
    if len(array) < 2 or np.all(array == array[0]):
        return {"iqm": point, "ci_low": point, "ci_high": point}
    result = stats.bootstrap(
        (array,), iqm, n_resamples=2000, confidence_level=0.95, method="percentile", rng=np.random.default_rng(seed)
    )
    return {"iqm": point, "ci_low": float(result.confidence_interval.low), "ci_high": float(result.confidence_interval.high)}


def run_metrics(returns: np.ndarray, threshold: float) -> dict[str, float | int | None]:
    """Per-run metrics: mean over all episodes, mean and within-run std of the last 200, episodes to threshold."""
    returns = np.asarray(returns, dtype=np.float64)
    last = returns[-200:]
    return {
        "mean": float(np.mean(returns)),
        "last200_mean": float(np.mean(last)),
        "last200_std": float(np.std(last)),
        "episodes_to_threshold": episodes_to_threshold(returns, threshold),
    }


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """
    Summary of ``results.csv`` rows, per group (``paper.GROUP_COLUMNS``): for each metric of :func:`run_metrics`, the
    IQM over seeds and its 95% bootstrap interval; for the episodes to threshold also the median over seeds and the
    number of seeds that never reach it (for the IQM, those count as the episode budget: a lower bound).
    """
    runs: dict[tuple, dict[int, list[float]]] = {}
    budget: dict[tuple, int] = {}
    for row in rows:
        key = group_key(row)
        runs.setdefault(key, {}).setdefault(int(row["seed"]), []).append(float(row["return"]))
    summary: dict[str, Any] = {}
    for key in sorted(runs):
        env = key[0]
        per_seed = {seed: run_metrics(np.array(values), THRESHOLD[env]) for seed, values in sorted(runs[key].items())}
        budget[key] = max(len(values) for values in runs[key].values())
        reach = [m["episodes_to_threshold"] for m in per_seed.values()]
        censored = [budget[key] if e is None else e for e in reach]
        never = sum(e is None for e in reach)
        median = float(np.median(censored)) if never <= len(reach) / 2 else None
        summary[group_label(*key)] = {
            "env": env,
            "arm": key[1],
            "beta": key[2],
            "loss_normalization": key[3],
            "episodes_per_update": key[4],
            "adam_eps": key[5],
            "seeds": len(per_seed),
            "episodes": budget[key],
            "mean": iqm_with_interval([m["mean"] for m in per_seed.values()]),
            "last200_mean": iqm_with_interval([m["last200_mean"] for m in per_seed.values()]),
            "last200_std": iqm_with_interval([m["last200_std"] for m in per_seed.values()]),
            "episodes_to_threshold": {
                "threshold": THRESHOLD[env],
                "median": median,
                "never": never,
                **iqm_with_interval(censored),
            },
            "per_seed": {str(seed): metrics for seed, metrics in per_seed.items()},
        }
    return summary


def bootstrap_band(curves: np.ndarray, seed: int = 0, resamples: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    """95% percentile-bootstrap band of the mean curve over seeds (rows)."""
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(curves), size=(resamples, len(curves)))
    means = curves[picks].mean(axis=1)
    return np.percentile(means, 2.5, axis=0), np.percentile(means, 97.5, axis=0)
