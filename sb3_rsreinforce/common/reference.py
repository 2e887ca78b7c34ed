"""
Tabular reference solvers in NumPy, against which the critics are checked: the entropic Bellman backup of a Q-table
(:func:`entropic_q_backup`), the expected LinEx step of a tabular critic on enumerated data (:func:`expected_linex_step`)
and its iteration to a fixed point (:func:`linex_q_iteration`), with the soft (Boltzmann) policies of RSSAC's entropy
term. No algorithm trains with them; the tests compare the algorithms' own updates, and the grid's DP, with them.
"""

import numpy as np

from sb3_rsreinforce.common.entropic import risk_sensitive_advantage, soft_max_ce


def soft_maximum(q: np.ndarray, alpha: float) -> np.ndarray:
    """
    ``max_a Q(s, a)`` per state at ``alpha == 0``, and ``alpha log sum_a exp(Q(s, a) / alpha)`` (in log space) for
    ``alpha > 0``: the value of the Boltzmann policy :func:`boltzmann_policy` under the soft criterion, for any beta.

    :param q: ``Q[s, a]``
    :param alpha: the entropy coefficient (SAC's ``ent_coef``), ``>= 0``
    :return: ``V[s]``
    """
    q = np.asarray(q, dtype=np.float64)
    if alpha == 0:
        return np.max(q, axis=1)
    top = np.max(q, axis=1)
    return top + alpha * np.log(np.sum(np.exp((q - top[:, None]) / alpha), axis=1))


def boltzmann_policy(q: np.ndarray, alpha: float) -> np.ndarray:
    """
    ``pi(a|s) = exp(Q(s, a) / alpha) / Z(s)``: the policy that SAC's actor update projects onto (it minimises
    ``KL(pi || exp(Q / alpha) / Z)``), and for ``beta <= 0`` the best one under the soft criterion of
    :func:`soft_state_value` (see there).

    :param q: ``Q[s, a]``
    :param alpha: the entropy coefficient, ``> 0``
    :return: ``pi[s, a]``
    """
    return np.exp((np.asarray(q, dtype=np.float64) - soft_maximum(q, alpha)[:, None]) / alpha)


def q_targets(rewards: np.ndarray, terminal: np.ndarray, q: np.ndarray, gamma: float, alpha: float = 0.0) -> np.ndarray:
    """
    DQN's one-step targets of every transition of a tabular model, ``r + gamma max_a' Q(s', a')`` (0 after a terminal),
    or with ``alpha > 0`` the soft ones, ``r + gamma alpha log sum_a' exp(Q(s', a') / alpha)``.

    :param rewards: ``R[s, a, s']``
    :param terminal: ``terminal[s']``, whether s' ends the episode
    :param q: ``Q[s, a]``
    :param gamma: the discount factor
    :param alpha: the entropy coefficient (0: DQN's hard max)
    :return: ``y[s, a, s']``
    """
    next_values = np.where(terminal, 0.0, soft_maximum(q, alpha))
    return rewards + gamma * next_values[None, None, :]


def sampled_action_targets(
    probabilities: np.ndarray, rewards: np.ndarray, terminal: np.ndarray, q: np.ndarray, gamma: float, alpha: float
) -> tuple[np.ndarray, np.ndarray]:
    """
    SAC's one-step targets of every (transition, next action) of a tabular model, with the next action sampled from
    the Boltzmann policy of ``Q`` (the tabular limit of SAC's actor), inside the target as RSSAC keeps it:
    ``y = r + gamma (Q(s', a') - alpha log pi(a'|s'))`` (0 after a terminal), with probabilities
    ``P(s'|s, a) pi(a'|s')``.

    :return: ``(y[s, a, s' a'], weights[s, a, s' a'])``, the last two axes flattened
    """
    policy = boltzmann_policy(q, alpha)
    soft_next = np.where(terminal[:, None], 0.0, q - alpha * np.log(policy))
    targets = rewards[:, :, :, None] + gamma * soft_next[None, None, :, :]
    weights = probabilities[:, :, :, None] * policy[None, None, :, :]
    n_states, n_actions = q.shape
    return targets.reshape(n_states, n_actions, -1), weights.reshape(n_states, n_actions, -1)


