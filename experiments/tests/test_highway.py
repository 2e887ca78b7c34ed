"""Benchmark 5's study (highway-fast-v0): its runs, the DQN arm's settings, and its summary of hand-made records."""

import argparse
import json

import pytest
import yaml

from rsreinforce_experiments.studies import highway
from rsreinforce_experiments.studies.highway import EVAL_EPISODES, HighwayRun


def arguments(**overrides):
    values = {"algos": ["dqn", "rsdqn"], "rsdqn_betas": [-0.1, -1.0], "rsdqn_critic": "preconditioned", "seeds": 2,
              "first_seed": 0, "timesteps": None} | overrides  # fmt: skip
    return argparse.Namespace(**values)


def test_runs_go_seed_by_seed_over_every_arm_and_reject_beta_zero():
    runs = highway.runs(arguments())
    assert [(r.arm, r.seed) for r in runs] == [
        ("dqn", 0), ("rsdqn_beta-0.1_preconditioned", 0), ("rsdqn_beta-1_preconditioned", 0),
        ("dqn", 1), ("rsdqn_beta-0.1_preconditioned", 1), ("rsdqn_beta-1_preconditioned", 1),
    ]  # fmt: skip
    assert runs[0].name == "dqn__seed0" and HighwayRun("rsdqn", -0.1, 0).arm == "rsdqn_beta-0.1"
    with pytest.raises(ValueError, match="--rsdqn-betas: beta 0 is the parent's arm"):
        highway.runs(arguments(rsdqn_betas=[0.0]))


def test_the_dqn_arm_takes_the_shipped_entry_less_rsdqns_own_keys(tmp_path, monkeypatch):
    entry = highway.shipped_entry()
    written = yaml.safe_load(highway.dqn_config(tmp_path).read_text())[highway.ENV]
    assert written == {key: value for key, value in entry.items() if key != "beta"}  # the entry's only RSDQN key
    # highway-env's documented SB3 settings for highway-fast-v0
    assert (written["learning_rate"], written["buffer_size"], written["learning_starts"], written["batch_size"]) == (
        5e-4, 15000, 200, 32
    )  # fmt: skip
    assert (written["gamma"], written["target_update_interval"], float(written["n_timesteps"])) == (0.8, 50, 2e4)
    # every RSDQN-only parameter is left out, whichever the entry names
    monkeypatch.setattr(
        highway, "shipped_entry", lambda: {**entry, "critic_options": {"precondition": True}, "double_q": True}
    )
    assert yaml.safe_load(highway.dqn_config(tmp_path).read_text())[highway.ENV] == written


def evaluation(collisions: int, speed: float, returns: list[float] | None = None) -> dict:
    crashed = "C" * collisions + "-" * (EVAL_EPISODES - collisions)
    values = returns if returns is not None else [5.0] * collisions + [20.0] * (EVAL_EPISODES - collisions)
    high = [(speed - 20) / 10] * EVAL_EPISODES
    return {"returns": values, "lengths": [30] * EVAL_EPISODES, "crashed": crashed, "speed": [speed] * EVAL_EPISODES,
            "high_speed": high}  # fmt: skip


