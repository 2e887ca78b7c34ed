"""
Our algorithms inside rl_zoo3's own machinery: :func:`register` adds them to its tables, :func:`zoo_model` builds the
model its ``ExperimentManager`` would train, and :func:`gymnasium_vec_env` swaps in gymnasium's vector envs.
"""

import argparse
import io
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager, redirect_stdout
from typing import Any

from sb3_rsreinforce.common.extras import is_installed
from sb3_rsreinforce.rsddpg import RSDDPG
from sb3_rsreinforce.rsdqn import RSDQN
from sb3_rsreinforce.rsppo import RSPPO
from sb3_rsreinforce.rsreinforce import RSReinforce
from sb3_rsreinforce.rssac import RSSAC
from sb3_rsreinforce.rstd3 import RSTD3
from sb3_rsreinforce.zoo.hyperparams import ALGO, converters, samplers

ALGOS: dict[str, type] = {ALGO: RSReinforce, "rsppo": RSPPO, "rsdqn": RSDQN, "rssac": RSSAC, "rstd3": RSTD3, "rsddpg": RSDDPG}
"""Our entries in rl_zoo3's ``ALGOS``: the ``--algo`` names (RSQRDQN's and RSTQC's where sb3-contrib is installed, as
rl_zoo3, the zoo extra, installs it: without the extra the CLI names it in one line)."""
if is_installed("sb3_contrib"):
    from sb3_rsreinforce.rsqrdqn import RSQRDQN
    from sb3_rsreinforce.rstqc import RSTQC

    ALGOS |= {"rsqrdqn": RSQRDQN, "rstqc": RSTQC}


def register() -> None:
    """
    Add our algorithms (:data:`ALGOS`) to rl_zoo3's ``ALGOS``, ``HYPERPARAMS_SAMPLER`` and ``HYPERPARAMS_CONVERTER``,
    in place, in every loaded rl_zoo3 module holding one of them (rl_zoo3's scripts import them by name; rl_zoo3 has no
    plugin mechanism).
    """
    import rl_zoo3.enjoy
    import rl_zoo3.exp_manager
    import rl_zoo3.hyperparams_opt
    import rl_zoo3.utils  # noqa: F401  # loaded, so that their tables are filled below

    entries: dict[str, dict[str, Any]] = {
        "ALGOS": ALGOS,
        "HYPERPARAMS_SAMPLER": samplers(),
        "HYPERPARAMS_CONVERTER": converters(),
    }
    for module_name, module in list(sys.modules.items()):
        if module_name == "rl_zoo3" or module_name.startswith("rl_zoo3."):
            for attribute, ours in entries.items():
                table = getattr(module, attribute, None)
                if isinstance(table, dict):
                    table.update(ours)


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


@contextmanager
def gymnasium_vec_env(enabled: bool) -> Iterator[None]:
    """
    With ``--vec-env gymnasium``, rl_zoo3's hook for the VecEnv class (``ExperimentManager.default_vec_env_cls``) is
    :func:`~sb3_rsreinforce.common.vec_env.vec_env_from_env_fns` while training: gymnasium's native vector env where
    the env has one and no wrapper of its own, its sync vector env otherwise.
    """
    if not enabled:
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
