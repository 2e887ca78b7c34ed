"""
Risk-sensitive linear-quadratic control (Jacobson, "Optimal stochastic linear systems with exponential performance
criteria and their relation to deterministic differential games", IEEE TAC 1973; Whittle, "Risk-sensitive linear/
quadratic/Gaussian control", Adv. Appl. Prob. 1981): a scalar linear system with Gaussian noise and quadratic costs,
whose exponential criterion's optimum over every policy is a linear feedback from a Riccati recursion with the
noise inside it, known for every beta short of the "neurotic breakdown" (where the certainty equivalent is -inf).

Unlike optimal execution and the one-step choices, the optimum is a feedback law (the action depends on the state
the noise has brought), and risk aversion shows as a stiffer gain: at the defaults, 0.618 per period risk-neutral
(the classic LQR's), 0.725 at ``beta = -0.1``.

The pure functions give the optimal gains, the exact certainty equivalent of any linear policy, and a numerical DP
(Gauss-Hermite quadrature on a grid of states) for any other policy, such as a trained network's;
:class:`LinearQuadraticEnv` is the task.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import Env, spaces

from sb3_rsreinforce.common.checks import check_positive_int, check_positive_real, check_real


@dataclass(frozen=True)
class LinearQuadraticProblem:
    """
    ``x_{t+1} = a x_t + b u_t + sigma w_t`` with ``w_t`` standard normal, from ``x_0 = start``, for ``periods`` steps.
    Each step pays ``-(q x_t^2 + r u_t^2)``; the last also pays ``-q_final x_N^2``. The control is a feedback
    ``u_t = -k_t x_t`` whose gain the policy chooses in ``[0, gain_max]`` at each step (from the state and the time):
    every optimum of the criterion is such a law, so nothing is lost, and the control is unbounded, as the closed form
    needs (a bounded control under Gaussian noise has a certainty equivalent of -inf at every beta < 0: far from 0 its
    cost grows faster than the noise's tail falls).

    The defaults: an integrator (``a = b = 1``), unit costs and noise, 10 periods from ``x_0 = 2``. The risk-neutral
    optimum (``beta = 0``) is the classic LQR's, gain ``(sqrt(5) - 1) / 2 = 0.618`` away from the end.

    :param a: the state's own dynamics
    :param b: the control's effect
    :param q: the state's cost per step
    :param r: the control's cost per step
    :param q_final: the final state's cost
    :param sigma: the noise's standard deviation per step
    :param periods: N, the number of steps
    :param start: x_0
    :param gain_max: the largest gain (the default, 2: from no control to twice the deadbeat gain ``a / b = 1``)
    """

    a: float = 1.0
    b: float = 1.0
    q: float = 1.0
    r: float = 1.0
    q_final: float = 1.0
    sigma: float = 1.0
    periods: int = 10
    start: float = 2.0
    gain_max: float = 2.0

    def __post_init__(self) -> None:
        check_real("a", self.a)
        check_real("b", self.b)
        check_real("q", self.q, 0.0)
        check_positive_real("r", self.r)
        check_real("q_final", self.q_final, 0.0)
        check_positive_real("sigma", self.sigma)
        check_positive_int("periods", self.periods)
        check_real("start", self.start)
        check_positive_real("gain_max", self.gain_max)


def _backup(p: float, beta: float, problem: LinearQuadraticProblem) -> tuple[float, float]:
    """
    One step of the value's quadratic coefficient: ``(1/beta) log E[exp(-beta p (m + sigma w)^2)] = -p~ m^2 - c``.

    :return: ``p~ = p / d`` and the constant ``c = log(d) / (2 beta)`` (``p sigma^2`` at beta = 0), with
        ``d = 1 + 2 beta p sigma^2``; ``(inf, inf)`` past the breakdown (``d <= 0``: the expectation is infinite)
    """
    variance = problem.sigma**2
    d = 1 + 2 * beta * p * variance
    if d <= 0:
        return math.inf, math.inf
    return p / d, (math.log1p(2 * beta * p * variance) / (2 * beta) if beta != 0 else p * variance)


def optimal_gains(beta: float, problem: LinearQuadraticProblem) -> np.ndarray:
    """
    The risk-sensitive Riccati recursion: ``u_t = -k_t x_t`` is optimal over every policy (unbounded controls).

    :return: the gains ``k_0..k_{N-1}`` (within ``gain_max`` at the defaults, for every beta short of the breakdown)
    :raises ValueError: past the breakdown, where every policy's certainty equivalent is -inf at some step
    """
    p, gains = problem.q_final, []
    for _ in range(problem.periods):
        tilde, _ = _backup(p, beta, problem)
        if math.isinf(tilde):
            raise ValueError(f"beta={beta} is past the problem's breakdown: the certainty equivalent is -inf")
        k = tilde * problem.a * problem.b / (problem.r + tilde * problem.b**2)
        p = problem.q + problem.r * k**2 + tilde * (problem.a - problem.b * k) ** 2
        gains.append(k)
    return np.array(gains[::-1])


def linear_certainty_equivalent(gains: np.ndarray, beta: float, problem: LinearQuadraticProblem) -> float:
    """
    :param gains: ``k_0..k_{N-1}`` of the linear policy ``u_t = -k_t x_t``
    :return: its exact certainty equivalent from ``x_0``, -inf past the breakdown
    """
    p, c = problem.q_final, 0.0
    for k in np.asarray(gains, dtype=np.float64)[::-1]:
        tilde, constant = _backup(p, beta, problem)
        if math.isinf(tilde):
            return -math.inf
        c += constant
        p = problem.q + problem.r * k**2 + tilde * (problem.a - problem.b * k) ** 2
    return -(p * problem.start**2 + c)


def optimal_certainty_equivalent(beta: float, problem: LinearQuadraticProblem) -> float:
    """:return: the optimum's certainty equivalent from ``x_0``"""
    return linear_certainty_equivalent(optimal_gains(beta, problem), beta, problem)


def policy_certainty_equivalent(
    policy: Callable[[int, np.ndarray], np.ndarray],
    beta: float,
    problem: LinearQuadraticProblem,
    half_width: float = 12.0,
    points: int = 2401,
    nodes: int = 40,
) -> float:
    """
    Any policy's certainty equivalent by dynamic programming on a grid of states, backwards from ``V_N = -q_final x^2``:
    ``V_t(x) = -(q x^2 + r u^2) + (1/beta) log E[exp(beta V_{t+1}(a x + b u + sigma w))]`` with ``u = -k x`` and
    ``k = policy(t, x)`` clipped to ``[0, gain_max]``, the expectation by Gauss-Hermite quadrature (in log space)
    and ``V_{t+1}`` interpolated linearly on the grid (and quadratic past it), never above ``-min(q, q_final) x^2``
    (every step's reward is a cost).

    :param policy: ``(t, states) -> gains``, vectorised over an array of states
    :param half_width: the grid covers ``[-half_width, half_width]``
    :param points: the grid's size
    :param nodes: the quadrature's nodes
    :return: ``V_0(x_0)``
    """
    states = np.linspace(-half_width, half_width, points)
    z, weights = np.polynomial.hermite.hermgauss(nodes)  # int exp(-z^2) f(z) dz
    log_weights = np.log(weights / math.sqrt(math.pi))  # E[f(w)] for w = sqrt(2) z standard normal
    noise = math.sqrt(2.0) * problem.sigma * z
    values = -problem.q_final * states**2

    def value_at(x: np.ndarray, table: np.ndarray) -> np.ndarray:
        """``table`` at ``x``: linear between the grid's points, and past each end the quadratic with the edge's value,
        slope and curvature (from its last three points)"""
        step = states[1] - states[0]
        inside = np.interp(x, states, table)
        tails = []
        for edge, inward, beyond in ((0, 1, x < states[0]), (-1, -2, x > states[-1])):
            slope = (table[edge] - table[inward]) / (states[edge] - states[inward])
            curvature = (table[edge] - 2 * table[inward] + table[2 * inward - edge]) / step**2 / 2
            offset = x - states[edge]
            tails.append((beyond, table[edge] + slope * offset + curvature * offset**2))
        for beyond, tail in tails:
            inside = np.where(beyond, tail, inside)
        # every reward is a cost, at least min(q, q_final) x^2 from x: a tail bent upward (a policy's gains can bend it)
        # would otherwise be read as a gain that exp(beta V) at beta > 0 blows up
        return np.minimum(inside, -min(problem.q, problem.q_final) * x**2)

    def backup(t: int, x: np.ndarray, table: np.ndarray) -> np.ndarray:
        u = -np.clip(np.asarray(policy(t, x), dtype=np.float64).reshape(x.shape), 0.0, problem.gain_max) * x
        mean = problem.a * x + problem.b * u
        following = value_at(mean[:, None] + noise[None, :], table)
        if beta == 0:
            expected = np.exp(log_weights) @ following.T
        else:
            exponents = log_weights[None, :] + beta * following
            largest = exponents.max(axis=1)
            expected = (largest + np.log(np.exp(exponents - largest[:, None]).sum(axis=1))) / beta
        return -(problem.q * x**2 + problem.r * u**2) + expected

    for t in reversed(range(1, problem.periods)):
        values = backup(t, states, values)
    return float(backup(0, np.array([problem.start]), values)[0])


def action_gains(actions: Any, gain_max: float) -> np.ndarray:
    """:return: the feedback gains of the env's actions, each clipped to [-1, 1] and mapped onto ``[0, gain_max]``"""
    return (np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0) + 1) / 2 * gain_max


