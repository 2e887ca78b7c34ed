"""
Which estimator default? The paper's raw weights, centred weights and a value baseline, side by side.

At small |beta| the weight ``beta * exp(beta * R_t)`` is mostly the constant ``beta``. Centring it,
``beta * expm1(beta * R_t)`` (a constant baseline equal to beta: unbiased), removes that constant; a learned value
baseline removes a state-dependent one. This trains each arm on each setting for a few seeds and evaluates the final
model deterministically (SB3's identity-env tests' criterion: a mean of 90 out of 100):

- ``identity``: SB3's ``IdentityEnv(4)``, gamma 0.4, lr 0.002, one episode per update, 10x SB3's budget (12k steps);
- ``identity_box``: ``IdentityEnvBox(eps=0.5)``, gamma 0.95, lr 1e-3, ``net_arch=[64, 64]``, ``log_std_init=-0.5``,
  one episode per update, 10x SB3's budget (20k steps);
- ``cartpole``: CartPole-v1 with the shipped zoo settings (beta -0.01, 1e5 steps);
- ``acrobot``: Acrobot-v1 with the shipped zoo settings (beta +0.01, 5e5 steps; slow, opt-in).

    python -m rsreinforce_experiments defaults --settings identity identity_box --seeds 5 --first-seed 3 \\
        --workers 2 --out runs/defaults

Runs go through the experiment runner (one file per run under ``--out``; a rerun does only the missing ones). The
summary, ``OUT/summary.md``, is the table of every finished run there (also printed).
"""

import argparse
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rsreinforce_experiments.runner import add_seed_arguments, seed_range, write_summary

HELP = "which estimator default: raw, centred and value-baseline weights"
OUT = "runs/defaults"
EXTRAS: tuple[tuple[str, tuple[str, ...]], ...] = ()

BASELINES = {"raw": None, "centred": "beta", "value": "value"}
"""Each arm's ``baseline``: none (the paper's weights), the constant beta (``beta * expm1(beta R)``), a value net."""
ARMS = tuple(BASELINES)
SETTINGS: dict[str, dict[str, Any]] = {
    "identity": {"env": "identity", "steps": 12_000, "kwargs": {"beta": -0.01, "gamma": 0.4, "learning_rate": 0.002}},
    "identity_box": {
        "env": "identity_box",
        "steps": 20_000,
        "kwargs": {
            "beta": -0.01,
            "gamma": 0.95,
            "learning_rate": 1e-3,
            "policy_kwargs": {"net_arch": [64, 64], "log_std_init": -0.5},
        },
    },
    "cartpole": {"env": "CartPole-v1", "steps": 100_000, "kwargs": {"beta": -0.01}},
    "acrobot": {"env": "Acrobot-v1", "steps": 500_000, "kwargs": {"beta": 0.01}},
}


DESCRIPTIONS = {
    "identity": "identity: `IdentityEnv(4)`, 12k steps (10x SB3's)",
    "identity_box": "identity_box: `IdentityEnvBox(eps=0.5)`, 20k steps (10x SB3's)",
    "cartpole": "CartPole-v1, zoo settings, 1e5 steps",
    "acrobot": "Acrobot-v1, zoo settings, 5e5 steps",
}


def make_env(name: str) -> Any:
    import gymnasium as gym
    from stable_baselines3.common.envs import IdentityEnv, IdentityEnvBox
    from stable_baselines3.common.monitor import Monitor

    if name == "identity":
        return Monitor(IdentityEnv(4))
    if name == "identity_box":
        return Monitor(IdentityEnvBox(eps=0.5))
    return Monitor(gym.make(name))


@dataclass(frozen=True)
class DefaultsRun:
    """One arm on one setting with one seed: trained, then evaluated deterministically over 10 episodes."""

    setting: str
    arm: str
    seed: int

    @property
    def name(self) -> str:
        return f"{self.arm}__seed{self.seed}"

    def path(self, out: Path) -> Path:
        return out / "runs" / self.setting / f"{self.name}.json"

    def train(self, out: Path) -> dict[str, Any]:
        return {"spec": asdict(self), **train_and_evaluate(self.setting, self.arm, self.seed)}

    def is_complete(self, record: dict[str, Any]) -> bool:
        return "mean" in record


def train_and_evaluate(setting: str, arm: str, seed: int) -> dict[str, Any]:
    """Train one arm on one setting, then evaluate it deterministically over 10 episodes."""
    import torch as th
    from stable_baselines3.common.evaluation import evaluate_policy

    from sb3_rsreinforce import RSReinforce

    th.set_num_threads(1)
    config = SETTINGS[setting]
    kwargs = dict(config["kwargs"])
    if setting.startswith("identity"):
        kwargs["n_episodes"] = 1
    kwargs["baseline"] = BASELINES[arm]  # explicit: the arms do not depend on the library's default
    start = time.perf_counter()
    model = RSReinforce("MlpPolicy", make_env(config["env"]), seed=seed, device="cpu", **kwargs)
    model.learn(config["steps"])
    eval_env = make_env(config["env"])
    eval_env.reset(seed=1000 + seed)
    returns, _ = evaluate_policy(model, eval_env, n_eval_episodes=10, deterministic=True, return_episode_rewards=True)
    mean = float(np.mean(returns))
    return {"setting": setting, "arm": arm, "seed": seed, "mean": mean, "seconds": round(time.perf_counter() - start, 1)}


RUN = DefaultsRun


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Settings, arms and seeds (3 to 5 by default)."""
    parser.add_argument("--settings", nargs="+", choices=list(SETTINGS), default=["identity", "identity_box"])
    parser.add_argument("--arms", nargs="+", choices=ARMS, default=list(ARMS))
    add_seed_arguments(parser, 3, first=3)


def runs(args: argparse.Namespace) -> list[DefaultsRun]:
    """Per setting and arm, each seed."""
    return [DefaultsRun(s, a, seed) for s in args.settings for a in args.arms for seed in seed_range(args)]


def table(records: Sequence[dict[str, Any]]) -> str:
    """:return: the Markdown table of the records: per setting (rows) and arm (columns), the median over seeds"""
    settings = [s for s in SETTINGS if any(r["setting"] == s for r in records)]
    arms = [a for a in ARMS if any(r["arm"] == a for r in records)]
    seeds = sorted({r["seed"] for r in records})
    lines = [
        f"Deterministic evaluation over 10 episodes of the final model; median over seeds {seeds} [per seed].",
        "",
        "| setting | " + " | ".join(f"{arm} (`baseline={BASELINES[arm]!r}`)" for arm in arms) + " |",
        "| --- |" + " --- |" * len(arms),
    ]
    for setting in settings:
        cells = []
        for arm in arms:
            means = [r["mean"] for r in sorted(records, key=lambda r: r["seed"]) if (r["setting"], r["arm"]) == (setting, arm)]
            cells.append(f"{np.median(means):.1f} [{', '.join(f'{m:.1f}' for m in means)}]" if means else "-")
        lines.append(f"| {DESCRIPTIONS[setting]} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_outputs(records: Sequence[dict[str, Any]], out: Path) -> dict[str, Any]:
    """``summary.md``, the table (also printed); :return: the per-run means by setting, arm and seed"""
    write_summary(out, table(records) + "\n", echo=True)
    summary: dict[str, Any] = {}
    for record in records:
        summary.setdefault(record["setting"], {}).setdefault(record["arm"], {})[str(record["seed"])] = record["mean"]
    return summary
