"""
``rsreinforce-zoo``: our algorithms as RL Zoo (rl_zoo3) algorithms, each by the name of its class in lower case
(``rsreinforce``, ``rsppo``, ``rsdqn``, ...).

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

Without ``--conf-file``, ``train`` reads the algorithm's shipped config, ``zoo_configs/<algo>.yml`` (package data).
``train`` and ``enjoy`` run with one torch thread unless ``--num-threads`` is given. A ``train`` that fails before a
model is saved removes the experiment folder it created.
Needs the ``zoo`` extra; without it the command says so in one line. Every bad command line is one line on stderr and
exit code 2.
"""

import argparse
import csv
import difflib
import inspect
import os
import re
import runpy
import shutil
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, nullcontext
from pathlib import Path

from sb3_rsreinforce import choose_beta, risk_eval
from sb3_rsreinforce.common.extras import MissingExtraError, require_extra
from sb3_rsreinforce.common.text import plain_text
from sb3_rsreinforce.zoo.hyperparams import ALGO, CONFIG_FILES, config_path
from sb3_rsreinforce.zoo.manager import ALGOS, gymnasium_vec_env, register
from sb3_rsreinforce.zoo.storage import check_storage_driver, one_line_storage_errors, prepare_storage

SCRIPTS = {"train": "rl_zoo3.train", "enjoy": "rl_zoo3.enjoy", "record-video": "rl_zoo3.record_video"}
"""rl_zoo3's scripts, by our subcommand's name."""
OWN_COMMANDS: dict[str, Callable[[Sequence[str]], None]] = {"risk-eval": risk_eval.main, "choose-beta": choose_beta.main}
"""Our subcommands: each a function of its arguments."""
NUM_THREADS = 1
"""torch's intra-op threads for ``train`` and ``enjoy`` unless ``--num-threads`` is given (rl_zoo3's own default is
torch's, one per core): small MLPs train fastest with one, and far faster than with two on a loaded machine (the
measurement: docs/guide/performance.md)."""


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


BAD_INPUT = (ValueError, TypeError, FileNotFoundError, AssertionError)
"""What rl_zoo3's scripts raise on bad input (an unknown env, a bad hyperparameter in the YAML, a missing file)."""


def _bad_input(errors: tuple[type[Exception], ...]) -> tuple[type[Exception], ...]:
    """``errors``, and a YAML file that does not parse (``--conf-file``), where PyYAML is installed (rl_zoo3 needs it)"""
    try:
        import yaml
    except ImportError:
        return errors
    return (*errors, yaml.YAMLError)


def did_you_mean(word: str, choices: Sequence[str]) -> str:
    """``"; did you mean X?"`` for the closest of ``choices`` to ``word`` (difflib's), or ``""`` when none is close."""
    close = difflib.get_close_matches(word, list(choices), n=1)
    return f"; did you mean {close[0]}?" if close else ""


UNEXPECTED_KEYWORD = re.compile(r"unexpected keyword argument '(\w+)'")
NO_MODEL = ("folder was not found", "No model found", "No checkpoint found")
"""How rl_zoo3 says that ``enjoy`` or ``record-video`` found no experiment or no model to load."""


def explained(command: str, algo: str, error: Exception) -> str:
    """
    ``error``'s message as one line, with what to do where we know it: the closest hyperparameter of the algorithm to
    a misspelt one (``-params betaa:-0.1``), and ``train`` first where there is no model to load.
    """
    message = " ".join(str(error).split())  # a YAML error's own lines, as one
    unexpected = UNEXPECTED_KEYWORD.search(message) if isinstance(error, TypeError) else None
    if unexpected and algo in ALGOS:
        parameters = list(inspect.signature(ALGOS[algo]).parameters)
        message += did_you_mean(unexpected.group(1), parameters)
    if command in ("enjoy", "record-video") and any(text in message for text in NO_MODEL):
        message += f"; train one first: rsreinforce-zoo train --algo {algo} --env ENV -f FOLDER"
    return message


@contextmanager
def _one_line_errors(command: str, algo: str = ALGO, errors: tuple[type[Exception], ...] = BAD_INPUT) -> Iterator[None]:
    """
    Bad input, and a missing extra, as one line and exit code 2: say what, not where. A training stopped by the
    exponential-weight guard (:class:`~sb3_rsreinforce.common.errors.ExponentialWeightError`) as one line and exit
    code 1: not bad input, but a run that failed. ``RSREINFORCE_ZOO_TRACEBACK=1`` shows the traceback of either.
    """
    from sb3_rsreinforce.common.errors import ExponentialWeightError

    caught: tuple[type[Exception], ...] = (*_bad_input(errors), ExponentialWeightError)
    try:
        yield
    except MissingExtraError as error:
        sys.stderr.write(f"rsreinforce-zoo {command}: error: {error}\n")
        raise SystemExit(2) from None
    except caught as error:
        if os.environ.get("RSREINFORCE_ZOO_TRACEBACK"):
            raise
        sys.stderr.write(f"rsreinforce-zoo {command}: error: {type(error).__name__}: {explained(command, algo, error)}\n")
        raise SystemExit(1 if isinstance(error, ExponentialWeightError) else 2) from None


