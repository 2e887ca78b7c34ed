"""choose_beta's pilots (what each member's beta multiplies) and the ``rsreinforce-zoo choose-beta`` command."""

import json

import numpy as np
import pytest
import torch as th
from stable_baselines3 import DQN, PPO, SAC, TD3

from sb3_rsreinforce import RSDDPG, RSDQN, RSPPO, RSSAC, RSReinforce
from sb3_rsreinforce.choose_beta import RolloutAdvantages, choose_beta, pilot_samples
from sb3_rsreinforce.common.risk import propose_betas


def test_an_on_policy_pilot_measures_the_gae_advantages_of_its_rollouts():
    model = RSPPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=64, n_epochs=1, beta=0.0, seed=0, device="cpu")
    recorder = RolloutAdvantages()
    model.learn(192, callback=recorder)
    quantity, samples = pilot_samples(model, recorder)
    assert quantity == "advantage" and samples.shape == (192,)  # three rollouts of 64, all kept (fewer than 10k)
    np.testing.assert_array_equal(samples[-64:], model.rollout_buffer.advantages.reshape(-1))  # the last one, as GAE left it
    assert not np.array_equal(samples[:64], samples[-64:])
    result = choose_beta(PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu"), 192)
    assert result["quantity"] == "advantage" and result["n_samples"] == 192 and result["pilot_steps"] == 192
    assert result == {"quantity": "advantage", "pilot_steps": 192, **propose_betas(samples)}  # RSPPO at beta 0 is PPO


def test_the_recorder_keeps_the_last_rollouts_that_make_the_sample_size(monkeypatch):
    import sb3_rsreinforce.choose_beta as module

    monkeypatch.setattr(module, "PILOT_SAMPLES", 100)
    recorder, seen = RolloutAdvantages(), []
    model = PPO("MlpPolicy", "CartPole-v1", n_steps=48, batch_size=48, n_epochs=1, seed=0, device="cpu")
    for _ in range(5):
        model.learn(48, callback=recorder, reset_num_timesteps=False)
        seen.append(model.rollout_buffer.advantages.reshape(-1).copy())
    assert [len(r) for r in recorder.rollouts] == [48] * 3  # 2 of them are 96 < 100 samples, 3 are enough
    for kept, last in zip(recorder.rollouts, seen[-3:], strict=True):
        np.testing.assert_array_equal(kept, last)


def test_a_reinforce_pilot_measures_its_episode_returns():
    model = RSReinforce("MlpPolicy", "CartPole-v1", beta=0.0, n_episodes=5, seed=0, device="cpu")
    result = choose_beta(model, 600)
    returns = np.array([info["r"] for info in model.ep_info_buffer])
    assert result["quantity"] == "return" and result["n_samples"] == len(returns) >= 10
    assert result["scale"] == pytest.approx(np.std(returns)) and result["largest"] == np.max(returns)
    assert all(p["beta"] < 0 for p in result["proposals"])


def test_an_off_policy_pilot_measures_the_td_errors_on_its_replay_buffer():
    model = RSDQN("MlpPolicy", "CartPole-v1", beta=0.0, learning_starts=100, seed=0, device="cpu")
    result = choose_beta(model, 400, targets=(0.5,), risk="seeking")
    assert result["quantity"] == "td_error" and result["n_samples"] == 400  # the whole buffer (fewer than 10k)
    assert result["proposals"][0]["beta"] == pytest.approx(float(f"{0.5 / result['scale']:.2g}"))
    assert result["proposals"][0]["beta"] > 0
    # at a zero Q-network and target network the TD errors are the rewards: +1 everywhere, no spread
    zero = RSDQN("MlpPolicy", "CartPole-v1", beta=0.0, learning_starts=10_000, seed=0, device="cpu")
    zero.learn(50)
    for network in (zero.q_net, zero.q_net_target):
        for parameter in network.parameters():
            parameter.data.zero_()
    quantity, errors = pilot_samples(zero)
    assert quantity == "td_error" and np.all(errors == 1.0) and errors.size == zero.replay_buffer.size() >= 50


def test_a_sac_pilot_measures_both_critics_td_errors_against_sacs_soft_target(monkeypatch):
    model = SAC("MlpPolicy", "Pendulum-v1", learning_starts=50, buffer_size=1000, seed=0, device="cpu")
    model.learn(100)
    quantity, errors = pilot_samples(model)
    assert quantity == "td_error" and errors.shape == (2 * model.replay_buffer.size(),)  # both critics
    # by hand at one transition: the soft target with the actor's next action, less each critic's value
    th.manual_seed(1)
    data = model.replay_buffer.sample(1)
    th.manual_seed(2)
    with th.no_grad():
        next_action, log_prob = model.actor.action_log_prob(data.next_observations)
        q1, q2 = (float(q) for q in model.critic_target(data.next_observations, next_action))
        soft = min(q1, q2) - float(th.exp(model.log_ent_coef)) * float(log_prob)
        target = float(data.rewards) + (1 - float(data.dones)) * model.gamma * soft
        expected = [target - float(q) for q in model.critic(data.observations, data.actions)]
    monkeypatch.setattr(model.replay_buffer, "sample", lambda n, env=None: data)
    th.manual_seed(2)  # the same next action
    np.testing.assert_allclose(pilot_samples(model)[1], expected, rtol=1e-6, atol=1e-6)
    monkeypatch.undo()
    with pytest.raises(ValueError, match="risk-neutral"):  # RSSAC is a SAC: its pilot runs at beta 0
        choose_beta(RSSAC("MlpPolicy", "Pendulum-v1", beta=-0.1, device="cpu"), 100)


def test_a_td3_pilot_measures_both_critics_td_errors_against_td3s_smoothed_target(monkeypatch):
    model = TD3("MlpPolicy", "Pendulum-v1", learning_starts=50, buffer_size=1000, seed=0, device="cpu")
    model.learn(100)
    quantity, errors = pilot_samples(model)
    assert quantity == "td_error" and errors.shape == (2 * model.replay_buffer.size(),)  # both critics
    th.manual_seed(1)
    data = model.replay_buffer.sample(1)
    th.manual_seed(2)
    with th.no_grad():  # by hand at one transition: the target actor's action plus TD3's clipped noise
        noise = data.actions.clone().normal_(0, model.target_policy_noise).clamp(-0.5, 0.5)
        next_action = (model.actor_target(data.next_observations) + noise).clamp(-1, 1)
        q1, q2 = (float(q) for q in model.critic_target(data.next_observations, next_action))
        target = float(data.rewards) + (1 - float(data.dones)) * model.gamma * min(q1, q2)
        expected = [target - float(q) for q in model.critic(data.observations, data.actions)]
    monkeypatch.setattr(model.replay_buffer, "sample", lambda n, env=None: data)
    th.manual_seed(2)  # the same noise
    np.testing.assert_allclose(pilot_samples(model)[1], expected, rtol=1e-6, atol=1e-6)


def test_an_rsddpg_pilot_measures_its_one_critics_td_errors_against_ddpgs_unsmoothed_target(monkeypatch):
    model = RSDDPG("MlpPolicy", "Pendulum-v1", learning_starts=50, buffer_size=1000, seed=0, device="cpu", beta=0.0)
    model.learn(100)
    quantity, errors = pilot_samples(model)
    assert quantity == "td_error" and errors.shape == (model.replay_buffer.size(),)  # one critic
    data = model.replay_buffer.sample(1)
    with th.no_grad():  # by hand: the target actor's own action, no noise
        [next_q] = model.critic_target(data.next_observations, model.actor_target(data.next_observations))
        [q] = model.critic(data.observations, data.actions)
        expected = float(data.rewards) + (1 - float(data.dones)) * model.gamma * float(next_q) - float(q)
    monkeypatch.setattr(model.replay_buffer, "sample", lambda n, env=None: data)
    np.testing.assert_allclose(pilot_samples(model)[1], [expected], rtol=1e-6, atol=1e-6)


def test_a_pilot_must_be_risk_neutral_and_of_a_known_family():
    with pytest.raises(ValueError, match=r"risk-neutral \(beta 0.*got beta=-0.01"):
        choose_beta(RSPPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=64, beta=-0.01, device="cpu"), 64)
    with pytest.raises(TypeError, match=r"pilot_samples takes RSReinforce, an on-policy actor-critic .* got DQN"):
        choose_beta(DQN("MlpPolicy", "CartPole-v1", learning_starts=10, device="cpu"), 20)  # DQN's is RSDQN at beta 0
    with pytest.raises(ValueError, match="has not collected a rollout"):
        pilot_samples(PPO("MlpPolicy", "CartPole-v1", device="cpu"))
    with pytest.raises(ValueError, match="targets must be positive"):  # before any pilot step
        choose_beta(PPO("MlpPolicy", "CartPole-v1", device="cpu"), 10**9, targets=(-1.0,))


