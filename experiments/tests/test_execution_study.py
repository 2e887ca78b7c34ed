"""The optimal-execution studies: their summaries from hand-made records, and the options study's runs."""

import pytest

from rsreinforce_experiments import cli
from rsreinforce_experiments.studies import STUDIES, execution, execution_options
from sb3_rsreinforce.envs import ExecutionProblem
from sb3_rsreinforce.envs.optimal_execution import (
    almgren_chriss_schedule,
    optimal_certainty_equivalent,
    schedule_certainty_equivalent,
    twap_schedule,
)

PROBLEM = ExecutionProblem()


@pytest.mark.slow  # over 1.4 CPU-s: the full run's, not the inner loop's
def test_the_execution_studys_summary_from_hand_made_records(tmp_path):
    optimum = almgren_chriss_schedule(-1.5, PROBLEM) / PROBLEM.shares
    best = optimal_certainty_equivalent(-1.5, PROBLEM)
    twap = schedule_certainty_equivalent(twap_schedule(PROBLEM), -1.5, PROBLEM)
    records = [
        {"spec": {"member": "rstd3", "beta": -1.5, "seed": seed, "timesteps": 100}, "holdings": list(optimum),
         "optimal_holdings": list(optimum), "largest_gap": gap, "certainty_equivalent": best - regret,
         "optimal_certainty_equivalent": best, "twap_certainty_equivalent": twap, "regret": regret,
         "regret_share": regret / (best - twap), "train_seconds": 36.0}
        for seed, (gap, regret) in enumerate([(0.01, 0.003), (0.05, 0.03)])
    ]  # fmt: skip
    records.append({**records[0], "spec": {"member": "rstd3", "beta": 0.0, "seed": 0, "timesteps": 100}, "regret_share": None})
    summary = execution.write_outputs(records, tmp_path)
    cell = summary["rstd3__beta-1.5"]
    assert cell["algorithm"] == "RSTD3" and cell["seeds"] == 2 and cell["train_hours"] == 0.02
    assert cell["regret"]["iqm"] == pytest.approx(0.0165) and cell["regret_share"]["iqm"] == pytest.approx(
        0.0165 / (best - twap)
    )
    assert summary["rstd3__beta+0"]["algorithm"] == "TD3" and summary["rstd3__beta+0"]["regret_share"] is None
    markdown = (tmp_path / "summary.md").read_text()
    assert "| TD3 | +0 | 1 |" in markdown and "| RSTD3 | -1.5 | 2 |" in markdown
    assert (tmp_path / "execution.png").stat().st_size > 10_000 and (tmp_path / "summary.json").is_file()


def test_the_options_studys_defaults_are_the_execution_studys_and_its_summary_orders_options(tmp_path):
    assert {member: options["defaults"] for member, options in execution_options.OPTIONS.items()} == {
        member: execution.KWARGS[member] for member in execution_options.OPTIONS
    }
    record = {"holdings": [1.0, 0.0], "largest_gap": 0.5, "regret": 1.0, "regret_share": 2.0, "train_seconds": 18.0}
    records = [
        {**record, "spec": {"member": "rsppo", "option": option, "beta": -4.0, "seed": seed, "timesteps": 1}, "regret": regret}
        for option, seed, regret in [("std", 0, 0.1), ("defaults", 0, 9.0), ("std", 1, 0.3)]
    ]
    summary = execution_options.write_outputs(records, tmp_path)
    assert list(summary) == ["rsppo__defaults__beta-4", "rsppo__std__beta-4"]  # OPTIONS' order, not the records'
    assert summary["rsppo__std__beta-4"]["seeds"] == 2 and summary["rsppo__std__beta-4"]["regret"]["iqm"] == pytest.approx(0.2)
    assert summary["rsppo__std__beta-4"]["kwargs"] == {"policy_kwargs": {"log_std_init": -1.5}}
    assert "| RSPPO | std | -4 | 2 | 0.200 [0.100,\u00a00.300] |" in (tmp_path / "summary.md").read_text()


def test_the_options_study_trains_each_option_on_the_execution_studys_budget_or_its_multiple():
    parser = cli.build_parser(STUDIES)
    args = parser.parse_args(["execution-options", "--members", "rsreinforce", "--betas", "-4", "--seeds", "1"])
    budgets = {run.option: run.timesteps for run in execution_options.runs(args)}
    assert budgets == {option: execution.TIMESTEPS["rsreinforce"] for option in execution_options.OPTIONS["rsreinforce"]} | {
        "std_exact_slow_4x": 4 * execution.TIMESTEPS["rsreinforce"]
    }
