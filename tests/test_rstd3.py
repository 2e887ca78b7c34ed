"""RSTD3: TD3 exactly at beta = 0, TD3's positional order, the optimum it learns where the answer is known, SB3's
contract and clear errors."""

import math

import numpy as np
import pytest
import torch as th
from stable_baselines3 import TD3
from stable_baselines3.common.env_util import make_vec_env

from sb3_rsreinforce import RSTD3
from sb3_rsreinforce.common.errors import ExponentialWeightError
from sb3_rsreinforce.envs import GaussianChoiceEnv

SMALL = {
    "learning_starts": 100, "buffer_size": 5000, "batch_size": 32, "seed": 3, "device": "cpu",
    "policy_kwargs": {"net_arch": [16]},
}  # fmt: skip


def test_at_beta_zero_rstd3_is_td3_seed_for_seed():
    ours = RSTD3("MlpPolicy", "Pendulum-v1", beta=0.0, **SMALL).learn(250)
    theirs = TD3("MlpPolicy", "Pendulum-v1", **SMALL).learn(250)
    for mine, reference in zip(ours.policy.parameters(), theirs.policy.parameters(), strict=True):
        assert th.equal(mine, reference)
    assert ours._n_updates == theirs._n_updates == 150


def test_td3s_positional_call_means_the_same_for_rstd3():
    arguments = ("MlpPolicy", "Pendulum-v1", 5e-4, 2000, 50, 16, 0.02, 0.9, 2, 3, None, None, None, False, 1, 3, 0.1, 0.3)
    names = ("learning_rate", "buffer_size", "learning_starts", "batch_size", "tau", "gamma", "gradient_steps")
    names += ("policy_delay", "target_policy_noise", "target_noise_clip")
    td3, rstd3 = TD3(*arguments), RSTD3(*arguments)
    assert [getattr(rstd3, name) for name in names] == [getattr(td3, name) for name in names] == [
        5e-4, 2000, 50, 16, 0.02, 0.9, 3, 3, 0.1, 0.3
    ]  # fmt: skip
    assert rstd3.train_freq == td3.train_freq and rstd3.beta == -0.01


@pytest.mark.slow
def test_rstd3_learns_the_gaussian_choices_risk_averse_optimum():
    # One step: the target is the reward, so the LinEx critic is the certainty equivalent a + (beta/2)(noise (1+a)/2)^2
    # of each action, and TD3's actor takes its argmax, -1 - 1/beta = -0.5 at beta -2 (TD3: the mean's, 1).
    env = make_vec_env(GaussianChoiceEnv, n_envs=1, seed=0, env_kwargs={"horizon": 1})
    kwargs = {**SMALL, "batch_size": 64, "seed": 0, "gamma": 0.0, "policy_kwargs": {"net_arch": [32, 32]}}
    model = RSTD3("MlpPolicy", env, beta=-2.0, **kwargs).learn(1500)
    action = model.predict(np.zeros((1, 1), dtype=np.float32), deterministic=True)[0].item()
    # The window, from the criterion: CE(a) = a - (1 + a)^2 here, so |a - a*| < 0.2 is a certainty equivalent within
    # 0.04 of the optimum's -0.75, 2% of the way to the risk-neutral action's -3 (a regret share of 0.018). Untrained
    # at seed 0: -0.179, 0.321 away (CE -0.85), outside it. Seeds 0-9 at 1500 steps:
    # -0.37, -0.55, -0.44, -0.47, -0.61, -0.26, -0.48, -0.49, -0.32, -0.43 (9 of 10 inside; at 2500, 9 of 10 too).
    assert abs(action - GaussianChoiceEnv(horizon=1).optimal_action(-2.0)) < 0.2


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"beta": math.inf}, ValueError, "beta must be a finite real number"),
        ({"beta": None}, TypeError, "beta"),
        ({"cvar_alpha": 0.0}, ValueError, r"cvar_alpha must be in \(0, 1\]"),
        ({"gamma": 1.5}, ValueError, r"gamma must be in \[0.0, 1.0\]"),
    ],
)
def test_bad_input_raises_at_construction(kwargs, error, match):
    with pytest.raises(error, match=match):
        RSTD3("MlpPolicy", "Pendulum-v1", **kwargs)


def test_save_load_keeps_beta_and_the_networks_and_the_run_reaches_tensorboard(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    model = RSTD3("MlpPolicy", "Pendulum-v1", beta=-0.2, tensorboard_log=str(tmp_path / "tb"), **SMALL)
    model.learn(250, log_interval=1)
    model.save(tmp_path / "model")
    loaded = RSTD3.load(tmp_path / "model")
    assert loaded.beta == -0.2 and loaded.policy_delay == 2
    observations = np.random.default_rng(0).normal(size=(8, 3)).astype(np.float32)
    np.testing.assert_array_equal(
        model.predict(observations, deterministic=True)[0], loaded.predict(observations, deterministic=True)[0]
    )
    [run] = (tmp_path / "tb").iterdir()
    events = EventAccumulator(str(run), size_guidance={"scalars": 0})
    events.Reload()
    tags = set(events.Tags()["scalars"])
    assert {"rollout/ep_rew_certainty_equiv", "train/grad_norm", "train/beta", "train/actor_loss"} <= tags
    assert run.name.startswith("RSTD3_")


def test_a_critic_error_whose_exponential_overflows_is_a_clear_error_not_a_nan():
    env = make_vec_env(GaussianChoiceEnv, n_envs=1, seed=0, env_kwargs={"horizon": 1, "noise": 1e3})
    model = RSTD3("MlpPolicy", env, beta=-1.0, **SMALL)
    with pytest.raises(ExponentialWeightError, match="critic error"):
        model.learn(300)
    assert all(th.isfinite(p).all() for p in model.policy.parameters())
