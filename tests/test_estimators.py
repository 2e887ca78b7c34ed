"""
The estimators, proven against exact gradients on a tiny MDP whose every trajectory is enumerated
(tests/tiny_mdp.py), through the real SB3 policy class and, by sampling, the algorithm's own loss.
"""

import copy
import dataclasses

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env

from sb3_rsreinforce import RSReinforce
from tests import tiny_mdp
from tests.hand import reward_to_go_by_hand
from tests.tiny_mdp import HORIZON, TinyMDPEnv

GAMMA = 0.9
BETAS = [-1.0, -0.3, 0.2, 1.0]


def tabular_model(**kwargs) -> RSReinforce:
    """RSReinforce on the tiny MDP with a tabular softmax policy, set to a fixed, non-uniform point."""
    kwargs = {"gamma": GAMMA, "seed": 0, "policy_kwargs": {"net_arch": []}, **kwargs}
    model = RSReinforce("MlpPolicy", kwargs.pop("env", TinyMDPEnv()), **kwargs)
    tiny_mdp.set_policy_point(model.policy)
    return model


def exact_policy():
    """A float64 copy of the tabular policy, for exact computations."""
    return copy.deepcopy(tabular_model().policy).double()


def enumerated_weights(beta: float, gamma: float = GAMMA, **options) -> np.ndarray:
    """Our code's per-step weights (times gamma^t when asked) for every trajectory of the tiny MDP."""
    return tiny_mdp.estimator_weights(beta, gamma, **options)


def test_enumeration_is_a_probability_distribution():
    policy = exact_policy()
    with th.no_grad():
        probability = tiny_mdp.trajectory_probabilities(policy, tiny_mdp.trajectories())
    assert len(probability) == 512 and float(probability.sum()) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("beta", BETAS)
def test_whole_episode_estimator_is_the_exact_gradient(beta):
    policy = exact_policy()
    exact = tiny_mdp.exact_gradient(policy, beta, GAMMA)
    estimate = tiny_mdp.expected_estimate(policy, enumerated_weights(beta, estimator="episode"))
    np.testing.assert_allclose(estimate, exact, rtol=1e-6, atol=1e-9)
    # ...while the paper's reward-to-go form is not (more than 1% off at these betas).
    paper = tiny_mdp.expected_estimate(policy, enumerated_weights(beta))
    assert np.linalg.norm(paper - exact) > 0.01 * np.linalg.norm(exact)


def test_at_beta_zero_reward_to_go_is_the_exact_gradient_of_the_expected_return():
    policy = exact_policy()
    # Undiscounted: REINFORCE with reward-to-go is exact.
    np.testing.assert_allclose(
        tiny_mdp.expected_estimate(policy, enumerated_weights(0.0, gamma=1.0)),
        tiny_mdp.exact_gradient(policy, 0.0, 1.0),
        rtol=1e-6,
        atol=1e-9,
    )
    # Discounted: exact with gamma^t weighting (Algorithm 1, line 8), not without.
    exact = tiny_mdp.exact_gradient(policy, 0.0, GAMMA)
    with_gamma_t = tiny_mdp.expected_estimate(policy, enumerated_weights(0.0, gamma_t_weighting=True))
    np.testing.assert_allclose(with_gamma_t, exact, rtol=1e-6)
    assert np.linalg.norm(tiny_mdp.expected_estimate(policy, enumerated_weights(0.0)) - exact) > 0.01 * np.linalg.norm(exact)


@pytest.mark.parametrize("beta", [-1.0, 0.0, 0.5])
def test_gamma_t_option_matches_its_closed_form(beta):
    # Closed form, written out by hand: E[sum_t gamma^t * w(R_t) * grad log pi(a_t|s_t)], w(R) = beta exp(beta R)
    # (or R at beta == 0), R_t the reward-to-go; and the same with R(tau) for the whole-episode estimator.
    policy = exact_policy()
    table = tiny_mdp.trajectories()
    discount = GAMMA ** np.arange(HORIZON)
    rtg = np.array([reward_to_go_by_hand(episode, GAMMA) for episode in table.rewards])
    episode = np.repeat(rtg[:, :1], HORIZON, axis=1)
    for estimator, returns in (("reward_to_go", rtg), ("episode", episode)):
        hand = discount * (returns if beta == 0 else beta * np.exp(beta * returns))
        np.testing.assert_allclose(enumerated_weights(beta, estimator=estimator, gamma_t_weighting=True), hand, rtol=1e-12)
        np.testing.assert_allclose(
            tiny_mdp.expected_estimate(policy, enumerated_weights(beta, estimator=estimator, gamma_t_weighting=True)),
            tiny_mdp.expected_estimate(policy, hand),
            rtol=1e-12,
        )


@pytest.mark.parametrize("beta", [-1.0, 0.0, 0.2])
@pytest.mark.parametrize(("estimator", "gamma_t"), [("reward_to_go", False), ("reward_to_go", True), ("episode", False)])
def test_a_state_dependent_baseline_leaves_the_expectation_unchanged(beta, estimator, gamma_t):
    policy = exact_policy()
    table = tiny_mdp.trajectories()
    plain = tiny_mdp.expected_estimate(policy, enumerated_weights(beta, estimator=estimator, gamma_t_weighting=gamma_t))
    discount = GAMMA ** np.arange(HORIZON) if gamma_t else np.ones(HORIZON)
    state_baseline = np.array([0.7, -1.3])[table.states] * discount
    with_baseline = enumerated_weights(beta, estimator=estimator, gamma_t_weighting=gamma_t) - state_baseline
    np.testing.assert_allclose(tiny_mdp.expected_estimate(policy, with_baseline), plain, rtol=1e-9, atol=1e-12)
    constant = enumerated_weights(beta, estimator=estimator, gamma_t_weighting=gamma_t, baseline=2.5)
    raw = enumerated_weights(beta, estimator=estimator, gamma_t_weighting=gamma_t)
    np.testing.assert_allclose(raw - constant, 2.5 * discount[None, :] * np.ones_like(raw), rtol=1e-12)  # subtracted
    np.testing.assert_allclose(tiny_mdp.expected_estimate(policy, constant), plain, rtol=1e-9, atol=1e-12)


