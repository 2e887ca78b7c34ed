"""The runner's backends: Ray gives the local backend's results, survives a killed worker, names a run that always
fails, keeps its finished runs when its driver is interrupted (and a rerun does only the missing ones), and leaves no
Ray process behind."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import ray

from rsreinforce_experiments import backends, cli
from rsreinforce_experiments.backends import FAULT_VARIABLE
from rsreinforce_experiments.studies import paper

TINY = ["reproduce", "--env", "CartPole", "--seeds", "2", "--episodes", "30", "--arms", "rs", "reinforce", "--workers", "2"]
VICTIM = "rs__beta-0.01__step__seed1"


def ray_processes() -> set[int]:
    """Process ids of Ray's daemons (raylet, GCS server) on this machine."""
    pids = set()
    for entry in Path("/proc").iterdir():
        try:
            program = (entry / "cmdline").read_bytes().split(b"\0")[0]
        except OSError:  # not a process, or it ended
            continue
        if program.endswith((b"/raylet", b"/gcs_server")):
            pids.add(int(entry.name))
    return pids


def assert_none_left(before: set[int], timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while (left := ray_processes() - before) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not left, f"Ray processes outlived their instance: {sorted(left)}"


def records(out: Path) -> dict[str, dict]:
    """Every run file's record by file name, without its wall time."""
    found = {}
    for path in (out / "runs").glob("*/*.json"):
        record = json.loads(path.read_text())
        record.pop("seconds")
        found[path.name] = record
    return found


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    cli.main([*TINY, "--workers", "1", "--out", str(out)])  # in this process: the records are the same with 2 workers
    return out


@pytest.fixture(scope="module")
def ray_instance():
    """One 2-CPU Ray instance for the tests that share it (the runner uses a Ray this process has started)."""
    before = ray_processes()
    niceness = os.environ.setdefault("RAY_worker_niceness", "0")
    ray.init(num_cpus=2, include_dashboard=False)
    yield
    ray.shutdown()
    if niceness == "0":
        os.environ.pop("RAY_worker_niceness")
    assert_none_left(before)


@pytest.mark.slow
def test_ray_gives_the_local_results(local_run, ray_instance, tmp_path):
    cli.main([*TINY, "--backend", "ray", "--out", str(tmp_path)])
    assert (tmp_path / "results.csv").read_bytes() == (local_run / "results.csv").read_bytes()
    assert json.loads((tmp_path / "summary.json").read_text()) == json.loads((local_run / "summary.json").read_text())
    assert records(tmp_path) == records(local_run) and len(records(tmp_path)) == 4


@pytest.mark.slow
def test_a_worker_killed_on_its_first_try_is_retried(local_run, ray_instance, tmp_path, monkeypatch):
    marker = tmp_path / "killed-once"
    monkeypatch.setenv(FAULT_VARIABLE, f"{VICTIM}:{marker}")
    cli.main([*TINY, "--backend", "ray", "--out", str(tmp_path / "sweep")])
    assert marker.exists()  # the first try did kill its worker (it touches the marker just before)
    assert records(tmp_path / "sweep") == records(local_run)  # and the retry's record is a clean run's


@pytest.mark.slow
def test_a_run_whose_worker_always_dies_fails_the_sweep_by_name(local_run, ray_instance, tmp_path, monkeypatch):
    monkeypatch.setenv(FAULT_VARIABLE, VICTIM)
    # One retry, not the default's MAX_RETRIES: each try starts a fresh worker process (torch and SB3 imported anew),
    # and the count is read when the sweep starts, so the message must name it.
    monkeypatch.setattr(backends, "MAX_RETRIES", 1)
    with pytest.raises(SystemExit) as info:
        cli.main([*TINY, "--backend", "ray", "--out", str(tmp_path)])
    message = str(info.value.code)
    assert "1 of 4 runs failed" in message
    assert f"{VICTIM}: WorkerCrashedError: " in message and "(tried 2 times)" in message
    expected = records(local_run)
    del expected[f"{VICTIM}.json"]
    assert records(tmp_path) == expected  # every other run written, and clean
    assert not (tmp_path / "summary.json").exists() and not (tmp_path / "results.csv").exists()


def test_a_run_that_raises_fails_the_sweep_by_name_and_the_others_are_written(tmp_path, monkeypatch, capsys):
    real = paper.train_run

    def broken_seed0(spec):
        if spec.seed == 0:
            raise ValueError("no such luck")
        return real(spec)

    monkeypatch.setattr(paper, "train_run", broken_seed0)
    args = ["reproduce", "--env", "CartPole", "--seeds", "2", "--episodes", "10", "--arms", "reinforce", "--workers", "1"]
    with pytest.raises(SystemExit) as info:
        cli.main([*args, "--out", str(tmp_path)])
    assert str(info.value.code).endswith(
        "1 of 2 runs failed (every other run is written; rerun to retry these):\n"
        "  reinforce__beta+0__step__seed0: ValueError: no such luck"
    )
    assert sorted(records(tmp_path)) == ["reinforce__beta+0__step__seed1.json"]


@pytest.mark.slow
def test_an_interrupted_ray_driver_resumes_with_only_the_missing_runs(tmp_path, capsys):
    before = ray_processes()
    # Ctrl-C's SIGINT, handled as Python does by default even where this test's own process ignores it (a job
    # started in the background by a non-interactive shell ignores SIGINT, and its children inherit that).
    driver_main = (
        "import runpy, signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
        "runpy.run_module('rsreinforce_experiments', run_name='__main__', alter_sys=True)"
    )
    sweep = ["reproduce", "--env", "CartPole", "--seeds", "4", "--episodes", "40", "--arms", "reinforce", "--workers", "1"]
    command = [sys.executable, "-c", driver_main, *sweep, "--backend", "ray", "--out", str(tmp_path)]
    environment = {**os.environ, "MPLBACKEND": "Agg"}
    driver = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=environment)
    folder = tmp_path / "runs" / "CartPole"
    deadline = time.monotonic() + 120
    while not list(folder.glob("*.json")) and driver.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    driver.send_signal(signal.SIGINT)
    _, stderr = driver.communicate(timeout=60)
    assert driver.returncode == 130, stderr[-3000:]
    assert "interrupted: finished runs are kept" in stderr
    assert_none_left(before)  # the driver's own Ray instance went with it
    finished = {path.name: path.stat().st_mtime_ns for path in folder.glob("*.json")}
    assert 1 <= len(finished) < 4

    # The resume, in this process: which runs are missing is the runner's question, whatever the backend (a Ray
    # sweep's records are the local one's: test_ray_gives_the_local_results).
    cli.main([*sweep, "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert f"{len(finished)} of 4 runs already finished in {tmp_path}; {4 - len(finished)} to go" in out
    assert {name: (folder / name).stat().st_mtime_ns for name in finished} == finished  # not redone
    assert len(list(folder.glob("*.json"))) == 4 and (tmp_path / "summary.json").exists()
