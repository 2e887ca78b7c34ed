"""
The shipped zoo hyperparameters, checked: every entry of ``zoo_configs/rsreinforce.yml`` (or ``rsppo.yml`` with
``--algo rsppo``, or the entries of ``--conf-file``) trained through rl_zoo3's own hyperparameter handling
(``rsreinforce-zoo train``), for several seeds, then each final model evaluated on ``EVAL_EPISODES`` episodes with
the env rl_zoo3's ``enjoy`` builds (VecNormalize statistics included): deterministically (rl_zoo3's convention) and
with sampled actions. ``summary.md`` is the table of the RL Zoo page.

    python -m rsreinforce_experiments zoo-check --seeds 2 --workers 2 [--env CartPole-v1 Acrobot-v1] \\
        [--out runs/zoo_check]
"""

import argparse
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rsreinforce_experiments.runner import add_seed_arguments, seed_range, write_summary
from rsreinforce_experiments.zoo_runs import zoo_evaluate, zoo_train

HELP = "the shipped zoo entries, trained through rl_zoo3 and evaluated"
OUT = "runs/zoo_check"
EXTRAS: tuple[tuple[str, tuple[str, ...]], ...] = ()
ALGOS = ("rsreinforce", "rsppo")
EVAL_EPISODES = 20


@dataclass(frozen=True)
class ZooCheckRun:
    """One zoo entry (an env of a config file) trained with one seed, then evaluated."""

    algo: str
    env: str
    seed: int
    conf_file: str = ""
    """A YAML file of hyperparameters; empty: the algorithm's shipped one."""

    @property
    def name(self) -> str:
        return f"{self.algo}__seed{self.seed}"

    def path(self, out: Path) -> Path:
        return out / "runs" / self.env / f"{self.name}.json"

    def config(self) -> dict[str, Any]:
        """The entry's hyperparameters, as the YAML file holds them."""
        return dict(entries(self.algo, self.conf_file)[self.env])

    def train(self, out: Path) -> dict[str, Any]:
        folder = out / "zoo" / self.env / self.name
        start = time.perf_counter()
        zoo_train(self.algo, self.env, self.seed, folder, None, conf_file=self.conf_file or None)
        seconds = time.perf_counter() - start
        seed = 10_000 + self.seed
        deterministic = zoo_evaluate(self.algo, self.env, folder, EVAL_EPISODES, deterministic=True, seed=seed)
        sampled = zoo_evaluate(self.algo, self.env, folder, EVAL_EPISODES, deterministic=False, seed=seed)
        return {
            "spec": asdict(self),
            "timesteps": int(float(self.config()["n_timesteps"])),
            "train_seconds": round(seconds, 1),
            "deterministic": deterministic,
            "sampled": sampled,
        }

    def is_complete(self, record: dict[str, Any]) -> bool:
        return all(len(record.get(key, [])) == EVAL_EPISODES for key in ("deterministic", "sampled"))


RUN = ZooCheckRun


def entries(algo: str, conf_file: str = "") -> dict[str, Any]:
    """
    :param algo: ``rsreinforce`` or ``rsppo``
    :param conf_file: a YAML file of hyperparameters; empty: the algorithm's shipped one
    :return: the config's entries, by env id
    """
    import yaml

    from sb3_rsreinforce.zoo.hyperparams import config_path

    return dict(yaml.safe_load((Path(conf_file) if conf_file else config_path(f"{algo}.yml")).read_text()))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The algorithm, its config, the envs and the seeds."""
    parser.add_argument("--algo", choices=ALGOS, default="rsreinforce")
    parser.add_argument("--conf-file", default="", help="a YAML file of hyperparameters (default: the shipped one)")
    parser.add_argument("--env", nargs="+", default=None, help="env ids (default: every entry of the config)")
    add_seed_arguments(parser, 3)


def runs(args: argparse.Namespace) -> list[ZooCheckRun]:
    """
    Per env and seed.

    :raises ValueError: if an env has no entry in the config
    """
    try:
        known = list(entries(args.algo, args.conf_file))
    except OSError as error:
        raise ValueError(f"--conf-file: cannot read {args.conf_file!r} ({error.strerror})") from None
    envs = args.env or known
    missing = [env for env in envs if env not in known]
    if missing:
        raise ValueError(f"--env: {', '.join(missing)} has no entry in the config (its entries: {', '.join(known)})")
    return [ZooCheckRun(args.algo, env, seed, args.conf_file) for env in envs for seed in seed_range(args)]


def summary_markdown(summary: dict[str, Any]) -> str:
    """:return: one row per algorithm and env: the deterministic and the sampled means, over seeds and per seed"""
    lines = [
        f"Final models, {EVAL_EPISODES} evaluation episodes each; mean over seeds (per seed).",
        "",
        "| algo | env | seeds | timesteps | deterministic: mean (per seed) | sampled actions: mean (per seed) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for row in summary.values():
        cells = [
            f"{np.mean(row[key]):.1f} ({', '.join(f'{m:.1f}' for m in row[key])})" for key in ("deterministic", "sampled")
        ]
        lines.append(
            f"| {row['algo']} | {row['env']} | {len(row['seeds'])} | {row['timesteps']:,} | {cells[0]} | {cells[1]} |"
        )
    return "\n".join(lines) + "\n"


def write_outputs(records: Sequence[dict[str, Any]], out: Path) -> dict[str, Any]:
    """``summary.json`` and ``summary.md`` (also printed): per algorithm and env, each seed's mean returns."""
    summary: dict[str, Any] = {}
    for record in sorted(records, key=lambda r: (r["spec"]["algo"], r["spec"]["env"], r["spec"]["seed"])):
        spec = record["spec"]
        row = summary.setdefault(
            f"{spec['algo']}: {spec['env']}",
            {"algo": spec["algo"], "env": spec["env"], "timesteps": record["timesteps"], "seeds": []},
        )
        row["seeds"].append(spec["seed"])
        row.setdefault("deterministic", []).append(float(np.mean(record["deterministic"])))
        row.setdefault("sampled", []).append(float(np.mean(record["sampled"])))
    write_summary(out, summary_markdown(summary), summary, echo=True)
    return summary
