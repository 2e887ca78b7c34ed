"""
Benchmark 5: collisions on highway-env's ``highway-fast-v0``, and what fewer of them cost in speed.

Every arm trains on ``highway-fast-v0`` at highway-env's defaults (3 lanes, 20 other vehicles, ``vehicles_density``
1, 30 decisions a run) through the RL Zoo, with the shipped entry of ``zoo_configs/rsdqn.yml`` (highway-env's own
SB3 DQN settings, 2e4 steps): DQN with those settings (the entry less RSDQN's own keys), and RSDQN at each of
``--rsdqn-betas`` (``rsreinforce-zoo choose-beta --algo rsdqn --env highway-fast-v0 --gym-packages highway_env``'s
proposals, ``choose_beta_rsdqn.json``) with the critic ``--rsdqn-critic`` (lunar-wind's ``RSDQN_CRITICS``).

Each final model is evaluated over ``EVAL_EPISODES`` episodes with sampled and with deterministic actions at the
training density, and with deterministic actions at every ``vehicles_density`` of ``DENSITY_SWEEP`` (set through
:class:`~sb3_rsreinforce.envs.perturbation.PhysicsPerturbation`, as ``risk-eval --perturb`` sets it). Per episode,
from the env's own info: the return, whether it ended in a collision (``crashed``), the mean speed (m/s) and the mean
of highway-env's high-speed reward term (0 at 20 m/s or below, 1 at 30 or above). Per arm: IQMs over seeds, with 95%
bootstrap intervals, of the collision rate, the mean speed, the high-speed share, the mean return and CVaR_0.1.

    python -m rsreinforce_experiments highway --seeds 10 --workers 2 --out docs/results/risk/highway

Writes ``summary.json`` (per arm: ``seeds``, ``collision_rate``, ``speed``, ``high_speed``, ``mean`` and ``cvar``
with sampled actions, the same under ``deterministic``, and ``density_sweep``: the deterministic collision rate and
speed per ``vehicles_density``), ``summary.md``, ``frontier.png`` (``risk-eval``'s frontier, collisions as failures)
and ``density_sweep.png``.
"""

import argparse
import functools
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rsreinforce_experiments.runner import add_seed_arguments, seed_range, write_summary
from rsreinforce_experiments.statistics import beside_the_parent, criterion_table, interval_cell, iqm_with_interval
from rsreinforce_experiments.studies.lunar_wind import RSDQN_CRITICS
from rsreinforce_experiments.zoo_runs import (
    frontier_result,
    sweep_complete,
    sweep_evaluations,
    zoo_episodes,
    zoo_run_record,
    zoo_train,
)

HELP = "benchmark 5: collision rate and speed on highway-env's highway-fast-v0, DQN against RSDQN"
OUT = "runs/highway"
EXTRAS: tuple[tuple[str, tuple[str, ...]], ...] = (("highway", ("highway_env",)),)

ENV = "highway-fast-v0"
GYM_PACKAGES = ("highway_env",)
"""What registers the env, for the zoo's ``--gym-packages`` (``args.yml`` keeps it, and ``risk-eval`` imports it)."""
ALGOS = ("dqn", "rsdqn")
PARENTS = {"rsdqn": "dqn"}
"""Each member's parent, whose arm (beta 0) is named as its algorithm: the criterion's comparison."""
RSDQN_BETAS = (-0.11, -0.33, -1.1)
"""``choose-beta``'s proposals at ``|beta| * scale`` 0.1, 0.3 and 1 (its seed-0 pilot of 2000 steps: TD-error scale
0.90, largest 3.87; ``choose_beta_rsdqn.json``)."""
TRAINING_DENSITY = 1.0
DENSITY_SWEEP = (1.0, 1.5, 2.0)
EVAL_EPISODES = 100
EVAL_ENVS = 10
CVAR_ALPHA = 0.1
MEASURES = ("collision_rate", "speed", "high_speed", "mean", "cvar")


