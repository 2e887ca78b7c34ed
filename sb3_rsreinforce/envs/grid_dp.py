"""
Exact dynamic programming of the exponential criterion on SlipperyGridEnv: the oracle of the risky-path benchmark
(``python -m rsreinforce_experiments risky-path``), checked against brute force in tests/test_grid_dp.py.

For gamma = 1 the criterion has an exact Bellman recursion in certainty-equivalent units,
``V(s) = max_a (1/beta) log E[exp(beta (r + V(s')))]`` (the expectation at ``beta == 0``), right for both signs of
beta. :func:`solve` iterates it to its fixed point; :func:`policy_value` evaluates one stationary policy exactly by a
linear solve (in the exponential domain), the independent check that tests/test_grid_dp.py uses by brute force,
and also the exact value of a trained, stochastic policy.
"""

import numpy as np

from sb3_rsreinforce.envs.slippery_grid import SlipperyGridEnv


def _backups(
    probabilities: np.ndarray, rewards: np.ndarray, log_probabilities: np.ndarray, values: np.ndarray, beta: float
) -> np.ndarray:
    """:return: every cell's and action's one-step certainty equivalent ``(1/beta) log E[exp(beta (r + V(s')))]``"""
    targets = rewards + values[None, None, :]
    if beta == 0:
        return np.sum(probabilities * targets, axis=2)
    # logsumexp over s' by the largest exponent's shift, in plain numpy: scipy's logsumexp, with its checks, was
    # nine tenths of a solve's time (each (s, a) has an outcome of probability > 0, so every shift is finite)
    exponents = beta * targets + log_probabilities
    shift = exponents.max(axis=2)
    return (shift + np.log(np.exp(exponents - shift[:, :, None]).sum(axis=2))) / beta


def solve(env: SlipperyGridEnv, beta: float, tol: float = 1e-12, max_iter: int = 100_000) -> tuple[np.ndarray, np.ndarray]:
    """
    :return: the optimal certainty-equivalent value of every cell (0 at terminals) and a greedy policy (an action
        per cell, the first of equal ones), by value iteration from 0 (an upper bound: every step costs), all cells
        at once on the tabular :func:`model`
    """
    return _solve(model(env), beta, tol, max_iter)


def _solve(
    tabular: tuple[np.ndarray, np.ndarray, np.ndarray], beta: float, tol: float = 1e-12, max_iter: int = 100_000
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`solve` on a grid's tabular :func:`model`, for callers that solve one grid at many betas"""
    probabilities, rewards, terminal = tabular
    log_probabilities = np.full_like(probabilities, -np.inf)
    np.log(probabilities, out=log_probabilities, where=probabilities > 0)
    values = np.zeros(len(terminal))
    for _ in range(max_iter):
        new = np.where(terminal, 0.0, _backups(probabilities, rewards, log_probabilities, values, beta).max(axis=1))
        converged = np.max(np.abs(new - values)) < tol
        values = new
        if converged:
            break
    greedy = np.argmax(_backups(probabilities, rewards, log_probabilities, values, beta), axis=1)
    return values, np.where(terminal, 0, greedy)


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


def route_lane(env: SlipperyGridEnv, policy: np.ndarray) -> int | None:
    """
    Which way round the hazards a policy goes: the row its route (:func:`greedy_route`) crosses the middle column
    in, counted from the start's row (0 on the short route, -1 a row above, 2 two rows below).

    :return: the lane, or None where the route does not reach the goal
    """
    route = greedy_route(env, policy)
    if env.kind(route[-1]) != "G":
        return None
    middle = env.shape[1] // 2
    rows = [cell // env.shape[1] for cell in route if cell % env.shape[1] == middle]
    return rows[0] - env.start // env.shape[1] if rows else None


def switch_beta(env: SlipperyGridEnv, low: float = -0.5, high: float = 0.0, tolerance: float = 1e-4) -> float | None:
    """
    The beta where the optimal route leaves the short one as beta falls, by bisection on ``[low, high]``.

    :param env: the grid (its layout, slip, rewards)
    :param low: the bracket's risk-averse end
    :param high: the bracket's other end
    :param tolerance: width of the final bracket
    :return: the switch, or None where the optimal route is not short at ``high`` or is still short at ``low``
    """

    tabular = model(env)

    def short(beta: float) -> bool:
        return route_name(env, _solve(tabular, beta, tol=1e-9)[1]) == "short"

    if not short(high) or short(low):
        return None
    while high - low > tolerance:
        middle = (low + high) / 2
        low, high = (low, middle) if short(middle) else (middle, high)
    return (low + high) / 2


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
