"""
RSReinforce, RSPPO, RSDQN, RSSAC, RSTD3 and RSDDPG as RL Zoo (rl_zoo3) algorithms named ``rsreinforce``,
``rsppo``, ``rsdqn``, ``rssac``, ``rstd3`` and ``rsddpg``.

rl_zoo3 has no plugin mechanism: ``--algo`` choices come from the dict ``ALGOS`` when a script starts, and
hyperparameter tuning looks samplers and converters up in ``HYPERPARAMS_SAMPLER`` / ``HYPERPARAMS_CONVERTER``.
:func:`register` adds our algorithms to each of those dicts in place, in every loaded rl_zoo3 module that holds
one, and :func:`main` then hands over to rl_zoo3's own scripts with all of their flags::

    rsreinforce-zoo train --algo rsreinforce --env CartPole-v1 -f logs
    rsreinforce-zoo train --algo rsppo --env LunarLander-v3 -f logs
    rsreinforce-zoo train --algo rsreinforce --env CartPole-v1 -optimize --n-trials 20 --storage study.log
    rsreinforce-zoo enjoy --algo rsreinforce --env CartPole-v1 -f logs
    rsreinforce-zoo record-video --algo rsreinforce --env CartPole-v1 -f logs -n 1000
    rsreinforce-zoo risk-eval --algo rsreinforce ppo --env CartPole-v1 -f logs -n 100 --perturb length=0.5,2
    rsreinforce-zoo choose-beta --algo rsppo --env LunarLander-v3 --pilot-steps 100000
    rsreinforce-zoo train --algo rsppo --env CartPole-v1 -f logs --vec-env gymnasium   # gymnasium's vector env
    python -m sb3_rsreinforce.zoo train ...

Without ``--conf-file``, ``train`` reads the shipped ``zoo_configs/rsreinforce.yml``, ``rsppo.yml``, ``rsdqn.yml``,
``rssac.yml``, ``rstd3.yml`` or ``rsddpg.yml`` (package data). ``train`` and ``enjoy`` run with one torch thread unless
``--num-threads`` is given. A ``train`` that fails before a model is saved removes the experiment folder it created.
Needs ``pip install "sb3-rsreinforce[zoo]"``; without it the command says so in one line.
"""

import argparse
import csv
import importlib
import io
import os
import random
import re
import runpy
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, nullcontext, redirect_stdout
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

from torch import nn

from sb3_rsreinforce.common.extras import MissingExtraError, is_installed, require_extra
from sb3_rsreinforce.rsddpg import RSDDPG
from sb3_rsreinforce.rsdqn import RSDQN
from sb3_rsreinforce.rsppo import RSPPO
from sb3_rsreinforce.rsreinforce import RSReinforce
from sb3_rsreinforce.rssac import RSSAC
from sb3_rsreinforce.rstd3 import RSTD3

if TYPE_CHECKING:  # optuna comes with the zoo extra; config_path() must work without it
    import optuna

ALGO = "rsreinforce"
"""The default ``--algo``."""
CONFIG_FILES = {
    ALGO: "rsreinforce.yml", "rsppo": "rsppo.yml", "rsdqn": "rsdqn.yml", "rssac": "rssac.yml", "rstd3": "rstd3.yml",
    "rsddpg": "rsddpg.yml",
}  # fmt: skip
"""The shipped config that ``train`` reads for each of our algorithms, without ``--conf-file``."""
SCRIPTS = {"train": "rl_zoo3.train", "enjoy": "rl_zoo3.enjoy", "record-video": "rl_zoo3.record_video"}
NUM_THREADS = 1
"""torch's intra-op threads for ``train`` and ``enjoy`` unless ``--num-threads`` is given (rl_zoo3's own default is
torch's, one per core): small MLPs train fastest with one, and far faster than with two on a loaded machine (the
measurement: docs/guide/performance.md)."""
OWN_COMMANDS = {"risk-eval": "sb3_rsreinforce.risk_eval", "choose-beta": "sb3_rsreinforce.beta_choice"}
"""Our subcommands, each a module with ``main(argv)``."""
NET_ARCHS = {
    "paper": {"pi": [16], "vf": [16]},
    "tiny": {"pi": [64], "vf": [64]},
    "small": {"pi": [64, 64], "vf": [64, 64]},
    "medium": {"pi": [256, 256], "vf": [256, 256]},
}
ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU}


