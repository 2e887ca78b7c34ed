"""The risky path on random layouts: the generator, the DP's switch and lanes, the kept layouts, the study's summary."""

import json

import numpy as np
import pytest

from sb3_rsreinforce.envs import SlipperyGridEnv, grid_dp
from sb3_rsreinforce.envs.slippery_grid import LAYOUT, random_layout
from rsreinforce_experiments import cli
from rsreinforce_experiments.studies import STUDIES, risky_layouts


@pytest.mark.parametrize("seed", range(40))
def test_a_random_layout_is_of_the_risky_paths_kind(seed):
    rows = random_layout(seed)
    assert random_layout(seed) == rows  # seeded
    assert 4 <= len(rows) <= 7 and 5 <= len(rows[0]) <= 7 and len({len(row) for row in rows}) == 1
    start_row = next(r for r, row in enumerate(rows) if "S" in row)
    middle = len(rows[0]) // 2
    assert rows[start_row][0] == "S" and rows[start_row][-1] == "G" and "H" not in rows[start_row]
    assert rows[start_row + 1][middle] == "H"  # hazards below the short route, across the middle column
    hazard_rows = [r for r, row in enumerate(rows) if "H" in row]
    assert hazard_rows in ([start_row + 1], [start_row - 1, start_row + 1])
    assert all(row[0] == row[-1] == "." for r, row in enumerate(rows) if r != start_row)  # a way round at both ends
    assert start_row - len(hazard_rows) >= 0 and "H" not in rows[start_row - len(hazard_rows)]  # a free row above
    SlipperyGridEnv(rows)  # a valid layout


def test_the_generator_draws_both_kinds_and_every_size():
    layouts = [random_layout(seed) for seed in range(200)]
    assert {len(rows) for rows in layouts} == {4, 5, 6, 7} and {len(rows[0]) for rows in layouts} == {5, 6, 7}
    assert {sum("H" in row for row in rows) for rows in layouts} == {1, 2}


def test_the_switch_of_the_default_layout_and_none_where_the_route_never_leaves_the_short_one():
    assert grid_dp.switch_beta(SlipperyGridEnv(max_steps=30)) == pytest.approx(
        -0.1316, abs=2e-4
    )  # a regression pin of grid_dp's own output
    no_hazards = SlipperyGridEnv(("....", "S..G"))
    assert grid_dp.switch_beta(no_hazards) is None  # nothing to fear: short at every beta
    assert grid_dp.switch_beta(SlipperyGridEnv(max_steps=30), low=-0.5, high=-0.2) is None  # already safe at -0.2


def test_the_lane_is_the_row_the_route_crosses_the_middle_column_in():
    env = SlipperyGridEnv(max_steps=30)
    assert grid_dp.route_lane(env, grid_dp.solve(env, 0.0)[1]) == 0  # the short route
    assert grid_dp.route_lane(env, grid_dp.solve(env, -0.3)[1]) == -1  # a row above
    assert grid_dp.route_lane(env, np.full(env.n_cells, 3)) is None  # left, into the border: never the goal
    assert grid_dp.route_lane(env, np.full(env.n_cells, 1)) == 0  # right along the start's row


def test_the_kept_layouts_switch_between_their_two_betas_and_are_new():
    seeds = risky_layouts.kept_layouts(2)
    layouts = [risky_layouts.layout(seed) for seed in seeds]
    assert len(set(layouts)) == 2 and LAYOUT not in layouts
    for seed in seeds:
        env, betas = risky_layouts.grid(seed), risky_layouts.layout_betas(seed)
        assert betas is not None and risky_layouts.LOWEST_BETA <= betas["below"] < betas["above"] < 0
        assert grid_dp.route_lane(env, grid_dp.solve(env, betas["above"])[1]) == 0
        assert grid_dp.route_lane(env, grid_dp.solve(env, betas["below"])[1]) not in (None, 0)
    rejected = [seed for seed in range(seeds[-1]) if seed not in seeds]
    assert all(
        risky_layouts.layout(seed) == LAYOUT
        or risky_layouts.layout(seed) in layouts
        or risky_layouts.layout_betas(seed) is None
        for seed in rejected
    )


def record(arm, layout, side, lane, dp_lane, regret, seed=0):
    spec = {"arm": arm, "layout": layout, "side": side, "beta": -0.1, "seed": seed, "timesteps": 10}
    return {"spec": spec, "lane": lane, "dp_lane": dp_lane, "regret": regret, "wrong_route_regret": 2.0, "seconds": 36.0}


