"""SB3's own contract, as its tests check it for A2C and PPO: load with policy_kwargs, set_env, counting, VecNormalize."""

import json
import warnings
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_rsreinforce import RSReinforce
from sb3_rsreinforce.common.options import WeightOptions
from tests.envs import KnownRewardEnv


@pytest.mark.parametrize(
    "policy_kwargs",
    [
        {"net_arch": [8]},  # the default optimizer: Adam with amsgrad=True, eps=1e-5
        {"net_arch": [8], "optimizer_kwargs": {"amsgrad": False}},
        {"net_arch": [8], "optimizer_class": th.optim.RMSprop, "optimizer_kwargs": {"alpha": 0.9}},
    ],
    ids=["default-adam", "plain-adam", "rmsprop"],
)
def test_load_accepts_the_policy_kwargs_given_at_construction(policy_kwargs, tmp_path):
    model = RSReinforce("MlpPolicy", KnownRewardEnv(), n_episodes=2, policy_kwargs=policy_kwargs, seed=0)
    model.learn(12)
    assert model.policy_kwargs == policy_kwargs  # saved as the user gave them: SB3's load compares them
    model.save(tmp_path / "model.zip")
    loaded = RSReinforce.load(tmp_path / "model.zip", env=KnownRewardEnv(), policy_kwargs=policy_kwargs)
    assert type(loaded.policy.optimizer) is type(model.policy.optimizer)
    assert loaded.policy.optimizer.defaults == model.policy.optimizer.defaults
    for p, q in zip(model.policy.parameters(), loaded.policy.parameters(), strict=True):
        assert th.equal(p, q)
    with pytest.raises(ValueError, match="policy kwargs do not equal"):  # SB3's check still guards a real mismatch
        RSReinforce.load(tmp_path / "model.zip", policy_kwargs={"net_arch": [16]})


def test_default_optimizer_is_amsgrad_and_a_user_choice_is_kept():
    default = RSReinforce("MlpPolicy", KnownRewardEnv())
    assert isinstance(default.policy.optimizer, th.optim.Adam)
    assert default.policy.optimizer.defaults["amsgrad"] is True and default.policy.optimizer.defaults["eps"] == 1e-5
    plain = RSReinforce("MlpPolicy", KnownRewardEnv(), policy_kwargs={"optimizer_kwargs": {"amsgrad": False}})
    assert plain.policy.optimizer.defaults["amsgrad"] is False and plain.policy.optimizer.defaults["eps"] == 1e-5
    sgd = RSReinforce("MlpPolicy", KnownRewardEnv(), policy_kwargs={"optimizer_class": th.optim.SGD})
    assert type(sgd.policy.optimizer) is th.optim.SGD


def test_set_env_with_another_number_of_envs_is_refused_and_load_takes_it(tmp_path):
    model = RSReinforce("MlpPolicy", make_vec_env(KnownRewardEnv, n_envs=2), n_episodes=4, seed=0)
    model.learn(24)
    with pytest.raises(AssertionError, match="number of environments"):  # as for A2C and PPO
        model.set_env(make_vec_env(KnownRewardEnv, n_envs=4))
    model.save(tmp_path / "model.zip")
    four = make_vec_env(KnownRewardEnv, n_envs=4, env_kwargs={"rewards": (5.0, 5.0, 5.0)})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # n_episodes=4 is a multiple of 4 envs: nothing to warn about
        loaded = RSReinforce.load(tmp_path / "model.zip", env=four)
    assert loaded.n_envs == 4 and loaded.rollout_buffer.n_envs == 4
    loaded.learn(12, reset_num_timesteps=False)
    batch = loaded.rollout_buffer.get()
    assert len(batch.episode_lengths) == 4 and np.all(batch.rewards == 5.0)  # one episode from each of the 4 envs
    assert loaded.num_timesteps == model.num_timesteps + 12


def test_learn_counts_timesteps_and_updates_across_calls():
    model = RSReinforce("MlpPolicy", KnownRewardEnv(), n_episodes=2, seed=0)  # 6 steps per update
    model.learn(12)
    assert (model.num_timesteps, model._n_updates, len(model.ep_info_buffer)) == (12, 2, 4)
    model.learn(12, reset_num_timesteps=False)  # continues the count, as SB3's algorithms do
    assert (model.num_timesteps, model._n_updates, len(model.ep_info_buffer)) == (24, 4, 8)
    assert model._total_timesteps == 24
    model.learn(6)  # reset_num_timesteps=True: the step count restarts; the update count does not (as in SB3)
    assert (model.num_timesteps, model._n_updates) == (6, 5)


