"""Benchmark 2a's command: runs written and resumed, the summary recomputed from the run files, the DP's switch."""

import json

import numpy as np
import pytest

from sb3_rsreinforce.envs import SlipperyGridEnv, grid_dp
from rsreinforce_experiments import cli
from rsreinforce_experiments.studies import risky_path


@pytest.mark.slow  # a sweep with its figures, about 5 CPU-seconds
def test_a_tiny_sweep_writes_its_outputs_and_resumes(tmp_path, capsys):
    runs = risky_path.build_runs(["raw", "centred"], [0.0, -0.3], seeds=2)
    assert [(run.arm, run.beta) for run in runs[::2]] == [("raw", 0.0), ("raw", -0.3), ("centred", -0.3)]  # centred = raw at 0
    command = ["risky-path", "--seeds", "2", "--betas", "-0.3", "--arms", "raw"]
    cli.main([*command, "--timesteps", "1500", "--workers", "1", "--out", str(tmp_path)])
    assert "0 of 2 runs already finished" in capsys.readouterr().out
    records = [json.loads(path.read_text()) for path in sorted((tmp_path / "runs" / "risky_path").glob("*.json"))]
    assert len(records) == 2
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["switch_beta"] == pytest.approx(-0.1316, abs=2e-4)  # a regression pin of grid_dp's own output
    group = summary["groups"]["raw (beta = -0.3)"]
    mine = [r for r in records if r["spec"]["arm"] == "raw" and r["spec"]["beta"] == -0.3]
    assert group["seeds"] == 2 and group["dp_route"] == "safe" and sum(group["routes"].values()) == 2
    assert group["matches_dp"] == sum(r["route"] == "safe" for r in mine)
    # two seeds: the IQM trims nothing
    assert group["regret"]["iqm"] == pytest.approx(np.mean([r["dp_ce"] - r["exact_ce"] for r in mine]))
    assert group["hazard_rate"]["iqm"] == pytest.approx(np.mean([r["hazard_rate"] for r in mine]))
    for record in records:
        assert len(record["returns"]) == risky_path.EVAL_EPISODES
        assert record["dp_ce"] >= record["exact_ce"] - 1e-9  # nothing beats the optimum
        returns = np.array(record["returns"])
        assert record["cvar"] == pytest.approx(np.sort(returns)[: int(0.1 * len(returns))].mean())
        assert 0 < record["hazard_rate"] < 1 and (returns <= -16).mean() >= record["hazard_rate"] - 1e-12
    assert (tmp_path / "risky_path.png").stat().st_size > 0 and "(safe) |" in (tmp_path / "summary.md").read_text()
    cli.main([*command, "--timesteps", "1500", "--workers", "1", "--out", str(tmp_path)])
    assert "2 of 2 runs already finished" in capsys.readouterr().out


def test_a_budget_below_one_step_is_a_usage_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["risky-path", "--timesteps", "0", "--out", str(tmp_path)])
    assert info.value.code == 2 and "--timesteps must be >= 1, got 0" in capsys.readouterr().err


def test_the_exact_value_of_a_trained_policy_is_its_truncated_certainty_equivalent():
    env = SlipperyGridEnv(**risky_path.ENV_KWARGS)
    _, safe = grid_dp.solve(env, -0.3)
    value = grid_dp.policy_value(env, safe, -0.3, horizon=env.max_steps)[env.start]
    assert value == pytest.approx(grid_dp.solve(env, -0.3)[0][env.start], abs=1e-6)  # 6 steps: 30 cut almost nothing


@pytest.mark.parametrize(
    ("arm", "tilted", "minibatch"), [("rsppo", False, False), ("rsppo_tilt", True, False), ("rsppo_minibatch", False, True)]
)
def test_the_rsppo_arms_build_rsppo_at_gamma_one_with_their_options(arm, tilted, minibatch):
    from sb3_rsreinforce import RSPPO

    model = RSPPO("MlpPolicy", SlipperyGridEnv(), device="cpu", **risky_path.PathRun(arm, -0.3, 0).kwargs())
    assert (model.beta, model.gamma, model.tilting_weight, model.minibatch_rescaling) == (-0.3, 1.0, tilted, minibatch)
    # at beta 0 both options change nothing (the tilting weight is 1, and PPO.train runs): rsppo's runs again
    expected = [0.0, -0.3] if arm == "rsppo" else [-0.3]
    assert [run.beta for run in risky_path.build_runs([arm], [0.0, -0.3], seeds=1)] == expected


def test_the_raw_arm_keeps_the_papers_weights_and_centred_is_the_librarys_default():
    raw, centred = (risky_path.arm_model(arm, -0.3, 0, SlipperyGridEnv()) for arm in ("raw", "centred"))
    assert raw.baseline is None and centred.baseline == -0.3  # the default "beta": w - beta
    assert risky_path.arm_kwargs("raw", -0.3) == {"beta": -0.3, "baseline": None}
