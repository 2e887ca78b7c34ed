import math

import numpy as np
import pytest
import torch as th

from sb3_rsreinforce.common.errors import ExponentialWeightError
from sb3_rsreinforce.common.weights import exponential_weights, reward_to_go


def test_reward_to_go_by_hand():
    # Two episodes: [1, 2, 3] and [4, 5], gamma = 0.5.
    # Episode 1: R2 = 3, R1 = 2 + 0.5 * 3 = 3.5, R0 = 1 + 0.5 * 3.5 = 2.75. Episode 2: R1 = 5, R0 = 4 + 2.5 = 6.5.
    returns = reward_to_go(np.array([1, 2, 3, 4, 5], dtype=np.float32), [3, 2], gamma=0.5)
    assert returns.dtype == np.float64
    np.testing.assert_allclose(returns, [2.75, 3.5, 3.0, 6.5, 5.0], rtol=0, atol=1e-12)


def test_reward_to_go_gamma_extremes():
    rewards = np.array([1.0, -2.0, 4.0])
    np.testing.assert_allclose(reward_to_go(rewards, [3], gamma=1.0), [3.0, 2.0, 4.0])
    np.testing.assert_allclose(reward_to_go(rewards, [3], gamma=0.0), rewards)
    # One-step episodes: each step's return is its own reward, nothing leaks across episodes.
    np.testing.assert_allclose(reward_to_go(rewards, [1, 1, 1], gamma=0.99), rewards)


def test_reward_to_go_is_not_fooled_by_float32_rewards():
    # 0.99 is not a float32 number; the returns are float64 sums of the rewards as given.
    returns = reward_to_go(np.full(100, 0.1, dtype=np.float32), [100], gamma=0.99)
    expected = sum(0.99**k * float(np.float32(0.1)) for k in range(100))
    assert returns[0] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("lengths", [[2, 2], [3, 0, 2], [5, -0]])
def test_reward_to_go_rejects_bad_lengths(lengths):
    with pytest.raises(ValueError, match="episode_lengths"):
        reward_to_go(np.ones(5), lengths, gamma=0.9)


def test_exponential_weights_by_hand():
    returns = np.array([2.75, 3.5, 3.0, 6.5, 5.0])
    for beta in (-0.5, -0.01, 0.01, 0.3):
        expected = [beta * math.exp(beta * r) for r in returns]
        np.testing.assert_allclose(exponential_weights(returns, beta), expected, rtol=1e-14)


def test_beta_zero_is_reinforce():
    returns = np.array([2.75, -3.5, 0.0])
    np.testing.assert_array_equal(exponential_weights(returns, 0.0), returns)


def test_small_beta_is_reinforce_with_constant_baseline():
    # w / beta^2 = 1/beta + R + O(beta R^2): REINFORCE with baseline -1/beta, up to a positive scale.
    returns = np.array([10.0, 20.0, 35.0])
    beta = -1e-6
    scaled = exponential_weights(returns, beta) / beta**2
    np.testing.assert_allclose(scaled - 1 / beta, returns, rtol=1e-4)


def test_rescale_divides_by_the_largest_magnitude():
    returns = np.array([1.0, 2.0, 4.0])
    for beta in (-0.7, 0.7, 0.0):
        plain = exponential_weights(returns, beta)
        rescaled = exponential_weights(returns, beta, rescale_weights=True)
        np.testing.assert_allclose(rescaled, plain / np.max(np.abs(plain)), rtol=1e-14)
        assert np.max(np.abs(rescaled)) == pytest.approx(1.0)


@pytest.mark.parametrize(("beta", "returns", "what"), [(1.0, [10.0, 100.0], "overflow"), (-10.0, [200.0, 250.0], "underflow")])
def test_out_of_range_weights_raise_unless_rescaled(beta, returns, what):
    # exp(100) > float32 max (3.4e38); -10 * exp(-2000) is 0 even in float64.
    with pytest.raises(ExponentialWeightError, match=what) as info:
        exponential_weights(np.array(returns), beta)
    message = str(info.value)
    assert f"beta={beta}" in message and "rescale_weights=True" in message
    assert f"max |beta * R_t| = {max(abs(beta * r) for r in returns):.6g}" in message

    rescaled = exponential_weights(np.array(returns), beta, rescale_weights=True)
    assert np.all(np.isfinite(rescaled)) and np.max(np.abs(rescaled)) == 1.0
    # The ratio between the two weights is exp(beta * (R_0 - R_1)), computed without overflow.
    assert rescaled[0] / rescaled[1] == pytest.approx(math.exp(beta * (returns[0] - returns[1])), rel=1e-9)


