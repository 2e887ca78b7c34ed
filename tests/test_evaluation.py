"""Risk evaluation of any SB3 model, and physical perturbations of the env: numbers by hand, values read back."""

import json
import math

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import A2C, DQN, PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_rsreinforce import RSReinforce
from sb3_rsreinforce.common.evaluation import RiskReport, evaluate_risk
from sb3_rsreinforce.common.risk import value_at_risk
from sb3_rsreinforce.envs import PhysicsPerturbation, RiskyChoiceEnv, set_physics
from sb3_rsreinforce.envs.perturbation import physics

RETURNS = [float(r) for r in range(1, 11)]  # 1, 2, ..., 10


def test_value_at_risk_by_hand():
    assert value_at_risk(RETURNS, 0.1) == 1.0  # k = 1: the lowest
    assert value_at_risk(RETURNS, 0.25) == 3.0  # k = ceil(2.5) = 3: the third lowest
    assert value_at_risk([5.0], 0.05) == 5.0
    with pytest.raises(ValueError, match=r"alpha must be in \(0, 1\]"):
        value_at_risk(RETURNS, 0.0)


def test_report_of_fixed_returns_by_hand():
    report = RiskReport.from_returns(RETURNS[::-1], [3] * 10, betas=(-1.0, 0.0), alphas=(0.1, 0.25))
    assert (report.mean, report.min, report.max, report.n_episodes) == (5.5, 1.0, 10.0, 10)
    assert report.std == pytest.approx(math.sqrt(8.25))  # population std of 1..10
    assert report.quantiles[0.5] == 5.5 and report.quantiles[0.25] == pytest.approx(3.25)  # linear interpolation
    assert report.var == {0.1: 1.0, 0.25: 3.0} and report.cvar == {0.1: 1.0, 0.25: 2.0}
    by_hand = -math.log(sum(math.exp(-r) for r in RETURNS) / 10)
    assert report.certainty_equivalent[-1.0] == pytest.approx(by_hand) and report.certainty_equivalent[0.0] == 5.5
    assert report.returns == tuple(RETURNS[::-1]) and report.lengths == (3,) * 10  # raw, in episode order
    as_json = json.loads(json.dumps(report.to_dict()))
    assert as_json["cvar"] == {"0.1": 1.0, "0.25": 2.0} and as_json["certainty_equivalent"]["-1"] == pytest.approx(by_hand)
    with pytest.raises(AttributeError):
        report.mean = 0.0  # frozen


@pytest.mark.parametrize(
    "make",
    [
        lambda env: RSReinforce("MlpPolicy", env, beta=-0.5, seed=0),
        lambda env: PPO("MlpPolicy", env, n_steps=64, seed=0),
        lambda env: A2C("MlpPolicy", env, seed=0),
        lambda env: DQN("MlpPolicy", env, buffer_size=100, learning_starts=0, seed=0),
    ],
    ids=["RSReinforce", "PPO", "A2C", "DQN"],
)
def test_any_sb3_model_gets_the_means_of_evaluate_policy(make):
    model = make(make_vec_env("CartPole-v1", seed=0))

    # An untrained deterministic policy can balance for CartPole's 500 steps: cut at 100, for time (one episode ends
    # before, the others are truncated, when this was written).
    def short_cartpole(seed=None):
        return make_vec_env("CartPole-v1", seed=seed, env_kwargs={"max_episode_steps": 100})

    report = evaluate_risk(model, short_cartpole(), n_eval_episodes=5, deterministic=True, seed=7)
    mean, _ = evaluate_policy(model, short_cartpole(seed=7), n_eval_episodes=5, deterministic=True)
    print(f"{type(model).__name__}: episode lengths {report.lengths}")
    assert report.n_episodes == 5 and report.mean == pytest.approx(mean)
    assert report.deterministic is True and sum(report.lengths) == pytest.approx(sum(report.returns))  # +1 per step
    # The model's own beta by default, where it has one.
    assert set(report.certainty_equivalent) == ({-0.5} if isinstance(model, RSReinforce) else set())


