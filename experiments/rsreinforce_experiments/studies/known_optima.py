"""
Known optima: every member, built as a user builds it, on every task of known optimum its action space allows.

Each run is ``Member("MlpPolicy", env, beta=b, gamma=1, seed=s)`` and ``learn(budget)``: nothing else, and one
budget per member for every task (:data:`BUDGETS`). The trained policy is then read deterministically (what
``predict(deterministic=True)`` deploys) and its certainty equivalent at the run's beta computed exactly:

- ``layout35``, ``layout36``, ``layout38``: the risky path on three random layouts that neither benchmark 2a nor the
  risky-layouts study used (:func:`~rsreinforce_experiments.studies.risky_layouts.kept_layouts`' 21st to 23rd), at
  half its DP switch (the short route optimal) and twice it (a route round the hazards); the exact DP
  (:mod:`~sb3_rsreinforce.envs.grid_dp`). Discrete.
- ``execution`` and ``execution6``: Almgren-Chriss's liquidation at beta -0.5, -1.5 and -4, with
  ``OptimalExecution-v0``'s parameters and with another set (6 periods, sigma 1.5, eta 5e-6, g 1e-7): the closed
  form. RSDQN and RSQRDQN on the ``Discrete(21)`` variant (its best schedule on the grid is a little worse than the
  closed form).
- ``gaussian_choice``: ``GaussianChoiceEnv`` (5 steps, noise 2) at beta -1 and -2, optimum 0 and -0.5. Continuous.
- ``risky_choice``: ``RiskyChoiceEnv`` at beta -0.5 and -1, where the sure arm is optimal and the mean prefers the
  gamble. Discrete.
- ``linear_quadratic``: risk-sensitive LQ control (``LinearQuadratic-v0``, Jacobson 1973 and Whittle 1981) at beta
  0.5, -0.1 and -0.12: the optimum is a feedback law from a Riccati recursion with the noise inside it, the learned
  policy's value a DP on a grid of states (within 3e-4 of the closed form for linear laws). Continuous. A fair test
  unlike the others: the optimum depends on the state the noise has brought, and the risk-neutral law (the classic
  LQR's) is worse by a known amount (0.76, 0.96 and 2.1 at beta 0.5, -0.1 and -0.12).

The measure is the regret share: (optimum's CE - the policy's) / (optimum's CE - the risk-neutral optimum's), 0 at
the optimum and 1 at the risk-neutral reference (TWAP, the mean's arm or action, the risk-neutral DP route or LQR
gain), capped at :data:`SHARE_CAP` (a certainty equivalent of -inf, past an LQ breakdown, counts as the cap). Above
a layout's switch the risk-neutral route is the optimum and there is no share: the route is the measure there.

    python -m rsreinforce_experiments known-optima --seeds 5 --workers 2 --out docs/results/risk/known_optima
"""

import argparse
import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rsreinforce_experiments.runner import add_seed_arguments, seed_range, write_summary
from rsreinforce_experiments.statistics import interval_cell, iqm_with_interval

HELP = "known optima: every member with its defaults on every task of known optimum, as a regret share"
OUT = "runs/known_optima"
EXTRAS: tuple[tuple[str, tuple[str, ...]], ...] = ()

