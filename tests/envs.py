"""Small environments with known answers, for the tests."""

from typing import Any

import numpy as np
from gymnasium import Env, spaces


class KnownRewardEnv(Env):
    """Episodes of ``len(rewards)`` steps paying ``rewards[t]`` at step t, whatever the action; the last step
    terminates the episode, or truncates it when ``truncate`` is True (a time limit)."""

    def __init__(self, rewards: tuple[float, ...] = (1.0, 2.0, 3.0), truncate: bool = False):
        self.rewards = tuple(float(r) for r in rewards)
        self.truncate = truncate
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.action_space = spaces.Discrete(2)
        self.t = 0

    def _obs(self) -> np.ndarray:
        return np.array([self.t / len(self.rewards), 1.0], dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        reward = self.rewards[self.t]
        self.t += 1
        end = self.t == len(self.rewards)
        return self._obs(), reward, end and not self.truncate, end and self.truncate, {}


class RandomLengthEnv(Env):
    """Episodes last ``short`` or ``long`` steps with probability 1/2 each (drawn at reset); reward 1 per step."""

    def __init__(self, short: int = 1, long: int = 20):
        self.short, self.long = short, long
        self.t_total = 0  # steps taken over the env's whole life
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.action_space = spaces.Discrete(2)
        self.length = self.t = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.t = 0
        self.length = self.long if self.np_random.random() < 0.5 else self.short
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action):
        self.t += 1
        self.t_total += 1
        return np.zeros(1, dtype=np.float32), 1.0, self.t >= self.length, False, {}


class EndlessEnv(Env):
    """Never terminates nor truncates."""

    observation_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action):
        return np.zeros(1, dtype=np.float32), 1.0, False, False, {}


class OneStepEnv(Env):
    """A one-step bandit over any action space: ``reward = reward_fn(action)``; constant observation."""

    def __init__(self, action_space: spaces.Space, reward_fn):
        self.action_space = action_space
        self.observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
        self.reward_fn = reward_fn

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.action_space.seed(seed)
        return np.ones(1, dtype=np.float32), {}

    def step(self, action):
        return np.ones(1, dtype=np.float32), float(self.reward_fn(np.asarray(action))), True, False, {}


class CueEnv(Env):
    """One step: the observation shows a cue in {0, 1}; reward 1 for the action equal to the cue, else 0.
    ``kind='dict'`` gives Dict observations {"cue": Discrete(2), "noise": Box}; ``kind='image'`` a 36x36 uint8
    image whose left or right half is bright."""

    def __init__(self, kind: str = "dict"):
        self.kind = kind
        if kind == "dict":
            self.observation_space = spaces.Dict(
                {"cue": spaces.Discrete(2), "noise": spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)}
            )
        else:
            self.observation_space = spaces.Box(0, 255, shape=(36, 36, 1), dtype=np.uint8)
        self.action_space = spaces.Discrete(2)
        self.cue = 0

    def _obs(self):
        if self.kind == "dict":
            return {"cue": self.cue, "noise": self.np_random.uniform(-1, 1, size=2).astype(np.float32)}
        image = np.zeros((36, 36, 1), dtype=np.uint8)
        image[:, self.cue * 18 : (self.cue + 1) * 18] = 255
        return image

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.cue = int(self.np_random.integers(2))
        return self._obs(), {}

    def step(self, action):
        reward = float(int(action) == self.cue)
        return self._obs(), reward, True, False, {}


class AlternatingEnv(KnownRewardEnv):
    """Like KnownRewardEnv, but successive episodes pay ``rewards`` and ``other_rewards`` in turn (two lengths)."""

    def __init__(self, rewards: tuple[float, ...] = (1.0, 2.0, 3.0), other_rewards: tuple[float, ...] = (4.0,)):
        super().__init__(rewards)
        self.schedules = (self.rewards, tuple(float(r) for r in other_rewards))
        self.episodes = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self.rewards = self.schedules[self.episodes % 2]
        self.episodes += 1
        return super().reset(seed=seed, options=options)
