"""
The paper's experiments, reproduced with RSReinforce itself: many seeds, worker processes, resumable.

    python -m rsreinforce_experiments reproduce --env CartPole --seeds 20 --episodes 2000 --workers 2 \\
        --out runs/paper --arms rs reinforce reinforce_value reinforce_const sweep --betas -1 -0.1 -0.01 0.01 0.1 1

Arms (the paper's protocol, from ``rsreinforce_experiments/zoo_configs/paper/*.yml``: 16 ReLU units, plain Adam,
lr 0.01, gamma 0.99, 10 episodes per update):

- ``rs``: risk-sensitive REINFORCE with the paper's beta (-0.01 on CartPole, +0.01 on Acrobot);
- ``reinforce``: beta = 0;
- ``reinforce_value``: beta = 0 with a learned value baseline;
- ``reinforce_const``: beta = 0 with the constant baseline -1/beta of the paper's beta;
- ``rs_rescaled``: ``rs`` with ``rescale_weights=True`` (each batch's weights divided by their largest magnitude):
  the same update direction, without the ``beta^2`` scale that puts the gradients near Adam's ``eps``;
- ``sweep``: risk-sensitive REINFORCE for every beta of ``--betas`` (Fig. 2), with ``rescale_weights=True``: the
  weights' scale ``|beta| * exp(beta * R)`` spans many orders of magnitude across the betas, and at the small end it
  falls below the optimizer's ``eps`` (SB3's Adam default, 1e-5), which would slow small betas for a reason that has
  nothing to do with risk. One positive factor per batch leaves each update's direction as it is (and no beta can
  overflow).

``CartPole`` is CartPole-v1 capped at 200 steps (the paper's CartPole-v0), ``Acrobot`` is ``Acrobot-v1``. Training
stops after exactly ``--episodes`` episodes (a multiple of ``--episodes-per-update``, 10 by default; 1 is
Algorithm 1 as written, and ``--adam-eps 1e-8`` the authors' optimizer setting). Each finished run is written
atomically to ``OUT/runs/<env>/<run>.json``; rerunning into the same ``OUT`` skips finished runs and redoes partial
or corrupt ones. Then ``OUT`` gets ``results.csv``, ``learning_curves.png``, ``beta_sweep.png`` (when the sweep ran),
``summary.json`` and ``summary.md``.

``one-episode`` is this study with Algorithm 1's batch and the authors' optimizer by default
(``--episodes-per-update 1 --adam-eps 1e-8``): benchmark 2c.
"""

import argparse
import csv
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from torch import nn

from sb3_rsreinforce.common.options import LOSS_NORMALIZATIONS
from sb3_rsreinforce.common.vec_env import VEC_ENVS
from rsreinforce_experiments.runner import add_seed_arguments, seed_range, write_summary
from rsreinforce_experiments.statistics import bootstrap_band, episodes_to_threshold, iqm_with_interval, moving_average

HELP = "the paper's protocol (CartPole, Acrobot; Fig. 2's beta sweep)"
OUT = "runs/paper"
EXTRAS: tuple[tuple[str, tuple[str, ...]], ...] = ()

ENVS = {"CartPole": "CartPole-v0", "Acrobot": "Acrobot-v1"}
"""The paper's env ids, the keys of the paper configs."""
PAPER_BETA = {"CartPole": -0.01, "Acrobot": 0.01}
THRESHOLD = {"CartPole": 195.0, "Acrobot": -100.0}
ARMS = ("rs", "reinforce", "reinforce_value", "reinforce_const", "rs_rescaled", "sweep")
RS_ARMS = ("rs", "rs_rescaled", "sweep")  # run zoo_configs/paper/rs.yml
RESCALED_ARMS = ("rs_rescaled", "sweep")  # with rescale_weights=True


def paper_config(arm_file: str) -> Path:
    """
    :param arm_file: one of the paper's arms, ``"rs"``, ``"reinforce"``, ``"reinforce_value"`` or ``"reinforce_const"``
    :return: its zoo config, ``rsreinforce_experiments/zoo_configs/paper/<arm_file>.yml`` (package data)
    """
    return Path(__file__).resolve().parents[1] / "zoo_configs" / "paper" / f"{arm_file}.yml"


