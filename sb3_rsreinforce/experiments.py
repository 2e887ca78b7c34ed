"""
Reproduce the paper's experiments with RSReinforce itself: many seeds, worker processes, resumable.

    python -m sb3_rsreinforce.experiments reproduce --env CartPole --seeds 20 --episodes 2000 --workers 2 \\
        --out runs/paper --arms rs reinforce reinforce_value reinforce_const sweep --betas -1 -0.1 -0.01 0.01 0.1 1

Arms (the paper's protocol, from ``zoo_configs/paper/*.yml``: 16 ReLU units, plain Adam, lr 0.01, gamma 0.99,
10 episodes per update):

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

``CartPole`` is CartPole capped at 200 steps (``CartPole-v0``), ``Acrobot`` is ``Acrobot-v1``. Training stops after
exactly ``--episodes`` episodes (a multiple of 10). Each finished run is written atomically to
``OUT/runs/<env>/<run>.json``; rerunning into the same ``OUT`` skips finished runs and redoes partial or corrupt
ones. Then ``OUT`` gets ``results.csv``, ``learning_curves.png``, ``beta_sweep.png``, ``summary.json`` and
``summary.md``.
"""

import argparse
import csv
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy import stats
from stable_baselines3.common.callbacks import BaseCallback
from torch import nn

from sb3_rsreinforce.zoo import config_path

ENVS = {"CartPole": "CartPole-v0", "Acrobot": "Acrobot-v1"}
PAPER_BETA = {"CartPole": -0.01, "Acrobot": 0.01}
THRESHOLD = {"CartPole": 195.0, "Acrobot": -100.0}
ARMS = ("rs", "reinforce", "reinforce_value", "reinforce_const", "rs_rescaled", "sweep")
RS_ARMS = ("rs", "rs_rescaled", "sweep")  # run zoo_configs/paper/rs.yml
RESCALED_ARMS = ("rs_rescaled", "sweep")  # with rescale_weights=True
DEFAULT_BETAS = (-1.0, -0.1, -0.01, -0.001, 0.001, 0.01, 0.1, 1.0)
NORMALIZATIONS = ("step", "episode")
EPISODES_PER_UPDATE = 10
SMOOTHING = 20
REFERENCE_ROWS = [
    # The authors' own published result files (their later code: one-episode updates, lr 0.01), CartPole, 2000 eps.
    {"label": "authors' results, beta = 0", "mean": 141.0, "last200_mean": 188.5, "median_episodes": 1033, "seeds": 5},
    {"label": "authors' results, beta = -0.01", "mean": 162.0, "last200_mean": 195.9, "median_episodes": 713, "seeds": 9},
]
CSV_COLUMNS = ("env", "arm", "beta", "loss_normalization", "seed", "episode", "return", "length", "timesteps")


@dataclass(frozen=True)
class RunSpec:
    """One training run of the experiment."""

    env: str
    arm: str
    beta: float
    loss_normalization: str
    seed: int
    episodes: int

    @property
    def name(self) -> str:
        return f"{self.arm}__beta{self.beta:+g}__{self.loss_normalization}__seed{self.seed}"

    def path(self, out: Path) -> Path:
        return out / "runs" / self.env / f"{self.name}.json"


def arm_kwargs(spec: RunSpec) -> dict[str, Any]:
    """RSReinforce keyword arguments of a run: its arm's paper config, with the run's beta and normalisation."""
    arm_file = "rs" if spec.arm in RS_ARMS else spec.arm
    entry = dict(yaml.safe_load(config_path(f"paper/{arm_file}.yml").read_text())[ENVS[spec.env]])
    for key in ("n_envs", "n_timesteps", "normalize", "callback"):
        entry.pop(key, None)
    entry["policy_kwargs"] = eval(entry["policy_kwargs"], {"dict": dict, "nn": nn})  # the zoo's own string format
    entry["beta"] = spec.beta
    entry["loss_normalization"] = spec.loss_normalization
    entry["rescale_weights"] = spec.arm in RESCALED_ARMS
    return entry


