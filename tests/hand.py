"""Hand computations shared by the tests: the textbook formulas, written out in plain Python."""

from collections.abc import Sequence


def reward_to_go_by_hand(rewards: Sequence[float], gamma: float) -> list[float]:
    """``R_t = sum_{u >= t} gamma^(u - t) r_u`` of one complete episode, by the definition (a double loop)."""
    n = len(rewards)
    return [sum(gamma ** (u - t) * float(rewards[u]) for u in range(t, n)) for t in range(n)]
