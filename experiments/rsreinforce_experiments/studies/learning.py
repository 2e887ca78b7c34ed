"""
Our members against their SB3 parents, through the RL Zoo, at the same budget: does a small |beta| learn as the
parent does? RSPPO against PPO, RSDQN against DQN, RSSAC against SAC.

Each run trains one algorithm on one env with one seed, as a zoo user would: ``rsreinforce-zoo train --algo rsppo``
(or ``rsdqn``) with the shipped ``zoo_configs/rsppo.yml`` (``rsdqn.yml``: rl_zoo3's tuned settings plus beta), or
``--algo ppo`` (``dqn``) with rl_zoo3's own YAML, at the env's budget (the same in both files). Then it evaluates
the final model over ``EVAL_EPISODES`` episodes with deterministic actions (VecNormalize statistics included,
through risk-eval's loader). Runs go through the experiment runner, so a rerun resumes. Writes a Markdown table to
``OUT/summary.md`` (mean, IQM with its 95% bootstrap interval, and each seed's mean) and prints it.

    python -m rsreinforce_experiments learning --envs CartPole-v1 Pendulum-v1 --seeds 3 --workers 2 \\
        --out docs/results/rsppo/learning
    python -m rsreinforce_experiments learning --algos rsdqn dqn --envs CartPole-v1 Acrobot-v1 \\
        LunarLander-v3 MountainCar-v0 --seeds 3 --workers 2 --out docs/results/rsdqn/learning
    python -m rsreinforce_experiments learning --algos rssac sac --envs Pendulum-v1 \\
        MountainCarContinuous-v0 --seeds 3 --workers 2 --out docs/results/rssac/learning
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
from rsreinforce_experiments.zoo_runs import zoo_evaluate, zoo_train

HELP = "RSPPO against PPO, RSDQN against DQN, RSSAC against SAC, through the RL Zoo at the zoo's budgets"
OUT = "runs/learning"
EXTRAS: tuple[tuple[str, tuple[str, ...]], ...] = ()

ENVS = ("CartPole-v1", "Acrobot-v1", "LunarLander-v3", "Pendulum-v1", "MountainCar-v0", "MountainCarContinuous-v0")
ALGOS = ("rsppo", "ppo", "rsdqn", "rsdqn_clip", "dqn", "rssac", "sac")
CONFIGS = {
    "rsppo": "rsppo.yml", "ppo": "rsppo.yml", "rsdqn": "rsdqn.yml", "dqn": "rsdqn.yml", "rssac": "rssac.yml",
    "sac": "rssac.yml",
}  # fmt: skip
"""Where each zoo algorithm's budget is read: our YAML, whose budgets are rl_zoo3's for the parent."""
PARENTS = ("ppo", "dqn", "sac")
"""SB3's own algorithms among ``ALGOS``: the parents the members are measured against."""
ZOO_ARMS: dict[str, tuple[str, tuple[str, ...]]] = {}
"""Arms that are a zoo algorithm with ``-params`` on top of its shipped entry (none now)."""
RETIRED = ("rsdqn_clip",)
"""Arms whose records are summarised but which are no longer trained: ``rsdqn_clip``, RSDQN with DQN's gradient clip,
whose ``clip_gradients`` option left RSDQN (the ``critic-divergence`` study: it did not stop the divergence)."""
EVAL_EPISODES = 20


@dataclass(frozen=True)
class LearningRun:
    """One algorithm, trained on one env with one seed at the env's zoo budget (or ``timesteps``)."""

    env: str
    algo: str
    seed: int
    timesteps: int | None = None

    @property
    def name(self) -> str:
        return f"{self.algo}__seed{self.seed}" + (f"__{self.timesteps}steps" if self.timesteps else "")

    def path(self, out: Path) -> Path:
        return out / "runs" / self.env / f"{self.name}.json"

    def train(self, out: Path) -> dict[str, Any]:
        import yaml

        from sb3_rsreinforce.zoo.hyperparams import config_path

        algo, params = ZOO_ARMS.get(self.algo, (self.algo, ()))
        if self.timesteps is None:
            config = yaml.safe_load(config_path(CONFIGS[algo]).read_text())  # the parent's budgets are rl_zoo3's
            steps = int(float(config[self.env]["n_timesteps"]))
        else:
            steps = self.timesteps
        folder = out / "zoo" / self.env / self.name
        start = time.perf_counter()
        zoo_train(algo, self.env, self.seed, folder, steps, params)
        trained = time.perf_counter()
        returns = zoo_evaluate(algo, self.env, folder, EVAL_EPISODES, deterministic=True, seed=1000 + self.seed)
        return {
            "spec": asdict(self),
            "timesteps": steps,
            "train_seconds": round(trained - start, 1),
            "returns": returns,
            "mean": float(np.mean(returns)),
        }

    def is_complete(self, record: dict[str, Any]) -> bool:
        return len(record.get("returns", [])) == EVAL_EPISODES


