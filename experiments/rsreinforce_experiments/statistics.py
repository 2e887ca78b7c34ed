"""Summaries over seeds for every study: the library's IQM with 95% bootstrap intervals, smoothing, thresholds."""

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from sb3_rsreinforce.common.risk import certainty_equivalent
from sb3_rsreinforce.common.statistics import iqm, iqm_with_interval

__all__ = [
    "beside_the_parent",
    "bootstrap_band",
    "criterion_cells",
    "criterion_table",
    "episodes_to_threshold",
    "interval_cell",
    "iqm",
    "iqm_with_interval",
    "moving_average",
    "verdict",
]
MODES = ("sampled", "deterministic")
"""The evaluation modes of a study's records, each with its episodes' ``returns``."""


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over the last ``window`` values (fewer at the start), along the last axis."""
    values = np.asarray(values, dtype=np.float64)
    cumulative = np.cumsum(values, axis=-1)
    shifted = np.concatenate([np.zeros((*values.shape[:-1], window)), cumulative[..., :-window]], axis=-1)
    counts = np.minimum(np.arange(1, values.shape[-1] + 1), window)
    return (cumulative - shifted[..., : values.shape[-1]]) / counts


def episodes_to_threshold(returns: np.ndarray, threshold: float, window: int = 100) -> int | None:
    """:return: the first episode (1-based) at which the mean of the last ``window`` returns reaches ``threshold``"""
    returns = np.asarray(returns, dtype=np.float64)
    if len(returns) < window:
        return None
    means = np.convolve(returns, np.ones(window) / window, mode="valid")
    reached = np.flatnonzero(means >= threshold)
    return int(reached[0]) + window if len(reached) else None


def bootstrap_band(curves: np.ndarray, seed: int = 0, resamples: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    """95% percentile-bootstrap band of the mean curve over seeds (rows)."""
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(curves), size=(resamples, len(curves)))
    means = curves[picks].mean(axis=1)
    return np.percentile(means, 2.5, axis=0), np.percentile(means, 97.5, axis=0)


def interval_cell(metric: dict[str, float], digits: int) -> str:
    """
    :func:`iqm_with_interval`'s result as a table cell, ``IQM [low, high]``, with a no-break space inside the
    interval: a narrow cell wraps before it, as "value / [low, high]", never inside it.
    """
    return f"{metric['iqm']:.{digits}f} [{metric['ci_low']:.{digits}f},\u00a0{metric['ci_high']:.{digits}f}]"


def criterion_cells(rows: Sequence[dict[str, Any]], beta: float) -> dict[str, dict[str, float]]:
    """
    Per evaluation mode, the criterion at ``beta`` over seeds: each seed's certainty equivalent of its episodes,
    ``(1/beta) log mean exp(beta R)``, then their IQM with its interval.

    :param rows: one record per seed, ``row["evaluations"][mode]["returns"]``
    :param beta: the risk parameter the certainty equivalents are taken at
    """
    return {
        mode: iqm_with_interval([certainty_equivalent(np.asarray(row["evaluations"][mode]["returns"]), beta) for row in rows])
        for mode in MODES
    }


def verdict(own: dict[str, float], parent: dict[str, float], one_seed: bool = False) -> str:
    """
    :param one_seed: whether a side has a single seed, whose interval is a point and separates nothing
    :return: ``above`` or ``below`` where the two intervals are apart, else ``higher, overlapping`` or
        ``lower, overlapping`` by the IQMs; with ``one_seed``, ``higher, one seed`` or ``lower, one seed``
    """
    higher = "higher" if own["iqm"] >= parent["iqm"] else "lower"
    if one_seed:
        return f"{higher}, one seed"
    if own["ci_low"] > parent["ci_high"]:
        return "above"
    if own["ci_high"] < parent["ci_low"]:
        return "below"
    return f"{higher}, overlapping"


def beside_the_parent(
    arms: Mapping[str, Sequence[dict[str, Any]]], summary: dict[str, Any], parents: Mapping[str, str]
) -> dict[str, Any]:
    """
    Each member arm's own criterion beside its parent's: for every evaluated arm whose algorithm has a parent in
    ``parents`` and a beta other than 0, its :func:`criterion_cells` at its beta and the parent arm's at the same beta
    (the parent's own episodes), per mode, with its :func:`verdict`.

    :param arms: the evaluated records (one per seed) of each arm
    :param summary: each arm's summary entry, with its ``algo`` and ``beta``
    :param parents: each member's parent algorithm (``{"rsdqn": "dqn"}``), whose arm is named as the algorithm
    :return: per member arm, ``{"beta", "parent", mode: {"own", "parent", "verdict"}}``
    """
    result: dict[str, Any] = {}
    for arm, entry in summary.items():
        parent = parents.get(entry["algo"])
        if parent is None or not entry["beta"] or not arms.get(arm) or not arms.get(parent):
            continue
        own, theirs = criterion_cells(arms[arm], entry["beta"]), criterion_cells(arms[parent], entry["beta"])
        cells: dict[str, Any] = {"beta": entry["beta"], "parent": parent}
        one_seed = min(len(arms[arm]), len(arms[parent])) < 2
        for mode in MODES:
            cells[mode] = {"own": own[mode], "parent": theirs[mode], "verdict": verdict(own[mode], theirs[mode], one_seed)}
        result[arm] = cells
    return result


def criterion_table(summary: dict[str, Any], episodes: int, digits: int) -> list[str]:
    """
    :param summary: a study's arms, whose member arms hold :func:`beside_the_parent`'s cells as ``beside_the_parent``
    :return: the Markdown lines of those cells (none where no arm has them), with ``digits`` decimals
    """
    comparison = {arm: entry["beside_the_parent"] for arm, entry in summary.items() if "beside_the_parent" in entry}
    if not comparison:
        return []
    lines = [
        "Each member arm's criterion beside its parent's: the certainty equivalent at the arm's beta, (1/beta) log mean "
        f"exp(beta R) of each seed's {episodes} episodes, IQM over seeds [95% bootstrap]; the parent's at the same "
        "beta, from its own episodes. Above or below: the intervals apart.",
        "",
        "| arm | beta | parent | sampled: arm | parent | | deterministic: arm | parent | |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for arm, cells in comparison.items():
        row = [arm, f"{cells['beta']:g}", cells["parent"]]
        for mode in MODES:
            own, parent = (interval_cell(cells[mode][key], digits) for key in ("own", "parent"))
            row += [own, parent, cells[mode]["verdict"]]
        lines.append("| " + " | ".join(row) + " |")
    return [*lines, ""]
