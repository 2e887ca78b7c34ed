"""
The risky path on layouts nobody tuned for: benchmark 2a's arms on seeded random layouts of its kind
(:func:`~sb3_rsreinforce.envs.slippery_grid.random_layout`: 4x5 to 7x7, one or two hazard rows beside a short route),
each against the exact DP of the exponential criterion.

A layout is kept if its DP's optimal route leaves the short one between beta = -0.5 and 0
(:func:`~sb3_rsreinforce.envs.grid_dp.switch_beta`) and goes round the hazards to the goal at the risk-averse beta:
the first ``--layouts`` such layout seeds. Each layout is run at two betas, one on each side of its switch: half
the switch (the short route is optimal) and twice it, at most -0.5 (a route round the hazards is).

Each run trains one arm (benchmark 2a's settings: :func:`~rsreinforce_experiments.studies.risky_path.arm_kwargs`)
and measures:

- the learned route's lane (:func:`~sb3_rsreinforce.envs.grid_dp.route_lane`: the row it crosses the middle column
  in) against the DP's: on the DP's route or not;
- the regret: the DP optimum's certainty equivalent minus the trained (stochastic) policy's, exact, at the run's beta
  over the episodes' ``max_steps``; and the regret of the DP's route at the other beta, the price of the wrong route.

    python -m rsreinforce_experiments risky-layouts --seeds 2 --workers 2 --out docs/results/risk/risky_layouts
"""

import argparse
import functools
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rsreinforce_experiments.runner import add_seed_arguments, seed_range, write_summary
from rsreinforce_experiments.statistics import interval_cell, iqm_with_interval

HELP = "the risky path on 20 random layouts: every discrete-action member's route against the exact DP's"
OUT = "runs/risky_layouts"
EXTRAS: tuple[tuple[str, tuple[str, ...]], ...] = ()

ARMS = ("raw", "centred", "value", "rsppo", "rsdqn")
"""RSReinforce's three weight arms, RSPPO and RSDQN, with benchmark 2a's settings."""
DIAGNOSTIC_ARMS = ("rsppo_entropy", "rsppo_unnormalised")
"""RSPPO with one setting changed, to tell why it misses: an entropy bonus (``ent_coef=0.01``), or the advantages
left unnormalised (``normalize_advantage=False``)."""
SIDES = ("above", "below")
"""The two betas of a layout: above its switch (half of it: the short route is optimal) and below (twice it)."""
LAYOUTS = 20
ENV_KWARGS: dict[str, Any] = {"max_steps": 40}
"""The default slip and rewards; 40 steps (the longest DP route here takes 12)."""
TIMESTEPS = 60_000
"""Benchmark 2a's budget."""
LOWEST_BETA = -0.5


def layout(seed: int) -> tuple[str, ...]:
    """:return: the layout of a layout seed"""
    from sb3_rsreinforce.envs.slippery_grid import random_layout

    return random_layout(seed)


def grid(seed: int) -> Any:
    """:return: the SlipperyGridEnv of a layout seed, with :data:`ENV_KWARGS`"""
    from sb3_rsreinforce.envs import SlipperyGridEnv

    return SlipperyGridEnv(layout(seed), **ENV_KWARGS)


def side_betas(switch: float) -> dict[str, float]:
    """:return: the two betas of a layout with this switch, by side (rounded to 4 digits, as the runs name them)"""
    return {"above": round(switch / 2, 4), "below": round(max(2 * switch, LOWEST_BETA), 4)}


@functools.cache
def layout_betas(seed: int) -> dict[str, float] | None:
    """
    :return: the layout's two betas (:func:`side_betas` of its switch), or None where it is not kept: no switch
        in [-0.5, 0], or a DP route at the risk-averse beta that does not reach the goal
    """
    from sb3_rsreinforce.envs import grid_dp

    env = grid(seed)
    switch = grid_dp.switch_beta(env, low=LOWEST_BETA, tolerance=1e-4)
    if switch is None:
        return None
    betas = side_betas(switch)
    lanes = {side: grid_dp.route_lane(env, grid_dp.solve(env, beta)[1]) for side, beta in betas.items()}
    return betas if lanes["above"] == 0 and lanes["below"] not in (None, 0) else None


def kept_layouts(count: int, start: int = 0) -> list[int]:
    """
    :return: the first ``count`` layout seeds from ``start`` that :func:`layout_betas` keeps, each layout once, and
        not benchmark 2a's own (:data:`~sb3_rsreinforce.envs.slippery_grid.LAYOUT`)
    """
    from sb3_rsreinforce.envs.slippery_grid import LAYOUT

    seeds: list[int] = []
    seen: set[tuple[str, ...]] = {LAYOUT}
    candidate = start
    while len(seeds) < count:
        if layout(candidate) not in seen and layout_betas(candidate) is not None:
            seeds.append(candidate)
            seen.add(layout(candidate))
        candidate += 1
    return seeds


