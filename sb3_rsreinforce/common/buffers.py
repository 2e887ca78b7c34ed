"""Storage for rollouts made of complete episodes."""

from typing import NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import get_action_dim, get_obs_shape
from stable_baselines3.common.utils import get_device, obs_as_tensor

from sb3_rsreinforce.common.weights import episode_start_indices, step_weights
from sb3_rsreinforce.common.options import WeightOptions

NumpyObs = np.ndarray | dict[str, np.ndarray]
TensorObs = th.Tensor | dict[str, th.Tensor]


class EpisodeBatch(NamedTuple):
    """
    A batch of complete episodes, frozen: steps in storage order (env by env, episode by episode). The per-step
    numbers are float64 NumPy arrays, as :func:`sb3_rsreinforce.common.weights.step_weights` computed them.
    """

    observations: TensorObs
    actions: th.Tensor
    """Discrete actions as ``long``, flattened; others as stored."""
    rewards: np.ndarray
    episode_lengths: np.ndarray
    returns: np.ndarray
    """The return inside the exponential: ``R_t`` or ``R(tau)``."""
    weights: np.ndarray
    """``w_t`` less the constant baseline, rescaled if asked (a learned baseline is subtracted in ``train``)."""
    gamma_t_factors: np.ndarray
    """``d_t``: ``gamma^t`` with ``gamma_t_weighting``, else 1."""
    loss_coefficients: np.ndarray
    """``c_t``: the loss normalisation."""
    log_scale: float
    """``log`` of the positive factor the weights were divided by (0.0 without rescaling)."""

    @property
    def episode_returns(self) -> np.ndarray:
        """The return inside the exponential at each episode's first step (``R(tau)`` for either estimator)."""
        return self.returns[episode_start_indices(self.episode_lengths)]


def _obs_dtype(space: spaces.Space) -> np.dtype:
    return space.dtype if space.dtype is not None and np.issubdtype(space.dtype, np.number) else np.dtype(np.float32)


