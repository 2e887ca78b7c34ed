"""
Our entries in rl_zoo3's hyperparameter tables: the shipped YAML configs, and Optuna's samplers and converters.

A member's sampler is its parent's rl_zoo3 sampler plus beta, and its converter its parent's converter plus beta: one
factory each, :func:`beta_sampler` and :func:`beta_converter`. RSReinforce, which has no parent in rl_zoo3, has its
own (:func:`sample_rsreinforce_params`, :func:`convert_rsreinforce_params`).
"""

from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

from torch import nn

if TYPE_CHECKING:  # optuna comes with the zoo extra; config_path() must work without it
    import optuna

ALGO = "rsreinforce"
"""The default ``--algo``."""
CONFIG_FILES = {
    ALGO: "rsreinforce.yml", "rsppo": "rsppo.yml", "rsdqn": "rsdqn.yml", "rssac": "rssac.yml", "rstd3": "rstd3.yml",
    "rsddpg": "rsddpg.yml", "rsqrdqn": "rsqrdqn.yml", "rstqc": "rstqc.yml",
}  # fmt: skip
"""The shipped config that ``train`` reads for each of our algorithms, without ``--conf-file``."""
NET_ARCHS = {
    "paper": {"pi": [16], "vf": [16]},
    "tiny": {"pi": [64], "vf": [64]},
    "small": {"pi": [64, 64], "vf": [64, 64]},
    "medium": {"pi": [256, 256], "vf": [256, 256]},
}
ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU}
BASELINES = ("beta", "none", "value")
"""RSReinforce's baselines that its sampler draws: the default (``"beta"``, the constant ``-1/beta``) among them."""
ABS_BETA = (1e-3, 1.0)
"""The range of |beta| that every sampler draws from, on a log scale."""
Sampler = Callable[["optuna.Trial", int, int, dict], dict[str, Any]]
Converter = Callable[[dict[str, Any]], dict[str, Any]]


def config_path(name: str = "rsreinforce.yml") -> Path:
    """
    Path of a shipped zoo config: the package data of an installed ``sb3_rsreinforce``, or the repository's
    ``zoo_configs/`` when running from a source checkout (the same file: it is packaged from there).

    :param name: file name inside ``zoo_configs/``, e.g. ``"rsreinforce.yml"`` or ``"rsppo.yml"``
    """
    try:
        packaged = resources.files("sb3_rsreinforce.zoo_configs").joinpath(name)
        if packaged.is_file():
            return Path(str(packaged))
    except ModuleNotFoundError:
        pass
    source = Path(__file__).resolve().parents[2] / "zoo_configs" / name
    if source.is_file():
        return source
    raise FileNotFoundError(f"no shipped zoo config named {name!r}")


def suggest_beta(trial: "optuna.Trial") -> float:
    """
    Draw beta in ``trial``: its sign, and its magnitude on a log scale over :data:`ABS_BETA`.

    :return: beta (also kept as the trial's ``beta`` attribute)
    """
    trial.suggest_categorical("beta_sign", ["negative", "positive"])
    trial.suggest_float("abs_beta", *ABS_BETA, log=True)
    beta = sampled_beta(trial.params)
    trial.set_user_attr("beta", beta)
    return beta


def sampled_beta(sampled_params: dict[str, Any]) -> float:
    """beta from a trial's ``beta_sign`` and ``abs_beta`` (the samplers draw its magnitude on a log scale)."""
    return (-1.0 if sampled_params["beta_sign"] == "negative" else 1.0) * sampled_params["abs_beta"]


