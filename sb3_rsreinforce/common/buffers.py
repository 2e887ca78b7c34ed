"""Storage for rollouts made of complete episodes."""

from typing import NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import get_action_dim, get_obs_shape
from stable_baselines3.common.utils import get_device, obs_as_tensor

from sb3_rsreinforce.common.maths import step_weights

NumpyObs = np.ndarray | dict[str, np.ndarray]
TensorObs = th.Tensor | dict[str, th.Tensor]


class EpisodeBatch(NamedTuple):
    """A batch of complete episodes as tensors, steps in storage order (env by env, episode by episode)."""

    observations: TensorObs
    actions: th.Tensor
    weights: th.Tensor
    """``w_t`` less the constant baseline, rescaled if asked (the learned baseline is subtracted in ``train``)."""
    step_factors: th.Tensor
    """``c_t * d_t``: the loss normalisation times ``gamma^t`` (or 1), the factor of step t's policy term."""
    coefficients: th.Tensor
    """``c_t``: the loss normalisation alone (for the value and entropy terms)."""


def _obs_dtype(space: spaces.Space) -> np.dtype:
    return space.dtype if space.dtype is not None and np.issubdtype(space.dtype, np.number) else np.dtype(np.float32)


class EpisodeRolloutBuffer:
    """
    Rollout storage for whole-episode Monte Carlo policy gradients.

    Every vec-env step writes one row for all ``n_envs`` environments, with a ``recorded`` flag per environment
    saying whether that step belongs to an episode of the batch. Storage is preallocated and doubles when full,
    so its size follows the longest rollout seen, not a fixed ``n_steps``; :meth:`reset` keeps the memory.

    After the rollout, :meth:`compute_returns_and_weights` gathers the recorded steps, environment by environment
    (each environment's recorded steps are whole consecutive episodes), into one flat batch, and computes the
    reward-to-go and the exponential weights of every step (see :mod:`sb3_rsreinforce.common.maths`).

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
        """Forget the stored steps (the allocated memory is kept)."""
        self.pos = 0
        self.observations: NumpyObs | None = None
        self.actions: np.ndarray | None = None
        self.rewards: np.ndarray | None = None
        self.episode_lengths: np.ndarray | None = None
        self.returns: np.ndarray | None = None
        self.weights: np.ndarray | None = None
        self.discounts: np.ndarray | None = None
        self.coefficients: np.ndarray | None = None
        self.log_scale = 0.0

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

    @property
    def n_steps(self) -> int:
        """Number of steps in the batch (recorded steps of all envs)."""
        return int(self._recorded[: self.pos].sum())

    def compute_returns_and_weights(
        self,
        gamma: float,
        beta: float,
        rescale_weights: bool = False,
        estimator: str = "reward_to_go",
        baseline: float = 0.0,
        gamma_t: bool = False,
        loss_normalization: str = "step",
    ) -> None:
        """
        Gather the recorded steps into a flat batch of complete episodes and compute, for every step,
        the return inside the exponential (``returns``), the weight (``weights``), the ``discounts`` and the loss
        ``coefficients`` (see :func:`sb3_rsreinforce.common.maths.step_weights` for the parameters).
        """
        # np.nonzero on the (n_envs, rows) view lists env 0's steps in time order, then env 1's, ...
        env_index, row_index = np.nonzero(self._recorded[: self.pos].T)
        dones = self._dones[row_index, env_index]
        last_step_of_each_env = np.flatnonzero(np.diff(env_index, append=-1))
        if len(dones) == 0 or not np.all(dones[last_step_of_each_env]):
            raise RuntimeError("the rollout buffer holds no episode, or an env's recorded steps end inside an episode")
        episode_ends = np.flatnonzero(dones)
        if isinstance(self._observations, dict):
            self.observations = {key: value[row_index, env_index] for key, value in self._observations.items()}
        else:
            self.observations = self._observations[row_index, env_index]
        self.actions = self._actions[row_index, env_index]
        self.rewards = self._rewards[row_index, env_index]
        self.episode_lengths = np.diff(episode_ends, prepend=-1)
        self.returns, self.weights, self.discounts, self.coefficients, self.log_scale = step_weights(
            self.rewards,
            self.episode_lengths,
            gamma=gamma,
            beta=beta,
            estimator=estimator,
            baseline=baseline,
            rescale=rescale_weights,
            gamma_t=gamma_t,
            normalization=loss_normalization,
        )

    def get(self) -> EpisodeBatch:
        """
        :return: the whole batch as tensors on ``device``; discrete actions as ``long``, flattened.
        """
        if self.weights is None:
            raise RuntimeError("call compute_returns_and_weights() before get()")
        assert self.observations is not None and self.actions is not None
        assert self.discounts is not None and self.coefficients is not None
        actions = th.as_tensor(self.actions, device=self.device)
        if isinstance(self.action_space, spaces.Discrete):
            actions = actions.long().flatten()
        return EpisodeBatch(
            observations=obs_as_tensor(self.observations, self.device),
            actions=actions,
            weights=th.as_tensor(self.weights, dtype=th.float32, device=self.device),
            step_factors=th.as_tensor(self.coefficients * self.discounts, dtype=th.float32, device=self.device),
            coefficients=th.as_tensor(self.coefficients, dtype=th.float32, device=self.device),
        )
