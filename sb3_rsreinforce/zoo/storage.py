"""Optuna's database storage for ``train -optimize --storage``: its driver, its tables, its errors in one line."""

import os
import random
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager

from sb3_rsreinforce.common.extras import is_installed, require_extra

POSTGRESQL_DRIVERS = {"postgresql": "psycopg", "postgresql+psycopg": "psycopg"}
"""The driver module each PostgreSQL storage URL scheme loads (SQLAlchemy 2.1 and later: plain is psycopg 3)."""


def check_storage_driver(storage: str | None) -> None:
    """:raises MissingExtraError: a PostgreSQL ``--storage`` whose driver is not installed, naming the ``tune`` extra"""
    scheme = (storage or "").partition("://")[0]
    if scheme in POSTGRESQL_DRIVERS:
        require_extra("tune", "sqlalchemy", POSTGRESQL_DRIVERS[scheme], feature=f"--storage {scheme}://...")


STORAGE_ATTEMPTS = 10
"""How often a worker tries to create Optuna's tables before it gives up (about 35 s of waiting in all)."""


def prepare_storage(storage: str, attempts: int | None = None, wait: float = 1.0) -> None:
    """
    Create Optuna's tables in the RDB storage ``storage`` if they are missing, idempotently, before rl_zoo3 creates
    or loads its study. Workers started together on an empty database race to create them, and the losers' DDL
    fails (PostgreSQL: ``UniqueViolation`` on ``pg_type_typname_nsp_index``, or ``DuplicateTable``); a loser waits
    (``wait`` seconds, jittered, growing) and tries again: by then the tables exist and the try only checks them.
    rl_zoo3's ``create_study(..., load_if_exists=True)`` then creates the study once and loads it everywhere else.

    :param storage: an SQLAlchemy URL (``postgresql://...``)
    :param attempts: tries before the last error is raised (default: :data:`STORAGE_ATTEMPTS`)
    :param wait: the first wait, in seconds
    :raises sqlalchemy.exc.SQLAlchemyError: the last error, if every try failed
    """
    import optuna
    from optuna.exceptions import StorageInternalError
    from sqlalchemy.exc import IntegrityError, ProgrammingError

    attempts = STORAGE_ATTEMPTS if attempts is None else attempts
    for attempt in range(1, attempts + 1):
        try:
            created = optuna.storages.RDBStorage(storage)
        except (IntegrityError, ProgrammingError, StorageInternalError) as error:
            if attempt == attempts:
                cause = error.__cause__ if isinstance(error, StorageInternalError) else error
                raise cause or error from None
            time.sleep(min(wait * attempt, 5.0) * random.uniform(0.5, 1.5))
        else:
            created.engine.dispose()  # rl_zoo3 opens its own
            return


@contextmanager
def one_line_storage_errors(command: str, storage: str | None) -> Iterator[None]:
    """
    A database ``--storage`` that cannot be used (no server on that port, a wrong password, tables that could not be
    created) as one line naming the URL, its password hidden, and exit code 2. ``RSREINFORCE_ZOO_TRACEBACK=1`` shows
    the traceback.
    """
    if storage is None or "://" not in storage or not is_installed("sqlalchemy"):
        yield
        return
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError, SQLAlchemyError

    try:
        yield
    except SQLAlchemyError as error:
        if os.environ.get("RSREINFORCE_ZOO_TRACEBACK"):
            raise
        try:
            url = make_url(storage).render_as_string(hide_password=True)
        except ArgumentError:
            url = "(unparsable URL)"
        reason = (str(getattr(error, "orig", None) or error).strip().splitlines() or ["unknown error"])[0]
        sys.stderr.write(f"rsreinforce-zoo {command}: error: cannot use the Optuna storage {url}: {reason}\n")
        raise SystemExit(2) from None