RUN = LearningRun


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Envs, algorithms, seeds and the budget."""
    parser.add_argument("--envs", nargs="+", choices=ENVS, default=list(ENVS[:4]))
    parser.add_argument("--algos", nargs="+", choices=[a for a in ALGOS if a not in RETIRED], default=list(ALGOS[:2]))
    add_seed_arguments(parser, 3)
    parser.add_argument("--timesteps", type=int, default=None, help="training steps per run (default: the zoo's budget)")


def runs(args: argparse.Namespace) -> list[LearningRun]:
    """Per env and seed, each algorithm."""
    return [
        LearningRun(env, algo, seed, args.timesteps) for env in args.envs for seed in seed_range(args) for algo in args.algos
    ]


def table(records: Sequence[dict[str, Any]]) -> str:
    """:return: the Markdown table: per env, algorithm and budget (in ``ENVS`` and ``ALGOS`` order), the seeds' means"""
    lines = [
        f"Deterministic evaluation of the final model over {EVAL_EPISODES} episodes; IQM over seeds [95% bootstrap].",
        "",
        "| env | algo | seeds | mean | IQM | per seed |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    budgets = sorted({r["spec"]["timesteps"] or 0 for r in records})  # 0: the zoo's budget
    for env in ENVS:
        for algo in ALGOS:
            for budget in budgets:
                runs = [
                    r
                    for r in records
                    if (r["spec"]["env"], r["spec"]["algo"], r["spec"]["timesteps"] or 0) == (env, algo, budget)
                ]
                if not runs:
                    continue
                means = [r["mean"] for r in sorted(runs, key=seed_of)]
                interval = iqm_with_interval(means)
                iqm = f"{interval['iqm']:.1f} [{interval['ci_low']:.1f}, {interval['ci_high']:.1f}]"
                per_seed = ", ".join(f"{m:.1f}" for m in means)
                label = f"{algo} ({budget} steps)" if budget else algo
                lines.append(f"| {env} | {label} | {len(means)} | {np.mean(means):.1f} | {iqm} | {per_seed} |")
    return "\n".join(lines)


def seed_of(record: dict[str, Any]) -> int:
    return int(record["spec"]["seed"])


def plot(summary: dict[str, Any], path: Path) -> None:
    """One panel per env: each algorithm's seeds (dots) and their IQM with its interval (a bar), on the env's scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs = [env for env in ENVS if env in summary]
    figure, axes = plt.subplots(1, len(envs), figsize=(3.4 * len(envs) + 0.6, 3.8), layout="constrained", squeeze=False)
    for axis, env in zip(axes[0], envs, strict=True):
        algos = list(summary[env])
        for x, algo in enumerate(algos):
            means = list(summary[env][algo].values())
            interval = iqm_with_interval(means)
            color = "tab:gray" if algo.split(" ")[0] in PARENTS else "tab:blue"
            error = [[interval["iqm"] - interval["ci_low"]], [interval["ci_high"] - interval["iqm"]]]
            axis.errorbar([x], [interval["iqm"]], yerr=error, marker="_", markersize=22, capsize=4, color=color)
            axis.scatter([x + 0.12] * len(means), means, s=16, color=color, alpha=0.6, zorder=3)
        axis.set_xticks(range(len(algos)), algos, rotation=30, ha="right")
        axis.set_xlim(-0.6, len(algos) - 0.4)
        axis.set(title=env, ylabel="mean return over 20 episodes (deterministic)")
        axis.grid(alpha=0.3, axis="y")
    figure.suptitle("Each member against its SB3 parent (gray) at the zoo's budget: seeds (dots), IQM [95% bootstrap]")
    figure.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(figure)


def write_outputs(records: Sequence[dict[str, Any]], out: Path) -> dict[str, Any]:
    """
    ``summary.md``, the table (also printed), and ``learning.png``; :return: the per-run means by env, algorithm
    and seed
    """
    write_summary(out, table(records) + "\n", echo=True)
    summary: dict[str, Any] = {}
    for record in sorted(records, key=lambda r: (ALGOS.index(r["spec"]["algo"]), seed_of(r))):
        spec = record["spec"]
        algo = f"{spec['algo']} ({spec['timesteps']} steps)" if spec["timesteps"] else spec["algo"]
        summary.setdefault(spec["env"], {}).setdefault(algo, {})[str(spec["seed"])] = record["mean"]
    plot(summary, out / "learning.png")
    return summary
