"""GymnasiumVecEnv: SB3's VecEnv semantics over gymnasium's vector envs, against DummyVecEnv and the single env."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

from sb3_rsreinforce import GymnasiumVecEnv, make_gymnasium_vec_env

N_ENVS = 4
LIMIT = 15  # a short time limit, so that truncations come between the terminations


def dummy(n_envs=N_ENVS):
    return DummyVecEnv([lambda: Monitor(gym.make("CartPole-v1", max_episode_steps=LIMIT)) for _ in range(n_envs)])


def vectorised(mode, vectorization="sync"):
    kwargs = {"vector_kwargs": {"autoreset_mode": mode}, "wrappers": [Monitor], "max_episode_steps": LIMIT}
    return GymnasiumVecEnv(gym.make_vec("CartPole-v1", N_ENVS, vectorization, **kwargs))


@pytest.mark.slow
@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP], ids=["same_step", "next_step"])
def test_a_sync_vector_env_steps_exactly_as_dummy_vec_env(mode):
    ours, theirs = vectorised(mode), dummy()
    ours.seed(3)
    theirs.seed(3)
    np.testing.assert_array_equal(ours.reset(), theirs.reset())
    rng = np.random.default_rng(0)
    ends = truncations = 0
    for _ in range(2000):
        actions = rng.integers(0, 2, N_ENVS)
        ours.step_async(actions)
        theirs.step_async(actions)
        (obs, rewards, dones, infos), (obs_d, rewards_d, dones_d, infos_d) = ours.step_wait(), theirs.step_wait()
        np.testing.assert_array_equal(obs, obs_d)
        np.testing.assert_array_equal(rewards, rewards_d)
        np.testing.assert_array_equal(dones, dones_d)
        assert rewards.dtype == rewards_d.dtype and dones.dtype == dones_d.dtype
        for i in np.flatnonzero(dones):
            np.testing.assert_array_equal(infos[i]["terminal_observation"], infos_d[i]["terminal_observation"])
            assert infos[i]["TimeLimit.truncated"] == infos_d[i]["TimeLimit.truncated"]
            episode, episode_d = infos[i]["episode"], infos_d[i]["episode"]
            assert (episode["r"], episode["l"]) == (episode_d["r"], episode_d["l"])
            truncations += infos[i]["TimeLimit.truncated"]
        assert [("episode" in info) for info in infos] == [("episode" in info) for info in infos_d]
        ends += dones.sum()
    assert ends > 400 and 50 < truncations < ends - 50  # both kinds of episode end, many times


@pytest.mark.slow
def test_a_native_vector_env_follows_the_single_envs_dynamics_and_hides_its_reset_steps():
    from gymnasium.envs.classic_control.cartpole import CartPoleEnv

    env = make_gymnasium_vec_env("CartPole-v1", 16, "vector_entry_point", seed=0)
    native = env.venv.vector_env.unwrapped
    single = CartPoleEnv()
    single.reset(seed=0)
    env.reset()
    rng, lengths, returns = np.random.default_rng(1), [], []
    for _ in range(500):
        states, actions = native.state.T.copy(), rng.integers(0, 2, 16)
        obs, rewards, dones, infos = env.step(actions)
        assert np.all(rewards == 1.0)  # a reset step (reward 0) never reaches SB3
        for i in range(16):
            single.state, single.steps_beyond_terminated = states[i].copy(), None
            expected, _, terminated, _, _ = single.step(int(actions[i]))
            seen = infos[i]["terminal_observation"] if dones[i] else obs[i]
            np.testing.assert_allclose(seen, expected, rtol=0, atol=1e-6)
            if dones[i]:
                assert infos[i]["TimeLimit.truncated"] == (not terminated)
                assert np.all(np.abs(obs[i]) <= 0.05)  # the new episode's first observation
                lengths.append(infos[i]["episode"]["l"])
                returns.append(infos[i]["episode"]["r"])
    # a random policy's CartPole episodes: about 22 steps (DummyVecEnv over gym.make, the same measure: 22.4)
    assert len(lengths) > 300 and 19 < np.mean(lengths) < 26 and min(lengths) >= 8
    np.testing.assert_array_equal(lengths, returns)


def test_bad_inputs_get_one_clear_line():
    with pytest.raises(TypeError, match=r"GymnasiumVecEnv takes a gymnasium.vector.VectorEnv .* got (Patched)?TimeLimit"):
        GymnasiumVecEnv(gym.make("CartPole-v1"))
    disabled = gym.make_vec("CartPole-v1", 2, "sync", vector_kwargs={"autoreset_mode": AutoresetMode.DISABLED})
    with pytest.raises(ValueError, match="autoreset_mode DISABLED is not supported"):
        GymnasiumVecEnv(disabled)
    mismatched = gym.make_vec("CartPole-v1", 2, "sync")
    mismatched.single_observation_space = gym.spaces.Box(-1.0, 1.0, (3,))
    message = r"observation_space \(Box, shape \(2, 4\).* is not its single_observation_space \(Box, shape \(3,\)"
    with pytest.raises(ValueError, match=message) as error:
        GymnasiumVecEnv(mismatched)
    assert "\n" not in str(error.value)
    wrapped = gym.wrappers.vector.RecordEpisodeStatistics(gym.make_vec("CartPole-v1", 2, "sync"))
    with pytest.raises(ValueError, match="NEXT_STEP vector env cannot be reset in part through vector wrappers"):
        GymnasiumVecEnv(wrapped)


def test_attributes_methods_and_wrappers_reach_the_sub_envs():
    sync = vectorised(AutoresetMode.SAME_STEP)
    assert sync.get_attr("spec", [1])[0].id == "CartPole-v1" and len(sync.get_attr("spec")) == N_ENVS
    sync.set_attr("tag", 7, indices=[2])
    assert [getattr(env, "tag", None) for env in sync.sub_envs] == [None, None, 7, None]
    assert sync.env_method("get_wrapper_attr", "tag", indices=2) == [7]
    assert sync.env_is_wrapped(Monitor) == [True] * N_ENVS
    assert sync.env_is_wrapped(gym.wrappers.RecordVideo) == [False] * N_ENVS
    native = GymnasiumVecEnv(gym.make_vec("CartPole-v1", 3, "vector_entry_point"))
    assert native.get_attr("max_episode_steps") == [500, 500, 500] and native.env_is_wrapped(Monitor) == [False] * 3
    with pytest.raises(NotImplementedError, match="CartPoleVectorEnv is one batched env, with no sub-envs"):
        native.env_method("reset")
    asynchronous = vectorised(AutoresetMode.SAME_STEP, "async")
    try:
        assert asynchronous.env_is_wrapped(Monitor) == [True] * N_ENVS
        with pytest.raises(ValueError, match="an async vector env answers for all its envs at once"):
            asynchronous.get_attr("spec", indices=[0])
    finally:
        asynchronous.close()


def test_seeds_and_options_reach_every_sub_env():
    a, b = vectorised(AutoresetMode.SAME_STEP), vectorised(AutoresetMode.SAME_STEP)
    a.seed(5)
    b.seed(5)
    first = a.reset()
    np.testing.assert_array_equal(first, b.reset())
    assert len({tuple(row) for row in first}) == N_ENVS  # seeds 5, 6, 7, 8: four different starts
    second = a.reset()
    assert not np.array_equal(first, second)  # an unseeded reset draws on
    np.testing.assert_array_equal(second, b.reset())
    a.set_options({"low": -0.01, "high": 0.01})
    assert np.all(np.abs(a.reset()) <= 0.01)
    a.set_options([{"low": -0.01, "high": 0.01}, {}, {}, {}])
    with pytest.raises(ValueError, match="a vector env takes one options dict for all its envs"):
        a.reset()


def test_vec_normalize_and_save_load_work_through_it(tmp_path):
    from stable_baselines3 import PPO

    env = VecNormalize(make_gymnasium_vec_env("CartPole-v1", 4, "vector_entry_point", seed=0))
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu").learn(256)
    model.save(tmp_path / "model")
    env.save(tmp_path / "stats.pkl")
    loaded = PPO.load(tmp_path / "model", device="cpu")
    stats = VecNormalize.load(tmp_path / "stats.pkl", make_gymnasium_vec_env("CartPole-v1", 4, "vector_entry_point"))
    np.testing.assert_array_equal(stats.obs_rms.mean, env.obs_rms.mean)
    observation = stats.reset()
    actions = [m.predict(observation, deterministic=True)[0] for m in (loaded, model)]
    np.testing.assert_array_equal(*actions)
    assert isinstance(env.venv, VecMonitor) and env.num_envs == 4


PPO_CARTPOLE = {"n_steps": 32, "batch_size": 256, "gae_lambda": 0.8, "gamma": 0.98, "n_epochs": 20, "learning_rate": 1e-3}
"""rl_zoo3's tuned PPO settings for CartPole-v1 (constant learning rate and clip range)."""
DQN_CARTPOLE = {
    "learning_rate": 2.3e-3, "batch_size": 64, "learning_starts": 1000, "target_update_interval": 10, "train_freq": 256,
    "gradient_steps": 64, "exploration_fraction": 0.16, "exploration_final_eps": 0.04, "policy_kwargs": {"net_arch": [64, 64]},
}  # fmt: skip
"""rl_zoo3's DQN settings for CartPole-v1, with half the gradient steps and a smaller network."""
THRESHOLD = 80
"""The mean return over 20 episodes with sampled actions that the CartPole learners must reach."""


