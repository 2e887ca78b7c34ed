"""The study critic-divergence's probe: its numbers against the errors computed by hand on the same transitions, and
training's random state left as it was."""

import numpy as np
import pytest
import torch as th

from sb3_rsreinforce import RSDQN
from rsreinforce_experiments.studies import critic_divergence


def test_the_probe_measures_the_critics_errors_on_replayed_transitions_without_touching_trainings_random_state(
    monkeypatch,
):
    monkeypatch.setattr(critic_divergence, "PROBE_SAMPLES", 64)
    kwargs = {"learning_starts": 50, "batch_size": 16, "seed": 0, "device": "cpu", "policy_kwargs": {"net_arch": [16]}}
    model = RSDQN("MlpPolicy", "CartPole-v1", beta=-0.5, target_update_interval=20, **kwargs).learn(200)
    np.random.seed(7)
    before = np.random.get_state()[1].copy()
    numbers = critic_divergence.probe(model, np.random.default_rng(3))
    np.testing.assert_array_equal(np.random.get_state()[1], before)  # training's draws are untouched

    indices = np.random.default_rng(3).integers(0, model.replay_buffer.size(), size=64)  # the probe's transitions
    data = model.replay_buffer._get_samples(indices)  # one env: the env index is 0 whatever is drawn
    with th.no_grad():
        targets = data.rewards + (1 - data.dones) * model.gamma * model.q_net_target(data.next_observations).max(1)[0][:, None]
        q = th.gather(model.q_net(data.observations), 1, data.actions.long())
    u = (targets - q).double().numpy().ravel()
    assert numbers["step"] == 200
    np.testing.assert_allclose(numbers["u_quantiles"], np.quantile(u, critic_divergence.QUANTILES), atol=1e-3)
    assert numbers["max_beta_u"] == pytest.approx(-0.5 * u.min(), abs=1e-3)
    assert numbers["log_mean_exp_beta_u"] == pytest.approx(np.log(np.mean(np.exp(-0.5 * u))), abs=1e-4)
    weights = np.sort(np.abs(np.expm1(-0.5 * u)))
    assert numbers["top1_weight_share"] == pytest.approx(weights[-1] / weights.sum(), abs=1e-4)  # 1% of 64: one
    assert numbers["q_mean"] == pytest.approx(float(q.mean()), abs=1e-3)
    assert numbers["extremes"]["smallest"][0][0] == pytest.approx(u.min(), abs=1e-2)
    assert numbers["grad_norm"] > 0
