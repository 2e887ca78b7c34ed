"""
Every study of the package, one module each, with the same surface (:class:`~rsreinforce_experiments.study.Study`):
its runs, how one run trains and measures, and how the records become a summary and figures.

``STUDIES`` names them for the command line, each with its option defaults where a name is a study with other
defaults (``one-episode`` is the paper's protocol with Algorithm 1's batch).
"""

from pathlib import Path
from typing import Any, NamedTuple

from rsreinforce_experiments.studies import (
    beta_choice,
    critic_divergence,
    defaults,
    execution,
    execution_options,
    gaussian_choice,
    gradient_flow,
    highway,
    known_optima,
    paper,
    risky_layouts,
    risky_path,
    robustness,
    learning,
    lunar_wind,
    zoo_check,
)
from rsreinforce_experiments.study import Study


class Command(NamedTuple):
    """A study under a command name, with option defaults beyond its own, and its one-line help."""

    study: Study
    defaults: dict[str, Any]
    help: str


def command(study: Study, **defaults: Any) -> Command:
    """The study under its own defaults and help line."""
    return Command(study, defaults, study.HELP)


STUDIES: dict[str, Command] = {
    "reproduce": command(paper),
    "one-episode": Command(
        paper,
        {
            "episodes_per_update": 1,
            "adam_eps": 1e-8,
            "arms": ["rs", "reinforce", "reinforce_const", "reinforce_value"],
            "out": Path("runs/one_episode"),
        },
        "benchmark 2c: the paper's protocol as Algorithm 1 is written (one episode per update, Adam eps 1e-8)",
    ),
    "risky-path": command(risky_path),
    "robustness": command(robustness),
    "defaults": command(defaults),
    "learning": command(learning),
    "zoo-check": command(zoo_check),
    "gaussian-choice": command(gaussian_choice),
    "lunar-wind": command(lunar_wind),
    "beta-choice": command(beta_choice),
    "execution": command(execution),
    "execution-options": command(execution_options),
    "risky-layouts": command(risky_layouts),
    "critic-divergence": command(critic_divergence),
    "highway": command(highway),
    "known-optima": command(known_optima),
    "gradient-flow": command(gradient_flow),
}
"""Every study by its command name."""
