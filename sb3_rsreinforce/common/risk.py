"""
Risk statistics of a set of episode returns, as pure NumPy functions (what RSReinforce logs to TensorBoard).

All take a 1-D array of returns (or log-weights) and return a float; :func:`propose_betas` turns a pilot's samples
into betas.
"""

import math
from typing import Any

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


BETA_TARGETS = (0.1, 0.3, 1.0)
"""``|beta| * scale`` of the proposed betas: mild, moderate and strong (see :func:`propose_betas`)."""


def propose_betas(samples: np.ndarray, targets: tuple[float, ...] = BETA_TARGETS, risk: str = "averse") -> dict[str, Any]:
    """
    Betas for a new env from what beta multiplies there, measured on a risk-neutral pilot run (the samples): the
    advantages (RSPPO's ``exp(beta * A)``), the returns (RSReinforce's ``exp(beta * R)``) or the TD errors (RSDQN's
    LinEx ``exp(beta * u)``). The scale is their standard deviation (ddof=0), and each target ``t`` gives
    ``beta = -t / scale`` (``risk="averse"``) or ``+t / scale`` (``"seeking"``), to two significant figures.

    The weights ``exp(beta * x)`` of two samples one spread apart differ by the factor ``exp(t)``: 1.1 at
    ``t = 0.1`` (nearly risk-neutral), 1.35 at 0.3, 2.7 at 1 (the tail weighs much more than the mean: the criterion
    gives up mean for it). ``largest_exponent`` is ``|beta| * max |x|`` over the pilot, against float32's limit of
    88.7 for ``exp``.

    :param samples: the pilot's advantages, returns or TD errors, at least 2, finite, not all equal
    :param targets: the ``|beta| * scale`` of each proposal, each > 0
    :param risk: ``"averse"`` (beta < 0) or ``"seeking"`` (beta > 0)
    :return: ``scale``, ``largest`` (``max |x|``), ``n_samples`` and ``proposals``: per target, ``target``, ``beta`` and
        ``largest_exponent``
    :raises ValueError: for fewer than 2 samples, a non-finite one, a zero spread, a target <= 0 or another risk
    """
    values = np.asarray(samples, dtype=np.float64).reshape(-1)
    if values.size < 2 or not np.all(np.isfinite(values)):
        raise ValueError(f"samples must be at least 2 finite numbers, got {values.size} (finite: {np.isfinite(values).all()})")
    scale = float(np.std(values))
    if scale == 0:
        raise ValueError(f"samples must not all be equal (all are {values[0]:g}): a pilot with no spread has no scale")
    if not targets or any(not (np.isfinite(t) and t > 0) for t in targets):
        raise ValueError(f"targets must be positive numbers, got {targets}")
    if risk not in ("averse", "seeking"):
        raise ValueError(f"risk must be 'averse' or 'seeking', got {risk!r}")
    sign = -1.0 if risk == "averse" else 1.0
    largest = float(np.max(np.abs(values)))
    proposals = []
    for target in targets:
        beta = sign * float(f"{target / scale:.2g}")
        proposals.append({"target": float(target), "beta": beta, "largest_exponent": abs(beta) * largest})
    return {"scale": scale, "largest": largest, "n_samples": int(values.size), "proposals": proposals}