MEMBERS = ("rsreinforce", "rsppo", "rsdqn", "rssac", "rstd3", "rsddpg", "rsqrdqn", "rstqc")
NAMES = {
    "rsreinforce": "RSReinforce", "rsppo": "RSPPO", "rsdqn": "RSDQN", "rssac": "RSSAC", "rstd3": "RSTD3",
    "rsddpg": "RSDDPG", "rsqrdqn": "RSQRDQN", "rstqc": "RSTQC",
}  # fmt: skip
DISCRETE = ("rsreinforce", "rsppo", "rsdqn", "rsqrdqn")
CONTINUOUS = ("rsreinforce", "rsppo", "rssac", "rstd3", "rsddpg", "rstqc")
DISCRETE_EXECUTION = ("rsdqn", "rsqrdqn")
"""The value-based members, on the Discrete(21) variant of the execution tasks."""
BUDGETS = {
    "rsreinforce": 30_000, "rsppo": 30_000, "rsdqn": 30_000, "rssac": 10_000, "rstd3": 10_000, "rsddpg": 10_000,
    "rsqrdqn": 30_000, "rstqc": 10_000,
}  # fmt: skip
"""Training steps per run, the same for every task of a member."""
LAYOUTS = (35, 36, 38)
"""``kept_layouts``' 21st to 23rd: the risky-layouts study ran its first 20."""
EXECUTION_SETS: dict[str, dict[str, Any]] = {
    "execution": {},
    "execution6": {"periods": 6, "sigma": 1.5, "eta": 5e-6, "permanent_impact": 1e-7},
}
"""The ``ExecutionProblem`` parameters of each execution task."""
TASK_BETAS: dict[str, tuple[float, ...]] = {
    **{f"layout{seed}": () for seed in LAYOUTS},  # the layout's own two betas (its switch)
    "execution": (-0.5, -1.5, -4.0),
    "execution6": (-0.5, -1.5, -4.0),
    "gaussian_choice": (-1.0, -2.0),
    "risky_choice": (-0.5, -1.0),
    "linear_quadratic": (0.5, -0.1, -0.12),
}
TASKS = tuple(TASK_BETAS)
SHARE_CAP = 10.0
"""Regret shares above it (and -inf certainty equivalents) are recorded as it: the IQM stays finite."""
SEEDS = 5
FULL_RUNS = 550
"""The default sweep's runs, 110 a seed (every member, task and beta) at :data:`SEEDS` seeds: with fewer records the
summary says it is partial."""


def task_members(task: str) -> tuple[str, ...]:
    """:return: the members whose action space the task allows"""
    if task.startswith("layout") or task == "risky_choice":
        return DISCRETE
    if task.startswith("execution"):
        return MEMBERS  # RSDQN and RSQRDQN on the Discrete(21) variant
    return CONTINUOUS


def task_betas(task: str) -> dict[str, float]:
    """:return: the task's betas by a label (a layout's sides, or the beta itself)"""
    if task.startswith("layout"):
        from rsreinforce_experiments.studies.risky_layouts import layout_betas

        betas = layout_betas(int(task.removeprefix("layout")))
        assert betas is not None, f"{task} is not a kept layout"
        return dict(betas)
    return {f"{beta:+g}": beta for beta in TASK_BETAS[task]}


@dataclass(frozen=True)
class OptimumRun:
    """One member on one task at one of its betas, one seed."""

    member: str
    task: str
    label: str
    beta: float
    seed: int
    timesteps: int

    @property
    def name(self) -> str:
        return f"{self.member}__{self.task}__{self.label}__seed{self.seed}"

    def path(self, out: Path) -> Path:
        return out / "runs" / self.task / f"{self.name}.json"

    def train(self, out: Path) -> dict[str, Any]:
        return train_and_measure(self)

    def is_complete(self, record: dict[str, Any]) -> bool:
        return "regret_share" in record and "certainty_equivalent" in record


RUN = OptimumRun


def make_env(run: OptimumRun) -> Any:
    """:return: the run's training env (a fresh one serves the measurement)"""
    import gymnasium as gym

    from sb3_rsreinforce.envs import (
        DiscreteOptimalExecutionEnv,
        GaussianChoiceEnv,
        LinearQuadraticEnv,
        OptimalExecutionEnv,
        RiskyChoiceEnv,
    )

    if run.task.startswith("layout"):
        from rsreinforce_experiments.studies.risky_layouts import grid

        return grid(int(run.task.removeprefix("layout")))
    if run.task.startswith("execution"):
        kind = DiscreteOptimalExecutionEnv if run.member in DISCRETE_EXECUTION else OptimalExecutionEnv
        return kind(**EXECUTION_SETS[run.task])
    environment: gym.Env = {
        "gaussian_choice": GaussianChoiceEnv,
        "risky_choice": RiskyChoiceEnv,
        "linear_quadratic": LinearQuadraticEnv,
    }[run.task]()
    return environment


def share(optimum: float, value: float, reference: float) -> float | None:
    """:return: the regret share, capped at :data:`SHARE_CAP`; None where the reference is the optimum"""
    if optimum - reference < 1e-9:
        return None
    if not math.isfinite(value):
        return SHARE_CAP
    return float(min((optimum - value) / (optimum - reference), SHARE_CAP))


