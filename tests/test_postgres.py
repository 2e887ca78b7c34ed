"""
Tuning across machines: three rsreinforce-zoo workers, started together on an empty database, share one Optuna study
on a real PostgreSQL server, which the tests start (Debian's postgresql package: initdb and pg_ctl on 127.0.0.1, a free
port, a temporary folder) and stop. A worker with a wrong password, or pointed at a port where no server listens, says
so in one line.

The tests that start the server carry the ``postgres`` marker: they need Debian's postgresql package, which the
README's set-up does not install, so the default run leaves them out and ``.ci/run`` (which installs it) runs them in a
step of their own (``python -m pytest -m postgres``). The race-retry tests below need no server and run by default.
"""

import glob
import os
import shutil
import socket
import subprocess
import tempfile
from collections.abc import Iterator
from pathlib import Path

import optuna
import pytest

from sb3_rsreinforce import zoo
from tests.test_zoo import OPTIMIZE, zoo_command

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


def empty_database(url: str, name: str) -> str:
    """A new, empty database on the server of ``url``; :return: its URL"""
    import psycopg

    with psycopg.connect(url, autocommit=True) as connection:
        connection.execute(f"CREATE DATABASE {name}")
    return url.rsplit("/", 1)[0] + f"/{name}"


@pytest.mark.slow
@pytest.mark.postgres
def test_three_workers_started_together_on_an_empty_database_complete_every_trial(postgres, tmp_path):
    # No `optuna create-study` first: the three race to create Optuna's tables and the study, as a SLURM array's do.
    storage = empty_database(postgres, "race")
    shared = ["train", "--env", "CartPole-v1", *OPTIMIZE, "--n-trials", "1", "--storage", storage, "--study-name", "pg"]
    commands = [
        [*zoo_command(), *shared, "-f", f"worker{i}", "--seed", str(i), "--optimization-log-path", f"worker{i}/trials"]
        for i in (1, 2, 3)
    ]
    options = {"cwd": tmp_path, "stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True}
    workers = [subprocess.Popen(command, **options) for command in commands]
    outputs = [worker.communicate(timeout=300) for worker in workers]
    for worker, (_, stderr) in zip(workers, outputs, strict=True):
        assert worker.returncode == 0, stderr[-3000:]
    # Each worker keeps a folder per trial it ran (rl_zoo3's --optimization-log-path), named by the study's number.
    ran = [
        sorted(int(p.name.removeprefix("trial_")) for p in (tmp_path / f"worker{i}" / "trials").iterdir()) for i in (1, 2, 3)
    ]
    print(f"trials run by the workers: {ran}")
    study = optuna.load_study(study_name="pg", storage=storage)
    finished = sorted(t.number for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE)
    assert [len(numbers) for numbers in ran] == [1, 1, 1]  # every worker ran its one
    assert sorted(ran[0] + ran[1] + ran[2]) == finished == [0, 1, 2]  # in one study, numbered by the server
    assert "beta" in zoo.converters()["rsreinforce"](study.best_trial.params)  # our sampler's parameters


@pytest.mark.slow
@pytest.mark.postgres
@pytest.mark.parametrize(
    ("change", "reason"),
    [
        (lambda url: url.replace(f":{PASSWORD}@", ":wrong@"), 'password authentication failed for user "optuna"'),
        (lambda url: url.rsplit(":", 1)[0] + f":{free_port()}/postgres", "Connection refused"),
    ],
    ids=["wrong password", "no server on the port"],
)
def test_a_storage_that_cannot_be_used_is_one_line(postgres, tmp_path, change, reason, capsys):
    # In this process: the console script's one line and exit status are test_zoo's (a bad YAML file).
    url = change(postgres)
    with pytest.raises(SystemExit) as info:
        zoo.main(["train", "--env", "CartPole-v1", *OPTIMIZE, "--n-trials", "1", "--storage", url, "--study-name", "x",
                  "-f", str(tmp_path)])  # fmt: skip
    assert info.value.code == 2
    stderr = capsys.readouterr().err
    assert "Traceback" not in stderr
    [line] = stderr.strip().splitlines()
    assert line.startswith("rsreinforce-zoo train: error: cannot use the Optuna storage postgresql://optuna:***@127.0.0.1:")
    assert reason in line and PASSWORD not in line


class RacingStorage:
    """Stands in for optuna's RDBStorage: its first ``losses`` constructions lose the table-creation race."""

    losses = 2
    tries = 0

    def __init__(self, url: str) -> None:
        from sqlalchemy.exc import IntegrityError

        RacingStorage.tries += 1
        if RacingStorage.tries <= RacingStorage.losses:
            orig = Exception('duplicate key value violates unique constraint "pg_type_typname_nsp_index"')
            raise IntegrityError("CREATE TYPE studydirection", {}, orig)
        self.engine = type("Engine", (), {"dispose": lambda self: None})()


def test_a_worker_that_loses_the_table_race_waits_and_tries_again(monkeypatch):
    monkeypatch.setattr(optuna.storages, "RDBStorage", RacingStorage)
    monkeypatch.setattr(RacingStorage, "tries", 0)
    zoo.prepare_storage("postgresql://u:p@127.0.0.1:1/db", attempts=3, wait=0.001)
    assert RacingStorage.tries == 3  # lost twice, then found the tables


def test_a_worker_that_loses_every_try_says_so_in_one_line_without_the_password(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(optuna.storages, "RDBStorage", RacingStorage)
    monkeypatch.setattr(RacingStorage, "tries", 0)
    monkeypatch.setattr(RacingStorage, "losses", 10**6)
    monkeypatch.setattr(zoo.storage, "STORAGE_ATTEMPTS", 2)
    monkeypatch.setattr(zoo.storage.time, "sleep", lambda seconds: None)
    url = f"postgresql://{USER}:{PASSWORD}@127.0.0.1:1/db"
    with pytest.raises(SystemExit) as info:
        zoo.main(["train", "--env", "CartPole-v1", *OPTIMIZE, "--storage", url, "-f", str(tmp_path)])
    [line] = capsys.readouterr().err.strip().splitlines()
    assert info.value.code == 2 and RacingStorage.tries == 2
    assert line == (
        "rsreinforce-zoo train: error: cannot use the Optuna storage postgresql://optuna:***@127.0.0.1:1/db: "
        'duplicate key value violates unique constraint "pg_type_typname_nsp_index"'
    )
