"""
Draw the "Risk" charts of every TensorBoard run in a log folder to a PNG, without starting a server.

    python -m sb3_rsreinforce.plot LOGDIR [-o risk.png] [--share-y]

One row per run (every folder under LOGDIR that holds event files), sorted by beta: the returns (mean, certainty
equivalent, CVaR, min) and, where the run logged them, the weight diagnostics (mean and std; the effective sample size
on its own axis), against timesteps. ``--share-y`` puts every run's returns on one scale, and every effective sample
size, to compare runs (betas) by eye; the weights share a scale only between runs of the same beta (their size is
beta's). The event files are read with TensorBoard's own EventAccumulator. Needs Matplotlib:
``pip install "sb3-rsreinforce[plot]"``.
"""

import argparse
import re
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from sb3_rsreinforce.common.extras import MissingExtraError, require_extra

RETURN_TAGS = {
    "rollout/ep_rew_mean": "mean",
    "rollout/ep_rew_certainty_equiv": "certainty equivalent",
    "rollout/ep_rew_cvar": "CVaR",
    "rollout/ep_rew_min": "min",
}
WEIGHT_TAGS = {"train/weight_mean": "weight mean", "train/weight_std": "weight std"}
ESS_TAG = "train/weight_ess"
BETA_TAG = "train/beta"

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def find_runs(log_dir: Path) -> list[Path]:
    """:return: every folder under ``log_dir`` (itself included) that holds TensorBoard event files, sorted by name"""
    return sorted({path.parent for path in log_dir.rglob("events.out.tfevents.*") if path.is_file()})


def read_scalars(run: Path) -> dict[str, tuple[list[int], list[float]]]:
    """:return: ``{tag: (steps, values)}`` of every scalar in a run"""
    accumulator = EventAccumulator(str(run), size_guidance={"scalars": 0})
    accumulator.Reload()
    return {
        tag: ([event.step for event in events], [event.value for event in events])
        for tag in accumulator.Tags()["scalars"]
        for events in [accumulator.Scalars(tag)]
    }


NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?", re.IGNORECASE)


def run_beta(name: str, scalars: dict[str, tuple[list[int], list[float]]]) -> float | None:
    """:return: a run's beta: its last ``train/beta``, else the first number in its name (``beta_-0.01_1``), else None"""
    if BETA_TAG in scalars and scalars[BETA_TAG][1]:
        return float(scalars[BETA_TAG][1][-1])
    found = NUMBER.search(name)
    return float(found.group()) if found else None


def weight_units(beta: float | None) -> str:
    """
    What a run's weight panel measures: the weights less the constant baseline, which RSReinforce logs (by default
    ``beta * expm1(beta * R)``, the centred weights; at beta = 0 the returns themselves, REINFORCE's).
    """
    return "return less the baseline" if beta == 0 else "beta * exp(beta * R) less the baseline"


def draw_returns(axis: Any, name: str, scalars: dict[str, tuple[list[int], list[float]]]) -> None:
    """A run's returns panel: the mean, certainty equivalent, CVaR and min it logged."""
    for tag, label in RETURN_TAGS.items():
        if tag in scalars:
            axis.plot(*scalars[tag], label=label)
    axis.set_title(f"{name}: episode returns")
    axis.set_ylabel("return (window of the last episodes)")
    axis.grid(alpha=0.3)


def draw_weights(axis: Any, name: str, scalars: dict[str, tuple[list[int], list[float]]], units: str) -> list[Any]:
    """A run's weights panel, in ``units``; :return: the effective sample size's own axis, if the run logged it"""
    for tag, label in WEIGHT_TAGS.items():
        if tag in scalars:
            axis.plot(*scalars[tag], label=label)
    axis.set_title(f"{name}: exponential weights")
    axis.set_ylabel(f"weight w_t per batch\n({units})")
    axis.grid(alpha=0.3)
    if ESS_TAG not in scalars:
        return []
    ess_axis = axis.twinx()
    ess_axis.plot(*scalars[ESS_TAG], color="tab:red", linestyle="--", label="effective sample size")
    ess_axis.set_ylabel("effective sample size (episodes)")
    return [ess_axis]


def legend_below(axis: Any, sources: list[Any]) -> None:
    """One legend under ``axis`` of the series drawn on ``sources`` (nothing if they drew none)."""
    handles: list[Any] = []
    labels: list[str] = []
    for source in sources:
        h, lab = source.get_legend_handles_labels()
        handles, labels = handles + h, labels + lab
    if handles:
        axis.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncols=len(handles), fontsize="small")