@dataclass(frozen=True)
class HighwayRun:
    """DQN, or RSDQN at one beta with one critic, on highway-fast-v0 with one seed."""

    algo: str
    beta: float | None
    seed: int
    critic: str = "linex"
    timesteps: int | None = None

    @property
    def arm(self) -> str:
        arm = self.algo if self.beta is None else f"{self.algo}_beta{self.beta:g}"
        return arm if self.algo == "dqn" or self.critic == "linex" else f"{arm}_{self.critic}"

    @property
    def name(self) -> str:
        return f"{self.arm}__seed{self.seed}" + (f"__{self.timesteps}steps" if self.timesteps else "")

    def path(self, out: Path) -> Path:
        return out / "runs" / self.arm / f"{self.name}.json"

    def train(self, out: Path) -> dict[str, Any]:
        steps = self.timesteps if self.timesteps is not None else int(float(shipped_entry()["n_timesteps"]))
        folder = out / "zoo" / self.name
        if self.algo == "dqn":
            params: list[str] = []
            conf_file: str | None = str(dqn_config(out))
        else:
            params, conf_file = [f"beta:{self.beta!r}", *RSDQN_CRITICS[self.critic]], None
        measure = functools.partial(evaluate, self.algo, folder)
        evaluations = functools.partial(sweep_evaluations, measure, self.seed, DENSITY_SWEEP, TRAINING_DENSITY, "density")
        train = functools.partial(
            zoo_train, self.algo, ENV, self.seed, folder, steps, params, conf_file=conf_file, gym_packages=GYM_PACKAGES
        )
        return zoo_run_record(asdict(self), steps, train, evaluations)

    def is_complete(self, record: dict[str, Any]) -> bool:
        return sweep_complete(record, DENSITY_SWEEP, TRAINING_DENSITY, EVAL_EPISODES, "crashed")


RUN = HighwayRun


def shipped_entry() -> dict[str, Any]:
    """:return: the shipped ``highway-fast-v0`` entry of ``zoo_configs/rsdqn.yml``"""
    import yaml

    from sb3_rsreinforce.zoo.hyperparams import CONFIG_FILES, config_path

    return dict(yaml.safe_load(config_path(CONFIG_FILES["rsdqn"]).read_text())[ENV])


def dqn_config(out: Path) -> Path:
    """:return: a YAML under ``out`` with the shipped entry less RSDQN's own parameters: the DQN arm's settings"""
    import inspect

    import yaml
    from stable_baselines3 import DQN

    from sb3_rsreinforce import RSDQN

    own = set(inspect.signature(RSDQN.__init__).parameters) - set(inspect.signature(DQN.__init__).parameters)
    path = out / "dqn.yml"
    settings = {key: value for key, value in shipped_entry().items() if key not in own}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({ENV: settings}))
    return path


