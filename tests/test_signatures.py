"""A subclass of an SB3 algorithm keeps its parent's positional parameters, in its parent's order, with its defaults."""

import inspect

import pytest
from sb3_contrib import QRDQN, TQC
from stable_baselines3 import DDPG, DQN, PPO, SAC, TD3

from sb3_rsreinforce import RSDDPG, RSDQN, RSPPO, RSQRDQN, RSSAC, RSTD3, RSTQC
from sb3_rsreinforce.rsdqn.rsdqn import PARENT_DEFAULTS
from sb3_rsreinforce.rsqrdqn.rsqrdqn import PARENT_DEFAULTS as QRDQN_DEFAULTS

SUBCLASSES = [(RSPPO, PPO), (RSDQN, DQN), (RSSAC, SAC), (RSTD3, TD3), (RSDDPG, DDPG), (RSQRDQN, QRDQN), (RSTQC, TQC)]
"""Every (risk-sensitive member, SB3 or sb3-contrib parent) pair."""
OWN_DEFAULTS = {RSDQN: set(PARENT_DEFAULTS), RSQRDQN: set(QRDQN_DEFAULTS)}
"""Parameters whose default is the member's own (DQN's and QR-DQN's are Atari's: the members' docstrings, and
tests/test_rsdqn.py and tests/test_rsqrdqn.py)."""


def positional(cls: type) -> list[inspect.Parameter]:
    return [
        parameter
        for parameter in inspect.signature(cls.__init__).parameters.values()  # type: ignore[misc]
        if parameter.kind in (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    ]


@pytest.mark.parametrize(("child", "parent"), SUBCLASSES, ids=lambda cls: cls.__name__)
def test_positional_parameters_are_the_parents_in_its_order_and_the_rest_keyword_only(child, parent):
    ours, theirs = positional(child), positional(parent)
    assert [p.name for p in ours] == [p.name for p in theirs]  # no parameter of ours slipped in between
    differ = {mine.name for mine, its in zip(ours, theirs, strict=True) if mine.default != its.default}
    assert differ == OWN_DEFAULTS.get(child, set())
    extra = set(inspect.signature(child.__init__).parameters) - set(inspect.signature(parent.__init__).parameters)
    assert extra and all(
        inspect.signature(child.__init__).parameters[name].kind is inspect.Parameter.KEYWORD_ONLY for name in extra
    )


def test_ppos_positional_call_means_the_same_for_rsppo():
    arguments = ("MlpPolicy", "CartPole-v1", 1e-3, 32, 16, 3, 0.9, 0.8, 0.3, None, False, 0.01, 0.4, 0.7)
    names = ("n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda", "normalize_advantage", "ent_coef", "vf_coef")
    ppo, rsppo = PPO(*arguments), RSPPO(*arguments)
    assert rsppo.learning_rate == ppo.learning_rate == 1e-3
    assert [getattr(rsppo, name) for name in names] == [getattr(ppo, name) for name in names] == [
        32, 16, 3, 0.9, 0.8, False, 0.01, 0.4
    ]  # fmt: skip
    assert rsppo.clip_range(1.0) == ppo.clip_range(1.0) == 0.3 and rsppo.max_grad_norm == ppo.max_grad_norm == 0.7
    assert rsppo.beta == -0.01  # the default: beta is keyword-only
    n_positional = len(positional(PPO)) - 1  # without self
    with pytest.raises(TypeError, match="positional argument"):  # one past PPO's positional parameters
        RSPPO(*[None] * (n_positional + 1))


def test_rsreinforces_positional_parameters_are_on_policy_algorithms_in_its_order_and_beta_is_keyword_only():
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

    from sb3_rsreinforce import RSReinforce

    ours = [p.name for p in positional(RSReinforce)]
    theirs = [p.name if p.name != "n_steps" else "n_episodes" for p in positional(OnPolicyAlgorithm)]
    assert ours == [name for name in theirs if name in ours]  # the parent's order, some left out (gae_lambda: unused)
    assert ours[:4] == ["self", "policy", "env", "learning_rate"]
    for name in ("beta", "estimator", "baseline", "rescale_weights", "cvar_alpha"):
        assert inspect.signature(RSReinforce).parameters[name].kind is inspect.Parameter.KEYWORD_ONLY
    model = RSReinforce("MlpPolicy", "CartPole-v1", 3e-4, 4, 0.9)  # as A2C reads it: learning_rate third
    assert (model.learning_rate, model.n_episodes, model.gamma, model.beta) == (3e-4, 4, 0.9, -0.01)


@pytest.mark.parametrize("name", ["rsreinforce", "rsppo", "rsdqn", "rssac", "rstd3", "rsddpg", "rsqrdqn", "rstqc"])
def test_each_algorithm_uses_and_re_exports_its_own_policies(name):
    import importlib

    package = importlib.import_module(f"sb3_rsreinforce.{name}")
    policies = importlib.import_module(f"sb3_rsreinforce.{name}.policies")
    algorithm = next(getattr(package, attr) for attr in package.__all__ if attr.lower() == name)
    for alias in ("MlpPolicy", "CnnPolicy", "MultiInputPolicy"):
        assert algorithm.policy_aliases[alias] is getattr(policies, alias) is getattr(package, alias), alias
