"""Tuning across machines: two rsreinforce-zoo workers share one Optuna study on a real PostgreSQL server, which
the tests start (Debian's postgresql package: initdb and pg_ctl on 127.0.0.1, a free port, a temporary folder) and
stop. A worker with a wrong password, or pointed at a port where no server listens, says so in one line."""

import glob
import os
import shutil
import socket
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import optuna
import pytest

from sb3_rsreinforce import zoo
from tests.test_zoo import OPTIMIZE, run_zoo, zoo_command

USER, PASSWORD = "optuna", "secret"


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def server_programs() -> Path:
    """The folder of initdb and pg_ctl: Debian keeps them out of PATH, under /usr/lib/postgresql/<version>/bin."""
    found = shutil.which("pg_ctl") or max(glob.glob("/usr/lib/postgresql/*/bin/pg_ctl"), default=None)
    if found is None:
        pytest.fail("no PostgreSQL server here: install Debian's postgresql package (.ci/run does)")
    return Path(found).parent


@pytest.fixture(scope="module")
def postgres() -> Iterator[str]:
    """A PostgreSQL server of this test module's own; its URL. The server refuses to run as root: it runs as the
    ``postgres`` user that Debian's package creates, in a folder of its own."""
    programs = server_programs()
    as_server = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
    folder = Path(tempfile.mkdtemp(prefix="rsreinforce-postgres-"))
    (folder / "password").write_text(PASSWORD)
    if as_server:
        for path in (folder, folder / "password"):
            shutil.chown(path, "postgres")
    data, port = folder / "data", free_port()
    subprocess.run(
        [*as_server, programs / "initdb", "-D", data, "-U", USER, f"--pwfile={folder / 'password'}", "--auth=scram-sha-256"],
        check=True, capture_output=True,
    )  # fmt: skip
    options = f"-c listen_addresses=127.0.0.1 -p {port} -k {folder}"
    start = [*as_server, programs / "pg_ctl", "-D", data, "-l", folder / "log", "-w", "-o", options, "start"]
    subprocess.run(start, check=True, capture_output=True)
    try:
        yield f"postgresql://{USER}:{PASSWORD}@127.0.0.1:{port}/postgres"
    finally:
        subprocess.run([*as_server, programs / "pg_ctl", "-D", data, "-m", "fast", "-w", "stop"], check=True)
        shutil.rmtree(folder)


@pytest.mark.slow
def test_two_workers_share_one_study_on_postgresql(postgres, tmp_path):
    # Created once before the workers, as the docs say: two workers creating Optuna's tables at the same moment in
    # an empty database collide (psycopg.errors.UniqueViolation on "pg_type_typname_nsp_index").
    created = subprocess.run(
        [Path(sys.executable).parent / "optuna", "create-study", "--storage", postgres, "--study-name", "pg",
         "--direction", "maximize"], capture_output=True, text=True,
    )  # fmt: skip
    assert created.returncode == 0, created.stderr[-3000:]
    shared = ["train", "--env", "CartPole-v1", *OPTIMIZE, "--n-trials", "2", "--storage", postgres, "--study-name", "pg"]
    commands = [
        [*zoo_command(), *shared, "-f", f"worker{i}", "--seed", str(i), "--optimization-log-path", f"worker{i}/trials"]
        for i in (1, 2)
    ]
    options = {"cwd": tmp_path, "stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True}
    workers = [subprocess.Popen(command, **options) for command in commands]
    outputs = [worker.communicate(timeout=300) for worker in workers]
    for worker, (_, stderr) in zip(workers, outputs, strict=True):
        assert worker.returncode == 0, stderr[-3000:]
    # Each worker keeps a folder per trial it ran (rl_zoo3's --optimization-log-path), named by the study's number.
    ran = [sorted(int(p.name.removeprefix("trial_")) for p in (tmp_path / f"worker{i}" / "trials").iterdir()) for i in (1, 2)]
    print(f"trials run by worker 1: {ran[0]}, by worker 2: {ran[1]}")
    study = optuna.load_study(study_name="pg", storage=postgres)
    finished = sorted(t.number for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE)
    assert [len(numbers) for numbers in ran] == [2, 2]  # both workers ran theirs
    assert sorted(ran[0] + ran[1]) == finished == [0, 1, 2, 3]  # in one study, numbered by the server
    assert "beta" in zoo.convert_rsreinforce_params(study.best_trial.params)  # our sampler's parameters


@pytest.mark.slow
@pytest.mark.parametrize(
    ("change", "reason"),
    [
        (lambda url: url.replace(f":{PASSWORD}@", ":wrong@"), 'password authentication failed for user "optuna"'),
        (lambda url: url.rsplit(":", 1)[0] + f":{free_port()}/postgres", "Connection refused"),
    ],
    ids=["wrong password", "no server on the port"],
)
def test_a_storage_that_cannot_be_used_is_one_line(postgres, tmp_path, change, reason):
    url = change(postgres)
    result = run_zoo("train", "--env", "CartPole-v1", *OPTIMIZE, "--n-trials", "1", "--storage", url, "--study-name", "x",
                     "-f", str(tmp_path), cwd=tmp_path)  # fmt: skip
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    [line] = result.stderr.strip().splitlines()
    assert line.startswith("rsreinforce-zoo train: error: cannot use the Optuna storage postgresql://optuna:***@127.0.0.1:")
    assert reason in line and PASSWORD not in line
