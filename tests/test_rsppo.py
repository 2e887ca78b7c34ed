"""RSPPO: PPO exactly at beta = 0, the risk-sensitive advantages and targets of a rollout, learned risk
preferences, SB3's contract (save/load, action spaces, TensorBoard risk tags) and clear errors."""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import IdentityEnv, IdentityEnvBox, IdentityEnvMultiBinary, IdentityEnvMultiDiscrete
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from sb3_rsreinforce import RSPPO
from sb3_rsreinforce.common.entropic import critic_loss, linex_loss
from sb3_rsreinforce.common.errors import ExponentialWeightError
from sb3_rsreinforce.rsppo.rsppo import actor_parameters
from sb3_rsreinforce.envs import RiskyChoiceEnv

SMALL = {"n_steps": 64, "batch_size": 32, "n_epochs": 2, "seed": 3, "device": "cpu", "policy_kwargs": {"net_arch": [16]}}


def cartpole() -> gym.Env:
    return gym.make("CartPole-v1")


def test_at_beta_zero_rsppo_is_ppo_seed_for_seed():
    ours = RSPPO("MlpPolicy", make_vec_env(cartpole, n_envs=2, seed=1), beta=0.0, **SMALL).learn(512)
    theirs = PPO("MlpPolicy", make_vec_env(cartpole, n_envs=2, seed=1), **SMALL).learn(512)
    for mine, reference in zip(ours.policy.parameters(), theirs.policy.parameters(), strict=True):
        assert th.equal(mine, reference)
    np.testing.assert_array_equal(ours.rollout_buffer.advantages, theirs.rollout_buffer.advantages)
    assert ours._n_updates == theirs._n_updates == 8


@pytest.mark.parametrize("beta", [-0.5, 0.3])
def test_a_rollouts_advantages_are_the_risk_sensitive_transform_of_gae(beta):
    """One rollout from the same initial policy: PPO's GAE A becomes expm1(beta A) / beta, standardised over the
    whole rollout with normalize_advantage (not per minibatch, as PPO does); the critic's target stays GAE's."""
    kwargs = {**SMALL, "n_epochs": 1}
    first_theirs = PPO("MlpPolicy", make_vec_env(cartpole, n_envs=2, seed=1), **kwargs).learn(64)
    gae = first_theirs.rollout_buffer.advantages
    transformed = np.expm1(beta * gae) / beta
    for normalize in (False, True):
        env = make_vec_env(cartpole, n_envs=2, seed=1)
        ours = RSPPO("MlpPolicy", env, beta=beta, normalize_advantage=normalize, **kwargs).learn(64).rollout_buffer
        expected = (transformed - transformed.mean()) / (transformed.std() + 1e-8) if normalize else transformed
        np.testing.assert_allclose(ours.advantages, expected, rtol=1e-5, atol=1e-6)
        np.testing.assert_array_equal(ours.returns, first_theirs.rollout_buffer.returns)  # GAE's
    assert not np.allclose(transformed, gae)  # beta matters at these advantages


def test_max_grad_norm_clips_the_actors_gradient_alone_unless_minibatch_rescaling(monkeypatch):
    """The critic's LinEx gradient grows as exp(beta u): clipped with the actor's, one large critic error would
    shrink the actor's step for its whole minibatch, and clipping it moves the critic off the certainty equivalent.
    minibatch_rescaling=True clips every parameter together, as PPO does."""
    model = RSPPO("MlpPolicy", make_vec_env(cartpole, n_envs=2, seed=1), beta=-0.5, **SMALL)
    policy = model.policy
    critic = {id(p) for module in (policy.value_net, policy.mlp_extractor.value_net) for p in module.parameters()}
    actor = actor_parameters(policy)
    assert critic and {id(p) for p in actor} == {id(p) for p in policy.parameters()} - critic
    assert {id(p) for p in actor} >= {id(p) for p in policy.action_net.parameters()}
    clipped = []
    monkeypatch.setattr(th.nn.utils, "clip_grad_norm_", lambda params, max_norm: clipped.append((list(params), max_norm)))
    model.learn(128)
    assert len(clipped) == 8  # 2 rollouts x 2 epochs x 2 minibatches
    assert all([id(p) for p in params] == [id(p) for p in actor] and max_norm == 0.5 for params, max_norm in clipped)
    clipped.clear()
    joint = RSPPO("MlpPolicy", make_vec_env(cartpole, n_envs=2, seed=1), beta=-0.5, minibatch_rescaling=True, **SMALL)
    everything = [id(p) for p in joint.policy.parameters()]
    assert len(everything) > len(actor)
    joint.learn(128)
    assert len(clipped) == 8 and all([id(p) for p in params] == everything and max_norm == 0.5 for params, max_norm in clipped)