class LinearQuadraticEnv(Env[np.ndarray, np.ndarray]):
    """
    One episode is :class:`LinearQuadraticProblem`'s ``periods`` steps from ``x_0``. The action in [-1, 1] is the
    feedback gain, ``k = gain_max (action + 1) / 2`` (clipped), and the control ``u = -k x``; the reward is
    ``-(q x^2 + r u^2)``, with ``-q_final x_N^2`` added at the last step. The observation is the state and the time
    left, as a fraction of ``periods``.

    :param problem_kwargs: the :class:`LinearQuadraticProblem`'s parameters
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(self, **problem_kwargs: Any):
        self.problem = LinearQuadraticProblem(**problem_kwargs)
        self.observation_space = spaces.Box(
            np.array([-np.inf, 0.0], dtype=np.float32), np.array([np.inf, 1.0], dtype=np.float32), dtype=np.float32
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.period = 0
        self.state = self.problem.start

    def gain(self, action: Any) -> float:
        """:return: the gain of ``action``: clipped to [-1, 1], mapped onto ``[0, gain_max]``"""
        return float(action_gains(np.asarray(action).reshape(-1)[0], self.problem.gain_max))

    def action(self, gain: float) -> np.ndarray:
        """:return: the action of ``gain`` (the inverse of :meth:`gain`)"""
        return np.array([2 * gain / self.problem.gain_max - 1], dtype=np.float32)

    def _observation(self) -> np.ndarray:
        return np.array([self.state, 1 - self.period / self.problem.periods], dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.period, self.state = 0, self.problem.start
        return self._observation(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        problem = self.problem
        u = -self.gain(action) * self.state
        reward = -(problem.q * self.state**2 + problem.r * u**2)
        self.state = problem.a * self.state + problem.b * u + problem.sigma * float(self.np_random.standard_normal())
        self.period += 1
        last = self.period == problem.periods
        if last:
            reward -= problem.q_final * self.state**2
        return self._observation(), reward, last, False, {"control": u}
