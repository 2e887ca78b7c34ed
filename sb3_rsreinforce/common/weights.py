"""
RSReinforce's exponential weights, as pure NumPy functions.

Everything here works on a *batch of complete episodes* stored one after the other
(episode 0's steps, then episode 1's, ...) and described by their lengths.
All results are float64, whatever the input dtype.

Notation (Noorani & Baras, CDC 2021):

- reward-to-go ``R_t = sum_{t' >= t} gamma^(t' - t) r_t'`` (within the step's own episode);
- episode return ``R(tau) = sum_t gamma^t r_t`` (the reward-to-go of the episode's first step);
- exponential weight ``w_t = beta * exp(beta * R_t)`` (Theorem 1, Eq. 11), the quantity that
  replaces the return (or advantage) in the policy-gradient loss, or ``beta * exp(beta * R(tau))`` for every step
  (Eq. 15), the exact gradient of ``E[beta * exp(beta * R(tau))]``.

The loss of a batch is ``-sum_t c_t * d_t * (w_t - b(s_t)) * log pi(a_t | s_t)``: ``c_t`` the loss normalisation
(:func:`loss_coefficients`), ``d_t`` 1 or ``gamma^t`` (Algorithm 1, line 8: the ``gamma_t_weighting`` option), ``b``
a baseline. :func:`step_weights` computes everything but a learned baseline, for the options of a
:class:`~sb3_rsreinforce.common.options.WeightOptions`.
"""

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from sb3_rsreinforce.common.errors import FLOAT32_MAX, ExponentialWeightError
from sb3_rsreinforce.common.options import LOSS_NORMALIZATIONS, WeightOptions


def _check_finite(returns: np.ndarray, beta: float) -> None:
    """:raises ExponentialWeightError: a return of the batch is not finite (the env's rewards are)"""
    if not np.all(np.isfinite(returns)):
        raise ExponentialWeightError(f"non-finite returns in the batch (beta={beta}): check the environment's rewards")


def _check_lengths(n_steps: int, episode_lengths: Sequence[int] | np.ndarray) -> np.ndarray:
    lengths = np.asarray(episode_lengths, dtype=np.int64)
    if lengths.ndim != 1 or np.any(lengths < 1):
        raise ValueError(f"episode_lengths must be a 1-D sequence of positive integers, got {episode_lengths!r}")
    if int(lengths.sum()) != n_steps:
        raise ValueError(f"episode_lengths sum to {int(lengths.sum())} but there are {n_steps} rewards")
    return lengths


def reward_to_go(rewards: np.ndarray, episode_lengths: Sequence[int] | np.ndarray, gamma: float) -> np.ndarray:
    """
    Discounted reward-to-go of every step of a batch of complete episodes.

    ``R_t = r_t + gamma * R_{t+1}`` inside an episode, and ``R_T = r_T`` at its last step:
    nothing is bootstrapped past an episode's end, whether it terminated or was truncated.

    :param rewards: the rewards of all steps, episodes stored one after the other, shape ``(n_steps,)``
    :param episode_lengths: the length of each episode, in storage order; they must sum to ``n_steps``
    :param gamma: discount factor in [0, 1]
    :return: the reward-to-go of each step, float64, shape ``(n_steps,)``
    """
    rewards = np.asarray(rewards, dtype=np.float64).reshape(-1)
    lengths = _check_lengths(len(rewards), episode_lengths)
    returns = np.empty_like(rewards)
    ends = np.cumsum(lengths)
    for start, end in zip(ends - lengths, ends, strict=True):
        running = 0.0
        for t in range(end - 1, start - 1, -1):
            running = rewards[t] + gamma * running
            returns[t] = running
    return returns