def config_path(name: str = "rsreinforce.yml") -> Path:
    """
    Path of a shipped zoo config: the package data of an installed ``sb3_rsreinforce``, or the repository's
    ``zoo_configs/`` when running from a source checkout (the same file: it is packaged from there).

    :param name: file name inside ``zoo_configs/``, e.g. ``"rsreinforce.yml"`` or ``"paper/cartpole.yml"``
    """
    try:
        packaged = resources.files("sb3_rsreinforce.zoo_configs").joinpath(name)
        if packaged.is_file():
            return Path(str(packaged))
    except ModuleNotFoundError:
        pass
    source = Path(__file__).resolve().parent.parent / "zoo_configs" / name
    if source.is_file():
        return source
    raise FileNotFoundError(f"no shipped zoo config named {name!r}")


def sample_rsreinforce_params(trial: "optuna.Trial", n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Optuna sampler for RSReinforce: beta's sign and its magnitude on a log scale (1e-3 to 1), the learning rate,
    ``n_episodes``, the network, the entropy coefficient and the baseline.

    :param trial: the Optuna trial
    :param n_actions: unused (rl_zoo3's sampler signature)
    :param n_envs: number of training envs; ``n_episodes`` is a multiple of it
    :param additional_args: unused (rl_zoo3's sampler signature)
    :return: RSReinforce keyword arguments
    """
    trial.suggest_categorical("beta_sign", ["negative", "positive"])
    trial.suggest_float("abs_beta", 1e-3, 1.0, log=True)
    trial.suggest_float("learning_rate", 1e-4, 3e-2, log=True)
    trial.suggest_categorical("episodes_per_env", [1, 2, 5, 10, 20])
    trial.suggest_categorical("net_arch", list(NET_ARCHS))
    trial.suggest_categorical("activation_fn", list(ACTIVATIONS))
    trial.suggest_float("ent_coef", 1e-8, 0.1, log=True)
    trial.suggest_categorical("baseline", ["none", "value"])
    hyperparams = convert_rsreinforce_params(trial.params, n_envs)
    trial.set_user_attr("beta", hyperparams["beta"])
    trial.set_user_attr("n_episodes", hyperparams["n_episodes"])
    return hyperparams


def sampled_beta(sampled_params: dict[str, Any]) -> float:
    """beta from a trial's ``beta_sign`` and ``abs_beta`` (the samplers draw its magnitude on a log scale)."""
    return (-1.0 if sampled_params["beta_sign"] == "negative" else 1.0) * sampled_params["abs_beta"]


def with_beta(trial: "optuna.Trial", sample: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    """
    A parent's sampled hyperparameters plus beta: its sign and its magnitude on a log scale (1e-3 to 1), drawn in the
    trial before the parent's own (``sample()``), and kept as the trial's ``beta`` attribute.
    """
    trial.suggest_categorical("beta_sign", ["negative", "positive"])
    trial.suggest_float("abs_beta", 1e-3, 1.0, log=True)
    hyperparams = {**sample(), "beta": sampled_beta(trial.params)}
    trial.set_user_attr("beta", hyperparams["beta"])
    return hyperparams


def sample_rsppo_params(trial: "optuna.Trial", n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Optuna sampler for RSPPO: rl_zoo3's PPO sampler, plus beta (:func:`with_beta`).

    :param trial: the Optuna trial
    :param n_actions: passed on to rl_zoo3's PPO sampler
    :param n_envs: passed on to rl_zoo3's PPO sampler
    :param additional_args: passed on to rl_zoo3's PPO sampler
    :return: RSPPO keyword arguments
    """
    from rl_zoo3.hyperparams_opt import sample_ppo_params

    return with_beta(trial, lambda: sample_ppo_params(trial, n_actions, n_envs, additional_args))


def sample_rsdqn_params(trial: "optuna.Trial", n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Optuna sampler for RSDQN: rl_zoo3's DQN sampler, plus beta (:func:`with_beta`).

    :param trial: the Optuna trial
    :param n_actions: passed on to rl_zoo3's DQN sampler
    :param n_envs: passed on to rl_zoo3's DQN sampler
    :param additional_args: passed on to rl_zoo3's DQN sampler
    :return: RSDQN keyword arguments
    """
    from rl_zoo3.hyperparams_opt import sample_dqn_params

    return with_beta(trial, lambda: sample_dqn_params(trial, n_actions, n_envs, additional_args))


def sample_rssac_params(trial: "optuna.Trial", n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Optuna sampler for RSSAC: rl_zoo3's SAC sampler, plus beta (:func:`with_beta`).

    :param trial: the Optuna trial
    :param n_actions: passed on to rl_zoo3's SAC sampler
    :param n_envs: passed on to rl_zoo3's SAC sampler
    :param additional_args: passed on to rl_zoo3's SAC sampler
    :return: RSSAC keyword arguments
    """
    from rl_zoo3.hyperparams_opt import sample_sac_params

    return with_beta(trial, lambda: sample_sac_params(trial, n_actions, n_envs, additional_args))


def sample_rstd3_params(trial: "optuna.Trial", n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Optuna sampler for RSTD3 and RSDDPG (rl_zoo3 samples DDPG with its TD3 sampler too): rl_zoo3's TD3 sampler, plus
    beta (:func:`with_beta`).

    :param trial: the Optuna trial
    :param n_actions: passed on to rl_zoo3's TD3 sampler
    :param n_envs: passed on to rl_zoo3's TD3 sampler
    :param additional_args: passed on to rl_zoo3's TD3 sampler
    :return: RSTD3 keyword arguments
    """
    from rl_zoo3.hyperparams_opt import sample_td3_params

    return with_beta(trial, lambda: sample_td3_params(trial, n_actions, n_envs, additional_args))


def converted_with_beta(convert: Callable[[dict[str, Any]], dict[str, Any]], sampled_params: dict[str, Any]) -> dict[str, Any]:
    """The parent's converter (``convert``) on a trial's parameters other than beta's, plus beta (:func:`with_beta`)."""
    parent_params = {key: value for key, value in sampled_params.items() if key not in ("beta_sign", "abs_beta")}
    return {**convert(parent_params), "beta": sampled_beta(sampled_params)}


def convert_off_policy_params(sampled_params: dict[str, Any]) -> dict[str, Any]:
    """
    Turn a trial's raw parameters into RSDQN, RSSAC, RSTD3 or RSDDPG keyword arguments (rl_zoo3 uses this for ``--trial-id``):
    rl_zoo3's off-policy converter, plus beta.

    :param sampled_params: ``trial.params``
    """
    from rl_zoo3.hyperparams_opt import convert_offpolicy_params

    return converted_with_beta(convert_offpolicy_params, sampled_params)


def convert_rsppo_params(sampled_params: dict[str, Any]) -> dict[str, Any]:
    """
    Turn a trial's raw parameters into RSPPO keyword arguments (rl_zoo3 uses this for ``--trial-id``).

    :param sampled_params: ``trial.params``
    """
    from rl_zoo3.hyperparams_opt import convert_onpolicy_params

    return converted_with_beta(convert_onpolicy_params, sampled_params)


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


def zoo_model(
    algo: str, env_id: str, config: str, hyperparams: dict[str, Any], env_kwargs: dict[str, Any], seed: int
) -> tuple[Any, int]:
    """
    The model that ``rsreinforce-zoo train`` would build, in this process: rl_zoo3's ``ExperimentManager`` with the
    ``config`` file's entry for ``env_id``, ``hyperparams`` over it, on the CPU, without training it.

    :return: the model and the entry's budget (``n_timesteps``)
    """
    from rl_zoo3.exp_manager import ExperimentManager

    register()
    with tempfile.TemporaryDirectory() as folder, redirect_stdout(io.StringIO()):  # rl_zoo3 prints its config
        manager = ExperimentManager(
            argparse.Namespace(), algo, env_id, folder, n_timesteps=0, eval_freq=-1, hyperparams=hyperparams,
            env_kwargs=env_kwargs, seed=seed, verbose=0, device="cpu", config=config,
        )  # fmt: skip
        built = manager.setup_experiment()
    assert built is not None  # None only when optimising hyperparameters
    return built[0], manager.n_timesteps


def register() -> None:
    """
    Add ``rsreinforce``, ``rsppo``, ``rsdqn``, ``rssac``, ``rstd3`` and ``rsddpg`` to rl_zoo3's ``ALGOS``,
    ``HYPERPARAMS_SAMPLER`` and ``HYPERPARAMS_CONVERTER``, in place, in every loaded rl_zoo3 module holding one of them
    (rl_zoo3's scripts import them by name).
    """
    for name in ("rl_zoo3", "rl_zoo3.utils", "rl_zoo3.hyperparams_opt", "rl_zoo3.exp_manager", "rl_zoo3.enjoy"):
        importlib.import_module(name)
    entries: dict[str, dict[str, Any]] = {
        "ALGOS": {ALGO: RSReinforce, "rsppo": RSPPO, "rsdqn": RSDQN, "rssac": RSSAC, "rstd3": RSTD3, "rsddpg": RSDDPG},
        "HYPERPARAMS_SAMPLER": {
            ALGO: sample_rsreinforce_params,
            "rsppo": sample_rsppo_params,
            "rsdqn": sample_rsdqn_params,
            "rssac": sample_rssac_params,
            "rstd3": sample_rstd3_params,
            "rsddpg": sample_rstd3_params,
        },
        "HYPERPARAMS_CONVERTER": {
            ALGO: convert_rsreinforce_params,
            "rsppo": convert_rsppo_params,
            "rsdqn": convert_off_policy_params,
            "rssac": convert_off_policy_params,
            "rstd3": convert_off_policy_params,
            "rsddpg": convert_off_policy_params,
        },
    }
    for module_name, module in list(sys.modules.items()):
        if module_name == "rl_zoo3" or module_name.startswith("rl_zoo3."):
            for attribute, ours in entries.items():
                table = getattr(module, attribute, None)
                if isinstance(table, dict):
                    table.update(ours)


def _option_value(args: Sequence[str], *names: str) -> str | None:
    """The value given to an option (``--name value`` or ``--name=value``), ``""`` for a bare flag, else None."""
    for index, arg in enumerate(args):
        for name in names:
            if arg == name:
                return args[index + 1] if index + 1 < len(args) else ""
            if arg.startswith(name + "="):
                return arg[len(name) + 1 :]
    return None


def _without_gymnasium_vec_env(args: list[str]) -> tuple[list[str], bool]:
    """``args`` without ``--vec-env gymnasium`` (rl_zoo3's choices are dummy and subproc), and whether it was there."""
    for index, arg in enumerate(args):
        if arg == "--vec-env=gymnasium":
            return args[:index] + args[index + 1 :], True
        if arg == "--vec-env" and args[index + 1 : index + 2] == ["gymnasium"]:
            return args[:index] + args[index + 2 :], True
    return args, False


@contextmanager
def _default_vec_env(gymnasium_vec_env: bool) -> Iterator[None]:
    """
    With ``--vec-env gymnasium``, rl_zoo3's hook for the VecEnv class (``ExperimentManager.default_vec_env_cls``) is
    :func:`~sb3_rsreinforce.common.vec_env.vec_env_from_env_fns` while training: gymnasium's native vector env where
    the env has one and no wrapper of its own, its sync vector env otherwise.
    """
    if not gymnasium_vec_env:
        yield
        return
    from rl_zoo3.exp_manager import ExperimentManager

    from sb3_rsreinforce.common.vec_env import vec_env_from_env_fns

    before = ExperimentManager.default_vec_env_cls
    ExperimentManager.default_vec_env_cls = staticmethod(vec_env_from_env_fns)  # type: ignore[assignment]  # not a method
    try:
        yield
    finally:
        ExperimentManager.default_vec_env_cls = before


BAD_INPUT = (ValueError, TypeError, FileNotFoundError, AssertionError)
"""What rl_zoo3's scripts raise on bad input (an unknown env, a bad hyperparameter in the YAML, a missing file)."""


def _bad_input(errors: tuple[type[Exception], ...]) -> tuple[type[Exception], ...]:
    """``errors``, and a YAML file that does not parse (``--conf-file``), where PyYAML is installed (rl_zoo3 needs it)"""
    try:
        import yaml
    except ImportError:
        return errors
    return (*errors, yaml.YAMLError)


@contextmanager
def _one_line_errors(command: str, errors: tuple[type[Exception], ...] = BAD_INPUT) -> Iterator[None]:
    """
    Bad input, and a missing extra, as one line and exit code 2: say what, not where. A training stopped by the
    exponential-weight guard (:class:`~sb3_rsreinforce.common.maths.ExponentialWeightError`) as one line and exit
    code 1: not bad input, but a run that failed. ``RSREINFORCE_ZOO_TRACEBACK=1`` shows the traceback of either.
    """
    from sb3_rsreinforce.common.maths import ExponentialWeightError

    caught: tuple[type[Exception], ...] = (*_bad_input(errors), ExponentialWeightError)
    try:
        yield
    except MissingExtraError as error:
        sys.stderr.write(f"rsreinforce-zoo {command}: error: {error}\n")
        raise SystemExit(2) from None
    except caught as error:
        if os.environ.get("RSREINFORCE_ZOO_TRACEBACK"):
            raise
        message = " ".join(str(error).split())  # a YAML error's own lines, as one
        sys.stderr.write(f"rsreinforce-zoo {command}: error: {type(error).__name__}: {message}\n")
        raise SystemExit(1 if isinstance(error, ExponentialWeightError) else 2) from None


DICT_OPTIONS = ("-params", "--hyperparams", "--env-kwargs", "--eval-env-kwargs")
"""rl_zoo3's options whose ``key:value`` entries it reads with ``eval`` (its ``StoreDict``)."""


def check_dict_options(args: Sequence[str]) -> None:
    """
    Read every ``key:value`` entry of :data:`DICT_OPTIONS` as rl_zoo3's ``StoreDict`` will (Python's ``eval`` in
    ``rl_zoo3.utils``), before rl_zoo3 does: there, a bad value ends in a traceback (``beta:abc``: ``NameError``).

    :raises ValueError: naming the entry and why it does not read, with the form that does
    """
    from rl_zoo3 import utils

    option = None
    for arg in args:
        if arg.startswith("-") and not _is_number(arg):
            option = arg.partition("=")[0] if arg.partition("=")[0] in DICT_OPTIONS else None
            if option is None or "=" not in arg:
                continue
            arg = arg.partition("=")[2]
        if option is None:
            continue
        key, separator, value = arg.partition(":")
        if not separator or not key:
            raise ValueError(f"{option} takes key:value entries, got {arg!r} (e.g. {option} beta:-0.01)")
        try:
            eval(value, dict(vars(utils)))  # what StoreDict does with it
        except Exception as error:
            raise ValueError(
                f"{option} {arg}: the value {value!r} is not a Python expression ({type(error).__name__}: {error}); "
                f"numbers, True/False/None, lists and dict(...) are read as written, and a string needs its own quotes "
                f"({key}:\"'{value}'\")"
            ) from None


def _is_number(arg: str) -> bool:
    """Whether ``arg`` is a number (``-5``), which argparse reads as a value, not an option."""
    try:
        float(arg)
    except ValueError:
        return False
    return True


def check_n_timesteps(args: Sequence[str]) -> None:
    """:raises ValueError: an ``-n`` / ``--n-timesteps`` given below 1 (rl_zoo3 would train the config's whole budget)"""
    value = _option_value(args, "-n", "--n-timesteps")
    if value is None:
        return
    try:
        steps = int(value)
    except ValueError:
        return  # rl_zoo3's argparse names it
    if steps < 1:
        raise ValueError(
            f"-n/--n-timesteps must be a positive number of steps, got {steps}; leave it out to train the config's budget"
        )


def monitored_steps(folder: Path) -> int:
    """:return: the steps of the finished episodes that the Monitor files (``*.monitor.csv``) in ``folder`` recorded"""
    steps = 0
    for path in sorted(folder.rglob("*monitor.csv")):
        with path.open(newline="") as file:
            next(file, None)  # Monitor's JSON header line
            steps += sum(int(float(row["l"])) for row in csv.DictReader(file) if row.get("l"))
    return steps


REMOVED = re.compile(r"Monitor files had recorded (\d+) steps")
"""How :func:`removed_without_model`'s line gives the steps of a removed experiment (the studies read it)."""


@contextmanager
def removed_without_model(command: str, algo_folder: Path) -> Iterator[None]:
    """
    A ``train`` that fails (an error, an exit, Ctrl-C outside ``learn``: rl_zoo3 saves the model on Ctrl-C inside it)
    leaves no experiment folder without a model: every folder it created under ``algo_folder`` that holds no
    ``.zip`` (a final model, a best model or a checkpoint) is removed, and one line says so, with the steps its
    Monitor files had recorded. Otherwise the folder would count as the latest experiment, and ``enjoy`` and
    ``risk-eval`` without ``--exp-id`` would fail on it.
    """
    before = {path for path in algo_folder.iterdir() if path.is_dir()} if algo_folder.is_dir() else set()
    try:
        yield
    except BaseException:
        created = sorted(path for path in algo_folder.glob("*") if path.is_dir() and path not in before)
        for folder in created:
            if not any(folder.rglob("*.zip")):
                steps = monitored_steps(folder)
                shutil.rmtree(folder, ignore_errors=True)
                sys.stderr.write(
                    f"rsreinforce-zoo {command}: removed {folder}: no model was saved (its Monitor files had recorded "
                    f"{steps} steps)\n"
                )
        raise


POSTGRESQL_DRIVERS = {"postgresql": "psycopg", "postgresql+psycopg": "psycopg"}
"""The driver module each PostgreSQL storage URL scheme loads (SQLAlchemy 2.1 and later: plain is psycopg 3)."""


def _check_storage_driver(storage: str | None) -> None:
    """:raises MissingExtraError: a PostgreSQL ``--storage`` whose driver is not installed, naming the ``tune`` extra"""
    scheme = (storage or "").partition("://")[0]
    if scheme in POSTGRESQL_DRIVERS:
        require_extra("tune", "sqlalchemy", POSTGRESQL_DRIVERS[scheme], feature=f"--storage {scheme}://...")


STORAGE_ATTEMPTS = 10
"""How often a worker tries to create Optuna's tables before it gives up (about 35 s of waiting in all)."""


def prepare_storage(storage: str, attempts: int | None = None, wait: float = 1.0) -> None:
    """
    Create Optuna's tables in the RDB storage ``storage`` if they are missing, idempotently, before rl_zoo3 creates
    or loads its study. Workers started together on an empty database race to create them, and the losers' DDL
    fails (PostgreSQL: ``UniqueViolation`` on ``pg_type_typname_nsp_index``, or ``DuplicateTable``); a loser waits
    (``wait`` seconds, jittered, growing) and tries again: by then the tables exist and the try only checks them.
    rl_zoo3's ``create_study(..., load_if_exists=True)`` then creates the study once and loads it everywhere else.

    :param storage: an SQLAlchemy URL (``postgresql://...``)
    :param attempts: tries before the last error is raised (default: :data:`STORAGE_ATTEMPTS`)
    :param wait: the first wait, in seconds
    :raises sqlalchemy.exc.SQLAlchemyError: the last error, if every try failed
    """
    import optuna
    from optuna.exceptions import StorageInternalError
    from sqlalchemy.exc import IntegrityError, ProgrammingError

    attempts = STORAGE_ATTEMPTS if attempts is None else attempts
    for attempt in range(1, attempts + 1):
        try:
            created = optuna.storages.RDBStorage(storage)
        except (IntegrityError, ProgrammingError, StorageInternalError) as error:
            if attempt == attempts:
                cause = error.__cause__ if isinstance(error, StorageInternalError) else error
                raise cause or error from None
            time.sleep(min(wait * attempt, 5.0) * random.uniform(0.5, 1.5))
        else:
            created.engine.dispose()  # rl_zoo3 opens its own
            return


@contextmanager
def _one_line_storage_errors(command: str, storage: str | None) -> Iterator[None]:
    """
    A database ``--storage`` that cannot be used (no server on that port, a wrong password, tables that could not be
    created) as one line naming the URL, its password hidden, and exit code 2. ``RSREINFORCE_ZOO_TRACEBACK=1`` shows
    the traceback.
    """
    if storage is None or "://" not in storage or not is_installed("sqlalchemy"):
        yield
        return
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError, SQLAlchemyError

    try:
        yield
    except SQLAlchemyError as error:
        if os.environ.get("RSREINFORCE_ZOO_TRACEBACK"):
            raise
        try:
            url = make_url(storage).render_as_string(hide_password=True)
        except ArgumentError:
            url = "(unparsable URL)"
        reason = (str(getattr(error, "orig", None) or error).strip().splitlines() or ["unknown error"])[0]
        sys.stderr.write(f"rsreinforce-zoo {command}: error: cannot use the Optuna storage {url}: {reason}\n")
        raise SystemExit(2) from None


def plain_text(doc: str) -> str:
    """
    A reST docstring as a terminal shows it: ``:func:`~a.b```  as ``b``, ``` ``x`` ``` as ``x``, and a literal block's
    ``::`` as ``:``.
    """
    text = re.sub(r":[a-z]+:`~?([^`<]*?)(?: <[^>]*>)?`", lambda match: match.group(1).rsplit(".", 1)[-1], doc)
    text = re.sub(r"``([^`]*)``", r"\1", text)
    return re.sub(r"::$", ":", text, flags=re.M)


def main(argv: Sequence[str] | None = None) -> None:
    """``rsreinforce-zoo {train,enjoy,record-video} [rl_zoo3 flags]``, or ``risk-eval`` or ``choose-beta`` [options]"""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help") or args[0] not in (*SCRIPTS, *OWN_COMMANDS):
        usage = f"usage: rsreinforce-zoo {{{','.join((*SCRIPTS, *OWN_COMMANDS))}}} [options]\n"
        if args and args[0] not in ("-h", "--help"):
            sys.stderr.write(usage + f"rsreinforce-zoo: error: unknown command {args[0]!r}\n")
            raise SystemExit(2)
        sys.stdout.write(usage + plain_text(__doc__ or ""))
        return
    command, rest = args[0], args[1:]
    if command in OWN_COMMANDS:  # ours: sb3_rsreinforce.risk_eval (which also draws) and sb3_rsreinforce.beta_choice
        with _one_line_errors(command, (*BAD_INPUT, KeyError)):
            require_extra("zoo", "rl_zoo3", "optuna", "matplotlib", feature="rsreinforce-zoo")
            register()
            importlib.import_module(OWN_COMMANDS[command]).main(rest)
        return
    algo = _option_value(rest, "--algo")
    if algo is None:
        rest = ["--algo", ALGO, *rest]
    if command == "train" and (algo or ALGO) in CONFIG_FILES and _option_value(rest, "-conf", "--conf-file") is None:
        rest += ["--conf-file", str(config_path(CONFIG_FILES[algo or ALGO]))]
    if command in ("train", "enjoy") and _option_value(rest, "--num-threads") is None:
        rest += ["--num-threads", str(NUM_THREADS)]
    storage = _option_value(rest, "--storage")
    algo_folder = Path(_option_value(rest, "-f", "--log-folder") or "logs") / (algo or ALGO)
    cleanup = removed_without_model(command, algo_folder) if command == "train" else nullcontext()
    with cleanup, _one_line_errors(command), _one_line_storage_errors(command, storage):
        require_extra("zoo", "rl_zoo3", "optuna", feature="rsreinforce-zoo")
        _check_storage_driver(storage)
        check_dict_options(rest)
        if command == "train":
            check_n_timesteps(rest)
        if (
            command == "train"
            and storage
            and "://" in storage
            and _option_value(rest, "-optimize", "--optimize-hyperparameters") is not None
        ):
            prepare_storage(storage)
        register()
        rest, gymnasium_vec_env = _without_gymnasium_vec_env(rest)
        sys.argv = [f"rsreinforce-zoo {command}", *rest]
        if command == "train":
            with _default_vec_env(gymnasium_vec_env):
                importlib.import_module("rl_zoo3.train").train()
        elif command == "enjoy":
            importlib.import_module("rl_zoo3.enjoy").enjoy()
        else:
            runpy.run_module(SCRIPTS[command], run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()
