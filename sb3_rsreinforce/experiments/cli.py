"""``python -m sb3_rsreinforce.experiments reproduce ...``: the command line of the reproduction."""

import argparse
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from sb3_rsreinforce.common.extras import MissingExtraError, require_extra
from sb3_rsreinforce.common.options import LOSS_NORMALIZATIONS
from sb3_rsreinforce.experiments import __doc__ as DESCRIPTION
from sb3_rsreinforce.experiments.paper import (
    ARMS,
    DEFAULT_BETAS,
    ENVS,
    EPISODES_PER_UPDATE,
    build_specs,
)
from sb3_rsreinforce.experiments.runner import run_all

EXTRA_MODULES = ("scipy", "matplotlib", "yaml", "tqdm")
PROG = "python -m sb3_rsreinforce.experiments"


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """:return: the parsed and checked arguments of ``reproduce`` (a usage error, exit code 2, otherwise)"""
    assert DESCRIPTION is not None
    parser = argparse.ArgumentParser(prog=PROG, description=DESCRIPTION.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    reproduce = commands.add_parser("reproduce", help="run the paper's protocol", description=DESCRIPTION)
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
        "--loss-normalizations", nargs="+", choices=LOSS_NORMALIZATIONS, default=["step"], help="for every arm but the sweep"
    )
    args = reproduce_checks(parser, parser.parse_args(argv))
    return args


def reproduce_checks(parser: argparse.ArgumentParser, args: argparse.Namespace) -> argparse.Namespace:
    """:return: ``args``, if every value is in range; a usage error otherwise"""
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
    """Run every missing run of the arguments, then write the outputs."""
    args = parse_args(argv)
    try:  # before any run: a missing extra must not surface after hours of training
        require_extra("experiments", *EXTRA_MODULES, feature=PROG)
    except MissingExtraError as error:
        sys.exit(f"{PROG}: error: {error}")
    from sb3_rsreinforce.experiments.report import write_outputs  # SciPy and Matplotlib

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