def learner(name):
    from sb3_rsreinforce import RSDQN, RSPPO

    return {
        "rsppo": (RSPPO, {**PPO_CARTPOLE, "beta": -0.01}, 12_000),
        "rsdqn": (RSDQN, {**DQN_CARTPOLE, "beta": -0.01}, 15_000),
    }[name]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["rsppo", "rsdqn"])
def test_every_discrete_action_member_learns_cartpole_through_the_native_vector_env(name):
    # The members, not their parents: RSPPO collects through PPO's own collect_rollouts (then changes the advantages)
    # and RSDQN through DQN's, so SB3's paths through the vector env are these. RSReinforce, which has its own, learns
    # CartPole through it in tests/test_learning.py.
    # Evaluated with sampled actions: a deterministic untrained policy can balance the pole (417.6 for RSPPO at seed 0,
    # measured), a sampled one cannot. Mean of 20 sampled episodes, seeds 0-4 (measured):
    #   untrained: RSPPO 23.8, 22.5, 18.5, 22.6, 22.0; RSDQN 9.4, 9.5, 9.5, 10.4, 9.5;
    #   trained: RSPPO 128.2, 125.8, 129.4, 236.4, 194.6; RSDQN 122.1, 227.6, 355.8, 280.3, 193.0,
    # so THRESHOLD sits over three times above every untrained score and below every trained one; the test runs seed 0.
    from stable_baselines3.common.evaluation import evaluate_policy

    algorithm, kwargs, steps = learner(name)
    n_envs = 4 if name == "rsdqn" else 8
    env = make_gymnasium_vec_env("CartPole-v1", n_envs, "vector_entry_point", seed=0)
    model = algorithm("MlpPolicy", env, seed=0, device="cpu", **kwargs).learn(steps)
    test_env = make_gymnasium_vec_env("CartPole-v1", 4, "vector_entry_point", seed=100)
    returns, _ = evaluate_policy(model, test_env, 20, deterministic=False, return_episode_rewards=True)
    assert np.mean(returns) >= THRESHOLD
    assert len(model.ep_info_buffer) == 100  # VecMonitor's episode statistics reach the algorithm


