"""
RSPPO's Gaussian policy's initial spread from the action range: the rule by hand, the policy it builds and saves, the
user's own log_std_init kept, and PPO's spread given explicitly makes RSPPO at beta = 0 PPO. RSReinforce keeps SB3's.
"""

import math

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO

from sb3_rsreinforce import RSPPO, RSReinforce
from sb3_rsreinforce.common.policy_defaults import SPREAD_FRACTION, initial_log_std, with_initial_spread
from sb3_rsreinforce.envs import OptimalExecutionEnv

SMALL = {"seed": 3, "device": "cpu"}


def test_the_spread_is_a_quarter_of_the_narrowest_range_where_sb3s_would_be_wider():
    assert SPREAD_FRACTION == 0.25
    assert initial_log_std(spaces.Box(0, 1, (3,))) == pytest.approx(math.log(0.25))
    narrowest = spaces.Box(np.array([-1, 0], np.float32), np.array([1, 4], np.float32))
    assert initial_log_std(narrowest) == pytest.approx(math.log(0.5))
    assert initial_log_std(spaces.Box(-1.9, 1.9, (1,))) == pytest.approx(math.log(0.95))
    assert initial_log_std(spaces.Box(-2, 2, (1,))) is None  # Pendulum's range of 4: SB3's own standard deviation, 1
    assert initial_log_std(spaces.Box(-10, 10, (2,))) is None  # never wider than SB3's
    assert initial_log_std(spaces.Box(-np.inf, np.inf, (2,))) is None
    assert initial_log_std(spaces.Box(np.array([0, -np.inf], np.float32), np.array([1, np.inf], np.float32))) is None
    assert initial_log_std(spaces.Box(1, 1, (1,))) is None  # no range
    assert initial_log_std(spaces.Discrete(3)) is None
    box = spaces.Box(0, 1, (1,))
    assert with_initial_spread({"net_arch": [8]}, box, use_sde=False) == {"net_arch": [8], "log_std_init": math.log(0.25)}
    assert with_initial_spread({"log_std_init": -3.0}, box, use_sde=False) == {"log_std_init": -3.0}
    assert with_initial_spread({}, box, use_sde=True) == {}  # gSDE's log_std_init is its noise weights' spread
    assert with_initial_spread({}, spaces.Discrete(2), use_sde=False) == {}


def test_rsppo_starts_at_a_quarter_of_the_range_and_saves_the_users_own_kwargs(tmp_path):
    env = OptimalExecutionEnv()  # actions in [0, 1]: SB3's standard deviation of 1 would be wider than the range
    model = RSPPO("MlpPolicy", env, beta=-1.0, policy_kwargs={"net_arch": [8]}, **SMALL)
    np.testing.assert_allclose(model.policy.log_std.detach().numpy(), [math.log(0.25)], rtol=1e-6)
    assert model.policy_kwargs == {"net_arch": [8]}  # the user's: load(..., policy_kwargs=...) compares them
    with th.no_grad():
        model.policy.log_std.fill_(-2.0)  # as if learned
    model.save(tmp_path / "model.zip")
    loaded = RSPPO.load(tmp_path / "model.zip", device="cpu", policy_kwargs={"net_arch": [8]})
    np.testing.assert_array_equal(loaded.policy.log_std.detach().numpy(), [-2.0])
    given = RSPPO("MlpPolicy", env, beta=-1.0, policy_kwargs={"net_arch": [8], "log_std_init": 0.0}, **SMALL)
    np.testing.assert_array_equal(given.policy.log_std.detach().numpy(), [0.0])
    sde = RSPPO("MlpPolicy", env, beta=-1.0, use_sde=True, policy_kwargs={"net_arch": [8]}, **SMALL)
    assert th.all(sde.policy.log_std == 0.0)  # SB3's gSDE default, untouched


def test_rsreinforce_keeps_sb3s_spread():
    model = RSReinforce("MlpPolicy", OptimalExecutionEnv(), beta=-1.0, policy_kwargs={"net_arch": [8]}, **SMALL)
    np.testing.assert_array_equal(model.policy.log_std.detach().numpy(), [0.0])


def test_given_ppos_spread_rsppo_at_beta_zero_is_ppo_seed_for_seed():
    kwargs = {
        **SMALL,
        "n_steps": 64,
        "batch_size": 32,
        "n_epochs": 2,
        "policy_kwargs": {"net_arch": [16], "log_std_init": 0.0},
    }
    ours = RSPPO("MlpPolicy", OptimalExecutionEnv(), beta=0.0, **kwargs).learn(128)
    theirs = PPO("MlpPolicy", OptimalExecutionEnv(), **kwargs).learn(128)
    for mine, reference in zip(ours.policy.parameters(), theirs.policy.parameters(), strict=True):
        assert th.equal(mine, reference)
    # Without it, RSPPO's one difference from PPO at beta = 0 is the spread it starts at
    default = RSPPO("MlpPolicy", OptimalExecutionEnv(), beta=0.0, **{**kwargs, "policy_kwargs": {"net_arch": [16]}})
    reference = PPO("MlpPolicy", OptimalExecutionEnv(), **{**kwargs, "policy_kwargs": {"net_arch": [16]}})
    assert not th.equal(default.policy.log_std, reference.policy.log_std)
    for name, parameter in default.policy.named_parameters():
        if name != "log_std":
            assert th.equal(parameter, reference.policy.get_parameter(name)), name
