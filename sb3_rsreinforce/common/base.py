"""
What every algorithm of the package adds to SB3's ``BaseAlgorithm`` for its users: one clear line for bad input,
where SB3 would fail deep inside (``load`` of a missing file or of another family's model, a ``tensorboard_log``
that is not a path, a negative ``learn`` budget).
"""

import io
import json
import numbers
import os
import pathlib
import warnings
import zipfile
from typing import Any, TypeVar

import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback

from sb3_rsreinforce.common.checks import (
    check_model_path,
    check_policy_observations,
    check_real,
    check_tail_fraction,
    check_tensorboard_log,
)

SelfCheckedInputs = TypeVar("SelfCheckedInputs", bound="CheckedInputs")


def saved_data(path: str | os.PathLike) -> dict[str, Any] | None:
    """
    :param path: a file written by SB3's ``save`` (with or without ``.zip``)
    :return: its ``data`` entry as JSON (no parameters loaded), or None where it cannot be read (SB3's ``load`` then
        says why)
    """
    file = pathlib.Path(path)
    if not file.is_file():
        file = file.with_name(file.name + ".zip")
    try:
        with zipfile.ZipFile(file) as archive:
            data = json.loads(archive.read("data"))
    except Exception:  # anything SB3's own load reports better
        return None
    return data if isinstance(data, dict) else None


def saved_policy_class(data: dict[str, Any]) -> type | None:
    """
    :param data: :func:`saved_data` of a file
    :return: the policy class it holds, or None where it does not unpickle here (SB3's ``load`` then says why)
    """
    from stable_baselines3.common.save_util import json_to_data

    entry = data.get("policy_class")
    try:
        policy_class = json_to_data(json.dumps({"policy_class": entry})).get("policy_class") if entry else None
    except Exception:  # anything SB3's own load reports better
        return None
    return policy_class if isinstance(policy_class, type) else None


def article(word: str) -> str:
    """``"an"`` before a vowel (an ActorCriticPolicy), else ``"a"`` (a DQNPolicy)."""
    return "an" if word[:1].lower() in "aeiou" else "a"


def saved_by(keys: set[str], policy_class: type) -> str:
    """
    Which algorithm wrote a saved model, from its policy class and the attributes it saved: every member of ours saves
    ``beta``, SB3's algorithms do not; RSReinforce saves ``n_episodes``, RSPPO and PPO ``n_epochs``.

    :param keys: the attributes of :func:`saved_data`
    :param policy_class: :func:`saved_policy_class`
    :return: the algorithm's name (``"TD3 or DDPG"`` where the file cannot tell them apart)
    """
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.dqn.policies import DQNPolicy
    from stable_baselines3.sac.policies import SACPolicy

    ours = "beta" in keys
    modules = {cls.__module__ for cls in policy_class.__mro__}  # sb3-contrib's parents, without importing it
    if "sb3_contrib.qrdqn.policies" in modules:
        return "RSQRDQN" if ours else "QRDQN"
    if "sb3_contrib.tqc.policies" in modules:
        return "RSTQC" if ours else "TQC"
    if issubclass(policy_class, ActorCriticPolicy):
        if "n_episodes" in keys:
            return "RSReinforce"
        return ("RSPPO" if ours else "PPO") if "n_epochs" in keys else "A2C"
    if issubclass(policy_class, DQNPolicy):
        return "RSDQN" if ours else "DQN"
    if issubclass(policy_class, SACPolicy):
        return "RSSAC" if ours else "SAC"
    return "RSTD3 or RSDDPG" if ours else "TD3 or DDPG"


def warn_about_reward_normalization(model: BaseAlgorithm) -> None:
    """A warning where ``VecNormalize(norm_reward=True)`` wraps the env of a member at ``beta != 0``."""
    normalize = model._vec_normalize_env
    if normalize is not None and normalize.norm_reward and getattr(model, "beta", 0) != 0:
        name = type(model).__name__
        warnings.warn(
            "VecNormalize(norm_reward=True) rescales the rewards, which changes what beta means in the exponential "
            f"(beta times a return or a TD error, in reward units). Use norm_reward=False with {name}.",
            UserWarning,
            stacklevel=4,
        )