class EpisodeRolloutBuffer:
    """
    Rollout storage for whole-episode Monte Carlo policy gradients.

    Every vec-env step writes one row for all ``n_envs`` environments, with a ``recorded`` flag per environment
    saying whether that step belongs to an episode of the batch. Storage is preallocated and doubles when full,
    so its size follows the longest rollout seen, not a fixed ``n_steps``; :meth:`reset` keeps the memory.

    After the rollout, :meth:`compute_returns_and_weights` gathers the recorded steps, environment by environment
    (each environment's recorded steps are whole consecutive episodes), into one flat, frozen
    :class:`EpisodeBatch` with the returns and exponential weights of every step
    (see :mod:`sb3_rsreinforce.common.weights`); :meth:`get` returns it.

    SB3's ``RolloutBuffer`` names read the stored steps in its layout, ``(steps, n_envs, ...)``, as SB3's tests and
    users' callbacks do: ``observations``, ``actions`` (as sampled: scaled to [-1, 1] with ``squash_output``),
    ``rewards`` and ``episode_starts`` are views of the rollout's rows, ``recorded`` says which of their steps are
    in the batch, and ``returns`` (the return inside the exponential, NaN outside the batch) exists once
    :meth:`compute_returns_and_weights` has run. There are no ``values`` or ``advantages``: a Monte Carlo gradient
    stores neither.

    :param observation_space: observation space
    :param action_space: action space
    :param n_envs: number of parallel environments
    :param device: torch device of the tensors returned by :meth:`get`
    :param initial_capacity: rows allocated at first (one row per vec-env step); grows geometrically
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        n_envs: int = 1,
        device: th.device | str = "auto",
        initial_capacity: int = 256,
    ):
        if initial_capacity < 1:
            raise ValueError(f"initial_capacity must be a positive integer, got {initial_capacity}")
        self.observation_space = observation_space
        self.action_space = action_space
        self.n_envs = n_envs
        self.device = get_device(device)
        self.obs_shape = get_obs_shape(observation_space)
        self.action_dim = get_action_dim(action_space)
        self.capacity = initial_capacity
        self._observations = self._empty_observations(initial_capacity)
        self._actions = np.zeros((initial_capacity, n_envs, self.action_dim), dtype=np.float32)
        self._rewards = np.zeros((initial_capacity, n_envs), dtype=np.float64)
        self._dones = np.zeros((initial_capacity, n_envs), dtype=bool)
        self._recorded = np.zeros((initial_capacity, n_envs), dtype=bool)
        self.reset()

    def _empty_observations(self, capacity: int) -> NumpyObs:
        if isinstance(self.observation_space, spaces.Dict):
            assert isinstance(self.obs_shape, dict)
            return {
                key: np.zeros((capacity, self.n_envs, *shape), dtype=_obs_dtype(self.observation_space[key]))
                for key, shape in self.obs_shape.items()
            }
        assert isinstance(self.obs_shape, tuple)
        return np.zeros((capacity, self.n_envs, *self.obs_shape), dtype=_obs_dtype(self.observation_space))

    def reset(self) -> None:
        """Forget the stored steps and the batch (the allocated memory is kept)."""
        self.pos = 0
        self.batch: EpisodeBatch | None = None

    def _grow(self) -> None:
        new_capacity = 2 * self.capacity

        def grown(array: np.ndarray) -> np.ndarray:
            bigger = np.zeros((new_capacity, *array.shape[1:]), dtype=array.dtype)
            bigger[: self.capacity] = array
            return bigger

        if isinstance(self._observations, dict):
            self._observations = {key: grown(value) for key, value in self._observations.items()}
        else:
            self._observations = grown(self._observations)
        self._actions = grown(self._actions)
        self._rewards = grown(self._rewards)
        self._dones = grown(self._dones)
        self._recorded = grown(self._recorded)
        self.capacity = new_capacity

    def add(self, obs: NumpyObs, actions: np.ndarray, rewards: np.ndarray, dones: np.ndarray, recorded: np.ndarray) -> None:
        """
        Store one vec-env step.

        :param obs: the observations the actions were taken in, one per env
        :param actions: the actions sampled by the policy (before clipping to the action space's bounds)
        :param rewards: the rewards received
        :param dones: whether each env's episode ended at this step (terminated or truncated)
        :param recorded: whether each env's step belongs to an episode of the batch
        """
        if self.pos == self.capacity:
            self._grow()
        row = self.pos
        if isinstance(self._observations, dict):
            assert isinstance(obs, dict) and isinstance(self.obs_shape, dict)
            for key, storage in self._observations.items():
                storage[row] = np.reshape(obs[key], (self.n_envs, *self.obs_shape[key]))
        else:
            self._observations[row] = np.reshape(obs, (self.n_envs, *self.obs_shape))  # type: ignore[arg-type]
        self._actions[row] = np.reshape(actions, (self.n_envs, self.action_dim))
        self._rewards[row] = rewards
        self._dones[row] = dones
        self._recorded[row] = recorded
        self.pos += 1

    def size(self) -> int:
        """:return: the number of vec-env steps stored (SB3's ``BaseBuffer.size``)"""
        return self.pos

    @property
    def observations(self) -> NumpyObs:
        """The observations the actions were taken in, ``(steps, n_envs, *obs_shape)`` (a dict of them for Dict spaces)."""
        if isinstance(self._observations, dict):
            return {key: value[: self.pos] for key, value in self._observations.items()}
        return self._observations[: self.pos]

    @property
    def actions(self) -> np.ndarray:
        """The sampled actions, ``(steps, n_envs, action_dim)``, before clipping (scaled with ``squash_output``)."""
        return self._actions[: self.pos]

    @property
    def rewards(self) -> np.ndarray:
        """The rewards, ``(steps, n_envs)``."""
        return self._rewards[: self.pos]

    @property
    def episode_starts(self) -> np.ndarray:
        """Whether each step is its episode's first, ``(steps, n_envs)``: every env starts afresh at step 0."""
        starts = np.ones((self.pos, self.n_envs), dtype=bool)
        starts[1:] = self._dones[: max(self.pos - 1, 0)]
        return starts

    @property
    def recorded(self) -> np.ndarray:
        """Whether each step belongs to an episode of the batch, ``(steps, n_envs)``."""
        return self._recorded[: self.pos]

    @property
    def returns(self) -> np.ndarray:
        """
        The return inside the exponential (``R_t`` or ``R(tau)``), ``(steps, n_envs)``, NaN at steps outside the batch.

        :raises RuntimeError: before :meth:`compute_returns_and_weights`
        """
        batch = self.get()
        env_index, row_index = np.nonzero(self._recorded[: self.pos].T)
        returns = np.full((self.pos, self.n_envs), np.nan)
        returns[row_index, env_index] = batch.returns
        return returns

    @property
    def n_recorded_steps(self) -> int:
        """Number of steps recorded for the batch so far (all envs)."""
        return int(self._recorded[: self.pos].sum())

    def compute_returns_and_weights(self, gamma: float, beta: float, options: WeightOptions | None = None) -> None:
        """
        Gather the recorded steps into a flat batch of complete episodes, with the returns, weights, ``gamma^t``
        factors and loss coefficients of every step (:func:`sb3_rsreinforce.common.weights.step_weights`).

        :param gamma: discount factor
        :param beta: risk parameter
        :param options: the weight options (default: ``WeightOptions()``)
        """
        # np.nonzero on the (n_envs, rows) view lists env 0's steps in time order, then env 1's, ...
        env_index, row_index = np.nonzero(self._recorded[: self.pos].T)
        dones = self._dones[row_index, env_index]
        last_step_of_each_env = np.flatnonzero(np.diff(env_index, append=-1))
        if len(dones) == 0 or not np.all(dones[last_step_of_each_env]):
            raise RuntimeError("the rollout buffer holds no episode, or an env's recorded steps end inside an episode")
        observations: NumpyObs
        if isinstance(self._observations, dict):
            observations = {key: value[row_index, env_index] for key, value in self._observations.items()}
        else:
            observations = self._observations[row_index, env_index]
        actions = th.as_tensor(self._actions[row_index, env_index], device=self.device)
        if isinstance(self.action_space, spaces.Discrete):
            actions = actions.long().flatten()
        rewards = self._rewards[row_index, env_index]
        episode_lengths = np.diff(np.flatnonzero(dones), prepend=-1)
        self.batch = EpisodeBatch(
            obs_as_tensor(observations, self.device),
            actions,
            rewards,
            episode_lengths,
            *step_weights(rewards, episode_lengths, gamma=gamma, beta=beta, options=options),
        )

    def get(self) -> EpisodeBatch:
        """:return: the batch of the last :meth:`compute_returns_and_weights`"""
        if self.batch is None:
            raise RuntimeError("call compute_returns_and_weights() before get()")
        return self.batch