def test_sampled_evaluation_of_a_gym_env_and_explicit_betas():
    model = RSReinforce("MlpPolicy", RiskyChoiceEnv(), seed=0)
    report = evaluate_risk(model, RiskyChoiceEnv(), n_eval_episodes=40, betas=(-1.0, 0.5), seed=1)
    assert set(report.returns) <= {0.0, 1.0, float(np.float32(2.4))} and report.lengths == (1,) * 40  # float32 rewards
    assert set(report.certainty_equivalent) == {-1.0, 0.5}
    assert report.certainty_equivalent[-1.0] <= report.mean <= report.certainty_equivalent[0.5]  # Jensen
    with pytest.raises(ValueError, match="n_eval_episodes must be a positive integer"):
        evaluate_risk(model, RiskyChoiceEnv(), n_eval_episodes=0)
    with pytest.raises(ValueError, match="alphas"):
        evaluate_risk(model, RiskyChoiceEnv(), alphas=(0.0,))


class FlagAtTheEnd(gym.Wrapper):
    """RiskyChoiceEnv with ``info["crash"]`` set at the end of every episode that paid 0 (the gamble lost)."""

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        return observation, reward, terminated, truncated, {**info, "crash": reward == 0.0}


@pytest.mark.parametrize("monitored", [False, True])
def test_the_info_flags_are_the_episodes_own_in_their_order(monitored):
    from stable_baselines3.common.monitor import Monitor

    def make():
        env = FlagAtTheEnd(RiskyChoiceEnv())
        return Monitor(env) if monitored else env

    model = PPO("MlpPolicy", make_vec_env(make, n_envs=2, seed=0), seed=0)
    report = evaluate_risk(model, make_vec_env(make, n_envs=2, seed=0), 40, seed=3, info_key="crash")
    assert report.info_key == "crash" and len(report.info_flags) == 40
    assert report.info_flags == tuple(r == 0.0 for r in report.returns)  # each flag is its own episode's
    assert 0 < sum(report.info_flags) < 40  # both kinds (an untrained policy gambles half the time)
    assert json.loads(json.dumps(report.to_dict()))["info_flags"] == list(report.info_flags)
    assert evaluate_risk(model, make_vec_env(make, n_envs=1, seed=0), 3).info_flags == ()


def test_lunar_lander_outcomes_are_the_envs_own_crash_landing_and_time_limit():
    from gymnasium.envs.box2d.lunar_lander import heuristic

    from sb3_rsreinforce.envs import LunarLanderOutcome

    def outcome(env, policy, seed):
        observation, _ = env.reset(seed=seed)
        while True:
            observation, reward, terminated, truncated, info = env.step(policy(env, observation))
            if terminated or truncated:
                return info, reward

    windy = LunarLanderOutcome(gym.make("LunarLander-v3", enable_wind=True))
    always_left = outcome(windy, lambda env, _: 1, seed=0)  # the left engine alone: it tumbles into the ground
    assert always_left[0]["outcome"] == "crashed" and always_left[0]["crashed"] and always_left[1] == -100
    landed = outcome(LunarLanderOutcome(gym.make("LunarLander-v3")), lambda env, obs: heuristic(env.unwrapped, obs), 1)
    assert landed[0]["outcome"] == "landed" and landed[0]["landed"] and not landed[0]["crashed"] and landed[1] == 100
    short = LunarLanderOutcome(gym.make("LunarLander-v3", max_episode_steps=5))
    assert outcome(short, lambda env, _: 0, seed=0)[0]["outcome"] == "truncated"
    with pytest.raises(TypeError, match="LunarLanderOutcome wraps gymnasium's LunarLander, got CartPoleEnv"):
        LunarLanderOutcome(gym.make("CartPole-v1"))


