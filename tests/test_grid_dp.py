"""SlipperyGridEnv's dynamics, and the exact DP of the exponential criterion on it against brute force."""

import itertools

import numpy as np
import pytest

from sb3_rsreinforce.envs import SlipperyGridEnv, grid_dp

TINY = ("...", "S.G", "HHH")  # 5 non-terminal cells: 4^5 = 1024 deterministic stationary policies


def test_transitions_are_distributions_and_the_env_samples_them():
    env = SlipperyGridEnv()
    for cell in range(env.n_cells):
        for action in range(4):
            assert sum(p for p, _, _ in env.transitions(cell, action)) == pytest.approx(1.0)
    above_hazard = env.start + 1  # row 2, col 1: the hazard is below
    expected = {target: p for p, target, _ in env.transitions(above_hazard, 1)}
    right, up, down, left = above_hazard + 1, above_hazard - 5, above_hazard + 5, env.start
    assert expected == pytest.approx({right: 0.925, up: 0.025, down: 0.025, left: 0.025})
    env.reset(seed=0)
    counts: dict[int, int] = {}
    for _ in range(4000):
        env.cell, env.steps = above_hazard, 0
        env.step(1)
        counts[env.cell] = counts.get(env.cell, 0) + 1
    for target, p in expected.items():  # 4.5 binomial standard errors
        assert abs(counts.get(target, 0) / 4000 - p) < 4.5 * np.sqrt(p * (1 - p) / 4000)


def test_a_fall_ends_the_episode_with_the_hazard_penalty_and_long_episodes_are_truncated():
    env = SlipperyGridEnv(slip=0.0, max_steps=3)
    env.reset(seed=0)
    env.cell = env.start + 1
    _, reward, terminated, truncated, info = env.step(2)  # down, into the hazard
    assert (reward, terminated, truncated, info["hazard"]) == (-16.0, True, False, True)
    env.reset()
    results = [env.step(3) for _ in range(3)]  # left, into the border: stays put
    assert [r[3] for r in results] == [False, False, True] and not any(r[2] for r in results)


@pytest.mark.parametrize("beta", [-0.5, -0.1, 0.0, 0.3])
def test_dp_value_is_the_best_of_every_stationary_policy(beta):
    env = SlipperyGridEnv(TINY, slip=0.2)
    values, greedy = grid_dp.solve(env, beta)
    cells = [c for c in range(env.n_cells) if not env.terminal(c)]
    best = -np.inf
    for actions in itertools.product(range(4), repeat=len(cells)):
        policy = np.zeros(env.n_cells, dtype=int)
        policy[cells] = actions
        best = max(best, grid_dp.policy_value(env, policy, beta)[env.start])
    assert values[env.start] == pytest.approx(best, abs=1e-8)
    np.testing.assert_allclose(grid_dp.policy_value(env, greedy, beta)[cells], values[cells], atol=1e-8)


def test_the_default_layout_switches_route_at_a_known_beta():
    env = SlipperyGridEnv()
    routes = {beta: grid_dp.route_name(env, grid_dp.solve(env, beta)[1]) for beta in (0.3, 0.0, -0.1, -0.2, -0.5)}
    assert routes == {0.3: "short", 0.0: "short", -0.1: "short", -0.2: "safe", -0.5: "safe"}
    low, high = -0.2, -0.1  # bisection: the switch
    for _ in range(12):
        middle = (low + high) / 2
        low, high = (middle, high) if grid_dp.route_name(env, grid_dp.solve(env, middle)[1]) == "safe" else (low, middle)
    assert -0.1317 < low < high < -0.1315


def sampled_returns(env: SlipperyGridEnv, probabilities: np.ndarray, episodes: int, rng: np.random.Generator) -> np.ndarray:
    """The returns of ``episodes`` episodes of the stochastic policy ``probabilities[cell]`` on ``env``."""
    env.reset(seed=int(rng.integers(2**31)))
    returns = np.empty(episodes)
    for episode in range(episodes):
        env.reset()
        total, done = 0.0, False
        while not done:
            _, reward, terminated, truncated, _ = env.step(rng.choice(4, p=probabilities[env.cell]))
            total, done = total + reward, terminated or truncated
        returns[episode] = total
    return returns


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_the_value_of_a_stochastic_policy_matches_its_sampled_returns(seed):
    env = SlipperyGridEnv(TINY, slip=0.2, max_steps=10_000)
    rng = np.random.default_rng(seed)
    beta, episodes = -0.1, 6000
    probabilities = 0.5 * rng.dirichlet(np.ones(4), size=env.n_cells) + 0.5 * np.eye(4)[grid_dp.solve(env, beta)[1]]
    value, mean, second, fourth = (grid_dp.policy_value(env, probabilities, k * beta)[env.start] for k in (1, 0, 2, 4))
    # exp(beta R)'s 2nd and 4th moments are finite (exp(2 beta V_2beta), exp(4 beta V_4beta)): the sampled certainty
    # equivalent has a finite variance, and so has its own estimate of it. (At beta = -0.3 neither is: the test used
    # to pass at one seed by luck.)
    assert np.isfinite(second) and np.isfinite(fourth)
    deterministic = np.argmax(probabilities, axis=1)
    one_hot = np.eye(4)[deterministic]
    np.testing.assert_allclose(grid_dp.policy_value(env, one_hot, beta), grid_dp.policy_value(env, deterministic, beta))
    returns = sampled_returns(env, probabilities, episodes, rng)
    shift = float(returns.max())  # exp(beta (R - max R)) <= 1 (beta < 0: >= 1; in range either way here)
    weights = np.exp(beta * (returns - shift))
    sampled = shift + np.log(weights.mean()) / beta
    # The delta method: the certainty equivalent's standard error is std(w) / (sqrt(n) |beta| mean(w)), from the sample;
    # the DP's moments give it exactly, and the sample's estimate is within a factor 1.5 of that.
    standard_error = weights.std() / (np.sqrt(episodes) * abs(beta) * weights.mean())
    exact = np.sqrt(np.exp(2 * beta * second) - np.exp(2 * beta * value)) / (
        np.sqrt(episodes) * abs(beta) * np.exp(beta * value)
    )
    assert exact / 1.5 < standard_error < 1.5 * exact
    assert abs(sampled - value) < 4 * standard_error
    assert abs(returns.mean() - mean) < 4 * returns.std() / np.sqrt(episodes)  # the DP at beta = 0 is the mean
    assert value < mean - 1.0  # risk aversion: below the mean (-9.7 against -7.8 at seed 0)


def test_the_truncated_value_approaches_the_untruncated_one_and_counts_only_its_steps():
    env = SlipperyGridEnv(TINY, slip=0.2)
    _, policy = grid_dp.solve(env, -0.3)
    full = grid_dp.policy_value(env, policy, -0.3)
    np.testing.assert_allclose(grid_dp.policy_value(env, policy, -0.3, horizon=200), full, atol=1e-9)
    stay = np.zeros(env.n_cells, dtype=int)  # up, into the border: never ends
    assert grid_dp.policy_value(env, stay, -0.3)[env.start] == -np.inf
    assert grid_dp.policy_value(SlipperyGridEnv(TINY, slip=0.0), stay, -0.3, horizon=7)[env.start] == pytest.approx(-7.0)
    assert grid_dp.policy_value(SlipperyGridEnv(TINY, slip=0.0), stay, 0.0, horizon=7)[env.start] == pytest.approx(-7.0)