@pytest.mark.slow
@pytest.mark.parametrize(("beta", "low", "high"), [(-2.0, -0.6, -0.4), (-1.25, -0.3, -0.1)])
def test_rssac_learns_its_optimal_action_through_a_sync_vector_env(beta, low, high):
    from sb3_rsreinforce import RSSAC
    from sb3_rsreinforce.envs import GaussianChoiceEnv

    # A reward ~ N(a, (1 + a)^2): the mean's optimum is a = 1 (SAC's), the certainty equivalent's -1 - 1/beta: -0.5 at
    # beta -2, -0.2 at -1.25. Each window is its own a* +- 0.1, which holds neither the other beta's a* nor the untrained
    # policy's action (0.079 at seed 0, measured); learned at seed 0: -0.472 and -0.184. (At beta -5, a* -0.8, these
    # 1000 steps learn 0.209: strong aversion is not reached at this budget.)
    vector_env = gym.vector.SyncVectorEnv([lambda: GaussianChoiceEnv(horizon=1)] * 4, autoreset_mode=AutoresetMode.SAME_STEP)
    kwargs = {"gamma": 1.0, "learning_rate": 1e-3, "batch_size": 64, "learning_starts": 100, "gradient_steps": 4}
    kwargs |= {"policy_kwargs": {"net_arch": [32]}, "beta": beta}
    model = RSSAC("MlpPolicy", VecMonitor(GymnasiumVecEnv(vector_env)), seed=0, device="cpu", **kwargs)
    model.learn(1000)
    action, _ = model.predict(np.zeros((1, 1), dtype=np.float32), deterministic=True)
    assert low <= float(action[0, 0]) <= high
    assert low <= GaussianChoiceEnv(horizon=1).optimal_action(beta) <= high


