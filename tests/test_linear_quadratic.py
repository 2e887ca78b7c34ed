"""Risk-sensitive LQ control: the Riccati recursion by hand, its optimality against a DP over every gain, the grid DP
against the closed form, and the env against both by Monte Carlo."""

import math

import gymnasium as gym
import numpy as np
import pytest

import sb3_rsreinforce  # noqa: F401  # registers LinearQuadratic-v0
from sb3_rsreinforce.common.risk import certainty_equivalent
from sb3_rsreinforce.envs.linear_quadratic import (
    LinearQuadraticEnv,
    LinearQuadraticProblem,
    linear_certainty_equivalent,
    optimal_certainty_equivalent,
    optimal_gains,
    policy_certainty_equivalent,
)

PROBLEM = LinearQuadraticProblem()


def test_the_risk_neutral_gain_is_the_classic_lqrs_and_risk_aversion_stiffens_it():
    # a = b = q = r = 1: the stationary Riccati equation p = 1 + p / (1 + p) has p = (1 + sqrt 5) / 2, gain p / (1 + p)
    golden = (1 + math.sqrt(5)) / 2
    assert optimal_gains(0.0, PROBLEM)[0] == pytest.approx(golden / (1 + golden), abs=1e-6)
    # the last step by hand: p_N = q_final = 1, p~ = 1 / (1 + 2 beta), gain p~ / (1 + p~)
    for beta in (0.1, -0.1):
        tilde = 1 / (1 + 2 * beta)
        assert optimal_gains(beta, PROBLEM)[-1] == pytest.approx(tilde / (1 + tilde), abs=1e-12)
    gains = [optimal_gains(beta, PROBLEM)[0] for beta in (0.1, 0.0, -0.05, -0.1)]
    assert gains == sorted(gains) and gains[-1] == pytest.approx(0.7247, abs=1e-4)


def test_the_last_steps_certainty_equivalent_by_hand():
    # one period from x_0 = 2 with gain k: -(1 + k^2) 4 - (1/beta) (...) of x_1 = (1 - k) 2 + w, whose -x_1^2 has
    # certainty equivalent -(1 - k)^2 4 / (1 + 2 beta) - log(1 + 2 beta) / (2 beta)
    problem = LinearQuadraticProblem(periods=1)
    k, beta = 0.3, -0.2
    by_hand = -(1 + k**2) * 4 - (1 - k) ** 2 * 4 / (1 + 2 * beta) - math.log(1 + 2 * beta) / (2 * beta)
    assert linear_certainty_equivalent(np.array([k]), beta, problem) == pytest.approx(by_hand, abs=1e-12)


def test_past_the_breakdown_the_certainty_equivalent_is_minus_infinity_and_the_optimum_an_error():
    assert linear_certainty_equivalent(np.zeros(PROBLEM.periods), -0.05, PROBLEM) == -math.inf  # no control
    with pytest.raises(ValueError, match="breakdown"):
        optimal_gains(-0.3, PROBLEM)


@pytest.mark.parametrize("beta", [0.1, 0.0, -0.05, -0.1])
def test_the_grid_dp_gives_a_linear_policys_closed_form(beta):
    for gains in (optimal_gains(beta, PROBLEM), optimal_gains(0.0, PROBLEM)):
        grid = policy_certainty_equivalent(lambda t, x, gains=gains: np.full_like(x, gains[t]), beta, PROBLEM)
        assert grid == pytest.approx(linear_certainty_equivalent(gains, beta, PROBLEM), abs=5e-4)  # measured: 2.8e-4 or less


@pytest.mark.slow  # 2 CPU-s
def test_no_policy_beats_the_riccati_gains_a_dp_over_every_gain_at_every_state():
    beta = -0.1
    # Value iteration on the state grid, maximising over 121 gains in [0, 2] at each state: the best of every
    # state-dependent gain law is the closed form's (to the grids' resolution: 961 states, gains 0.017 apart), and a
    # gain law that is not linear (the optimum's plus 0.1 tanh x) is worse.
    states = np.linspace(-12.0, 12.0, 961)
    z, weights = np.polynomial.hermite.hermgauss(40)
    log_weights = np.log(weights / math.sqrt(math.pi))
    candidates = np.linspace(0.0, 2.0, 121)
    values = -(states**2)
    for _ in range(PROBLEM.periods - 1):
        following = np.interp(
            (1 - candidates)[None, :, None] * states[:, None, None] + math.sqrt(2) * z[None, None, :], states, values
        )
        exponents = log_weights + beta * following
        largest = exponents.max(axis=2)
        expected = (largest + np.log(np.exp(exponents - largest[..., None]).sum(axis=2))) / beta
        values = np.max(-(1 + candidates[None, :] ** 2) * states[:, None] ** 2 + expected, axis=1)
    best_gain = np.linspace(0.0, 2.0, 2001)
    following = np.interp(
        (1 - best_gain)[:, None] * PROBLEM.start + math.sqrt(2) * z[None, :], states, values
    )  # the first step from x_0 alone
    exponents = log_weights + beta * following
    largest = exponents.max(axis=1)
    expected = (largest + np.log(np.exp(exponents - largest[:, None]).sum(axis=1))) / beta
    best = np.max(-(1 + best_gain**2) * PROBLEM.start**2 + expected)
    optimum = optimal_certainty_equivalent(beta, PROBLEM)
    assert best == pytest.approx(optimum, abs=0.01)  # the grids: measured -4.8e-3
    gains = optimal_gains(beta, PROBLEM)
    bent = policy_certainty_equivalent(lambda t, x: gains[t] + 0.1 * np.tanh(x), beta, PROBLEM)
    assert bent < optimum - 0.1  # measured: 0.65 below (0.21 at beta 0.1)


@pytest.mark.slow  # 2 CPU-s
def test_the_env_is_the_problem_by_monte_carlo():
    # 10,000 episodes with the gains optimal at beta -0.1: the return's mean (beta 0) within 3.5 standard errors of
    # the closed form, and its certainty equivalent at -0.05 inside a 99% bootstrap interval around the estimate
    env = gym.make("LinearQuadratic-v0")
    gains = optimal_gains(-0.1, PROBLEM)
    inner = env.unwrapped
    assert isinstance(inner, LinearQuadraticEnv)
    env.reset(seed=0)
    returns = []
    for _ in range(10_000):
        observation, _ = env.reset()
        total, done, t = 0.0, False, 0
        while not done:
            assert observation[1] == pytest.approx(1 - t / PROBLEM.periods)
            observation, reward, done, _, _ = env.step(inner.action(gains[t]))
            total, t = total + reward, t + 1
        returns.append(total)
    sample = np.array(returns)
    mean = linear_certainty_equivalent(gains, 0.0, PROBLEM)
    assert abs(sample.mean() - mean) < 3.5 * sample.std() / math.sqrt(len(sample))
    beta = -0.05
    rng = np.random.default_rng(0)
    boots = [certainty_equivalent(sample[rng.integers(0, len(sample), len(sample))], beta) for _ in range(200)]
    low, high = np.percentile(boots, [0.5, 99.5])
    assert low < linear_certainty_equivalent(gains, beta, PROBLEM) < high
    assert inner.gain(inner.action(0.7)) == pytest.approx(0.7, abs=1e-6) and inner.gain(np.array([5.0])) == 2.0


@pytest.mark.parametrize(
    ("kwargs", "match"), [({"sigma": 0.0}, "sigma"), ({"periods": 0}, "periods"), ({"r": -1.0}, "r must")]
)
def test_bad_parameters_are_clear_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LinearQuadraticProblem(**kwargs)
