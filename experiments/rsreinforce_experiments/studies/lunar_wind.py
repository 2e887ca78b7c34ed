"""
Benchmark 3: crashes on windy LunarLander, and what lowering them costs in mean return.

Every arm trains on ``LunarLander-v3`` with ``enable_wind=True`` (gymnasium's default wind, ``wind_power=15``, and
turbulence, ``turbulence_power=1.5``) through the RL Zoo, as a zoo user would, at the zoo's budget: PPO with rl_zoo3's
tuned settings, RSPPO with the shipped entry at each of ``--rsppo-betas``, DQN with rl_zoo3's settings and RSDQN with
the shipped entry at each of ``--rsdqn-betas``, and the quantile critics, QR-DQN with rl_zoo3's settings and RSQRDQN
with the shipped entry at each of ``--rsqrdqn-betas``, both with 50 quantiles (``N_QUANTILES``) in place of the zoo's 170.
The betas are the ones ``rsreinforce-zoo choose-beta`` proposes for this env (see the guide "Choosing beta");
RSQRDQN's is RSDQN's strongest, so that the two critics are compared at one beta. Training adds
:class:`~sb3_rsreinforce.envs.lunar.LunarLanderOutcome` (``env_wrapper``), so the saved model's test env reports how
each episode ended, and ``risk-eval`` reads it too.

Each final model is evaluated over ``EVAL_EPISODES`` episodes with sampled and with deterministic actions on the
training wind, and with deterministic actions at every ``wind_power`` of ``WIND_SWEEP`` (turbulence unchanged). Per
episode: the return and how it ended, crashed (gymnasium's -100 termination: the body touched the ground or the lander
left the screen), landed (its +100 "at rest" termination) or truncated at 1000 steps (hovering). Per arm: IQMs over
seeds, with 95% bootstrap intervals, of the crash, landing and hover rates, the mean return and CVaR_0.1.

    python -m rsreinforce_experiments lunar-wind --seeds 10 --workers 2 --out docs/results/risk/lunar_wind

Writes ``summary.json`` (per arm: ``seeds``, ``crash_rate``, ``landing_rate``, ``hover_rate``, ``mean`` and
``cvar`` with sampled actions, the same under ``deterministic``, ``wind_sweep``: the deterministic crash rate per
``wind_power``, and ``wind_sweep_hover_rate``: the hover rate there), ``summary.md``, ``frontier.png`` (drawn by
``risk-eval``'s own frontier, with crashes as failures) and ``wind_sweep.png``.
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
from rsreinforce_experiments.zoo_runs import (
    frontier_result,
    sweep_complete,
    sweep_evaluations,
    zoo_episodes,
    zoo_run_record,
    zoo_train,
)

HELP = "benchmark 3: crash, landing and hover rates on windy LunarLander, PPO/DQN/QR-DQN against RSPPO/RSDQN/RSQRDQN"
OUT = "runs/lunar_wind"
EXTRAS: tuple[tuple[str, tuple[str, ...]], ...] = ()

ENV = "LunarLander-v3"
ENV_KWARGS = ("enable_wind:True",)
"""gymnasium's wind at its defaults: ``wind_power`` 15, ``turbulence_power`` 1.5."""
WRAPPER = "env_wrapper:'sb3_rsreinforce.envs.lunar.LunarLanderOutcome'"
ALGOS = ("ppo", "rsppo", "dqn", "rsdqn", "qrdqn", "rsqrdqn")
PARENTS = {"rsppo": "ppo", "rsdqn": "dqn", "rsqrdqn": "qrdqn"}
"""Each member's parent, whose arm (beta 0) is named as its algorithm: the criterion's comparison."""
CONFIGS = {"ppo": "rsppo.yml", "rsppo": "rsppo.yml", "dqn": "rsdqn.yml", "rsdqn": "rsdqn.yml", "qrdqn": "rsqrdqn.yml",
           "rsqrdqn": "rsqrdqn.yml"}  # fmt: skip