def test_vec_frame_stack_stacks_its_observations_and_terminal_observations():
    from stable_baselines3.common.vec_env import VecFrameStack

    env = VecFrameStack(make_gymnasium_vec_env("CartPole-v1", 4, "vector_entry_point", seed=0), n_stack=2)
    first = env.reset()
    assert first.shape == (4, 8) and np.all(first[:, :4] == 0)  # the stack starts from zeros
    rng, checked = np.random.default_rng(0), 0
    previous = first
    for _ in range(100):
        obs, _, dones, infos = env.step(rng.integers(0, 2, 4))
        for i in range(4):
            if dones[i]:  # the terminal stack is the last two frames; the new stack starts from zeros again
                np.testing.assert_array_equal(infos[i]["terminal_observation"][:4], previous[i, 4:])
                assert np.all(obs[i, :4] == 0) and np.all(np.abs(obs[i, 4:]) <= 0.05)
                checked += 1
            else:
                np.testing.assert_array_equal(obs[i, :4], previous[i, 4:])
        previous = obs
    assert checked > 10


def test_make_vec_env_gets_the_native_vector_env_where_the_envs_are_plain_and_the_sync_one_otherwise(tmp_path):
    from stable_baselines3.common.env_util import make_vec_env
    from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

    from sb3_rsreinforce.common.vec_env import vec_env_from_env_fns

    native = make_vec_env("CartPole-v1", 4, seed=0, monitor_dir=str(tmp_path), vec_env_cls=vec_env_from_env_fns)
    assert isinstance(native, VecMonitor) and isinstance(native.venv.vector_env, CartPoleVectorEnv)
    native.reset()
    rng = np.random.default_rng(0)
    for _ in range(100):
        native.step(rng.integers(0, 2, 4))
    native.close()
    assert [path.name for path in tmp_path.iterdir()] == ["0.monitor.csv"]  # one VecMonitor file where 4 Monitors wrote
    assert len((tmp_path / "0.monitor.csv").read_text().splitlines()) > 2 + 10  # header lines, then the episodes
    clipped = make_vec_env(
        "CartPole-v1",
        2,
        wrapper_class=gym.wrappers.ClipReward,
        wrapper_kwargs={"max_reward": 0.5},
        vec_env_cls=vec_env_from_env_fns,
    )
    assert isinstance(clipped, GymnasiumVecEnv) and clipped.env_is_wrapped(gym.wrappers.ClipReward) == [True, True]
    clipped.reset()
    assert np.all(clipped.step(np.array([0, 1]))[1] == 0.5)  # each env keeps its own wrapper
    mountain_car = make_vec_env("MountainCar-v0", 2, vec_env_cls=vec_env_from_env_fns)  # no native vector env at all
    assert isinstance(mountain_car, GymnasiumVecEnv) and mountain_car.sub_envs is not None
    acrobot = make_vec_env("Acrobot-v1", 2, vec_env_cls=vec_env_from_env_fns)  # gymnasium has none: ours
    assert type(acrobot.venv.vector_env).__name__ == "AcrobotVectorEnv"


@pytest.mark.parametrize(("env_id", "parameters"), [("CartPole-v1", {"length": 1.5}), ("Acrobot-v1", {"LINK_MASS_1": 2.0})])
def test_a_physics_perturbation_around_the_monitor_reaches_the_native_vector_env(env_id, parameters):
    # As risk-eval's test envs are made: make_vec_env's wrapper_class (PhysicsPerturbation) around its Monitor.
    from functools import partial

    from stable_baselines3.common.env_util import make_vec_env

    from sb3_rsreinforce.common.vec_env import vec_env_from_env_fns
    from sb3_rsreinforce.envs.perturbation import PhysicsPerturbation, physics

    wrapper = partial(PhysicsPerturbation, **parameters)
    native = make_vec_env(env_id, 3, seed=0, wrapper_class=wrapper, vec_env_cls=vec_env_from_env_fns)
    vector_env = native.venv.vector_env
    assert type(vector_env).__name__ in ("CartPoleVectorEnv", "AcrobotVectorEnv")
    assert physics(vector_env, *parameters) == parameters  # and the derived ones follow:
    if env_id == "CartPole-v1":
        assert vector_env.polemass_length == pytest.approx(0.1 * 1.5) and vector_env.total_mass == pytest.approx(1.1)
    # From one state, a perturbed single env's step and the vector env's step agree.
    single = PhysicsPerturbation(gym.make(env_id), **parameters).unwrapped
    native.reset()
    state = np.array(vector_env.state, dtype=np.float64)
    single.state = state[:, 0].copy()
    expected = single.step(1)[0]
    assert np.allclose(native.step(np.array([1, 1, 1]))[0][0], expected, atol=1e-6)