def test_with_minibatch_rescaling_a_tiny_beta_tracks_ppo():
    """PPO's two rescalings kept, RSPPO is continuous in beta at 0: at beta = 1e-6 (beta * A ~ 1e-5) its parameters
    stay within 1e-4 of PPO's, seed for seed. Without the option the rescalings differ, and so do the parameters."""
    theirs = PPO("MlpPolicy", make_vec_env(cartpole, n_envs=2, seed=1), **SMALL).learn(512)
    for rescaling, close in ((True, True), (False, False)):
        env = make_vec_env(cartpole, n_envs=2, seed=1)
        ours = RSPPO("MlpPolicy", env, beta=1e-6, minibatch_rescaling=rescaling, **SMALL).learn(512)
        gap = max(
            (mine - reference).abs().max().item()
            for mine, reference in zip(ours.policy.parameters(), theirs.policy.parameters(), strict=True)
        )
        assert (gap < 1e-4) == close, (rescaling, gap)


def first_rollout(model: PPO) -> RolloutBuffer:
    """The model's first rollout, as collect_rollouts leaves it (steps x envs), before any update."""
    _, callback = model._setup_learn(model.n_steps * model.n_envs)
    callback.on_training_start(locals(), globals())
    model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)
    return model.rollout_buffer


def test_the_tilting_weight_multiplies_each_steps_advantage_by_the_exponential_of_its_earlier_td_errors():
    kwargs = {**SMALL, "n_epochs": 1, "gamma": 0.97, "gae_lambda": 0.9}
    beta = -0.2
    ours = first_rollout(
        RSPPO(
            "MlpPolicy",
            make_vec_env(cartpole, n_envs=2, seed=1),
            beta=beta,
            tilting_weight=True,
            normalize_advantage=False,
            **kwargs,
        )
    )
    theirs = PPO("MlpPolicy", make_vec_env(cartpole, n_envs=2, seed=1), **kwargs)
    buffer = first_rollout(theirs)  # the same rollout; recompute its TD errors from rewards and values
    with th.no_grad():
        last = theirs.policy.predict_values(th.as_tensor(theirs._last_obs)).numpy().flatten()
    next_values = np.vstack([buffer.values[1:], last])
    next_live = np.vstack([1.0 - buffer.episode_starts[1:], 1.0 - theirs._last_episode_starts])
    deltas = buffer.rewards + 0.97 * next_values * next_live - buffer.values
    weights = np.ones_like(deltas)
    for env in (0, 1):
        running = 0.0
        for t in range(len(deltas)):
            running = 0.0 if buffer.episode_starts[t, env] else running
            weights[t, env] = np.exp(beta * running)
            running += deltas[t, env]
    assert weights.min() < 0.99 or weights.max() > 1.01  # the weights are not all 1 here
    expected = weights * np.expm1(beta * buffer.advantages) / beta
    np.testing.assert_allclose(ours.advantages, expected, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("beta", [-0.7, 0.0, 0.4])
def test_the_critic_loss_is_twice_linex_and_mse_at_beta_zero(beta):
    errors = th.tensor([3.0, -2.0, 0.5, 0.0])
    expected = 2 * linex_loss(errors.numpy(), beta).mean()
    assert critic_loss(errors, beta).item() == pytest.approx(expected, rel=1e-6)
    assert critic_loss(errors, 0.0).item() == th.nn.functional.mse_loss(errors, th.zeros(4)).item()
    with pytest.raises(ExponentialWeightError, match=r"beta \* critic error reaches 100"):
        critic_loss(th.tensor([1000.0]), 0.1)


@pytest.mark.slow  # a learning test (about 1.5 CPU-seconds each)
@pytest.mark.parametrize(("beta", "prefers_risk"), [(-1.0, False), (0.0, True), (0.5, True)])
def test_the_learned_choice_follows_the_sign_of_beta(beta, prefers_risk):
    """RiskyChoiceEnv: the gamble has the higher mean (1.2 against 1.0) and, at beta = -1, the lower certainty
    equivalent (0.61 against 1.0). Untrained, P(gamble) is 0.500 (measured at the test's seed, 3): inside (0.1, 0.9),
    so neither side's threshold holds before training."""
    env = make_vec_env(RiskyChoiceEnv, n_envs=4, seed=0)
    model = RSPPO("MlpPolicy", env, beta=beta, **{**SMALL, "n_epochs": 4, "batch_size": 64}, learning_rate=3e-3)
    model.learn(4000)
    p_risky = model.policy.get_distribution(th.ones(1, 1)).distribution.probs[0, RiskyChoiceEnv.RISKY].item()
    assert (p_risky > 0.9) if prefers_risk else (p_risky < 0.1)


@pytest.mark.parametrize("make_env", [IdentityEnv, IdentityEnvBox, IdentityEnvMultiDiscrete, IdentityEnvMultiBinary])
def test_every_action_space_and_a_save_load_round_trip(make_env, tmp_path):
    env = make_vec_env(lambda: make_env(4) if make_env is not IdentityEnvBox else make_env(eps=0.5), n_envs=2, seed=0)
    model = RSPPO("MlpPolicy", env, beta=-0.2, **SMALL).learn(128)
    model.save(tmp_path / "model.zip")
    loaded = RSPPO.load(tmp_path / "model.zip", env=env, device="cpu")
    assert loaded.beta == -0.2 and loaded.cvar_alpha == 0.1
    observations = env.reset()
    np.testing.assert_array_equal(
        model.predict(observations, deterministic=True)[0], loaded.predict(observations, deterministic=True)[0]
    )
    loaded.learn(64, reset_num_timesteps=False)
    assert loaded.num_timesteps == 256


def test_the_risk_tags_reach_tensorboard(tmp_path):
    model = RSPPO("MlpPolicy", make_vec_env(cartpole, n_envs=2, seed=1), beta=-0.1, tensorboard_log=str(tmp_path), **SMALL)
    model.learn(256)
    [run] = tmp_path.iterdir()
    events = EventAccumulator(str(run), size_guidance={"scalars": 0})
    events.Reload()
    tags = set(events.Tags()["scalars"])
    assert {"rollout/ep_rew_certainty_equiv", "rollout/ep_rew_cvar", "train/beta_advantage_max"} <= tags
    assert run.name.startswith("RSPPO_")


def test_advantages_whose_exponential_overflows_raise_a_clear_error():
    # CartPole's advantages reach tens of reward units: beta = 10 puts beta * A far past float32's exp range.
    model = RSPPO("MlpPolicy", make_vec_env(cartpole, n_envs=2, seed=1), beta=10.0, **SMALL)
    with pytest.raises(ExponentialWeightError, match=r"beta \* advantage reaches .* \(beta = 10\).*VecNormalize"):
        model.learn(256)


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"beta": "small"}, TypeError, "beta must be a finite real number"),
        ({"beta": math.nan}, ValueError, "beta must be a finite real number, got nan"),
        ({"gae_lambda": 1.5}, ValueError, "gae_lambda must be in"),
        ({"gamma": -0.1}, ValueError, "gamma must be in"),
        ({"cvar_alpha": 0.0}, ValueError, r"cvar_alpha must be in \(0, 1\]"),
        ({"tilting_weight": "yes"}, TypeError, "tilting_weight must be"),
        ({"minibatch_rescaling": 1}, TypeError, "minibatch_rescaling must be"),
    ],
)
def test_bad_arguments_are_refused_at_construction(kwargs, error, message):
    with pytest.raises(error, match=message):
        RSPPO("MlpPolicy", "CartPole-v1", **kwargs)