"""Where each algorithm's budget is read (our YAML's budgets are rl_zoo3's for the parent)."""
RSPPO_BETAS = (-0.0029, -0.0088, -0.029)
RSDQN_BETAS = (-0.0081, -0.024, -0.081)
"""``rsreinforce-zoo choose-beta --algo rsppo`` (``rsdqn``) ``--env LunarLander-v3 --env-kwargs enable_wind:True``'s
proposals at ``|beta| * scale`` 0.1, 0.3 and 1 (its seed-0 pilot: advantage scale 34.0, TD-error scale 12.3)."""
RSQRDQN_BETAS = (-0.081,)
"""RSDQN's strongest beta, where its LinEx critic needs the capped remedy to finish and still loses to DQN."""
N_QUANTILES = 50
"""The quantile critics' quantiles, in place of rl_zoo3's 170 for LunarLander (its other settings kept): with a
gradient step per environment step, a QR-DQN gradient step took 91.9 ms of CPU here with 170 quantiles (the loss has
``batch x 170 x 170`` terms) and 8.6 ms with 50, side by side in one process, so a run is about 0.3 CPU-hours in place
of 2.5. 50 quantiles see the return's tail down to the level 1/100, the resolution of an evaluation's 100 episodes."""
RSDQN_CRITICS = {
    "linex": (),
    "preconditioned": ("critic_options:dict(precondition=True, proximal_weight=1.0)",),
    "preconditioned_clipped": ("critic_options:dict(precondition=True, precondition_clip=1.0, proximal_weight=1.0)",),
    "preconditioned_capped": (
        "critic_options:dict(precondition=True, precondition_clip=1.0, max_exponent_over_estimate=11.0, proximal_weight=1.0)",
    ),
}  # fmt: skip
"""RSDQN's critic in each arm, as the zoo's hyperparameters beyond the shipped entry: the plain LinEx loss (the
arms first run, which diverged at strong risk aversion), the preconditioned LinEx loss with the proximal term
(the first remedy that the ``critic-divergence`` study found), and the same with each ``(s, a)``'s expected pull
clipped to 1 (its second, after the first stopped at 83k steps), and the same with no transition's ``beta u`` counted
for more than 11 above the estimate (its third, after the second stopped at 51k steps on one transition's weight;
11 > log 50,000, the replay buffer, so the fixed point is kept)."""
DEFAULT_CRITICS = ("linex", "preconditioned_capped")
"""The critics the study trains by default: the plain LinEx loss and the remedy that finished every seed. The two
remedies it superseded (``preconditioned``, 2 seeds, and ``preconditioned_clipped``, 7) stopped short of 10 seeds; their
records are kept in ``abandoned/`` beside ``runs/``, out of the summary, and ``--rsdqn-critics`` still trains them."""
TRAINING_WIND = 15.0
WIND_SWEEP = (0.0, 5.0, 10.0, 15.0, 20.0)
EVAL_EPISODES = 100
EVAL_ENVS = 10
"""Test envs stepped together (SB3's ``evaluate_policy`` spreads the episodes evenly over them)."""
CVAR_ALPHA = 0.1
OUTCOME_CODES = {"crashed": "C", "landed": "L", "truncated": "T"}


@dataclass(frozen=True)
class LunarRun:
    """One algorithm (at one beta, for ours) on windy LunarLander with one seed."""

    algo: str
    beta: float | None
    seed: int
    timesteps: int | None = None
    critic: str = "linex"
    n_quantiles: int | None = None

    @property
    def arm(self) -> str:
        arm = self.algo if self.beta is None else f"{self.algo}_beta{self.beta:g}"
        return arm if self.critic == "linex" else f"{arm}_{self.critic}"

    @property
    def name(self) -> str:
        return f"{self.arm}__seed{self.seed}" + (f"__{self.timesteps}steps" if self.timesteps else "")

    def path(self, out: Path) -> Path:
        return out / "runs" / self.arm / f"{self.name}.json"

    def train(self, out: Path) -> dict[str, Any]:
        import yaml

        from sb3_rsreinforce.zoo.hyperparams import config_path

        if self.timesteps is None:
            config = yaml.safe_load(config_path(CONFIGS[self.algo]).read_text())
            steps = int(float(config[ENV]["n_timesteps"]))
        else:
            steps = self.timesteps
        params = [WRAPPER] + ([] if self.beta is None else [f"beta:{self.beta!r}"]) + list(RSDQN_CRITICS[self.critic])
        if self.n_quantiles is not None:
            params.append(f"policy_kwargs:dict(net_arch=[256, 256], n_quantiles={self.n_quantiles})")
        folder = out / "zoo" / self.name

        measure = functools.partial(evaluate, self.algo, folder)
        evaluations = functools.partial(sweep_evaluations, measure, self.seed, WIND_SWEEP, TRAINING_WIND, "wind")

        train = functools.partial(zoo_train, self.algo, ENV, self.seed, folder, steps, params, env_kwargs=ENV_KWARGS)
        return zoo_run_record(asdict(self), steps, train, evaluations)

    def is_complete(self, record: dict[str, Any]) -> bool:
        return sweep_complete(record, WIND_SWEEP, TRAINING_WIND, EVAL_EPISODES, "outcomes")