@dataclass(frozen=True)
class LayoutRun:
    """One arm on one layout at one of its two betas, one seed."""

    arm: str
    layout: int
    side: str
    beta: float
    seed: int
    timesteps: int = TIMESTEPS

    @property
    def name(self) -> str:
        return f"{self.arm}__layout{self.layout}__{self.side}__seed{self.seed}"

    def path(self, out: Path) -> Path:
        return out / "runs" / "risky_layouts" / f"{self.name}.json"

    def train(self, out: Path) -> dict[str, Any]:
        return train_and_measure(self)

    def is_complete(self, record: dict[str, Any]) -> bool:
        return "regret" in record and "lane" in record


RUN = LayoutRun


def train_and_measure(run: LayoutRun) -> dict[str, Any]:
    """
    Train one run, then measure its route and its exact certainty equivalent against the DP's.

    :return: the run's record
    """
    import torch as th
    from stable_baselines3.common.monitor import Monitor

    from sb3_rsreinforce.envs import grid_dp
    from rsreinforce_experiments.studies.risky_path import arm_model, policy_probabilities, start_q_values

    th.set_num_threads(1)
    start = time.perf_counter()
    model = arm_model(run.arm, run.beta, run.seed, Monitor(grid(run.layout)))
    model.learn(run.timesteps)
    env = grid(run.layout)
    probabilities = policy_probabilities(model, env.n_cells)
    betas = layout_betas(run.layout)
    assert betas is not None, f"layout {run.layout} is not kept"
    other = betas["below" if run.side == "above" else "above"]
    dp_policy, other_policy = grid_dp.solve(env, run.beta)[1], grid_dp.solve(env, other)[1]

    def value(policy: np.ndarray) -> float:
        return float(grid_dp.policy_value(env, policy, run.beta, env.max_steps)[env.start])

    optimum = value(dp_policy)
    return {
        "spec": asdict(run),
        "layout_rows": list(env.layout),
        "lane": grid_dp.route_lane(env, np.argmax(probabilities, axis=1)),
        "dp_lane": grid_dp.route_lane(env, dp_policy),
        "exact_ce": value(probabilities),
        "dp_ce": optimum,
        "regret": optimum - value(probabilities),
        "wrong_route_regret": optimum - value(other_policy),
        "probabilities": np.round(probabilities, 4).tolist(),
        **({"start_q_values": q_values} if (q_values := start_q_values(model, env)) is not None else {}),
        "seconds": round(time.perf_counter() - start, 2),
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arms, layouts (how many, or which), sides, seeds and the budget."""
    parser.add_argument("--arms", nargs="+", choices=ARMS + DIAGNOSTIC_ARMS, default=list(ARMS))
    parser.add_argument("--layouts", type=int, default=LAYOUTS, help="how many kept layouts (the first layout seeds)")
    parser.add_argument("--layout-seeds", nargs="+", type=int, default=None, help="these kept layouts instead")
    parser.add_argument("--sides", nargs="+", choices=SIDES, default=list(SIDES), help="which betas of each layout")
    add_seed_arguments(parser, 2)
    parser.add_argument("--timesteps", type=int, default=TIMESTEPS, help="training steps per run")


def runs(args: argparse.Namespace) -> list[LayoutRun]:
    """Per seed, per layout, its sides, every arm: a partial sweep covers the first layouts with every arm."""
    if args.layouts < 1:
        raise ValueError(f"--layouts must be >= 1, got {args.layouts}")
    if args.timesteps < 1:
        raise ValueError(f"--timesteps must be >= 1, got {args.timesteps}")
    seeds = kept_layouts(args.layouts) if args.layout_seeds is None else args.layout_seeds
    layouts = {seed: layout_betas(seed) for seed in seeds}
    if rejected := [seed for seed, betas in layouts.items() if betas is None]:
        raise ValueError(f"--layout-seeds must be kept layouts (a DP switch in [-0.5, 0]), got {rejected}")
    return [
        LayoutRun(arm, seed, side, betas[side], run_seed, args.timesteps)
        for run_seed in seed_range(args)
        for seed, betas in layouts.items()
        if betas is not None  # all are (checked above): for the type
        for side in args.sides
        for arm in args.arms
    ]


def summarize(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per arm, over both sides and on each: the share of runs on the DP's route, and the regret's IQM."""
    summary: dict[str, Any] = {}
    arms = [arm for arm in ARMS + DIAGNOSTIC_ARMS if any(r["spec"]["arm"] == arm for r in records)]
    for arm in arms:
        rows = [r for r in records if r["spec"]["arm"] == arm]
        groups = {"both": rows, **{side: [r for r in rows if r["spec"]["side"] == side] for side in SIDES}}
        summary[arm] = {
            "arm": arm,
            "layouts": len({r["spec"]["layout"] for r in rows}),
            "timesteps": sorted({r["spec"]["timesteps"] for r in rows}),
            **{side: side_summary(group) for side, group in groups.items() if group},
            "cpu_hours": round(sum(r["seconds"] for r in rows) / 3600, 3),
        }
    return summary


def side_summary(group: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """:return: one arm's runs on one side (or both): how many, how many on the DP's route, and the regrets' IQMs"""
    on_route = sum(r["lane"] == r["dp_lane"] for r in group)
    return {
        "runs": len(group),
        "on_dp_route": on_route,
        "share_on_dp_route": on_route / len(group),
        "regret": iqm_with_interval([r["regret"] for r in group]),
        "wrong_route_regret": iqm_with_interval([r["wrong_route_regret"] for r in group]),
    }


def summary_markdown(summary: dict[str, Any]) -> str:
    """The table: per arm, the share on the DP's route and the regret, both sides and each."""
    lines = [
        "SlipperyGridEnv on random layouts (each kept layout: a DP switch in [-0.5, 0]); two betas per layout, half",
        "its switch (short route optimal) and twice it, at most -0.5 (a route round the hazards optimal).",
        "On the DP's route: runs whose learned route crosses the middle column in the DP's row. Regret: the DP",
        "optimum's certainty equivalent minus the trained policy's, exact, IQM over runs [95% bootstrap]. The wrong",
        "route's regret: that of the DP's route at the layout's other beta, for scale.",
        "",
        "| arm | steps | layouts | on the DP's route | above the switch | below it | regret | above | below |"
        " wrong route's regret, below | CPU-h |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in summary.values():
        sides = [row.get(side) for side in ("both", *SIDES)]
        shares = " | ".join("-" if s is None else f"{s['on_dp_route']}/{s['runs']}" for s in sides)
        regrets = " | ".join("-" if s is None else interval_cell(s["regret"], 2) for s in sides)
        wrong = "-" if row.get("below") is None else interval_cell(row["below"]["wrong_route_regret"], 2)
        steps = "/".join(f"{t:,}" for t in row["timesteps"])
        lines.append(
            f"| {row['arm']} | {steps} | {row['layouts']} | {shares} | {regrets} | {wrong} | {row['cpu_hours']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def plot(records: Sequence[dict[str, Any]], summary: dict[str, Any], path: Path) -> None:
    """Two panels: per arm, the share of runs on the DP's route and the regret's IQM, above and below the switch."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(12, 4.2), layout="constrained")
    arms = list(summary)
    positions = np.arange(len(arms))
    width = 0.38
    drawn = [side for side in SIDES if any(side in summary[arm] for arm in arms)]
    styles = {"above": (-width / 2, "tab:blue"), "below": (width / 2, "tab:red")}
    for side in drawn:
        offset, color = styles[side] if len(drawn) == 2 else (0.0, styles[side][1])
        label = f"{side} the switch ({'short route' if side == 'above' else 'round the hazards'} optimal)"
        shares = [summary[arm][side]["share_on_dp_route"] if side in summary[arm] else np.nan for arm in arms]
        axes[0].bar(positions + offset, shares, width, color=color, label=label)
        regret = np.array(
            [
                [summary[arm][side]["regret"][key] for key in ("iqm", "ci_low", "ci_high")]
                if side in summary[arm]
                else [np.nan] * 3
                for arm in arms
            ]
        )
        error = [regret[:, 0] - regret[:, 1], regret[:, 2] - regret[:, 0]]
        axes[1].bar(positions + offset, regret[:, 0], width, yerr=error, capsize=3, color=color, label=label)
    axes[0].set(ylim=(0, 1.05), ylabel="share of runs on the DP's route", title="learned route = DP's route")
    axes[1].set(ylabel="regret, certainty equivalent (return units)", title="regret against the DP (IQM, 95% interval)")
    for axis in axes:
        axis.set_xticks(positions, [f"{arm}\n{'/'.join(f'{t:,}' for t in summary[arm]['timesteps'])} steps" for arm in arms])
        axis.set_xlabel("arm")
        axis.grid(alpha=0.3, axis="y")
    handles, labels = axes[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="outside lower center", ncols=2)
    layouts = len({r["spec"]["layout"] for r in records})
    sides = "both sides of each switch" if len(drawn) == 2 else f"{drawn[0]} each switch"
    figure.suptitle(f"Risky path on {layouts} random layouts: each arm against the exact DP, {sides}")
    figure.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(figure)


def write_outputs(records: Sequence[dict[str, Any]], out: Path) -> dict[str, Any]:
    """``summary.json``, ``summary.md`` and ``risky_layouts.png`` in ``out``."""
    summary = summarize(records)
    out.mkdir(parents=True, exist_ok=True)
    layouts = sorted({r["spec"]["layout"] for r in records})
    document = {
        "layouts": {str(seed): {"rows": list(layout(seed)), "betas": layout_betas(seed)} for seed in layouts},
        "arms": summary,
    }
    write_summary(out, summary_markdown(summary), document)
    plot(records, summary, out / "risky_layouts.png")
    return summary