def log_abs_weights(returns: np.ndarray, beta: float) -> np.ndarray:
    """
    ``log |beta * exp(beta * R)| = beta * R + log |beta|``, the weights' magnitudes in log space.

    :param returns: returns ``R``, any shape
    :param beta: risk parameter, non-zero
    :return: float64 array of the same shape
    """
    if beta == 0:
        raise ValueError("log_abs_weights needs beta != 0 (at beta == 0 the weight is the return itself)")
    return beta * np.asarray(returns, dtype=np.float64) + np.log(abs(beta))


def weight_log_scale(returns: np.ndarray, beta: float) -> float:
    """
    ``log max |w|`` over a batch, computed without forming the weights (0.0 when every weight is 0).

    :param returns: returns ``R``, any shape, non-empty
    :param beta: risk parameter
    """
    if beta == 0:
        largest = float(np.max(np.abs(returns)))
        return float(np.log(largest)) if largest > 0 else 0.0
    return float(np.max(log_abs_weights(returns, beta)))


def log_abs_expm1(x: np.ndarray) -> np.ndarray:
    """``log |exp(x) - 1|`` without overflow or cancellation (``-inf`` at 0), float64."""
    x = np.asarray(x, dtype=np.float64)
    with np.errstate(divide="ignore"):
        below_one = np.log(-np.expm1(-np.abs(x)))  # log(1 - exp(-|x|)): log |expm1(x)| for x < 0
    return np.where(x > 0, x + below_one, below_one)


def centred_weights(returns: np.ndarray, beta: float, baseline: float) -> tuple[np.ndarray, float]:
    """
    The weights less a constant baseline, divided by their largest magnitude: ``(w - b) / max |w - b|`` with
    ``w = beta * exp(beta * R)`` (``w = R`` at ``beta == 0``), in log space, so that neither ``w`` nor ``b`` in the
    weights' units overflows. One positive factor per batch: the gradient's direction is that of ``w - b``. At the
    centring baseline ``b = beta`` it is ``beta * expm1(beta * R)``, exact even where ``exp(beta * R)`` is near 1.

    :param returns: returns ``R``, non-empty
    :param beta: risk parameter
    :param baseline: the constant ``b``
    :return: the rescaled centred weights, in ``[-1, 1]``, and ``log max |w - b|`` (0.0 when every one is 0)
    :raises ExponentialWeightError: a return that is not finite
    """
    returns = np.asarray(returns, dtype=np.float64)
    _check_finite(returns, beta)
    if beta == 0:
        centred = returns - baseline
        largest = float(np.max(np.abs(centred)))
        return (centred / largest, float(np.log(largest))) if largest > 0 else (centred, 0.0)
    if baseline == beta:  # beta * expm1(beta R): its sign is sign(beta) * sign(beta R)
        signs = np.sign(beta) * np.sign(beta * returns)
        log_abs = np.log(abs(beta)) + log_abs_expm1(beta * returns)
    else:
        log_w = log_abs_weights(returns, beta)
        shift = max(float(np.max(log_w)), float(np.log(abs(baseline))))
        with np.errstate(under="ignore", divide="ignore"):
            shifted = np.sign(beta) * np.exp(log_w - shift) - np.sign(baseline) * np.exp(np.log(abs(baseline)) - shift)
            signs, log_abs = np.sign(shifted), shift + np.log(np.abs(shifted))
    if not np.any(np.isfinite(log_abs)):
        return np.zeros_like(returns), 0.0
    log_scale = float(np.max(log_abs))
    with np.errstate(under="ignore"):
        return signs * np.exp(log_abs - log_scale), log_scale


