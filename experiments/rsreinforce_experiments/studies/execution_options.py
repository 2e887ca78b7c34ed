"""
Why the policy-gradient members and RSDQN miss the execution optimum: the study ``execution``'s
runs again, each member beside the options that address one suspected cause, side by side on the same seeds.

- RSReinforce and RSPPO: SB3's Gaussian policy starts at std 1 (``log_std_init=0``), wider than the whole [0, 1]
  action range, so most early actions are clipped to 0 or 1 and the mean can leave the range, where every sample
  clips to the same sale and no return tells the actions apart. ``std`` starts the std at exp(-1.5) = 0.22.
- RSReinforce: its default estimator is the paper's Eq. 11 (reward-to-go in the exponential), biased at
  ``gamma = 1``; ``std_exact`` adds Eq. 15 (``estimator="episode"``), the exact gradient. Its learning rate, 1e-2,
  was set on CartPole; ``std_exact_slow`` adds 1e-3, and ``std_exact_slow_4x`` trains that for 4 times the budget.
- RSDQN: DQN's defaults are Atari's (a target update every 1e4 steps: 3 in a run here, exploration over 10%);
  ``grid_settings`` are benchmark 2a's (learning rate 1e-3, a target update every 500 steps, exploration over 30%).

The measurements are the study ``execution``'s: the deterministic schedule against the closed form, its exact
certainty equivalent and regret.

    python -m rsreinforce_experiments execution-options --seeds 3 --workers 2 --out docs/results/risk/execution_options
"""

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rsreinforce_experiments.runner import add_seed_arguments, seed_range, write_summary
from rsreinforce_experiments.studies import execution

HELP = "optimal execution: each member's defaults beside the options that address why it misses the optimum"
OUT = "runs/execution_options"
EXTRAS: tuple[tuple[str, tuple[str, ...]], ...] = ()

SMALL_STD = {"policy_kwargs": {"log_std_init": -1.5}}
OPTIONS: dict[str, dict[str, dict[str, Any]]] = {
    "rsreinforce": {
        "defaults": {},
        "std": SMALL_STD,
        "std_exact": {**SMALL_STD, "estimator": "episode"},
        "std_exact_slow": {**SMALL_STD, "estimator": "episode", "learning_rate": 1e-3},
        "std_exact_slow_4x": {**SMALL_STD, "estimator": "episode", "learning_rate": 1e-3},
    },
    "rsppo": {"defaults": {}, "std": SMALL_STD},
    "rsdqn": {
        "defaults": execution.KWARGS["rsdqn"],
        "grid_settings": {
            **execution.KWARGS["rsdqn"],
            "learning_rate": 1e-3,
            "target_update_interval": 500,
            "exploration_fraction": 0.3,
        },
    },
}
"""Per member, each option's keyword arguments (beyond ``gamma = 1``); ``defaults`` are the study ``execution``'s."""
BUDGET_FACTORS = {"std_exact_slow_4x": 4}
"""Options trained for a multiple of the study ``execution``'s budget (1 for the others)."""


@dataclass(frozen=True)
class OptionRun:
    """One member with one option at one beta, one seed."""

    member: str
    option: str
    beta: float
    seed: int
    timesteps: int

    @property
    def name(self) -> str:
        return f"{self.member}__{self.option}__beta{self.beta:+g}__seed{self.seed}"

    def path(self, out: Path) -> Path:
        return out / "runs" / "execution_options" / f"{self.name}.json"

    def train(self, out: Path) -> dict[str, Any]:
        return execution.train_and_measure(self, OPTIONS[self.member][self.option])

    def is_complete(self, record: dict[str, Any]) -> bool:
        return "holdings" in record and "regret" in record


RUN = OptionRun


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Members, betas and seeds (the budgets are the study ``execution``'s)."""
    parser.add_argument("--members", nargs="+", choices=list(OPTIONS), default=list(OPTIONS))
    parser.add_argument("--betas", nargs="+", type=float, default=list(execution.BETAS))
    add_seed_arguments(parser, 3)


def runs(args: argparse.Namespace) -> list[OptionRun]:
    """Per seed, each member's options at each beta."""
    if any(beta > 0 for beta in args.betas):
        raise ValueError(f"--betas must be <= 0 (the closed form is risk-averse), got {args.betas}")
    return [
        OptionRun(member, option, beta, seed, execution.TIMESTEPS[member] * BUDGET_FACTORS.get(option, 1))
        for seed in seed_range(args)
        for member in args.members
        for option in OPTIONS[member]
        for beta in args.betas
    ]


def summarize(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per member, option and beta: the seeds, and the regret, its share of TWAP's and the largest gap (IQMs)."""
    summary: dict[str, Any] = {}
    keys = {(r["spec"]["member"], r["spec"]["option"], r["spec"]["beta"]) for r in records}
    members = list(OPTIONS)
    for member, option, beta in sorted(keys, key=lambda k: (members.index(k[0]), list(OPTIONS[k[0]]).index(k[1]), -k[2])):
        rows = [r for r in records if (r["spec"]["member"], r["spec"]["option"], r["spec"]["beta"]) == (member, option, beta)]
        rows.sort(key=execution.seed_of)
        summary[f"{member}__{option}__beta{beta:+g}"] = {
            "member": member,
            "option": option,
            "kwargs": OPTIONS[member][option],
            "beta": beta,
            "seeds": len(rows),
            **execution.regret_metrics(rows),
        }
    return summary


def summary_markdown(summary: dict[str, Any]) -> str:
    """The table: per member, option and beta, the regret, its share of TWAP's and the largest gap."""
    cell = execution.metric_cell
    lines = [
        "OptimalExecution-v0 (RSDQN: its Discrete(21) variant), gamma = 1, the study execution's budgets; IQM over",
        "seeds [95% bootstrap]. Regret and its share of TWAP's as in the study execution (0: the optimum, 1: TWAP).",
        "",
        "| member | option | beta | seeds | regret | regret / TWAP's | largest gap | CPU-h |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in summary.values():
        lines.append(
            f"| {execution.NAMES[row['member']]} | {row['option']} | {row['beta']:+g} | {row['seeds']} "
            f"| {cell(row['regret'])} | {cell(row['regret_share'], 2)} | {cell(row['largest_gap'])} "
            f"| {row['train_hours']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def write_outputs(records: Sequence[dict[str, Any]], out: Path) -> dict[str, Any]:
    """``summary.json`` and ``summary.md`` in ``out``."""
    summary = summarize(records)
    write_summary(out, summary_markdown(summary), {"groups": summary})
    return summary