RUN = LunarRun


def evaluate(algo: str, folder: Path, deterministic: bool, seed: int, wind_power: float | None = None) -> dict[str, Any]:
    """
    The final model's episodes (``EVAL_EPISODES``) through SB3's ``evaluate_policy``, on the test env that
    ``risk-eval`` builds (the saved env kwargs and wrapper), at the training wind or at ``wind_power``.

    :return: the returns (2 decimals), lengths, and outcomes as one letter per episode (``OUTCOME_CODES``)
    """
    setting = {} if wind_power is None else {"wind_power": wind_power}
    outcomes: list[str] = []

    def record(local: dict[str, Any], _: dict[str, Any]) -> None:
        if local["done"] and "episode" in local["info"]:  # evaluate_policy counts the episode at Monitor's info
            outcomes.append(OUTCOME_CODES[local["info"]["outcome"]])

    returns, lengths = zoo_episodes(
        algo, ENV, folder, EVAL_EPISODES, deterministic=deterministic, seed=seed, setting=setting, n_envs=EVAL_ENVS,
        callback=record,
    )  # fmt: skip
    return {"returns": returns, "lengths": lengths, "outcomes": "".join(outcomes)}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Algorithms, their betas, seeds and the budget."""
    parser.add_argument("--algos", nargs="+", choices=ALGOS, default=list(ALGOS))
    parser.add_argument("--rsppo-betas", nargs="+", type=float, default=list(RSPPO_BETAS))
    parser.add_argument("--rsdqn-betas", nargs="+", type=float, default=list(RSDQN_BETAS))
    parser.add_argument("--rsqrdqn-betas", nargs="+", type=float, default=list(RSQRDQN_BETAS))
    parser.add_argument(
        "--rsdqn-critics", nargs="+", choices=list(RSDQN_CRITICS), default=list(DEFAULT_CRITICS), help="RSDQN's critic losses"
    )
    add_seed_arguments(parser, 10)
    parser.add_argument("--timesteps", type=int, default=None, help="training steps per run (default: the zoo's budget)")


def runs(args: argparse.Namespace) -> list[LunarRun]:
    """Seed by seed, every arm (so that a partial sweep has every arm at its first seeds)."""
    betas: dict[str, list[float | None]] = {parent: [None] for parent in PARENTS.values()}
    for member, parent in PARENTS.items():
        betas[member] = getattr(args, f"{member}_betas")
        if any(beta == 0 for beta in betas[member]):
            raise ValueError(f"--{member}-betas: beta 0 is the parent's arm ({parent}), got 0")
    critics = {algo: args.rsdqn_critics if algo == "rsdqn" else ["linex"] for algo in ALGOS}
    return [
        LunarRun(algo, beta, seed, args.timesteps, critic, N_QUANTILES if algo in FAMILIES["qrdqn"] else None)
        for seed in seed_range(args)
        for algo in args.algos
        for critic in critics[algo]
        for beta in betas[algo]
    ]


def episode_measures(evaluation: dict[str, Any]) -> dict[str, float]:
    """One evaluation's crash, landing and hover rates, mean return and CVaR_0.1."""
    from sb3_rsreinforce.common.risk import cvar

    outcomes = np.array(list(evaluation["outcomes"]))
    return {
        "crash_rate": float(np.mean(outcomes == "C")),
        "landing_rate": float(np.mean(outcomes == "L")),
        "hover_rate": float(np.mean(outcomes == "T")),
        "mean": float(np.mean(evaluation["returns"])),
        "cvar": cvar(np.asarray(evaluation["returns"], dtype=np.float64), CVAR_ALPHA),
    }


MEASURES = ("crash_rate", "landing_rate", "hover_rate", "mean", "cvar")


def arm_order(record: dict[str, Any]) -> tuple[int, int, float, int]:
    spec = record["spec"]
    critic = list(RSDQN_CRITICS).index(spec.get("critic", "linex"))  # the plain LinEx arms first, as they were run
    return ALGOS.index(spec["algo"]), critic, -(spec["beta"] or 0.0), spec["seed"]