def exponential_weights(returns: np.ndarray, beta: float, rescale_weights: bool = False) -> np.ndarray:
    """
    The exponential transform of the returns that replaces the advantage.

    - ``beta != 0``: ``w = beta * exp(beta * R)``, computed as ``sign(beta) * exp(beta * R + log|beta|)``
      in float64.
    - ``beta == 0``: ``w = R`` (risk-neutral REINFORCE). ``beta * exp(beta * R)`` is identically 0 at
      ``beta == 0``, so the criterion itself degenerates. Divide it by ``beta^2 > 0`` (same maximisers, same
      gradient direction): the per-step weight becomes ``exp(beta * R_t) / beta = 1/beta + (exp(beta * R_t) - 1) / beta``.
      The first term is a constant baseline, whose expected gradient is 0; the second tends to ``R_t`` as
      ``beta -> 0``. So ``w = R`` is the continuous extension at 0, and for small ``beta`` the update is, up to a
      positive scale (which Adam removes), REINFORCE with the constant baseline ``-1/beta``.

    With ``rescale_weights=True`` every weight is divided by the batch's largest ``|w|``: one positive factor per batch,
    so the gradient's direction is unchanged, the largest weight is exactly ``+-1`` and nothing overflows or
    vanishes for any finite ``beta`` and returns (weights smaller than ``1e-308`` times the largest become 0).

    With ``rescale_weights=False`` a weight that is not finite in float32 (the policy's dtype), or a batch whose weights
    all underflow to 0, raises :class:`ExponentialWeightError` naming ``beta`` and ``max |beta * R_t|``.

    :param returns: returns ``R_t`` (reward-to-go or episode returns), any shape
    :param beta: risk parameter (finite)
    :param rescale_weights: divide the weights by the batch's largest ``|w|``
    :return: float64 weights, same shape as ``returns``
    """
    returns = np.asarray(returns, dtype=np.float64)
    if returns.size == 0:
        return returns.copy()
    _check_finite(returns, beta)
    if beta == 0:
        return returns / np.exp(weight_log_scale(returns, beta)) if rescale_weights else returns.copy()

    log_abs = log_abs_weights(returns, beta)
    if rescale_weights:
        log_abs = log_abs - weight_log_scale(returns, beta)
    with np.errstate(over="ignore", under="ignore"):
        weights = np.sign(beta) * np.exp(log_abs)
    if not rescale_weights:
        largest = np.max(np.abs(weights))
        if not np.isfinite(largest) or largest > FLOAT32_MAX or np.float32(largest) == 0:
            what = "overflow" if not (np.isfinite(largest) and largest <= FLOAT32_MAX) else "underflow to 0"
            raise ExponentialWeightError(
                f"the exponential weights beta * exp(beta * R_t) {what} (beta={beta}, "
                f"max |beta * R_t| = {np.max(np.abs(beta * returns)):.6g}; float32 holds exp(x) only for "
                f"-103 < x < 88.7). Pass rescale_weights=True, which divides each batch's weights by their largest "
                f"magnitude, or use a smaller |beta|."
            )
    return weights


def episode_start_indices(episode_lengths: Sequence[int] | np.ndarray) -> np.ndarray:
    """:return: the index of each episode's first step in the flat batch"""
    lengths = np.asarray(episode_lengths, dtype=np.int64)
    return np.cumsum(lengths) - lengths


def step_index(episode_lengths: Sequence[int] | np.ndarray) -> np.ndarray:
    """:return: ``t``, the position of every step inside its own episode (0 at each episode's start)"""
    lengths = np.asarray(episode_lengths, dtype=np.int64)
    return np.arange(int(lengths.sum())) - np.repeat(episode_start_indices(lengths), lengths)


def episode_returns(rewards: np.ndarray, episode_lengths: Sequence[int] | np.ndarray, gamma: float) -> np.ndarray:
    """
    :return: for every step, the discounted return ``R(tau) = sum_t gamma^t r_t`` of its whole episode
    """
    lengths = _check_lengths(len(np.asarray(rewards).reshape(-1)), episode_lengths)
    return np.repeat(reward_to_go(rewards, lengths, gamma)[episode_start_indices(lengths)], lengths)