@pytest.mark.slow
def test_choose_beta_command_runs_the_shipped_entry_at_beta_zero_and_writes_its_proposals(tmp_path, capsys, monkeypatch):
    pytest.importorskip("rl_zoo3")
    from sb3_rsreinforce import zoo

    monkeypatch.chdir(tmp_path)
    zoo.main(["choose-beta", "--algo", "rsppo", "--env", "CartPole-v1", "--pilot-steps", "256", "--targets", "0.2", "1"])
    assert "train with -params beta:" in capsys.readouterr().out
    assert [p["target"] for p in json.loads((tmp_path / "choose_beta.json").read_text())["proposals"]] == [0.2, 1.0]
    output = tmp_path / "out" / "beta.json"
    zoo.main(["choose-beta", "--algo", "rsppo", "--env", "CartPole-v1", "--pilot-steps", "512", "-o", str(output)])
    printed = capsys.readouterr().out
    document = json.loads(output.read_text())
    assert document["algo"] == "rsppo" and document["quantity"] == "advantage" and document["pilot_steps"] == 512
    assert document["n_samples"] == 512  # the shipped entry: 8 envs x 32 steps per rollout, two rollouts
    assert [p["target"] for p in document["proposals"]] == [0.1, 0.3, 1.0]
    assert [p["beta"] for p in document["proposals"]] == [-float(f"{t / document['scale']:.2g}") for t in (0.1, 0.3, 1.0)]
    assert f"| 0.1 | {document['proposals'][0]['beta']:g} |" in printed


