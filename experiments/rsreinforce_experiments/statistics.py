"""Summaries over seeds for every study: the library's IQM with 95% bootstrap intervals, smoothing, thresholds."""

import numpy as np

from sb3_rsreinforce.common.statistics import iqm, iqm_with_interval

__all__ = ["bootstrap_band", "episodes_to_threshold", "interval_cell", "iqm", "iqm_with_interval", "moving_average"]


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


def bootstrap_band(curves: np.ndarray, seed: int = 0, resamples: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    """95% percentile-bootstrap band of the mean curve over seeds (rows)."""
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(curves), size=(resamples, len(curves)))
    means = curves[picks].mean(axis=1)
    return np.percentile(means, 2.5, axis=0), np.percentile(means, 97.5, axis=0)


def interval_cell(metric: dict[str, float], digits: int) -> str:
    """
    :func:`iqm_with_interval`'s result as a table cell, ``IQM [low, high]``, with a no-break space inside the
    interval: a narrow cell wraps before it, as "value / [low, high]", never inside it.
    """
    return f"{metric['iqm']:.{digits}f} [{metric['ci_low']:.{digits}f},\u00a0{metric['ci_high']:.{digits}f}]"
