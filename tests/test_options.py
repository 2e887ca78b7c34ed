"""Every estimator option composes with the others, with rescale_weights, several envs and beta == 0."""

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

from sb3_rsreinforce import RSReinforce
from tests.envs import AlternatingEnv
from tests.hand import reward_to_go_by_hand

GAMMA = 0.9


def hand_step_terms(rewards, lengths, beta, estimator, baseline, rescale_weights, gamma_t_weighting, loss_normalization):
    """Weights, discounts and loss coefficients written out by hand, episode by episode."""
    returns, discounts, coefficients, start = [], [], [], 0
    for length in lengths:
        episode = rewards[start : start + length]
        to_go = reward_to_go_by_hand(episode, GAMMA)
        returns += to_go if estimator == "reward_to_go" else [to_go[0]] * length
        discounts += [GAMMA**t if gamma_t_weighting else 1.0 for t in range(length)]
        coefficients += [1 / sum(lengths) if loss_normalization == "step" else 1 / (len(lengths) * length)] * length
        start += length
    returns = np.array(returns)
    weights = returns if beta == 0 else beta * np.exp(beta * returns)
    if baseline == "beta":  # centred weights, by expm1 (beta * expm1(beta * R) / beta^2 -> R at beta == 0)
        weights = returns if beta == 0 else beta * np.expm1(beta * returns)
    else:
        weights = weights - (baseline if isinstance(baseline, float) else 0.0)
    scale = np.max(np.abs(weights)) if rescale_weights else 1.0  # of the weights less the constant baseline
    return weights / scale, np.array(discounts), np.array(coefficients)


class LossChecker(BaseCallback):
    """At each rollout's end, checks the buffer against the hand computation and predicts train()'s losses."""

    def __init__(self, options):
        super().__init__()
        self.options = options
        self.expected: list[tuple[float, float]] = []
        self.logged: list[tuple[float, float]] = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        self._read_logged()

    def _on_training_end(self) -> None:
        self._read_logged()

    def _read_logged(self) -> None:
        values = self.model.logger.name_to_value
        if "train/policy_loss" in values and len(self.logged) < len(self.expected):
            self.logged.append((values["train/policy_loss"], values.get("train/value_loss", 0.0)))

    def _on_rollout_end(self) -> None:
        batch = self.model.rollout_buffer.get()
        weights, discounts, coefficients = hand_step_terms(batch.rewards, batch.episode_lengths, **self.options)
        np.testing.assert_allclose(batch.weights, weights, rtol=1e-10)
        np.testing.assert_allclose(batch.gamma_t_factors, discounts, rtol=1e-12)
        np.testing.assert_allclose(batch.loss_coefficients, coefficients, rtol=1e-12)
        with th.no_grad():
            values, log_prob, _ = self.model.policy.evaluate_actions(batch.observations, batch.actions)
        values = values.flatten().double().numpy()
        log_prob = log_prob.double().numpy()
        advantages = weights - values if self.options["baseline"] == "value" else weights
        policy_loss = -np.sum(coefficients * discounts * advantages * log_prob)
        value_loss = np.sum(coefficients * (values - weights) ** 2) if self.options["baseline"] == "value" else 0.0
        self.expected.append((policy_loss, value_loss))


CASES = [
    # estimator, baseline, rescale, gamma_t, normalization, beta
    ("reward_to_go", None, False, False, "step", -0.5),
    ("episode", None, True, False, "episode", -0.5),
    ("reward_to_go", 3.0, True, True, "episode", 0.4),
    ("episode", "value", False, True, "step", -0.5),
    ("reward_to_go", "value", True, False, "episode", 0.0),
    ("episode", 2.0, False, False, "step", 0.0),
    ("reward_to_go", None, True, True, "step", 0.0),
    ("episode", "value", True, True, "episode", 1.0),
    ("reward_to_go", "beta", False, False, "step", -0.5),
    ("episode", "beta", True, True, "episode", 0.4),
    ("reward_to_go", "beta", False, False, "episode", 0.0),
]