def sample_rsreinforce_params(trial: "optuna.Trial", n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Optuna sampler for RSReinforce: beta (:func:`suggest_beta`), the learning rate, ``n_episodes``, the network, the
    entropy coefficient and the baseline.

    :param trial: the Optuna trial
    :param n_actions: unused (rl_zoo3's sampler signature)
    :param n_envs: number of training envs; ``n_episodes`` is a multiple of it
    :param additional_args: unused (rl_zoo3's sampler signature)
    :return: RSReinforce keyword arguments
    """
    suggest_beta(trial)
    trial.suggest_float("learning_rate", 1e-4, 3e-2, log=True)
    trial.suggest_categorical("episodes_per_env", [1, 2, 5, 10, 20])
    trial.suggest_categorical("net_arch", list(NET_ARCHS))
    trial.suggest_categorical("activation_fn", list(ACTIVATIONS))
    trial.suggest_float("ent_coef", 1e-8, 0.1, log=True)
    trial.suggest_categorical("baseline", list(BASELINES))
    hyperparams = convert_rsreinforce_params(trial.params, n_envs)
    trial.set_user_attr("n_episodes", hyperparams["n_episodes"])
    return hyperparams


def convert_rsreinforce_params(sampled_params: dict[str, Any], n_envs: int = 1) -> dict[str, Any]:
    """
    Turn a trial's raw parameters into RSReinforce keyword arguments (rl_zoo3 uses this for ``--trial-id``).

    :param sampled_params: ``trial.params``
    :param n_envs: number of training envs
    """
    return {
        "beta": sampled_beta(sampled_params),
        "learning_rate": sampled_params["learning_rate"],
        "n_episodes": sampled_params["episodes_per_env"] * n_envs,
        "ent_coef": sampled_params["ent_coef"],
        "baseline": sampled_params["baseline"],
        "policy_kwargs": {
            "net_arch": NET_ARCHS[sampled_params["net_arch"]],
            "activation_fn": ACTIVATIONS[sampled_params["activation_fn"]],
        },
    }


def beta_sampler(parent: Sampler) -> Sampler:
    """
    :param parent: the parent's Optuna sampler in rl_zoo3, e.g. ``rl_zoo3.hyperparams_opt.sample_ppo_params``
    :return: an Optuna sampler with rl_zoo3's signature: beta (:func:`suggest_beta`, drawn first), then the parent's own
        hyperparameters
    """

    def sample(trial: "optuna.Trial", n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
        beta = suggest_beta(trial)
        return {**parent(trial, n_actions, n_envs, additional_args), "beta": beta}

    sample.__name__ = sample.__qualname__ = f"{parent.__name__}_with_beta"
    sample.__doc__ = f"rl_zoo3's ``{parent.__name__}``, plus beta."
    return sample


def beta_converter(parent: Converter) -> Converter:
    """
    :param parent: the parent's converter in rl_zoo3, e.g. ``rl_zoo3.hyperparams_opt.convert_onpolicy_params``
    :return: what rl_zoo3 calls for ``--trial-id``: the parent's converter on a trial's parameters other than beta's,
        plus beta
    """

    def convert(sampled_params: dict[str, Any]) -> dict[str, Any]:
        parent_params = {key: value for key, value in sampled_params.items() if key not in ("beta_sign", "abs_beta")}
        return {**parent(parent_params), "beta": sampled_beta(sampled_params)}

    convert.__name__ = convert.__qualname__ = f"{parent.__name__}_with_beta"
    convert.__doc__ = f"rl_zoo3's ``{parent.__name__}``, plus beta."
    return convert


def samplers() -> dict[str, Sampler]:
    """
    :return: our entries in rl_zoo3's ``HYPERPARAMS_SAMPLER``: each member's parent's sampler plus beta (rl_zoo3 samples
        DDPG with its TD3 sampler). It imports rl_zoo3 (the zoo extra), so it is a function, called by ``register``.
    """
    from rl_zoo3 import hyperparams_opt as zoo

    return {
        ALGO: sample_rsreinforce_params,
        "rsppo": beta_sampler(zoo.sample_ppo_params),
        "rsdqn": beta_sampler(zoo.sample_dqn_params),
        "rssac": beta_sampler(zoo.sample_sac_params),
        "rstd3": beta_sampler(zoo.sample_td3_params),
        "rsddpg": beta_sampler(zoo.sample_td3_params),
        "rsqrdqn": beta_sampler(zoo.sample_qrdqn_params),
        "rstqc": beta_sampler(zoo.sample_tqc_params),
    }


def converters() -> dict[str, Callable[..., dict[str, Any]]]:
    """:return: our entries in rl_zoo3's ``HYPERPARAMS_CONVERTER`` (one off-policy converter for the six off-policy ones)"""
    from rl_zoo3 import hyperparams_opt as zoo

    off_policy = beta_converter(zoo.convert_offpolicy_params)
    return {
        ALGO: convert_rsreinforce_params,
        "rsppo": beta_converter(zoo.convert_onpolicy_params),
        **dict.fromkeys(("rsdqn", "rssac", "rstd3", "rsddpg", "rsqrdqn", "rstqc"), off_policy),
    }
