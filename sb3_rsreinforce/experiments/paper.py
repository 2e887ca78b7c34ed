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

    @property
    def name(self) -> str:
        return f"{self.arm}__beta{self.beta:+g}__{self.loss_normalization}__seed{self.seed}"

    def path(self, out: Path) -> Path:
        return out / "runs" / self.env / f"{self.name}.json"


def arm_kwargs(spec: RunSpec) -> dict[str, Any]:
    """RSReinforce keyword arguments of a run: its arm's paper config, with the run's beta and normalisation."""
    import yaml  # the experiments extra (checked by the command line before anything runs)

    arm_file = "rs" if spec.arm in RS_ARMS else spec.arm
    entry = dict(yaml.safe_load(config_path(f"paper/{arm_file}.yml").read_text())[ENVS[spec.env]])
    for key in ("n_envs", "n_timesteps", "normalize", "callback"):  # the zoo's keys, not RSReinforce's
        entry.pop(key, None)
    entry["policy_kwargs"] = eval(entry["policy_kwargs"], {"dict": dict, "nn": nn})  # the zoo's own string format
    entry["beta"] = spec.beta
    entry["loss_normalization"] = spec.loss_normalization
    entry["rescale_weights"] = spec.arm in RESCALED_ARMS
    return entry


def build_specs(args: Any) -> list[RunSpec]:
    """Every run of the command line's arguments: per env, arm, beta, loss normalisation and seed."""
    specs = []
    for env in args.env:
        for arm in args.arms:
            betas = args.betas if arm == "sweep" else [PAPER_BETA[env] if arm in RS_ARMS else 0.0]
            normalizations = ["step"] if arm == "sweep" else args.loss_normalizations
            for beta in betas:
                for normalization in normalizations:
                    for seed in range(args.seeds):
                        specs.append(RunSpec(env, arm, float(beta), normalization, seed, args.episodes))
    return specs


def group_label(env: str, arm: str, beta: float, loss_normalization: str) -> str:
    """The summary's name of a group of runs, e.g. ``CartPole: rs (beta = -0.01, per-episode loss)``."""
    details = [f"beta = {beta:g}"]
    if arm == "reinforce_const":
        details.append(f"baseline {-1 / PAPER_BETA[env]:g}")
    if arm == "rs_rescaled":
        details.append("rescaled weights")
    if loss_normalization != "step":
        details.append("per-episode loss")
    return f"{env}: {arm} ({', '.join(details)})"
