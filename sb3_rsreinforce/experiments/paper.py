"""The paper's protocol: its envs, its arms (from ``zoo_configs/paper/*.yml``) and one spec per training run."""

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
from torch import nn

from sb3_rsreinforce.zoo import config_path

ENVS = {"CartPole": "CartPole-v0", "Acrobot": "Acrobot-v1"}
"""The paper's env ids, the keys of the paper configs."""
PAPER_BETA = {"CartPole": -0.01, "Acrobot": 0.01}
THRESHOLD = {"CartPole": 195.0, "Acrobot": -100.0}
ARMS = ("rs", "reinforce", "reinforce_value", "reinforce_const", "rs_rescaled", "sweep")
RS_ARMS = ("rs", "rs_rescaled", "sweep")  # run zoo_configs/paper/rs.yml
RESCALED_ARMS = ("rs_rescaled", "sweep")  # with rescale_weights=True
DEFAULT_BETAS = (-1.0, -0.1, -0.01, -0.001, 0.001, 0.01, 0.1, 1.0)
EPISODES_PER_UPDATE = 10
"""The paper's batch (Sec. V-B); Algorithm 1 as written, and the authors' published result files, use 1."""
ADAM_EPS = 1e-5
"""SB3's eps for Adam, the runner's default; the authors' code uses PyTorch's default, 1e-8."""


GROUP_COLUMNS = ("env", "arm", "beta", "loss_normalization", "episodes_per_update", "adam_eps")
"""The run fields that tell the groups of runs apart (a group's runs differ only by seed)."""


def group_key(row: dict[str, Any]) -> tuple[str, str, float, str, int, float]:
    """A ``results.csv`` row's group (its :data:`GROUP_COLUMNS`, typed: the CSV holds strings)."""
    return (
        row["env"],
        row["arm"],
        float(row["beta"]),
        row["loss_normalization"],
        int(row["episodes_per_update"]),
        float(row["adam_eps"]),
    )


def make_env(env: str) -> gym.Env:
    """
    The env of a run: ``CartPole`` is CartPole-v1 with the 200-step limit of the paper's CartPole-v0 (the same
    dynamics, without gymnasium's deprecation warning for v0), ``Acrobot`` is Acrobot-v1.

    :param env: ``"CartPole"`` or ``"Acrobot"``
    """
    if env == "CartPole":
        return gym.make("CartPole-v1", max_episode_steps=200)
    return gym.make(ENVS[env])


@dataclass(frozen=True)
class RunSpec:
    """One training run of the experiment."""

    env: str
    arm: str
    beta: float
    loss_normalization: str
    seed: int
    episodes: int
    episodes_per_update: int = EPISODES_PER_UPDATE
    adam_eps: float = ADAM_EPS

    @property
    def name(self) -> str:
        batch = "" if self.episodes_per_update == EPISODES_PER_UPDATE else f"__{self.episodes_per_update}ep"
        eps = "" if self.adam_eps == ADAM_EPS else f"__eps{self.adam_eps:g}"
        return f"{self.arm}__beta{self.beta:+g}__{self.loss_normalization}{batch}{eps}__seed{self.seed}"

    def path(self, out: Path) -> Path:
        return out / "runs" / self.env / f"{self.name}.json"

    def train(self, out: Path) -> dict[str, Any]:
        from sb3_rsreinforce.experiments.runner import train_run

        return train_run(self)

    def is_complete(self, record: dict[str, Any]) -> bool:
        return all(len(record.get(key, [])) == self.episodes for key in ("returns", "lengths", "timesteps"))


def arm_kwargs(spec: RunSpec) -> dict[str, Any]:
    """RSReinforce keyword arguments of a run: its arm's paper config, with the run's beta and normalisation."""
    import yaml  # the experiments extra (checked by the command line before anything runs)

    arm_file = "rs" if spec.arm in RS_ARMS else spec.arm
    entry = dict(yaml.safe_load(config_path(f"paper/{arm_file}.yml").read_text())[ENVS[spec.env]])
    for key in ("n_envs", "n_timesteps", "normalize", "callback"):  # the zoo's keys, not RSReinforce's
        entry.pop(key, None)
    entry["policy_kwargs"] = eval(entry["policy_kwargs"], {"dict": dict, "nn": nn})  # the zoo's own string format
    entry["policy_kwargs"]["optimizer_kwargs"] = {**entry["policy_kwargs"].get("optimizer_kwargs", {}), "eps": spec.adam_eps}
    entry["n_episodes"] = spec.episodes_per_update
    entry["beta"] = spec.beta
    entry["loss_normalization"] = spec.loss_normalization
    entry["rescale_weights"] = spec.arm in RESCALED_ARMS
    return entry


def build_specs(args: Any) -> list[RunSpec]:
    """
    Every run of the command line's arguments: per env, arm, beta, loss normalisation and seed, in seed order (all
    groups' seed 0 first), so that an interrupted sweep has runs of every group.
    """
    specs = []
    for seed in range(args.seeds):
        for env in args.env:
            for arm in args.arms:
                betas = args.betas if arm == "sweep" else [PAPER_BETA[env] if arm in RS_ARMS else 0.0]
                normalizations = ["step"] if arm == "sweep" else args.loss_normalizations
                for beta in betas:
                    for normalization in normalizations:
                        spec = RunSpec(
                            env, arm, float(beta), normalization, seed, args.episodes, args.episodes_per_update, args.adam_eps
                        )
                        specs.append(spec)
    return specs


def group_label(
    env: str,
    arm: str,
    beta: float,
    loss_normalization: str,
    episodes_per_update: int = EPISODES_PER_UPDATE,
    adam_eps: float = ADAM_EPS,
) -> str:
    """The summary's name of a group of runs, e.g. ``CartPole: rs (beta = -0.01, per-episode loss)``."""
    details = [f"beta = {beta:g}"]
    if arm == "reinforce_const":
        details.append(f"baseline {-1 / PAPER_BETA[env]:g}")
    if arm == "rs_rescaled":
        details.append("rescaled weights")
    if loss_normalization != "step":
        details.append("per-episode loss")
    if episodes_per_update != EPISODES_PER_UPDATE:
        details.append(f"{episodes_per_update} episode{'s' if episodes_per_update != 1 else ''} per update")
    if adam_eps != ADAM_EPS:
        details.append(f"Adam eps {adam_eps:g}")
    return f"{env}: {arm} ({', '.join(details)})"
