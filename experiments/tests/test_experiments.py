"""The paper-reproduction runner: outputs, their agreement with results.csv, resuming, bad arguments."""

import csv
import json

import numpy as np
import pytest

from sb3_rsreinforce import RSReinforce
from rsreinforce_experiments import cli, statistics
from rsreinforce_experiments.studies import STUDIES, paper

TINY = ["reproduce", "--env", "CartPole", "--seeds", "2", "--episodes", "30", "--arms", "rs", "reinforce"]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny")
    cli.main([*TINY, "--workers", "2", "--out", str(out)])
    return out


@pytest.mark.slow
def test_a_tiny_run_writes_every_output(tiny_run):
    for name in ("results.csv", "learning_curves.png", "summary.json", "summary.md"):
        assert (tiny_run / name).stat().st_size > 0, name
    assert not (tiny_run / "beta_sweep.png").exists()  # no sweep ran: no empty figure
    with (tiny_run / "results.csv").open() as file:
        rows = list(csv.DictReader(file))
    assert len(rows) == 2 * 2 * 30
    assert tuple(rows[0]) == (*paper.GROUP_COLUMNS, "seed", "episode", "return", "length", "timesteps")
    assert {(r["episodes_per_update"], r["adam_eps"]) for r in rows} == {("10", "1e-05")}
    assert {(r["arm"], float(r["beta"])) for r in rows} == {("rs", -0.01), ("reinforce", 0.0)}
    summary_md = (tiny_run / "summary.md").read_text()
    assert "authors' results, beta = -0.01 | 9 | 162.0 | 195.9 | 713" in summary_md
    assert "| CartPole: rs (beta = -0.01) | 2 |" in summary_md and " | - | - | > 30 | 2 |" in summary_md


@pytest.mark.slow
def test_summary_agrees_with_a_recomputation_from_results_csv(tiny_run):
    with (tiny_run / "results.csv").open() as file:
        rows = list(csv.DictReader(file))
    summary = json.loads((tiny_run / "summary.json").read_text())
    for arm, beta in (("rs", -0.01), ("reinforce", 0.0)):
        group = summary[f"CartPole: {arm} (beta = {beta:g})"]
        per_seed = {}
        for row in rows:
            if row["arm"] == arm:
                per_seed.setdefault(row["seed"], []).append((int(row["episode"]), float(row["return"])))
        returns = [np.array([r for _, r in sorted(values)]) for values in per_seed.values()]
        assert group["seeds"] == 2 and group["episodes"] == 30
        # With two seeds the interquartile mean trims nothing: it is the plain mean of the two.
        assert group["mean"]["iqm"] == pytest.approx(np.mean([r.mean() for r in returns]))
        # 30 episodes hold no last 200: no number (a dash in summary.md), not the mean again
        assert group["last200_mean"] is None and group["last200_std"] is None
        assert group["mean"]["ci_low"] <= group["mean"]["iqm"] <= group["mean"]["ci_high"]
        # 30 episodes cannot hold a 100-episode window: nobody reaches the threshold.
        assert group["episodes_to_threshold"]["never"] == 2 and group["episodes_to_threshold"]["median"] is None


def test_episodes_to_threshold_and_smoothing_by_hand():
    returns = np.concatenate([np.full(100, 100.0), np.full(100, 300.0)])
    # The 100-episode mean first reaches 195 when 48 of its episodes pay 300: (52 * 100 + 48 * 300) / 100 = 196.
    assert statistics.episodes_to_threshold(returns, 195.0) == 148
    assert statistics.episodes_to_threshold(np.full(99, 500.0), 195.0) is None
    np.testing.assert_allclose(statistics.moving_average(np.array([1.0, 2.0, 3.0, 4.0]), 2), [1.0, 1.5, 2.5, 3.5])


