"""
Training runs: one per spec, in worker processes, each written atomically to its own file and resumed by name.

A spec is anything with the :class:`Run` shape: the paper's :class:`~sb3_rsreinforce.experiments.paper.RunSpec`, a
risky-path run, a robustness run. The runner only trains, writes, and skips what is finished.
"""

import argparse
import csv
import json
import os
import time
from collections.abc import Sequence
from contextlib import closing
from dataclasses import asdict
from pathlib import Path
from typing import Any, ClassVar, Protocol

from stable_baselines3.common.callbacks import BaseCallback

from sb3_rsreinforce.experiments.backends import BACKENDS, FAULT_VARIABLE, Failure, local_outcomes, ray_outcomes
from sb3_rsreinforce.experiments.paper import GROUP_COLUMNS, RunSpec, arm_kwargs, make_env

CSV_COLUMNS = (*GROUP_COLUMNS, "seed", "episode", "return", "length", "timesteps")


class Run(Protocol):
    """What the runner needs of a spec: a frozen dataclass (picklable, and its fields are its identity) with these."""

    __dataclass_fields__: ClassVar[dict[str, Any]]

    @property
    def name(self) -> str: ...

    def path(self, out: Path) -> Path:
        """The run's file under ``out``."""
        ...

    def train(self, out: Path) -> dict[str, Any]:
        """
        Train (and evaluate) the run.

        :param out: the sweep's folder, for files a run keeps beside its record (a zoo log folder, say)
        :return: the run's record, JSON-serialisable, holding ``"spec": asdict(self)``
        """
        ...

    def is_complete(self, record: dict[str, Any]) -> bool:
        """Whether ``record`` (with ``"spec"`` already checked) is a finished run of this spec."""
        ...


class EpisodeRecorder(BaseCallback):
    """Keeps (return, length, timesteps) of every episode the Monitor reports, in order."""

    def __init__(self) -> None:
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
    model = RSReinforce(env=make_env(spec.env), seed=spec.seed, device="cpu", **kwargs)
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


def read_run(spec: Run, out: Path) -> dict[str, Any] | None:
    """:return: the finished run's record, or None if it is missing, partial, corrupt or of another spec"""
    try:
        record = json.loads(spec.path(out).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("spec") != asdict(spec) or not spec.is_complete(record):
        return None
    return record


class SweepFailed(RuntimeError):
    """Some runs failed; every other run's file is written. The message names each failed run and its error."""

    def __init__(self, failures: Sequence[Failure], total: int) -> None:
        self.failures = list(failures)
        lines = [f"{len(failures)} of {total} runs failed (every other run is written; rerun to retry these):"]
        lines += [f"  {failure.name}: {failure.error}" for failure in failures]
        super().__init__("\n".join(lines))


def run_all(specs: Sequence[Run], out: Path, workers: int, backend: str = "local", ray_address: str | None = None) -> None:
    """
    Train every spec that has no finished run in ``out``, with a progress bar, and write each record as it comes.

    :param specs: the runs of the sweep
    :param out: the sweep's folder
    :param workers: processes (``local``), or the CPUs of the Ray instance started here (``ray`` without an address)
    :param backend: ``"local"`` or ``"ray"`` (see :mod:`~sb3_rsreinforce.experiments.backends`)
    :param ray_address: ``None`` (start Ray here), ``"auto"`` or ``HOST:PORT`` (join a cluster); ``ray`` only
    :raises SweepFailed: after every other run finished, if some runs failed
    """
    from tqdm import tqdm

    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    pending = [spec for spec in specs if read_run(spec, out) is None]
    print(f"{len(specs) - len(pending)} of {len(specs)} runs already finished in {out}; {len(pending)} to go")
    if not pending:
        return
    fault = os.environ.get(FAULT_VARIABLE)
    if backend == "ray":
        outcomes = ray_outcomes(pending, out, workers, fault, ray_address)
    else:
        outcomes = local_outcomes(pending, out, workers, fault)
    failures = []
    with closing(outcomes), tqdm(total=len(pending), unit="run", desc="runs") as progress:
        for spec, outcome in outcomes:
            if isinstance(outcome, Failure):
                failures.append(outcome)
            else:
                write_atomically(spec.path(out), outcome)
            progress.update()
    if failures:
        raise SweepFailed(failures, len(pending))


def add_runner_arguments(parser: argparse.ArgumentParser, out: str) -> None:
    """The runner's options, for every command that sweeps: ``--workers``, ``--out``, ``--backend``, ``--ray-address``."""
    parser.add_argument("--workers", type=int, default=max(1, os.cpu_count() or 2), help="processes (1: this one)")
    parser.add_argument("--out", type=Path, default=Path(out), help="the sweep's folder (rerun to resume)")
    parser.add_argument(
        "--backend", choices=BACKENDS, default="local", help="ray: one Ray task per run (pip install '.[ray]')"
    )
    parser.add_argument(
        "--ray-address", default=None, help="with --backend ray: 'auto' or HOST:PORT joins a cluster (default: start one here)"
    )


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
                    **{column: getattr(spec, column) for column in GROUP_COLUMNS},
                    "seed": spec.seed,
                    "episode": index + 1,
                    "return": ret,
                    "length": length,
                    "timesteps": steps,
                }
            )
    return rows


def read_csv(path: Path) -> list[dict[str, Any]]:
    with path.open(newline="") as file:
        return list(csv.DictReader(file))