def risk_figure(log_dir: Path, share_y: bool = False) -> tuple["Figure", list[Path]]:
    """
    The charts, one row per run, sorted by beta (by number, then by name): the returns, and the weights where the
    run logged any (RSDQN and RSSAC log none: their row has the returns panel alone).

    :param log_dir: a folder holding one or more runs
    :param share_y: one y-scale for every returns panel, one for every effective sample size (episodes), and one for
        the weights panels of each beta: their size is beta's (at beta = 0 they are returns, about 70 on CartPole;
        at beta = +-0.01 about 1e-3, at -0.1 about 0.1), so a scale shared across betas flattens all but the largest
    :return: the figure and the runs drawn, in their order
    :raises FileNotFoundError: no event files under ``log_dir``
    :raises MissingExtraError: Matplotlib is not installed
    """
    require_extra("plot", "matplotlib", feature="sb3_rsreinforce.plot")
    from matplotlib.figure import Figure  # no pyplot: no GUI backend, nothing global

    found = find_runs(log_dir)
    if not found:
        raise FileNotFoundError(f"no TensorBoard event files (events.out.tfevents.*) under {log_dir}")
    names = {run: str(run.relative_to(log_dir)) if run != log_dir else run.name for run in found}
    scalars = {run: read_scalars(run) for run in found}
    betas = {run: run_beta(names[run], scalars[run]) for run in found}
    runs = sorted(found, key=lambda run: (betas[run] is None, betas[run] or 0.0, names[run]))
    figure = Figure(figsize=(12, 3.4 * len(runs) + 0.8), layout="constrained")
    axes = figure.subplots(len(runs), 2, squeeze=False, sharex=True)
    ess_axes = []
    weight_axes: dict[float | str, list[Any]] = {}  # by beta: the weights' size grows with |beta|
    for (returns_axis, weights_axis), run in zip(axes, runs, strict=True):
        draw_returns(returns_axis, names[run], scalars[run])
        if not any(tag in scalars[run] for tag in (*WEIGHT_TAGS, ESS_TAG)):
            weights_axis.set_axis_off()  # nothing to draw: no empty panel
            continue
        beta = betas[run]
        weight_axes.setdefault(names[run] if beta is None else beta, []).append(weights_axis)
        ess_axes += draw_weights(weights_axis, names[run], scalars[run], weight_units(betas[run]))
    if share_y:
        for group in ([row[0] for row in axes], *weight_axes.values(), ess_axes):
            for axis in group[1:]:
                axis.sharey(group[0])
            if group:
                group[0].autoscale(axis="y")
    for axis in axes[-1]:
        axis.set_xlabel("timesteps")
    # One legend per column, below the panels: every row draws the same series, and nothing covers a curve.
    legend_below(axes[-1][0], [axes[0][0]])
    legend_below(axes[-1][1], [*next(iter(weight_axes.values()), [])[:1], *ess_axes[:1]])
    return figure, runs


def plot_runs(log_dir: Path, output: Path, share_y: bool = False) -> list[Path]:
    """
    :func:`risk_figure`, written to ``output``.

    :param log_dir: a folder holding one or more runs
    :param output: the PNG to write
    :param share_y: as :func:`risk_figure`'s
    :return: the runs drawn, in their order
    """
    figure, runs = risk_figure(log_dir, share_y)
    output.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(output, dpi=110)
    return runs


def main(argv: list[str] | None = None) -> None:
    """``python -m sb3_rsreinforce.plot LOGDIR [-o risk.png] [--share-y]``"""
    assert __doc__ is not None
    parser = argparse.ArgumentParser(prog="python -m sb3_rsreinforce.plot", description=__doc__.split("\n\n")[0])
    parser.add_argument("log_dir", type=Path, help="a TensorBoard log folder (one or more runs)")
    parser.add_argument("-o", "--output", type=Path, default=Path("risk.png"), help="PNG to write (default: risk.png)")
    parser.add_argument("--share-y", action="store_true", help="the same y-scales for every run, to compare them")
    args = parser.parse_args(argv)
    if not args.log_dir.is_dir():
        parser.error(f"{args.log_dir} is not a folder")
    try:
        runs = plot_runs(args.log_dir, args.output, share_y=args.share_y)
    except MissingExtraError as error:
        sys.exit(f"{parser.prog}: error: {error}")
    except FileNotFoundError as error:
        parser.error(str(error))
    print(f"wrote {args.output} ({len(runs)} run{'s' if len(runs) != 1 else ''})")


if __name__ == "__main__":
    main()
