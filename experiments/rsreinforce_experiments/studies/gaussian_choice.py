"""
A continuous risky task with a known optimum, for RSSAC: ``GaussianChoiceEnv``, where each of an episode's steps is a
choice ``a`` in [-1, 1] whose reward is Gaussian, mean ``a``, spread ``noise (1 + a) / 2``. The certainty equivalent
of a step is ``a + (beta / 2) (noise (1 + a) / 2)^2`` and the steps are independent, so the optimal action is closed
form, ``-1 - 4 / (beta noise^2)`` clipped to [-1, 1] (1 for the mean; 0 at beta = -1 and -0.5 at -2 with the default
noise of 2). Each run trains :class:`~sb3_rsreinforce.RSSAC` at one beta (SAC exactly at beta = 0) with ``gamma = 1``,
then measures:

- the learned action: the deterministic action at each step's observation, against the optimum;
- the exact certainty equivalent of that deterministic policy at the run's beta, and its regret against the optimum's;
- with sampled actions (the trained policy), ``EVAL_EPISODES`` episodes: the mean return, its standard deviation and
  CVaR_0.1 (the lower tail: here the mean's route has the better tail too, so CVaR is not what beta buys).

    python -m rsreinforce_experiments gaussian-choice --seeds 5 --workers 2 --out docs/results/rssac/gaussian_choice
"""

import argparse
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rsreinforce_experiments.runner import add_seed_arguments, seed_range, write_summary
from rsreinforce_experiments.statistics import iqm_with_interval

HELP = "RSSAC on a continuous choice whose certainty-equivalent optimum is closed form"
OUT = "runs/gaussian_choice"
EXTRAS: tuple[tuple[str, tuple[str, ...]], ...] = ()

BETAS = (0.0, -0.75, -1.0, -1.5, -2.0, -3.0)
ENV_KWARGS: dict[str, Any] = {"horizon": 5, "noise": 2.0}
TIMESTEPS = 4000
RSSAC_KWARGS: dict[str, Any] = {
    "gamma": 1.0, "learning_rate": 1e-3, "batch_size": 64, "learning_starts": 200, "policy_kwargs": {"net_arch": [64, 64]},
}  # fmt: skip
"""SAC's defaults but a smaller network and batch, and gamma = 1 (the criterion of the whole episode's return)."""
EVAL_EPISODES = 200
CVAR_ALPHA = 0.1


@dataclass(frozen=True)
class ChoiceRun:
    """One RSSAC run on the Gaussian choice."""

    beta: float
    seed: int
    timesteps: int = TIMESTEPS

    @property
    def name(self) -> str:
        return f"rssac__beta{self.beta:+g}__seed{self.seed}"

    def path(self, out: Path) -> Path:
        return out / "runs" / "gaussian_choice" / f"{self.name}.json"

    def train(self, out: Path) -> dict[str, Any]:
        return train_and_measure(self)

    def is_complete(self, record: dict[str, Any]) -> bool:
        return len(record.get("returns", [])) == EVAL_EPISODES and "actions" in record


RUN = ChoiceRun


