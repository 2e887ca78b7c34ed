"""Whole-episode rollouts: the weights used for the update, truncation, several envs, the callback contract."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from sb3_rsreinforce import RSReinforce
from tests.envs import EndlessEnv, KnownRewardEnv, RandomLengthEnv
from tests.hand import reward_to_go_by_hand


class BatchRecorder(BaseCallback):
    """Keeps every batch the model learns from, the loss it should compute on it, and the loss it logged."""

    def __init__(self, beta: float, stop_after_steps: int | None = None):
        super().__init__()
        self.beta = beta
        self.stop_after_steps = stop_after_steps
        self.batches: list[dict] = []
        self.expected_losses: list[float] = []
        self.logged_losses: list[float] = []
        self.rollout_starts = self.rollout_ends = self.steps = 0

    def _on_rollout_start(self) -> None:
        self.rollout_starts += 1
        self._read_logged_loss()

    def _on_training_end(self) -> None:
        self._read_logged_loss()

    def _read_logged_loss(self) -> None:
        if "train/policy_loss" in self.model.logger.name_to_value and len(self.logged_losses) < len(self.expected_losses):
            self.logged_losses.append(self.model.logger.name_to_value["train/policy_loss"])

    def _on_step(self) -> bool:
        self.steps += 1
        assert {"dones", "infos", "rewards", "new_obs", "actions"} <= set(self.locals)
        return self.stop_after_steps is None or self.steps < self.stop_after_steps

    def _on_rollout_end(self) -> None:
        self.rollout_ends += 1
        batch = self.model.rollout_buffer.get()
        self.batches.append(
            {"rewards": batch.rewards, "lengths": batch.episode_lengths, "returns": batch.returns, "weights": batch.weights}
        )
        # The loss train() must compute from this batch, with the (default: centred) weights computed here by hand.
        hand_weights = th.as_tensor(self.beta * np.expm1(self.beta * batch.returns), dtype=th.float32)
        if self.beta == 0:
            hand_weights = th.as_tensor(batch.returns, dtype=th.float32)
        with th.no_grad():
            log_prob = self.model.policy.get_distribution(batch.observations).log_prob(batch.actions)
        self.expected_losses.append(float(-(hand_weights * log_prob).mean()))


@pytest.mark.parametrize("beta", [-0.5, 0.0, 0.3])
def test_weights_used_for_the_update_are_the_centred_exponential_transform(beta):
    rewards, gamma = (1.0, 2.0, 3.0), 0.9
    model = RSReinforce("MlpPolicy", KnownRewardEnv(rewards), beta=beta, gamma=gamma, n_episodes=4, seed=0)
    recorder = BatchRecorder(beta)
    model.learn(4 * 3 * 5, callback=recorder)

    returns = reward_to_go_by_hand(rewards, gamma)  # [5.23, 4.7, 3.0]
    assert returns == pytest.approx([5.23, 4.7, 3.0])
    expected_weights = returns if beta == 0 else [beta * np.expm1(beta * r) for r in returns]  # beta * exp(beta R) - beta
    assert len(recorder.batches) == 5
    for batch in recorder.batches:
        np.testing.assert_array_equal(batch["lengths"], [3, 3, 3, 3])
        np.testing.assert_allclose(batch["returns"], returns * 4, rtol=1e-12)
        np.testing.assert_allclose(batch["weights"], expected_weights * 4, rtol=1e-12)
    # ...and train() used exactly those weights: its logged loss is -mean(w_t * log pi(a_t|s_t)).
    assert len(recorder.logged_losses) == 5
    np.testing.assert_allclose(recorder.logged_losses, recorder.expected_losses, rtol=1e-5, atol=1e-7)


def test_time_limit_truncation_is_not_bootstrapped():
    env = gym.wrappers.TimeLimit(EndlessEnv(), max_episode_steps=5)
    model = RSReinforce("MlpPolicy", env, beta=-0.1, gamma=0.9, n_episodes=2, seed=0)
    with th.no_grad():  # a critic that would add 1000 to the last step's return if it were used
        model.policy.value_net.bias.fill_(1000.0)
    recorder = BatchRecorder(-0.1)
    model.learn(10, callback=recorder)
    np.testing.assert_allclose(recorder.batches[0]["returns"], reward_to_go_by_hand([1.0] * 5, 0.9) * 2, rtol=1e-12)
    np.testing.assert_allclose(recorder.batches[0]["returns"][4], 1.0)


def test_truncated_and_terminated_episodes_get_the_same_returns():
    batches = []
    for truncate in (False, True):
        recorder = BatchRecorder(-0.2)
        RSReinforce("MlpPolicy", KnownRewardEnv((1.0, 5.0), truncate=truncate), beta=-0.2, n_episodes=3, seed=1).learn(
            6, callback=recorder
        )
        batches.append(recorder.batches[0])
    np.testing.assert_array_equal(batches[0]["weights"], batches[1]["weights"])


@pytest.mark.parametrize("vec_env_cls", [DummyVecEnv, pytest.param(SubprocVecEnv, marks=pytest.mark.slow)])
def test_several_envs_give_complete_batches_and_count_every_step(vec_env_cls):
    env = make_vec_env(KnownRewardEnv, n_envs=3, seed=0, vec_env_cls=vec_env_cls)
    model = RSReinforce("MlpPolicy", env, beta=-0.1, gamma=0.9, n_episodes=6, seed=0)
    recorder = BatchRecorder(-0.1)
    model.learn(200, callback=recorder)
    env.close()

    returns = reward_to_go_by_hand((1.0, 2.0, 3.0), 0.9)
    for batch in recorder.batches:
        np.testing.assert_array_equal(batch["lengths"], [3] * 6)
        np.testing.assert_allclose(batch["returns"], returns * 6, rtol=1e-12)
    np.testing.assert_allclose(recorder.logged_losses, recorder.expected_losses, rtol=1e-5, atol=1e-7)
    assert recorder.rollout_starts == recorder.rollout_ends == len(recorder.batches) == model._n_updates
    assert model.num_timesteps == 3 * recorder.steps >= 200
    # Monitor statistics: undiscounted episode returns 1 + 2 + 3
    assert len(model.ep_info_buffer) > 0 and all(info["r"] == 6.0 and info["l"] == 3 for info in model.ep_info_buffer)


def test_batches_are_not_biased_toward_short_episodes():
    # Episodes last 1 or 20 steps with probability 1/2. "The first 4 episodes to finish" out of 4 envs would be
    # nearly all short; episodes that join the batch when they start are long half of the time.
    env = make_vec_env(RandomLengthEnv, n_envs=4, seed=0)
    model = RSReinforce("MlpPolicy", env, beta=-0.01, n_episodes=4, seed=0)
    recorder = BatchRecorder(-0.01)
    model.learn(4000, callback=recorder)
    lengths = np.concatenate([batch["lengths"] for batch in recorder.batches])
    assert set(np.unique(lengths)) == {1, 20}
    assert all(len(batch["lengths"]) == 4 for batch in recorder.batches)
    # Binomial(n >= 200, 1/2): a 0.12 deviation is more than 3.4 standard deviations.
    assert len(lengths) >= 200
    assert abs(np.mean(lengths == 20) - 0.5) < 0.12
    # Every env step is counted, including the steps of episodes outside the batch.
    env_steps = sum(monitor.env.t_total for monitor in env.envs)
    assert model.num_timesteps == env_steps == 4 * recorder.steps


def test_callback_returning_false_stops_learning_before_any_update():
    model = RSReinforce("MlpPolicy", KnownRewardEnv(), n_episodes=10, seed=0)
    recorder = BatchRecorder(-0.01, stop_after_steps=7)
    model.learn(10_000, callback=recorder)
    assert recorder.steps == 7 and model.num_timesteps == 7
    assert model._n_updates == 0 and recorder.rollout_ends == 0


def test_an_episode_that_never_ends_hits_the_step_cap():
    model = RSReinforce("MlpPolicy", EndlessEnv(), episode_step_cap=50, seed=0)
    with pytest.raises(RuntimeError, match=r"episode_step_cap=50.*TimeLimit"):
        model.learn(10_000)
    assert model.num_timesteps == 50
