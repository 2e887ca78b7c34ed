"""
Risk statistics of a set of episode returns, as pure NumPy functions (what RSReinforce logs to TensorBoard).

All take a 1-D array of returns (or log-weights) and return a float.
"""

import math

import numpy as np


def _tail_size(n: int, alpha: float) -> int:
    """``k = max(1, ceil(alpha * n))``: how many of ``n`` sorted returns make the worst ``alpha``-fraction."""
    if not 0 < alpha <= 1:
        raise ValueError(f"alpha must be in (0, 1], got {alpha}")
    return max(1, math.ceil(alpha * n - 1e-9))


def value_at_risk(returns: np.ndarray, alpha: float = 0.1) -> float:
    """
    Value at risk: the ``alpha``-quantile of the returns from below, by the same small-sample rule as :func:`cvar`:
    the largest of the ``k = max(1, ceil(alpha * n))`` lowest returns (so CVaR <= VaR, and CVaR is their mean).

    :param returns: episode returns, non-empty
    :param alpha: tail fraction in (0, 1]
    """
    returns = np.sort(np.asarray(returns, dtype=np.float64).reshape(-1))
    if returns.size == 0:
        raise ValueError("value_at_risk needs at least one return")
    return float(returns[_tail_size(returns.size, alpha) - 1])


def cvar(returns: np.ndarray, alpha: float = 0.1) -> float:
    """
    Conditional value at risk: the mean of the worst ``alpha``-fraction of the returns.

    Rule for small samples: the ``k = max(1, ceil(alpha * n))`` lowest returns are averaged (so with fewer than
    ``1 / alpha`` returns, CVaR is the minimum; with ``n = 100`` and ``alpha = 0.1``, the mean of the 10 lowest).

    :param returns: episode returns, non-empty
    :param alpha: tail fraction in (0, 1]
    """
    returns = np.sort(np.asarray(returns, dtype=np.float64).reshape(-1))
    if returns.size == 0:
        raise ValueError("cvar needs at least one return")
    return float(np.mean(returns[: _tail_size(returns.size, alpha)]))


def logsumexp(values: np.ndarray) -> float:
    """``log(sum(exp(values)))`` without overflow."""
    return float(np.logaddexp.reduce(np.asarray(values, dtype=np.float64).reshape(-1)))


def certainty_equivalent(returns: np.ndarray, beta: float, probabilities: np.ndarray | None = None) -> float:
    """
    ``(1/beta) * log(mean(exp(beta * R_i)))``, the sure return worth as much as the sample under the exponential
    criterion, computed with logsumexp (so any beta and returns are fine); the mean at ``beta == 0`` (its limit).
    With ``probabilities``, the certainty equivalent of that distribution, ``(1/beta) log sum_i p_i exp(beta R_i)``
    (one backup of the entropic criterion's recursion).

    :param returns: episode returns (or outcomes), non-empty
    :param beta: risk parameter
    :param probabilities: the outcomes' probabilities, summing to 1 (default: equal)
    """
    returns = np.asarray(returns, dtype=np.float64).reshape(-1)
    if returns.size == 0:
        raise ValueError("certainty_equivalent needs at least one return")
    if probabilities is None:
        if beta == 0:
            return float(np.mean(returns))
        return (logsumexp(beta * returns) - math.log(returns.size)) / beta
    weights = np.asarray(probabilities, dtype=np.float64).reshape(-1)
    if weights.shape != returns.shape:
        raise ValueError(f"probabilities must match returns: shapes {weights.shape} and {returns.shape}")
    returns, weights = returns[weights > 0], weights[weights > 0]
    if beta == 0:
        return float(weights @ returns)
    return logsumexp(beta * returns + np.log(weights)) / beta


def kish_ess(log_weights: np.ndarray) -> float:
    """
    Kish effective sample size ``(sum w)^2 / sum w^2`` of positive weights ``w = exp(log_weights)``, computed from
    their logarithms: between 1 (one weight dominates) and ``n`` (all equal).

    :param log_weights: ``log w_i``, non-empty
    """
    log_weights = np.asarray(log_weights, dtype=np.float64).reshape(-1)
    if log_weights.size == 0:
        raise ValueError("kish_ess needs at least one weight")
    return math.exp(2 * logsumexp(log_weights) - logsumexp(2 * log_weights))


def return_statistics(returns: np.ndarray, beta: float, alpha: float = 0.1) -> dict[str, float]:
    """
    :param returns: episode returns, non-empty
    :param beta: risk parameter of the certainty equivalent
    :param alpha: tail fraction of the CVaR
    :return: ``mean``, ``std`` (population, ddof=0), ``min``, ``cvar`` and ``certainty_equiv``
    """
    returns = np.asarray(returns, dtype=np.float64).reshape(-1)
    return {
        "mean": float(np.mean(returns)),
        "std": float(np.std(returns)),
        "min": float(np.min(returns)),
        "cvar": cvar(returns, alpha),
        "certainty_equiv": certainty_equivalent(returns, beta),
    }