def record(algo, beta, seed, collisions, speed):
    run = HighwayRun(algo, beta, seed, "linex" if algo == "dqn" else "preconditioned")
    evaluations = {"sampled": evaluation(collisions, speed), "deterministic": evaluation(collisions // 2, speed)}
    evaluations["density1.5"] = evaluation(collisions + 10, speed - 1)
    evaluations["density2"] = evaluation(collisions + 20, speed - 2)
    return {"spec": run.__dict__ | {}, "timesteps": 100, "train_seconds": 360.0, "eval_seconds": 36.0,
            "evaluations": evaluations}  # fmt: skip


def test_the_summary_gives_each_arms_collisions_speed_and_returns_as_iqms_over_seeds(tmp_path, capsys):
    records = [record("dqn", None, 0, 40, 28.0), record("dqn", None, 1, 20, 26.0), record("rsdqn", -1.0, 0, 10, 22.0)]
    assert all(HighwayRun(**r["spec"]).is_complete(r) for r in records)
    document = highway.write_outputs(records, tmp_path)
    dqn, rsdqn = document["arms"]["dqn"], document["arms"]["rsdqn_beta-1_preconditioned"]
    assert list(document["arms"]) == ["dqn", "rsdqn_beta-1_preconditioned"] and document["partial"] is True
    assert (dqn["seeds"], rsdqn["seeds"], rsdqn["beta"], rsdqn["critic"]) == (2, 1, -1.0, "preconditioned")
    assert dqn["critic"] is None  # DQN has no LinEx critic, whatever its spec's default
    assert dqn["collision_rate"]["iqm"] == pytest.approx(0.3) and dqn["speed"]["iqm"] == pytest.approx(27.0)
    assert dqn["high_speed"]["iqm"] == pytest.approx(0.7)
    # seed 0: 40 x 5 + 60 x 20 = 1400 over 100; seed 1: 100 + 1600 = 17; CVaR_0.1 of both: 5
    assert dqn["mean"]["iqm"] == pytest.approx((14.0 + 17.0) / 2) and dqn["cvar"]["iqm"] == pytest.approx(5.0)
    assert dqn["deterministic"]["collision_rate"]["iqm"] == pytest.approx(0.15)
    assert dqn["density_sweep"]["1"]["collision_rate"] == dqn["deterministic"]["collision_rate"]  # the training density
    assert dqn["density_sweep"]["2"]["collision_rate"]["iqm"] == pytest.approx(0.5)
    assert dqn["density_sweep"]["1.5"]["speed"]["iqm"] == pytest.approx(26.0)
    assert (dqn["train_hours"], dqn["eval_hours"]) == (0.2, 0.02)
    assert json.loads((tmp_path / "summary.json").read_text()) == document
    markdown = (tmp_path / "summary.md").read_text()
    assert markdown.startswith("**Partial results**") and markdown == capsys.readouterr().out
    assert "[0.20,\u00a00.40]" in markdown  # an interval does not wrap inside its cell
    markdown = markdown.replace("\u00a0", " ")
    assert "| dqn | 2 | 0.30 [0.20, 0.40] | 27.00 [26.00, 28.00] | 0.70 [0.60, 0.80] | 15.50 [14.00, 17.00]" in markdown
    assert "| rsdqn_beta-1_preconditioned | 0.05 [0.05, 0.05] | 22.00 [22.00, 22.00] | 0.20 [0.20, 0.20] | 21.00" in markdown
    assert "CPU-hours: 0.33 (training and evaluation)." in markdown
    for figure in ("frontier.png", "density_sweep.png"):
        assert (tmp_path / figure).stat().st_size > 10_000


def test_an_unfinished_evaluation_is_not_a_finished_run_and_a_diverged_arm_is_reported():
    finished = record("dqn", None, 0, 40, 28.0)
    short = finished | {"evaluations": {**finished["evaluations"], "density2": evaluation(0, 25.0) | {"crashed": "-"}}}
    assert HighwayRun("dqn", None, 0).is_complete(finished) and not HighwayRun("dqn", None, 0).is_complete(short)
    failed = {"spec": HighwayRun("rsdqn", -1.0, 0, "linex").__dict__ | {}, "timesteps": 100, "train_seconds": 18.0,
              "diverged": {"error": "overflow", "steps_before": 812}}  # fmt: skip
    summary = highway.summarise([finished, failed])
    assert summary["rsdqn_beta-1"]["steps_before_divergence"] == [812] and "mean" not in summary["rsdqn_beta-1"]
    assert "| rsdqn_beta-1 | 1 (1 diverged) | diverged in training |" in highway.table(summary, partial=True)
