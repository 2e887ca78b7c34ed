"""
The mathematics of risk-sensitive REINFORCE, as pure NumPy functions.

Everything here works on a *batch of complete episodes* stored one after the other
(episode 0's steps, then episode 1's, ...) and described by their lengths.
All results are float64, whatever the input dtype.

Notation (Noorani & Baras, CDC 2021):

- reward-to-go ``R_t = sum_{t' >= t} gamma^(t' - t) r_t'`` (within the step's own episode);
- exponential weight ``w_t = beta * exp(beta * R_t)`` (Theorem 1, Eq. 11), the quantity that
  replaces the return (or advantage) in the policy-gradient loss.
"""

from collections.abc import Sequence

import numpy as np

FLOAT32_MAX = float(np.finfo(np.float32).max)


class ExponentialWeightError(FloatingPointError):
    """The exponential weights of a batch cannot be represented in float32 (overflow or total underflow)."""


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


def exponential_weights(returns: np.ndarray, beta: float, rescale: bool = False) -> np.ndarray:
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

    With ``rescale=True`` every weight is divided by the batch's largest ``|w|``: one positive factor per batch,
    so the gradient's direction is unchanged, the largest weight is exactly ``+-1`` and nothing overflows or
    vanishes for any finite ``beta`` and returns (weights smaller than ``1e-308`` times the largest become 0).

    With ``rescale=False`` a weight that is not finite in float32 (the policy's dtype), or a batch whose weights
    all underflow to 0, raises :class:`ExponentialWeightError` naming ``beta`` and ``max |beta * R_t|``.

    :param returns: returns ``R_t`` (reward-to-go or episode returns), any shape
    :param beta: risk parameter (finite)
    :param rescale: divide the weights by the batch's largest ``|w|``
    :return: float64 weights, same shape as ``returns``
    """
    returns = np.asarray(returns, dtype=np.float64)
    if returns.size == 0:
        return returns.copy()
    if not np.all(np.isfinite(returns)):
        raise ExponentialWeightError(f"non-finite returns in the batch (beta={beta}): check the environment's rewards")
    if beta == 0:
        weights = returns.copy()
        if rescale:
            largest = np.max(np.abs(weights))
            if largest > 0:
                weights /= largest
        return weights

    log_abs = log_abs_weights(returns, beta)
    if rescale:
        log_abs = log_abs - np.max(log_abs)
    with np.errstate(over="ignore", under="ignore"):
        weights = np.sign(beta) * np.exp(log_abs)
    if not rescale:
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
