"""
Optimal execution (Almgren & Chriss, "Optimal execution of portfolio transactions", J. Risk 2000): selling a block
of shares over a few periods, where selling fast costs market impact and selling slowly costs price risk. Under CARA
utility, the exponential criterion at ``beta = -A``, the optimal policy is deterministic (Schied, Schoeneborn &
Tehranchi 2010) and is Almgren-Chriss's closed-form schedule: the criterion's optimum over every policy, known for
every beta.

The pure functions give the schedule, the exact mean, variance and certainty equivalent of the return of any
deterministic schedule, and the optimum's certainty equivalent; :class:`OptimalExecutionEnv` is the task.
"""

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import Env, spaces

from sb3_rsreinforce.common.checks import check_positive_int, check_positive_real, check_real


@dataclass(frozen=True)
class ExecutionProblem:
    """
    Almgren-Chriss's discrete model, with linear impacts and no fixed cost per share. Sell ``shares`` in ``periods``
    equal periods of length ``tau = horizon / periods``. A sale of ``n`` shares in a period is paid ``n / tau * eta``
    below the period's price per share (temporary impact), and then moves the price down by ``permanent_impact * n``
    (permanent impact) and by ``sigma * sqrt(tau) * xi``, ``xi`` standard normal. The return is the revenue against
    the arrival price (minus the implementation shortfall), in units of ``money_unit`` dollars.

    The defaults are Almgren and Chriss's example (their section 4: a 1e6-share block of a $50 stock with 30% annual
    volatility, over 5 days), in 10 periods of half a day, with returns in millions of dollars: TWAP's return has
    mean -0.61 and standard deviation 1.13 there.

    :param shares: X, the shares to sell
    :param periods: N, the number of periods (and of sales)
    :param horizon: T, in days
    :param sigma: the price's volatility, in dollars per share per sqrt(day)
    :param eta: the temporary impact, in dollars per share per (share per day)
    :param permanent_impact: g (Almgren-Chriss's gamma), in dollars per share per share
    :param money_unit: dollars per unit of reward
    """

    shares: float = 1e6
    periods: int = 10
    horizon: float = 5.0
    sigma: float = 0.95
    eta: float = 2.5e-6
    permanent_impact: float = 2.5e-7
    money_unit: float = 1e6

    def __post_init__(self) -> None:
        check_positive_real("shares", self.shares)
        check_positive_int("periods", self.periods)
        check_positive_real("horizon", self.horizon)
        check_positive_real("sigma", self.sigma)
        check_positive_real("eta", self.eta)
        check_real("permanent_impact", self.permanent_impact, 0.0)
        check_positive_real("money_unit", self.money_unit)
        if not self.eta_tilde > 0:
            raise ValueError(
                f"eta - permanent_impact * tau / 2 must be > 0 (Almgren-Chriss's eta tilde), got {self.eta_tilde:g}: "
                "a smaller permanent_impact, or more periods"
            )

    @property
    def tau(self) -> float:
        """The length of a period, in days."""
        return self.horizon / self.periods

    @property
    def eta_tilde(self) -> float:
        """``eta - g tau / 2``: the temporary impact net of the permanent impact's share of it."""
        return self.eta - self.permanent_impact * self.tau / 2


def almgren_chriss_kappa(beta: float, problem: ExecutionProblem) -> float:
    """
    Almgren-Chriss's urgency ``kappa`` (per day) at risk aversion ``lambda = -beta / (2 money_unit)`` per dollar:
    ``(2 / tau^2) (cosh(kappa tau) - 1) = lambda sigma^2 / eta_tilde``. 0 at ``beta = 0`` (TWAP).

    :param beta: the risk parameter, <= 0 (the return in units of ``money_unit``)
    :raises ValueError: for ``beta > 0`` (a risk-seeking seller's optimum is not this schedule)
    """
    beta = check_real("beta", beta)
    if beta > 0:
        raise ValueError(f"beta must be <= 0 (CARA utility, A = -beta), got {beta}: Almgren-Chriss's optimum is risk-averse")
    risk_aversion = -beta / (2 * problem.money_unit)
    tau = problem.tau
    return math.acosh(1 + risk_aversion * problem.sigma**2 * tau**2 / (2 * problem.eta_tilde)) / tau


