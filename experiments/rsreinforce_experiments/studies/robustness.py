"""
Benchmark 2b: robustness to model perturbation (the claim of Noorani, Mavridis & Baras, arXiv 2212.09010).

Every run trains one arm on the nominal env with the RL Zoo, as a user would (``rsreinforce-zoo train``, the shipped
``rsreinforce.yml`` or rl_zoo3's own tuned ``ppo.yml``, one fixed budget per env), then evaluates the final model
with ``rsreinforce-zoo risk-eval``'s loader (VecNormalize statistics included) on two one-parameter sweeps of the
env's physics: ``EVAL_EPISODES`` episodes per cell with sampled actions (the policy that was trained), and
deterministic actions at the nominal cell.

Arms: ``rsreinforce`` at each of ``BETAS`` (risk-averse, and 0), ``reinforce_value`` (beta 0 with a value baseline)
and ``ppo`` (SB3's PPO with rl_zoo3's hyperparameters: the risk-neutral reference a user would pick); and, when
asked for, ``rsppo`` at each of ``BETAS`` (the shipped ``rsppo.yml``: rl_zoo3's PPO settings plus beta).
"""

import argparse
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sb3_rsreinforce.common.vec_env import VEC_ENVS
from rsreinforce_experiments.runner import add_seed_arguments, write_summary
from rsreinforce_experiments.zoo_runs import zoo_evaluate, zoo_train

HELP = "benchmark 2b: models trained on nominal physics, evaluated on perturbed physics"
OUT = "runs/robustness"
EXTRAS: tuple[tuple[str, tuple[str, ...]], ...] = ()

ENVS = ("CartPole-v1", "Acrobot-v1")
TIMESTEPS = {"CartPole-v1": 100_000, "Acrobot-v1": 500_000}
"""The zoo's RSReinforce budgets (rl_zoo3 gives PPO the same on CartPole and 1e6 on Acrobot: here 5e5 too)."""
NOMINAL: dict[str, dict[str, float]] = {
    "CartPole-v1": {"length": 0.5, "force_mag": 10.0},
    "Acrobot-v1": {"LINK_LENGTH_1": 1.0, "LINK_MASS_1": 1.0},
}
"""Per env, the two swept parameters and their nominal values."""
MULTIPLES = (0.25, 0.5, 1.0, 2.0, 3.0)
"""Each parameter is set to these multiples of its nominal value, one at a time."""
BETAS = (-0.01, -0.1, 0.0)
DEFAULT_ARMS = ("rsreinforce", "reinforce_value", "ppo")
ARMS = (*DEFAULT_ARMS, "rsppo")
BETA_ARMS = ("rsreinforce", "rsppo")
"""The arms run once per beta."""
EVAL_EPISODES = 30
EVAL_ENVS = 10
"""Test envs stepped together (SB3's evaluate_policy takes EVAL_EPISODES / EVAL_ENVS episodes from each); on the
native vector env (``--vec-env gymnasium``), ``EVAL_EPISODES`` of them: a cell's episodes all at once."""
CVAR_ALPHA = 0.1


@dataclass(frozen=True)
class RobustRun:
    """One arm, trained on one env with one seed, then evaluated on the env's perturbation grid."""

    env: str
    arm: str
    beta: float
    seed: int
    timesteps: int
    vec_env: str = "dummy"
    """How the evaluation steps its test envs, one of ``VEC_ENVS``: ``EVAL_ENVS`` of DummyVecEnv, or ``EVAL_EPISODES``
    native ones (the training is the zoo's either way)."""

    @property
    def name(self) -> str:
        beta = f"__beta{self.beta:+g}" if self.arm in BETA_ARMS else ""
        vec = "" if self.vec_env == "dummy" else f"__{self.vec_env}"
        return f"{self.arm}{beta}__seed{self.seed}{vec}"

    @property
    def label(self) -> str:
        """The arm as the summary names it, e.g. ``rsreinforce (beta = -0.1)`` (``, gymnasium eval`` on the vector env)."""
        arm = f"{self.arm} (beta = {self.beta:g})" if self.arm in BETA_ARMS else self.arm
        return arm if self.vec_env == "dummy" else f"{arm}, {self.vec_env} eval"

    def path(self, out: Path) -> Path:
        return out / "runs" / self.env / f"{self.name}.json"

    def zoo_algo(self) -> str:
        return self.arm if self.arm in ("ppo", "rsppo") else "rsreinforce"

    def zoo_hyperparams(self) -> list[str]:
        """``-params`` of ``rsreinforce-zoo train``: the arm's changes to the shipped config (none for PPO)."""
        if self.arm == "ppo":
            return []
        if self.arm == "reinforce_value":
            return ["beta:0.0", "baseline:'value'"]
        return [f"beta:{self.beta!r}"]

    def train(self, out: Path) -> dict[str, Any]:
        return train_and_evaluate(self, out / "zoo")

    def is_complete(self, record: dict[str, Any]) -> bool:
        cells = record.get("cells", [])
        return len(cells) == len(settings(self.env)) and all(len(cell["returns"]) == EVAL_EPISODES for cell in cells)


