"""
A small stationary MDP, enumerated, for RSSAC's actor: the exact gradient of the soft entropic value against SAC's
actor update, whose direction RSSAC keeps.

Three states and a terminal one, two actions; every step ends the episode with probability 1/2, so the return's
exponential moments are finite for the betas used. The policy is tabular (``pi = softmax(theta)``). The criterion is
RSSAC's: ``Q(s, a) = (1/beta) log E[exp(beta (r + gamma V(s')))]`` and
``V(s) = (1/beta) log E_{a~pi}[exp(beta (Q(s, a) - alpha log pi(a|s)))]``, evaluated by iterating it in torch, so
autograd gives the exact gradient of ``E_{s0}[V(s0)]``. SAC's actor update is ``-grad sum_s d(s) E_pi[alpha log pi -
Q(s, .)]`` with ``Q`` held fixed, ``d`` the discounted state visitation: at ``beta = 0`` the two are equal.
This module builds that update itself, from the maths, not from the package; that RSSAC's own ``train`` takes
exactly this actor step is checked on RSSAC, by the hand-built step in ``tests/test_rssac.py``.

    python tests/soft_mdp.py    # the table of docs/modules/rssac.md
"""

import numpy as np
import torch as th

N_STATES, N_ACTIONS, TERMINAL = 4, 2, 3
ALPHA = 0.2


def mdp() -> tuple[th.Tensor, th.Tensor, th.Tensor]:
    """:return: ``P[s, a, s']``, ``R[s, a, s']`` and the start distribution, float64 (a fixed seed)"""
    rng = np.random.default_rng(7)
    probabilities = np.zeros((N_STATES, N_ACTIONS, N_STATES))
    probabilities[:TERMINAL, :, :TERMINAL] = 0.5 * rng.dirichlet(np.ones(TERMINAL), size=(TERMINAL, N_ACTIONS))
    probabilities[:TERMINAL, :, TERMINAL] = 0.5
    probabilities[TERMINAL, :, TERMINAL] = 1.0
    rewards = rng.uniform(-1.0, 1.0, size=(N_STATES, N_ACTIONS, N_STATES))
    rewards[TERMINAL] = 0.0
    start = np.array([0.5, 0.3, 0.2, 0.0])
    return th.as_tensor(probabilities), th.as_tensor(rewards), th.as_tensor(start)


def soft_values(theta: th.Tensor, beta: float, gamma: float, iterations: int = 120) -> tuple[th.Tensor, th.Tensor]:
    """:return: ``(Q[s, a], V[s])`` of the policy ``softmax(theta)`` under the soft entropic criterion (V = 0 at the end)"""
    probabilities, rewards, _ = mdp()
    log_pi = th.log_softmax(theta, dim=1)
    values = th.zeros(N_STATES, dtype=th.float64)
    alive = th.arange(N_STATES) != TERMINAL
    for _ in range(iterations):
        targets = rewards + gamma * values[None, None, :]
        if beta == 0:
            q = (probabilities * targets).sum(2)
            values = (log_pi.exp() * (q - ALPHA * log_pi)).sum(1)
        else:
            q = th.logsumexp(beta * targets + th.log(probabilities), dim=2) / beta
            values = th.logsumexp(beta * (q - ALPHA * log_pi) + log_pi, dim=1) / beta
        values = th.where(alive, values, th.zeros_like(values))
    return q, values


def policy_logits() -> th.Tensor:
    """A fixed, non-uniform tabular policy at which the gradients are compared."""
    return th.tensor([[0.4, -0.3], [-0.6, 0.2], [0.1, 0.5], [0.0, 0.0]], dtype=th.float64)


def actor_comparison(beta: float, gamma: float) -> tuple[float, float]:
    """:return: (cosine, norm ratio) of SAC's actor update against the exact gradient of ``E_{s0}[V(s0)]``"""
    probabilities, _, start = mdp()
    theta = policy_logits().requires_grad_(True)
    q, values = soft_values(theta, beta, gamma)
    (exact,) = th.autograd.grad((start * values).sum(), theta)
    pi = th.softmax(theta, dim=1)
    with th.no_grad():  # d = start + gamma d P_pi, on the states that are not terminal
        transitions = th.einsum("sa,sat->st", pi, probabilities)[:TERMINAL, :TERMINAL]
        visits = th.linalg.solve((th.eye(TERMINAL, dtype=th.float64) - gamma * transitions).T, start[:TERMINAL])
    actor_loss = (visits * (pi[:TERMINAL] * (ALPHA * th.log(pi[:TERMINAL]) - q.detach()[:TERMINAL])).sum(1)).sum()
    (update,) = th.autograd.grad(-actor_loss, theta)
    exact, update = exact[:TERMINAL].reshape(-1), update[:TERMINAL].reshape(-1)
    cosine = float(exact @ update / (exact.norm() * update.norm()))
    return cosine, float(update.norm() / exact.norm())


if __name__ == "__main__":
    print("| beta | gamma | cosine | norm ratio |\n| --- | --- | --- | --- |")
    for gamma in (1.0, 0.9):
        for beta in (-1.0, -0.5, -0.1, 0.1, 0.5, 1.0):
            cosine, ratio = actor_comparison(beta, gamma)
            print(f"| {beta:+.1f} | {gamma:g} | {cosine:.4f} | {ratio:.3f} |")