@pytest.mark.parametrize(("estimator", "baseline", "rescale", "gamma_t", "normalization", "beta"), CASES)
def test_options_compose(estimator, baseline, rescale, gamma_t, normalization, beta):
    options = {
        "beta": beta,
        "estimator": estimator,
        "baseline": baseline,
        "rescale_weights": rescale,
        "gamma_t_weighting": gamma_t,
        "loss_normalization": normalization,
    }
    model = RSReinforce(
        "MlpPolicy",
        make_vec_env(AlternatingEnv, n_envs=2, seed=0),
        beta=beta,
        gamma=GAMMA,
        n_episodes=4,
        estimator=estimator,
        baseline=baseline,
        rescale_weights=rescale,
        gamma_t_weighting=gamma_t,
        loss_normalization=normalization,
        seed=0,
    )
    checker = LossChecker(options)
    model.learn(60, callback=checker)
    assert len(checker.expected) == len(checker.logged) >= 4
    np.testing.assert_allclose(checker.logged, checker.expected, rtol=1e-5, atol=1e-7)
    lengths = np.unique(model.rollout_buffer.get().episode_lengths)
    assert set(lengths) == {1, 3}  # both episode lengths, so the two normalisations differ
    if baseline == "value":
        assert checker.logged[-1][1] > 0


def test_value_baseline_trains_the_value_head_and_nothing_else_does():
    for baseline, should_change in (("value", True), (None, False), (1.5, False)):
        model = RSReinforce("MlpPolicy", AlternatingEnv(), baseline=baseline, n_episodes=2, seed=0)
        before = [p.clone() for p in model.policy.value_net.parameters()]
        model.learn(40)
        changed = any(not th.equal(p, q) for p, q in zip(before, model.policy.value_net.parameters(), strict=True))
        assert changed is should_change, baseline


def test_options_round_trip_through_save_and_load(tmp_path):
    model = RSReinforce(
        "MlpPolicy",
        AlternatingEnv(),
        estimator="episode",
        baseline="value",
        vf_coef=0.25,
        gamma_t_weighting=True,
        loss_normalization="episode",
        policy_kwargs={"net_arch": {"pi": [8], "vf": [8]}},
        n_episodes=2,
    )
    model.learn(20)
    model.save(tmp_path / "model")
    loaded = RSReinforce.load(tmp_path / "model")
    for name in ("estimator", "baseline", "vf_coef", "gamma_t_weighting", "loss_normalization"):
        assert getattr(loaded, name) == getattr(model, name), name
    for p, q in zip(model.policy.value_net.parameters(), loaded.policy.value_net.parameters(), strict=True):
        assert th.equal(p, q)
    constant = RSReinforce("MlpPolicy", AlternatingEnv(), beta=0.0, baseline=100.0)
    constant.save(tmp_path / "constant")
    assert RSReinforce.load(tmp_path / "constant").baseline == 100.0


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"estimator": "exact"}, ValueError, "estimator must be one of 'reward_to_go', 'episode'"),
        ({"estimator": None}, ValueError, "estimator"),
        ({"baseline": "critic"}, ValueError, "baseline must be None, 'none', 'beta', 'value' or a finite real number"),
        ({"baseline": True}, ValueError, "baseline"),
        ({"baseline": float("nan")}, ValueError, "baseline"),
        ({"loss_normalization": "batch"}, ValueError, "loss_normalization must be one of 'step', 'episode'"),
        ({"gamma_t_weighting": "yes"}, TypeError, "gamma_t_weighting must be True or False"),
        ({"vf_coef": -1.0}, ValueError, "vf_coef"),
    ],
)
def test_bad_options_raise_at_construction(kwargs, error, match):
    with pytest.raises(error, match=match):
        RSReinforce("MlpPolicy", "CartPole-v1", **kwargs)


def test_none_string_means_no_baseline():
    assert RSReinforce("MlpPolicy", "CartPole-v1", baseline="none").baseline is None
