"""Benchmark 2b: its grid, its per-run metrics by hand, its outputs, and one real run through the RL Zoo."""

import json

import numpy as np
import pytest

from rsreinforce_experiments import cli
from rsreinforce_experiments.studies import robustness


def fake_record(env, arm, beta, seed, offset):
    cells = [
        {"setting": s, "returns": [offset + i + k for k in range(robustness.EVAL_EPISODES)]}
        for i, s in enumerate(robustness.settings(env))
    ]
    spec = {"env": env, "arm": arm, "beta": beta, "seed": seed, "timesteps": 10}
    return {"spec": spec, "cells": cells, "deterministic_nominal": [offset + 100.0] * robustness.EVAL_EPISODES}


def test_the_grid_holds_two_sweeps_of_five_multiples_around_the_nominal_cell():
    grid = robustness.settings("CartPole-v1")
    assert grid[0] == {} and len(grid) == 11
    assert [s["length"] for s in grid[1:6]] == [0.125, 0.25, 0.5, 1.0, 1.5]
    assert [s["force_mag"] for s in grid[6:]] == [2.5, 5.0, 10.0, 20.0, 30.0]
    runs = robustness.build_runs(["Acrobot-v1"], ["rsreinforce", "ppo"], [-0.1, 0.0], seeds=2)
    names = ["rsreinforce__beta-0.1__seed0", "rsreinforce__beta+0__seed0", "ppo__seed0"]
    assert [run.name for run in runs] == names + [name.replace("seed0", "seed1") for name in names]
    [rsppo] = robustness.build_runs(["CartPole-v1"], ["rsppo"], [-0.1], seeds=1)
    assert (rsppo.name, rsppo.label, rsppo.zoo_algo(), rsppo.zoo_hyperparams()) == (
        "rsppo__beta-0.1__seed0", "rsppo (beta = -0.1)", "rsppo", ["beta:-0.1"]
    )  # fmt: skip
    assert {run.timesteps for run in runs} == {robustness.TIMESTEPS["Acrobot-v1"]}
    assert runs[0].zoo_hyperparams() == ["beta:-0.1"] and runs[-1].zoo_hyperparams() == []


def test_metrics_and_outputs_by_hand(tmp_path):
    record = fake_record("CartPole-v1", "ppo", 0.0, 0, offset=0.0)
    metrics = robustness.run_metrics(record)
    # cell i holds i, ..., i + 29: mean i + 14.5; the grid is cells 1..10
    assert metrics["nominal"] == 14.5 and metrics["nominal_deterministic"] == 100.0
    assert metrics["grid_mean"] == pytest.approx(5.5 + 14.5) and metrics["worst_cell"] == 15.5
    pooled = np.sort(np.concatenate([np.arange(i, i + 30) for i in range(1, 11)]))
    assert metrics["grid_cvar"] == pytest.approx(pooled[:30].mean())
    records = [fake_record("CartPole-v1", "ppo", 0.0, seed, offset=10.0 * seed) for seed in range(2)]
    records.append(fake_record("CartPole-v1", "rsreinforce", -0.1, 0, offset=0.0))
    summary = robustness.write_outputs(records, tmp_path)
    ppo = summary["CartPole-v1"]["ppo"]
    assert ppo["seeds"] == 2 and ppo["nominal"]["iqm"] == pytest.approx(19.5)  # two seeds: the mean, 14.5 and 24.5
    assert ppo["cells"] == pytest.approx([i + 14.5 + 5 for i in range(1, 11)])
    assert json.loads((tmp_path / "summary.json").read_text())["summary"] == summary
    assert "| rsreinforce (beta = -0.1) | 1 | 14.5 [14.5, 14.5] |" in (tmp_path / "summary.md").read_text()
    assert (tmp_path / "heatmap_CartPole-v1.png").stat().st_size > 0


@pytest.mark.slow
def test_a_real_run_trains_with_the_zoo_and_is_resumed(tmp_path, capsys):
    command = ["robustness", "--env", "CartPole-v1", "--arms", "reinforce_value", "--seeds", "1", "--timesteps", "500"]
    cli.main([*command, "--workers", "1", "--out", str(tmp_path)])
    record = json.loads((tmp_path / "runs" / "CartPole-v1" / "reinforce_value__seed0.json").read_text())
    assert [len(cell["returns"]) for cell in record["cells"]] == [robustness.EVAL_EPISODES] * 11
    saved = (
        tmp_path
        / "zoo"
        / "CartPole-v1"
        / "reinforce_value__seed0"
        / "rsreinforce"
        / "CartPole-v1_1"
        / "CartPole-v1"
        / "config.yml"
    ).read_text()
    assert "- value" in saved and "- 0.0" in saved  # the arm's -params reached the zoo (baseline, beta)
    long_pole = np.mean(record["cells"][5]["returns"])  # length 3x: a barely trained policy balances it longer
    assert long_pole > np.mean(record["cells"][1]["returns"])  # than 0.25x
    capsys.readouterr()
    cli.main([*command, "--workers", "1", "--out", str(tmp_path)])
    assert "1 of 1 runs already finished" in capsys.readouterr().out
