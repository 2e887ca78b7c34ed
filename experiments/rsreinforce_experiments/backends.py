"""
Where the runner's runs execute: ``local`` (this machine's processes) or ``ray`` (one Ray task per run, on one
machine or a cluster).

A backend only trains: it hands each run's record, or its failure, back to the driver, which alone writes run files
(:func:`~rsreinforce_experiments.runner.run_all`). So Ray workers need no shared filesystem, and a worker that
dies never leaves a half-written file.

With ``ray``, a task whose worker process dies (killed, out of memory) is retried by Ray itself, up to
:data:`MAX_RETRIES` times. An exception raised by training is not retried: training is seeded, so it would raise
again. With ``local``, nothing is retried: a worker process that dies fails the runs still in the pool.
"""

import os
import signal
from collections.abc import Generator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rsreinforce_experiments.study import Run

BACKENDS = ("local", "ray")
MAX_RETRIES = 3
"""How many times Ray retries a run whose worker process died, after its first try."""
FAULT_VARIABLE = "SB3_RSREINFORCE_FAULT"
"""
Fault injection, for tests. ``NAME`` makes every try of the run named NAME kill its own worker process (SIGKILL);
``NAME:MARKER`` does so only while the file MARKER does not exist, and creates it first, so only the first try dies.
The driver reads the variable and hands it to each task, so it needs no environment on the workers.
"""


@dataclass(frozen=True)
class Failure:
    """A run that did not finish, and why (its error's type and message)."""

    name: str
    error: str


def strike(fault: str | None, name: str) -> None:
    """Kill this process if ``fault`` (a value of :data:`FAULT_VARIABLE`) names the run ``name``."""
    if not fault:
        return
    target, _, marker = fault.partition(":")
    if target != name:
        return
    if marker:
        if os.path.exists(marker):
            return
        Path(marker).touch()
    os.kill(os.getpid(), signal.SIGKILL)


def keep_freed_memory() -> bool:
    """
    Ask glibc's allocator to keep freed memory for reuse, rather than give blocks of a few MB back to the system
    after each use (its defaults: blocks over 128 KiB mapped and unmapped anew, the heap's top trimmed past 128 KiB).
    A quantile critic's loss builds tensors of ``batch * N * N`` floats at every step (5 MB for QR-DQN's 200
    quantiles); with the defaults, mapping and faulting them in took 29% of a step's CPU time in the kernel. Nothing
    computed changes.

    :return: whether the allocator took the settings (False off glibc: nothing is done)
    """
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("c")
    try:
        mallopt = ctypes.CDLL(name).mallopt if name else None
    except (OSError, AttributeError):
        mallopt = None
    if mallopt is None:
        return False
    trim_threshold, mmap_threshold = -1, -3  # glibc's M_TRIM_THRESHOLD and M_MMAP_THRESHOLD
    return bool(mallopt(trim_threshold, 1 << 30)) and bool(mallopt(mmap_threshold, 1 << 25))  # 32 MiB: glibc's largest


def train_in_worker(spec: Run, out: str, fault: str | None = None) -> dict[str, Any]:
    """
    Worker entry point of both backends: one torch thread (for the run's own subprocesses too), freed memory kept
    (:func:`keep_freed_memory`), then train.
    """
    import torch as th

    strike(fault, spec.name)
    os.environ["OMP_NUM_THREADS"] = "1"
    th.set_num_threads(1)
    keep_freed_memory()
    return spec.train(Path(out))


def describe(error: BaseException) -> str:
    """One line: the error's type and the first line of its message."""
    lines = str(error).strip().splitlines()
    return f"{type(error).__name__}: {lines[0] if lines else ''}".rstrip(": ")


Outcome = tuple[Run, "dict[str, Any] | Failure"]


def local_outcomes(pending: Sequence[Run], out: Path, workers: int, fault: str | None) -> Generator[Outcome, None, None]:
    """Each run's record or failure, as it finishes, from ``workers`` processes (1: in this one)."""
    if workers == 1:
        for spec in pending:
            try:
                yield spec, train_in_worker(spec, str(out), fault)
            except Exception as error:
                yield spec, Failure(spec.name, describe(error))
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(train_in_worker, spec, str(out), fault): spec for spec in pending}
        try:
            for future in as_completed(futures):
                spec = futures[future]
                try:
                    yield spec, future.result()
                except Exception as error:  # BrokenProcessPool too: a worker process died
                    yield spec, Failure(spec.name, describe(error))
        finally:  # Ctrl-C, or the driver stopped early: runs that have not started never will
            for future in futures:
                future.cancel()


def ray_outcomes(
    pending: Sequence[Run], out: Path, workers: int, fault: str | None, address: str | None = None
) -> Generator[Outcome, None, None]:
    """
    Each run's record or failure, as it finishes, from one Ray task per run (one CPU each).

    :param address: ``None`` starts a Ray instance on this machine with ``workers`` CPUs and stops it at the end;
        ``"auto"`` or ``HOST:PORT`` joins a running cluster (``ray start``), whose CPUs then decide. A Ray already
        initialised in this process is used as it is.
    """
    import ray

    owned = not ray.is_initialized()
    if owned and address is None:
        # Ray runs its workers at nice 15 by default; the runs are this instance's whole purpose, as they are the
        # local backend's (which runs them at the driver's priority). RAY_worker_niceness set by the user wins.
        os.environ.setdefault("RAY_worker_niceness", "0")
        ray.init(num_cpus=workers, include_dashboard=False)
    elif owned:
        ray.init(address=address)
    task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(train_in_worker)
    running = {task.remote(spec, str(out), fault): spec for spec in pending}
    try:
        while running:
            done, _ = ray.wait(list(running), num_returns=1)
            spec = running.pop(done[0])
            try:
                yield spec, ray.get(done[0])
            except ray.exceptions.RayTaskError as error:  # training raised: its own error, not Ray's wrapper
                yield spec, Failure(spec.name, describe(error.cause if error.cause is not None else error))
            except ray.exceptions.RayError as error:  # the worker died on every try
                yield spec, Failure(spec.name, f"{describe(error)} (tried {MAX_RETRIES + 1} times)")
    finally:
        if owned and address is None:
            # Stopping the instance stops its workers. No ray.cancel here: cancelling a task whose reply is already on
            # its way (a run that finished as Ctrl-C came) trips a check inside Ray's core worker, which then dies
            # with exit code 1 and a C++ stack trace instead of the driver's one-line interruption (1 in ~5 CI runs).
            ray.shutdown()
        else:
            for ref in running:
                ray.cancel(ref, force=True)
            if owned:
                ray.shutdown()
