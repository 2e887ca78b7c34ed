"""Summaries over seeds: the interquartile mean (IQM) with its 95% bootstrap interval (SciPy), as in rliable."""

from collections.abc import Sequence

import numpy as np


def iqm(values: np.ndarray, axis: int = -1) -> np.ndarray:
    """Interquartile mean: the mean of the middle 50%."""
    from scipy import stats  # the zoo extra: not needed by ``import sb3_rsreinforce``

    return stats.trim_mean(values, 0.25, axis=axis)


def iqm_with_interval(values: Sequence[float | int | None], seed: int = 0) -> dict[str, float]:
    """IQM over seeds, and its 95% bootstrap interval over seeds (percentile method, 2000 resamples)."""
    from scipy import stats

    array = np.asarray(values, dtype=np.float64)
    point = float(iqm(array))
    if len(array) < 2 or np.all(array == array[0]):
        return {"iqm": point, "ci_low": point, "ci_high": point}
    result = stats.bootstrap(
        (array,), iqm, n_resamples=2000, confidence_level=0.95, method="percentile", rng=np.random.default_rng(seed)
    )
    return {"iqm": point, "ci_low": float(result.confidence_interval.low), "ci_high": float(result.confidence_interval.high)}
