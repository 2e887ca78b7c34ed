"""
The recursive entropic criterion of every critic, as pure NumPy functions, and the torch losses the critics train with
(:func:`critic_loss`, :func:`proximal_term`, :func:`log_partition_loss`). The tabular reference solvers they are checked
against are in :mod:`~sb3_rsreinforce.common.reference`.

In certainty-equivalent units, the value of a state under a policy is

    V(s) = (1/beta) log E[exp(beta (r + gamma V(s')))]        (over the action and the next state),

a contraction for gamma < 1, and for gamma = 1 on episodic tasks the certainty equivalent of the return,
``(1/beta) log E[exp(beta R)]``. At beta = 0 it is the usual expected value. Nothing here exponentiates a return:
only beta times a TD error (or a sum of TD errors) is exponentiated.

- :func:`linex_loss`: ``(exp(beta u) - 1 - beta u) / beta^2``, ``u = y - V``. Its minimiser over V is the certainty
  equivalent of the target y, and it tends to ``u^2 / 2`` as beta goes to 0.
- :func:`risk_sensitive_advantage`: ``(exp(beta x) - 1) / beta`` of a TD error (or of GAE's sum of them), which
  tends to x as beta goes to 0. Its mean over the action and the next state is 0 at the criterion's value: it is
  an advantage.
- :func:`tilting_weights`: ``exp(beta sum_{k<t} delta_k)``, the factor that the exact policy gradient of V(s_0)
  puts on step t (with ``gamma^t``), from the sums of :func:`td_sums_before`.
"""

import numpy as np
import torch as th

from sb3_rsreinforce.common.errors import FLOAT32_MAX, ExponentialWeightError

LOG_FLOAT32_MAX = float(np.log(FLOAT32_MAX))


def check_exponent(exponent: np.ndarray, beta: float, what: str) -> None:
    """:raises ExponentialWeightError: if ``exp(exponent)`` does not fit in float32"""
    if exponent.size and float(np.max(exponent)) > LOG_FLOAT32_MAX:
        raise ExponentialWeightError(
            f"beta * {what} reaches {float(np.max(exponent)):.4g} (beta = {beta:g}): exp() of it is out of float32's "
            f"range (largest exponent {LOG_FLOAT32_MAX:.1f}). Use a smaller |beta|, or scale the rewards "
            "(VecNormalize)."
        )


def risk_sensitive_advantage(advantages: np.ndarray, beta: float) -> np.ndarray:
    """
    ``(exp(beta x) - 1) / beta`` of TD errors or GAE advantages x, computed with ``expm1`` (x itself at beta = 0).

    :param advantages: the TD errors ``r + gamma V(s') - V(s)``, or their GAE sums, any shape
    :param beta: the risk parameter
    :return: float64, the shape of ``advantages``
    :raises ExponentialWeightError: if ``exp(beta x)`` overflows float32
    """
    x = np.asarray(advantages, dtype=np.float64)
    if beta == 0:
        return x.copy()
    check_exponent(beta * x, beta, "advantage")
    return np.expm1(beta * x) / beta


def linex_loss(errors: np.ndarray, beta: float) -> np.ndarray:
    """
    The LinEx loss ``(exp(beta u) - 1 - beta u) / beta^2`` of the errors ``u = y - V`` (``u^2 / 2`` at beta = 0).

    :param errors: ``y - V``, any shape
    :param beta: the risk parameter
    :return: float64, the shape of ``errors``; non-negative
    :raises ExponentialWeightError: if ``exp(beta u)`` overflows float32
    """
    u = np.asarray(errors, dtype=np.float64)
    if beta == 0:
        return u**2 / 2
    check_exponent(beta * u, beta, "critic error")
    return (np.expm1(beta * u) - beta * u) / beta**2


