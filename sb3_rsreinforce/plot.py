"""
Draw the "Risk" charts of every TensorBoard run in a log folder to a PNG, without starting a server.

    python -m sb3_rsreinforce.plot LOGDIR [-o risk.png] [--share-y]

One row per run (every folder under LOGDIR that holds event files): the returns (mean, certainty equivalent, CVaR,
min) and the weight diagnostics (mean and std; the effective sample size on its own axis), against timesteps.
``--share-y`` puts every run on the same scales, to compare runs (betas) by eye. The event files are read with
TensorBoard's own EventAccumulator. Needs Matplotlib: ``pip install "sb3-rsreinforce[plot]"``.
"""

import argparse
import sys
from pathlib import Path
from typing import Any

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


def find_runs(log_dir: Path) -> list[Path]:
    """:return: every folder under ``log_dir`` (itself included) that holds TensorBoard event files, sorted"""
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


def plot_runs(log_dir: Path, output: Path, share_y: bool = False) -> list[Path]:
    """
    :param log_dir: a folder holding one or more runs
    :param output: the PNG to write
    :param share_y: one y-scale per column for all runs (to compare them), instead of one per run
    :return: the runs drawn
    :raises FileNotFoundError: no event files under ``log_dir``
    :raises MissingExtraError: Matplotlib is not installed
    """
    require_extra("plot", "matplotlib", feature="sb3_rsreinforce.plot")
    from matplotlib.figure import Figure  # no pyplot: no GUI backend, nothing global

    runs = find_runs(log_dir)
    if not runs:
        raise FileNotFoundError(f"no TensorBoard event files (events.out.tfevents.*) under {log_dir}")
    figure = Figure(figsize=(12, 3.4 * len(runs) + 0.8), layout="constrained")
    axes = figure.subplots(len(runs), 2, squeeze=False, sharex=True, sharey="col" if share_y else False)
    ess_axes = []
    for (returns_axis, weights_axis), run in zip(axes, runs, strict=True):
        scalars = read_scalars(run)
        name = str(run.relative_to(log_dir)) if run != log_dir else run.name
        for tag, label in RETURN_TAGS.items():
            if tag in scalars:
                returns_axis.plot(*scalars[tag], label=label)
        returns_axis.set_title(f"{name}: episode returns")
        returns_axis.set_ylabel("return (window of the last episodes)")
        for tag, label in WEIGHT_TAGS.items():
            if tag in scalars:
                weights_axis.plot(*scalars[tag], label=label)
        weights_axis.set_title(f"{name}: exponential weights")
        weights_axis.set_ylabel("weight w_t (per batch)")
        if ESS_TAG in scalars:
            ess_axis = weights_axis.twinx()
            ess_axis.plot(*scalars[ESS_TAG], color="tab:red", linestyle="--", label="effective sample size")
            ess_axis.set_ylabel("effective sample size (episodes)")
            ess_axes.append(ess_axis)
        for axis in (returns_axis, weights_axis):
            axis.grid(alpha=0.3)
    if share_y and ess_axes:
        low = min(axis.get_ylim()[0] for axis in ess_axes)
        high = max(axis.get_ylim()[1] for axis in ess_axes)
        for axis in ess_axes:
            axis.set_ylim(low, high)
    for axis in axes[-1]:
        axis.set_xlabel("timesteps")
    # One legend per column, below the panels: every row draws the same series, and nothing covers a curve.
    for column, extra in ((0, []), (1, ess_axes[:1])):
        handles: list[Any] = []
        labels: list[str] = []
        for axis in [axes[0][column], *extra]:
            h, lab = axis.get_legend_handles_labels()
            handles, labels = handles + h, labels + lab
        if handles:
            axes[-1][column].legend(
                handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncols=len(handles), fontsize="small"
            )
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
