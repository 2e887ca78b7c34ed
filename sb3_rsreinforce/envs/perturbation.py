"""
Physical perturbations of classic-control and Box2D envs, and of highway-env's traffic, for robustness evaluation:
set named parameters on the unwrapped env and keep the parameters derived from them consistent.

    env = PhysicsPerturbation(gym.make("CartPole-v1"), length=1.5)   # polemass_length follows
    env = PhysicsPerturbation(gym.make("highway-fast-v0"), vehicles_density=2.0)   # from the next reset
"""

import numbers
from collections.abc import Callable
from typing import Any

import gymnasium as gym
from gymnasium.vector import VectorEnv

# Per unwrapped env class: the parameters that can be set, their type, and how to recompute the derived ones.
PARAMETERS: dict[str, dict[str, type]] = {
    "CartPoleEnv": {"length": float, "masspole": float, "masscart": float, "force_mag": float, "gravity": float},
    "AcrobotEnv": {
        "LINK_LENGTH_1": float,
        "LINK_LENGTH_2": float,
        "LINK_MASS_1": float,
        "LINK_MASS_2": float,
        "LINK_COM_POS_1": float,
        "LINK_COM_POS_2": float,
        "LINK_MOI": float,
    },
    "LunarLander": {"enable_wind": bool, "wind_power": float, "turbulence_power": float},
    "MountainCarEnv": {"force": float, "gravity": float},
    "PendulumEnv": {"g": float, "m": float, "l": float, "max_torque": float},
}
# The native vector envs (gymnasium's CartPole, our batched Acrobot) keep the single env's parameters, by name.
PARAMETERS["CartPoleVectorEnv"] = PARAMETERS["CartPoleEnv"]
PARAMETERS["AcrobotVectorEnv"] = PARAMETERS["AcrobotEnv"]
CONFIGURED = ("HighwayEnv", "HighwayEnvFast")
"""highway-env's envs, whose parameters live in their ``config`` dict and take effect at the next ``reset``."""
for _kind in CONFIGURED:
    PARAMETERS[_kind] = {"vehicles_density": float}


def _cartpole_derived(env: Any) -> None:
    env.total_mass = env.masspole + env.masscart
    env.polemass_length = env.masspole * env.length


DERIVED: dict[str, Callable[[Any], None]] = {"CartPoleEnv": _cartpole_derived, "CartPoleVectorEnv": _cartpole_derived}


def _checked(name: str, value: Any, kind: type) -> Any:
    if kind is bool:
        if not isinstance(value, bool):
            raise TypeError(f"perturbation {name} must be True or False, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"perturbation {name} must be a real number, got {value!r} of type {type(value).__name__}")
    return float(value)


def _valid_parameters(unwrapped: Any, names: Any) -> dict[str, type]:
    """:return: the perturbable parameters of ``unwrapped``'s class; :raises ValueError: for a name not among them"""
    kind = type(unwrapped).__name__
    valid = PARAMETERS.get(kind)
    if valid is None:
        raise ValueError(f"no perturbable parameters known for {kind}; known envs: {', '.join(sorted(PARAMETERS))}")
    for name in names:
        if name not in valid:
            raise ValueError(f"{kind} has no perturbable parameter {name!r}; valid: {', '.join(valid)}")
    return valid


def physics(env: gym.Env, *names: str) -> dict[str, Any]:
    """
    :param env: a Gymnasium env, wrapped or not
    :param names: names from :data:`PARAMETERS` for the env's class
    :return: their values in ``env.unwrapped`` (the nominal ones, before any :func:`set_physics`)
    :raises ValueError: a name the env does not have (the message lists the valid ones)
    """
    _valid_parameters(env.unwrapped, names)
    return {name: _value(env.unwrapped, name) for name in names}


def _value(unwrapped: Any, name: str) -> Any:
    return unwrapped.config[name] if type(unwrapped).__name__ in CONFIGURED else getattr(unwrapped, name)


def set_physics(env: gym.Env | VectorEnv, **parameters: Any) -> dict[str, Any]:
    """
    Set physical parameters on ``env.unwrapped`` (and the ones derived from them).

    :param env: a Gymnasium env, wrapped or not, or a native vector env (``CartPoleVectorEnv``, ``AcrobotVectorEnv``)
    :param parameters: names from :data:`PARAMETERS` for the env's class, and their values
    :return: the values read back from the unwrapped env
    :raises ValueError: a name the env does not have (the message lists the valid ones)
    :raises TypeError: a value of the wrong type
    """
    unwrapped = env.unwrapped
    kind = type(unwrapped).__name__
    valid = _valid_parameters(unwrapped, parameters)
    checked = {name: _checked(name, value, valid[name]) for name, value in parameters.items()}
    for name, value in checked.items():
        if kind in CONFIGURED:
            highway: Any = unwrapped  # highway-env's config, which gymnasium's types do not know
            highway.config[name] = value
        else:
            setattr(unwrapped, name, value)
    if kind in DERIVED:
        DERIVED[kind](unwrapped)
    return {name: _value(unwrapped, name) for name in checked}


class PhysicsPerturbation(gym.Wrapper):
    """
    A wrapper that applies :func:`set_physics` once, when it is created (usable as rl_zoo3's ``env_wrapper``).

    :param env: the env to perturb
    :param parameters: names from :data:`PARAMETERS` for the env's class, and their values
    """

    def __init__(self, env: gym.Env, **parameters: Any):
        super().__init__(env)
        self.parameters = set_physics(env, **parameters)
