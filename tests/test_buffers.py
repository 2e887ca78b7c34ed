import numpy as np
import pytest
import torch as th
from gymnasium import spaces

from sb3_rsreinforce.common.buffers import EpisodeRolloutBuffer


def fill(buffer: EpisodeRolloutBuffer) -> None:
    # Two envs, five vec steps. Env 0: a 2-step episode (recorded), then steps outside the batch.
    # Env 1: a 3-step episode (recorded), then a 2-step one (recorded).
    recorded = [[1, 1], [1, 1], [0, 1], [0, 1], [0, 1]]
    dones = [[0, 0], [1, 0], [0, 1], [0, 0], [1, 1]]
    for row in range(5):
        obs = np.array([[row, 0.0], [row, 1.0]], dtype=np.float32)  # (time, env)
        actions, rewards = np.array([row % 2, 1 - row % 2]), np.array([1.0, 10.0 * row])
        buffer.add(obs, actions, rewards, np.array(dones[row]), np.array(recorded[row]))


def test_gathers_recorded_episodes_env_by_env_and_grows():
    buffer = EpisodeRolloutBuffer(spaces.Box(-9, 9, (2,)), spaces.Discrete(2), n_envs=2, initial_capacity=2)
    fill(buffer)
    assert buffer.capacity == 8 and buffer.n_recorded_steps == 7
    buffer.compute_returns_and_weights(gamma=0.5, beta=0.0)
    batch = buffer.get()
    np.testing.assert_array_equal(batch.observations.numpy(), [[0, 0], [1, 0], [0, 1], [1, 1], [2, 1], [3, 1], [4, 1]])
    np.testing.assert_array_equal(batch.episode_lengths, [2, 3, 2])
    np.testing.assert_array_equal(batch.rewards, [1, 1, 0, 10, 20, 30, 40])
    # returns: env 0: [1 + 0.5, 1]; env 1: [0 + 0.5 * (10 + 0.5 * 20), 10 + 10, 20], [30 + 20, 40]
    np.testing.assert_allclose(batch.returns, [1.5, 1.0, 10.0, 20.0, 20.0, 50.0, 40.0])
    np.testing.assert_allclose(batch.episode_returns, [1.5, 10.0, 50.0])
    assert batch.actions.dtype.is_floating_point is False and batch.actions.shape == (7,)
    np.testing.assert_array_equal(batch.actions.numpy(), [0, 1, 1, 0, 1, 0, 1])
    np.testing.assert_allclose(batch.weights, batch.returns)  # beta == 0: the weight is the return
    with pytest.raises(AttributeError):
        batch.weights = np.zeros(7)  # frozen


def test_reset_keeps_memory_and_forgets_steps():
    buffer = EpisodeRolloutBuffer(spaces.Box(-9, 9, (2,)), spaces.Discrete(2), n_envs=2, initial_capacity=2)
    fill(buffer)
    buffer.reset()
    assert buffer.pos == 0 and buffer.capacity == 8 and buffer.n_recorded_steps == 0
    with pytest.raises(RuntimeError, match="compute_returns_and_weights"):
        buffer.get()


def test_an_unfinished_episode_is_refused():
    buffer = EpisodeRolloutBuffer(spaces.Box(-9, 9, (2,)), spaces.Discrete(2), n_envs=2)
    buffer.add(np.zeros((2, 2)), np.zeros(2), np.ones(2), np.array([True, False]), np.array([True, True]))
    with pytest.raises(RuntimeError, match="inside an episode"):
        buffer.compute_returns_and_weights(gamma=0.9, beta=-0.1)


def test_dict_observations_keep_their_dtypes():
    space = spaces.Dict({"image": spaces.Box(0, 255, (3, 4, 4), np.uint8), "cue": spaces.Discrete(3)})
    buffer = EpisodeRolloutBuffer(space, spaces.Box(-1, 1, (2,)), n_envs=1)
    obs = {"image": np.full((1, 3, 4, 4), 7, dtype=np.uint8), "cue": np.array([2])}
    buffer.add(obs, np.array([[0.5, -0.5]]), np.array([1.0]), np.array([True]), np.array([True]))
    buffer.compute_returns_and_weights(gamma=0.9, beta=-0.1)
    batch = buffer.get()
    assert batch.observations["image"].dtype == th.uint8 and batch.observations["cue"].tolist() == [[2]]
    assert batch.actions.shape == (1, 2) and float(batch.weights[0]) == pytest.approx(-0.1 * np.expm1(-0.1))  # centred


def test_sb3_names_are_views_of_the_stored_steps_in_sb3s_layout():
    buffer = EpisodeRolloutBuffer(spaces.Box(-9, 9, (2,)), spaces.Discrete(2), n_envs=2, initial_capacity=2)
    fill(buffer)  # grown to 8 rows; 5 stored
    assert buffer.size() == 5
    assert buffer.observations.shape == (5, 2, 2) and buffer.actions.shape == (5, 2, 1) and buffer.rewards.shape == (5, 2)
    np.testing.assert_array_equal(buffer.observations[:, 1, 0], [0, 1, 2, 3, 4])  # (time, env), as RolloutBuffer
    np.testing.assert_array_equal(buffer.actions[:, 0, 0], [0, 1, 0, 1, 0])
    np.testing.assert_array_equal(buffer.rewards[:, 1], [0, 10, 20, 30, 40])
    assert np.shares_memory(buffer.actions, buffer._actions)  # views, not copies
    # Each env starts afresh at step 0; then a step follows a done.
    np.testing.assert_array_equal(buffer.episode_starts, [[1, 1], [0, 0], [1, 0], [0, 1], [0, 0]])
    np.testing.assert_array_equal(buffer.recorded, [[1, 1], [1, 1], [0, 1], [0, 1], [0, 1]])
    with pytest.raises(RuntimeError, match="compute_returns_and_weights"):
        _ = buffer.returns
    buffer.compute_returns_and_weights(gamma=0.5, beta=0.0)
    returns = buffer.returns
    np.testing.assert_allclose(returns[:, 0], [1.5, 1.0, np.nan, np.nan, np.nan])  # env 0's steps 2-4: not in the batch
    np.testing.assert_allclose(returns[:, 1], [10.0, 20.0, 20.0, 50.0, 40.0])
    buffer.reset()
    assert buffer.actions.shape == (0, 2, 1) and buffer.episode_starts.shape == (0, 2)


def test_dict_observations_read_back_per_key():
    space = spaces.Dict({"a": spaces.Box(-1, 1, (3,)), "b": spaces.Discrete(4)})
    buffer = EpisodeRolloutBuffer(space, spaces.Discrete(2), n_envs=1)
    buffer.add({"a": np.ones((1, 3)), "b": np.array([2])}, np.array([1]), np.array([1.0]), np.array([True]), np.array([True]))
    observations = buffer.observations
    assert isinstance(observations, dict) and observations["a"].shape == (1, 1, 3)
    assert observations["b"][0, 0] == 2