def measure(run: OptimumRun, model: Any) -> dict[str, Any]:
    """:return: the deterministic policy's certainty equivalent at the run's beta, the optimum's, the risk-neutral
    reference's, and what the task adds (a route, a schedule, actions, gains)"""
    env = make_env(run)
    if run.task.startswith("layout"):
        return measure_layout(run, model, env)
    if run.task.startswith("execution"):
        return measure_execution(run, model, env)
    if run.task == "gaussian_choice":
        actions = [float(model.predict(np.array([t / env.horizon], dtype=np.float32), deterministic=True)[0][0])
                   for t in range(env.horizon)]  # fmt: skip
        value = float(np.sum(env.certainty_equivalent(np.array(actions), run.beta)))
        optimum = env.horizon * float(env.certainty_equivalent(env.optimal_action(run.beta), run.beta))
        reference = env.horizon * float(env.certainty_equivalent(1.0, run.beta))
        return {"certainty_equivalent": value, "optimum": optimum, "reference": reference, "actions": actions}
    if run.task == "risky_choice":
        action = int(model.predict(np.ones(1, dtype=np.float32), deterministic=True)[0])
        values = env.certainty_equivalents(run.beta)
        means = env.certainty_equivalents(0.0)
        return {
            "certainty_equivalent": values[action], "optimum": max(values),
            "reference": values[int(np.argmax(means))], "action": action,
        }  # fmt: skip
    return measure_linear_quadratic(run, model, env)


def measure_layout(run: OptimumRun, model: Any, env: Any) -> dict[str, Any]:
    from sb3_rsreinforce.envs import grid_dp

    from rsreinforce_experiments.studies.risky_path import policy_probabilities

    greedy = np.argmax(policy_probabilities(model, env.n_cells), axis=1)
    one_hot = np.eye(4)[greedy]
    optimum_policy = grid_dp.solve(env, run.beta)[1]
    neutral_policy = grid_dp.solve(env, 0.0)[1]

    def value(policy: np.ndarray) -> float:
        return float(grid_dp.policy_value(env, policy, run.beta, env.max_steps)[env.start])

    return {
        "certainty_equivalent": value(one_hot), "optimum": value(optimum_policy), "reference": value(neutral_policy),
        "lane": grid_dp.route_lane(env, greedy), "dp_lane": grid_dp.route_lane(env, optimum_policy),
    }  # fmt: skip


def measure_execution(run: OptimumRun, model: Any, env: Any) -> dict[str, Any]:
    from sb3_rsreinforce.envs.optimal_execution import (
        optimal_certainty_equivalent,
        schedule_certainty_equivalent,
        twap_schedule,
    )

    from rsreinforce_experiments.studies.execution import learned_holdings

    problem = env.problem
    holdings = learned_holdings(model, env)
    return {
        "certainty_equivalent": schedule_certainty_equivalent(holdings, run.beta, problem),
        "optimum": optimal_certainty_equivalent(run.beta, problem),
        "reference": schedule_certainty_equivalent(twap_schedule(problem), run.beta, problem),
        "holdings": [float(x / problem.shares) for x in holdings],
    }


def measure_linear_quadratic(run: OptimumRun, model: Any, env: Any) -> dict[str, Any]:
    from sb3_rsreinforce.envs.linear_quadratic import (
        action_gains,
        linear_certainty_equivalent,
        optimal_certainty_equivalent,
        optimal_gains,
        policy_certainty_equivalent,
    )

    problem = env.problem

    def gains(t: int, states: np.ndarray) -> np.ndarray:
        observations = np.stack([states, np.full_like(states, 1 - t / problem.periods)], axis=1).astype(np.float32)
        return action_gains(model.predict(observations, deterministic=True)[0].reshape(-1), problem.gain_max)

    at_start = [float(gains(t, np.array([problem.start]))[0]) for t in range(problem.periods)]
    return {
        "certainty_equivalent": policy_certainty_equivalent(gains, run.beta, problem),
        "optimum": optimal_certainty_equivalent(run.beta, problem),
        "reference": linear_certainty_equivalent(optimal_gains(0.0, problem), run.beta, problem),
        "gains_at_start": at_start,
        "optimal_gains": optimal_gains(run.beta, problem).tolist(),
    }


