"""The outputs of a reproduction: ``results.csv``, ``summary.json``, ``summary.md`` and the figures."""

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from sb3_rsreinforce.experiments.paper import group_key, group_label
from sb3_rsreinforce.experiments.runner import CSV_COLUMNS, collect_rows, read_csv
from sb3_rsreinforce.experiments.statistics import bootstrap_band, moving_average, summarize

SMOOTHING = 20
REFERENCE_ROWS = [
    # The authors' own published result files (their later code: one-episode updates, lr 0.01), CartPole, 2000 eps.
    {"label": "authors' results, beta = 0", "mean": 141.0, "last200_mean": 188.5, "median_episodes": 1033, "seeds": 5},
    {"label": "authors' results, beta = -0.01", "mean": 162.0, "last200_mean": 195.9, "median_episodes": 713, "seeds": 9},
]


def _cell(metric: dict[str, float], digits: int = 1) -> str:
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


def write_outputs(out: Path) -> dict[str, Any]:
    """
    Write ``results.csv``, the figures (``beta_sweep.png`` only when the sweep ran), ``summary.json`` and
    ``summary.md`` from the finished runs in ``out``.

    :param out: the output folder
    :return: the summary
    """
    rows = collect_rows(out)
    with (out / "results.csv").open("w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    for sweep in (False, True):
        stale = out / ("beta_sweep.png" if sweep else "learning_curves.png")
        if plot_curves(rows, out, sweep=sweep) is None:
            stale.unlink(missing_ok=True)  # a figure of runs no longer there would mislead
    summary = summarize(read_csv(out / "results.csv"))
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    (out / "summary.md").write_text(summary_markdown(summary))
    return summary
