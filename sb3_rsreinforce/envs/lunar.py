"""How a LunarLander episode ended, in its last ``info``: for crash and landing rates (``risk-eval --failure-info``)."""

from typing import Any, SupportsFloat

import gymnasium as gym

OUTCOMES = ("crashed", "landed", "truncated")


class LunarLanderOutcome(gym.Wrapper):
    """
    Adds to the last step's ``info`` of every episode of gymnasium's ``LunarLander`` (discrete or continuous, with or
    without wind) how it ended: ``info["outcome"]`` is ``"crashed"`` (gymnasium's -100 termination: the body touched
    the ground, or the lander left the screen), ``"landed"`` (its +100 termination: the lander came to rest) or
    ``"truncated"`` (the time limit: hovering), with the flags ``info["crashed"]`` and ``info["landed"]``. The env's
    own conditions are read, not the reward, which shaping also moves.

    :param env: a LunarLander env (``gym.make("LunarLander-v3", enable_wind=True)``, say)
    :raises TypeError: if ``env`` is not a LunarLander
    """

    def __init__(self, env: gym.Env) -> None:
        from gymnasium.envs.box2d.lunar_lander import LunarLander

        if not isinstance(env.unwrapped, LunarLander):
            raise TypeError(f"LunarLanderOutcome wraps gymnasium's LunarLander, got {type(env.unwrapped).__name__}")
        super().__init__(env)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        observation, reward, terminated, truncated, info = self.env.step(action)
        if terminated or truncated:
            if terminated and not self.env.unwrapped.lander.awake:  # type: ignore[attr-defined]
                outcome = "landed"  # gymnasium checks this last: it wins over a crash in the same step
            elif terminated:
                outcome = "crashed"
            else:
                outcome = "truncated"
            info = {**info, "outcome": outcome, "crashed": outcome == "crashed", "landed": outcome == "landed"}
        return observation, reward, terminated, truncated, info
