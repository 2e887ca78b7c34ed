"""
The exact policy gradient on the known-optima layouts: where a policy-gradient member is led with no sampling noise.

Below a layout's switch the policy-gradient members (RSReinforce, RSPPO) end on the short route along the hazards
(``known-optima``: 0 of 15 runs each on the DP's route). This study asks whether that is noise or the criterion's own
landscape. Each run follows the exact gradient of the certainty equivalent at the start,
``(1/beta) log E[exp(beta R)]`` over the env's ``max_steps`` (the value the benchmark measures), of a tabular softmax
policy, one logit per cell and action, from the uniform policy (zero logits, where an untrained member starts), with
Adam at one learning rate. The gradient is autograd's through the truncated backups of :func:`exponential_utility`,
which equals :func:`sb3_rsreinforce.envs.grid_dp.policy_value` (tested): no sample, no estimator, no network.

At each of :data:`CHECKPOINTS` it records the softmax policy's certainty equivalent, its greedy route's lane (0: the
short route, the DP's lane below the switch, None: no route to the goal) and the gradient's norm. Per run: the first
step on the short route, the first on the DP's route, and the steps between (the plateau). ``--entropies`` adds an
entropy bonus (exploration that lasts) to the objective followed, the certainty equivalent still the measure.

    python -m rsreinforce_experiments gradient-flow --out docs/results/risk/gradient_flow
    python -m rsreinforce_experiments gradient-flow --learning-rates 0.05 --entropies 0.1 1.0 \
        --out docs/results/risk/gradient_flow
"""

import argparse
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rsreinforce_experiments.runner import write_summary

HELP = "the exact policy gradient on the known-optima layouts: the short route as a plateau below the switch"
OUT = "runs/gradient_flow"
EXTRAS: tuple[tuple[str, tuple[str, ...]], ...] = ()

LEARNING_RATES = (0.01, 0.05)
"""Adam's step sizes: 0.01 is RSReinforce's default learning rate (here on logits, not a network's weights)."""
STEPS = 10_000
CHECKPOINTS = (10, 25, 50, 100, 200, 300, 500, 1000, 1500, 2000, 3000, 5000, 7500, 10_000)


@dataclass(frozen=True)
class FlowRun:
    """The exact gradient flow on one layout at one of its two betas, at one learning rate (and entropy bonus)."""

    layout: int
    side: str
    beta: float
    learning_rate: float
    steps: int = STEPS
    entropy: float = 0.0

    @property
    def name(self) -> str:
        bonus = f"__entropy{self.entropy:g}" if self.entropy else ""
        return f"layout{self.layout}__{self.side}__lr{self.learning_rate:g}__{self.steps}steps{bonus}"

    def path(self, out: Path) -> Path:
        return out / "runs" / f"layout{self.layout}" / f"{self.name}.json"

    def train(self, out: Path) -> dict[str, Any]:
        return follow(self)

    def is_complete(self, record: dict[str, Any]) -> bool:
        return [c["step"] for c in record.get("checkpoints", [])] == [c for c in CHECKPOINTS if c <= self.steps]


RUN = FlowRun


def exponential_utility(logits: Any, weighted: Any, terminal: Any, horizon: int) -> Any:
    """
    ``E[exp(beta R)]`` from every cell under the softmax policy of ``logits``, over at most ``horizon`` steps (a
    truncated episode ends there, as in the env), as that many backups in one matrix power: differentiable in
    ``logits``.

    :param logits: a ``(n_cells, 4)`` float64 tensor
    :param weighted: ``P(s' | s, a) exp(beta r(s, a, s'))``, ``(n_cells, 4, n_cells)`` (:func:`weighted_model`)
    :param terminal: whether each cell is terminal, ``(n_cells,)``
    :param horizon: the episodes' truncation in steps (the env's ``max_steps``)
    :return: a ``(n_cells,)`` tensor, 1 at terminal cells
    """
    import torch as th

    policy = th.softmax(logits, dim=1)
    # One backup is affine, U <- M U + c (M over the non-terminal cells, c the mass that ends), so the horizon's
    # backups are one power of the augmented matrix [[M, c], [0, 1]] applied to U_0 = 1: a truncated episode counts 1.
    step = th.einsum("sa,sat->st", policy, weighted)
    ends = (step * terminal).sum(dim=1)  # the mass that moves into a terminal cell: c
    step = step * ~terminal  # the rest, among the non-terminal cells: M
    step, ends = th.where(terminal[:, None], 0.0, step), th.where(terminal, 1.0, ends)  # a terminal cell's row: U = 1
    last = th.cat([th.zeros(len(terminal), dtype=th.float64), th.ones(1, dtype=th.float64)])
    augmented = th.cat([th.cat([step, ends[:, None]], dim=1), last[None, :]])
    return (th.linalg.matrix_power(augmented, horizon) @ th.ones(len(last), dtype=th.float64))[:-1]


