"""
Optimal execution, where the criterion's optimum is known in closed form at every beta: each member
against its parent on ``OptimalExecution-v0`` (``OptimalExecutionDiscrete-v0`` for RSDQN and DQN), Almgren-Chriss's
liquidation with their example's parameters. Under CARA utility (``beta = -A``) the optimal policy is deterministic
and is the closed-form schedule (:func:`~sb3_rsreinforce.envs.optimal_execution.almgren_chriss_schedule`): TWAP at
beta = 0, ever more front-loaded as beta falls (``kappa T`` = 1.5 at -0.5, 2.6 at -1.5, 4.2 at -4).

Each run trains one member at one beta (its parent exactly at beta = 0: REINFORCE, PPO, SAC, TD3, DQN), with
``gamma = 1`` and the algorithm's defaults otherwise (measure before tuning), then rolls its deterministic policy out
once: the observation holds no price, so that is its schedule. It measures:

- the largest gap between the learned holdings and the closed form's, as a fraction of the block;
- the schedule's exact certainty equivalent at the run's beta (the return is Gaussian), and its regret against the
  optimum's, also as a share of the gap between TWAP and the optimum (0: the optimum; 1: no better than TWAP).

    python -m rsreinforce_experiments execution --seeds 5 --workers 2 --out docs/results/risk/execution
"""

import argparse
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rsreinforce_experiments.runner import add_seed_arguments, seed_range, write_summary
from rsreinforce_experiments.statistics import interval_cell, iqm_with_interval

HELP = "optimal execution: every member against Almgren-Chriss's closed-form optimum at every beta"
OUT = "runs/execution"
EXTRAS: tuple[tuple[str, tuple[str, ...]], ...] = ()

MEMBERS = ("rsreinforce", "rsppo", "rssac", "rstd3", "rsdqn")
NAMES = {"rsreinforce": "RSReinforce", "rsppo": "RSPPO", "rssac": "RSSAC", "rstd3": "RSTD3", "rsdqn": "RSDQN"}
PARENTS = {"rsreinforce": "REINFORCE", "rsppo": "PPO", "rssac": "SAC", "rstd3": "TD3", "rsdqn": "DQN"}
"""What each member is at beta = 0."""
BETAS = (0.0, -0.5, -1.5, -4.0)
TIMESTEPS = {"rsreinforce": 50_000, "rsppo": 50_000, "rssac": 20_000, "rstd3": 20_000, "rsdqn": 30_000}
"""Steps per run (an episode is 10 steps): 2,000 to 5,000 liquidations."""
KWARGS: dict[str, dict[str, Any]] = {
    "rsreinforce": {},
    "rsppo": {},
    "rssac": {"learning_starts": 1000},
    "rstd3": {"learning_starts": 1000},
    "rsdqn": {"learning_starts": 1000},
}
"""Beyond ``gamma = 1``, the algorithm's defaults: measure before tuning."""
ENV_IDS = {member: "OptimalExecutionDiscrete-v0" if member == "rsdqn" else "OptimalExecution-v0" for member in MEMBERS}


@dataclass(frozen=True)
class ExecutionRun:
    """One member (at beta = 0: its parent) at one beta, one seed."""

    member: str
    beta: float
    seed: int
    timesteps: int

    @property
    def name(self) -> str:
        return f"{self.member}__beta{self.beta:+g}__seed{self.seed}"

    def path(self, out: Path) -> Path:
        return out / "runs" / "execution" / f"{self.name}.json"

    def train(self, out: Path) -> dict[str, Any]:
        return train_and_measure(self)

    def is_complete(self, record: dict[str, Any]) -> bool:
        return "holdings" in record and "regret" in record


RUN = ExecutionRun


def algorithm(member: str) -> type:
    """:return: the member's class (RSReinforce, RSPPO, RSSAC, RSTD3 or RSDQN), by its name in :data:`NAMES`"""
    import sb3_rsreinforce

    return getattr(sb3_rsreinforce, NAMES[member])


def learned_holdings(model: Any, env: Any) -> np.ndarray:
    """:return: the holdings ``x_0..x_N`` of one roll-out of ``model``'s deterministic policy on ``env``"""
    observation, _ = env.reset(seed=0)
    holdings, done = [env.get_wrapper_attr("problem").shares], False
    while not done:
        action = model.predict(observation, deterministic=True)[0]
        observation, _, done, _, info = env.step(action)
        holdings.append(info["shares_left"])
    return np.array(holdings)