def settings(env: str) -> list[dict[str, float]]:
    """The nominal setting, then one per value of each swept parameter."""
    return [{}] + [{name: multiple * value} for name, value in NOMINAL[env].items() for multiple in MULTIPLES]


def train_and_evaluate(run: RobustRun, logs: Path) -> dict[str, Any]:
    """
    Train one run with ``rsreinforce-zoo train`` (a subprocess, one torch thread), then evaluate its final model
    on every setting of the env's grid.

    :param run: the env, arm, beta, seed and budget
    :param logs: the folder of the zoo's log folders (the run's own is ``logs/<env>/<run name>``)
    :return: the run's record: ``"spec"``, the seconds spent, every cell's returns and the deterministic nominal ones
    """
    folder = logs / run.env / run.name
    n_envs = EVAL_ENVS if run.vec_env == "dummy" else EVAL_EPISODES
    start = time.perf_counter()
    zoo_train(run.zoo_algo(), run.env, run.seed, folder, run.timesteps, run.zoo_hyperparams())
    trained = time.perf_counter()
    cells = []
    for setting in settings(run.env):
        returns = zoo_evaluate(
            run.zoo_algo(), run.env, folder, EVAL_EPISODES, deterministic=False, seed=1000 + run.seed, setting=setting,
            n_envs=n_envs, vec_env=run.vec_env,
        )  # fmt: skip
        cells.append({"setting": setting, "returns": returns})
    deterministic = zoo_evaluate(
        run.zoo_algo(), run.env, folder, EVAL_EPISODES, deterministic=True, seed=2000 + run.seed, n_envs=n_envs,
        vec_env=run.vec_env,
    )  # fmt: skip
    return {
        "spec": asdict(run),
        "train_seconds": round(trained - start, 1),
        "eval_seconds": round(time.perf_counter() - trained, 1),
        "cells": cells,
        "deterministic_nominal": deterministic,
    }


RUN = RobustRun


def build_runs(
    envs: Sequence[str],
    arms: Sequence[str],
    betas: Sequence[float],
    seeds: int,
    timesteps: int | None = None,
    first_seed: int = 0,
    vec_env: str = "dummy",
) -> list[RobustRun]:
    """
    Every run: per env, arm (``rsreinforce`` and ``rsppo`` once per beta), and seed; ``timesteps`` (default ``TIMESTEPS``). In
    seed order (every arm's seed 0 first, per env), so that an interrupted sweep has runs of every arm. ``vec_env``:
    how every run's evaluation steps its test envs.
    """
    runs = []
    for env in envs:
        steps = TIMESTEPS[env] if timesteps is None else timesteps
        for seed in range(first_seed, first_seed + seeds):
            for arm in arms:
                for beta in betas if arm in BETA_ARMS else [0.0]:
                    runs.append(RobustRun(env, arm, float(beta), seed, steps, vec_env))
    return runs


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Envs, arms, betas, seeds and the training budget."""
    parser.add_argument("--env", nargs="+", choices=ENVS, default=list(ENVS))
    parser.add_argument("--arms", nargs="+", choices=ARMS, default=list(DEFAULT_ARMS))
    parser.add_argument("--betas", nargs="+", type=float, default=list(BETAS), help="of the rsreinforce and rsppo arms")
    add_seed_arguments(parser, 10)
    parser.add_argument("--timesteps", type=int, default=None, help="training steps per run (default: the env's budget)")
    parser.add_argument(
        "--vec-env", choices=VEC_ENVS, default="dummy", help="the evaluation's test envs: gymnasium's native vector env"
    )


def runs(args: argparse.Namespace) -> list[RobustRun]:
    """:return: :func:`build_runs` of the arguments"""
    return build_runs(args.env, args.arms, args.betas, args.seeds, args.timesteps, args.first_seed, args.vec_env)


def run_metrics(record: dict[str, Any]) -> dict[str, Any]:
    """One run's numbers: nominal means (sampled and deterministic), the grid's mean, worst cell and pooled CVaR."""
    from sb3_rsreinforce.common.risk import cvar

    cells = record["cells"]
    means = [float(np.mean(cell["returns"])) for cell in cells[1:]]  # the grid: the two sweeps
    pooled = np.concatenate([cell["returns"] for cell in cells[1:]])
    return {
        "nominal": float(np.mean(cells[0]["returns"])),
        "nominal_deterministic": float(np.mean(record["deterministic_nominal"])),
        "grid_mean": float(np.mean(means)),
        "worst_cell": float(np.min(means)),
        "grid_cvar": float(cvar(pooled, CVAR_ALPHA)),
        "cell_means": means,
    }


METRICS = ("nominal", "nominal_deterministic", "grid_mean", "worst_cell", "grid_cvar")


def summarize(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per env and arm: IQM over seeds with a 95% bootstrap interval of each metric, and the cells' IQMs."""
    from rsreinforce_experiments.statistics import iqm, iqm_with_interval

    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for record in records:
        run = RobustRun(**record["spec"])
        groups.setdefault((run.env, run.label), []).append(run_metrics(record))
    summary: dict[str, Any] = {}
    for (env, label), runs in sorted(groups.items()):
        summary.setdefault(env, {})[label] = {
            "seeds": len(runs),
            **{metric: iqm_with_interval([r[metric] for r in runs]) for metric in METRICS},
            "cells": [float(v) for v in iqm(np.array([r["cell_means"] for r in runs]), axis=0)],
        }
    return summary


