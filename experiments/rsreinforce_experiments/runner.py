"""
Training runs: one per spec, in worker processes, each written atomically to its own file and resumed by name.

A spec is anything with the :class:`~rsreinforce_experiments.study.Run` shape. The runner only trains, writes,
reads back and skips what is finished; it knows no study.
"""

import argparse
import json
import os
from collections.abc import Sequence
from contextlib import closing
from pathlib import Path
from typing import Any

from rsreinforce_experiments.backends import BACKENDS, FAULT_VARIABLE, Failure, local_outcomes, ray_outcomes
from rsreinforce_experiments.study import Run


def write_atomically(path: Path, record: dict[str, Any]) -> None:
    """Write JSON to a temporary file beside ``path``, then rename: a reader never sees a half-written file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_text(json.dumps(record))
    os.replace(temporary, path)


def read_run(spec: Run, out: Path) -> dict[str, Any] | None:
    """
    :return: the finished run's record, or None if it is missing, partial, corrupt or of another spec (a spec
        written before a field with a default was added is the spec with that default)
    """
    try:
        record = json.loads(spec.path(out).read_text())
        same = type(spec)(**record["spec"]) == spec
    except (OSError, ValueError, TypeError, KeyError):
        return None
    if not same or not spec.is_complete(record):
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
    :param backend: ``"local"`` or ``"ray"`` (see :mod:`~rsreinforce_experiments.backends`)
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


def write_summary(out: Path, markdown: str, document: Any = None, echo: bool = False) -> None:
    """
    A study's summary: ``out/summary.md`` and, when ``document`` is given, ``out/summary.json`` (indented JSON).

    :param echo: also print the Markdown (a short table)
    """
    out.mkdir(parents=True, exist_ok=True)
    if document is not None:
        (out / "summary.json").write_text(json.dumps(document, indent=2))
    (out / "summary.md").write_text(markdown)
    if echo:
        print(markdown, end="")


def read_records(run_class: type, out: Path) -> list[dict[str, Any]]:
    """
    Every finished run's record under ``out/runs``, in the order of their paths. A file that is partial, corrupt, of
    another kind of run, or not where its spec puts it is left out (a rerun redoes it).

    :param run_class: the study's run class, ``run_class(**record["spec"])``
    :param out: the study's folder
    """
    records = []
    for path in sorted((out / "runs").glob("*/*.json")):
        try:
            spec = run_class(**json.loads(path.read_text())["spec"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if spec.path(out) == path and (record := read_run(spec, out)) is not None:
            records.append(record)
    return records


def add_seed_arguments(parser: argparse.ArgumentParser, seeds: int, first: int = 0) -> None:
    """``--seeds N`` (how many) and ``--first-seed S``: the seeds S, S + 1, ..., S + N - 1."""
    parser.add_argument("--seeds", type=int, default=seeds, help="seeds per group of runs")
    parser.add_argument("--first-seed", type=int, default=first, help="the first seed (the others follow it)")


def seed_range(args: argparse.Namespace) -> range:
    """:return: the seeds of ``--seeds`` and ``--first-seed``"""
    return range(args.first_seed, args.first_seed + args.seeds)


def add_runner_arguments(parser: argparse.ArgumentParser, out: str) -> None:
    """The runner's options, for every study: ``--workers``, ``--out``, ``--backend``, ``--ray-address``."""
    parser.add_argument("--workers", type=int, default=max(1, os.cpu_count() or 2), help="processes (1: this one)")
    parser.add_argument("--out", type=Path, default=Path(out), help="the sweep's folder (rerun to resume)")
    parser.add_argument(
        "--backend", choices=BACKENDS, default="local", help="ray: one Ray task per run (pip install '.[ray]')"
    )
    parser.add_argument(
        "--ray-address", default=None, help="with --backend ray: 'auto' or HOST:PORT joins a cluster (default: start one here)"
    )