class CheckedInputs(BaseAlgorithm):
    """
    Placed first in the bases of each of our algorithms: ``tensorboard_log`` checked at construction, ``learn``'s
    budget checked when it starts, and ``load`` that names a missing file, or a file of another algorithm family,
    in one line.
    """

    beta: float
    cvar_alpha: float

    def _check_risk_parameters(self, beta: Any, cvar_alpha: Any, gamma: Any) -> float:
        """
        What every member's ``__init__`` checks first, before SB3 builds anything: sets ``beta`` and ``cvar_alpha``.

        :return: ``gamma``, checked, for the parent's ``__init__``
        :raises TypeError: a parameter that is not a real number
        :raises ValueError: ``beta`` not finite, ``cvar_alpha`` outside (0, 1], ``gamma`` outside [0, 1]
        """
        self.beta = check_real("beta", beta)
        self.cvar_alpha = check_tail_fraction("cvar_alpha", cvar_alpha)
        return check_real("gamma", gamma, 0.0, 1.0)

    def _setup_model(self) -> None:
        """
        SB3's ``_setup_model`` (at construction, and on ``load``), after checking ``tensorboard_log`` and that a CNN
        policy is given images, and then a warning where the rewards are normalised (RSReinforce, whose
        ``_setup_model`` is its own, does the same there).

        :raises TypeError: ``tensorboard_log`` is neither None nor a path (SB3 would fail deep inside ``learn``)
        :raises ValueError: a NatureCNN policy on observations that are not images
        """
        check_tensorboard_log(self.tensorboard_log)
        check_policy_observations(self.policy_class, self.observation_space, self.policy_kwargs)
        super()._setup_model()  # type: ignore[safe-super]  # the SB3 parent after us in the bases defines it
        warn_about_reward_normalization(self)

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        """
        SB3's ``_setup_learn``, after checking the budget.

        :raises TypeError: ``total_timesteps`` is not a number
        :raises ValueError: ``total_timesteps < 0`` (SB3 would silently train nothing)
        """
        if isinstance(total_timesteps, bool) or not isinstance(total_timesteps, numbers.Real):
            kind = type(total_timesteps).__name__
            raise TypeError(f"total_timesteps must be a number of steps (an int >= 0), got {total_timesteps!r} of type {kind}")
        if not total_timesteps >= 0:
            raise ValueError(f"total_timesteps must be >= 0 (the number of steps to train), got {total_timesteps}")
        return super()._setup_learn(total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar)

    @classmethod
    def load(
        cls: type[SelfCheckedInputs],
        path: str | pathlib.Path | io.BufferedIOBase,
        env: GymEnv | None = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> SelfCheckedInputs:
        """
        SB3's ``load``, after checking that ``path`` is a file and that it holds one of this algorithm's policies.

        :raises FileNotFoundError: naming ``path``, if neither it nor ``path + ".zip"`` is a file
        :raises TypeError: naming the policy it holds, if that is another algorithm family's (a DQN file for RSSAC), or
            the algorithm that saved it, if that is not this one (a PPO or RSReinforce file for RSPPO, a DQN file for
            RSDQN: ``beta`` would silently be the default)
        """
        check_model_path(path)
        if isinstance(path, (str, os.PathLike)) and not (custom_objects or {}).get("policy_class"):
            data = saved_data(path)
            saved = saved_policy_class(data) if data is not None else None
            # each of our policies, and the SB3 (or sb3-contrib) policy it extends (RSDQNPolicy: DQNPolicy, which older RSDQN
            # files hold)
            accepted = tuple(
                {
                    candidate
                    for policy in cls.policy_aliases.values()
                    for candidate in (
                        policy,
                        next(c for c in policy.__mro__ if c.__module__.startswith(("stable_baselines3", "sb3_contrib"))),
                    )
                }
            )
            if saved is not None and accepted and not issubclass(saved, accepted):
                names = ", ".join(sorted({policy.__name__ for policy in accepted}))
                raise TypeError(
                    f"{cls.__name__}.load: {str(path)!r} holds {article(saved.__name__)} {saved.__name__} "
                    f"({saved.__module__}), not a policy of "
                    f"{cls.__name__} ({names}): load it with the algorithm that saved it"
                )
            keys = set(data) if data is not None else set()
            writer = saved_by(keys, saved) if saved is not None else None
            # our algorithms among the class's bases: a user's subclass of RSDQN loads RSDQN's files (SB3's parents are
            # bases too, but their files have no beta)
            ours = {base.__name__ for base in cls.__mro__ if base.__module__.startswith("sb3_rsreinforce.")}
            if writer is not None and not ours & set(writer.split(" or ")):
                hint = "a risk-neutral model, with no beta" if "beta" not in keys else "another algorithm's"
                raise TypeError(
                    f"{cls.__name__}.load: {str(path)!r} was saved by {writer} ({hint}), not by {cls.__name__}: "
                    f"load it with {writer.split(' or ')[0]}.load"
                )
        return super().load(path, env, device, custom_objects, print_system_info, force_reset, **kwargs)
