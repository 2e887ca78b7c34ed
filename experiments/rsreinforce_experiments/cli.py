"""
``python -m rsreinforce_experiments STUDY ...``: one command line for every study of
:mod:`~rsreinforce_experiments.studies`, with the runner's options (``--workers``, ``--out``, ``--backend``,
``--ray-address``) and ``--report-only`` beside each study's own.
"""

import argparse
import math
import sys
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING

from sb3_rsreinforce.common.extras import MissingExtraError, require_extra
from rsreinforce_experiments.runner import SweepFailed, add_runner_arguments, read_records, run_all
from rsreinforce_experiments.study import Study

if TYPE_CHECKING:
    from rsreinforce_experiments.studies import Command

PROG = "python -m rsreinforce_experiments"
DISTRIBUTION = "rsreinforce-experiments"
DESCRIPTION = (
    "Run a study: train every run of its arguments that has no finished record in --out (each run written "
    "atomically to OUT/runs/<group>/<run>.json, so a rerun resumes), then write its summary and figures from every "
    "record in --out. `STUDY --help` describes a study."
)


def build_parser(studies: "dict[str, Command]") -> argparse.ArgumentParser:
    """
    :param studies: the studies by command name (:data:`~rsreinforce_experiments.studies.STUDIES`)
    :return: the parser: one subcommand per study, its own options and the runner's
    """
    parser = argparse.ArgumentParser(prog=PROG, description=DESCRIPTION)
    commands = parser.add_subparsers(dest="study", required=True, metavar="STUDY")
    for name, (study, defaults, line) in studies.items():
        doc = (study.__doc__ or "").strip()
        command = commands.add_parser(name, help=line, description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
        study.add_arguments(command)
        add_runner_arguments(command, study.OUT)
        command.add_argument(
            "--report-only", action="store_true", help="train nothing: write the summary and figures of the records in --out"
        )
        command.set_defaults(**defaults)
    return parser


def check(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """A usage error (exit code 2) for the runner's options, and the options every study shares, out of range."""
    if args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    if args.ray_address is not None and args.backend != "ray":
        parser.error("--ray-address needs --backend ray")
    if getattr(args, "seeds", 1) < 1:
        parser.error(f"--seeds must be >= 1, got {args.seeds}")
    if getattr(args, "first_seed", 0) < 0:
        parser.error(f"--first-seed must be >= 0, got {args.first_seed}")
    if any(not math.isfinite(beta) for beta in getattr(args, "betas", [])):
        parser.error("--betas must be finite numbers")
    timesteps = getattr(args, "timesteps", None)  # None: the study's per-env default
    if timesteps is not None and timesteps < 1:
        parser.error(f"--timesteps must be >= 1, got {timesteps}")


def require_extras(study: Study, args: argparse.Namespace) -> None:
    """
    Exit with one line naming the extra, before any run: a missing extra must not surface after hours of training.
    Training needs the study's extras, and Ray's with ``--backend ray``.
    """
    try:
        if args.report_only:
            return
        for extra, modules in study.EXTRAS:
            require_extra(extra, *modules, feature=f"{PROG} {args.study}", distribution=DISTRIBUTION)
        if args.backend == "ray":
            require_extra("ray", "ray", feature=f"{PROG} --backend ray", distribution=DISTRIBUTION)
    except MissingExtraError as error:
        sys.exit(f"{PROG}: error: {error}")


def main(argv: Sequence[str] | None = None) -> None:
    """Run every missing run of the arguments, then write the study's outputs from every record in ``--out``."""
    from rsreinforce_experiments.studies import STUDIES

    parser = build_parser(STUDIES)
    args = parser.parse_args(argv)
    check(parser, args)
    study = STUDIES[args.study].study
    try:
        runs = list(study.runs(args))
    except ValueError as error:
        parser.error(str(error))
    require_extras(study, args)
    args.out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    if not args.report_only:
        try:
            run_all(runs, args.out, args.workers, args.backend, args.ray_address)
        except KeyboardInterrupt:
            print("\ninterrupted: finished runs are kept; rerun the same command to go on", file=sys.stderr)
            raise SystemExit(130) from None
        except SweepFailed as error:  # no summary from part of the runs
            sys.exit(f"{PROG}: error: {error}")
    records = read_records(study.RUN, args.out)
    if not records:
        sys.exit(f"{PROG}: error: no finished run in {args.out}: nothing to summarise")
    summary = study.write_outputs(records, args.out)
    print(
        f"{len(records)} runs, {len(summary)} groups, {time.perf_counter() - start:.0f} s; "
        f"wrote {args.out}/summary.md and the other outputs"
    )


if __name__ == "__main__":
    main()