@contextmanager
def one_line_usage_errors(command: str) -> Iterator[None]:
    """
    rl_zoo3's scripts parse their flags with argparse, whose error prints the whole usage (33 lines for ``train``)
    before its line: while they run, a usage error is that one line, with the closest choice to an invalid one
    (``--algo rsppoo``), and exit code 2.
    """
    error = argparse.ArgumentParser.error

    def one_line(parser: argparse.ArgumentParser, message: str) -> None:
        invalid = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if invalid:
            choices = re.findall(r"'([^']*)'", invalid.group(2)) or [c.strip() for c in invalid.group(2).split(",")]
            message = f"{message.partition(' (choose from')[0]}{did_you_mean(invalid.group(1), choices)}"
        sys.stderr.write(f"rsreinforce-zoo {command}: error: {message}\n")
        raise SystemExit(2)

    argparse.ArgumentParser.error = one_line  # type: ignore[method-assign,assignment]
    try:
        yield
    finally:
        argparse.ArgumentParser.error = error  # type: ignore[method-assign]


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
    Monitor files had recorded; so is ``algo_folder`` itself, if this ``train`` created it and it is left empty.
    Otherwise the folder would count as the latest experiment, and ``enjoy`` and ``risk-eval`` without ``--exp-id``
    would fail on it.
    """
    existed = algo_folder.is_dir()
    before = {path for path in algo_folder.iterdir() if path.is_dir()} if existed else set()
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
        if not existed and algo_folder.is_dir() and not any(algo_folder.iterdir()):
            algo_folder.rmdir()  # nor an empty folder of the algorithm's, where there was none
        raise


def main(argv: Sequence[str] | None = None) -> None:
    """``rsreinforce-zoo {train,enjoy,record-video} [rl_zoo3 flags]``, or ``risk-eval`` or ``choose-beta`` [options]"""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help") or args[0] not in (*SCRIPTS, *OWN_COMMANDS):
        usage = f"usage: rsreinforce-zoo {{{','.join((*SCRIPTS, *OWN_COMMANDS))}}} [options]\n"
        if args and args[0] not in ("-h", "--help"):
            hint = did_you_mean(args[0], [*SCRIPTS, *OWN_COMMANDS])
            sys.stderr.write(usage + f"rsreinforce-zoo: error: unknown command {args[0]!r}{hint}\n")
            raise SystemExit(2)
        sys.stdout.write(usage + plain_text(__doc__ or ""))
        return
    command, rest = args[0], args[1:]
    algo = _option_value(rest, "--algo")
    if command in OWN_COMMANDS:  # risk-eval (which also draws) and choose-beta
        with _one_line_errors(command, algo or ALGO, (*BAD_INPUT, KeyError)):
            require_extra("zoo", "rl_zoo3", "optuna", "matplotlib", feature="rsreinforce-zoo")
            register()
            with one_line_usage_errors(command):
                OWN_COMMANDS[command](rest)
        return
    if algo is None:
        rest = ["--algo", ALGO, *rest]
    if command == "train" and (algo or ALGO) in CONFIG_FILES and _option_value(rest, "-conf", "--conf-file") is None:
        rest += ["--conf-file", str(config_path(CONFIG_FILES[algo or ALGO]))]
    if command in ("train", "enjoy") and _option_value(rest, "--num-threads") is None:
        rest += ["--num-threads", str(NUM_THREADS)]
    storage = _option_value(rest, "--storage")
    algo_folder = Path(_option_value(rest, "-f", "--log-folder") or "logs") / (algo or ALGO)
    cleanup = removed_without_model(command, algo_folder) if command == "train" else nullcontext()
    with cleanup, _one_line_errors(command, algo or ALGO), one_line_storage_errors(command, storage):
        require_extra("zoo", "rl_zoo3", "optuna", feature="rsreinforce-zoo")
        check_storage_driver(storage)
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
        rest, gymnasium = _without_gymnasium_vec_env(rest)
        sys.argv = [f"rsreinforce-zoo {command}", *rest]
        with one_line_usage_errors(command):
            if command == "train":
                from rl_zoo3.train import train

                with gymnasium_vec_env(gymnasium):
                    train()
            elif command == "enjoy":
                from rl_zoo3.enjoy import enjoy

                enjoy()
            else:  # rl_zoo3's record_video is a script: its work is under `if __name__ == "__main__"`
                runpy.run_module(SCRIPTS[command], run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()
