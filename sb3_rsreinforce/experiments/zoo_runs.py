"""
Training and evaluating as a zoo user does, for the studies that go through the RL Zoo: ``rsreinforce-zoo train`` in
a subprocess, then the final model loaded with ``rsreinforce-zoo risk-eval``'s loader (VecNormalize statistics
included). Needs the ``zoo`` extra.
"""

import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path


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
    from sb3_rsreinforce.risk_eval import load
    from sb3_rsreinforce.zoo import register

    register()  # rl_zoo3's ALGOS learns ours (the loader looks the algo up there)
    model, test_env = load(algo, env, str(folder), 0, setting or {}, seed=seed, n_envs=n_envs, vec_env=vec_env)
    try:
        report = evaluate_risk(model, test_env, episodes, deterministic=deterministic, betas=(), seed=seed)
    finally:
        test_env.close()
    return list(report.returns)