DEFAULT_BETAS = (-1.0, -0.1, -0.01, -0.001, 0.001, 0.01, 0.1, 1.0)
EPISODES_PER_UPDATE = 10
"""The paper's batch (Sec. V-B); Algorithm 1 as written, and the authors' published result files, use 1."""
ADAM_EPS = 1e-5
"""SB3's eps for Adam, the runner's default; the authors' code uses PyTorch's default, 1e-8."""


GROUP_COLUMNS = ("env", "arm", "beta", "loss_normalization", "episodes_per_update", "adam_eps", "vec_env")
"""The run fields that tell the groups of runs apart (a group's runs differ only by seed)."""


def group_key(row: dict[str, Any]) -> tuple[str, str, float, str, int, float, str]:
    """A ``results.csv`` row's group (its :data:`GROUP_COLUMNS`, typed: the CSV holds strings)."""
    return (
        row["env"],
        row["arm"],
        float(row["beta"]),
        row["loss_normalization"],
        int(row["episodes_per_update"]),
        float(row["adam_eps"]),
        row["vec_env"],
    )


GYMNASIUM_IDS = {"CartPole": "CartPole-v1", "Acrobot": "Acrobot-v1"}
"""The gymnasium env of each of the paper's envs (CartPole-v1 with CartPole-v0's 200-step limit)."""


def make_env(env: str, vec_env: str = "dummy", n_envs: int = 1) -> Any:
    """
    The env of a run: ``CartPole`` is CartPole-v1 with the 200-step limit of the paper's CartPole-v0 (the same
    dynamics, without gymnasium's deprecation warning for v0), ``Acrobot`` is Acrobot-v1. With ``vec_env="gymnasium"``
    their native vector envs (gymnasium's CartPole, our batched Acrobot), ``n_envs`` of them.

    :param env: ``"CartPole"`` or ``"Acrobot"``
    :param vec_env: one of ``VEC_ENVS``
    :param n_envs: the vector env's size
    """
    limit: dict[str, Any] = {"max_episode_steps": 200} if env == "CartPole" else {}
    if vec_env == "gymnasium":
        from sb3_rsreinforce import make_gymnasium_vec_env

        return make_gymnasium_vec_env(GYMNASIUM_IDS[env], n_envs, "vector_entry_point", env_kwargs=limit)
    return gym.make(GYMNASIUM_IDS[env], **limit)


@dataclass(frozen=True)
class RunSpec:
    """One training run of the experiment."""

    env: str
    arm: str
    beta: float
    loss_normalization: str
    seed: int
    episodes: int
    episodes_per_update: int = EPISODES_PER_UPDATE
    adam_eps: float = ADAM_EPS
    vec_env: str = "dummy"
    """How the run collects its batch, one of ``VEC_ENVS``: one env, episode after episode (SB3's DummyVecEnv of one),
    or one native vector env of ``episodes_per_update`` envs, one episode each (:class:`~sb3_rsreinforce.GymnasiumVecEnv`)."""

    @property
    def name(self) -> str:
        batch = "" if self.episodes_per_update == EPISODES_PER_UPDATE else f"__{self.episodes_per_update}ep"
        eps = "" if self.adam_eps == ADAM_EPS else f"__eps{self.adam_eps:g}"
        vec = "" if self.vec_env == "dummy" else f"__{self.vec_env}"
        return f"{self.arm}__beta{self.beta:+g}__{self.loss_normalization}{batch}{eps}{vec}__seed{self.seed}"

    def path(self, out: Path) -> Path:
        return out / "runs" / self.env / f"{self.name}.json"

    def train(self, out: Path) -> dict[str, Any]:
        return train_run(self)

    def is_complete(self, record: dict[str, Any]) -> bool:
        return all(len(record.get(key, [])) == self.episodes for key in ("returns", "lengths", "timesteps"))


