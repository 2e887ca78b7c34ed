"""The gradient-flow study: its differentiable value is the grid DP's, its gradient the finite difference's, and a
short flow written and summarised end to end."""

import json

import numpy as np
import pytest
import torch as th

from rsreinforce_experiments import cli
from rsreinforce_experiments.studies import gradient_flow
from rsreinforce_experiments.studies.risky_layouts import grid, layout_betas
from sb3_rsreinforce.envs import grid_dp


def start_value(logits: th.Tensor, env, beta: float) -> th.Tensor:
    weighted, terminal = gradient_flow.weighted_model(env, beta)
    return th.log(gradient_flow.exponential_utility(logits, weighted, terminal, env.max_steps)) / beta


@pytest.mark.parametrize("horizon", [3, 40])
def test_the_differentiable_value_is_the_grid_dps_for_a_stochastic_policy(horizon):
    env = grid(35)
    env.max_steps = horizon
    beta = layout_betas(35)["below"]
    logits = th.as_tensor(np.random.default_rng(0).normal(size=(env.n_cells, 4)))
    values = start_value(logits, env, beta).numpy()
    expected = grid_dp.policy_value(env, th.softmax(logits, dim=1).numpy(), beta, horizon)
    np.testing.assert_allclose(values, expected, rtol=0, atol=1e-10)
    assert values[env.start] < -1  # at least one step's reward, and not the terminal cells' 0


def test_its_gradient_is_the_finite_difference():
    env, beta = grid(36), -0.2632
    logits = th.as_tensor(np.random.default_rng(1).normal(size=(env.n_cells, 4))).requires_grad_(True)
    start_value(logits, env, beta)[env.start].backward()
    assert logits.grad is not None
    for cell, action in [(env.start, 1), (env.start + 1, 0), (3, 2)]:
        shifted = [logits.detach().clone() for _ in range(2)]
        shifted[0][cell, action] += 1e-6
        shifted[1][cell, action] -= 1e-6
        difference = (start_value(shifted[0], env, beta) - start_value(shifted[1], env, beta))[env.start] / 2e-6
        assert logits.grad[cell, action].item() == pytest.approx(difference.item(), rel=1e-5, abs=1e-9)


def test_the_first_step_from_which_the_route_stays_on_a_lane():
    record = {"checkpoints": [{"step": s, "lane": lane} for s, lane in [(10, None), (25, 0), (50, -1), (100, 0), (200, -1)]]}
    assert gradient_flow.first_step(record, -1) == 200 and gradient_flow.first_step(record, 0) is None


def test_a_short_flow_end_to_end(tmp_path, capsys):
    # 300 steps at Adam's 0.05: below layout 35's switch the flow is on the short route by then and not yet beyond it
    cli.main(["gradient-flow", "--layouts", "35", "--learning-rates", "0.05", "--steps", "300", "--out", str(tmp_path)])
    summary = json.loads((tmp_path / "summary.json").read_text())
    rows = {row["side"]: row for row in summary["runs"]}
    assert rows["below"]["lanes"][-1] == 0 and rows["below"]["dp_lane"] == -1 and rows["below"]["on_dp_route_from"] is None
    assert rows["below"]["final_certainty_equivalent"] < rows["below"]["reference"] + 0.5 < rows["below"]["optimum"]
    assert rows["above"]["on_dp_route_from"] == 10 and rows["above"]["final_lane"] == 0
    assert (tmp_path / "gradient_flow.png").stat().st_size > 10_000
    assert "| 35 | -0.2689 (below) | 0.05 | 0 | -1 | 10 | - |" in (tmp_path / "summary.md").read_text()
    with pytest.raises(SystemExit):
        cli.main(["gradient-flow", "--layouts", "0", "--out", str(tmp_path)])
    assert "layout 0 has no switch" in capsys.readouterr().err


def test_an_entropy_bonus_trades_the_criterion_for_spread():
    beta = layout_betas(35)["below"]
    plain, bonus = (gradient_flow.follow(gradient_flow.FlowRun(35, "below", beta, 0.05, 50, w)) for w in (0.0, 1.0))
    assert bonus["checkpoints"][-1]["certainty_equivalent"] < plain["checkpoints"][-1]["certainty_equivalent"]
    assert gradient_flow.FlowRun(35, "below", beta, 0.05, 50, 1.0).name.endswith("__50steps__entropy1")