def weighted_model(env: Any, beta: float) -> tuple[Any, Any]:
    """:return: ``P(s' | s, a) exp(beta r(s, a, s'))`` and the terminal cells, as tensors (:func:`grid_dp.model`)"""
    import torch as th

    from sb3_rsreinforce.envs import grid_dp

    probabilities, rewards, terminal = (th.as_tensor(a) for a in grid_dp.model(env))
    return probabilities * th.exp(beta * rewards), terminal


def follow(run: FlowRun) -> dict[str, Any]:
    """
    Follow the exact gradient of the start's certainty equivalent with Adam from zero logits (plus, with
    ``run.entropy``, that weight times the policy's mean entropy over the non-terminal cells, an entropy bonus whose
    gradient does not fade where the policy seldom goes).

    :return: the run's record: the DP's optimum and lane, the risk-neutral route's value, and the checkpoints
    """
    import torch as th

    from sb3_rsreinforce.envs import grid_dp

    from rsreinforce_experiments.studies.risky_layouts import grid

    th.set_num_threads(1)
    start = time.perf_counter()
    env = grid(run.layout)
    optimum_policy, neutral_policy = grid_dp.solve(env, run.beta)[1], grid_dp.solve(env, 0.0)[1]

    def value(policy: np.ndarray) -> float:
        return float(grid_dp.policy_value(env, policy, run.beta, env.max_steps)[env.start])

    logits = th.zeros(env.n_cells, 4, dtype=th.float64, requires_grad=True)
    optimizer = th.optim.Adam([logits], lr=run.learning_rate)
    weighted, terminal = weighted_model(env, run.beta)
    checkpoints = []
    for step in range(1, run.steps + 1):
        certainty_equivalent = th.log(exponential_utility(logits, weighted, terminal, env.max_steps)[env.start]) / run.beta
        policy = th.softmax(logits, dim=1)
        entropy = -(policy * th.log(policy)).sum(dim=1)[~terminal].mean()
        optimizer.zero_grad()
        (-(certainty_equivalent + run.entropy * entropy)).backward()
        if step in CHECKPOINTS:
            assert logits.grad is not None
            greedy = logits.detach().argmax(dim=1).numpy()
            checkpoints.append({
                "step": step,
                "certainty_equivalent": float(certainty_equivalent.detach()),
                "lane": grid_dp.route_lane(env, greedy),
                "gradient_norm": float(logits.grad.norm()),
            })  # fmt: skip
        optimizer.step()
    return {
        "spec": asdict(run),
        "optimum": value(optimum_policy),
        "dp_lane": grid_dp.route_lane(env, optimum_policy),
        "reference": value(neutral_policy),
        "checkpoints": checkpoints,
        "seconds": round(time.perf_counter() - start, 1),
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Layouts, learning rates and the number of steps."""
    from rsreinforce_experiments.studies.known_optima import LAYOUTS

    parser.add_argument("--layouts", nargs="+", type=int, default=list(LAYOUTS))
    parser.add_argument("--learning-rates", nargs="+", type=float, default=list(LEARNING_RATES))
    parser.add_argument("--steps", type=int, default=STEPS)
    parser.add_argument("--entropies", nargs="+", type=float, default=[0.0], help="entropy bonuses' weights")


def runs(args: argparse.Namespace) -> list[FlowRun]:
    """Per layout, side and learning rate."""
    from rsreinforce_experiments.studies.risky_layouts import layout_betas

    if args.steps < 1:
        raise ValueError(f"--steps must be >= 1, got {args.steps}")
    if any(rate <= 0 for rate in args.learning_rates):
        raise ValueError(f"--learning-rates must be positive, got {args.learning_rates}")
    if any(weight < 0 for weight in args.entropies):
        raise ValueError(f"--entropies must be >= 0, got {args.entropies}")
    found = []
    for layout in args.layouts:
        if (betas := layout_betas(layout)) is None:
            raise ValueError(f"--layouts: layout {layout} has no switch in [-0.5, 0] (not a kept layout)")
        settings = [
            (side, beta, rate, weight)
            for side, beta in betas.items()
            for rate in args.learning_rates
            for weight in args.entropies
        ]
        found += [FlowRun(layout, side, beta, rate, args.steps, weight) for side, beta, rate, weight in settings]
    return found


def first_step(record: dict[str, Any], lane: int | None) -> int | None:
    """:return: the first checkpoint from which the greedy route stays on ``lane`` to the end, or None"""
    steps = [c["step"] for c in record["checkpoints"]]
    lanes = [c["lane"] for c in record["checkpoints"]]
    for index in range(len(lanes)):
        if all(found == lane for found in lanes[index:]):
            return steps[index]
    return None


def spec_of(record: dict[str, Any]) -> FlowRun:
    """:return: a record's run, its fields filled with their defaults (a record from before ``entropy`` has none)"""
    return FlowRun(**record["spec"])


def summarize(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per run: where the flow ends, when it first takes the short route and when the DP's."""
    rows = []

    def order(record: dict[str, Any]) -> tuple[int, str, float, float]:
        run = spec_of(record)
        return run.layout, run.side, run.entropy, run.learning_rate

    for record in sorted(records, key=order):
        checkpoints = record["checkpoints"]
        on_short = [c["step"] for c in checkpoints if c["lane"] == 0]
        final = checkpoints[-1]
        rows.append({
            **asdict(spec_of(record)),
            "optimum": record["optimum"], "reference": record["reference"], "dp_lane": record["dp_lane"],
            "final_lane": final["lane"], "final_certainty_equivalent": final["certainty_equivalent"],
            "first_on_short_route": on_short[0] if on_short else None,
            "on_dp_route_from": first_step(record, record["dp_lane"]),
            "plateau_gradient_norm": min((c["gradient_norm"] for c in checkpoints if c["lane"] == 0), default=None),
            "start_gradient_norm": checkpoints[0]["gradient_norm"],
            "lanes": [c["lane"] for c in checkpoints],
        })  # fmt: skip
    return rows


def summary_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The table: per layout, side and learning rate, the route's history and when the flow reaches the DP's."""

    def step(value: int | None) -> str:
        return "-" if value is None else f"{value:,}"

    lines = [
        "The exact gradient of the start's certainty equivalent (max_steps 40) of a tabular softmax policy, from the",
        "uniform policy, with Adam; the greedy route's lane at each checkpoint (0: the short route along the hazards).",
        "Short route from: the first checkpoint on it. DP's route from: the checkpoint from which it stays on the DP's.",
        "Entropy: the weight of a bonus of the policy's mean entropy over the cells (0: the criterion alone).",
        "",
        "| layout | beta | Adam's step | entropy | DP's lane | short route from | DP's route from | CE at the end | optimum | "
        "short route's CE | gradient norm: start, least on the short route |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in rows:
        plateau = "-" if row["plateau_gradient_norm"] is None else f"{row['plateau_gradient_norm']:.2g}"
        lines.append(
            f"| {row['layout']} | {row['beta']:+g} ({row['side']}) | {row['learning_rate']:g} | {row['entropy']:g} "
            f"| {row['dp_lane']} "
            f"| {step(row['first_on_short_route'])} | {step(row['on_dp_route_from'])} "
            f"| {row['final_certainty_equivalent']:.3f} | {row['optimum']:.3f} | {row['reference']:.3f} "
            f"| {row['start_gradient_norm']:.2g}, {plateau} |"
        )
    return "\n".join(lines) + "\n"


def plot(records: Sequence[dict[str, Any]], path: Path) -> None:
    """Per layout below its switch: the certainty equivalent along the flow (no entropy bonus), with the optimum and
    the short route's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    below = [r for r in records if r["spec"]["side"] == "below" and spec_of(r).entropy == 0]
    layouts = sorted({r["spec"]["layout"] for r in below})
    figure, axes = plt.subplots(1, len(layouts), figsize=(4.6 * len(layouts), 4.2), layout="constrained", squeeze=False)
    for axis, layout in zip(axes[0], layouts, strict=True):
        rows = [r for r in below if r["spec"]["layout"] == layout]
        for record in sorted(rows, key=lambda r: r["spec"]["learning_rate"]):
            steps = [c["step"] for c in record["checkpoints"]]
            values = [c["certainty_equivalent"] for c in record["checkpoints"]]
            axis.plot(steps, values, marker="o", markersize=3, label=f"Adam, step {record['spec']['learning_rate']:g}")
        axis.axhline(rows[0]["optimum"], color="black", linewidth=1.2, label="optimum (DP's route)")
        axis.axhline(rows[0]["reference"], color="tab:red", linestyle="--", linewidth=1.2, label="short route")
        low = min(rows[0]["reference"], rows[0]["optimum"]) - 2.5
        axis.set(xscale="log", ylim=(low, rows[0]["optimum"] + 0.8), xlabel="exact gradient steps")
        axis.set(title=f"layout {layout}, beta {rows[0]['spec']['beta']:g}")
        axis.set(ylabel="certainty equivalent at the start (return)")
        axis.grid(alpha=0.3)
        axis.legend(loc="lower right", fontsize=8)
    figure.suptitle("The exact policy gradient below the switch: the short route is a plateau on the way to the optimum")
    figure.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(figure)


def write_outputs(records: Sequence[dict[str, Any]], out: Path) -> dict[str, Any]:
    """``summary.json``, ``summary.md`` and ``gradient_flow.png`` in ``out``."""
    rows = summarize(records)
    out.mkdir(parents=True, exist_ok=True)
    write_summary(out, summary_markdown(rows), {"checkpoints": list(CHECKPOINTS), "runs": rows}, echo=True)
    plot(records, out / "gradient_flow.png")
    return {"runs": rows}
