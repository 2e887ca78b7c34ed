"""
Exact dynamic programming of the exponential criterion on SlipperyGridEnv: the oracle of the risky-path benchmark
(``python -m sb3_rsreinforce.experiments risky-path``), checked against brute force in tests/test_grid_dp.py.

For gamma = 1 the criterion has an exact Bellman recursion in certainty-equivalent units,
``V(s) = max_a (1/beta) log E[exp(beta (r + V(s')))]`` (the expectation at ``beta == 0``), right for both signs of
beta. :func:`solve` iterates it to its fixed point; :func:`policy_value` evaluates one stationary policy exactly by a
linear solve (in the exponential domain), the independent check that tests/test_grid_dp.py uses by brute force,
and also the exact value of a trained, stochastic policy.
"""

import numpy as np

from sb3_rsreinforce.envs.slippery_grid import SlipperyGridEnv
from sb3_rsreinforce.common.risk import certainty_equivalent


def _backup(env: SlipperyGridEnv, values: np.ndarray, cell: int, action: int, beta: float) -> float:
    outcomes = env.transitions(cell, action)
    probabilities = np.array([p for p, _, _ in outcomes])
    targets = np.array([r + values[s] for _, s, r in outcomes])
    return certainty_equivalent(targets, beta, probabilities)


def solve(env: SlipperyGridEnv, beta: float, tol: float = 1e-12, max_iter: int = 100_000) -> tuple[np.ndarray, np.ndarray]:
    """
    :return: the optimal certainty-equivalent value of every cell (0 at terminals) and a greedy policy (an action
        per cell), by value iteration from 0 (an upper bound: every step costs)
    """
    values = np.zeros(env.n_cells)
    for _ in range(max_iter):
        new = np.array(
            [0.0 if env.terminal(c) else max(_backup(env, values, c, a, beta) for a in range(4)) for c in range(env.n_cells)]
        )
        if np.max(np.abs(new - values)) < tol:
            values = new
            break
        values = new

    def greedy(cell: int) -> int:
        return 0 if env.terminal(cell) else int(np.argmax([_backup(env, values, cell, a, beta) for a in range(4)]))

    policy = np.array([greedy(c) for c in range(env.n_cells)])
    return values, policy


def policy_value(env: SlipperyGridEnv, policy: np.ndarray, beta: float, horizon: int | None = None) -> np.ndarray:
    """
    The exact certainty equivalent of every cell under a stationary policy, by one linear solve:
    ``U = E[exp(beta R)]`` satisfies ``U(s) = sum P(s'|s) exp(beta r) U(s')`` with ``U = 1`` at terminals (``E[R]``
    and the plain Bellman equation at ``beta == 0``). Where that series diverges the value is ``-inf``.

    :param policy: an action per cell (deterministic), or a ``(n_cells, 4)`` array of action probabilities
    :param horizon: None (no truncation), or the episodes' truncation in steps (the env's ``max_steps``): the value
        of at most ``horizon`` steps, by as many backups (always finite)
    """
    probabilities = np.asarray(policy, dtype=np.float64)
    if probabilities.ndim == 1:
        probabilities = np.eye(4)[np.asarray(policy, dtype=int)]
    cells = [c for c in range(env.n_cells) if not env.terminal(c)]
    index = {c: i for i, c in enumerate(cells)}
    matrix, constant = np.zeros((len(cells), len(cells))), np.zeros(len(cells))
    for c in cells:
        for action in np.flatnonzero(probabilities[c]):
            for p, target, reward in env.transitions(c, int(action)):
                p = p * probabilities[c, action]
                factor = p if beta == 0 else p * np.exp(beta * reward)
                if env.terminal(target):
                    constant[index[c]] += p * reward if beta == 0 else factor
                else:
                    matrix[index[c], index[target]] += factor
                    if beta == 0:
                        constant[index[c]] += p * reward
    values = np.zeros(env.n_cells)
    if horizon is not None:
        solution: np.ndarray = np.ones(len(cells)) if beta != 0 else np.zeros(len(cells))  # truncation ends it
        for _ in range(horizon):
            solution = matrix @ solution + constant
        values[cells] = solution if beta == 0 else np.log(solution) / beta
        return values
    # The series U = sum_k M^k c converges only if the spectral radius of M is below 1: at beta == 0 a policy that
    # may never end, at beta < 0 one whose costs grow faster than its chance to end (its U is infinite, its CE -inf).
    if np.max(np.abs(np.linalg.eigvals(matrix))) >= 1 - 1e-12:
        values[cells] = -np.inf
        return values
    solution = np.linalg.solve(np.eye(len(cells)) - matrix, constant)
    values[cells] = solution if beta == 0 else np.log(solution) / beta
    return values


def greedy_route(env: SlipperyGridEnv, policy: np.ndarray, max_steps: int = 50) -> list[int]:
    """The cells a policy visits from the start when nothing slips (until a terminal, or a repeat)."""
    cells = [env.start]
    while not env.terminal(cells[-1]) and len(cells) <= max_steps:
        nxt = env.moved(cells[-1], int(policy[cells[-1]]))
        if nxt in cells:
            break
        cells.append(nxt)
    return cells


def route_name(env: SlipperyGridEnv, policy: np.ndarray) -> str:
    """``"short"`` (the route along the hazards, row of the start), ``"safe"`` (a row above), or ``"other"``."""
    route = greedy_route(env, policy)
    if env.kind(route[-1]) != "G":
        return "other"
    start_row = env.start // env.shape[1]
    rows = {cell // env.shape[1] for cell in route[1:-1]}
    if rows == {start_row}:
        return "short"
    return "safe" if start_row not in rows else "other"


def model(env: SlipperyGridEnv) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    The grid as a tabular model, for the tabular maths of :mod:`sb3_rsreinforce.common.entropic`.

    :return: ``P[s, a, s']``, ``R[s, a, s']`` and ``terminal[s']``; a terminal cell's actions stay put with reward 0
    """
    probabilities = np.zeros((env.n_cells, 4, env.n_cells))
    rewards = np.zeros((env.n_cells, 4, env.n_cells))
    for cell in range(env.n_cells):
        for action in range(4):
            if env.terminal(cell):
                probabilities[cell, action, cell] = 1.0
                continue
            for p, following, reward in env.transitions(cell, action):
                probabilities[cell, action, following] += p
                rewards[cell, action, following] = reward  # one reward per (s, a, s') on this grid
    return probabilities, rewards, np.array([env.terminal(c) for c in range(env.n_cells)])
