"""A one-step choice between a sure reward and a gamble with a higher mean: where risk preferences part."""

from typing import Any

import numpy as np
import torch as th
from gymnasium import Env, spaces
from stable_baselines3.common.policies import ActorCriticPolicy


class RiskyChoiceEnv(Env[np.ndarray, np.int64]):
    """
    One decision per episode. Action 0 (safe) pays ``safe_reward``; action 1 (risky) pays ``risky_high`` with
    probability ``risky_prob`` and ``risky_low`` otherwise. The observation is the constant ``[1.0]``.

    With the defaults the gamble has the higher mean (1.2 against 1.0), so a risk-neutral or risk-seeking agent
    takes it, while for the exponential criterion with ``beta`` below about -0.283 its certainty equivalent
    ``(1/beta) * log(E[exp(beta * R)])`` falls under 1 and the safe choice is optimal
    (:meth:`certainty_equivalents` gives both; at ``beta = -1`` the gamble's is 0.61).

    :param safe_reward: reward of the safe action
    :param risky_low: low outcome of the risky action
    :param risky_high: high outcome of the risky action
    :param risky_prob: probability of the high outcome
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    SAFE = 0
    RISKY = 1

    def __init__(self, safe_reward: float = 1.0, risky_low: float = 0.0, risky_high: float = 2.4, risky_prob: float = 0.5):
        if not 0.0 < risky_prob < 1.0:
            raise ValueError(f"risky_prob must be in (0, 1), got {risky_prob}")
        self.safe_reward = float(safe_reward)
        self.risky_low = float(risky_low)
        self.risky_high = float(risky_high)
        self.risky_prob = float(risky_prob)
        self.observation_space = spaces.Box(low=0.0, high=1.0, shape=(1,), dtype=np.float32)
        self.action_space = spaces.Discrete(2)

    def certainty_equivalents(self, beta: float) -> tuple[float, float]:
        """
        :param beta: risk parameter
        :return: ``(safe, risky)`` certainty equivalents ``(1/beta) * log(E[exp(beta * R)])`` (the means at 0)
        """
        p, low, high = self.risky_prob, self.risky_low, self.risky_high
        if beta == 0:
            return self.safe_reward, p * high + (1 - p) * low
        risky = (np.logaddexp(np.log(p) + beta * high, np.log1p(-p) + beta * low)) / beta
        return self.safe_reward, float(risky)

    @staticmethod
    def action_probability(policy: ActorCriticPolicy, action: int) -> float:
        """
        :param policy: a policy with a categorical distribution over this env's two actions (``model.policy``)
        :param action: ``SAFE`` or ``RISKY``
        :return: the probability that ``policy`` picks ``action`` on the env's one observation
        """
        with th.no_grad():
            distribution = policy.get_distribution(th.ones((1, 1), device=policy.device))
        return float(distribution.distribution.probs[0, action])  # type: ignore[union-attr]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        return np.ones(1, dtype=np.float32), {}

    def step(self, action: np.int64) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if int(action) == self.SAFE:
            reward = self.safe_reward
        else:
            reward = self.risky_high if self.np_random.random() < self.risky_prob else self.risky_low
        return np.ones(1, dtype=np.float32), reward, True, False, {}
