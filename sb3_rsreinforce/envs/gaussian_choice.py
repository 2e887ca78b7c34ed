"""A continuous choice, repeated: more action pays more on average and spreads more, with a closed-form optimum."""

from typing import Any

import numpy as np
from gymnasium import Env, spaces


class GaussianChoiceEnv(Env[np.ndarray, np.ndarray]):
    """
    ``horizon`` steps per episode, each one continuous choice ``a`` in [-1, 1]. The reward of a step is Gaussian with
    mean ``a`` and standard deviation ``noise * (1 + a) / 2``: from a sure -1 at ``a = -1`` to a mean of 1 spread by
    ``noise`` at ``a = 1``. The observation is the fraction of the episode done, ``t / horizon``.

    The steps' outcomes are independent, so the certainty equivalent of the return is the sum of the steps' (for a
    deterministic policy), and each step's is ``a + (beta / 2) (noise (1 + a) / 2)^2``. Its maximiser is
    :meth:`optimal_action`, ``-1 - 4 / (beta noise^2)`` clipped to [-1, 1]: 1 for ``beta >= -4 / (2 noise^2)`` (with
    the default ``noise = 2``, ``beta >= -0.5``), then lower as ``beta`` falls (0 at ``beta = -1``, -0.5 at -2).
    A risk-neutral or risk-seeking agent takes ``a = 1``.

    :param horizon: steps per episode
    :param noise: the reward's standard deviation at ``a = 1``
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(self, horizon: int = 5, noise: float = 2.0):
        if not isinstance(horizon, int | np.integer) or isinstance(horizon, bool) or horizon < 1:
            raise ValueError(f"horizon must be an integer >= 1, got {horizon!r}")
        if not noise > 0:
            raise ValueError(f"noise must be > 0, got {noise!r}")
        self.horizon = int(horizon)
        self.noise = float(noise)
        self.observation_space = spaces.Box(low=0.0, high=1.0, shape=(1,), dtype=np.float32)
        self.action_space = spaces.Box(low=-1.0, high=1.0, shape=(1,), dtype=np.float32)
        self._t = 0

    def spread(self, action: float | np.ndarray) -> np.ndarray:
        """:return: the reward's standard deviation at ``action``"""
        return self.noise * (1.0 + np.clip(action, -1.0, 1.0)) / 2.0

    def certainty_equivalent(self, action: float | np.ndarray, beta: float) -> np.ndarray:
        """:return: one step's certainty equivalent ``(1/beta) log E[exp(beta r)]`` at ``action`` (exact: Gaussian)"""
        a = np.clip(action, -1.0, 1.0)
        return a + beta / 2.0 * self.spread(a) ** 2

    def optimal_action(self, beta: float) -> float:
        """:return: the action whose certainty equivalent is the largest, ``-1 - 4 / (beta noise^2)`` in [-1, 1]"""
        if beta >= 0:
            return 1.0
        return float(np.clip(-1.0 - 4.0 / (beta * self.noise**2), -1.0, 1.0))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._t = 0
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
        reward = a + float(self.spread(a)) * self.np_random.standard_normal()
        self._t += 1
        return np.array([self._t / self.horizon], dtype=np.float32), reward, self._t >= self.horizon, False, {}
