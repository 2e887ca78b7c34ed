"""
Draw the "Risk" charts of every TensorBoard run in a log folder to a PNG, without starting a server.

    python -m sb3_rsreinforce.plot LOGDIR [-o risk.png]

One row per run (every folder under LOGDIR that holds event files): the returns (mean, certainty equivalent, CVaR,
min) and the weight diagnostics (mean and std; the effective sample size on its own axis), against timesteps.
The event files are read with TensorBoard's own EventAccumulator.
"""

import argparse
from pathlib import Path

from matplotlib.figure import Figure
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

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


def plot_runs(log_dir: Path, output: Path) -> list[Path]:
    """
    :param log_dir: a folder holding one or more runs
    :param output: the PNG to write
    :return: the runs drawn
    :raises FileNotFoundError: no event files under ``log_dir``
    """
    runs = find_runs(log_dir)
    if not runs:
        raise FileNotFoundError(f"no TensorBoard event files (events.out.tfevents.*) under {log_dir}")
    figure = Figure(figsize=(12, 3.6 * len(runs)))  # no pyplot: no GUI backend, nothing global
    axes = figure.subplots(len(runs), 2, squeeze=False)
    for (returns_axis, weights_axis), run in zip(axes, runs, strict=True):
        scalars = read_scalars(run)
        name = str(run.relative_to(log_dir)) if run != log_dir else run.name
        for tag, label in RETURN_TAGS.items():
            if tag in scalars:
                returns_axis.plot(*scalars[tag], label=label)
        returns_axis.set_title(f"{name}: episode returns")
        for tag, label in WEIGHT_TAGS.items():
            if tag in scalars:
                weights_axis.plot(*scalars[tag], label=label)
        weights_axis.set_title(f"{name}: exponential weights")
        if ESS_TAG in scalars:
            ess_axis = weights_axis.twinx()
            ess_axis.plot(*scalars[ESS_TAG], color="tab:red", linestyle="--", label="effective sample size")
            ess_axis.set_ylabel("episodes")
            ess_axis.legend(loc="upper right", fontsize="small")
        for axis in (returns_axis, weights_axis):
            axis.set_xlabel("timesteps")
            axis.grid(alpha=0.3)
            axis.legend(loc="upper left", fontsize="small")
    figure.tight_layout()
    output.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(output, dpi=110)
    return runs


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m sb3_rsreinforce.plot", description=__doc__.split("\n\n")[0])
    parser.add_argument("log_dir", type=Path, help="a TensorBoard log folder (one or more runs)")
    parser.add_argument("-o", "--output", type=Path, default=Path("risk.png"), help="PNG to write (default: risk.png)")
    args = parser.parse_args(argv)
    if not args.log_dir.is_dir():
        parser.error(f"{args.log_dir} is not a folder")
    try:
        runs = plot_runs(args.log_dir, args.output)
    except FileNotFoundError as error:
        parser.error(str(error))
    print(f"wrote {args.output} ({len(runs)} run{'s' if len(runs) != 1 else ''})")


if __name__ == "__main__":
    main()