def test_extreme_beta_and_returns_with_rescale():
    returns = np.array([-1e6, 0.0, 1e6])
    for beta in (-50.0, 50.0):
        weights = exponential_weights(returns, beta, rescale_weights=True)
        assert np.all(np.isfinite(weights))
        assert np.max(np.abs(weights)) == 1.0
        # exp(beta * (R - R_extreme)): 1 at the extreme return, the others underflow to a zero of beta's sign
        expected = np.array([1.0, 0.0, 0.0]) if beta < 0 else np.array([0.0, 0.0, 1.0])
        np.testing.assert_array_equal(np.abs(weights), expected)
        assert np.all(np.signbit(weights) == (beta < 0))


def test_largest_float32_weight_is_accepted():
    assert np.isfinite(np.float32(exponential_weights(np.array([88.0]), 1.0)[0]))


def test_non_finite_returns_raise():
    with pytest.raises(ExponentialWeightError, match="non-finite"):
        exponential_weights(np.array([1.0, np.nan]), -0.1)


def test_centred_weights_are_the_weights_less_the_baseline_over_their_largest_magnitude_by_hand():
    from sb3_rsreinforce.common.weights import centred_weights

    # b = beta: w - b = beta * expm1(beta R) = 0.5 (1 - exp(-R / 2)) at beta -0.5
    weights, log_scale = centred_weights(np.array([0.0, 1.0, 2.0]), -0.5, -0.5)
    by_hand = 0.5 * (1 - np.exp(-np.array([0.0, 1.0, 2.0]) / 2))
    np.testing.assert_allclose(weights, by_hand / by_hand.max(), rtol=1e-12)
    assert log_scale == pytest.approx(np.log(by_hand.max()))
    # another constant: w - b = 0.5 exp(R / 2) - 2 at beta 0.5
    weights, log_scale = centred_weights(np.array([-2.0, 1.0, 4.0]), 0.5, 2.0)
    by_hand = 0.5 * np.exp(np.array([-2.0, 1.0, 4.0]) / 2) - 2.0
    np.testing.assert_allclose(weights, by_hand / np.abs(by_hand).max(), rtol=1e-12)
    # returns whose beta * R float32 cannot hold, either way: the centred weights stay in [-1, 1], not inf or NaN
    for beta, returns in ((-0.01, np.array([2e4, 2.1e4])), (0.01, np.array([2e4, 2.1e4]))):
        weights, _ = centred_weights(returns, beta, beta)
        assert np.all(np.isfinite(weights)) and np.abs(weights).max() == 1.0
    weights, _ = centred_weights(np.array([2e4, 2.1e4]), 0.01, 0.01)
    assert weights[0] == pytest.approx(np.exp(-10.0), rel=1e-9)  # exp(beta (R - R_max)): the differences are kept
    np.testing.assert_array_equal(centred_weights(np.zeros(3), -0.5, -0.5)[0], np.zeros(3))  # w = b everywhere
    np.testing.assert_allclose(centred_weights(np.array([1.0, 3.0]), 0.0, 2.0)[0], [-1.0, 1.0])  # beta 0: R - b


def test_rescaled_weights_with_the_default_baseline_train_on_huge_returns_and_say_when_the_baseline_swamps_them():
    import gymnasium as gym
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_rsreinforce import RSReinforce

    class Huge(gym.Wrapper):
        def step(self, action):
            observation, reward, terminated, truncated, info = self.env.step(action)
            return observation, 1e4 * reward, terminated, truncated, info

    env = make_vec_env("CartPole-v1", wrapper_class=Huge, seed=0)
    with pytest.raises(ExponentialWeightError, match="Pass rescale_weights=True"):
        RSReinforce("MlpPolicy", env, beta=-0.05, n_episodes=2, seed=0).learn(200)
    model = RSReinforce("MlpPolicy", env, beta=-0.05, n_episodes=2, seed=0, rescale_weights=True)
    with pytest.warns(UserWarning, match="the baseline swamps the differences"):
        model.learn(200)
    assert abs(model.logger.name_to_value["train/weight_mean"]) <= 1.0  # in the rescaled units, as the weights
    assert all(th.isfinite(p).all() for p in model.policy.parameters())


def test_a_non_finite_return_is_the_same_clear_error_with_or_without_the_rescaled_baseline():
    from sb3_rsreinforce.common.options import WeightOptions
    from sb3_rsreinforce.common.weights import step_weights

    rewards = np.array([1.0, np.nan, 2.0])
    for options in (WeightOptions(), WeightOptions(rescale_weights=True), WeightOptions(baseline=None, rescale_weights=True)):
        with pytest.raises(ExponentialWeightError, match="non-finite returns in the batch"):
            step_weights(rewards, [3], 0.9, -0.5, options)
