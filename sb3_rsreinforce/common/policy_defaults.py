"""
The initial spread of RSPPO's Gaussian policy, from the action space's range.

SB3's Gaussian policy starts at a standard deviation of 1 (``log_std_init=0``) whatever the action range. On a
range narrower than about 4, most sampled actions then fall outside it and are clipped to its bounds: actions that
differ by a standard deviation are executed as the same bound, so their returns stop telling them apart, and the
policy's mean drifts onto a bound. On ``OptimalExecution-v0`` (actions in [0, 1]) RSPPO with SB3's spread held the
whole block to the end at beta -4 (a regret of 8.28 times TWAP's), and 0.65 starting at a standard deviation of 0.22.

So where the user gives no ``log_std_init``, RSPPO starts at a quarter of the narrowest bound-to-bound range
(:data:`SPREAD_FRACTION`) where that is narrower than SB3's 1: the range is then the mean's +- 2 standard deviations,
about 95% of the actions inside it from its centre. A range of 4 or more (Pendulum's [-2, 2], or no bounds) keeps SB3's
spread. On the known-optima benchmark's continuous tasks (5 seeds) this lowered RSPPO's regret share in 10 of its 11
cells. RSReinforce keeps SB3's spread: with this one alone it did better in 7 of the 11 and worse in 3 (among them
stopping on its overflow error at beta -4 in 2 of 5 runs), for its learning rate of 1e-2 is the other cause.
"""

import math
from typing import Any

import numpy as np
from gymnasium import spaces

SPREAD_FRACTION = 0.25
"""The initial standard deviation of a Gaussian policy as a share of the action range (its narrowest dimension's)."""


def initial_log_std(action_space: spaces.Space) -> float | None:
    """
    :param action_space: the algorithm's action space
    :return: ``log(SPREAD_FRACTION * min(high - low))`` for a Box bounded on every side whose narrowest range is
        positive and under ``1 / SPREAD_FRACTION``; None for any other space (no Gaussian policy, no range to measure
        the spread against, or one wide enough for SB3's standard deviation of 1)
    """
    if not isinstance(action_space, spaces.Box) or not action_space.is_bounded("both"):
        return None
    width = float(np.min(action_space.high.astype(np.float64) - action_space.low.astype(np.float64)))
    return math.log(SPREAD_FRACTION * width) if 0 < SPREAD_FRACTION * width < 1 else None


def with_initial_spread(policy_kwargs: dict[str, Any], action_space: spaces.Space, use_sde: bool) -> dict[str, Any]:
    """
    The policy's keyword arguments with ``log_std_init`` set to :func:`initial_log_std` of the action space, unless
    they give one, or the policy uses gSDE (whose ``log_std_init`` is the spread of its noise matrix's weights, not of
    the actions), or :func:`initial_log_std` is None (SB3's own spread). Applied when the policy is built, so that
    the saved ``policy_kwargs`` are the user's own.

    :param policy_kwargs: the user's policy keyword arguments
    :param action_space: the algorithm's action space
    :param use_sde: whether the policy uses gSDE
    """
    log_std = None if use_sde or "log_std_init" in policy_kwargs else initial_log_std(action_space)
    return policy_kwargs if log_std is None else {**policy_kwargs, "log_std_init": log_std}