def arm_kwargs(spec: RunSpec) -> dict[str, Any]:
    """RSReinforce keyword arguments of a run: its arm's paper config, with the run's beta and normalisation."""
    import yaml  # the experiments extra (checked by the command line before anything runs)

    arm_file = "rs" if spec.arm in RS_ARMS else spec.arm
    entry = dict(yaml.safe_load(paper_config(arm_file).read_text())[ENVS[spec.env]])
    for key in ("n_envs", "n_timesteps", "normalize", "callback"):  # the zoo's keys, not RSReinforce's
        entry.pop(key, None)
    entry["policy_kwargs"] = eval(entry["policy_kwargs"], {"dict": dict, "nn": nn})  # the zoo's own string format
    entry["policy_kwargs"]["optimizer_kwargs"] = {**entry["policy_kwargs"].get("optimizer_kwargs", {}), "eps": spec.adam_eps}
    entry["n_episodes"] = spec.episodes_per_update
    entry["beta"] = spec.beta
    entry["loss_normalization"] = spec.loss_normalization
    entry["rescale_weights"] = spec.arm in RESCALED_ARMS
    return entry


RUN = RunSpec
CSV_COLUMNS = (*GROUP_COLUMNS, "seed", "episode", "return", "length", "timesteps")


class EpisodeRecorder(BaseCallback):
    """
    Keeps (return, length, timesteps) of every episode of the batches that the Monitor reports, in order. With
    several envs, an env whose batch episode has ended steps on until the others' end: those episodes are not in the
    batch (RSReinforce's ``recording``), and they are left out.
    """

    def __init__(self) -> None:
        super().__init__()
        self.episodes: list[tuple[float, int, int]] = []

    def _on_step(self) -> bool:
        recording = self.locals.get("recording")
        for index, info in enumerate(self.locals["infos"]):
            if "episode" in info and (recording is None or recording[index]):
                self.episodes.append((float(info["episode"]["r"]), int(info["episode"]["l"]), self.num_timesteps))
        return True