@pytest.mark.slow  # over 1.4 CPU-s: kept out of the inner loop
def test_choose_beta_command_rejects_bad_input_in_one_line(tmp_path, capsys):
    pytest.importorskip("rl_zoo3")
    from sb3_rsreinforce import zoo

    with pytest.raises(SystemExit) as exit_info:
        zoo.main(["choose-beta", "--algo", "rsppo", "--env", "CartPole-v1", "--targets", "0"])
    assert exit_info.value.code == 2 and "--targets must be positive" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        zoo.main(["choose-beta", "--algo", "rsa2c", "--env", "Pendulum-v1"])
    assert exit_info.value.code == 2 and "invalid choice: 'rsa2c'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        zoo.main(["choose-beta", "--algo", "rsppo", "--env", "CartPol-v1"])
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert exit_info.value.code == 2
    expected = "--env CartPol-v1: no such env in gymnasium's registry; did you mean CartPole-v1?"
    assert last == f"rsreinforce-zoo choose-beta: error: {expected}"
    with pytest.raises(SystemExit) as exit_info:
        zoo.main(["choose-beta", "--algo", "rsdqn", "--env", "highway-fast-v0", "--gym-packages", "no_such_envs"])
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert exit_info.value.code == 2 and "error: --gym-packages: cannot import no_such_envs" in last


def test_the_largest_exponent_is_printed_to_two_significant_figures():
    from sb3_rsreinforce.choose_beta import two_figures

    assert [two_figures(x) for x in (0.927, 2.81, 9.27, 3.0, 10.4, 0.0123)] == ["0.93", "2.8", "9.3", "3.0", "10", "0.012"]


def test_help_is_plain_text_and_algo_defaults_to_trains(capsys):
    pytest.importorskip("rl_zoo3")
    from sb3_rsreinforce.choose_beta import parse_args

    with pytest.raises(SystemExit) as info:
        parse_args(["--help"])
    out = capsys.readouterr().out
    assert info.value.code == 0 and "rsreinforce-zoo choose-beta --algo rsppo --env LunarLander-v3" in out
    assert "``" not in out and ":func:" not in out
    assert parse_args(["--env", "CartPole-v1"]).algo == "rsreinforce"  # train's default --algo


@pytest.mark.parametrize("member", ["RSQRDQN", pytest.param("RSTQC", marks=pytest.mark.slow)])
def test_a_quantile_critics_pilot_measures_the_quantiles_spread(member):
    import sb3_rsreinforce
    from sb3_rsreinforce.choose_beta import choose_beta, pilot_samples

    cls = getattr(sb3_rsreinforce, member)
    env = "CartPole-v1" if member == "RSQRDQN" else "Pendulum-v1"
    kwargs = {"policy_kwargs": {"net_arch": [16], "n_quantiles": 4}, "learning_starts": 50, "batch_size": 16, "seed": 0}
    result = choose_beta(cls("MlpPolicy", env, beta=0.0, **kwargs), 120)
    assert result["quantity"] == "return_spread" and result["scale"] > 0
    model = cls("MlpPolicy", env, beta=0.0, **kwargs).learn(120)
    quantity, spreads = pilot_samples(model)
    per_pair = spreads.reshape(-1, 4 if member == "RSQRDQN" else 8)  # 4 quantiles, or 2 critics x 4 pooled
    assert quantity == "return_spread" and np.allclose(per_pair.sum(axis=1), 0, atol=1e-5)  # deviations from the mean
    with pytest.raises(ValueError, match="risk-neutral"):
        pilot_samples(cls("MlpPolicy", env, beta=-0.1, **kwargs))