def train_and_measure(run: OptimumRun) -> dict[str, Any]:
    """Train the member as a user builds it, then measure its deterministic policy; :return: the run's record"""
    import torch as th
    from stable_baselines3.common.monitor import Monitor

    import sb3_rsreinforce
    from sb3_rsreinforce.common.errors import ExponentialWeightError

    th.set_num_threads(1)
    start = time.perf_counter()
    algorithm = getattr(sb3_rsreinforce, NAMES[run.member])
    model = algorithm("MlpPolicy", Monitor(make_env(run)), beta=run.beta, gamma=1.0, seed=run.seed, device="cpu")
    untrained = measure(run, model)
    error = None
    try:
        model.learn(run.timesteps)
    except ExponentialWeightError as raised:  # what a user of these defaults gets: training stops with this error
        error = f"{type(raised).__name__} after {model.num_timesteps} steps: {raised}"
    measured = measure(run, model)
    value = measured["certainty_equivalent"]

    def regret_share(values: dict[str, Any]) -> float | None:
        return None if run.label == "above" else share(values["optimum"], values["certainty_equivalent"], values["reference"])

    record = {
        "spec": asdict(run),
        **measured,
        "certainty_equivalent": value if math.isfinite(value) and error is None else None,
        "regret_share": regret_share(measured) if error is None else SHARE_CAP,
        "untrained_share": regret_share(untrained),
        "seconds": round(time.perf_counter() - start, 1),
    }
    return record if error is None else {**record, "error": error}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Members, tasks, seeds and the budget."""
    parser.add_argument("--members", nargs="+", choices=MEMBERS, default=list(MEMBERS))
    parser.add_argument("--tasks", nargs="+", choices=TASKS, default=list(TASKS))
    add_seed_arguments(parser, SEEDS)
    parser.add_argument("--budget-scale", type=float, default=1.0, help="every member's budget times this")


def runs(args: argparse.Namespace) -> list[OptimumRun]:
    """Per seed, per task, its betas and members: a partial sweep covers every cell with its first seeds."""
    if not args.budget_scale > 0:
        raise ValueError(f"--budget-scale must be > 0, got {args.budget_scale}")
    return [
        OptimumRun(member, task, label, beta, seed, max(1, round(BUDGETS[member] * args.budget_scale)))
        for seed in seed_range(args)
        for task in args.tasks
        for label, beta in task_betas(task).items()
        for member in task_members(task)
        if member in args.members
    ]


def summarize(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per member, task and beta: the seeds, the regret share (IQM with interval), the seeds within 0.5, the route."""
    groups: dict[str, Any] = {}
    keys = sorted(
        {(r["spec"]["member"], r["spec"]["task"], r["spec"]["label"], r["spec"]["beta"]) for r in records},
        key=lambda key: (MEMBERS.index(key[0]), TASKS.index(key[1]), -key[3]),
    )
    for member, task, label, beta in keys:
        rows = [r for r in records if (r["spec"]["member"], r["spec"]["task"], r["spec"]["label"]) == (member, task, label)]
        rows.sort(key=lambda r: r["spec"]["seed"])
        shares = [r["regret_share"] for r in rows if r["regret_share"] is not None]
        group: dict[str, Any] = {
            "member": member, "task": task, "label": label, "beta": beta, "seeds": len(rows),
            "timesteps": sorted({r["spec"]["timesteps"] for r in rows}),
            "optimum": rows[0]["optimum"], "reference": rows[0]["reference"],
            "regret_share": iqm_with_interval(shares) if shares else None,
            "within_half": sum(value <= 0.5 for value in shares) if shares else None,
            "shares": shares,
            "untrained_shares": [r["untrained_share"] for r in rows if r["untrained_share"] is not None],
            "errors": sum("error" in r for r in rows),
            "cpu_hours": round(sum(r["seconds"] for r in rows) / 3600, 3),
        }  # fmt: skip
        if task.startswith("layout"):
            group["on_dp_route"] = sum(r["lane"] == r["dp_lane"] for r in rows)
        groups[f"{member}__{task}__{label}"] = group
    return groups


def run_count(summary: dict[str, Any]) -> int:
    """:return: the runs the summary's groups hold (the sweep is partial below :data:`FULL_RUNS`)"""
    return sum(group["seeds"] for group in summary.values())


