"""The known-optima study: its runs (every member on the tasks its action space allows, one budget per member), its
measure by hand, and one tiny run end to end."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rsreinforce_experiments import cli
from rsreinforce_experiments.studies import STUDIES, known_optima
from rsreinforce_experiments.studies.risky_layouts import layout_betas

ROOT = Path(__file__).resolve().parents[2]


def test_each_task_gets_the_members_its_action_space_allows_with_one_budget_each():
    args = cli.build_parser(STUDIES).parse_args(["known-optima", "--seeds", "1"])
    runs = known_optima.runs(args)
    members = {task: {run.member for run in runs if run.task == task} for task in known_optima.TASKS}
    assert members["layout35"] == members["risky_choice"] == {"rsreinforce", "rsppo", "rsdqn", "rsqrdqn"}
    continuous = {"rsreinforce", "rsppo", "rssac", "rstd3", "rsddpg", "rstqc"}
    assert members["linear_quadratic"] == members["gaussian_choice"] == continuous
    assert members["execution"] == members["execution6"] == set(known_optima.MEMBERS)
    for member in known_optima.MEMBERS:
        assert {run.timesteps for run in runs if run.member == member} == {known_optima.BUDGETS[member]}
    assert len(runs) == 110 and len({run.name for run in runs}) == 110
    assert known_optima.FULL_RUNS == 110 * known_optima.SEEDS and args.seeds == 1
    assert {run.label for run in runs if run.task == "layout36"} == {"above", "below"}


def test_the_layouts_are_fresh():
    # kept, and none of the risky-layouts study's (benchmark 2a's own layout is never kept)
    committed = json.loads((ROOT / "docs/results/risk/risky_layouts/summary.json").read_text())["layouts"]
    assert set(map(str, known_optima.LAYOUTS)).isdisjoint(committed) and len(committed) == 20
    assert all(layout_betas(seed) is not None for seed in known_optima.LAYOUTS)


def test_the_share_is_0_at_the_optimum_1_at_the_reference_and_capped():
    assert known_optima.share(-1.0, -1.0, -3.0) == 0.0 and known_optima.share(-1.0, -3.0, -3.0) == 1.0
    assert known_optima.share(-1.0, -2.0, -3.0) == 0.5
    assert known_optima.share(-1.0, -100.0, -3.0) == known_optima.SHARE_CAP
    assert known_optima.share(-1.0, -math.inf, -3.0) == known_optima.SHARE_CAP
    assert known_optima.share(-1.0, -2.0, -1.0) is None  # the reference is the optimum


@pytest.mark.slow  # 4 CPU-s
def test_tiny_runs_end_to_end(tmp_path):
    # an untrained-like budget: each record holds its share before and after learning, within the cap
    runs = [
        known_optima.OptimumRun("rsppo", "risky_choice", "-0.5", -0.5, 0, 64),
        known_optima.OptimumRun("rstd3", "linear_quadratic", "-0.1", -0.1, 0, 120),
    ]
    records = [run.train(tmp_path) | {"seconds": 1.0} for run in runs]
    for record in records:
        assert 0.0 <= record["regret_share"] <= known_optima.SHARE_CAP and record["untrained_share"] is not None
        assert record["optimum"] >= record["reference"]
    assert records[0]["action"] in (0, 1)
    assert records[1]["optimal_gains"][0] == pytest.approx(0.7247, abs=1e-4) and len(records[1]["gains_at_start"]) == 10
    summary = known_optima.write_outputs(records, tmp_path)
    assert summary["rsppo__risky_choice__-0.5"]["seeds"] == 1
    assert (tmp_path / "known_optima.png").stat().st_size > 10_000
    markdown = (tmp_path / "summary.md").read_text()
    assert "| RSTD3 | linear_quadratic | -0.1 | 1 |" in markdown and markdown.startswith("**Partial**: 2 of")
    assert np.isfinite(summary["rstd3__linear_quadratic__-0.1"]["regret_share"]["iqm"])


def test_a_run_whose_training_stops_on_the_clear_error_is_recorded_at_the_cap(tmp_path, monkeypatch):
    import sb3_rsreinforce
    from sb3_rsreinforce.common.errors import ExponentialWeightError

    def stop(model, *args, **kwargs):
        raise ExponentialWeightError("the gradient's norm is 1e+20")

    monkeypatch.setattr(sb3_rsreinforce.RSPPO, "learn", stop)
    run = known_optima.OptimumRun("rsppo", "risky_choice", "-0.5", -0.5, 0, 64)
    record = run.train(tmp_path)
    assert record["error"] == "ExponentialWeightError after 0 steps: the gradient's norm is 1e+20"
    assert record["regret_share"] == known_optima.SHARE_CAP and record["certainty_equivalent"] is None
    assert run.is_complete(record) and record["untrained_share"] is not None  # a result, not a run to retry
    summary = known_optima.write_outputs([record | {"seconds": 1.0}], tmp_path)
    assert summary["rsppo__risky_choice__-0.5"]["errors"] == 1
    assert "| RSPPO | risky_choice | -0.5 | 1 (1 stopped) | 10.00 [10.00,\xa010.00] |" in (tmp_path / "summary.md").read_text()