def evaluate(algo: str, folder: Path, deterministic: bool, seed: int, density: float | None = None) -> dict[str, Any]:
    """
    The final model's ``EVAL_EPISODES`` episodes through SB3's ``evaluate_policy``, on the test env that ``risk-eval``
    builds, at the training density or at ``vehicles_density`` ``density``.

    :return: per episode, the return (2 decimals), length, collision (``"C"`` or ``"-"``), mean speed (m/s) and mean
        high-speed reward term
    """
    setting = {} if density is None else {"vehicles_density": density}
    crashed: list[str] = []
    speeds: list[float] = []
    high: list[float] = []
    running: dict[int, list[tuple[float, float]]] = {}

    def record(local: dict[str, Any], _: dict[str, Any]) -> None:
        info = local["info"]
        steps = running.setdefault(local["i"], [])
        steps.append((float(info["speed"]), float(info["rewards"]["high_speed_reward"])))
        if local["done"] and "episode" in info:  # evaluate_policy counts the episode at Monitor's info
            crashed.append("C" if info["crashed"] else "-")
            speeds.append(round(float(np.mean([s for s, _ in steps])), 3))
            high.append(round(float(np.mean([h for _, h in steps])), 4))
            steps.clear()

    returns, lengths = zoo_episodes(
        algo, ENV, folder, EVAL_EPISODES, deterministic=deterministic, seed=seed, setting=setting, n_envs=EVAL_ENVS,
        callback=record,
    )  # fmt: skip
    return {
        "returns": returns,
        "lengths": lengths,
        "crashed": "".join(crashed),
        "speed": speeds,
        "high_speed": high,
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Algorithms, RSDQN's betas and critic, seeds and the budget."""
    parser.add_argument("--algos", nargs="+", choices=ALGOS, default=list(ALGOS))
    parser.add_argument("--rsdqn-betas", nargs="+", type=float, default=list(RSDQN_BETAS))
    parser.add_argument("--rsdqn-critic", choices=list(RSDQN_CRITICS), default="preconditioned_capped", help="RSDQN's critic")
    add_seed_arguments(parser, 10)
    parser.add_argument("--timesteps", type=int, default=None, help="training steps per run (default: the entry's)")


def runs(args: argparse.Namespace) -> list[HighwayRun]:
    """Seed by seed, every arm (so that a partial sweep has every arm at its first seeds)."""
    if any(beta == 0 for beta in args.rsdqn_betas):
        raise ValueError("--rsdqn-betas: beta 0 is the parent's arm (dqn), got 0")
    arms = {"dqn": [(None, "linex")], "rsdqn": [(beta, args.rsdqn_critic) for beta in args.rsdqn_betas]}
    return [
        HighwayRun(algo, beta, seed, critic, args.timesteps)
        for seed in seed_range(args)
        for algo in args.algos
        for beta, critic in arms[algo]
    ]


def episode_measures(evaluation: dict[str, Any]) -> dict[str, float]:
    """One evaluation's collision rate, mean speed, high-speed share, mean return and CVaR_0.1."""
    from sb3_rsreinforce.common.risk import cvar

    return {
        "collision_rate": float(np.mean(np.array(list(evaluation["crashed"])) == "C")),
        "speed": float(np.mean(evaluation["speed"])),
        "high_speed": float(np.mean(evaluation["high_speed"])),
        "mean": float(np.mean(evaluation["returns"])),
        "cvar": cvar(np.asarray(evaluation["returns"], dtype=np.float64), CVAR_ALPHA),
    }


def arm_order(record: dict[str, Any]) -> tuple[int, float, int]:
    spec = record["spec"]
    return ALGOS.index(spec["algo"]), -(spec["beta"] or 0.0), spec["seed"]


def summarise(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per arm (DQN, then RSDQN from mild to strong beta), the IQM over seeds of every measure."""
    arms: dict[str, list[dict[str, Any]]] = {}
    for record in sorted(records, key=arm_order):
        arms.setdefault(HighwayRun(**record["spec"]).arm, []).append(record)
    summary: dict[str, Any] = {}
    evaluated_rows: dict[str, list[dict[str, Any]]] = {}
    for arm, all_rows in arms.items():
        spec = all_rows[0]["spec"]
        rows = [row for row in all_rows if "diverged" not in row]
        evaluated_rows[arm] = rows
        critic = spec["critic"] if spec["algo"] == "rsdqn" else None  # DQN has no LinEx critic (its spec keeps the default)
        entry: dict[str, Any] = {"algo": spec["algo"], "beta": spec["beta"], "critic": critic}
        entry |= {"seeds": len(all_rows), "diverged": len(all_rows) - len(rows)}
        entry["train_hours"] = round(sum(row["train_seconds"] for row in all_rows) / 3600, 2)
        entry["eval_hours"] = round(sum(row.get("eval_seconds", 0.0) for row in all_rows) / 3600, 2)
        if not rows:  # every seed's training diverged: nothing to evaluate
            entry["steps_before_divergence"] = [row["diverged"]["steps_before"] for row in all_rows]
            summary[arm] = entry
            continue
        for mode in ("sampled", "deterministic"):
            per_seed = [episode_measures(row["evaluations"][mode]) for row in rows]
            measures = {name: iqm_with_interval([m[name] for m in per_seed]) for name in MEASURES}
            if mode == "sampled":
                entry.update(measures)
            else:
                entry["deterministic"] = measures
        entry["density_sweep"] = {
            f"{density:g}": {
                name: iqm_with_interval([episode_measures(row["evaluations"][density_key(density)])[name] for row in rows])
                for name in ("collision_rate", "speed")
            }
            for density in DENSITY_SWEEP
        }
        summary[arm] = entry
    for arm, cells in beside_the_parent(evaluated_rows, summary, PARENTS).items():
        summary[arm]["beside_the_parent"] = cells
    return summary


def density_key(density: float) -> str:
    """Which evaluation holds ``density``'s deterministic episodes."""
    return "deterministic" if density == TRAINING_DENSITY else f"density{density:g}"


def table(summary: dict[str, Any], partial: bool) -> str:
    """The Markdown summary: the measures per arm and mode, then the density sweep."""
    lines = ["**Partial results**: fewer seeds than asked for in some arms (the sweep is resumable).", ""] if partial else []
    lines += [
        f"{ENV} (highway-env's defaults, vehicles_density {TRAINING_DENSITY:g}), {EVAL_EPISODES} episodes per seed and "
        "mode. IQM over seeds [95% bootstrap]. Speed in m/s; high-speed share: the mean of highway-env's high-speed "
        "reward term (0 at 20 m/s, 1 at 30).",
        "",
    ]
    for mode in ("sampled", "deterministic"):
        lines += [
            f"{mode.capitalize()} actions:",
            "",
            "| arm | seeds | collision rate | speed | high-speed share | mean | CVaR_0.1 |",
            "| --- | --- | --- | --- | --- | --- | --- |",
        ]
        for arm, entry in summary.items():
            seeds = f"{entry['seeds']}" + (f" ({entry['diverged']} diverged)" if entry["diverged"] else "")
            if entry["diverged"] == entry["seeds"]:
                cells = ["diverged in training"] * len(MEASURES)
            else:
                measures = entry if mode == "sampled" else entry["deterministic"]
                cells = [interval_cell(measures[name], 2) for name in MEASURES]
            lines.append(f"| {arm} | {seeds} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += criterion_table(summary, EVAL_EPISODES, 2)
    lines += [
        "Collision rate and speed against vehicles_density (deterministic actions):",
        "",
        "| arm | " + " | ".join(f"density {d:g}: collisions | speed" for d in DENSITY_SWEEP) + " |",
        "| --- | " + " | ".join("--- | ---" for _ in DENSITY_SWEEP) + " |",
    ]
    for arm, entry in summary.items():
        if entry["diverged"] < entry["seeds"]:
            cells = [
                f"{interval_cell(cell['collision_rate'], 2)} | {interval_cell(cell['speed'], 2)}"
                for cell in entry["density_sweep"].values()
            ]
            lines.append(f"| {arm} | " + " | ".join(cells) + " |")
    hours = sum(entry["train_hours"] + entry["eval_hours"] for entry in summary.values())
    lines.append(f"\nCPU-hours: {hours:.2f} (training and evaluation).")
    return "\n".join(lines) + "\n"


def algo_label(algo: str, critic: str | None) -> str:
    """An arm's algorithm as the figures name it: RSDQN's critic in brackets unless it is the plain LinEx one."""
    return algo if algo == "dqn" or critic in (None, "linex") else f"{algo} ({critic})"


def frontier_results(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The records as ``risk-eval``'s results (sampled actions, training density), collisions as its info flags."""
    results = []
    for record in sorted(records, key=arm_order):
        if "diverged" in record:
            continue
        sampled = record["evaluations"]["sampled"]
        run = HighwayRun(**record["spec"])
        algo = algo_label(run.algo, run.critic)
        crashed = [code == "C" for code in sampled["crashed"]]
        measures = episode_measures(sampled)
        results.append(frontier_result(run.name, algo, run.beta, sampled["returns"], measures, CVAR_ALPHA, crashed))
    return results


def plot_density_sweep(summary: dict[str, Any], path: Path) -> None:
    """The deterministic collision rate (left) and mean speed (right) against vehicles_density, DQN dashed in black."""
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    figure = Figure(figsize=(11, 4.8), layout="constrained")
    axes = figure.subplots(1, 2)
    arms = [(arm, entry) for arm, entry in summary.items() if entry["diverged"] < entry["seeds"]]
    members = [arm for arm, entry in arms if entry["algo"] != "dqn"]
    for arm, entry in arms:
        color: Any = "black"
        style = "--"
        if entry["algo"] != "dqn":
            color, style = colormaps["viridis"](0.8 - 0.6 * members.index(arm) / max(1, len(members) - 1)), "-"
        evaluated = entry["seeds"] - entry["diverged"]
        name = algo_label(entry["algo"], entry["critic"]) + ("" if entry["beta"] is None else f", beta={entry['beta']:g}")
        label = f"{name} ({evaluated} seed{'s' if evaluated > 1 else ''})"  # as the frontier names it
        for axis, measure in zip(axes, ("collision_rate", "speed"), strict=True):
            cells = [entry["density_sweep"][f"{d:g}"][measure] for d in DENSITY_SWEEP]
            axis.plot(DENSITY_SWEEP, [c["iqm"] for c in cells], style, marker="o", color=color, label=label)
            low, high = [c["ci_low"] for c in cells], [c["ci_high"] for c in cells]
            axis.fill_between(DENSITY_SWEEP, low, high, color=color, alpha=0.12)
    for axis, ylabel in zip(axes, ("collision rate (fraction of episodes)", "mean speed (m/s)"), strict=True):
        axis.axvline(TRAINING_DENSITY, color="gray", linewidth=0.8)
        axis.set(xlabel="vehicles_density at evaluation (trained at 1)", ylabel=ylabel, xticks=DENSITY_SWEEP)
        axis.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="outside lower center", ncol=2, fontsize="small")  # below: off the data
    figure.suptitle(f"{ENV}, deterministic actions: collisions and speed as the traffic thickens")
    figure.savefig(path, dpi=110)


def write_outputs(records: Sequence[dict[str, Any]], out: Path) -> dict[str, Any]:
    """``summary.json``, ``summary.md`` (also printed), ``frontier.png`` and ``density_sweep.png``."""
    from sb3_rsreinforce.risk_eval import frontier_points, plot_frontier

    summary = summarise(records)
    seeds = [entry["seeds"] for entry in summary.values()]
    partial = len(set(seeds)) > 1 or (bool(seeds) and seeds[0] < 10) or len(summary) < 1 + len(RSDQN_BETAS)
    document = {"env": ENV, "partial": partial, "arms": summary}
    write_summary(out, table(summary, partial), document, echo=True)
    if any("diverged" not in record for record in records):
        points = frontier_points(frontier_results(records), CVAR_ALPHA, failure_info="crashed")
        plot_frontier(points, CVAR_ALPHA, "collided (sampled actions)", out / "frontier.png")
        plot_density_sweep(summary, out / "density_sweep.png")
    return document