def wind_sweep(rows: Sequence[dict[str, Any]], measure: str) -> dict[str, dict[str, float]]:
    """Per ``wind_power`` of ``WIND_SWEEP``, the IQM over seeds of ``measure`` with deterministic actions."""
    return {
        f"{wind:g}": iqm_with_interval(
            [
                episode_measures(row["evaluations"]["deterministic" if wind == TRAINING_WIND else f"wind{wind:g}"])[measure]
                for row in rows
            ]
        )
        for wind in WIND_SWEEP
    }


def summarise(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per arm (in ``ALGOS`` order, then from mild to strong beta), the IQM over seeds of every measure."""
    arms: dict[str, list[dict[str, Any]]] = {}
    for record in sorted(records, key=arm_order):
        arms.setdefault(LunarRun(**record["spec"]).arm, []).append(record)
    summary: dict[str, Any] = {}
    evaluated_rows: dict[str, list[dict[str, Any]]] = {}
    for arm, all_rows in arms.items():
        spec = all_rows[0]["spec"]
        rows = [row for row in all_rows if "diverged" not in row]
        evaluated_rows[arm] = rows
        entry: dict[str, Any] = {"algo": spec["algo"], "beta": spec["beta"], "seeds": len(all_rows)}
        if "critic" in spec:  # the arms run before the preconditioned critic keep their entries as they were
            entry["critic"] = spec["critic"]
        entry["diverged"] = len(all_rows) - len(rows)
        entry["train_hours"] = round(sum(row["train_seconds"] for row in all_rows) / 3600, 2)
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
        entry["wind_sweep"] = wind_sweep(rows, "crash_rate")
        entry["wind_sweep_hover_rate"] = wind_sweep(rows, "hover_rate")
        summary[arm] = entry
    for arm, cells in beside_the_parent(evaluated_rows, summary, PARENTS).items():
        summary[arm]["beside_the_parent"] = cells
    return summary


def evaluated(entry: dict[str, Any]) -> bool:
    """Whether a summary entry has measures: some seed of the arm trained without diverging."""
    return entry["diverged"] < entry["seeds"]


def table(summary: dict[str, Any], partial: bool) -> str:
    """The Markdown summary: the sampled and deterministic measures per arm, then the wind sweep's crash rates."""
    lines = []
    if partial:
        lines += ["**Partial results**: fewer seeds than asked for in some arms (the sweep is resumable).", ""]
    lines += [
        f"Windy LunarLander-v3 (wind_power {TRAINING_WIND:g}, turbulence 1.5), {EVAL_EPISODES} episodes per seed and "
        "mode. IQM over seeds [95% bootstrap].",
        "",
    ]
    header = "| arm | seeds | crash rate | landing rate | hover rate | mean | CVaR_0.1 |"
    for mode in ("sampled", "deterministic"):
        lines += [f"{mode.capitalize()} actions:", "", header, "| --- | --- | --- | --- | --- | --- | --- |"]
        for arm, entry in summary.items():
            seeds = f"{entry['seeds']}" + (f" ({entry['diverged']} diverged)" if entry["diverged"] else "")
            if not evaluated(entry):  # every seed diverged
                cells = ["diverged in training"] * len(MEASURES)
            else:
                measures = entry if mode == "sampled" else entry["deterministic"]
                cells = [interval_cell(measures[name], 2 if "rate" in name else 1) for name in MEASURES]
            lines.append(f"| {arm} | {seeds} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += criterion_table(summary, EVAL_EPISODES, 1)
    winds = " | ".join(f"wind {wind:g}" for wind in WIND_SWEEP)
    for key, what in (("wind_sweep", "Crash rate"), ("wind_sweep_hover_rate", "Hover rate (truncated at 1000 steps)")):
        lines += [
            f"{what} on the wind sweep (deterministic actions):",
            "",
            f"| arm | {winds} |",
            "| --- | " + " | ".join("---" for _ in WIND_SWEEP) + " |",
        ]
        for arm, entry in summary.items():
            if evaluated(entry):
                lines.append(f"| {arm} | " + " | ".join(interval_cell(value, 2) for value in entry[key].values()) + " |")
        lines.append("")
    lines.pop()
    diverged = {arm: entry for arm, entry in summary.items() if entry["diverged"]}
    if diverged:
        lines += [
            "",
            "Diverged in training (the exponential-weight guard stopped it; steps of the finished episodes before):",
            "",
        ]
        for arm, entry in diverged.items():
            steps = entry.get("steps_before_divergence")
            lines.append(
                f"- {arm}: {entry['diverged']} of {entry['seeds']} seeds" + (f", after {steps} steps" if steps else "")
            )
    return "\n".join(lines) + "\n"


def frontier_results(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The records as ``risk-eval``'s results (sampled actions, training wind), crashes as its info flags."""
    results = []
    for record in sorted(records, key=arm_order):
        if "diverged" in record:
            continue
        sampled = record["evaluations"]["sampled"]
        run = LunarRun(**record["spec"])
        algo = run.algo if run.critic == "linex" else f"{run.algo} ({run.critic})"  # a point of its own, so named
        crashed = [code == "C" for code in sampled["outcomes"]]
        measures = episode_measures(sampled)
        results.append(frontier_result(run.name, algo, run.beta, sampled["returns"], measures, CVAR_ALPHA, crashed))
    return results


FAMILIES = {"ppo": ("ppo", "rsppo"), "dqn": ("dqn", "rsdqn"), "qrdqn": ("qrdqn", "rsqrdqn")}
"""Each parent with its member: one panel each in the wind sweep's figure."""


def plot_wind_sweep(summary: dict[str, Any], path: Path) -> None:
    """
    The deterministic crash rate against wind_power, one panel per family (the parent dashed in black, the member's
    betas from mild to strong in darkening colours), each arm with its seed interval; one shared y scale.
    """
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    families = [(parent, algos) for parent, algos in FAMILIES.items() if any(e["algo"] in algos for e in summary.values())]
    figure = Figure(figsize=(5.6 * len(families), 4.8), layout="constrained")
    axes = figure.subplots(1, len(families), squeeze=False, sharey=True)[0]
    for axis, (parent, algos) in zip(axes, families, strict=True):
        arms = [(arm, entry) for arm, entry in summary.items() if entry["algo"] in algos and evaluated(entry)]
        members = [arm for arm, entry in arms if entry["algo"] != parent]
        for arm, entry in arms:
            cells = [entry["wind_sweep"][f"{wind:g}"] for wind in WIND_SWEEP]
            color: Any = "black"
            style = "--"
            if entry["algo"] != parent:
                color, style = colormaps["viridis"](0.8 - 0.6 * members.index(arm) / max(1, len(members) - 1)), "-"
            n_evaluated = entry["seeds"] - entry["diverged"]
            seeds = f"{n_evaluated} seed{'s' if n_evaluated > 1 else ''}"
            seeds += f", {entry['diverged']} more diverged" if entry["diverged"] else ""
            axis.plot(WIND_SWEEP, [c["iqm"] for c in cells], style, marker="o", color=color, label=f"{arm} ({seeds})")
            axis.fill_between(WIND_SWEEP, [c["ci_low"] for c in cells], [c["ci_high"] for c in cells], color=color, alpha=0.12)
        axis.axvline(TRAINING_WIND, color="gray", linewidth=0.8)
        axis.set_title(f"{parent.upper()} and RS{parent.upper()} (trained at wind_power {TRAINING_WIND:g})", fontsize=10)
        axis.set(xlabel="wind_power at evaluation (gymnasium's units)", xticks=WIND_SWEEP)
        axis.grid(alpha=0.3)
        axis.legend(fontsize="small", loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=1)  # below: off the data
    axes[0].set_ylabel("crash rate, deterministic actions\n(fraction of episodes)")
    figure.savefig(path, dpi=110)


def write_outputs(records: Sequence[dict[str, Any]], out: Path) -> dict[str, Any]:
    """``summary.json``, ``summary.md`` (also printed), ``frontier.png`` and ``wind_sweep.png``."""
    from sb3_rsreinforce.risk_eval import frontier_points, plot_frontier

    summary = summarise(records)
    seeds = [entry["seeds"] for entry in summary.values()]
    partial = len(set(seeds)) > 1 or (bool(seeds) and seeds[0] < 10)
    document = {"env": ENV, "env_kwargs": list(ENV_KWARGS), "partial": partial, "arms": summary}
    write_summary(out, table(summary, partial), document, echo=True)
    if any("diverged" not in record for record in records):
        points = frontier_points(frontier_results(records), CVAR_ALPHA, failure_info="crashed")
        plot_frontier(points, CVAR_ALPHA, "crashed (sampled actions)", out / "frontier.png")
        plot_wind_sweep(summary, out / "wind_sweep.png")
    return document
