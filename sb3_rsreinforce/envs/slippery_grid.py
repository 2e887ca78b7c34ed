"""A small slippery gridworld: a short path along hazards or a long safe one, where risk preferences part."""

from typing import Any

import numpy as np
from gymnasium import Env, spaces

LAYOUT = (
    ".....",
    ".....",
    "S...G",
    ".HHH.",
)
"""The default layout: start ``S``, goal ``G``, hazards ``H``. The short route (4 steps) runs along the hazards
(row 2), the safe one (6 steps) a row above them. With the default slip and rewards, the exponential criterion's
optimal route is the short one for ``beta`` above about -0.1316 and the safe one below, down to about -0.9
(exact dynamic programming: :mod:`sb3_rsreinforce.envs.grid_dp`, tested in ``tests/test_grid_dp.py``)."""

MOVES = ((-1, 0), (0, 1), (1, 0), (0, -1))  # up, right, down, left


class SlipperyGridEnv(Env[np.ndarray, np.int64]):
    """
    Move up, right, down or left (actions 0-3). With probability ``slip`` the move goes in a direction drawn
    uniformly from the four instead (so a cell next to a hazard risks a fall with probability ``slip / 4`` per step).
    Every step pays ``step_reward``; stepping into a hazard ends the episode with ``hazard_reward`` added, reaching
    the goal ends it; a move into the border leaves the agent in place. The observation is the one-hot cell.
    Episodes are truncated after ``max_steps`` steps.

    :meth:`transitions` lists the exact dynamics, for dynamic programming (:mod:`sb3_rsreinforce.envs.grid_dp` solves the
    exponential criterion exactly on it).

    :param layout: rows of ``.`` (free), ``S`` (start, one), ``G`` (goal) and ``H`` (hazard)
    :param slip: probability that a move goes in a random direction
    :param step_reward: reward of every step
    :param hazard_reward: reward added when stepping into a hazard
    :param max_steps: truncation
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        layout: tuple[str, ...] = LAYOUT,
        slip: float = 0.1,
        step_reward: float = -1.0,
        hazard_reward: float = -15.0,
        max_steps: int = 100,
    ):
        if len({len(row) for row in layout}) != 1 or sum(row.count("S") for row in layout) != 1:
            raise ValueError(f"layout must be rows of equal length with exactly one 'S', got {layout!r}")
        if set("".join(layout)) - set(".SGH"):
            raise ValueError(f"layout may only hold '.', 'S', 'G' and 'H', got {layout!r}")
        if not 0 <= slip <= 1:
            raise ValueError(f"slip must be in [0, 1], got {slip}")
        self.layout = tuple(layout)
        self.slip, self.step_reward, self.hazard_reward, self.max_steps = slip, step_reward, hazard_reward, max_steps
        self.shape = (len(layout), len(layout[0]))
        self.n_cells = self.shape[0] * self.shape[1]
        self.start = next(r * self.shape[1] + c for r, row in enumerate(layout) for c, cell in enumerate(row) if cell == "S")
        self.observation_space = spaces.Box(0.0, 1.0, shape=(self.n_cells,), dtype=np.float32)
        self.action_space = spaces.Discrete(4)
        self.cell = self.start
        self.steps = 0

    def kind(self, cell: int) -> str:
        """``"."``, ``"S"``, ``"G"`` or ``"H"``"""
        return self.layout[cell // self.shape[1]][cell % self.shape[1]]

    def terminal(self, cell: int) -> bool:
        return self.kind(cell) in "GH"

    def moved(self, cell: int, direction: int) -> int:
        """The cell one move away (the same cell at the border)."""
        row, col = divmod(cell, self.shape[1])
        d_row, d_col = MOVES[direction]
        if 0 <= row + d_row < self.shape[0] and 0 <= col + d_col < self.shape[1]:
            return (row + d_row) * self.shape[1] + col + d_col
        return cell

    def transitions(self, cell: int, action: int) -> list[tuple[float, int, float]]:
        """:return: the ``(probability, next cell, reward)`` of every outcome of ``action`` in ``cell``"""
        outcomes: dict[int, float] = {}
        for direction in range(4):
            probability = self.slip / 4 + (1 - self.slip) * (direction == action)
            if probability > 0:
                target = self.moved(cell, direction)
                outcomes[target] = outcomes.get(target, 0.0) + probability
        return [
            (p, target, self.step_reward + (self.hazard_reward if self.kind(target) == "H" else 0.0))
            for target, p in outcomes.items()
        ]

    def _obs(self) -> np.ndarray:
        obs = np.zeros(self.n_cells, dtype=np.float32)
        obs[self.cell] = 1.0
        return obs

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.cell, self.steps = self.start, 0
        return self._obs(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        direction = int(action) if self.np_random.random() >= self.slip else int(self.np_random.integers(4))
        self.cell = self.moved(self.cell, direction)
        self.steps += 1
        hazard = self.kind(self.cell) == "H"
        reward = self.step_reward + (self.hazard_reward if hazard else 0.0)
        terminated = self.terminal(self.cell)
        return self._obs(), reward, terminated, self.steps >= self.max_steps and not terminated, {"hazard": hazard}


def random_layout(seed: int) -> tuple[str, ...]:
    """
    A seeded layout of the risky path's kind: ``S`` and ``G`` at the two ends of one row, a row of hazards below
    that row (and with two hazard rows, one above it too, so the short route runs between them), each hazard row
    spanning the middle columns; 4 to 7 rows, 5 to 7 columns. Free rows above (and below) give the longer routes
    round the hazards. Which route is optimal at which beta is the DP's to say
    (:func:`~sb3_rsreinforce.envs.grid_dp.switch_beta`).

    :param seed: the layout's seed: the same seed, the same layout
    :return: the layout's rows, for :class:`SlipperyGridEnv`'s ``layout``
    """
    rng = np.random.default_rng(seed)
    rows, columns = int(rng.integers(4, 8)), int(rng.integers(5, 8))
    hazard_rows = int(rng.integers(1, 3)) if rows >= 5 else 1
    # the start row has the hazards below it, and with two hazard rows one above it, and a free row above those
    lowest, highest = hazard_rows, rows - 2
    start_row = int(rng.integers(lowest, highest + 1))
    grid = [["."] * columns for _ in range(rows)]
    middle = columns // 2
    for hazard_row in [start_row + 1] + ([start_row - 1] if hazard_rows == 2 else []):
        first, last = int(rng.integers(1, middle + 1)), int(rng.integers(middle, columns - 1))
        for column in range(first, last + 1):
            grid[hazard_row][column] = "H"
    grid[start_row][0], grid[start_row][columns - 1] = "S", "G"
    return tuple("".join(row) for row in grid)