class EpisodeRecorder(BaseCallback):
    """Keeps (return, length, timesteps) of every episode the Monitor reports, in order."""

    def __init__(self):
        super().__init__()
        self.episodes: list[tuple[float, int, int]] = []

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            if "episode" in info:
                self.episodes.append((float(info["episode"]["r"]), int(info["episode"]["l"]), self.num_timesteps))
        return True


def train_run(spec: RunSpec) -> dict[str, Any]:
    """Train one run and return its record (config and per-episode results)."""
    import torch as th

    from sb3_rsreinforce import RSReinforce
    from sb3_rsreinforce.callbacks import StopAfterEpisodes

    th.set_num_threads(1)
    kwargs = arm_kwargs(spec)
    model = RSReinforce(env=ENVS[spec.env], seed=spec.seed, device="cpu", **kwargs)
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


def write_atomically(path: Path, record: dict[str, Any]) -> None:
    """Write JSON to a temporary file beside ``path``, then rename: a reader never sees a half-written file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_text(json.dumps(record))
    os.replace(temporary, path)


def read_run(spec: RunSpec, out: Path) -> dict[str, Any] | None:
    """:return: the finished run's record, or None if it is missing, partial, corrupt or of another spec"""
    try:
        record = json.loads(spec.path(out).read_text())
    except (OSError, ValueError):
        return None
    complete = isinstance(record, dict) and record.get("spec") == asdict(spec)
    if not complete or not all(len(record.get(key, [])) == spec.episodes for key in ("returns", "lengths", "timesteps")):
        return None
    return record


def execute(spec: RunSpec, out: str) -> RunSpec:
    """Worker entry point: train and write one run."""
    write_atomically(spec.path(Path(out)), train_run(spec))
    return spec


def run_all(specs: Sequence[RunSpec], out: Path, workers: int) -> None:
    """Train every spec that has no finished run in ``out``, in ``workers`` processes, with a progress bar."""
    from tqdm import tqdm

    pending = [spec for spec in specs if read_run(spec, out) is None]
    print(f"{len(specs) - len(pending)} of {len(specs)} runs already finished in {out}; {len(pending)} to go")
    if not pending:
        return
    with tqdm(total=len(pending), unit="run", desc="runs") as progress:
        if workers == 1:
            for spec in pending:
                execute(spec, str(out))
                progress.update()
            return
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = [pool.submit(execute, spec, str(out)) for spec in pending]
            try:
                for future in as_completed(futures):
                    future.result()
                    progress.update()
            except KeyboardInterrupt:
                for future in futures:
                    future.cancel()
                raise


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


def iqm(values: np.ndarray, axis: int = -1) -> np.ndarray:
    """Interquartile mean: the mean of the middle 50%."""
    return stats.trim_mean(values, 0.25, axis=axis)


def iqm_with_interval(values: Sequence[float], seed: int = 0) -> dict[str, float]:
    """IQM over seeds, and its 95% bootstrap interval over seeds (percentile method, 2000 resamples)."""
    values = np.asarray(values, dtype=np.float64)
    point = float(iqm(values))
    if len(values) < 2 or np.all(values == values[0]):
        return {"iqm": point, "ci_low": point, "ci_high": point}
    result = stats.bootstrap(
        (values,), iqm, n_resamples=2000, confidence_level=0.95, method="percentile", rng=np.random.default_rng(seed)
    )
    return {"iqm": point, "ci_low": float(result.confidence_interval.low), "ci_high": float(result.confidence_interval.high)}


def run_metrics(returns: np.ndarray, threshold: float) -> dict[str, float | int | None]:
    """Per-run metrics: mean over all episodes, mean and within-run std of the last 200, episodes to threshold."""
    returns = np.asarray(returns, dtype=np.float64)
    last = returns[-200:]
    return {
        "mean": float(np.mean(returns)),
        "last200_mean": float(np.mean(last)),
        "last200_std": float(np.std(last)),
        "episodes_to_threshold": episodes_to_threshold(returns, threshold),
    }