class GradientRecorder(th.optim.SGD):
    """An 'optimizer' that keeps every gradient it is given and never changes the parameters."""

    def __init__(self, params):
        super().__init__(params, lr=0.0)
        self.gradients: list[np.ndarray] = []

    def step(self, closure=None):
        self.gradients.append(
            th.cat([p.grad.reshape(-1) for group in self.param_groups for p in group["params"]]).double().numpy()
        )


def sampled_loss_gradients(n_batches: int, **kwargs) -> np.ndarray:
    """Gradients of the algorithm's own loss on ``n_batches`` sampled batches of 10 episodes, policy fixed."""
    env = make_vec_env(TinyMDPEnv, n_envs=10, seed=kwargs.pop("seed", 0))
    model = tabular_model(env=env, n_episodes=10, **kwargs)
    recorder = GradientRecorder(model.policy.action_net.parameters())
    model.policy.optimizer = recorder
    model.learn(n_batches * 10 * HORIZON)
    assert len(recorder.gradients) == n_batches
    return np.array(recorder.gradients)


@pytest.mark.slow
@pytest.mark.parametrize(
    "options",
    [
        {"estimator": "reward_to_go"},
        {"estimator": "episode"},
        {"estimator": "reward_to_go", "gamma_t_weighting": True},
        {"estimator": "episode", "loss_normalization": "episode", "baseline": -0.6},
    ],
    ids=["reward_to_go", "episode", "reward_to_go-gamma_t", "episode-per_episode-constant"],
)
def test_the_algorithms_own_loss_has_the_exact_expectation(options):
    beta = -1.0
    gradients = sampled_loss_gradients(600, beta=beta, **options)
    estimator = options["estimator"]
    gamma_t_weighting = options.get("gamma_t_weighting", False)
    exact_estimate = tiny_mdp.expected_estimate(
        exact_policy(), enumerated_weights(beta, estimator=estimator, gamma_t_weighting=gamma_t_weighting)
    )
    # Every episode has HORIZON steps, so both normalisations make the loss -(1 / (10 * HORIZON)) * sum over
    # 10 episodes: its expected gradient is -E[estimate] / HORIZON.
    expected = -exact_estimate / HORIZON
    mean = gradients.mean(axis=0)
    standard_error = gradients.std(axis=0, ddof=1) / np.sqrt(len(gradients))
    # Tolerance: 4.5 standard errors per component (6 components; a false alarm has probability < 1e-4).
    assert np.all(np.abs(mean - expected) < 4.5 * standard_error), (mean, expected, standard_error)
    # The test can tell the estimators apart: the reward-to-go and whole-episode expectations differ by many
    # standard errors at beta = -1 (8.8 to 11.0 of them with these 600 batches, when this was written).
    other = "episode" if estimator == "reward_to_go" else "reward_to_go"
    other_expected = -tiny_mdp.expected_estimate(exact_policy(), enumerated_weights(beta, estimator=other))
    assert np.max(np.abs(mean - other_expected / HORIZON) / standard_error) > 6


@pytest.mark.slow
def test_value_baseline_fits_the_exact_target_and_reduces_the_gradient_variance():
    beta = -0.5
    env = make_vec_env(TinyMDPEnv, n_envs=10, seed=1)
    model = tabular_model(env=env, beta=beta, n_episodes=10, baseline="value", learning_rate=lambda p: 0.02 * p)
    # Fit the value head alone (policy fixed): its MSE target is the weight w_t. The learning rate decays to 0.
    model.policy.optimizer = th.optim.Adam(model.policy.value_net.parameters(), lr=0.02)
    # 1000 batches: 1.4% off the target when this was written; the untrained value head, at [-0.81, 0.59] against
    # [-0.25, -0.33], is 276% off (measured), against the tolerance of 3%
    model.learn(1000 * 10 * HORIZON)
    with th.no_grad():
        fitted = model.policy.predict_values(th.eye(2)).flatten().numpy()
    target = tiny_mdp.value_fixed_point(exact_policy(), enumerated_weights(beta))
    np.testing.assert_allclose(fitted, target, atol=0.03 * np.max(np.abs(target)))

    # Gradient variance of the same fixed policy, with the fitted baseline and without any.
    variances = {}
    for baseline in ("value", None):
        recorder = GradientRecorder(model.policy.action_net.parameters())
        model.policy.optimizer = recorder
        model.weight_options = dataclasses.replace(model.weight_options, baseline=baseline)
        model.learn(400 * 10 * HORIZON)  # the variance ratio was 0.33 with 400 batches each
        variances[baseline] = np.trace(np.cov(np.array(recorder.gradients).T))
    print(f"gradient variance per batch: {variances}")
    assert variances["value"] < 0.5 * variances[None], variances
