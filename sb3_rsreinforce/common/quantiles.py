"""
The certainty equivalent of a quantile critic's return distribution, as a pure torch function, and the levels its
quantiles stand for (QR-DQN's and TQC's: the midpoints ``(i + 1/2) / N``).

A quantile critic holds N values ``theta_i`` of equal weight ``1/N``, each fitted (by quantile regression) to the
return's quantile at level ``tau_i = (i + 1/2) / N``. Read as the uniform mixture of its N atoms, the critic's
certainty equivalent is

    CE_beta(theta) = (1/beta) log( (1/N) sum_i exp(beta theta_i) )        (the mean at beta = 0),

computed in log space (every exponent at most 0), so no exponential of a raw return is ever formed. With
``gamma = 1`` the certainty equivalent has the tower property, ``CE(r + Z') = (1/beta) log E_s'[exp(beta (r + CE(Z' | s')))]``,
so acting (and choosing the target's next action) by ``CE_beta`` of the quantiles backs up the entropic Bellman
optimality operator, while the quantiles themselves are fitted by the bounded quantile loss.

Its limit is the tail: the lowest atom stands for level ``1/(2N)``, so at ``beta < 0`` the mixture does not see the
return's distribution below that level, and the error grows with ``|beta|`` (the exponential weighs the lowest atoms
most) and shrinks with N. :func:`gaussian_quantile_bias` gives it for a Gaussian return, in closed form.

A second limit is the loss: QR-DQN's and TQC's quantile Huber loss (``kappa = 1``, in reward units) is a quantile
regression only far from the law's mass; within ``kappa`` of it the atoms are pulled toward the mean
(:func:`huber_quantile_fixed_point`), so a return whose spread is a few reward units or less is seen narrower than it
is, and the certainty equivalent errs toward the mean.
"""

import numpy as np
import torch as th


def quantile_levels(n_quantiles: int) -> np.ndarray:
    """
    :param n_quantiles: N, the critic's number of quantiles
    :return: the levels ``(i + 1/2) / N``, ``i = 0 .. N-1``, that QR-DQN's and TQC's quantile losses fit
    :raises ValueError: if ``n_quantiles < 1``
    """
    if isinstance(n_quantiles, bool) or not isinstance(n_quantiles, int | np.integer) or n_quantiles < 1:
        raise ValueError(f"n_quantiles must be an int >= 1, got {n_quantiles!r}")
    return (np.arange(n_quantiles, dtype=np.float64) + 0.5) / n_quantiles


def quantile_certainty_equivalent(quantiles: th.Tensor, beta: float, dim: int = -1) -> th.Tensor:
    """
    ``(1/beta) log mean_i exp(beta theta_i)`` along ``dim`` (the mean at ``beta == 0``), computed as
    ``(m + log1p(mean_i expm1(beta theta_i - m))) / beta`` with ``m = max_i beta theta_i``: every exponent is at most 0
    (no overflow, as ``logsumexp``), and at small ``|beta|`` nothing cancels (``logsumexp(beta theta) - log N`` would
    lose the spread's term, ``beta Var / 2``, to float32's rounding of ``log N``).

    :param quantiles: the quantiles ``theta``, any shape; ``dim`` holds the N atoms
    :param beta: the risk parameter
    :param dim: the quantiles' dimension
    :return: the certainty equivalent, ``quantiles``' shape without ``dim``; between the atoms' min and max
    """
    if beta == 0:
        return quantiles.mean(dim=dim)
    exponents = beta * quantiles
    top = exponents.amax(dim=dim, keepdim=True)
    return (top.squeeze(dim) + th.log1p(th.expm1(exponents - top).mean(dim=dim))) / beta


def gaussian_quantile_bias(n_quantiles: int, beta: float, sigma: float = 1.0) -> float:
    """
    How far :func:`quantile_certainty_equivalent` of a Gaussian return's exact quantiles (at :func:`quantile_levels`)
    lies from the return's certainty equivalent, ``mu + beta sigma^2 / 2``: the error of N atoms alone, with the
    quantiles learnt exactly. It does not depend on ``mu``; it is ``-beta sigma^2 / 2`` at N = 1 and tends to 0 as N
    grows.

    :param n_quantiles: N
    :param beta: the risk parameter
    :param sigma: the return's standard deviation
    :return: ``CE_beta(quantiles) - (mu + beta sigma^2 / 2)``, in the return's units
    """
    atoms = sigma * th.special.ndtri(th.as_tensor(quantile_levels(n_quantiles), dtype=th.float64))
    return float(quantile_certainty_equivalent(atoms, beta)) - beta * sigma**2 / 2


def huber_quantile_fixed_point(
    values: np.ndarray, probabilities: np.ndarray, n_quantiles: int, kappa: float = 1.0
) -> np.ndarray:
    """
    Where QR-DQN's and TQC's quantile Huber loss (sb3-contrib's ``quantile_huber_loss``, ``kappa = 1``) puts its N
    atoms for a discrete law: for each level ``tau``, the ``theta`` at which the expected gradient
    ``E[|tau - 1{y < theta}| clip(y - theta, -kappa, kappa)]`` is 0. Within ``kappa`` of its neighbours' mass an atom
    is pulled toward the mean (an expectile, not a quantile); it is the law's quantile only where no mass lies within
    ``kappa`` of it. So a certainty equivalent of the atoms sees a law narrower than the return's, where the return's
    spread is a few ``kappa`` (reward units) or less.

    :param values: the law's outcomes
    :param probabilities: their probabilities (summing to 1)
    :param n_quantiles: N (the levels of :func:`quantile_levels`)
    :param kappa: the Huber loss's threshold
    :return: the N atoms, increasing
    """
    y = np.asarray(values, dtype=np.float64)[None, :]
    p = np.asarray(probabilities, dtype=np.float64)[None, :]
    tau = quantile_levels(n_quantiles)[:, None]
    low, high = np.full(tau.shape, y.min()), np.full(tau.shape, y.max())
    for _ in range(100):  # the expected gradient decreases in theta: bisection, every level at once
        theta = (low + high) / 2
        pull = np.sum(p * np.abs(tau - (y < theta)) * np.clip(y - theta, -kappa, kappa), axis=1, keepdims=True)
        low, high = np.where(pull > 0, theta, low), np.where(pull > 0, high, theta)
    return ((low + high) / 2).ravel()