def group_label(env: str, arm: str, beta: float, normalization: str) -> str:
    details = [f"beta = {beta:g}"]
    if arm == "reinforce_const":
        details.append(f"baseline {-1 / PAPER_BETA[env]:g}")
    if arm == "rs_rescaled":
        details.append("rescaled weights")
    if normalization != "step":
        details.append("per-episode loss")
    return f"{env}: {arm} ({', '.join(details)})"


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """
    Summary of ``results.csv`` rows, per (env, arm, beta, normalisation): for each metric of :func:`run_metrics`, the
    IQM over seeds and its 95% bootstrap interval; for the episodes to threshold also the median over seeds and the
    number of seeds that never reach it (for the IQM, those count as the episode budget: a lower bound).
    """
    runs: dict[tuple, dict[int, list[float]]] = {}
    budget: dict[tuple, int] = {}
    for row in rows:
        key = (row["env"], row["arm"], float(row["beta"]), row["loss_normalization"])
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
            "seeds": len(per_seed),
            "episodes": budget[key],
            "mean": iqm_with_interval([m["mean"] for m in per_seed.values()]),
            "last200_mean": iqm_with_interval([m["last200_mean"] for m in per_seed.values()]),
            "last200_std": iqm_with_interval([m["last200_std"] for m in per_seed.values()]),
            "episodes_to_threshold": {
                "threshold": THRESHOLD[env],
                "median": median,
                "never": never,
                **iqm_with_interval(censored),
            },
            "per_seed": {str(seed): metrics for seed, metrics in per_seed.items()},
        }
    return summary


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


def bootstrap_band(curves: np.ndarray, seed: int = 0, resamples: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    """95% percentile-bootstrap band of the mean curve over seeds (rows)."""
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(curves), size=(resamples, len(curves)))
    means = curves[picks].mean(axis=1)
    return np.percentile(means, 2.5, axis=0), np.percentile(means, 97.5, axis=0)


def plot_curves(rows: list[dict[str, Any]], out: Path, sweep: bool) -> Path:
    """Mean return per episode (smoothed over 20 episodes) with a 95% bootstrap band, per group; a panel per env."""
    from matplotlib.figure import Figure

    curves: dict[str, dict[tuple, dict[int, list[float]]]] = {}
    for row in rows:
        if (row["arm"] == "sweep") != sweep:
            continue
        key = (row["arm"], float(row["beta"]), row["loss_normalization"])
        curves.setdefault(row["env"], {}).setdefault(key, {}).setdefault(int(row["seed"]), []).append(float(row["return"]))
    envs = sorted(curves) or ["(no runs)"]
    figure = Figure(figsize=(6.5 * len(envs), 4.5))
    axes = figure.subplots(1, len(envs), squeeze=False)[0]
    for axis, env in zip(axes, envs, strict=True):
        for (arm, beta, normalization), seeds in sorted(curves.get(env, {}).items()):
            length = min(len(v) for v in seeds.values())
            smoothed = moving_average(np.array([v[:length] for v in seeds.values()]), SMOOTHING)
            low, high = bootstrap_band(smoothed)
            x = np.arange(1, length + 1)
            label = f"beta = {beta:g}" if sweep else group_label(env, arm, beta, normalization).split(": ", 1)[1]
            (line,) = axis.plot(x, smoothed.mean(axis=0), label=f"{label} ({len(seeds)} seeds)")
            axis.fill_between(x, low, high, color=line.get_color(), alpha=0.2)
        axis.set_title(f"{env}: {'risk-sensitive REINFORCE by beta' if sweep else 'arms'}")
        axis.set_xlabel("episode")
        axis.set_ylabel(f"return ({SMOOTHING}-episode mean; 95% bootstrap band over seeds)")
        axis.grid(alpha=0.3)
        if curves.get(env):
            axis.legend(fontsize="small")
        else:
            axis.text(0.5, 0.5, "no runs of this kind", ha="center", va="center", transform=axis.transAxes)
    figure.tight_layout()
    path = out / ("beta_sweep.png" if sweep else "learning_curves.png")
    figure.savefig(path, dpi=110)
    return path