def train_run(spec: RunSpec) -> dict[str, Any]:
    """Train one run and return its record (config and per-episode results)."""
    import torch as th

    from sb3_rsreinforce import RSReinforce
    from sb3_rsreinforce.callbacks import StopAfterEpisodes

    th.set_num_threads(1)
    kwargs = arm_kwargs(spec)
    model = RSReinforce(env=make_env(spec.env, spec.vec_env, spec.episodes_per_update), seed=spec.seed, device="cpu", **kwargs)
    recorder = EpisodeRecorder()
    start = time.perf_counter()
    model.learn(total_timesteps=10**9, callback=[recorder, StopAfterEpisodes(spec.episodes)])
    episodes = recorder.episodes[: spec.episodes]
    if len(episodes) != spec.episodes:
        raise RuntimeError(f"{spec.name}: {len(episodes)} episodes recorded, {spec.episodes} expected")
    return {
        "spec": asdict(spec),
        "kwargs": {key: value for key, value in kwargs.items() if key != "policy_kwargs"},
        "updates": model._n_updates,
        "seconds": round(time.perf_counter() - start, 2),
        "returns": [e[0] for e in episodes],
        "lengths": [e[1] for e in episodes],
        "timesteps": [e[2] for e in episodes],
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The protocol's options: envs, arms, betas of the sweep, loss normalisations, batch, Adam's eps, budget."""
    parser.add_argument("--env", nargs="+", choices=sorted(ENVS), default=["CartPole"])
    add_seed_arguments(parser, 20)
    parser.add_argument("--episodes", type=int, default=2000, help="episodes per run, a multiple of the batch")
    parser.add_argument("--arms", nargs="+", choices=ARMS, default=["rs", "reinforce", "reinforce_value", "reinforce_const"])
    parser.add_argument("--betas", nargs="+", type=float, default=list(DEFAULT_BETAS), help="betas of the sweep arm")
    parser.add_argument(
        "--loss-normalizations", nargs="+", choices=LOSS_NORMALIZATIONS, default=["step"], help="for every arm but the sweep"
    )
    parser.add_argument(
        "--episodes-per-update", type=int, default=EPISODES_PER_UPDATE, help="the batch (1: Algorithm 1 as written)"
    )
    parser.add_argument("--adam-eps", type=float, default=ADAM_EPS, help="Adam's eps (the authors' code: 1e-8)")
    parser.add_argument(
        "--vec-env", choices=VEC_ENVS, default="dummy", help="gymnasium: a batch's episodes side by side, natively batched"
    )


def runs(args: argparse.Namespace) -> list[RunSpec]:
    """
    Every run of the command line's arguments: per env, arm, beta, loss normalisation and seed, in seed order (all
    groups' seed 0 first), so that an interrupted sweep has runs of every group.

    :raises ValueError: if the batch, the episodes or Adam's eps is out of range
    """
    if args.episodes_per_update < 1:
        raise ValueError(f"--episodes-per-update must be >= 1, got {args.episodes_per_update}")
    if args.episodes < args.episodes_per_update or args.episodes % args.episodes_per_update:
        batch = args.episodes_per_update
        raise ValueError(f"--episodes must be a positive multiple of --episodes-per-update ({batch}), got {args.episodes}")
    if not (np.isfinite(args.adam_eps) and args.adam_eps > 0):
        raise ValueError(f"--adam-eps must be a positive number, got {args.adam_eps}")
    specs = []
    for seed in seed_range(args):
        for env in args.env:
            for arm in args.arms:
                betas = args.betas if arm == "sweep" else [PAPER_BETA[env] if arm in RS_ARMS else 0.0]
                normalizations = ["step"] if arm == "sweep" else args.loss_normalizations
                for beta in betas:
                    for normalization in normalizations:
                        spec = RunSpec(
                            env, arm, float(beta), normalization, seed, args.episodes, args.episodes_per_update, args.adam_eps,
                            args.vec_env,
                        )  # fmt: skip
                        specs.append(spec)
    return specs


def group_label(
    env: str,
    arm: str,
    beta: float,
    loss_normalization: str,
    episodes_per_update: int = EPISODES_PER_UPDATE,
    adam_eps: float = ADAM_EPS,
    vec_env: str = "dummy",
) -> str:
    """The summary's name of a group of runs, e.g. ``CartPole: rs (beta = -0.01, per-episode loss)``."""
    details = [f"beta = {beta:g}"]
    if arm == "reinforce_const":
        details.append(f"baseline {-1 / PAPER_BETA[env]:g}")
    if arm == "rs_rescaled":
        details.append("rescaled weights")
    if loss_normalization != "step":
        details.append("per-episode loss")
    if episodes_per_update != EPISODES_PER_UPDATE:
        details.append(f"{episodes_per_update} episode{'s' if episodes_per_update != 1 else ''} per update")
    if adam_eps != ADAM_EPS:
        details.append(f"Adam eps {adam_eps:g}")
    if vec_env != "dummy":
        details.append(f"{vec_env}'s vector env")
    return f"{env}: {arm} ({', '.join(details)})"


LAST = 200
"""The window of the last-200 columns."""


def last_window(values: Sequence[float | None]) -> dict[str, float] | None:
    """The IQM and interval of a last-200 metric over seeds, None when a run is shorter than the window."""
    return None if any(value is None for value in values) else iqm_with_interval(values)


def run_metrics(returns: np.ndarray, threshold: float) -> dict[str, float | int | None]:
    """Per-run metrics: mean over all episodes, mean and within-run std of the last 200 (None in a shorter run),
    episodes to threshold."""
    returns = np.asarray(returns, dtype=np.float64)
    last = returns[-LAST:]
    full = len(returns) >= LAST  # a shorter run has no last 200: None, not the mean again
    return {
        "mean": float(np.mean(returns)),
        "last200_mean": float(np.mean(last)) if full else None,
        "last200_std": float(np.std(last)) if full else None,
        "episodes_to_threshold": episodes_to_threshold(returns, threshold),
    }


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """
    Summary of ``results.csv`` rows, per group (:data:`GROUP_COLUMNS`): for each metric of :func:`run_metrics`, the
    IQM over seeds and its 95% bootstrap interval; for the episodes to threshold also the median over seeds and the
    number of seeds that never reach it (for the IQM, those count as the episode budget: a lower bound).
    """
    runs: dict[tuple, dict[int, list[float]]] = {}
    budget: dict[tuple, int] = {}
    for row in rows:
        key = group_key(row)
        runs.setdefault(key, {}).setdefault(int(row["seed"]), []).append(float(row["return"]))
    summary: dict[str, Any] = {}
    for key in sorted(runs):
        env = key[0]
        per_seed = {seed: run_metrics(np.array(values), THRESHOLD[env]) for seed, values in sorted(runs[key].items())}
        budget[key] = max(len(values) for values in runs[key].values())
        reach = [m["episodes_to_threshold"] for m in per_seed.values()]
        censored = [budget[key] if e is None else e for e in reach]
        never = sum(e is None for e in reach)
        median = float(np.median(censored)) if never <= len(reach) / 2 else None
        summary[group_label(*key)] = {
            "env": env,
            "arm": key[1],
            "beta": key[2],
            "loss_normalization": key[3],
            "episodes_per_update": key[4],
            "adam_eps": key[5],
            "vec_env": key[6],
            "seeds": len(per_seed),
            "episodes": budget[key],
            "mean": iqm_with_interval([m["mean"] for m in per_seed.values()]),
            "last200_mean": last_window([m["last200_mean"] for m in per_seed.values()]),
            "last200_std": last_window([m["last200_std"] for m in per_seed.values()]),
            "episodes_to_threshold": {
                "threshold": THRESHOLD[env],
                "median": median,
                "never": never,
                **iqm_with_interval(censored),
            },
            "per_seed": {str(seed): metrics for seed, metrics in per_seed.items()},
        }
    return summary


SMOOTHING = 20
REFERENCE_ROWS = [
    # The authors' own published result files (their later code: one-episode updates, lr 0.01), CartPole, 2000 eps.
    {"label": "authors' results, beta = 0", "mean": 141.0, "last200_mean": 188.5, "median_episodes": 1033, "seeds": 5},
    {"label": "authors' results, beta = -0.01", "mean": 162.0, "last200_mean": 195.9, "median_episodes": 713, "seeds": 9},
]


def _cell(metric: dict[str, float] | None, digits: int = 1) -> str:
    """``IQM [low, high]``, or a dash for a last-200 metric of runs shorter than 200 episodes."""
    if metric is None:
        return "-"
    return f"{metric['iqm']:.{digits}f} [{metric['ci_low']:.{digits}f}, {metric['ci_high']:.{digits}f}]"


def summary_markdown(summary: dict[str, Any]) -> str:
    lines = [
        "Per group: IQM over seeds [95% bootstrap interval over seeds]. 'Episodes to threshold': the first episode",
        "at which the 100-episode average return reaches the threshold (195 on CartPole, -100 on Acrobot); median over",
        "seeds ('> budget' when more than half never reach it), seeds that never do, and the IQM with never = budget.",
        "",
        "| group | seeds | mean return | last-200 mean | last-200 within-run std "
        "| episodes to threshold: median | never | IQM |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for label, group in summary.items():
        reach = group["episodes_to_threshold"]
        median = f"{reach['median']:.0f}" if reach["median"] is not None else f"> {group['episodes']}"
        lines.append(
            f"| {label} | {group['seeds']} | {_cell(group['mean'])} | {_cell(group['last200_mean'])} | "
            f"{_cell(group['last200_std'])} | {median} | {reach['never']} | {_cell(reach, 0)} |"
        )
    lines += [
        "",
        "Reference rows: the authors' own published result files (their later code, one-episode updates, lr 0.01),",
        "CartPole, 2000 episodes (means over their seeds, not IQMs):",
        "",
        "| reference | seeds | mean return | last-200 mean | median episodes to a 195 average |",
        "| --- | --- | --- | --- | --- |",
    ]
    for row in REFERENCE_ROWS:
        lines.append(f"| {row['label']} | {row['seeds']} | {row['mean']} | {row['last200_mean']} | {row['median_episodes']} |")
    return "\n".join(lines) + "\n"


def plot_curves(rows: list[dict[str, Any]], out: Path, sweep: bool) -> Path | None:
    """
    Mean return per episode (smoothed over 20 episodes) with a 95% bootstrap band over seeds, per group; a panel
    per env (each on its own y-scale: the envs' returns do not compare), the legend below the panels (never over the
    curves).

    :param rows: ``results.csv`` rows
    :param out: the output folder
    :param sweep: draw the beta sweep (``beta_sweep.png``) instead of the other arms (``learning_curves.png``)
    :return: the PNG written, or None when there are no runs of that kind (no file is written)
    """
    from matplotlib.figure import Figure

    curves: dict[str, dict[tuple, dict[int, list[float]]]] = {}
    for row in rows:
        if (row["arm"] == "sweep") != sweep:
            continue
        key = group_key(row)[1:]
        curves.setdefault(row["env"], {}).setdefault(key, {}).setdefault(int(row["seed"]), []).append(float(row["return"]))
    if not curves:
        return None
    envs = sorted(curves)
    # One colour per arm and options, the same in every panel (beta differs between envs, the arm does not).
    arms = sorted({(key[0], *key[2:]) for env in envs for key in curves[env]} if not sweep else {()})
    colours = {arm: f"C{index % 10}" for index, arm in enumerate(arms)}
    figure = Figure(figsize=(6.5 * len(envs), 5.5), layout="constrained")
    axes = figure.subplots(1, len(envs), squeeze=False)[0]
    for axis, env in zip(axes, envs, strict=True):
        for (arm, beta, *options), seeds in sorted(curves[env].items()):
            length = min(len(v) for v in seeds.values())
            smoothed = moving_average(np.array([v[:length] for v in seeds.values()]), SMOOTHING)
            low, high = bootstrap_band(smoothed)
            x = np.arange(1, length + 1)
            label = f"beta = {beta:g}" if sweep else group_label(env, arm, beta, *options).split(": ", 1)[1]
            n_seeds = f"{len(seeds)} seed{'s' if len(seeds) != 1 else ''}"
            arm_key = (arm, *options)
            colour = None if sweep else colours[arm_key]
            (line,) = axis.plot(x, smoothed.mean(axis=0), label=f"{env}: {label} ({n_seeds})", color=colour)
            axis.fill_between(x, low, high, color=line.get_color(), alpha=0.2)
        axis.set_title(f"{env}: {'risk-sensitive REINFORCE by beta' if sweep else 'arms'}")
        axis.set_xlabel("episode")
        axis.set_ylabel(f"return ({SMOOTHING}-episode mean, 95% bootstrap band over seeds)")
        axis.grid(alpha=0.3)
    handles = [handle for axis in axes for handle in axis.get_legend_handles_labels()[0]]
    columns = 1 if len(envs) == 1 else min(3, len(handles))  # one panel: the long labels one per line
    figure.legend(handles=handles, loc="outside lower center", ncols=columns, fontsize="small")
    path = out / ("beta_sweep.png" if sweep else "learning_curves.png")
    figure.savefig(path, dpi=110, bbox_inches="tight")  # nothing of the legend cut off
    return path


def record_rows(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Every episode of ``records`` as a ``results.csv`` row."""
    rows = []
    for record in records:
        spec = RunSpec(**record["spec"])
        episodes = zip(record["returns"], record["lengths"], record["timesteps"], strict=True)
        for index, (ret, length, steps) in enumerate(episodes):
            rows.append(
                {
                    **{column: getattr(spec, column) for column in GROUP_COLUMNS},
                    "seed": spec.seed,
                    "episode": index + 1,
                    "return": ret,
                    "length": length,
                    "timesteps": steps,
                }
            )
    return rows


def write_outputs(records: Sequence[dict[str, Any]], out: Path) -> dict[str, Any]:
    """
    Write ``results.csv``, the figures (``beta_sweep.png`` only when the sweep ran), ``summary.json`` and
    ``summary.md`` from the records (every finished run in ``out``, also those of earlier commands).

    :param records: the runs' records
    :param out: the output folder
    :return: the summary
    """
    rows = record_rows(records)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "results.csv").open("w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    for sweep in (False, True):
        stale = out / ("beta_sweep.png" if sweep else "learning_curves.png")
        if plot_curves(rows, out, sweep=sweep) is None:
            stale.unlink(missing_ok=True)  # a figure of runs no longer there would mislead
    summary = summarize(rows)  # the CSV's rows: it writes each float as its repr, which reads back exactly
    write_summary(out, summary_markdown(summary), summary)
    return summary
