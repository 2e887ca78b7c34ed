"""Benchmark 3's study (windy LunarLander): its runs, and its summary of hand-made records."""

import argparse
import json
import math

import numpy as np
import pytest

from rsreinforce_experiments import zoo_runs
from rsreinforce_experiments.statistics import verdict
from rsreinforce_experiments.studies import lunar_wind
from rsreinforce_experiments.studies.lunar_wind import EVAL_EPISODES, LunarRun


def arguments(**overrides):
    values = {"algos": ["ppo", "rsppo"], "rsppo_betas": [-0.01, -0.1], "rsdqn_betas": [-0.1], "rsqrdqn_betas": [-0.081],
              "seeds": 2, "first_seed": 0, "timesteps": None, "rsdqn_critics": ["linex"]} | overrides  # fmt: skip
    return argparse.Namespace(**values)


def test_runs_go_seed_by_seed_over_every_arm_and_reject_beta_zero():
    runs = lunar_wind.runs(arguments())
    assert [(r.algo, r.beta, r.seed) for r in runs] == [
        ("ppo", None, 0), ("rsppo", -0.01, 0), ("rsppo", -0.1, 0), ("ppo", None, 1), ("rsppo", -0.01, 1), ("rsppo", -0.1, 1),
    ]  # fmt: skip
    assert runs[1].arm == "rsppo_beta-0.01" and runs[1].name == "rsppo_beta-0.01__seed0"
    with pytest.raises(ValueError, match="--rsdqn-betas: beta 0 is the parent's arm"):
        lunar_wind.runs(arguments(algos=["rsdqn"], rsdqn_betas=[0.0]))
    both = lunar_wind.runs(arguments(algos=["dqn", "rsdqn"], seeds=1, rsdqn_critics=["linex", "preconditioned"]))
    assert [r.arm for r in both] == ["dqn", "rsdqn_beta-0.1", "rsdqn_beta-0.1_preconditioned"]
    assert both[2].name == "rsdqn_beta-0.1_preconditioned__seed0" and both[1].name == "rsdqn_beta-0.1__seed0"
    assert lunar_wind.RSDQN_CRITICS[both[2].critic] == ("critic_options:dict(precondition=True, proximal_weight=1.0)",)


def test_the_quantile_arms_train_with_the_studys_quantiles_and_rsqrdqns_parent_is_qrdqn(tmp_path, monkeypatch):
    quantile = lunar_wind.runs(arguments(algos=["dqn", "qrdqn", "rsqrdqn"], seeds=1))
    assert [(r.arm, r.n_quantiles) for r in quantile] == [("dqn", None), ("qrdqn", 50), ("rsqrdqn_beta-0.081", 50)]
    assert quantile[2].name == "rsqrdqn_beta-0.081__seed0" and lunar_wind.PARENTS["rsqrdqn"] == "qrdqn"
    with pytest.raises(ValueError, match="--rsqrdqn-betas: beta 0 is the parent's arm"):
        lunar_wind.runs(arguments(algos=["rsqrdqn"], rsqrdqn_betas=[0.0]))
    # A record written before the field existed reads back as the same run (the runner resumes it).
    assert LunarRun(**{"algo": "dqn", "beta": None, "seed": 0, "timesteps": None}) == quantile[0]
    calls = []
    monkeypatch.setattr(lunar_wind, "zoo_train", lambda *args, **kwargs: calls.append(tuple(args[5])))
    monkeypatch.setattr(lunar_wind, "evaluate", lambda *args, **kwargs: evaluation(0, 0))
    quantile[2].train(tmp_path)
    quantile[0].train(tmp_path)
    assert calls == [
        (lunar_wind.WRAPPER, "beta:-0.081", "policy_kwargs:dict(net_arch=[256, 256], n_quantiles=50)"),
        (lunar_wind.WRAPPER,),
    ]


def evaluation(crashes: int, landings: int, returns: list[float] | None = None) -> dict:
    hovers = EVAL_EPISODES - crashes - landings
    outcomes = "C" * crashes + "L" * landings + "T" * hovers
    values = returns if returns is not None else [-100.0] * crashes + [200.0] * landings + [50.0] * hovers
    return {"returns": values, "lengths": [1000] * EVAL_EPISODES, "outcomes": outcomes}