def summary_markdown(summary: dict[str, Any]) -> str:
    """The table: per member, task and beta, the regret share, the seeds within 0.5 and (layouts) the route."""
    hours = sum(group["cpu_hours"] for group in summary.values())
    runs = run_count(summary)
    lines = [f"**Partial**: {runs} of the default sweep's {FULL_RUNS} runs ({SEEDS} seeds)."] if runs < FULL_RUNS else []
    lines += [
        'Every member as a user builds it (`Member("MlpPolicy", env, beta=b, gamma=1)`), one budget per member:',
        ", ".join(f"{NAMES[m]} {BUDGETS[m]:,} steps" for m in MEMBERS) + ".",
        "Regret share of the deterministic policy: 0 at the optimum, 1 at the risk-neutral reference, capped at",
        f"{SHARE_CAP:g}; IQM over seeds [95% bootstrap]; untrained: the median share of the same models before learning.",
        "Layouts: runs on the DP's route (above the switch, the risk-neutral route is the optimum: no share).",
        "Stopped: runs whose training raised ExponentialWeightError (the defaults' clear error), counted at the cap.",
        f"{hours:.2f} CPU-hours.",
        "",
        "| member | task | beta | seeds | regret share | seeds <= 0.5 | untrained | on the DP's route | CPU-h |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for group in summary.values():
        metric = "-" if group["regret_share"] is None else interval_cell(group["regret_share"], 2)
        within = "-" if group["within_half"] is None else f"{group['within_half']} of {len(group['shares'])}"
        route = f"{group['on_dp_route']} of {group['seeds']}" if "on_dp_route" in group else "-"
        untrained = f"{np.median(group['untrained_shares']):.2f}" if group["untrained_shares"] else "-"
        label = f"{group['beta']:+g}" + (f" ({group['label']})" if group["task"].startswith("layout") else "")
        seeds = f"{group['seeds']}" + (f" ({group['errors']} stopped)" if group.get("errors") else "")
        lines.append(
            f"| {NAMES[group['member']]} | {group['task']} | {label} | {seeds} | {metric} | {within} | {untrained} "
            f"| {route} | {group['cpu_hours']:.3f} |"
        )
    return "\n".join(lines) + "\n"


def plot(summary: dict[str, Any], path: Path) -> None:
    """Per member (a row of points), each task and beta's regret share per seed, against the target of 0.25."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = [key for key in summary if summary[key]["shares"]]
    columns = sorted({(summary[k]["task"], summary[k]["label"]) for k in cells}, key=lambda c: (TASKS.index(c[0]), c[1]))
    figure, axis = plt.subplots(figsize=(max(8.0, 0.55 * len(columns) + 3), 4.8), layout="constrained")
    palette = ("tab:blue", "tab:orange", "tab:purple", "tab:green", "tab:red", "tab:brown", "tab:pink", "tab:olive")
    colors = dict(zip(MEMBERS, palette, strict=True))
    offsets = dict(zip(MEMBERS, np.linspace(-0.3, 0.3, len(MEMBERS)), strict=True))
    for key in cells:
        group = summary[key]
        x = columns.index((group["task"], group["label"])) + offsets[group["member"]]
        shares = np.minimum(group["shares"], SHARE_CAP)
        axis.scatter(np.full(len(shares), x), shares, s=14, color=colors[group["member"]], alpha=0.8,
                     label=NAMES[group["member"]])  # fmt: skip
    axis.axhline(0.25, color="black", linestyle="--", linewidth=1, label="target (IQM 0.25)")
    axis.axhline(1.0, color="grey", linestyle=":", linewidth=1, label="risk-neutral reference")
    axis.set_yscale("symlog", linthresh=1.0)
    axis.set_ylim(-0.05, SHARE_CAP * 1.5)  # a share is at least 0 (the optimum), at most the cap
    axis.set_xticks(range(len(columns)), [f"{task}\n{label}" for task, label in columns], rotation=60, ha="right",
                    fontsize=8)  # fmt: skip
    axis.set(ylabel="regret share (0: optimum, 1: risk-neutral; symlog)", title="Known optima: each seed's regret share")
    axis.grid(alpha=0.3, axis="y")
    handles, labels = axis.get_legend_handles_labels()
    unique = dict(zip(labels, handles, strict=True))
    figure.legend(unique.values(), unique.keys(), loc="outside right upper")
    figure.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(figure)


def write_outputs(records: Sequence[dict[str, Any]], out: Path) -> dict[str, Any]:
    """``summary.json``, ``summary.md`` and ``known_optima.png`` in ``out``."""
    summary = summarize(records)
    runs = run_count(summary)
    document = {"partial": runs < FULL_RUNS, "runs": runs, "budgets": BUDGETS, "share_cap": SHARE_CAP, "groups": summary}
    write_summary(out, summary_markdown(summary), document)
    if summary:
        plot(summary, out / "known_optima.png")
    return summary