def train_and_measure(run: Any, kwargs: dict[str, Any] | None = None) -> dict[str, Any]:
    """
    Train one run, then measure its deterministic schedule against the closed form.

    :param run: an :class:`ExecutionRun`, or a run of another study with its ``member``, ``beta``, ``seed`` and
        ``timesteps``
    :param kwargs: the algorithm's keyword arguments beyond ``gamma = 1`` (default: the member's :data:`KWARGS`)
    :return: the run's record
    """
    import gymnasium as gym
    import torch as th
    from stable_baselines3.common.monitor import Monitor

    from sb3_rsreinforce.envs.optimal_execution import (
        almgren_chriss_schedule,
        schedule_certainty_equivalent,
        twap_schedule,
    )

    th.set_num_threads(1)
    start = time.perf_counter()
    env = Monitor(gym.make(ENV_IDS[run.member]))
    model = algorithm(run.member)(
        "MlpPolicy",
        env,
        beta=run.beta,
        gamma=1.0,
        seed=run.seed,
        device="cpu",
        **(KWARGS[run.member] if kwargs is None else kwargs),
    )
    model.learn(run.timesteps)
    test_env = gym.make(ENV_IDS[run.member])
    problem = test_env.get_wrapper_attr("problem")
    holdings = learned_holdings(model, test_env)
    optimum = almgren_chriss_schedule(run.beta, problem)
    certainty_equivalent = schedule_certainty_equivalent(holdings, run.beta, problem)
    best = schedule_certainty_equivalent(optimum, run.beta, problem)
    twap = schedule_certainty_equivalent(twap_schedule(problem), run.beta, problem)
    regret = best - certainty_equivalent
    return {
        "spec": asdict(run),
        "holdings": [float(x / problem.shares) for x in holdings],
        "optimal_holdings": [float(x / problem.shares) for x in optimum],
        "largest_gap": float(np.max(np.abs(holdings - optimum)) / problem.shares),
        "certainty_equivalent": certainty_equivalent,
        "optimal_certainty_equivalent": best,
        "twap_certainty_equivalent": twap,
        "regret": regret,
        "regret_share": regret / (best - twap) if best - twap > 1e-12 else None,
        "train_seconds": round(time.perf_counter() - start, 1),
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Members, betas, seeds and the budget."""
    parser.add_argument("--members", nargs="+", choices=MEMBERS, default=list(MEMBERS))
    parser.add_argument("--betas", nargs="+", type=float, default=list(BETAS))
    add_seed_arguments(parser, 5)
    parser.add_argument("--timesteps", type=int, default=None, help="steps per run (default: each member's own)")


def runs(args: argparse.Namespace) -> list[ExecutionRun]:
    """Per seed, each member at each beta: a partial sweep covers every cell with its first seeds."""
    if args.timesteps is not None and args.timesteps < 1:
        raise ValueError(f"--timesteps must be >= 1, got {args.timesteps}")
    if any(beta > 0 for beta in args.betas):
        raise ValueError(f"--betas must be <= 0 (the closed form is risk-averse), got {args.betas}")
    return [
        ExecutionRun(member, beta, seed, args.timesteps or TIMESTEPS[member])
        for seed in seed_range(args)
        for member in args.members
        for beta in args.betas
    ]


def summarize(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per member and beta: the seeds, the regret (and its share of TWAP's) and the largest gap, IQM with interval."""
    groups: dict[str, Any] = {}
    cells = sorted({(r["spec"]["member"], r["spec"]["beta"]) for r in records}, key=lambda c: (MEMBERS.index(c[0]), -c[1]))
    for member, beta in cells:
        rows = sorted((r for r in records if (r["spec"]["member"], r["spec"]["beta"]) == (member, beta)), key=seed_of)
        groups[f"{member}__beta{beta:+g}"] = {
            "member": member,
            "algorithm": PARENTS[member] if beta == 0 else NAMES[member],
            "beta": beta,
            "seeds": len(rows),
            "timesteps": sorted({r["spec"]["timesteps"] for r in rows}),
            "optimal_certainty_equivalent": rows[0]["optimal_certainty_equivalent"],
            "twap_certainty_equivalent": rows[0]["twap_certainty_equivalent"],
            **regret_metrics(rows),
        }
    return groups


def regret_metrics(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """
    :param rows: the records of one group of runs
    :return: their regret, its share of TWAP's (None where no run has one) and the largest gap (IQMs with
        intervals), their schedules and their training hours
    """
    shares = [r["regret_share"] for r in rows if r["regret_share"] is not None]
    return {
        "regret": iqm_with_interval([r["regret"] for r in rows]),
        "regret_share": iqm_with_interval(shares) if shares else None,
        "largest_gap": iqm_with_interval([r["largest_gap"] for r in rows]),
        "holdings": [r["holdings"] for r in rows],
        "train_hours": round(sum(r["train_seconds"] for r in rows) / 3600, 3),
    }


def metric_cell(metric: dict[str, float] | None, digits: int = 3) -> str:
    """A table cell: ``IQM [low, high]``, or a dash where there is no metric (no share at beta = 0)."""
    return "-" if metric is None else interval_cell(metric, digits)


def seed_of(record: dict[str, Any]) -> int:
    return int(record["spec"]["seed"])


def summary_markdown(summary: dict[str, Any]) -> str:
    """The table: per member and beta, the regret, its share of TWAP's gap, and the largest gap to the closed form."""
    cell = metric_cell
    lines = [
        "OptimalExecution-v0 (RSDQN and DQN: its Discrete(21) variant); gamma = 1, each algorithm's defaults.",
        "IQM over seeds [95% bootstrap]. Regret: the closed-form optimum's certainty equivalent minus the learned",
        "deterministic schedule's, exact, at the run's beta, in millions of dollars; as a share of TWAP's (0: the optimum,",
        "1: TWAP; none at beta = 0, where TWAP is the optimum). Largest gap: max |x_j - x*_j| over the periods, as a",
        "fraction of the block.",
        "",
        "| algorithm | beta | seeds | optimum's CE | TWAP's CE | regret | regret / TWAP's | largest gap | CPU-h |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in summary.values():
        lines.append(
            f"| {row['algorithm']} | {row['beta']:+g} | {row['seeds']} | {row['optimal_certainty_equivalent']:.3f} "
            f"| {row['twap_certainty_equivalent']:.3f} | {cell(row['regret'])} | {cell(row['regret_share'], 2)} "
            f"| {cell(row['largest_gap'])} | {row['train_hours']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def plot(summary: dict[str, Any], path: Path) -> None:
    """One panel per beta (two per row): the closed form's inventory curve, TWAP's, and each member's learned curves."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sb3_rsreinforce.envs.optimal_execution import ExecutionProblem, almgren_chriss_schedule

    problem = ExecutionProblem()
    betas = sorted({row["beta"] for row in summary.values()}, reverse=True)
    columns = min(len(betas), 2)
    panel_rows = -(-len(betas) // columns)
    figure, grid = plt.subplots(
        panel_rows, columns, figsize=(5.2 * columns, 4.0 * panel_rows), sharey=True, squeeze=False, layout="constrained"
    )
    for unused in grid.flat[len(betas) :]:
        unused.set_axis_off()
    axes = grid.flat[: len(betas)]
    colors = dict(zip(MEMBERS, ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"), strict=True))
    for axis, beta in zip(axes, betas, strict=True):
        rows = [row for row in summary.values() if row["beta"] == beta]
        periods = np.arange(problem.periods + 1)
        optimum = almgren_chriss_schedule(beta, problem) / problem.shares
        axis.plot(periods, 1 - periods / periods[-1], color="grey", linestyle="--", linewidth=1.2, label="TWAP")
        axis.plot(periods, optimum, color="black", linewidth=2.2, label="Almgren-Chriss (optimum)")
        for row in rows:
            for index, holdings in enumerate(row["holdings"]):
                label = f"{NAMES[row['member']]} ({PARENTS[row['member']]} at beta 0)" if index == 0 else None
                axis.plot(periods, holdings, color=colors[row["member"]], alpha=0.6, linewidth=1, label=label)
        axis.set(title=f"beta = {beta:g}", xlabel="period", ylabel="shares left (fraction of the block)")
        axis.grid(alpha=0.3)
    handles, labels = [], []
    for axis in axes:
        for handle, label in zip(*axis.get_legend_handles_labels(), strict=True):
            if label not in labels:
                handles.append(handle)
                labels.append(label)
    figure.legend(handles, labels, loc="outside lower center", ncols=3)
    figure.suptitle("Optimal execution: learned inventory curves (each seed) against the closed-form optimum")
    figure.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(figure)


def write_outputs(records: Sequence[dict[str, Any]], out: Path) -> dict[str, Any]:
    """``summary.json``, ``summary.md`` and ``execution.png`` in ``out``."""
    summary = summarize(records)
    out.mkdir(parents=True, exist_ok=True)
    write_summary(out, summary_markdown(summary), {"groups": summary})
    plot(summary, out / "execution.png")
    return summary