def test_the_summary_from_hand_made_records(tmp_path, monkeypatch):
    monkeypatch.setattr(risky_layouts, "layout_betas", lambda seed: {"above": -0.05, "below": -0.2})
    records = [
        record("rsppo", 4, "above", 0, 0, 0.1),
        record("rsppo", 4, "below", 0, -1, 3.0),
        record("rsppo", 5, "above", 0, 0, 0.3),
        record("rsppo", 5, "below", -1, -1, 0.5),
        record("rsdqn", 4, "below", None, -1, 9.0),
    ]
    summary = risky_layouts.write_outputs(records, tmp_path)
    assert list(summary) == ["rsppo", "rsdqn"]  # in ARMS' order
    rsppo = summary["rsppo"]
    assert rsppo["layouts"] == 2 and rsppo["cpu_hours"] == 0.04
    assert (rsppo["both"]["on_dp_route"], rsppo["both"]["runs"], rsppo["both"]["share_on_dp_route"]) == (3, 4, 0.75)
    assert rsppo["below"]["share_on_dp_route"] == 0.5 and rsppo["above"]["share_on_dp_route"] == 1.0
    assert rsppo["below"]["regret"]["iqm"] == pytest.approx(1.75)  # two runs: the IQM trims nothing
    assert rsppo["both"]["regret"]["iqm"] == pytest.approx(0.4)  # four: the middle two, 0.3 and 0.5
    assert "above" not in summary["rsdqn"] and summary["rsdqn"]["below"]["on_dp_route"] == 0
    markdown = (tmp_path / "summary.md").read_text()
    assert "| rsppo | 10 | 2 | 3/4 | 2/2 | 1/2 |" in markdown and "| rsdqn | 10 | 1 | 0/1 | - | 0/1 |" in markdown
    document = json.loads((tmp_path / "summary.json").read_text())
    assert document["layouts"]["4"]["rows"] == list(random_layout(4)) and document["arms"]["rsppo"] == json.loads(
        json.dumps(rsppo)
    )
    assert (tmp_path / "risky_layouts.png").stat().st_size > 10_000


@pytest.mark.slow  # one layout, two short runs: about 6 CPU-seconds
def test_a_tiny_sweep_writes_its_records_and_resumes(tmp_path, capsys):
    command = ["risky-layouts", "--layouts", "1", "--seeds", "1", "--arms", "rsdqn", "--timesteps", "1500", "--workers", "1"]
    cli.main([*command, "--out", str(tmp_path)])
    assert "0 of 2 runs already finished" in capsys.readouterr().out
    records = [json.loads(path.read_text()) for path in sorted((tmp_path / "runs" / "risky_layouts").glob("*.json"))]
    assert [r["spec"]["side"] for r in records] == ["above", "below"]
    for r in records:
        assert r["regret"] == pytest.approx(r["dp_ce"] - r["exact_ce"]) and r["regret"] >= -1e-9  # nothing beats the DP
        assert r["dp_lane"] == (0 if r["spec"]["side"] == "above" else -1) and len(r["start_q_values"]) == 4
        assert np.allclose(np.sum(r["probabilities"], axis=1), 1, atol=1e-3)
    cli.main([*command, "--out", str(tmp_path)])
    assert "2 of 2 runs already finished" in capsys.readouterr().out


def test_no_layouts_is_a_usage_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["risky-layouts", "--layouts", "0", "--out", str(tmp_path)])
    assert info.value.code == 2 and "--layouts must be >= 1, got 0" in capsys.readouterr().err


def test_chosen_layouts_and_sides_and_a_layout_that_is_not_kept(tmp_path, capsys):
    parser = cli.build_parser(STUDIES)
    args = parser.parse_args(["risky-layouts", "--layout-seeds", "4", "--sides", "below", "--arms", "rsppo_entropy"])
    assert [(run.layout, run.side, run.arm) for run in risky_layouts.runs(args)] == [(4, "below", "rsppo_entropy")] * 2
    assert risky_layouts.runs(args)[0].beta == risky_layouts.layout_betas(4)["below"]
    with pytest.raises(SystemExit) as info:
        cli.main(["risky-layouts", "--layout-seeds", "0", "--out", str(tmp_path)])  # two hazard rows, never switches
    assert (
        info.value.code == 2
        and "--layout-seeds must be kept layouts (a DP switch in [-0.5, 0]), got [0]" in capsys.readouterr().err
    )
