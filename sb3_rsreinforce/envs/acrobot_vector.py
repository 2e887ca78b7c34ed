"""
gymnasium's Acrobot-v1, batched: ``n`` Acrobots stepped by one numpy computation, for :class:`GymnasiumVecEnv`.

gymnasium 1.4 has no native vector Acrobot (CartPole has one). This is gymnasium's dynamics, not a new env: the
derivatives are gymnasium's own ``AcrobotEnv._dsdt`` (called on whole rows of states, with this env's link
parameters), integrated by the same single RK4 step over ``dt``; the same wrapping of the angles, the same velocity
bounds, the same termination (``-cos(theta1) - cos(theta1 + theta2) > 1``), rewards (-1, and 0 on the terminating
step), observations and float32 start states, and Acrobot-v1's 500-step limit. Episodes reset in the step that ends
them (``SAME_STEP`` autoreset: the last observation in ``infos["final_obs"]``). One generator draws every env's
start state.
"""

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.envs.classic_control import utils
from gymnasium.envs.classic_control.acrobot import AcrobotEnv
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space


def _wrap(x: np.ndarray, low: float, high: float) -> np.ndarray:
    """gymnasium's ``wrap``, element by element: the same subtractions and additions of ``high - low``."""
    diff = high - low
    while np.any(x > high):
        x = np.where(x > high, x - diff, x)
    while np.any(x < low):
        x = np.where(x < low, x + diff, x)
    return x


class AcrobotVectorEnv(VectorEnv):
    """
    ``num_envs`` of gymnasium's Acrobot-v1, batched (see the module's docstring). The link parameters are
    ``AcrobotEnv``'s class attributes, settable on an instance as on the single env (``LINK_LENGTH_1``, ...).

    :param num_envs: how many Acrobots
    :param max_episode_steps: the time limit (Acrobot-v1's 500)
    :param render_mode: kept (SB3's ``make_vec_env`` asks for ``"rgb_array"``), but ``render`` is not implemented
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}  # noqa: RUF012 (VectorEnv's)

    dt = AcrobotEnv.dt
    LINK_LENGTH_1, LINK_LENGTH_2 = AcrobotEnv.LINK_LENGTH_1, AcrobotEnv.LINK_LENGTH_2
    LINK_MASS_1, LINK_MASS_2 = AcrobotEnv.LINK_MASS_1, AcrobotEnv.LINK_MASS_2
    LINK_COM_POS_1, LINK_COM_POS_2 = AcrobotEnv.LINK_COM_POS_1, AcrobotEnv.LINK_COM_POS_2
    LINK_MOI = AcrobotEnv.LINK_MOI
    MAX_VEL_1, MAX_VEL_2 = AcrobotEnv.MAX_VEL_1, AcrobotEnv.MAX_VEL_2
    AVAIL_TORQUE = np.array(AcrobotEnv.AVAIL_TORQUE, dtype=np.float64)
    book_or_nips = AcrobotEnv.book_or_nips

    def __init__(self, num_envs: int = 1, max_episode_steps: int = 500, render_mode: str | None = None) -> None:
        self.num_envs = num_envs
        self.max_episode_steps = max_episode_steps
        self.render_mode = render_mode
        self.single_observation_space = AcrobotEnv().observation_space
        self.single_action_space = spaces.Discrete(3)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.state = np.zeros((4, num_envs), dtype=np.float64)
        self.steps = np.zeros(num_envs, dtype=np.int64)

    def _start_states(self, n: int, low: float = -0.1, high: float = 0.1) -> np.ndarray:
        """``n`` start states, each drawn as the single env draws one: uniform, then float32."""
        return self.np_random.uniform(low=low, high=high, size=(n, 4)).astype(np.float32).T.astype(np.float64)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        low, high = utils.maybe_parse_reset_bounds(options, -0.1, 0.1)
        self.state = self._start_states(self.num_envs, low, high)
        self.steps = np.zeros(self.num_envs, dtype=np.int64)
        return self._observations(), {}

    def _observations(self) -> np.ndarray:
        s = self.state
        return np.stack([np.cos(s[0]), np.sin(s[0]), np.cos(s[1]), np.sin(s[1]), s[2], s[3]], axis=1).astype(np.float32)

    def _derivatives(self, augmented: np.ndarray) -> np.ndarray:
        """gymnasium's ``AcrobotEnv._dsdt`` on every env at once (its last value, 0.0, broadcast)."""
        return np.stack(np.broadcast_arrays(*AcrobotEnv._dsdt(self, augmented)))  # type: ignore[arg-type]

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        torque = self.AVAIL_TORQUE[np.asarray(actions, dtype=np.int64)]
        y0 = np.vstack([self.state, torque])
        dt, dt2 = self.dt, self.dt / 2.0  # gymnasium's rk4 over [0, dt]: one step
        k1 = self._derivatives(y0)
        k2 = self._derivatives(y0 + dt2 * k1)
        k3 = self._derivatives(y0 + dt2 * k2)
        k4 = self._derivatives(y0 + dt * k3)
        ns = (y0 + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4))[:4]
        ns[0] = _wrap(ns[0], -np.pi, np.pi)
        ns[1] = _wrap(ns[1], -np.pi, np.pi)
        ns[2] = np.clip(ns[2], -self.MAX_VEL_1, self.MAX_VEL_1)
        ns[3] = np.clip(ns[3], -self.MAX_VEL_2, self.MAX_VEL_2)
        self.state = ns
        self.steps += 1
        terminated = -np.cos(ns[0]) - np.cos(ns[1] + ns[0]) > 1.0
        truncated = self.steps >= self.max_episode_steps
        rewards = np.where(terminated, 0.0, -1.0)
        observations = self._observations()
        infos: dict[str, Any] = {}
        done = terminated | truncated
        if done.any():  # SAME_STEP: reset at once, the last observations in infos["final_obs"]
            final = np.empty(self.num_envs, dtype=object)
            final[:] = list(observations)
            infos = {"final_obs": final, "_final_obs": done.copy(), "final_info": {}, "_final_info": done.copy()}
            self.state[:, done] = self._start_states(int(done.sum()))
            self.steps[done] = 0
            observations = self._observations()
        return observations, rewards, terminated, truncated, infos

    def render(self) -> None:
        raise NotImplementedError("AcrobotVectorEnv does not render: use gymnasium's Acrobot-v1 (sync) to watch it")