def loss_coefficients(episode_lengths: Sequence[int] | np.ndarray, loss_normalization: str = "step") -> np.ndarray:
    """
    The factor ``c_t`` of each step's term in the loss ``-sum_t c_t * weight_t * log pi(a_t | s_t)``.

    - ``"step"``: ``c_t = 1 / N``, the mean over all ``N`` steps of the batch (long episodes weigh more);
    - ``"episode"``: ``c_t = 1 / (E * T_e)``, the mean over each episode's ``T_e`` steps, averaged over the ``E``
      episodes (every episode weighs the same, as in the authors' code).

    :param episode_lengths: the batch's episode lengths
    :param loss_normalization: ``"step"`` or ``"episode"``
    :return: float64 array, one per step, summing to 1
    """
    lengths = np.asarray(episode_lengths, dtype=np.int64)
    if loss_normalization == "step":
        return np.full(int(lengths.sum()), 1.0 / lengths.sum())
    if loss_normalization == "episode":
        return np.repeat(1.0 / (len(lengths) * lengths), lengths)
    raise ValueError(f"loss_normalization must be one of {LOSS_NORMALIZATIONS}, got {loss_normalization!r}")


class StepWeights(NamedTuple):
    """Everything a batch's loss needs per step, but a learned baseline."""

    returns: np.ndarray
    """The return inside the exponential: ``R_t`` (``"reward_to_go"``) or ``R(tau)`` (``"episode"``)."""
    weights: np.ndarray
    """``w_t`` minus the constant baseline, divided by ``exp(log_scale)``."""
    gamma_t_factors: np.ndarray
    """``d_t``: ``gamma^t`` with ``gamma_t_weighting``, else 1."""
    loss_coefficients: np.ndarray
    """The loss normalisation ``c_t``."""
    log_scale: float
    """``log`` of the positive factor the weights were divided by (0.0 without rescaling)."""


def step_weights(
    rewards: np.ndarray,
    episode_lengths: Sequence[int] | np.ndarray,
    gamma: float,
    beta: float,
    options: WeightOptions | None = None,
) -> StepWeights:
    """
    The per-step weights of a batch of complete episodes.

    ``weights = (w_t - baseline) / exp(log_scale)`` with ``w_t = beta * exp(beta * R)`` (``R = R_t`` for the
    paper's reward-to-go estimator, Eq. 11; ``R = R(tau)`` for the whole-episode estimator, Eq. 15) or ``w_t = R``
    at ``beta == 0``. With ``rescale_weights``, ``exp(log_scale)`` is the batch's largest ``|w_t - baseline|``
    (:func:`centred_weights`): the weights less a constant baseline, divided by one positive factor, so every weight
    is in ``[-1, 1]`` and neither ``w_t`` nor the baseline overflows, however large ``|beta * R|``.

    :param rewards: rewards of the batch's steps, episodes one after the other
    :param episode_lengths: the episodes' lengths
    :param gamma: discount factor
    :param beta: risk parameter
    :param options: the estimator, constant baseline, ``gamma_t_weighting``, loss normalisation and rescaling
        (default: ``WeightOptions()``); a learned baseline is ignored here
    """
    options = WeightOptions() if options is None else options
    lengths = _check_lengths(len(np.asarray(rewards).reshape(-1)), episode_lengths)
    if options.estimator == "reward_to_go":  # Eq. 11
        returns = reward_to_go(rewards, lengths, gamma)
    else:  # Eq. 15
        returns = episode_returns(rewards, lengths, gamma)
    baseline = options.constant_baseline(beta)
    if options.rescale_weights and baseline != 0 and len(returns):  # (w - b) / max |w - b|, in log space
        weights, log_scale = centred_weights(returns, beta, baseline)
    else:
        weights = exponential_weights(returns, beta, rescale_weights=options.rescale_weights)
        log_scale = weight_log_scale(returns, beta) if options.rescale_weights and len(returns) else 0.0
        if baseline != 0:
            weights = weights - baseline
    ones = np.ones(len(returns))
    gamma_t_factors = gamma ** step_index(lengths).astype(np.float64) if options.gamma_t_weighting else ones
    return StepWeights(returns, weights, gamma_t_factors, loss_coefficients(lengths, options.loss_normalization), log_scale)
