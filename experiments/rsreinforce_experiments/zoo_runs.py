"""
Training and evaluating as a zoo user does, for the studies that go through the RL Zoo: ``rsreinforce-zoo train`` in
a subprocess, then the final model loaded with ``rsreinforce-zoo risk-eval``'s loader (VecNormalize statistics
included). Needs the ``zoo`` extra.
"""

import contextlib
import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

DIVERGED = "rsreinforce-zoo train: error: ExponentialWeightError: "
"""How a member's training ends when its exponential weights overflow (the guard's error, one line on stderr)."""


def zoo_train(
    algo: str,
    env: str,
    seed: int,
    folder: Path,
    timesteps: int | None,
    hyperparams: Sequence[str] = (),
    conf_file: str | None = None,
    env_kwargs: Sequence[str] = (),
    gym_packages: Sequence[str] = (),
) -> None:
    """
    Train as a zoo user does: ``rsreinforce-zoo train`` in a subprocess, with the shipped config (or rl_zoo3's own
    for its algorithms), one torch thread and no evaluation callback; the model lands under ``folder``.

    :param algo: the zoo's algo name (``rsreinforce``, ``rsppo``, ``ppo``, ...)
    :param env: the env id
    :param seed: the run's seed
    :param folder: the zoo's ``-f`` log folder
    :param timesteps: the training budget (``--n-timesteps``); None: the config's own
    :param hyperparams: ``-params`` entries, e.g. ``["beta:-0.1"]``
    :param conf_file: a YAML file of hyperparameters (``--conf-file``); None: the shipped one
    :param env_kwargs: ``--env-kwargs`` entries, e.g. ``["enable_wind:True"]`` (the saved ``args.yml`` keeps them, and
        :func:`zoo_evaluate` builds its test env with them)
    :param gym_packages: ``--gym-packages`` modules, imported to register the env (``args.yml`` keeps them too)
    :raises subprocess.CalledProcessError: if training fails (its ``stderr`` holds what the training printed)
    """
    command = [
        sys.executable, "-m", "sb3_rsreinforce.zoo", "train", "--algo", algo, "--env", env, "--seed", str(seed),
        "-f", str(folder), "--eval-freq", "-1", "--num-threads", "1", "--verbose", "0",
    ]  # fmt: skip
    if timesteps is not None:
        command += ["--n-timesteps", str(timesteps)]
    if conf_file is not None:
        command += ["--conf-file", conf_file]
    if hyperparams:
        command += ["-params", *hyperparams]
    if env_kwargs:
        command += ["--env-kwargs", *env_kwargs]
    if gym_packages:
        command += ["--gym-packages", *gym_packages]
    environment = {**os.environ, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    result = subprocess.run(command, env=environment, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    sys.stderr.write(result.stderr)  # what the training printed (its warnings too), as it would have without the pipe
    if result.returncode != 0:
        raise subprocess.CalledProcessError(result.returncode, command, stderr=result.stderr)


def zoo_evaluate(
    algo: str,
    env: str,
    folder: Path,
    episodes: int,
    *,
    deterministic: bool,
    seed: int,
    setting: dict[str, float] | None = None,
    n_envs: int = 1,
    vec_env: str = "dummy",
) -> list[float]:
    """
    The returns of the model that :func:`zoo_train` left in ``folder`` (its experiment 0, the last one).

    :param algo: the zoo's algo name
    :param env: the env id
    :param folder: the zoo's ``-f`` log folder
    :param episodes: how many episodes
    :param deterministic: deterministic actions, or sampled ones
    :param seed: the test envs' seed
    :param setting: the env's physics, ``{parameter: value}`` (``{}``: nominal)
    :param n_envs: test envs stepped together
    :param vec_env: how: ``"dummy"`` (SB3's DummyVecEnv) or ``"gymnasium"`` (the native vector env where there is one)
    """
    from sb3_rsreinforce.common.evaluation import evaluate_risk

    with final_model(algo, env, folder, setting or {}, seed, n_envs, vec_env) as (model, test_env):
        report = evaluate_risk(model, test_env, episodes, deterministic=deterministic, betas=(), seed=seed)
    return list(report.returns)


@contextlib.contextmanager
def final_model(
    algo: str, env: str, folder: Path, setting: dict[str, float], seed: int, n_envs: int, vec_env: str = "dummy"
) -> Iterator[tuple[Any, Any]]:
    """
    The model that :func:`zoo_train` left in ``folder`` (its experiment 0, the last one) and its test env, as
    ``risk-eval`` builds them (the saved env kwargs, wrapper and VecNormalize statistics, at the physics ``setting``);
    the env is closed on leaving.
    """
    from sb3_rsreinforce.risk_eval import load
    from sb3_rsreinforce.zoo.manager import register

    register()  # rl_zoo3's ALGOS learns ours (the loader looks the algo up there)
    model, test_env = load(algo, env, str(folder), 0, setting, seed=seed, n_envs=n_envs, vec_env=vec_env)
    try:
        yield model, test_env
    finally:
        test_env.close()


def diverged(stderr: str | None) -> str | None:
    """:return: the guard's message, if the training stopped on it (a line of ``stderr``); else None"""
    lines = [line for line in (stderr or "").splitlines() if line.startswith(DIVERGED)]
    return lines[-1].removeprefix(DIVERGED) if lines else None


def steps_before(stderr: str | None) -> int:
    """
    The steps of the finished episodes of a training that failed: ``rsreinforce-zoo train`` removes its experiment
    folder (no model was saved) and says how many steps its Monitor files had recorded. 0 where it says nothing.
    """
    from sb3_rsreinforce.zoo.cli import REMOVED

    found = REMOVED.findall(stderr or "")
    return int(found[-1]) if found else 0


def zoo_run_record(
    spec: dict[str, Any], timesteps: int, train: Callable[[], None], evaluate: Callable[[], dict[str, Any]]
) -> dict[str, Any]:
    """
    A study's record of one run through the zoo: ``train()`` (a :func:`zoo_train` call), then ``evaluate()`` (the
    final model's evaluations, by name), each timed. A training that stops on the exponential-weight guard is an
    outcome of the arm, not a failure of the sweep (a rerun would stop the same way): its record has ``diverged``,
    the guard's message and the steps of the episodes finished before it, in place of evaluations.

    :param spec: the run's specification, as the runner keeps it
    :param timesteps: the training budget
    :param train: trains the run's model
    :param evaluate: evaluates it
    :return: ``spec``, ``timesteps``, ``train_seconds``, and ``eval_seconds`` with ``evaluations`` (or ``diverged``)
    :raises subprocess.CalledProcessError: if the training failed on anything but the guard
    """
    start = time.perf_counter()
    try:
        train()
    except subprocess.CalledProcessError as error:
        message = diverged(error.stderr)
        if message is None:
            raise
        return {
            "spec": spec,
            "timesteps": timesteps,
            "train_seconds": round(time.perf_counter() - start, 1),
            "diverged": {"error": message, "steps_before": steps_before(error.stderr)},
        }
    trained = time.perf_counter()
    evaluations = evaluate()
    return {
        "spec": spec,
        "timesteps": timesteps,
        "train_seconds": round(trained - start, 1),
        "eval_seconds": round(time.perf_counter() - trained, 1),
        "evaluations": evaluations,
    }


def sweep_evaluations(
    evaluate: Callable[[bool, int, float | None], dict[str, Any]],
    seed: int,
    sweep: Sequence[float],
    training: float,
    name: str,
) -> dict[str, Any]:
    """
    A study's evaluations of one final model: ``sampled`` and ``deterministic`` actions at the training setting (test
    seed ``1000 + seed``), then deterministic actions at every other value of ``sweep`` (``2000 + seed``), each named
    ``{name}{value:g}``.

    :param evaluate: ``evaluate(deterministic, seed, value)``, ``value`` None at the training setting
    :param seed: the run's seed
    :param sweep: the swept values (the training one among them)
    :param training: the value trained at
    :param name: the prefix of the sweep's names (``wind``, ``density``)
    """
    found = {"sampled": evaluate(False, 1000 + seed, None), "deterministic": evaluate(True, 1000 + seed, None)}
    for value in sweep:
        if value != training:
            found[f"{name}{value:g}"] = evaluate(True, 2000 + seed, value)
    return found


def sweep_complete(record: dict[str, Any], sweep: Sequence[float], training: float, episodes: int, field: str) -> bool:
    """
    :return: whether ``record`` is finished: diverged, or with every evaluation of :func:`sweep_evaluations` and each
        of them ``episodes`` long in its per-episode ``field``
    """
    if "diverged" in record:
        return True
    evaluations = record.get("evaluations", {})
    expected = 2 + sum(value != training for value in sweep)
    return len(evaluations) == expected and all(len(e[field]) == episodes for e in evaluations.values())


def zoo_episodes(
    algo: str,
    env: str,
    folder: Path,
    episodes: int,
    *,
    deterministic: bool,
    seed: int,
    setting: dict[str, float],
    n_envs: int,
    callback: Callable[[dict[str, Any], dict[str, Any]], None],
) -> tuple[list[float], list[int]]:
    """
    The final model's episodes through SB3's ``evaluate_policy``, on the test env that ``risk-eval`` builds (the
    saved env kwargs and wrapper, at the physics ``setting``), with ``callback`` reading each step (``evaluate_policy``'s
    callback: its locals hold the step's ``info``, ``done`` and env index ``i``).

    :return: the returns (2 decimals) and lengths
    """
    from stable_baselines3.common.evaluation import evaluate_policy

    with final_model(algo, env, folder, setting, seed, n_envs) as (model, test_env):
        test_env.seed(seed)
        returns, lengths = evaluate_policy(
            model, test_env, episodes, deterministic=deterministic, return_episode_rewards=True, warn=False, callback=callback
        )
    assert isinstance(returns, list) and isinstance(lengths, list)  # return_episode_rewards=True
    return [round(float(r), 2) for r in returns], lengths


def frontier_result(
    name: str, algo: str, beta: float | None, returns: list[float], measures: dict[str, float], cvar_alpha: float,
    failures: list[bool],
) -> dict[str, Any]:  # fmt: skip
    """
    One model's evaluation as a result of ``risk-eval`` (for its ``frontier_points``), at the nominal physics.

    :param name: the model's name
    :param algo: its label in the frontier (an arm's critic named in it where arms differ by critic)
    :param beta: its beta (None: a parent)
    :param returns: the episodes' returns
    :param measures: their ``mean`` and ``cvar`` (at ``cvar_alpha``)
    :param cvar_alpha: the CVaR's tail fraction
    :param failures: per episode, whether it failed (``risk-eval``'s info flags)
    """
    report = {
        "returns": returns,
        "mean": measures["mean"],
        "cvar": {f"{cvar_alpha:g}": measures["cvar"]},
        "info_flags": failures,
    }
    return {"model": name, "algo": algo, "beta": beta, "perturbation": {}, "report": report}