@pytest.mark.slow
def test_training_stops_after_exactly_the_requested_episodes(tiny_run):
    record = json.loads(next((tiny_run / "runs" / "CartPole").glob("rs__*seed0.json")).read_text())
    assert len(record["returns"]) == 30 and record["updates"] == 3
    assert record["kwargs"]["beta"] == -0.01 and record["kwargs"]["learning_rate"] == 0.01
    assert all(length <= 200 for length in record["lengths"])  # CartPole capped at 200 steps


@pytest.mark.slow
def test_an_interrupted_run_resumes_without_redoing_finished_runs(tmp_path, monkeypatch):
    real = paper.train_run
    calls = []

    def interrupted_after_one(spec):
        calls.append(spec)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(spec)

    monkeypatch.setattr(paper, "train_run", interrupted_after_one)
    args = ["reproduce", "--env", "CartPole", "--seeds", "2", "--episodes", "20", "--arms", "reinforce", "--workers", "1"]
    with pytest.raises(SystemExit) as info:
        cli.main([*args, "--out", str(tmp_path)])
    assert info.value.code == 130
    finished = sorted(p.name for p in (tmp_path / "runs" / "CartPole").glob("*.json"))
    assert finished == ["reinforce__beta+0__step__seed0.json"]
    assert not list((tmp_path / "runs" / "CartPole").glob(".*.tmp"))  # no half-written file left behind

    redone = []
    monkeypatch.setattr(paper, "train_run", lambda spec: redone.append(spec) or real(spec))
    cli.main([*args, "--out", str(tmp_path)])
    assert [spec.seed for spec in redone] == [1]  # only the run that had not finished

    # A corrupt file and a partial one are detected and redone.
    (tmp_path / "runs" / "CartPole" / "reinforce__beta+0__step__seed0.json").write_text('{"spec": ')
    partial = tmp_path / "runs" / "CartPole" / "reinforce__beta+0__step__seed1.json"
    record = json.loads(partial.read_text())
    partial.write_text(json.dumps({**record, "returns": record["returns"][:5]}))
    redone.clear()
    cli.main([*args, "--out", str(tmp_path)])
    assert sorted(spec.seed for spec in redone) == [0, 1]
    assert len(list(csv.DictReader((tmp_path / "results.csv").open()))) == 2 * 20


