"""
RSPPO against SB3's PPO, through the RL Zoo, at the same budget: does a small |beta| learn as PPO does?

Each run trains one algorithm on one env with one seed, as a zoo user would: ``rsreinforce-zoo train --algo rsppo``
with the shipped ``zoo_configs/rsppo.yml`` (rl_zoo3's tuned PPO settings plus beta), or ``--algo ppo`` with
rl_zoo3's own ``ppo.yml``, at the env's budget. Then it evaluates the final model over ``EVAL_EPISODES`` episodes
with deterministic actions (VecNormalize statistics included, through risk-eval's loader). Runs go through the
experiment runner, so a rerun resumes. Prints a Markdown table (mean, IQM with its 95% bootstrap interval, and
each seed's mean), writes it to ``OUT/summary.md``, and with ``--json`` every run's result.

    python benchmarks/rsppo_learning.py --envs CartPole-v1 Pendulum-v1 --seeds 0 1 2 --workers 2 \\
        --out docs/results/rsppo/learning [--json docs/results/rsppo/learning/summary.json]
"""

import argparse
import json
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sb3_rsreinforce.experiments.robustness import zoo_train
from sb3_rsreinforce.experiments.runner import SweepFailed, add_runner_arguments, read_run, run_all
from sb3_rsreinforce.experiments.statistics import iqm_with_interval

ENVS = ("CartPole-v1", "Acrobot-v1", "LunarLander-v3", "Pendulum-v1")
ALGOS = ("rsppo", "ppo")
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

        from sb3_rsreinforce.common.evaluation import evaluate_risk
        from sb3_rsreinforce.risk_eval import load
        from sb3_rsreinforce.zoo import config_path, register

        register()
        if self.timesteps is None:
            config = yaml.safe_load(config_path("rsppo.yml").read_text())  # PPO's budgets are rl_zoo3's: the same
            steps = int(float(config[self.env]["n_timesteps"]))
        else:
            steps = self.timesteps
        folder = out / "zoo" / self.env / self.name
        start = time.perf_counter()
        zoo_train(self.algo, self.env, self.seed, folder, steps)
        trained = time.perf_counter()
        model, env = load(self.algo, self.env, str(folder), 0, {}, seed=1000 + self.seed, n_envs=1)
        report = evaluate_risk(model, env, EVAL_EPISODES, deterministic=True, betas=(), seed=1000 + self.seed)
        env.close()
        return {
            "spec": asdict(self),
            "timesteps": steps,
            "train_seconds": round(trained - start, 1),
            "returns": list(report.returns),
            "mean": float(np.mean(report.returns)),
        }

    def is_complete(self, record: dict[str, Any]) -> bool:
        return len(record.get("returns", [])) == EVAL_EPISODES


def table(records: list[dict[str, Any]], envs: list[str]) -> str:
    lines = [
        f"Deterministic evaluation of the final model over {EVAL_EPISODES} episodes; IQM over seeds [95% bootstrap].",
        "",
        "| env | algo | seeds | mean | IQM | per seed |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for env in envs:
        for algo in ALGOS:
            means = [r["mean"] for r in records if r["spec"]["env"] == env and r["spec"]["algo"] == algo]
            if not means:
                continue
            interval = iqm_with_interval(means)
            iqm = f"{interval['iqm']:.1f} [{interval['ci_low']:.1f}, {interval['ci_high']:.1f}]"
            per_seed = ", ".join(f"{m:.1f}" for m in means)
            lines.append(f"| {env} | {algo} | {len(means)} | {np.mean(means):.1f} | {iqm} | {per_seed} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", choices=ENVS, default=list(ENVS))
    parser.add_argument("--algos", nargs="+", choices=ALGOS, default=list(ALGOS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--timesteps", type=int, default=None, help="training steps per run (default: the zoo's budget)")
    add_runner_arguments(parser, "runs/rsppo_learning")
    parser.add_argument("--json", default=None, help="write every run's result here")
    args = parser.parse_args()
    specs = [LearningRun(env, algo, seed, args.timesteps) for env in args.envs for seed in args.seeds for algo in args.algos]
    try:
        run_all(specs, args.out, args.workers, args.backend, args.ray_address)
    except SweepFailed as error:
        sys.exit(f"benchmarks/rsppo_learning.py: error: {error}")
    records = [record for spec in specs if (record := read_run(spec, args.out)) is not None]
    text = table(records, args.envs)
    print(text)
    (args.out / "summary.md").write_text(text + "\n")
    if args.json:
        Path(args.json).write_text(json.dumps(records, indent=1))


if __name__ == "__main__":
    main()
