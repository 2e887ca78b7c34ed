"""RSReinforce as an rl_zoo3 algorithm, through the real rl_zoo3 and the installed `rsreinforce-zoo` command."""

import json
import os
import re
import runpy
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import optuna
import pytest
import yaml
from stable_baselines3.common.utils import ConstantSchedule

import sb3_rsreinforce.zoo as zoo
from sb3_rsreinforce import RSDDPG, RSDQN, RSPPO, RSSAC, RSTD3, RSReinforce
from sb3_rsreinforce.common.checks import check_baseline

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = [ROOT / "zoo_configs" / "rsreinforce.yml"]


def zoo_command() -> list[str]:
    """The installed console script (run it from a scratch folder, so that the installed package is what runs)."""
    command = shutil.which("rsreinforce-zoo") or shutil.which("rsreinforce-zoo", path=str(Path(sys.executable).parent))
    assert command, "the rsreinforce-zoo console script is not installed"
    return [command]


def run_zoo(*args: str, cwd: Path, timeout: int = 300) -> subprocess.CompletedProcess:
    """The console script, run from a scratch folder."""
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run([*zoo_command(), *args], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("zoo")
    result = run_zoo(
        "train", "--algo", "rsreinforce", "--env", "CartPole-v1", "-n", "3000", "-f", str(folder), "--seed", "1", cwd=folder
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert "rsreinforce.yml" in result.stdout  # the shipped config, found without --conf-file
    return folder


@pytest.mark.slow
def test_train_writes_the_model_and_its_config(trained):
    run = trained / "rsreinforce" / "CartPole-v1_1"
    model = RSReinforce.load(run / "CartPole-v1.zip")
    assert model.beta == -0.01 and model.n_episodes == 10 and model.num_timesteps >= 3000
    # rl_zoo3 writes the hyperparameters as a pickled OrderedDict: our own file, so the unsafe loader is fine.
    config = dict(yaml.load((run / "CartPole-v1" / "config.yml").read_text(), Loader=yaml.UnsafeLoader))
    assert config["beta"] == -0.01 and config["n_episodes"] == 10
    assert (run / "0.monitor.csv").stat().st_size > 0


@pytest.mark.slow
def test_enjoy_loads_and_runs_the_trained_agent(trained, monkeypatch, capsys):
    monkeypatch.chdir(trained)  # in this process: the console script itself runs in the tests above and below
    zoo.main(["enjoy", "--algo", "rsreinforce", "--env", "CartPole-v1", "-f", str(trained), "--no-render", "-n", "300"])
    out = capsys.readouterr().out
    assert "Mean reward:" in out and "Episodes" in out


@pytest.mark.slow
def test_record_video_writes_an_mp4(trained, monkeypatch):
    monkeypatch.chdir(trained)  # in this process
    zoo.main(["record-video", "--env", "CartPole-v1", "-f", str(trained), "-n", "100", "-o", str(trained / "video")])
    videos = list((trained / "video").glob("*rsreinforce-CartPole-v1*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


@pytest.mark.slow
def test_continue_training_from_the_saved_agent(trained, monkeypatch, capsys):
    saved = trained / "rsreinforce" / "CartPole-v1_1" / "CartPole-v1.zip"
    monkeypatch.chdir(trained)  # in this process
    zoo.main(["train", "--env", "CartPole-v1", "-n", "2000", "-f", str(trained), "--seed", "2", "-i", str(saved)])
    assert "Loading pretrained agent" in capsys.readouterr().out
    first, second = RSReinforce.load(saved), RSReinforce.load(trained / "rsreinforce" / "CartPole-v1_2" / "CartPole-v1.zip")
    assert second._n_updates > first._n_updates  # the update count carried on from the saved agent


@pytest.mark.slow
def test_rl_zoo_plot_train_reads_our_log_folder(trained, monkeypatch):
    # rl_zoo3's plot_train (`rl_zoo3 plot_train`), in this process: it draws a smoothed curve per run folder that
    # holds Monitor files, then calls plt.show(), caught here.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rl_zoo3.plots.plot_train import plot_train

    shown = []
    monkeypatch.setattr(plt, "show", lambda: shown.append(plt.gcf()))
    monkeypatch.setattr(sys, "argv", ["plot_train", "-a", "rsreinforce", "-e", "CartPole-v1", "-f", str(trained), "-w", "10"])
    plot_train()
    [figure] = shown
    lines = {line.get_label(): line.get_ydata() for line in figure.axes[0].get_lines()}
    plt.close(figure)
    assert "CartPole-v1_1" in lines  # our run folder, read through its 0.monitor.csv
    returns = np.loadtxt(trained / "rsreinforce" / "CartPole-v1_1" / "0.monitor.csv", delimiter=",", skiprows=2, usecols=0)
    assert returns.min() <= lines["CartPole-v1_1"].min() and lines["CartPole-v1_1"].max() <= returns.max()


OPTIMIZE = ["-n", "1000", "-optimize", "--sampler", "random", "--pruner", "none", "--n-evaluations", "1"]
OPTIMIZE += ["--eval-episodes", "2", "--no-optim-plots"]


@pytest.mark.slow
def test_two_workers_share_one_journal_file_study(tmp_path):
    storage = tmp_path / "study.log"
    shared = ["train", "--env", "CartPole-v1", *OPTIMIZE, "--n-trials", "2", "--storage", str(storage), "--study-name", "s"]
    workers = [
        subprocess.Popen(
            [*zoo_command(), *shared, "-f", str(tmp_path / f"worker{i}"), "--seed", str(i)],
            cwd=tmp_path,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in (1, 2)
    ]
    outputs = [worker.communicate(timeout=300) for worker in workers]
    for i, (worker, (stdout, stderr)) in enumerate(zip(workers, outputs, strict=True), start=1):
        assert worker.returncode == 0, stderr[-3000:]
        assert re.search(r"Number of finished trials:  [234]\b", stdout), stdout[-3000:]  # 2 its own, + the other's
        assert "beta_sign" in stdout  # the best trial's parameters, from our sampler
        assert list((tmp_path / f"worker{i}" / "rsreinforce").glob("report_CartPole-v1_2-trials-*.csv"))
    study = optuna.load_study(
        study_name="s", storage=optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(storage)))
    )
    finished = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    # Each worker stops after its own 2 trials: 4 finished trials means both ran theirs in the shared study.
    assert len(finished) == 4

    # A trial's hyperparameters can then be trained from the study (rl_zoo3's --trial-id, through our converter), in
    # this process.
    trial = study.trials[1]
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(tmp_path)
        zoo.main(["train", "--env", "CartPole-v1", "-n", "500", "-f", str(tmp_path / "best"), "--storage", str(storage),
                  "--study-name", "s", "--trial-id", "1"])  # fmt: skip
    model = RSReinforce.load(next((tmp_path / "best" / "rsreinforce").glob("CartPole-v1_*/CartPole-v1.zip")))
    assert model.beta == zoo.converters()["rsreinforce"](trial.params)["beta"]


def test_sampler_and_converter():
    trial = optuna.trial.FixedTrial(
        {
            "beta_sign": "negative",
            "abs_beta": 0.05,
            "learning_rate": 0.003,
            "episodes_per_env": 5,
            "net_arch": "paper",
            "activation_fn": "relu",
            "ent_coef": 1e-4,
            "baseline": "value",
        }
    )
    params = zoo.samplers()["rsreinforce"](trial, n_actions=2, n_envs=4, additional_args={})
    assert params["beta"] == -0.05 and params["n_episodes"] == 20 and params["baseline"] == "value"
    assert params["policy_kwargs"]["net_arch"] == {"pi": [16], "vf": [16]}
    RSReinforce("MlpPolicy", "CartPole-v1", **params)  # valid arguments


def test_rsppo_sampler_and_converter():
    ppo = {"batch_size_pow": 6, "n_steps_pow": 8, "one_minus_gamma": 0.01, "one_minus_gae_lambda": 0.05}
    ppo |= {"learning_rate": 3e-4, "ent_coef": 1e-3, "clip_range": 0.2, "n_epochs": 5, "max_grad_norm": 0.5}
    trial = optuna.trial.FixedTrial(
        {"beta_sign": "positive", "abs_beta": 0.02, **ppo, "net_arch": "tiny", "activation_fn": "tanh"}
    )
    params = zoo.samplers()["rsppo"](trial, n_actions=2, n_envs=4, additional_args={})
    assert params["beta"] == 0.02 and params["n_steps"] == 256 and params["gamma"] == pytest.approx(0.99)
    assert zoo.converters()["rsppo"](trial.params) == params  # what --trial-id trains
    RSPPO("MlpPolicy", "CartPole-v1", **params)  # valid arguments


@pytest.mark.slow
@pytest.mark.parametrize("env_id", list(yaml.safe_load((ROOT / "zoo_configs" / "rsppo.yml").read_text())))
def test_every_rsppo_entry_builds_an_rsppo_model_through_the_zoo_from_the_shipped_config(env_id, tmp_path, monkeypatch):
    import rl_zoo3.exp_manager

    built = {}
    monkeypatch.setattr(rl_zoo3.exp_manager.ExperimentManager, "learn", lambda self, model: built.setdefault("model", model))
    zoo.main(["train", "--algo", "rsppo", "--env", env_id, "-f", str(tmp_path), "--eval-freq", "-1", "--seed", "0"])
    model, entry = built["model"], yaml.safe_load((ROOT / "zoo_configs" / "rsppo.yml").read_text())[env_id]
    assert type(model) is RSPPO and model.beta == entry["beta"] and model.beta < 0
    assert model.minibatch_rescaling is entry.get("minibatch_rescaling", False)
    assert (model.n_steps, model.gamma, model.gae_lambda, model.n_epochs) == (
        entry["n_steps"], entry["gamma"], entry["gae_lambda"], entry["n_epochs"]
    )  # fmt: skip
    assert model._vec_normalize_env is None or not model._vec_normalize_env.norm_reward


def test_rsdqn_sampler_and_converter():
    dqn = {"one_minus_gamma": 0.01, "learning_rate": 1e-3, "batch_size_pow": 6}
    dqn |= {"exploration_final_eps": 0.05, "exploration_fraction": 0.2, "target_update_interval": 500}
    dqn |= {"train_freq": 4, "subsample_steps": 2, "net_arch": "small"}
    trial = optuna.trial.FixedTrial({"beta_sign": "negative", "abs_beta": 0.05, **dqn})
    params = zoo.samplers()["rsdqn"](trial, n_actions=2, n_envs=1, additional_args={"using_her_replay_buffer": False})
    assert params["beta"] == -0.05 and params["gamma"] == pytest.approx(0.99) and params["target_update_interval"] == 500
    assert zoo.converters()["rsdqn"](trial.params) == params  # what --trial-id trains
    RSDQN("MlpPolicy", "CartPole-v1", **params)  # valid arguments


def test_rssac_sampler_and_converter():
    sac = {"one_minus_gamma": 0.01, "learning_rate": 1e-3, "batch_size_pow": 7, "train_freq": 8, "tau": 0.01}
    sac |= {"net_arch": "small"}
    trial = optuna.trial.FixedTrial({"beta_sign": "negative", "abs_beta": 0.02, **sac})
    params = zoo.samplers()["rssac"](trial, n_actions=1, n_envs=1, additional_args={"using_her_replay_buffer": False})
    assert params["beta"] == -0.02 and params["gamma"] == pytest.approx(0.99) and params["batch_size"] == 128
    assert zoo.converters()["rsdqn"](trial.params) == params  # what --trial-id trains
    RSSAC("MlpPolicy", "Pendulum-v1", **params)  # valid arguments


def test_rstd3_sampler_and_converter():
    from stable_baselines3.common.noise import NormalActionNoise

    td3 = {"one_minus_gamma": 0.02, "learning_rate": 1e-3, "batch_size_pow": 6, "train_freq": 4, "tau": 0.01}
    td3 |= {"noise_type": "normal", "noise_std": 0.2, "net_arch": "small"}
    trial = optuna.trial.FixedTrial({"beta_sign": "negative", "abs_beta": 0.05, **td3})
    params = zoo.samplers()["rstd3"](trial, n_actions=1, n_envs=1, additional_args={"using_her_replay_buffer": False})
    assert params["beta"] == -0.05 and params["gamma"] == pytest.approx(0.98) and params["batch_size"] == 64
    assert isinstance(params["action_noise"], NormalActionNoise) and params["gradient_steps"] == 4
    converted = zoo.converters()["rsdqn"](trial.params)  # what --trial-id trains: rl_zoo3 builds the noise from these
    assert (converted.pop("noise_type"), converted.pop("noise_std")) == ("normal", 0.2)
    assert converted == {key: value for key, value in params.items() if key != "action_noise"}
    RSTD3("MlpPolicy", "Pendulum-v1", **params)  # valid arguments


CONTINUOUS = [
    (algo, env_id)
    for algo in ("rssac", "rstd3", "rsddpg")
    for env_id in yaml.safe_load((ROOT / "zoo_configs" / f"{algo}.yml").read_text())
]


@pytest.mark.slow
@pytest.mark.parametrize(("algo", "env_id"), CONTINUOUS)
def test_every_rssac_rstd3_and_rsddpg_entry_builds_its_model_through_the_zoo_from_the_shipped_config(
    algo, env_id, tmp_path, monkeypatch
):
    import rl_zoo3.exp_manager

    built = {}
    monkeypatch.setattr(rl_zoo3.exp_manager.ExperimentManager, "learn", lambda self, model: built.setdefault("model", model))
    zoo.main(["train", "--algo", algo, "--env", env_id, "-f", str(tmp_path), "--eval-freq", "-1", "--seed", "0"])
    model, entry = built["model"], yaml.safe_load((ROOT / "zoo_configs" / f"{algo}.yml").read_text())[env_id]
    parent = algo.removeprefix("rs")
    parent_entry = yaml.safe_load((Path(rl_zoo3.exp_manager.__file__).parent / "hyperparams" / f"{parent}.yml").read_text())
    assert type(model) is {"rssac": RSSAC, "rstd3": RSTD3, "rsddpg": RSDDPG}[algo]
    assert model.beta == entry["beta"] and model.beta < 0
    assert {key: value for key, value in entry.items() if key != "beta"} == parent_entry[env_id]  # rl_zoo3's, plus beta
    assert (model.gamma, model.batch_size) == (entry.get("gamma", 0.99), entry.get("batch_size", 256))
    if algo == "rsddpg":  # DDPG's settings of TD3's tricks
        assert (model.policy_delay, model.target_noise_clip, len(model.critic.q_networks)) == (1, 0.0, 1)


@pytest.mark.slow
@pytest.mark.parametrize("env_id", list(yaml.safe_load((ROOT / "zoo_configs" / "rsdqn.yml").read_text())))
def test_every_rsdqn_entry_builds_an_rsdqn_model_through_the_zoo_from_the_shipped_config(env_id, tmp_path, monkeypatch):
    import rl_zoo3.exp_manager

    built = {}
    monkeypatch.setattr(rl_zoo3.exp_manager.ExperimentManager, "learn", lambda self, model: built.setdefault("model", model))
    packages = ["--gym-packages", "highway_env"] if env_id.startswith("highway") else []  # what registers it
    zoo.main(["train", "--algo", "rsdqn", "--env", env_id, "-f", str(tmp_path), "--eval-freq", "-1", "--seed", "0", *packages])
    model, entry = built["model"], yaml.safe_load((ROOT / "zoo_configs" / "rsdqn.yml").read_text())[env_id]
    assert type(model) is RSDQN and model.beta == entry["beta"] and model.beta < 0
    assert (model.target_update_interval, model.gamma, model.batch_size) == (
        entry["target_update_interval"], entry["gamma"], entry["batch_size"]
    )  # fmt: skip


QUANTILE_MEMBERS = [
    (algo, env_id)
    for algo in ("rsqrdqn", "rstqc")
    for env_id in yaml.safe_load((ROOT / "zoo_configs" / f"{algo}.yml").read_text())
]


@pytest.mark.slow
@pytest.mark.parametrize(("algo", "env_id"), QUANTILE_MEMBERS)
def test_every_rsqrdqn_and_rstqc_entry_is_rl_zoo3s_plus_beta_and_builds_its_model(algo, env_id, tmp_path, monkeypatch):
    import rl_zoo3.exp_manager

    from sb3_rsreinforce import RSQRDQN, RSTQC

    built = {}
    monkeypatch.setattr(rl_zoo3.exp_manager.ExperimentManager, "learn", lambda self, model: built.setdefault("model", model))
    zoo.main(["train", "--algo", algo, "--env", env_id, "-f", str(tmp_path), "--eval-freq", "-1", "--seed", "0"])
    model, entry = built["model"], yaml.safe_load((ROOT / "zoo_configs" / f"{algo}.yml").read_text())[env_id]
    parent = algo.removeprefix("rs")
    parent_entry = yaml.safe_load((Path(rl_zoo3.exp_manager.__file__).parent / "hyperparams" / f"{parent}.yml").read_text())
    assert type(model) is {"rsqrdqn": RSQRDQN, "rstqc": RSTQC}[algo] and model.beta == entry["beta"] < 0
    assert {key: value for key, value in entry.items() if key != "beta"} == parent_entry[env_id]  # rl_zoo3's, plus beta
    if algo == "rsqrdqn":
        assert model.n_quantiles == int(entry["policy_kwargs"].split("n_quantiles=")[1].rstrip(")"))
        assert model.target_update_interval == entry["target_update_interval"]


@pytest.mark.parametrize("algo", ["rsqrdqn", "rstqc"])
def test_the_quantile_members_samplers_are_their_parents_plus_beta(algo):
    from sb3_rsreinforce import RSQRDQN, RSTQC

    common = {"one_minus_gamma": 0.01, "learning_rate": 1e-3, "batch_size_pow": 6, "net_arch": "small"}
    own = (
        {"n_quantiles": 25, "exploration_final_eps": 0.05, "exploration_fraction": 0.2, "target_update_interval": 500,
         "train_freq": 4, "subsample_steps": 2}
        if algo == "rsqrdqn"
        else {"train_freq": 8, "tau": 0.01, "n_quantiles": 25, "top_quantiles_to_drop_per_net": 2}
    )  # fmt: skip
    trial = optuna.trial.FixedTrial({"beta_sign": "negative", "abs_beta": 0.05, **common, **own})
    params = zoo.samplers()[algo](trial, n_actions=2, n_envs=1, additional_args={"using_her_replay_buffer": False})
    assert params["beta"] == -0.05 and params["policy_kwargs"]["n_quantiles"] == 25
    assert zoo.converters()[algo](trial.params) == params  # what --trial-id trains
    RSQRDQN("MlpPolicy", "CartPole-v1", **params) if algo == "rsqrdqn" else RSTQC("MlpPolicy", "Pendulum-v1", **params)


def zoo_entries():
    for path in CONFIGS:
        for env_id in yaml.safe_load(path.read_text()):
            yield pytest.param(path, env_id, id=f"{path.relative_to(ROOT / 'zoo_configs')}:{env_id}")


@pytest.mark.slow
@pytest.mark.parametrize(("config", "env_id"), list(zoo_entries()))
def test_every_yaml_entry_builds_a_model_through_the_zoo(config, env_id, tmp_path, monkeypatch):
    import rl_zoo3.exp_manager

    built = {}
    monkeypatch.setattr(rl_zoo3.exp_manager.ExperimentManager, "learn", lambda self, model: built.setdefault("model", model))
    zoo.main(["train", "--env", env_id, "--conf-file", str(config), "-f", str(tmp_path), "--eval-freq", "-1", "--seed", "0"])
    model = built["model"]
    entry = yaml.safe_load(config.read_text())[env_id]
    assert isinstance(model, RSReinforce) and model.beta == entry["beta"]
    assert model.baseline == check_baseline(entry.get("baseline", "beta")) and model.n_episodes == entry["n_episodes"]
    assert isinstance(model.learning_rate, ConstantSchedule | float) or callable(model.learning_rate)
    assert model._vec_normalize_env is None or not model._vec_normalize_env.norm_reward


def test_shipped_configs_cover_the_promised_envs():
    shipped = yaml.safe_load((ROOT / "zoo_configs" / "rsreinforce.yml").read_text())
    assert {"CartPole-v1", "Acrobot-v1", "MountainCar-v0", "LunarLander-v3", "Pendulum-v1"} <= set(shipped)
    # The path found is the repository's file here (an editable install) and the package data in an installed
    # wheel (tests/test_install.py): the same bytes either way.
    assert zoo.config_path().read_bytes() == (ROOT / "zoo_configs" / "rsreinforce.yml").read_bytes()
    with pytest.raises(FileNotFoundError, match=r"no shipped zoo config named 'nope\.yml'"):
        zoo.config_path("nope.yml")


CARTPOLE = {"policy": "MlpPolicy", "n_timesteps": 100}
BAD_ENTRIES = {
    "unknown-env": ({"NoSuchEnv-v9": CARTPOLE}, "NoSuchEnv-v9 not found in gym registry"),
    "infinite-beta": ({"CartPole-v1": {**CARTPOLE, "beta": float("inf")}}, "beta must be a finite"),
    "string-beta": ({"CartPole-v1": {**CARTPOLE, "beta": "high"}}, "beta must be a finite real"),
    "unknown-key": ({"CartPole-v1": {**CARTPOLE, "betta": 0.1}}, "unexpected keyword argument 'betta'"),
}


@pytest.mark.slow
def test_bad_yaml_gives_one_line_from_the_console_script(tmp_path):
    entry, message = BAD_ENTRIES["unknown-env"]
    (tmp_path / "bad.yml").write_text(yaml.safe_dump(entry))
    args = ["--env", "NoSuchEnv-v9", "--conf-file", str(tmp_path / "bad.yml"), "-f", str(tmp_path)]
    result = run_zoo("train", *args, cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr[-3000:]
    assert result.stderr.strip().splitlines()[-1].startswith("rsreinforce-zoo train: error: ") and message in result.stderr


@pytest.mark.parametrize("case", list(BAD_ENTRIES))
def test_bad_yaml_gives_a_clear_error(case, tmp_path, capsys):
    entry, message = BAD_ENTRIES[case]
    config = tmp_path / "bad.yml"
    config.write_text(yaml.safe_dump(entry))
    with pytest.raises(SystemExit) as info:
        zoo.main(["train", "--env", next(iter(entry)), "--conf-file", str(config), "-f", str(tmp_path), "--eval-freq", "-1"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err, err[-3000:]
    assert not list(tmp_path.glob("*/*_[0-9]*")), "a failed train left an experiment folder without a model"


BAD_COMMANDS = {
    "malformed-yaml": (["--conf-file", "{bad}"], "ScannerError: while scanning a quoted scalar"),
    "unreadable-param": (["-params", "beta:abc"], "-params beta:abc: the value 'abc' is not a Python expression"),
    "param-without-value": (["--env-kwargs", "enable_wind"], "--env-kwargs takes key:value entries"),
    "negative-budget": (["-n", "-5"], "-n/--n-timesteps must be a positive number of steps, got -5"),
    "zero-budget": (["--n-timesteps=0"], "-n/--n-timesteps must be a positive number of steps, got 0"),
}


@pytest.mark.parametrize("case", list(BAD_COMMANDS))
def test_bad_command_lines_give_one_line_and_exit_code_2(case, tmp_path, capsys):
    (tmp_path / "bad.yml").write_text('CartPole-v1:\n  n_timesteps: 1000\n  policy: "MlpPolicy\n')
    args, message = BAD_COMMANDS[case]
    args = [arg.format(bad=tmp_path / "bad.yml") for arg in args]
    with pytest.raises(SystemExit) as info:
        zoo.main(["train", "--algo", "rsppo", "-f", str(tmp_path), "--eval-freq", "-1", *args])
    [line] = capsys.readouterr().err.strip().splitlines()
    assert info.value.code == 2 and line.startswith("rsreinforce-zoo train: error: ") and message in line, line
    assert not (tmp_path / "rsppo").exists() or not list((tmp_path / "rsppo").iterdir())


USAGE_ERRORS = {
    "not-a-number": ("train", ["-n", "abc"], "argument -n/--n-timesteps: invalid int value: 'abc'"),
    "misspelt-algo": ("train", ["--algo", "rsppoo"], "argument --algo: invalid choice: 'rsppoo'; did you mean rsppo?"),
    "unknown-flag": ("train", ["--no-such-flag"], "unrecognized arguments: --no-such-flag"),
    "enjoy-bad-algo": ("enjoy", ["--algo", "rsdq"], "invalid choice: 'rsdq'; did you mean rsdqn?"),
    "choose-beta-bad-risk": ("choose-beta", ["--env", "CartPole-v1", "--risk", "x"], "argument --risk: invalid choice: 'x'"),
    "risk-eval-no-env": ("risk-eval", ["--nope"], "the following arguments are required: --env"),
}


@pytest.mark.parametrize("case", list(USAGE_ERRORS))
def test_argparse_errors_of_every_command_are_one_line_and_exit_code_2(case, tmp_path, capsys):
    command, args, message = USAGE_ERRORS[case]
    with pytest.raises(SystemExit) as info:
        zoo.main([command, "-f", str(tmp_path), *args] if command in ("train", "enjoy") else [command, *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert info.value.code == 2 and len(err) == 1 and err[0].startswith(f"rsreinforce-zoo {command}: error: "), err
    assert message in err[0], err[0]
    assert not (tmp_path / "rsppoo").exists() and not (tmp_path / "rsreinforce").exists()


def test_enjoy_without_a_trained_model_says_to_train_first(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        zoo.main(["enjoy", "--algo", "rsppo", "--env", "CartPole-v1", "-f", str(tmp_path), "--no-render"])
    [line] = capsys.readouterr().err.strip().splitlines()
    assert info.value.code == 2 and line.endswith("; train one first: rsreinforce-zoo train --algo rsppo --env ENV -f FOLDER")


def test_the_rsreinforce_sampler_can_draw_every_baseline_the_default_among_them():
    import inspect

    assert inspect.signature(RSReinforce).parameters["baseline"].default in zoo.hyperparams.BASELINES
    drawn = set()
    for seed in range(30):
        trial = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=seed)).ask()
        drawn.add(zoo.samplers()["rsreinforce"](trial, n_actions=2, n_envs=1, additional_args={})["baseline"])
    assert drawn == {"beta", "none", "value"}


def test_a_failed_train_removes_its_experiment_folder_and_the_latest_experiment_is_the_last_model(tmp_path, capsys):
    (tmp_path / "rsppo" / "CartPole-v1_1").mkdir(parents=True)
    (tmp_path / "rsppo" / "CartPole-v1_1" / "CartPole-v1.zip").write_bytes(b"a model")  # an earlier, good experiment
    with pytest.raises(SystemExit) as info:
        zoo.main(["train", "--algo", "rsppo", "-f", str(tmp_path), "--eval-freq", "-1", "-n", "64", "-params", "betta:1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert info.value.code == 2 and err[0].endswith("unexpected keyword argument 'betta'; did you mean beta?")
    removed = tmp_path / "rsppo" / "CartPole-v1_2"
    assert err[1] == f"rsreinforce-zoo train: removed {removed}: no model was saved (its Monitor files had recorded 0 steps)"
    assert sorted(path.name for path in (tmp_path / "rsppo").iterdir()) == ["CartPole-v1_1"]
    from rl_zoo3.utils import get_latest_run_id

    assert get_latest_run_id(str(tmp_path / "rsppo"), "CartPole-v1") == 1  # what enjoy and risk-eval load


def test_a_training_stopped_by_the_guard_is_one_line_and_exit_code_1(tmp_path, capsys):
    args = ["train", "--algo", "rsreinforce", "-f", str(tmp_path), "--eval-freq", "-1", "-n", "2000", "--seed", "0"]
    with pytest.raises(SystemExit) as info:  # beta * R of about 1000 at beta 50: out of float32's range
        zoo.main([*args, "-params", "beta:50.0", "n_episodes:2"])
    err = capsys.readouterr().err
    assert info.value.code == 1 and "Traceback" not in err
    guard = [line for line in err.splitlines() if line.startswith("rsreinforce-zoo train: error: ExponentialWeightError: ")]
    assert len(guard) == 1 and "overflow (beta=50.0" in guard[0]
    assert int(zoo.REMOVED.findall(err)[-1]) > 0 and not (tmp_path / "rsreinforce").exists()  # nor an empty algo folder


def test_risk_eval_names_a_misspelled_env_and_the_closest_registered_one(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        zoo.main(["risk-eval", "--algo", "rsppo", "--env", "Acrobat-v1", "-f", str(tmp_path)])
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert info.value.code == 2
    assert last.endswith("--env Acrobat-v1: no such env in gymnasium's registry; did you mean Acrobot-v1?")


def test_monitored_steps_counts_the_finished_episodes_of_every_monitor_file(tmp_path):
    assert zoo.monitored_steps(tmp_path) == 0
    for name, lengths in (("0.monitor.csv", (70, 130)), ("1.monitor.csv", (60, 140, 25))):
        rows = "".join(f"-100.5,{length},0.1\n" for length in lengths)
        (tmp_path / name).write_text('#{"t_start": 0, "env_id": "LunarLander-v3"}\nr,l,t\n' + rows)
    assert zoo.monitored_steps(tmp_path) == 425


def test_help_is_plain_text_not_rest(capsys):
    zoo.main(["--help"])
    out = capsys.readouterr().out
    assert "rsreinforce-zoo train --algo rsppo --env LunarLander-v3 -f logs" in out and "register adds our" in out
    assert "``" not in out and ":func:" not in out and "::" not in out


def test_train_and_enjoy_get_one_torch_thread_unless_asked(monkeypatch):
    seen = []
    monkeypatch.setattr("rl_zoo3.train.train", lambda: seen.append(list(sys.argv)))
    zoo.main(["train", "--env", "CartPole-v1"])
    zoo.main(["train", "--env", "CartPole-v1", "--num-threads", "2"])
    assert seen[0][-2:] != ["--num-threads", "2"] and seen[0][seen[0].index("--num-threads") + 1] == "1"
    assert seen[1].count("--num-threads") == 1 and seen[1][seen[1].index("--num-threads") + 1] == "2"


def test_unknown_subcommand_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as info:
        zoo.main(["fly"])
    assert info.value.code == 2 and "unknown command 'fly'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        zoo.main(["trian"])
    assert info.value.code == 2 and capsys.readouterr().err.strip().endswith("unknown command 'trian'; did you mean train?")


@pytest.mark.slow
def test_python_dash_m_entry_point(monkeypatch, capsys):
    # What `python -m sb3_rsreinforce.zoo --help` does, in this process (a new interpreter would spend 3 s importing torch)
    monkeypatch.setattr(sys, "argv", ["python -m sb3_rsreinforce.zoo", "--help"])
    runpy.run_module("sb3_rsreinforce.zoo", run_name="__main__", alter_sys=True)  # returns: exit code 0
    out = capsys.readouterr().out
    assert out.startswith("usage: rsreinforce-zoo {train,") and "record-video" in out


@pytest.fixture(scope="module")
def ppo_by_rl_zoo3(tmp_path_factory) -> Path:
    """A PPO model trained by plain rl_zoo3 (not our command), with VecNormalize statistics."""
    from rl_zoo3.train import train

    folder = tmp_path_factory.mktemp("ppo")
    argv = ["rl_zoo3.train", "--algo", "ppo", "--env", "CartPole-v1", "-n", "1000", "-f", str(folder)]
    argv += ["--seed", "0", "--eval-freq", "-1", "-params", "normalize:True", "n_envs:2"]
    with pytest.MonkeyPatch.context() as patch:  # rl_zoo3's own train() in this process, as `python -m rl_zoo3.train`
        patch.setattr(sys, "argv", argv)
        patch.chdir(folder)
        train()
    return folder


@pytest.mark.slow
def test_risk_eval_loads_rl_zoo3_models_with_their_vecnormalize_statistics(ppo_by_rl_zoo3):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_rsreinforce import risk_eval

    zoo.register()
    model, env = risk_eval.load("ppo", "CartPole-v1", str(ppo_by_rl_zoo3), 0, {"length": 2.0}, seed=0)
    saved = VecNormalize.load(str(ppo_by_rl_zoo3 / "ppo" / "CartPole-v1_1" / "CartPole-v1" / "vecnormalize.pkl"), env)
    assert isinstance(model, PPO) and isinstance(env, VecNormalize) and not env.training and not env.norm_reward
    np.testing.assert_array_equal(env.obs_rms.mean, saved.obs_rms.mean)
    assert env.get_attr("length") == [2.0] and env.get_attr("polemass_length") == [pytest.approx(0.2)]
    # The same test env on gymnasium's native vector env: the statistics and the perturbed physics carry over.
    _, vector = risk_eval.load(
        "ppo", "CartPole-v1", str(ppo_by_rl_zoo3), 0, {"length": 2.0}, seed=0, n_envs=4, vec_env="gymnasium"
    )
    assert isinstance(vector, VecNormalize) and type(vector.unwrapped.vector_env).__name__ == "CartPoleVectorEnv"
    np.testing.assert_array_equal(vector.obs_rms.mean, saved.obs_rms.mean)
    assert vector.get_attr("length") == [2.0] * 4 and vector.get_attr("polemass_length") == [pytest.approx(0.2)] * 4
    with pytest.raises(ValueError, match="vec_env must be one of dummy, gymnasium, got 'subproc'"):
        risk_eval.load("ppo", "CartPole-v1", str(ppo_by_rl_zoo3), 0, {}, seed=0, vec_env="subproc")


@pytest.fixture(scope="module")
def rsppo_trained(tmp_path_factory) -> Path:
    """An RSPPO model trained through our zoo command from the shipped rsppo.yml (beta -0.02 here), one rollout."""
    folder = tmp_path_factory.mktemp("rsppo")
    args = ["--algo", "rsppo", "--env", "CartPole-v1", "-n", "256", "-f", str(folder), "--seed", "0", "--eval-freq", "-1"]
    zoo.main(["train", *args, "-params", "beta:-0.02"])
    return folder


@pytest.mark.slow
def test_risk_eval_compares_models_on_one_figure(trained, ppo_by_rl_zoo3, rsppo_trained, tmp_path, monkeypatch, capsys):
    algos = ("rsreinforce", "ppo", "rsppo")
    args = ["--algo", *algos, "-f", str(trained), str(ppo_by_rl_zoo3), str(rsppo_trained), "--env", "CartPole-v1"]
    args += ["-n", "5", "--perturb", "length=0.25,0.5,2", "-o", str(tmp_path / "out")]  # nominal: 0.5 (half the pole)
    monkeypatch.chdir(tmp_path)  # in this process (the console script: the one-line error tests)
    zoo.main(["risk-eval", *args])
    out = capsys.readouterr().out
    report = json.loads((tmp_path / "out" / "risk_eval.json").read_text())
    rows = {(row["model"].split(" ")[0], row["setting"]): row for row in report["results"]}
    # length=0.5 is the env's own: the nominal setting, evaluated once
    assert set(rows) == {(algo, s) for algo in algos for s in ("nominal", "length=0.25", "length=2")}
    assert len(report["results"]) == 9 and report["nominal"] == {"length": 0.5}
    # exp 0 means the latest; the label names the experiment it resolved to, and says so once per model
    folders = dict(zip(algos, (trained, ppo_by_rl_zoo3, rsppo_trained), strict=True))
    latest = {
        algo: max(int(p.name.rsplit("_", 1)[1]) for p in (folder / algo).glob("CartPole-v1_*"))
        for algo, folder in folders.items()
    }
    for row in report["results"]:
        assert row["exp_id"] == latest[row["algo"]] and row["model"].endswith(f"exp {latest[row['algo']]})")
    assert [line for line in out.splitlines() if "experiment" in line.lower()] == [
        f"{algo}: experiment {latest[algo]} of {folder}/{algo} (the latest)" for algo, folder in folders.items()
    ]
    assert all(row["report"]["n_episodes"] == 5 for row in rows.values())
    assert set(rows["rsreinforce", "nominal"]["report"]["certainty_equivalent"]) == {"-0.01"}  # the model's own beta
    assert set(rows["rsppo", "nominal"]["report"]["certainty_equivalent"]) == {"-0.02"}
    assert rows["ppo", "length=2"]["perturbation"] == {"length": 2.0}
    nominal = rows["rsreinforce", "nominal"]["report"]
    assert f"| {nominal['mean']:.1f} |" in out  # the printed table holds the JSON's numbers
    assert (tmp_path / "out" / "risk_eval.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_risk_eval_of_several_models_draws_the_frontier_with_seed_intervals_and_failure_rates(
    trained, rsppo_trained, tmp_path, monkeypatch
):
    args = ["--algo", "rsppo", "--env", "CartPole-v1", "-n", "256", "-f", str(rsppo_trained), "--seed", "1"]
    zoo.main(["train", *args, "--eval-freq", "-1", "-params", "beta:-0.02"])  # a second seed: exp 2
    monkeypatch.chdir(tmp_path)
    models = ["--algo", "rsreinforce", "rsppo", "rsppo", "-f", str(trained), str(rsppo_trained), str(rsppo_trained)]
    models += ["--exp-id", "0", "1", "2", "--env", "CartPole-v1", "-n", "6", "--failure-below", "20", "-o", "out"]
    zoo.main(["risk-eval", *models])
    report = json.loads((tmp_path / "out" / "risk_eval.json").read_text())
    frontier = report["frontier"]
    assert frontier["alpha"] == 0.1 and frontier["failure"] == "return < 20"
    one, two = frontier["points"]
    assert (one["label"], one["seeds"], two["label"], two["seeds"]) == ("rsreinforce, beta=-0.01", 1, "rsppo, beta=-0.02", 2)
    seeds = [row["report"] for row in report["results"] if row["algo"] == "rsppo"]
    means = sorted(r["mean"] for r in seeds)
    assert two["mean"]["iqm"] == pytest.approx(np.mean(means)) and (two["mean"]["ci_low"], two["mean"]["ci_high"]) == (
        pytest.approx(means[0]),
        pytest.approx(means[1]),
    )  # two seeds: the IQM is their mean, and the bootstrap's interval spans them
    rates = [np.mean(np.array(r["returns"]) < 20) for r in seeds]
    assert two["failure_rate"]["iqm"] == pytest.approx(np.mean(rates))
    [rsreinforce] = [row["report"] for row in report["results"] if row["algo"] == "rsreinforce"]
    assert one["cvar"]["iqm"] == one["cvar"]["ci_low"] == rsreinforce["cvar"]["0.1"]  # one seed: no interval
    assert (tmp_path / "out" / "frontier.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    zoo.main(["risk-eval", "--algo", "rsreinforce", "-f", str(trained), "--env", "CartPole-v1", "-n", "2", "-o", "one"])
    assert "frontier" not in json.loads((tmp_path / "one" / "risk_eval.json").read_text())  # one model: no frontier
    assert not (tmp_path / "one" / "frontier.png").exists()


@pytest.mark.slow
def test_risk_eval_rejects_an_unknown_perturbation_in_one_line(trained, tmp_path, monkeypatch, capsys):
    # In this process (the console script's one-line errors: test_bad_yaml_gives_one_line_from_the_console_script).
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as info:
        zoo.main(["risk-eval", "--env", "CartPole-v1", "-f", str(trained), "-n", "2", "--perturb", "pole=2"])
    [line] = capsys.readouterr().err.strip().splitlines()[-1:]
    assert info.value.code == 2 and line.startswith("rsreinforce-zoo risk-eval: error: ValueError: CartPoleEnv")
    assert "valid: length, masspole" in line


@pytest.mark.slow
@pytest.mark.parametrize(("algo", "env_id"), [("rsdqn", "CartPole-v1"), ("rssac", "Pendulum-v1")])
def test_an_off_policy_model_trained_through_the_zoo_is_risk_evaluated_at_its_own_beta(algo, env_id, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # in this process: the console script is tested with rsreinforce's models
    train = ["train", "--algo", algo, "--env", env_id, "-n", "300", "-f", "logs", "--seed", "0", "--eval-freq", "-1"]
    zoo.main([*train, "-params", "learning_starts:200"])
    zoo.main(["risk-eval", "--algo", algo, "--env", env_id, "-f", "logs", "-n", "3", "-o", "out"])
    [row] = json.loads((tmp_path / "out" / "risk_eval.json").read_text())["results"]
    assert row["model"] == f"{algo} (exp 1)" and set(row["report"]["certainty_equivalent"]) == {"-0.01"}  # the YAML's