def record(algo, beta, seed, crashes, landings):
    run = LunarRun(algo, beta, seed)
    evaluations = {"sampled": evaluation(crashes, landings), "deterministic": evaluation(crashes // 2, landings)}
    for wind in (0, 5, 10, 20):
        evaluations[f"wind{wind}"] = evaluation(wind, 0)  # the crash rate is wind / 100
    return {"spec": run.__dict__ | {}, "timesteps": 100, "train_seconds": 36.0, "eval_seconds": 1.0,
            "evaluations": evaluations}  # fmt: skip


def test_the_summary_gives_each_arms_rates_and_returns_as_iqms_over_seeds(tmp_path, capsys):
    records = [record("ppo", None, 0, 40, 10), record("ppo", None, 1, 20, 30), record("rsppo", -0.01, 0, 10, 10)]
    assert all(LunarRun(**r["spec"]).is_complete(r) for r in records)
    document = lunar_wind.write_outputs(records, tmp_path)
    ppo, rsppo = document["arms"]["ppo"], document["arms"]["rsppo_beta-0.01"]
    assert list(document["arms"]) == ["ppo", "rsppo_beta-0.01"] and document["partial"] is True
    assert ppo["seeds"] == 2 and rsppo["seeds"] == 1 and rsppo["beta"] == -0.01
    assert ppo["crash_rate"]["iqm"] == pytest.approx(0.3) and ppo["landing_rate"]["iqm"] == pytest.approx(0.2)
    assert ppo["hover_rate"]["iqm"] == pytest.approx(0.5)
    # seed 0: 40 x -100 + 10 x 200 + 50 x 50 = 500 over 100; seed 1: -2000 + 6000 + 2500 = 65; CVaR_0.1: -100 both
    assert ppo["mean"]["iqm"] == pytest.approx((5.0 + 65.0) / 2) and ppo["cvar"]["iqm"] == pytest.approx(-100.0)
    assert ppo["deterministic"]["crash_rate"]["iqm"] == pytest.approx(0.15)
    assert ppo["wind_sweep"] == {
        "0": pytest.approx({"iqm": 0.0, "ci_low": 0.0, "ci_high": 0.0}),
        "5": pytest.approx({"iqm": 0.05, "ci_low": 0.05, "ci_high": 0.05}),
        "10": pytest.approx({"iqm": 0.1, "ci_low": 0.1, "ci_high": 0.1}),
        "15": ppo["deterministic"]["crash_rate"],  # the training wind: the deterministic evaluation itself
        "20": pytest.approx({"iqm": 0.2, "ci_low": 0.2, "ci_high": 0.2}),
    }
    # A wind cell's other episodes hover: 1 - wind / 100.
    assert ppo["wind_sweep_hover_rate"]["20"] == pytest.approx({"iqm": 0.8, "ci_low": 0.8, "ci_high": 0.8})
    assert (
        ppo["wind_sweep_hover_rate"]["15"]
        == ppo["deterministic"]["hover_rate"]
        == pytest.approx({"iqm": 0.65, "ci_low": 0.6, "ci_high": 0.7})
    )
    assert ppo["train_hours"] == 0.02
    assert json.loads((tmp_path / "summary.json").read_text()) == document
    markdown = (tmp_path / "summary.md").read_text()
    assert markdown.startswith("**Partial results**") and markdown == capsys.readouterr().out
    assert "[0.20,\u00a00.40]" in markdown  # an interval does not wrap inside its cell
    markdown = markdown.replace("\u00a0", " ")
    assert "| ppo | 2 | 0.30 [0.20, 0.40] | 0.20 [0.10, 0.30] | 0.50 [0.50, 0.50] | 35.0 [5.0, 65.0] | -100.0" in markdown
    assert "Hover rate (truncated at 1000 steps) on the wind sweep (deterministic actions):" in markdown
    assert (
        "| rsppo_beta-0.01 | 1.00 [1.00, 1.00] | 0.95 [0.95, 0.95] | 0.90 [0.90, 0.90] | 0.85 [0.85, 0.85] | 0.80" in markdown
    )
    for figure in ("frontier.png", "wind_sweep.png"):
        assert (tmp_path / figure).stat().st_size > 10_000


def test_each_member_arms_criterion_is_given_beside_its_parents_at_the_same_beta(tmp_path):
    records = [record("ppo", None, 0, 40, 10), record("ppo", None, 1, 20, 30), record("rsppo", -0.01, 0, 10, 10)]
    alone = lunar_wind.summarise(records)["rsppo_beta-0.01"]["beside_the_parent"]
    assert alone["sampled"]["verdict"] == "higher, one seed"  # a single seed's interval is a point: it separates nothing
    records.append(record("rsppo", -0.01, 1, 10, 10))  # two equal seeds: the interval is still that point
    document = lunar_wind.write_outputs(records, tmp_path)
    assert "beside_the_parent" not in document["arms"]["ppo"]  # the parent has no beta of its own
    cells = document["arms"]["rsppo_beta-0.01"]["beside_the_parent"]
    assert (cells["beta"], cells["parent"]) == (-0.01, "ppo")

    def by_hand(crashes: int, landings: int) -> float:  # (1/beta) log mean exp(beta R): -100, 200, else 50
        hovers = 100 - crashes - landings
        return math.log((crashes * math.exp(1.0) + landings * math.exp(-2.0) + hovers * math.exp(-0.5)) / 100) / -0.01

    own, parent = by_hand(10, 10), (by_hand(40, 10) + by_hand(20, 30)) / 2  # the IQM of two seeds is their mean
    assert cells["sampled"]["own"]["iqm"] == pytest.approx(own) and cells["sampled"]["parent"]["iqm"] == pytest.approx(parent)
    assert cells["deterministic"]["own"]["iqm"] == pytest.approx(by_hand(5, 10))  # half the crashes (record())
    # own 26.1; the parent's seeds -33.9 and 11.9, so its interval [-33.9, 11.9] lies below rsppo's two
    assert cells["sampled"]["parent"]["ci_high"] == pytest.approx(by_hand(20, 30)) and cells["sampled"]["verdict"] == "above"
    interval = {"iqm": 0.0, "ci_low": -1.0, "ci_high": 1.0}
    assert [verdict(a, interval) for a in ({"iqm": 0.5, "ci_low": -0.5, "ci_high": 2.0}, {"iqm": -3.0, "ci_low": -4.0,
            "ci_high": -2.0}, {"iqm": -0.5, "ci_low": -1.5, "ci_high": 0.5})] == ["higher, overlapping", "below",
            "lower, overlapping"]  # fmt: skip
    markdown = (tmp_path / "summary.md").read_text().replace("\u00a0", " ")
    assert "Each member arm's criterion beside its parent's" in markdown
    assert f"| rsppo_beta-0.01 | -0.01 | ppo | {own:.1f} [{own:.1f}, {own:.1f}] | {parent:.1f} [" in markdown


def test_the_frontier_is_risk_evals_own_with_crashes_as_failures():
    from sb3_rsreinforce.risk_eval import frontier_points

    records = [record("ppo", None, 0, 40, 10), record("ppo", None, 1, 20, 30), record("rsppo", -0.01, 0, 10, 10)]
    points = frontier_points(lunar_wind.frontier_results(records), 0.1, failure_info="crashed")
    assert [(p["label"], p["seeds"]) for p in points] == [("ppo", 2), ("rsppo, beta=-0.01", 1)]
    assert points[0]["failure_rate"]["iqm"] == pytest.approx(0.3) and points[1]["failure_rate"]["iqm"] == pytest.approx(0.1)
    assert points[0]["mean"]["iqm"] == pytest.approx(35.0)
    assert np.isclose(points[1]["cvar"]["iqm"], -100.0)
    # the same beta with the preconditioned critic is a point of its own
    both = [record("rsdqn", -0.081, 0, 40, 10), record("rsdqn", -0.081, 0, 10, 10)]
    both[1]["spec"] = LunarRun("rsdqn", -0.081, 0, critic="preconditioned").__dict__ | {}
    labels = [p["label"] for p in frontier_points(lunar_wind.frontier_results(both), 0.1, failure_info="crashed")]
    assert labels == ["rsdqn, beta=-0.081", "rsdqn (preconditioned), beta=-0.081"]


def test_an_unfinished_evaluation_is_not_a_finished_run():
    finished = record("ppo", None, 0, 40, 10)
    short = finished | {"evaluations": {**finished["evaluations"], "wind5": evaluation(0, 0) | {"outcomes": "T" * 99}}}
    assert LunarRun("ppo", None, 0).is_complete(finished) and not LunarRun("ppo", None, 0).is_complete(short)
    missing = finished | {"evaluations": {k: v for k, v in finished["evaluations"].items() if k != "wind20"}}
    assert not LunarRun("ppo", None, 0).is_complete(missing)


def test_an_arm_whose_training_diverged_is_reported_as_such(tmp_path, capsys):
    error = "the LinEx gradient's norm is 2.9841e+29 (beta=-0.081): its square overflows float32. Use a smaller |beta|."
    removed = "rsreinforce-zoo train: removed f/rsdqn/LunarLander-v3_1: no model was saved (its Monitor files had recorded "
    stderr = "a warning\n" + zoo_runs.DIVERGED + error + "\n" + removed + "8123 steps)\n"
    assert zoo_runs.diverged(stderr) == error and zoo_runs.diverged("ValueError: something else\n") is None
    assert zoo_runs.steps_before(stderr) == 8123 and zoo_runs.steps_before("") == 0
    failed = [
        {"spec": LunarRun("rsdqn", -0.081, seed).__dict__ | {}, "timesteps": 100, "train_seconds": 18.0,
         "diverged": {"error": error, "steps_before": 8000 + seed}}
        for seed in (0, 1)
    ]  # fmt: skip
    assert all(LunarRun("rsdqn", -0.081, 0).is_complete(r) for r in failed)
    document = lunar_wind.write_outputs([record("dqn", None, 0, 40, 10), *failed], tmp_path)
    arm = document["arms"]["rsdqn_beta-0.081"]
    assert arm["seeds"] == 2 and arm["diverged"] == 2 and "mean" not in arm and arm["train_hours"] == 0.01
    assert arm["steps_before_divergence"] == [8000, 8001] and document["arms"]["dqn"]["diverged"] == 0
    markdown = capsys.readouterr().out
    assert "| rsdqn_beta-0.081 | 2 (2 diverged) | diverged in training |" in markdown
    assert "- rsdqn_beta-0.081: 2 of 2 seeds, after [8000, 8001] steps" in markdown
    assert (tmp_path / "frontier.png").is_file() and (tmp_path / "wind_sweep.png").is_file()  # the evaluated arms


def test_a_run_is_trained_then_evaluated_and_one_stopped_by_the_guard_is_recorded_not_raised(tmp_path, monkeypatch):
    import subprocess

    calls: list[tuple] = []
    stderr = zoo_runs.DIVERGED + "the LinEx gradient's norm is 3.6e+21\n"

    def train(*args, **kwargs):
        calls.append(("train", args[0], args[4], tuple(args[5])))
        if args[0] == "rsdqn":
            raise subprocess.CalledProcessError(1, ["rsreinforce-zoo"], stderr=stderr)

    def evaluate(algo, folder, deterministic, seed, wind_power=None):
        calls.append(("evaluate", deterministic, seed, wind_power))
        return evaluation(0, 0)

    monkeypatch.setattr(lunar_wind, "zoo_train", train)
    monkeypatch.setattr(lunar_wind, "evaluate", evaluate)
    finished = LunarRun("dqn", None, 3, timesteps=500).train(tmp_path)
    assert calls[0] == ("train", "dqn", 500, (lunar_wind.WRAPPER,))
    assert calls[1:3] == [("evaluate", False, 1003, None), ("evaluate", True, 1003, None)]
    assert [c[3] for c in calls[3:]] == [w for w in lunar_wind.WIND_SWEEP if w != lunar_wind.TRAINING_WIND]
    assert set(finished["evaluations"]) == {"sampled", "deterministic", "wind0", "wind5", "wind10", "wind20"}
    assert finished["spec"]["seed"] == 3 and finished["timesteps"] == 500 and finished["eval_seconds"] >= 0
    stopped = LunarRun("rsdqn", -0.081, 3, timesteps=500, critic="preconditioned_capped").train(tmp_path)
    assert stopped["diverged"] == {"error": "the LinEx gradient's norm is 3.6e+21", "steps_before": 0}
    assert "evaluations" not in stopped and calls[-1][0] == "train" and "max_exponent_over_estimate=11.0" in str(calls[-1][3])
    stderr = "ValueError: something else\n"  # any other failure is the sweep's, and raises
    with pytest.raises(subprocess.CalledProcessError):
        LunarRun("rsdqn", -0.081, 4, timesteps=500).train(tmp_path)
