"""The risk dashboard: tags in the event files, the custom-scalars layout and HParams, a real server, the PNG."""

import json
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from tensorboard.plugins.custom_scalar import layout_pb2
from tensorboard.plugins.hparams import plugin_data_pb2

from sb3_rsreinforce import RSReinforce, plot
from sb3_rsreinforce.common.risk import certainty_equivalent

SB3_TAGS = {
    "rollout/ep_rew_mean",
    "rollout/ep_len_mean",
    "time/fps",
    "train/learning_rate",
    "train/policy_loss",
    "train/entropy_loss",
}
RISK_TAGS = {
    "rollout/ep_rew_std",
    "rollout/ep_rew_min",
    "rollout/ep_rew_cvar",
    "rollout/ep_rew_certainty_equiv",
    "train/weight_mean",
    "train/weight_std",
    "train/weight_ess",
    "train/grad_norm",
    "train/n_episodes",
    "train/beta",
    "train/value_loss",
}


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[Path, dict[float, RSReinforce]]:
    """Two runs (two betas) in one log folder, and their models."""
    folder = tmp_path_factory.mktemp("tb")
    models = {}
    for beta in (-0.1, 0.05):
        model = RSReinforce("MlpPolicy", "CartPole-v1", beta=beta, baseline="value", tensorboard_log=str(folder), seed=0)
        models[beta] = model.learn(3000, tb_log_name=f"beta_{beta}")
    return folder, models


@pytest.fixture(scope="module")
def log_dir(trained) -> Path:
    return trained[0]


def accumulator(run: Path) -> EventAccumulator:
    events = EventAccumulator(str(run), size_guidance={"scalars": 0, "tensors": 0})
    events.Reload()
    return events


@pytest.mark.slow  # over 1.4 CPU-s: kept out of the inner loop
def test_every_tag_is_written_and_the_last_values_are_the_formulas(trained):
    log_dir, models = trained
    for beta, model in models.items():
        events = accumulator(log_dir / f"beta_{beta}_1")
        assert SB3_TAGS | RISK_TAGS <= set(events.Tags()["scalars"])
        returns = np.array([info["r"] for info in model.ep_info_buffer])
        last = {tag: events.Scalars(tag)[-1].value for tag in RISK_TAGS}
        assert last["rollout/ep_rew_certainty_equiv"] == pytest.approx(certainty_equivalent(returns, beta), abs=1e-4)
        assert last["rollout/ep_rew_std"] == pytest.approx(np.std(returns), abs=1e-4)
        assert last["rollout/ep_rew_min"] == pytest.approx(np.min(returns), abs=1e-4)
        k = int(np.ceil(0.1 * len(returns)))
        assert last["rollout/ep_rew_cvar"] == pytest.approx(np.mean(np.sort(returns)[:k]), abs=1e-4)
        assert last["train/beta"] == pytest.approx(beta) and last["train/n_episodes"] == 10
        assert 1 <= last["train/weight_ess"] <= 10


@pytest.mark.slow  # over 1.4 CPU-s: kept out of the inner loop
def test_risk_layout_and_hparams_are_in_the_run(log_dir):
    events = accumulator(log_dir / "beta_-0.1_1")
    config = events.Tensors("custom_scalars__config__")
    assert len(config) == 1  # written once per run
    layout = layout_pb2.Layout.FromString(config[0].tensor_proto.string_val[0])
    (category,) = layout.category
    assert category.title == "Risk" and len(category.chart) == 3
    returns_chart = list(category.chart[0].multiline.tag)
    assert returns_chart == [
        "rollout/ep_rew_mean",
        "rollout/ep_rew_certainty_equiv",
        "rollout/ep_rew_cvar",
        "rollout/ep_rew_min",
    ]
    # the weights and their effective sample size (episodes) on charts of their own: their units differ
    assert [list(chart.multiline.tag) for chart in category.chart[1:]] == [
        ["train/weight_mean", "train/weight_std"],
        ["train/weight_ess"],
    ]

    hparams = events.PluginTagToContent("hparams")
    start = plugin_data_pb2.HParamsPluginData.FromString(hparams["_hparams_/session_start_info"]).session_start_info
    assert start.hparams["beta"].number_value == pytest.approx(-0.1)
    assert start.hparams["n_episodes"].number_value == 10 and start.hparams["baseline"].string_value == "value"
    assert {"learning_rate", "gamma", "estimator", "loss_normalization"} <= set(start.hparams)
    experiment = plugin_data_pb2.HParamsPluginData.FromString(hparams["_hparams_/experiment"]).experiment
    assert {m.name.tag for m in experiment.metric_infos} == {"rollout/ep_rew_mean", "rollout/ep_rew_certainty_equiv"}
    # every hyperparameter marked as one that differs across runs: TensorBoard shows it (torch's default hid beta)
    infos = {info.name: info.differs for info in experiment.hparam_infos}
    assert infos["beta"] is True and all(infos.values()) and set(start.hparams) == set(infos)


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def get_json(url: str):
    with urllib.request.urlopen(url, timeout=5) as response:
        return json.loads(response.read())