def test_vecnormalize_statistics_round_trip_through_save_and_load(tmp_path):
    env = VecNormalize(make_vec_env("CartPole-v1", n_envs=2, seed=0), norm_obs=True, norm_reward=False)
    model = RSReinforce("MlpPolicy", env, n_episodes=2, seed=0)
    model.learn(400)
    model.save(tmp_path / "model.zip")
    env.save(str(tmp_path / "vecnormalize.pkl"))

    fresh = make_vec_env("CartPole-v1", n_envs=2, seed=1)
    restored = VecNormalize.load(str(tmp_path / "vecnormalize.pkl"), fresh)
    loaded = RSReinforce.load(tmp_path / "model.zip", env=restored)
    assert loaded.get_vec_normalize_env() is restored
    np.testing.assert_array_equal(restored.obs_rms.mean, env.obs_rms.mean)
    np.testing.assert_array_equal(restored.obs_rms.var, env.obs_rms.var)
    assert restored.obs_rms.count == env.obs_rms.count
    # Same statistics and parameters: the same actions on the same raw observations.
    raw = np.random.default_rng(0).uniform(-0.2, 0.2, size=(32, 4)).astype(np.float32)
    np.testing.assert_array_equal(
        model.predict(env.normalize_obs(raw), deterministic=True)[0],
        loaded.predict(restored.normalize_obs(raw), deterministic=True)[0],
    )
    count = restored.obs_rms.count
    loaded.learn(200, reset_num_timesteps=False)  # training goes on updating the restored statistics
    assert restored.obs_rms.count > count


def test_a_gym_env_is_wrapped_as_sb3_does():
    model = RSReinforce("MlpPolicy", KnownRewardEnv(), n_episodes=1)
    assert isinstance(model.get_env(), DummyVecEnv) and model.n_envs == 1


def test_weight_options_given_to_load_or_stored_by_version_0_1_are_kept(tmp_path):
    model = RSReinforce("MlpPolicy", KnownRewardEnv(), estimator="episode", baseline=2.0, n_episodes=2)
    model.save(tmp_path / "model.zip")
    loaded = RSReinforce.load(tmp_path / "model.zip", loss_normalization="episode")  # as load(..., learning_rate=...)
    assert (loaded.estimator, loaded.baseline, loaded.loss_normalization) == ("episode", 2.0, "episode")

    # A 0.1.0 file: the options as separate JSON entries, no weight_options.
    old = tmp_path / "old.zip"
    with zipfile.ZipFile(tmp_path / "model.zip") as source, zipfile.ZipFile(old, "w") as target:
        for item in source.infolist():
            content = source.read(item)
            if item.filename == "data":
                data = json.loads(content)
                del data["weight_options"]
                data |= {"estimator": "episode", "baseline": "value", "gamma_t_weighting": True, "rescale_weights": True}
                content = json.dumps(data).encode()
            target.writestr(item, content)
    loaded = RSReinforce.load(old)
    assert loaded.weight_options == WeightOptions("episode", "value", True, "step", True)
    assert "estimator" not in loaded.__dict__


class StoreActions(gym.Wrapper):
    """The actions the env was given (SB3's ``StoreActionEnvWrapper`` of its sde tests)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.actions: list[np.ndarray] = []

    def step(self, action):
        self.actions.append(action)
        return super().step(action)


@pytest.mark.parametrize("squash_output", [False, True])
@pytest.mark.parametrize("use_expln", [False, True])
def test_state_dependent_noise_stores_actions_inside_the_bounds(use_expln, squash_output):
    # SB3's test_sde.py::test_state_dependent_noise, which reads model.rollout_buffer.actions.
    policy_kwargs = {"log_std_init": -2, "use_expln": use_expln, "net_arch": [64], "squash_output": squash_output}
    env = StoreActions(gym.make("Pendulum-v1", max_episode_steps=50))
    model = RSReinforce("MlpPolicy", env, n_episodes=2, use_sde=True, seed=1, policy_kwargs=policy_kwargs)
    model.learn(total_timesteps=100)
    actions = model.rollout_buffer.actions
    assert actions.shape == (100, 1, 1) and len(env.actions) == 100
    assert (actions <= model.action_space.high).all() and (actions >= model.action_space.low).all()
    if squash_output:  # stored scaled to [-1, 1], given to the env unscaled to [-2, 2]
        assert np.abs(actions).max() <= 1.0
        np.testing.assert_allclose(np.concatenate(env.actions), 2.0 * actions.reshape(-1), atol=1e-6)
    else:  # stored as sampled, given to the env clipped to the bounds
        np.testing.assert_allclose(np.concatenate(env.actions), np.clip(actions.reshape(-1), -2, 2), atol=1e-6)
    model.policy.reset_noise()