def train_and_measure(run: ChoiceRun) -> dict[str, Any]:
    """
    Train one run, then measure its actions, their exact certainty equivalent and sampled returns.

    :return: the run's record
    """
    import torch as th
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    from sb3_rsreinforce import RSSAC
    from sb3_rsreinforce.common.risk import cvar
    from sb3_rsreinforce.envs import GaussianChoiceEnv

    th.set_num_threads(1)
    start = time.perf_counter()
    model = RSSAC(
        "MlpPolicy", Monitor(GaussianChoiceEnv(**ENV_KWARGS)), beta=run.beta, seed=run.seed, device="cpu", **RSSAC_KWARGS
    )
    model.learn(run.timesteps)
    env = GaussianChoiceEnv(**ENV_KWARGS)
    observations = (np.arange(env.horizon, dtype=np.float32) / env.horizon)[:, None]
    actions = model.predict(observations, deterministic=True)[0][:, 0].astype(np.float64)
    optimum = env.optimal_action(run.beta)
    certainty_equivalent = float(np.sum(env.certainty_equivalent(actions, run.beta)))
    best = float(env.horizon * env.certainty_equivalent(optimum, run.beta))
    evaluation_env = Monitor(GaussianChoiceEnv(**ENV_KWARGS))
    evaluation_env.reset(seed=10_000 + run.seed)
    returns, _ = evaluate_policy(model, evaluation_env, EVAL_EPISODES, deterministic=False, return_episode_rewards=True)
    returns = [float(r) for r in returns]  # type: ignore[union-attr]
    return {
        "spec": asdict(run),
        "optimal_action": optimum,
        "actions": [float(a) for a in actions],
        "action": float(np.mean(actions)),
        "certainty_equivalent": certainty_equivalent,
        "regret": best - certainty_equivalent,
        "mean": float(np.mean(returns)),
        "cvar": float(cvar(np.asarray(returns), CVAR_ALPHA)),
        "returns": returns,
        "train_seconds": round(time.perf_counter() - start, 1),
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Betas, seeds and the budget."""
    parser.add_argument("--betas", nargs="+", type=float, default=list(BETAS))
    add_seed_arguments(parser, 5)
    parser.add_argument("--timesteps", type=int, default=TIMESTEPS)


def runs(args: argparse.Namespace) -> list[ChoiceRun]:
    """Per beta, each seed."""
    if args.timesteps < 1:
        raise ValueError(f"--timesteps must be >= 1, got {args.timesteps}")
    return [ChoiceRun(beta, seed, args.timesteps) for beta in args.betas for seed in seed_range(args)]


def summarize(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per beta (and budget): the optimum, and over seeds each measure's IQM with its interval."""
    groups: dict[str, Any] = {}
    for beta, timesteps in sorted({(r["spec"]["beta"], r["spec"]["timesteps"]) for r in records}, reverse=True):
        rows = sorted((r for r in records if (r["spec"]["beta"], r["spec"]["timesteps"]) == (beta, timesteps)), key=seed_of)
        key = f"beta{beta:+g}" + ("" if timesteps == TIMESTEPS else f"__{timesteps}steps")
        groups[key] = {
            "beta": beta,
            "timesteps": timesteps,
            "seeds": len(rows),
            "optimal_action": rows[0]["optimal_action"],
            "actions": [r["action"] for r in rows],
            "largest_error": max(abs(r["action"] - r["optimal_action"]) for r in rows),
            **{m: iqm_with_interval([r[m] for r in rows]) for m in ("action", "regret", "mean", "cvar")},
            "std": iqm_with_interval([float(np.std(r["returns"])) for r in rows]),
        }
    return groups


def seed_of(record: dict[str, Any]) -> int:
    return int(record["spec"]["seed"])


def summary_markdown(summary: dict[str, Any]) -> str:
    """The table: per beta, the optimum against the learned action, the regret and the sampled returns."""

    def cell(metric: dict[str, float], digits: int = 2) -> str:
        return f"{metric['iqm']:.{digits}f} [{metric['ci_low']:.{digits}f}, {metric['ci_high']:.{digits}f}]"

    lines = [
        f"RSSAC on GaussianChoiceEnv({', '.join(f'{k}={v}' for k, v in ENV_KWARGS.items())}); IQM over seeds [95% bootstrap].",
        "Learned action: the deterministic action, averaged over the episode's steps. Regret: the optimum's exact",
        f"certainty equivalent minus the learned policy's. Mean and CVaR_{CVAR_ALPHA:g}: {EVAL_EPISODES} episodes,",
        "sampled actions.",
        "",
        "| beta | steps | seeds | optimal action | learned action | largest error | CE regret | mean return | std | CVaR |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in summary.values():
        lines.append(
            f"| {row['beta']:+g} | {row['timesteps']} | {row['seeds']} | {row['optimal_action']:+.3f} | {cell(row['action'])} "
            f"| {row['largest_error']:.3f} | {cell(row['regret'], 3)} | {cell(row['mean'])} | {cell(row['std'])} "
            f"| {cell(row['cvar'])} |"
        )
    return "\n".join(lines) + "\n"


def plot(summary: dict[str, Any], path: Path) -> None:
    """Two panels over beta (the largest budget's runs): the learned actions (each seed) against the optimum, and the
    sampled returns' mean and standard deviation."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sb3_rsreinforce.envs import GaussianChoiceEnv

    env = GaussianChoiceEnv(**ENV_KWARGS)
    budget = max(row["timesteps"] for row in summary.values())  # one budget per figure: the largest
    rows = sorted((row for row in summary.values() if row["timesteps"] == budget), key=lambda row: row["beta"])
    figure, axes = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
    grid = np.linspace(min(row["beta"] for row in rows) - 0.25, 0.0, 200)
    axes[0].plot(grid, [env.optimal_action(b) for b in grid], color="black", linewidth=1.5, label="optimum (closed form)")
    for row in rows:
        axes[0].scatter([row["beta"]] * len(row["actions"]), row["actions"], color="tab:blue", s=18, alpha=0.7, zorder=3)
    axes[0].scatter([], [], color="tab:blue", s=18, label="RSSAC, one seed each")
    axes[0].set(title="learned action against the optimum", xlabel="beta", ylabel="deterministic action (mean over steps)")
    axes[0].legend(loc="lower right")
    betas = [row["beta"] for row in rows]
    for metric, label in (("mean", "mean of the return"), ("std", "standard deviation of the return")):
        values = np.array([[row[metric]["iqm"], row[metric]["ci_low"], row[metric]["ci_high"]] for row in rows])
        error = [values[:, 0] - values[:, 1], values[:, 2] - values[:, 0]]
        axes[1].errorbar(betas, values[:, 0], yerr=error, marker="o", capsize=3, label=label)
    axes[1].set(title="the price and what it buys (sampled actions)", xlabel="beta", ylabel="return (sum of 5 rewards)")
    axes[1].legend(loc="upper left")
    for axis in axes:
        axis.grid(alpha=0.3)
    figure.suptitle(
        "Gaussian choice: a step's reward ~ N(a, (noise (1 + a) / 2)^2), noise = 2; IQM over seeds [95% bootstrap]"
    )
    figure.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(figure)


def write_outputs(records: Sequence[dict[str, Any]], out: Path) -> dict[str, Any]:
    """``summary.json``, ``summary.md`` and ``gaussian_choice.png`` in ``out``."""
    summary = summarize(records)
    out.mkdir(parents=True, exist_ok=True)
    write_summary(out, summary_markdown(summary), {"env_kwargs": ENV_KWARGS, "groups": summary})
    plot(summary, out / "gaussian_choice.png")
    return summary