def collect_rows(out: Path) -> list[dict[str, Any]]:
    """Every finished run under ``out/runs`` as ``results.csv`` rows (partial or corrupt files are skipped)."""
    rows = []
    for path in sorted((out / "runs").glob("*/*.json")):
        try:
            record = json.loads(path.read_text())
            spec = RunSpec(**record["spec"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if read_run(spec, out) is None:
            continue
        for index, (ret, length, steps) in enumerate(
            zip(record["returns"], record["lengths"], record["timesteps"], strict=True)
        ):
            rows.append(
                {
                    "env": spec.env,
                    "arm": spec.arm,
                    "beta": spec.beta,
                    "loss_normalization": spec.loss_normalization,
                    "seed": spec.seed,
                    "episode": index + 1,
                    "return": ret,
                    "length": length,
                    "timesteps": steps,
                }
            )
    return rows


def write_outputs(out: Path) -> dict[str, Any]:
    """Write results.csv, the two PNGs, summary.json and summary.md from the finished runs in ``out``."""
    rows = collect_rows(out)
    with (out / "results.csv").open("w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    plot_curves(rows, out, sweep=False)
    plot_curves(rows, out, sweep=True)
    summary = summarize(read_csv(out / "results.csv"))
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    (out / "summary.md").write_text(summary_markdown(summary))
    return summary


def read_csv(path: Path) -> list[dict[str, Any]]:
    with path.open(newline="") as file:
        return list(csv.DictReader(file))


def build_specs(args: argparse.Namespace) -> list[RunSpec]:
    specs = []
    for env in args.env:
        for arm in args.arms:
            betas = args.betas if arm == "sweep" else [PAPER_BETA[env] if arm in RS_ARMS else 0.0]
            normalizations = ["step"] if arm == "sweep" else args.loss_normalizations
            for beta in betas:
                for normalization in normalizations:
                    for seed in range(args.seeds):
                        specs.append(RunSpec(env, arm, float(beta), normalization, seed, args.episodes))
    return specs


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m sb3_rsreinforce.experiments", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    reproduce = commands.add_parser("reproduce", help="run the paper's protocol", description=__doc__)
    reproduce.formatter_class = argparse.RawDescriptionHelpFormatter
    reproduce.add_argument("--env", nargs="+", choices=sorted(ENVS), default=["CartPole"])
    reproduce.add_argument("--seeds", type=int, default=20, help="seeds per arm (and beta, and normalisation)")
    reproduce.add_argument("--episodes", type=int, default=2000, help="episodes per run, a multiple of 10")
    reproduce.add_argument("--workers", type=int, default=max(1, (os.cpu_count() or 2)), help="processes (1: this one)")
    reproduce.add_argument("--out", type=Path, default=Path("runs/paper"))
    reproduce.add_argument(
        "--arms", nargs="+", choices=ARMS, default=["rs", "reinforce", "reinforce_value", "reinforce_const"]
    )
    reproduce.add_argument("--betas", nargs="+", type=float, default=list(DEFAULT_BETAS), help="betas of the sweep arm")
    reproduce.add_argument(
        "--loss-normalizations", nargs="+", choices=NORMALIZATIONS, default=["step"], help="for every arm but the sweep"
    )
    args = reproduce_checks(parser, parser.parse_args(argv))
    return args


def reproduce_checks(parser: argparse.ArgumentParser, args: argparse.Namespace) -> argparse.Namespace:
    if args.seeds < 1:
        parser.error(f"--seeds must be >= 1, got {args.seeds}")
    if args.episodes < EPISODES_PER_UPDATE or args.episodes % EPISODES_PER_UPDATE:
        parser.error(f"--episodes must be a positive multiple of {EPISODES_PER_UPDATE}, got {args.episodes}")
    if args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    if any(not math.isfinite(beta) for beta in args.betas):
        parser.error("--betas must be finite numbers")
    return args


def main(argv: Sequence[str] | None = None) -> None:
    args = parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    try:
        run_all(build_specs(args), args.out, args.workers)
    except KeyboardInterrupt:
        print("\ninterrupted: finished runs are kept; rerun the same command to go on", file=sys.stderr)
        raise SystemExit(130) from None
    summary = write_outputs(args.out)
    print(f"{len(summary)} groups, {time.perf_counter() - start:.0f} s; wrote {args.out}/summary.md and the other outputs")


if __name__ == "__main__":
    main()