def td_sums_before(
    td_errors: np.ndarray, episode_starts: np.ndarray, carried: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """
    ``sum_{k<t} delta_k`` for every step: the TD errors of its episode before it (0 at an episode's first step).
    With ``gamma = 1`` this is ``R_<t + V(s_t) - V(s_0)``.

    :param td_errors: TD errors of consecutive steps, shape ``(n_steps,)`` or ``(n_steps, n_envs)`` (steps first)
    :param episode_starts: 1 where a step starts an episode, the same shape
    :param carried: each env's sum at the first step, from an earlier rollout of the same episodes (default 0)
    :return: ``(sums, carry)``: the sums before each step (float64, the shape of ``td_errors``), and each env's sum
        after the last step, to carry into the next rollout
    """
    deltas = np.asarray(td_errors, dtype=np.float64)
    starts = np.asarray(episode_starts, dtype=bool)
    running = np.zeros(deltas.shape[1:]) if carried is None else np.asarray(carried, dtype=np.float64).copy()
    sums = np.empty_like(deltas)
    for t in range(len(deltas)):
        running = np.where(starts[t], 0.0, running)
        sums[t] = running
        running = running + deltas[t]
    return sums, running


def tilting_weights(td_sums: np.ndarray, beta: float) -> np.ndarray:
    """
    ``exp(beta * sum_{k<t} delta_k)``, the factor that the exact policy gradient of ``V(s_0)`` puts on step t (with
    ``gamma^t``), from the sums of :func:`td_sums_before`.

    :param td_sums: the sums of earlier TD errors, any shape
    :param beta: the risk parameter
    :return: float64, the shape of ``td_sums``
    :raises ExponentialWeightError: if a weight overflows float32
    """
    exponents = beta * np.asarray(td_sums, dtype=np.float64)
    check_exponent(exponents, beta, "the sum of earlier TD errors")
    return np.exp(exponents)


def critic_loss(
    errors: th.Tensor,
    beta: float,
    max_exponent: float | th.Tensor | None = None,
    factors: th.Tensor | None = None,
) -> th.Tensor:
    """
    Twice the LinEx loss, ``2 (exp(beta u) - 1 - beta u) / beta^2`` of the errors ``u = y - V``, averaged: SB3's MSE
    ``mean(u^2)`` at ``beta == 0`` (and its limit), and in float64 whatever the errors' dtype.

    Its gradient in ``V_i`` is ``-2 (exp(beta u_i) - 1) / (beta n)``: each error's weight is exponential in it. With
    ``max_exponent`` the loss goes on linearly past
    ``beta u = max_exponent``, so no weight exceeds ``exp(max_exponent)``: that moves the fixed point toward the
    median wherever a target's ``beta u`` passes it (a Huber-like LinEx); a tensor of caps, one per error, caps each
    error at its own (as RSDQN's ``CriticOptions.max_exponent_over_estimate``, a cap above an estimate of each ``(s, a)``'s
    ``log E[exp(beta u)]``). ``factors`` multiply each error's term (held constant): a positive factor of the state
    and action alone, as :func:`preconditioning`'s, leaves each ``(s, a)``'s zero where it was.

    :param errors: ``y - V``, the critic's targets minus its predictions
    :param beta: the risk parameter
    :param max_exponent: where ``beta u`` passes it, the loss's slope stays ``exp(max_exponent) - 1``: a number, or
        one per error, the shape of ``errors`` (None: exact)
    :param factors: a positive factor per error, the shape of ``errors`` (None: 1; ignored at ``beta == 0``)
    :return: a scalar tensor, float32
    :raises ExponentialWeightError: if an error's weight, ``exp(beta u)`` (capped, times its factor), overflows
        float32 (past e^88)
    """
    if beta == 0:
        return (errors**2).mean()
    u = beta * errors.double()
    cap = max_exponent.detach().double() if isinstance(max_exponent, th.Tensor) else max_exponent
    capped = u if cap is None else u.clamp(max=cap)
    held = None if factors is None else factors.detach().double()
    weights = capped if held is None else capped + th.log(held)  # the log of each error's weight in the gradient
    check_exponent(np.array([float(weights.detach().max())]), beta, "critic error")  # one number leaves the device
    slopes = th.expm1(capped)
    terms = slopes - capped if cap is None else slopes - capped + slopes * (u - capped)  # the tangent past the cap
    if held is not None:
        terms = held * terms
    return (2 * terms.mean() / beta**2).float()


def proximal_term(values: th.Tensor, anchors: th.Tensor, weight: float) -> th.Tensor:
    """
    ``weight`` times the mean ``(V - V_target)^2``: the critic held near its target network's own values at the same
    inputs (:class:`~sb3_rsreinforce.common.options.CriticOptions`' ``proximal_weight``). Zero where the two agree,
    so it is zero at any fixed point of the target network's updates.

    :param values: the critic's values, with their graph
    :param anchors: the target network's values at the same inputs (no graph)
    :param weight: at least 0
    :return: a scalar tensor
    """
    return weight * ((values - anchors.detach()) ** 2).mean()


def soft_max_ce(targets: np.ndarray, probabilities: np.ndarray, beta: float, axis: int = -1) -> np.ndarray:
    """
    ``(1/beta) log sum_i p_i exp(beta y_i)`` along ``axis``, in log space (the expectation at ``beta == 0``): the
    certainty equivalent of the targets ``y`` under the probabilities ``p``.
    """
    y, p = np.asarray(targets, dtype=np.float64), np.asarray(probabilities, dtype=np.float64)
    if beta == 0:
        return np.sum(p * y, axis=axis)
    scaled = np.where(p > 0, beta * y, -np.inf)
    top = np.max(scaled, axis=axis, keepdims=True)
    return (np.squeeze(top, axis) + np.log(np.sum(p * np.exp(scaled - top), axis=axis))) / beta


def soft_state_value(q: np.ndarray, policy: np.ndarray, alpha: float, beta: float) -> np.ndarray:
    """
    The soft entropic value of a state under a policy, ``(1/beta) log E_{a~pi}[exp(beta (Q(s, a) - alpha log pi(a|s)))]``:
    the policy's own action noise inside the certainty equivalent, with SAC's entropy bonus as part of the return.

    At the Boltzmann policy ``Q - alpha log pi`` is the same for every action, ``alpha log Z(s)``, so the value is
    :func:`soft_maximum` whatever beta is. For ``beta <= 0`` no policy does better: the certainty equivalent is at
    most the mean (Jensen), and the mean ``E_pi[Q] + alpha H(pi)`` is at most ``alpha log Z`` (Gibbs). So RSSAC's
    actor keeps SAC's update; only the critic changes.

    :param q: ``Q[s, a]``
    :param policy: ``pi[s, a]``
    :param alpha: the entropy coefficient, ``>= 0``
    :param beta: the risk parameter
    :return: ``V[s]``
    """
    p = np.asarray(policy, dtype=np.float64)
    bonus = -alpha * np.log(np.where(p > 0, p, 1.0))
    return soft_max_ce(np.asarray(q, dtype=np.float64) + bonus, p, beta, axis=1)


def preconditioning(log_partition: th.Tensor, clip: float | None = None) -> th.Tensor:
    """
    The factor ``c(l) = l / (exp(l) - 1)`` (1 at ``l = 0``, positive everywhere) of an estimate ``l`` of
    ``log E[exp(beta u) | s, a]``. The LinEx gradient's expectation at ``(s, a)``, ``E[exp(beta u)] - 1 =
    exp(l) - 1``, times ``c(l)`` is ``l``: linear in the certainty-equivalent gap ``beta (CE - Q)`` on both sides,
    where alone it is bounded (by 1) on one side and exponential on the other. With ``clip`` the factor is
    ``clip(l, -clip, clip) / (exp(l) - 1)``, so that expectation is ``l`` clipped: Huber's loss of the gap, bounded
    and of one size on both sides. A factor of ``(s, a)`` alone leaves each ``(s, a)``'s zero, the certainty
    equivalent, where it was, however rough the estimate.

    :param log_partition: the estimates ``l``, any shape
    :param clip: the largest expected pull, in units of ``beta u`` (None: unclipped)
    :return: ``c(l)``, the shape and dtype of ``log_partition``
    """
    small = log_partition.abs() < 1e-6
    safe = th.where(small, th.ones_like(log_partition), log_partition)
    pulled = safe if clip is None else safe.clamp(-clip, clip)
    return th.where(small, 1.0 - log_partition / 2, pulled / th.expm1(safe))


def log_partition_loss(
    exponents: th.Tensor, mean: th.Tensor, excess: th.Tensor, beta: float, max_exponent: float | None = None
) -> th.Tensor:
    """
    The fit of an estimate ``mean + max(excess, 0)`` of ``log E[exp(z) | s, a]`` from samples ``z = beta u``: least
    squares for ``mean`` (smallest at ``E[z]``), and ``exp(z - mean - excess) + excess`` with ``mean`` held
    (smallest at ``log E[exp(z - mean)]``, at least 0 by Jensen) for ``excess``. Their sum is then the cumulant
    generating function at 1: the location by a linear fit, and only the spread by an exponential one.

    :param exponents: the samples ``z = beta u``, held constant
    :param mean: the estimates of ``E[z]``, the shape of ``exponents``
    :param excess: the estimates of ``log E[exp(z - mean)]``, the shape of ``exponents``
    :param beta: the risk parameter (for the guard's message)
    :param max_exponent: where ``z - mean - excess`` passes it, ``exp()`` goes on as its tangent line, so no sample
        weighs more than ``exp(max_exponent)``; the minimiser is kept wherever every outcome of ``z`` at ``(s, a)``
        has probability at least ``exp(-max_exponent)`` (None: exact)
    :return: a scalar tensor, the two fits' mean sum, float32
    :raises ExponentialWeightError: if ``exp(z - mean - excess)`` overflows float32
    """
    z = exponents.detach().double()
    mean, excess = mean.double(), excess.double()
    shifted = z - mean.detach() - excess
    capped = shifted if max_exponent is None else shifted.clamp(max=max_exponent)
    check_exponent(np.array([float(capped.detach().max())]), beta, "critic error over its estimate")
    weights = th.exp(capped)
    tail = weights if max_exponent is None else weights + weights * (shifted - capped)  # past the cap, the tangent
    return ((z - mean) ** 2 + tail + excess).mean().float()