def entropic_q_backup(
    probabilities: np.ndarray,
    rewards: np.ndarray,
    terminal: np.ndarray,
    q: np.ndarray,
    beta: float,
    gamma: float,
    alpha: float = 0.0,
) -> np.ndarray:
    """
    The entropic Bellman optimality operator, ``(1/beta) log E[exp(beta (r + gamma max_a' Q(s', a')))]`` per (s, a),
    and with ``alpha > 0`` its soft version (RSSAC's), ``max`` replaced by :func:`soft_maximum`.

    :param probabilities: ``P[s, a, s']``
    :param rewards: ``R[s, a, s']``
    :param terminal: ``terminal[s']``
    :param q: ``Q[s, a]``
    :param beta: the risk parameter
    :param gamma: the discount factor
    :param alpha: the entropy coefficient (0: DQN's hard max)
    :return: the backed-up ``Q[s, a]``
    """
    return soft_max_ce(q_targets(rewards, terminal, q, gamma, alpha), probabilities, beta)


def expected_linex_step(
    targets: np.ndarray, weights: np.ndarray, q: np.ndarray, beta: float, max_exponent: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """
    The expected negative gradient of the LinEx loss ``L(u) = (exp(beta u) - 1 - beta u) / beta^2`` of the TD errors
    ``u = y - Q(s, a)`` (the target held fixed, as DQN and SAC hold it): ``E[(exp(beta u) - 1) / beta]`` per (s, a),
    the mean risk-sensitive TD error. It is 0 exactly where ``Q`` is the certainty equivalent of its targets. Also
    the loss's curvature there, ``E[exp(beta u)]``.

    :param targets: ``y[s, a, outcome]``
    :param weights: the outcomes' probabilities, the same shape
    :param q: ``Q[s, a]``
    :param beta: the risk parameter
    :param max_exponent: :func:`critic_loss`'s cap: ``exp(beta u)`` taken at ``min(beta u, max_exponent)``
    :return: ``(g[s, a], curvature[s, a])``: the step a critic takes in expectation (times its learning rate)
    """
    errors = targets - q[:, :, None]
    if max_exponent is not None and beta != 0:
        errors = np.minimum(beta * errors, max_exponent) / beta
    step = np.sum(weights * risk_sensitive_advantage(errors, beta), axis=2)
    return step, 1.0 + beta * step  # E[exp(beta u)] = 1 + beta E[(exp(beta u) - 1) / beta]


def linex_q_iteration(
    probabilities: np.ndarray,
    rewards: np.ndarray,
    terminal: np.ndarray,
    beta: float,
    gamma: float,
    alpha: float = 0.0,
    learning_rate: float = 0.5,
    tol: float = 1e-10,
    max_iter: int = 200_000,
    max_exponent: float | None = None,
) -> np.ndarray:
    """
    Tabular Q-learning with the LinEx loss on the expected update (no sampling), from ``Q = 0``: every (s, a) moves
    along the expected negative gradient, ``Q += lr * E[(exp(beta u) - 1) / beta] / max(1, E[exp(beta u)])``, until
    the gradient is below ``tol``. Dividing by the curvature where it exceeds 1 keeps an exponentially large error
    from overshooting; it leaves the direction, and the fixed point, as they are.

    With ``alpha == 0`` the targets are DQN's (:func:`q_targets`), and the fixed point is the entropic optimal ``Q*``.
    With ``alpha > 0`` they are RSSAC's, the next action sampled from the Boltzmann policy of the current ``Q`` and
    kept inside the exponential (:func:`sampled_action_targets`); the fixed point is that of the soft
    :func:`entropic_q_backup`.

    With ``max_exponent`` the step is that of :func:`critic_loss`'s capped loss, whose fixed point is not ``Q*``: the
    tests measure how far it moves.

    :return: ``Q[s, a]``
    :raises RuntimeError: if it has not converged after ``max_iter`` steps
    """
    q = np.zeros(probabilities.shape[:2])
    for _ in range(max_iter):
        if alpha == 0:
            targets, weights = q_targets(rewards, terminal, q, gamma), probabilities
        else:
            targets, weights = sampled_action_targets(probabilities, rewards, terminal, q, gamma, alpha)
        step, curvature = expected_linex_step(targets, weights, q, beta, max_exponent)
        if np.max(np.abs(step)) < tol:
            return q
        q = q + learning_rate * step / np.maximum(1.0, curvature)
    raise RuntimeError(
        f"LinEx Q-iteration did not converge in {max_iter} steps (beta = {beta}, gamma = {gamma}, alpha = {alpha})"
    )