@pytest.mark.slow
def test_the_zoo_trains_through_the_native_vector_env_with_vec_env_gymnasium(tmp_path):
    pytest.importorskip("rl_zoo3")
    from rl_zoo3.exp_manager import ExperimentManager

    from sb3_rsreinforce import zoo

    args = ["train", "--algo", "rsppo", "--env", "CartPole-v1", "-f", str(tmp_path), "--eval-freq", "-1"]
    zoo.main([*args, "--n-timesteps", "2000", "--vec-env", "gymnasium"])
    run = tmp_path / "rsppo" / "CartPole-v1_1"
    assert (run / "CartPole-v1.zip").is_file()
    assert sorted(path.name for path in run.glob("*.monitor.csv")) == ["0.monitor.csv"]  # the shipped entry's 8 envs: one file
    assert ExperimentManager.default_vec_env_cls is None  # rl_zoo3's hook is left as it was (DummyVecEnv next time)


@pytest.mark.slow  # over 1.4 CPU-s: kept out of the inner loop
def test_our_batched_acrobot_is_gymnasiums_acrobot_step_for_step():
    from sb3_rsreinforce.envs.acrobot_vector import AcrobotVectorEnv

    batched, single = AcrobotVectorEnv(16), gym.make("Acrobot-v1").unwrapped
    batched.reset(seed=0)
    single.reset(seed=0)
    rng, terminations, truncations = np.random.default_rng(0), 0, 0
    for step in range(700):
        if step == 350:  # perturbed physics too, set as on the single env
            batched.LINK_LENGTH_1 = single.LINK_LENGTH_1 = 1.5
            batched.LINK_MASS_2 = single.LINK_MASS_2 = 0.5
        states = batched.state.copy()
        swing = np.where(states[3] > 0, 2, 0)  # torque with the second joint's motion: it swings up and ends
        actions = np.where(np.arange(16) < 8, swing, rng.integers(0, 3, 16))  # half swing, half random (time limit)
        obs, rewards, terminated, truncated, infos = batched.step(actions)
        for i in range(16):
            single.state = states[:, i].copy()
            expected, reward, single_terminated, _, _ = single.step(int(actions[i]))
            done = terminated[i] or truncated[i]
            np.testing.assert_allclose(infos["final_obs"][i] if done else obs[i], expected, rtol=0, atol=1e-6)
            assert (reward, single_terminated) == (rewards[i], terminated[i])
            if done:
                assert np.all(np.abs(batched.state[:, i]) <= 0.1) and batched.steps[i] == 0  # a new episode
        terminations, truncations = terminations + int(terminated.sum()), truncations + int(truncated.sum())
    assert terminations > 20 and truncations >= 8  # both ends, the swings' and the time limit's
    first, _ = AcrobotVectorEnv(2, max_episode_steps=3).reset(seed=1)
    again, _ = AcrobotVectorEnv(2, max_episode_steps=3).reset(seed=1)
    other, _ = AcrobotVectorEnv(2, max_episode_steps=3).reset(seed=2)
    assert first.shape == (2, 6) and np.array_equal(first, again) and not np.array_equal(first, other)  # seeded


def test_our_batched_acrobot_truncates_at_its_limit_and_serves_sb3_through_gymnasium_vec_env():
    env = make_gymnasium_vec_env("Acrobot-v1", 8, "vector_entry_point", seed=0)
    assert type(env.venv.vector_env).__name__ == "AcrobotVectorEnv" and env.venv.vector_env.max_episode_steps == 500
    env.reset()
    lengths = []
    for _ in range(1100):  # a random policy rarely swings up: most episodes end at the 500-step limit
        _, rewards, dones, infos = env.step(np.zeros(8, dtype=np.int64))  # torque -1 throughout
        assert np.all((rewards == -1.0) | dones)
        for info in (info for info, done in zip(infos, dones, strict=True) if done):
            lengths.append(info["episode"]["l"])
            assert info["TimeLimit.truncated"] == (info["episode"]["l"] == 500)
    assert len(lengths) >= 8 and max(lengths) <= 500
    with pytest.raises(ValueError, match="MountainCar-v0 has no native vector env"):
        make_gymnasium_vec_env("MountainCar-v0", 2, "vector_entry_point")


def test_make_gymnasium_vec_env_rejects_a_bad_count_or_mode_in_one_line():
    with pytest.raises(ValueError, match=r"^n_envs must be a positive integer \(>= 1\), got 0$"):
        make_gymnasium_vec_env("CartPole-v1", n_envs=0)
    with pytest.raises(TypeError, match=r"^n_envs must be a positive integer, got 2.0"):
        make_gymnasium_vec_env("CartPole-v1", n_envs=2.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^vectorization_mode must be None, 'sync', 'async' or 'vector_entry_point'"):
        make_gymnasium_vec_env("CartPole-v1", vectorization_mode="native")
