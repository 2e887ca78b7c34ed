"""Optimal execution: Almgren-Chriss's closed form against hand computation, a numerical optimum and the env itself."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env

import sb3_rsreinforce  # noqa: F401  # registers the envs
from sb3_rsreinforce.envs import DiscreteOptimalExecutionEnv, ExecutionProblem, OptimalExecutionEnv
from sb3_rsreinforce.envs.optimal_execution import (
    almgren_chriss_kappa,
    almgren_chriss_schedule,
    optimal_certainty_equivalent,
    sale_fractions,
    schedule_certainty_equivalent,
    schedule_moments,
    twap_schedule,
)

PROBLEM = ExecutionProblem()


def test_twap_by_hand_and_the_schedule_at_beta_zero():
    # E[IS] = g X^2 / 2 + (eta - g tau / 2) X^2 / T = 125,000 + 487,500 dollars; Var = sigma^2 tau X^2 sum (1 - k/N)^2
    mean, variance = schedule_moments(twap_schedule(PROBLEM), PROBLEM)
    assert mean == pytest.approx(-(125_000 + 487_500) / 1e6)
    assert variance == pytest.approx(0.95**2 * 0.5 * 1e12 * sum((1 - k / 10) ** 2 for k in range(1, 11)) / 1e12)
    np.testing.assert_allclose(almgren_chriss_schedule(0.0, PROBLEM), twap_schedule(PROBLEM))
    assert almgren_chriss_kappa(0.0, PROBLEM) == 0.0
    np.testing.assert_allclose(sale_fractions(twap_schedule(PROBLEM)), 1 / np.arange(10, 0, -1))


def test_two_periods_by_hand():
    # min_x1  eta_t / tau ((X - x1)^2 + x1^2) + lambda sigma^2 tau x1^2  =>  x1 = X / (2 + lambda sigma^2 tau^2 / eta_t)
    problem = ExecutionProblem(shares=2e5, periods=2, horizon=1.0, sigma=0.8, eta=3e-6, permanent_impact=1e-6)
    beta = -2.0
    risk_aversion = -beta / (2 * problem.money_unit)
    tau, eta_tilde = 0.5, 3e-6 - 1e-6 * 0.5 / 2
    x1 = 2e5 / (2 + risk_aversion * 0.8**2 * tau**2 / eta_tilde)
    np.testing.assert_allclose(almgren_chriss_schedule(beta, problem), [2e5, x1, 0.0], rtol=1e-12, atol=1e-6)
    mean = -(0.5 * 1e-6 * 4e10 + eta_tilde / tau * ((2e5 - x1) ** 2 + x1**2)) / 1e6
    variance = 0.8**2 * tau * x1**2 / 1e12
    assert schedule_certainty_equivalent(almgren_chriss_schedule(beta, problem), beta, problem) == pytest.approx(
        mean + beta / 2 * variance, rel=1e-12
    )


@pytest.mark.parametrize("beta", [-0.5, -1.0, -4.0])
def test_the_closed_form_is_the_best_deterministic_schedule(beta):
    from scipy.optimize import minimize

    def negative_ce(inner: np.ndarray) -> float:
        return -schedule_certainty_equivalent(np.r_[PROBLEM.shares, inner * PROBLEM.shares, 0.0], beta, PROBLEM)

    start = twap_schedule(PROBLEM)[1:-1] / PROBLEM.shares
    found = minimize(negative_ce, start, method="BFGS", options={"gtol": 1e-12})
    closed = almgren_chriss_schedule(beta, PROBLEM)
    np.testing.assert_allclose(found.x, closed[1:-1] / PROBLEM.shares, atol=1e-5)
    assert -found.fun == pytest.approx(optimal_certainty_equivalent(beta, PROBLEM), abs=1e-10)
    # front-loaded: more urgent as beta falls, and better than TWAP by the certainty equivalent
    assert optimal_certainty_equivalent(beta, PROBLEM) > schedule_certainty_equivalent(twap_schedule(PROBLEM), beta, PROBLEM)
    assert np.all(closed[1:-1] < twap_schedule(PROBLEM)[1:-1])


def test_kappa_t_grows_with_risk_aversion_past_four():
    values = [almgren_chriss_kappa(beta, PROBLEM) * PROBLEM.horizon for beta in (0.0, -0.5, -1.0, -4.0)]
    assert values == sorted(values) and values[0] == 0.0 and values[-1] >= 4.0


def run_schedule(env: OptimalExecutionEnv, fractions: np.ndarray, episodes: int) -> np.ndarray:
    """The returns of ``episodes`` episodes of the env, selling ``fractions[k]`` of what is left in period k."""
    returns = np.empty(episodes)
    env.reset(seed=0)
    for episode in range(episodes):
        env.reset()
        total, done, period = 0.0, False, 0
        while not done:
            _, reward, done, _, _ = env.step(np.array([fractions[period]], dtype=np.float32))
            total, period = total + reward, period + 1
        returns[episode] = total
    return returns


@pytest.mark.parametrize("beta", [0.0, -1.0, -4.0])
def test_the_env_pays_the_closed_forms_moments_and_certainty_equivalent(beta):
    env = OptimalExecutionEnv()
    schedule = almgren_chriss_schedule(beta, env.problem)
    fractions = sale_fractions(schedule).astype(np.float32)
    achieved = np.r_[1.0, np.cumprod(1 - fractions.astype(np.float64))] * env.problem.shares  # float32 actions
    mean, variance = schedule_moments(achieved, env.problem)
    episodes = 4000
    returns = run_schedule(env, fractions, episodes)
    assert abs(returns.mean() - mean) < 4 * np.sqrt(variance / episodes)
    # the sample variance of a Gaussian sample: standard error sqrt(2 / (n - 1)) of the variance
    assert abs(returns.var(ddof=1) / variance - 1) < 4 * np.sqrt(2 / (episodes - 1))
    if beta != 0:
        weights = np.exp(beta * (returns - returns.max()))
        sampled = returns.max() + np.log(weights.mean()) / beta
        standard_error = weights.std() / (np.sqrt(episodes) * abs(beta) * weights.mean())  # the delta method
        assert abs(sampled - schedule_certainty_equivalent(achieved, beta, env.problem)) < 4 * standard_error


def test_the_last_period_sells_what_is_left_and_the_observation_counts_down():
    env = OptimalExecutionEnv(observe_price=True, periods=3)
    observation, _ = env.reset(seed=1)
    np.testing.assert_allclose(observation, [1.0, 1.0, 0.0])
    observation, _, terminated, _, info = env.step(np.array([0.0]))  # sell nothing
    assert info["sold"] == 0.0 and not terminated and observation[0] == pytest.approx(2 / 3) and observation[1] == 1.0
    assert observation[2] != 0.0  # the price moved
    env.step(np.array([0.5]))
    _, _, terminated, truncated, info = env.step(np.array([0.0]))  # the last period: everything, whatever the action
    assert terminated and not truncated and info["shares_left"] == 0.0 and info["sold"] == pytest.approx(5e5)


@pytest.mark.filterwarnings("ignore:We recommend you to use a symmetric and normalized Box action space")
def test_gym_make_takes_both_variants_and_sb3s_checker_passes():
    env = gym.make("OptimalExecution-v0", periods=5)
    assert env.unwrapped.problem.periods == 5 and env.action_space == gym.spaces.Box(0.0, 1.0, (1,), np.float32)
    discrete = gym.make("OptimalExecutionDiscrete-v0", n_actions=11)
    assert discrete.action_space == gym.spaces.Discrete(11) and discrete.unwrapped.fraction(4) == pytest.approx(0.4)
    check_env(OptimalExecutionEnv())
    check_env(DiscreteOptimalExecutionEnv())


def test_bad_problems_and_betas_are_one_clear_error():
    with pytest.raises(ValueError, match=r"eta - permanent_impact \* tau / 2 must be > 0"):
        ExecutionProblem(eta=1e-7, permanent_impact=1e-6)
    with pytest.raises(ValueError, match="periods must be a positive integer"):
        ExecutionProblem(periods=0)
    with pytest.raises(ValueError, match="beta must be <= 0"):
        almgren_chriss_schedule(0.5, PROBLEM)
    with pytest.raises(ValueError, match="a schedule holds N \\+ 1 = 11 holdings"):
        schedule_moments(np.ones(11), PROBLEM)
    with pytest.raises(ValueError, match="n_actions must be >= 2"):
        DiscreteOptimalExecutionEnv(n_actions=1)