def test_arm_configurations_come_from_the_paper_configs():
    spec = paper.RunSpec("Acrobot", "reinforce_const", 0.0, "step", 0, 20)
    kwargs = paper.arm_kwargs(spec)
    assert kwargs["baseline"] == -100.0 and kwargs["beta"] == 0.0 and kwargs["rescale_weights"] is False
    assert kwargs["policy_kwargs"]["net_arch"] == {"pi": [16], "vf": [16]}
    assert kwargs["policy_kwargs"]["optimizer_kwargs"] == {"amsgrad": False, "eps": 1e-5}
    assert kwargs["n_episodes"] == 10
    as_written = paper.RunSpec("CartPole", "rs", -0.01, "step", 0, 20, episodes_per_update=1, adam_eps=1e-8)
    kwargs = paper.arm_kwargs(as_written)
    assert kwargs["n_episodes"] == 1 and kwargs["policy_kwargs"]["optimizer_kwargs"] == {"amsgrad": False, "eps": 1e-8}
    assert (
        as_written.name == "rs__beta-0.01__step__1ep__eps1e-08__seed0" and spec.name == "reinforce_const__beta+0__step__seed0"
    )
    label = paper.group_label("CartPole", "rs", -0.01, "step", 1, 1e-8)
    assert label == "CartPole: rs (beta = -0.01, 1 episode per update, Adam eps 1e-08)"
    rescaled = paper.arm_kwargs(paper.RunSpec("CartPole", "rs_rescaled", -0.01, "step", 0, 20))
    assert rescaled["rescale_weights"] is True and rescaled["beta"] == -0.01
    assert paper.arm_kwargs(paper.RunSpec("Acrobot", "sweep", -1.0, "step", 0, 20))["rescale_weights"] is True
    assert paper.arm_kwargs(paper.RunSpec("Acrobot", "sweep", 0.001, "step", 0, 20))["rescale_weights"] is True
    assert paper.arm_kwargs(paper.RunSpec("Acrobot", "rs", 0.01, "step", 0, 20))["rescale_weights"] is False
    for arm in ("rs", "reinforce", "sweep"):  # the paper's raw weights, whatever the library's default
        assert (
            RSReinforce(env="CartPole-v1", **paper.arm_kwargs(paper.RunSpec("CartPole", arm, -0.01, "step", 0, 20))).baseline
            is None
        )
    parse = cli.build_parser(STUDIES).parse_args
    args = parse(["reproduce", "--env", "Acrobot", "--seeds", "1", "--arms", "rs", "rs_rescaled", "sweep"])
    betas = {(spec.arm, spec.beta) for spec in paper.runs(args)}
    assert ("rs", 0.01) in betas and ("rs_rescaled", 0.01) in betas and ("sweep", -1.0) in betas and len(betas) == 10
    args = parse(
        ["reproduce", "--env", "CartPole", "--seeds", "2", "--arms", "reinforce_const", "sweep", "--betas", "1",
         "--loss-normalizations", "step", "episode"]
    )  # fmt: skip
    runs = {(spec.arm, spec.loss_normalization, spec.seed) for spec in paper.runs(args)}
    assert runs == {("reinforce_const", norm, seed) for norm in ("step", "episode") for seed in (0, 1)} | {
        ("sweep", "step", 0),
        ("sweep", "step", 1),
    }


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--arms", "ppo"], "invalid choice: 'ppo'"),
        (["--env", "Pong"], "invalid choice: 'Pong'"),
        (["--seeds", "0"], "--seeds must be >= 1"),
        (["--episodes", "25"], "--episodes must be a positive multiple of --episodes-per-update (10), got 25"),
        (["--episodes-per-update", "0"], "--episodes-per-update must be >= 1"),
        (["--adam-eps", "0"], "--adam-eps must be a positive number"),
        (["--workers", "0"], "--workers must be >= 1"),
    ],
)
def test_bad_arguments_are_usage_errors(extra, message, capsys, tmp_path):
    with pytest.raises(SystemExit) as info:
        cli.main(["reproduce", "--out", str(tmp_path), *extra])
    assert info.value.code == 2 and message in capsys.readouterr().err


def test_a_batch_can_run_side_by_side_in_a_native_vector_env_with_the_same_episodes_counted():
    from sb3_rsreinforce.callbacks import StopAfterEpisodes

    spec = paper.RunSpec("CartPole", "rs", -0.01, "step", 0, 20, vec_env="gymnasium")
    assert spec.name == "rs__beta-0.01__step__gymnasium__seed0"
    assert paper.group_label("CartPole", "rs", -0.01, "step", 10, 1e-5, "gymnasium") == (
        "CartPole: rs (beta = -0.01, gymnasium's vector env)"
    )
    env = paper.make_env("CartPole", "gymnasium", 10)
    assert env.num_envs == 10 and env.venv.vector_env.max_episode_steps == 200  # CartPole-v0's limit
    record = paper.train_run(spec)
    assert record["updates"] == 2 and len(record["returns"]) == 20  # 10 envs, one episode each, per update
    assert all(length <= 200 for length in record["lengths"]) and record["returns"] == [float(n) for n in record["lengths"]]
    # The batch's episodes only: RSReinforce with 4 envs and 4 episodes per update stops after 2 updates at 8 episodes
    model = RSReinforce("MlpPolicy", paper.make_env("CartPole", "gymnasium", 4), n_episodes=4, seed=0, device="cpu")
    stop = StopAfterEpisodes(8)
    model.learn(10**6, callback=stop)
    assert model._n_updates == 2 and stop.n_episodes == 8