def test_cartpole_perturbation_reaches_the_env_and_keeps_derived_parameters_consistent():
    env = PhysicsPerturbation(gym.make("CartPole-v1"), length=1.5, masspole=0.2, force_mag=5.0)
    physics = env.unwrapped
    assert (physics.length, physics.masspole, physics.force_mag) == (1.5, 0.2, 5.0)
    assert physics.polemass_length == pytest.approx(0.3) and physics.total_mass == pytest.approx(1.2)
    assert env.parameters == {"length": 1.5, "masspole": 0.2, "force_mag": 5.0}
    # ...and the dynamics change: the same state and action lead elsewhere.
    nominal = gym.make("CartPole-v1")
    nominal.reset(seed=3)
    env.reset(seed=3)
    assert not np.allclose(nominal.step(1)[0], env.step(1)[0])


def test_acrobot_and_lunar_lander_parameters():
    acrobot = gym.make("Acrobot-v1")
    assert set_physics(acrobot, LINK_MASS_1=2.0, LINK_LENGTH_2=0.5) == {"LINK_MASS_1": 2.0, "LINK_LENGTH_2": 0.5}
    assert gym.make("Acrobot-v1").unwrapped.LINK_MASS_1 == 1.0  # the class default is untouched
    lander = PhysicsPerturbation(gym.make("LunarLander-v3"), enable_wind=True, wind_power=10.0)
    assert lander.unwrapped.enable_wind is True and lander.unwrapped.wind_power == 10.0


@pytest.mark.parametrize(
    ("env_id", "parameters", "error", "message"),
    [
        (
            "CartPole-v1",
            {"pole_length": 2.0},
            ValueError,
            "CartPoleEnv has no perturbable parameter 'pole_length'; valid: length, masspole, masscart, force_mag, gravity",
        ),
        ("CartPole-v1", {"length": "long"}, TypeError, "perturbation length must be a real number"),
        ("CartPole-v1", {"length": True}, TypeError, "perturbation length must be a real number"),
        ("LunarLander-v3", {"enable_wind": 1.0}, TypeError, "perturbation enable_wind must be True or False"),
    ],
)
def test_bad_perturbations_are_rejected_with_the_valid_names(env_id, parameters, error, message):
    with pytest.raises(error) as info:
        set_physics(gym.make(env_id), **parameters)
    assert str(info.value).startswith(message) and "\n" not in str(info.value)


def test_an_env_without_known_parameters_is_rejected():
    with pytest.raises(ValueError, match="no perturbable parameters known for RiskyChoiceEnv; known envs: AcrobotEnv"):
        set_physics(RiskyChoiceEnv(), length=1.0)


@pytest.mark.slow
def test_highway_traffic_density_is_set_in_the_envs_config_and_thickens_the_traffic_at_reset():
    pytest.importorskip("highway_env")
    import highway_env  # noqa: F401 (registers the envs)

    def spread(env: gym.Env) -> float:
        env.reset(seed=0)
        positions = [vehicle.position[0] for vehicle in env.unwrapped.road.vehicles]
        return max(positions) - min(positions)

    dense = PhysicsPerturbation(gym.make("highway-fast-v0"), vehicles_density=2.0)
    assert dense.parameters == {"vehicles_density": 2.0} and dense.unwrapped.config["vehicles_density"] == 2.0
    assert physics(gym.make("highway-fast-v0"), "vehicles_density") == {"vehicles_density": 1}
    assert spread(dense) == pytest.approx(spread(gym.make("highway-fast-v0")) / 2, rel=0.01)  # the same cars, closer
    with pytest.raises(TypeError, match="perturbation vehicles_density must be a real number"):
        set_physics(gym.make("highway-fast-v0"), vehicles_density="2")


def test_physics_reads_the_nominal_values_and_names_the_valid_parameters():
    env = PhysicsPerturbation(gym.make("CartPole-v1"), length=1.5)
    assert physics(gym.make("CartPole-v1"), "length", "force_mag") == {"length": 0.5, "force_mag": 10.0}
    assert physics(env, "length") == {"length": 1.5}  # what the env has now, through its wrappers
    with pytest.raises(ValueError, match="CartPoleEnv has no perturbable parameter 'pole'; valid: length, masspole"):
        physics(env, "pole")