def summary_markdown(summary: dict[str, Any]) -> str:
    """:return: ``summary.md``: one table per env of :func:`summarize`'s output"""

    def cell(metric: dict[str, float]) -> str:
        return f"{metric['iqm']:.1f} [{metric['ci_low']:.1f}, {metric['ci_high']:.1f}]"

    lines = [
        "IQM over seeds [95% bootstrap interval over seeds]. Nominal: the training env, sampled actions (and",
        f"deterministic). Grid: the two one-parameter sweeps, {EVAL_EPISODES} episodes per cell with sampled actions;",
        f"its mean over cells, its worst cell, and the CVaR_{CVAR_ALPHA:g} of all its episodes pooled.",
    ]
    for env, arms in summary.items():
        sweeps = ", ".join(f"{name} (nominal {value:g})" for name, value in NOMINAL[env].items())
        sweeps += f" at {', '.join(f'{m:g}' for m in MULTIPLES)} x nominal"
        lines += [
            "",
            f"**{env}** ({sweeps})",
            "",
            "| arm | seeds | nominal | nominal, deterministic | grid mean | worst cell | grid CVaR_0.1 |",
            "| --- | --- | --- | --- | --- | --- | --- |",
        ]
        for label, row in arms.items():
            metrics = " | ".join(cell(row[metric]) for metric in METRICS)
            lines.append(f"| {label} | {row['seeds']} | {metrics} |")
    return "\n".join(lines) + "\n"


def plot_heatmaps(summary: dict[str, Any], env: str, path: Path) -> None:
    """One heatmap per arm (rows: the swept parameters, columns: multiples of nominal), one colour scale for all."""
    from matplotlib.figure import Figure

    arms = summary[env]
    names = list(NOMINAL[env])
    grids = {label: np.array(row["cells"]).reshape(len(names), len(MULTIPLES)) for label, row in arms.items()}
    low, high = min(g.min() for g in grids.values()), max(g.max() for g in grids.values())
    columns = min(3, len(grids))
    rows = -(-len(grids) // columns)
    figure = Figure(figsize=(4.2 * columns + 1.2, 2.6 * rows + 0.6), layout="constrained")
    axes = figure.subplots(rows, columns, squeeze=False, sharey=True).flatten()
    for axis in axes[len(grids) :]:
        axis.set_visible(False)  # the unused panels of the last row
    image = None
    for axis, (label, grid) in zip(axes, grids.items(), strict=False):
        image = axis.imshow(grid, vmin=low, vmax=high, cmap="viridis", aspect="auto")
        for (i, j), value in np.ndenumerate(grid):
            colour = "white" if value < (low + high) / 2 else "black"
            axis.text(j, i, f"{value:.0f}", ha="center", va="center", fontsize=8, color=colour)
        seeds = arms[label]["seeds"]
        axis.set_title(f"{label}, {seeds} seed{'s' if seeds != 1 else ''}", fontsize=9)
        axis.set_xticks(range(len(MULTIPLES)), [f"{m:g}" for m in MULTIPLES])
        axis.set_xlabel("multiple of the nominal value")
    for axis in axes[::columns]:
        axis.set_yticks(range(len(names)), names)
    assert image is not None
    figure.colorbar(
        image, ax=list(axes[: len(grids)]), label=f"mean return\n(IQM over seeds, {EVAL_EPISODES} episodes per cell)"
    )
    figure.suptitle(f"{env}: return under perturbed physics, trained on the nominal env (sampled actions)")
    figure.savefig(path, dpi=110)


def write_outputs(records: Sequence[dict[str, Any]], out: Path) -> dict[str, Any]:
    """``summary.json``, ``summary.md`` and one ``heatmap_<env>.png`` per env in ``out``."""
    summary = summarize(records)
    out.mkdir(parents=True, exist_ok=True)
    sweeps = {"nominal": NOMINAL, "multiples": MULTIPLES}
    write_summary(out, summary_markdown(summary), {"sweeps": sweeps, "summary": summary})
    for env in summary:
        plot_heatmaps(summary, env, out / f"heatmap_{env}.png")
    return summary