def almgren_chriss_schedule(beta: float, problem: ExecutionProblem) -> np.ndarray:
    """
    :param beta: the risk parameter, <= 0
    :return: the optimal holdings ``x_j = X sinh(kappa (T - t_j)) / sinh(kappa T)`` at ``t_j = j tau``, j = 0..N
        (``x_0 = X``, ``x_N = 0``); at ``beta = 0``, TWAP's ``X (1 - j / N)``
    """
    kappa = almgren_chriss_kappa(beta, problem)
    times = problem.tau * np.arange(problem.periods + 1)
    if kappa * problem.horizon < 1e-8:
        return problem.shares * (1 - times / problem.horizon)
    return problem.shares * np.sinh(kappa * (problem.horizon - times)) / np.sinh(kappa * problem.horizon)


def twap_schedule(problem: ExecutionProblem) -> np.ndarray:
    """:return: TWAP's holdings, ``X (1 - j / N)`` (the schedule at ``beta = 0``)"""
    return problem.shares * (1 - np.arange(problem.periods + 1) / problem.periods)


def check_schedule(holdings: np.ndarray, problem: ExecutionProblem) -> np.ndarray:
    """:return: ``holdings`` as floats; :raises ValueError: unless it has N + 1 entries, from X down to 0"""
    x = np.asarray(holdings, dtype=np.float64)
    if x.shape != (problem.periods + 1,) or not np.isclose(x[0], problem.shares) or not np.isclose(x[-1], 0.0):
        raise ValueError(f"a schedule holds N + 1 = {problem.periods + 1} holdings from X = {problem.shares:g} to 0, got {x}")
    return x


def schedule_moments(holdings: np.ndarray, problem: ExecutionProblem) -> tuple[float, float]:
    """
    The mean and variance of the return (minus the implementation shortfall, in ``money_unit``) of a deterministic
    schedule, exactly: the shortfall is Gaussian, with mean ``g X^2 / 2 + (eta_tilde / tau) sum n_k^2`` and variance
    ``sigma^2 tau sum_{k=1}^{N} x_k^2`` (Almgren-Chriss's equations 8 and 9, n_k the sale of period k).

    :param holdings: ``x_0 = X, x_1, ..., x_N = 0``
    :return: ``(mean, variance)`` of the return
    """
    x = check_schedule(holdings, problem)
    sales = -np.diff(x)
    shortfall = 0.5 * problem.permanent_impact * problem.shares**2 + problem.eta_tilde / problem.tau * float(sales @ sales)
    variance = problem.sigma**2 * problem.tau * float(x[1:] @ x[1:])
    return -shortfall / problem.money_unit, variance / problem.money_unit**2


def schedule_certainty_equivalent(holdings: np.ndarray, beta: float, problem: ExecutionProblem) -> float:
    """
    :return: the certainty equivalent ``(1/beta) log E[exp(beta R)]`` of a deterministic schedule's return: the
        return is Gaussian, so it is exactly ``E[R] + (beta / 2) Var[R]``, for every beta
    """
    mean, variance = schedule_moments(holdings, problem)
    return mean + check_real("beta", beta) / 2 * variance


def optimal_certainty_equivalent(beta: float, problem: ExecutionProblem) -> float:
    """:return: the certainty equivalent of Almgren-Chriss's schedule: the criterion's optimum over every policy"""
    return schedule_certainty_equivalent(almgren_chriss_schedule(beta, problem), beta, problem)


def sale_fractions(holdings: np.ndarray) -> np.ndarray:
    """:return: the fraction of what is left that each period sells, ``n_k / x_{k-1}`` (the env's actions); the last is 1"""
    x = np.asarray(holdings, dtype=np.float64)
    return np.divide(x[:-1] - x[1:], x[:-1], out=np.ones(len(x) - 1), where=x[:-1] > 0)


