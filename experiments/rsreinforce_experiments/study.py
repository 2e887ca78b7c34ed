"""
The two shapes the runner knows: a :class:`Run` (one training run) and a :class:`Study` (a module of
:mod:`rsreinforce_experiments.studies`). The runner and its backends see only these; no study is imported by them.
"""

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar, Protocol


class Run(Protocol):
    """What the runner needs of a run: a frozen dataclass (picklable, and its fields are its identity) with these."""

    __dataclass_fields__: ClassVar[dict[str, Any]]

    @property
    def name(self) -> str: ...

    def path(self, out: Path) -> Path:
        """The run's file under ``out`` (``out/runs/<group>/<name>.json``)."""
        ...

    def train(self, out: Path) -> dict[str, Any]:
        """
        Train (and evaluate) the run.

        :param out: the study's folder, for files a run keeps beside its record (a zoo log folder, say)
        :return: the run's record, JSON-serialisable, holding ``"spec": asdict(self)``
        """
        ...

    def is_complete(self, record: dict[str, Any]) -> bool:
        """Whether ``record`` (with ``"spec"`` already checked) is a finished run of this spec."""
        ...


class Study(Protocol):
    """
    A study module: its runs, how one run trains and measures (its :class:`Run` class), and how the records become a
    summary and figures. The module's docstring is its ``--help``.
    """

    HELP: str
    """One line for the command list."""
    OUT: str
    """The default ``--out``."""
    EXTRAS: tuple[tuple[str, tuple[str, ...]], ...]
    """Extras beyond ``experiments`` that its runs need, each with the modules that tell it is installed."""

    @property
    def RUN(self) -> type:
        """Its :class:`Run` class: ``RUN(**record["spec"])`` is a record's run."""
        ...

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """The study's own options (the runner's are added beside them)."""
        ...

    def runs(self, args: argparse.Namespace) -> Sequence[Run]:
        """
        Every run of the arguments, in the order to train them.

        :raises ValueError: naming the option, if a value is out of range (the command line makes it a usage error)
        """
        ...

    def write_outputs(self, records: Sequence[dict[str, Any]], out: Path) -> dict[str, Any]:
        """Write the summary (``summary.md``, ``summary.json``) and figures of ``records`` into ``out``; return it."""
        ...
