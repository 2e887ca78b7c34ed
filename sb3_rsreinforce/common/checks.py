"""Argument validation with errors that name the parameter and what it accepts."""

import math
import numbers
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from gymnasium import spaces


def check_real(name: str, value: Any, low: float = -math.inf, high: float = math.inf) -> float:
    """
    :return: ``value`` as a float, if it is a finite real number (not a bool) in ``[low, high]``
    :raises TypeError: not a real number
    :raises ValueError: NaN, infinite or out of range
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a finite real number, got {value!r} of type {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be a finite real number, got {value}")
    if not low <= value <= high:
        raise ValueError(f"{name} must be in [{low}, {high}], got {value}")
    return value


def check_tail_fraction(name: str, value: Any) -> float:
    """:return: ``value`` as a float; :raises ValueError: unless it is in (0, 1] (a CVaR's tail fraction)"""
    fraction = check_real(name, value)
    if not 0 < fraction <= 1:
        raise ValueError(f"{name} must be in (0, 1], got {value}")
    return fraction


def check_positive_real(name: str, value: Any) -> float:
    """:return: ``value`` as a float, if it is a finite real number > 0"""
    value = check_real(name, value)
    if value <= 0:
        raise ValueError(f"{name} must be a finite real number > 0, got {value}")
    return value


def check_positive_int(name: str, value: Any) -> int:
    """
    :return: ``value`` as an int, if it is an integer (not a bool) >= 1
    :raises TypeError: not an integer
    :raises ValueError: < 1
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be a positive integer, got {value!r} of type {type(value).__name__}")
    if value < 1:
        raise ValueError(f"{name} must be a positive integer (>= 1), got {value}")
    return int(value)


def check_bool(name: str, value: Any) -> bool:
    """:return: ``value`` if it is a bool (numpy bools included)"""
    if not isinstance(value, bool) and type(value).__name__ != "bool_":
        raise TypeError(f"{name} must be True or False, got {value!r} of type {type(value).__name__}")
    return bool(value)


def check_learning_rate(value: Any) -> float | Callable[[float], float]:
    """
    :return: ``value`` if it is a finite float > 0, or a schedule (a callable of the progress remaining)
        whose value at the start of training (progress 1.0) is one.
    """
    if callable(value):
        try:
            start = value(1.0)
        except Exception as error:
            raise TypeError(
                f"learning_rate schedule must be callable as schedule(progress_remaining: float): {error}"
            ) from error
        check_positive_real("learning_rate (the schedule's value at progress_remaining=1.0)", start)
        return value
    return check_positive_real("learning_rate", value)


def check_choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    """:return: ``value`` if it is one of the strings ``choices``"""
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(repr(c) for c in choices)}; got {value!r}")
    return value


def check_baseline(value: Any) -> str | float | None:
    """
    :return: ``None`` (no baseline; ``"none"`` is accepted for YAML files), ``"beta"`` (the constant beta: centred
        weights), ``"value"`` (a learned state-value baseline), or a finite float (a constant baseline)
    """
    if value is None or value == "none":
        return None
    if value in ("beta", "value"):
        return str(value)
    if isinstance(value, str) or isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"baseline must be None, 'none', 'beta', 'value' or a finite real number (a constant); got {value!r}")
    return check_real("baseline", value)


def check_policy_observations(policy_class: type, observation_space: spaces.Space, policy_kwargs: dict[str, Any]) -> None:
    """
    A policy that reads its observations with SB3's NatureCNN (every SB3 ``CnnPolicy``) needs images: say so at
    construction, where NatureCNN would fail an assertion deep inside the policy.

    :param policy_class: the policy's class (``CnnPolicy`` resolved)
    :param observation_space: the env's observation space
    :param policy_kwargs: the policy's keyword arguments (a ``features_extractor_class`` of the user's own is left alone)
    :raises ValueError: a NatureCNN policy on observations that are not images
    """
    import inspect

    from stable_baselines3.common.preprocessing import is_image_space
    from stable_baselines3.common.torch_layers import NatureCNN

    parameter = None
    for cls in policy_class.__mro__:  # the first that names it: a subclass may take (*args, **kwargs) on to its parent
        if "__init__" in vars(cls) and cls is not object:
            parameter = inspect.signature(cls).parameters.get("features_extractor_class")
            if parameter is not None:
                break
    extractor = policy_kwargs.get("features_extractor_class", parameter.default if parameter is not None else None)
    if extractor is not NatureCNN:
        return
    normalized = not policy_kwargs.get("normalize_images", True)
    if not is_image_space(observation_space, check_channels=False, normalized_image=normalized):
        raise ValueError(
            f"policy='CnnPolicy' reads images (SB3's NatureCNN: a Box of uint8 pixels, shaped (H, W, C) or (C, H, W)), "
            f"but the env's observations are {observation_space}: use 'MlpPolicy', or pass "
            "policy_kwargs=dict(features_extractor_class=...)"
        )


def check_tensorboard_log(value: Any) -> None:
    """:raises TypeError: ``value`` is neither None nor a folder path (SB3 would fail deep inside ``learn``)"""
    if value is not None and not isinstance(value, (str, os.PathLike)):
        raise TypeError(
            f"tensorboard_log must be a folder path (str or os.PathLike) or None, got {value!r} of type {type(value).__name__}"
        )


def check_model_path(path: Any) -> None:
    """
    :param path: what ``load`` was given: a file path (with or without ``.zip``), or an open file
    :raises FileNotFoundError: naming the path, if neither it nor ``path + ".zip"`` is a file (SB3 would name the
        ``.zip.zip`` it tried last)
    """
    if not isinstance(path, (str, os.PathLike)):
        return
    given = Path(path)
    if given.is_file() or (given.suffix != ".zip" and given.with_name(given.name + ".zip").is_file()):
        return
    tried = "" if given.suffix == ".zip" else f" (nor {str(path) + '.zip'!r})"
    raise FileNotFoundError(f"no saved model at {str(path)!r}{tried}: give the path of a file written by save()")


def check_env_id(env_id: str) -> str:
    """
    :param env_id: a gymnasium env id, or ``module:id`` (gymnasium imports the module, which registers the id)
    :return: ``env_id``, if gymnasium's registry holds it
    :raises ValueError: naming it and the closest registered id, as rl_zoo3's ``train`` does
    """
    import difflib
    import importlib

    import gymnasium as gym

    module, _, name = env_id.rpartition(":")
    if module:
        importlib.import_module(module)
    if name in gym.envs.registry:
        return env_id
    closest = difflib.get_close_matches(name, list(gym.envs.registry), n=1)
    hint = f"did you mean {closest[0]}?" if closest else "no registered id is close to it"
    raise ValueError(f"--env {env_id}: no such env in gymnasium's registry; {hint}")