class OptimalExecutionEnv(Env[np.ndarray, np.ndarray]):
    """
    One episode is one liquidation of :class:`ExecutionProblem`: ``periods`` steps. The action is the fraction of the
    shares left that this period sells (a Box in [0, 1]); the last period sells whatever is left. The reward is the
    sale's revenue against the arrival price, ``n (S_exec - S_0)``, in ``money_unit``: the return is minus the
    implementation shortfall.

    The observation is the time left and the shares left, as fractions of ``periods`` and ``shares``, and with
    ``observe_price=True`` the price's move since arrival, in units of ``sigma sqrt(horizon)``. The optimum does not
    need the price (it is deterministic: :func:`almgren_chriss_schedule`), but a policy may use it.

    :param observe_price: add the price's move to the observation
    :param problem_kwargs: the :class:`ExecutionProblem`'s parameters (``shares``, ``periods``, ``horizon``,
        ``sigma``, ``eta``, ``permanent_impact``, ``money_unit``)
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(self, observe_price: bool = False, **problem_kwargs: Any):
        self.problem = ExecutionProblem(**problem_kwargs)
        self.observe_price = bool(observe_price)
        size = 3 if self.observe_price else 2
        low = np.array([0.0, 0.0, -np.inf][:size], dtype=np.float32)
        high = np.array([1.0, 1.0, np.inf][:size], dtype=np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = self._action_space()
        self.period = 0
        self.shares_left = self.problem.shares
        self.price_move = 0.0

    def _action_space(self) -> spaces.Space:
        return spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)

    def fraction(self, action: Any) -> float:
        """:return: the fraction of the shares left that ``action`` sells, clipped to [0, 1]"""
        return float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], 0.0, 1.0))

    def _observation(self) -> np.ndarray:
        problem = self.problem
        values = [1 - self.period / problem.periods, self.shares_left / problem.shares]
        if self.observe_price:
            values.append(self.price_move / (problem.sigma * math.sqrt(problem.horizon)))
        return np.array(values, dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.period, self.shares_left, self.price_move = 0, self.problem.shares, 0.0
        return self._observation(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        problem = self.problem
        last = self.period == problem.periods - 1
        sold = self.shares_left if last else self.fraction(action) * self.shares_left
        execution_move = self.price_move - problem.eta * sold / problem.tau  # S_exec - S_0
        reward = sold * execution_move / problem.money_unit
        noise = float(self.np_random.standard_normal())
        self.price_move += problem.sigma * math.sqrt(problem.tau) * noise - problem.permanent_impact * sold
        self.shares_left -= sold
        self.period += 1
        info = {"sold": sold, "shares_left": self.shares_left}
        return self._observation(), reward, last, False, info


class DiscreteOptimalExecutionEnv(OptimalExecutionEnv):
    """
    :class:`OptimalExecutionEnv` with ``Discrete(n_actions)`` actions: action ``i`` sells the fraction
    ``i / (n_actions - 1)`` of the shares left (0, 0.05, ..., 1 with the default 21), for RSDQN and DQN. The
    closed-form schedule's fractions fall between the grid's points, so the best schedule on the grid is a little
    worse than it.

    :param n_actions: the grid's size, >= 2
    :param observe_price: as :class:`OptimalExecutionEnv`'s
    :param problem_kwargs: as :class:`OptimalExecutionEnv`'s
    """

    def __init__(self, n_actions: int = 21, observe_price: bool = False, **problem_kwargs: Any):
        self.n_actions = check_positive_int("n_actions", n_actions)
        if self.n_actions < 2:
            raise ValueError(f"n_actions must be >= 2 (sell nothing, ..., sell all), got {n_actions}")
        super().__init__(observe_price, **problem_kwargs)

    def _action_space(self) -> spaces.Space:
        return spaces.Discrete(self.n_actions)

    def fraction(self, action: Any) -> float:
        return int(np.asarray(action).reshape(-1)[0]) / (self.n_actions - 1)