@pytest.mark.slow
def test_a_real_tensorboard_server_serves_the_runs_tags_and_layout(log_dir):
    port = free_port()
    start = time.perf_counter()
    server = subprocess.Popen(
        [sys.executable, "-m", "tensorboard.main", "--logdir", str(log_dir), "--host", "127.0.0.1", "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    base = f"http://127.0.0.1:{port}/data"
    try:
        runs: list[str] = []
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and len(runs) < 2:  # bounded wait for the server and its first load
            assert server.poll() is None, server.stderr.read().decode()[-2000:]
            try:
                runs = get_json(f"{base}/runs")
            except OSError:
                pass
            time.sleep(0.5)
        assert sorted(runs) == ["beta_-0.1_1", "beta_0.05_1"]
        tags = get_json(f"{base}/plugin/scalars/tags")
        assert SB3_TAGS | RISK_TAGS <= set(tags["beta_-0.1_1"])
        layout = get_json(f"{base}/plugin/custom_scalars/layout")
        (category,) = layout["category"]
        assert category["title"] == "Risk"
        assert "rollout/ep_rew_certainty_equiv" in category["chart"][0]["multiline"]["tag"]
    finally:
        server.terminate()
        server.wait(timeout=30)
    print(f"tensorboard server test: {time.perf_counter() - start:.1f} s")


@pytest.mark.slow
def test_plot_command_writes_a_png_for_two_runs(log_dir, tmp_path, capsys):
    output = tmp_path / "risk.png"
    plot.main([str(log_dir), "-o", str(output)])  # python -m sb3_rsreinforce.plot, in this process
    assert capsys.readouterr().out == f"wrote {output} (2 runs)\n"
    assert output.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and output.stat().st_size > 20_000


def test_plot_command_refuses_a_folder_without_event_files(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit) as info:
        plot.main([str(tmp_path / "empty")])
    assert info.value.code == 2 and "no TensorBoard event files" in capsys.readouterr().err


def write_run(folder: Path, name: str, beta: float | None, weight: float | None) -> None:
    """A run of fake scalars: the returns, train/beta where given, and weights about ``weight`` where given."""
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(folder / name))
    for step in (100, 200, 300):
        writer.add_scalar("rollout/ep_rew_mean", 20.0 + step / 100, step)
        if beta is not None:
            writer.add_scalar("train/beta", beta, step)
        if weight is not None:
            writer.add_scalar("train/weight_mean", weight * (1 + step / 1000), step)
            writer.add_scalar("train/weight_ess", 8.0, step)
    writer.close()


def test_plot_sorts_runs_by_beta_shares_y_only_within_a_beta_and_draws_only_the_panels_a_run_has(tmp_path):
    for name, beta, weight in (
        ("beta_0.01_1", 0.01, 1e-3), ("beta_0.0_1", 0.0, 70.0), ("beta_-0.01_1", -0.01, -1e-3), ("rsdqn_1", -0.5, None),
        ("named_-0.2_1", None, 0.5), ("beta_-0.01_2", -0.01, -2e-3),
    ):  # fmt: skip
        write_run(tmp_path, name, beta, weight)
    figure, runs = plot.risk_figure(tmp_path, share_y=True)
    names = ["rsdqn_1", "named_-0.2_1", "beta_-0.01_1", "beta_-0.01_2", "beta_0.0_1", "beta_0.01_1"]  # by number
    assert [run.name for run in runs] == names
    rows = [figure.axes[2 * row : 2 * row + 2] for row in range(len(runs))]
    returns, weights = [row[0] for row in rows], [row[1] for row in rows]
    assert not weights[0].axison and all(axis.axison for axis in weights[1:])  # RSDQN's row: no weights panel
    shared = weights[1].get_shared_y_axes()
    assert shared.joined(weights[2], weights[3])  # two runs at beta -0.01: one scale
    assert not any(shared.joined(weights[i], weights[j]) for i, j in ((1, 2), (2, 4), (4, 5), (2, 5)))  # betas apart
    assert all(returns[0].get_shared_y_axes().joined(returns[0], axis) for axis in returns[1:])
    assert weights[5].get_ylim()[1] < 0.01 and weights[4].get_ylim()[0] > 50  # neither flattened against the other
    assert "(return less the baseline)" in weights[4].get_ylabel()
    assert "beta * exp(beta * R) less the baseline" in weights[2].get_ylabel()
    alone, _ = plot.risk_figure(tmp_path, share_y=False)
    assert not alone.axes[2].get_shared_y_axes().joined(alone.axes[2], alone.axes[4])
