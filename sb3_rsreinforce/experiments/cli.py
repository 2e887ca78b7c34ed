"""``python -m sb3_rsreinforce.experiments reproduce ...``: the command line of the reproduction."""

import argparse
import math
import sys
import time
from collections.abc import Sequence

from sb3_rsreinforce.common.extras import MissingExtraError, require_extra
from sb3_rsreinforce.common.options import LOSS_NORMALIZATIONS
from sb3_rsreinforce.experiments import __doc__ as DESCRIPTION
from sb3_rsreinforce.experiments.paper import (
    ADAM_EPS,
    ARMS,
    DEFAULT_BETAS,
    ENVS,
    EPISODES_PER_UPDATE,
    build_specs,
)
from sb3_rsreinforce.experiments import risky_path, robustness
from sb3_rsreinforce.experiments.runner import Run, SweepFailed, add_runner_arguments, read_run, run_all

EXTRA_MODULES = ("scipy", "matplotlib", "yaml", "tqdm")
PROG = "python -m sb3_rsreinforce.experiments"
RISKY_DOC = risky_path.__doc__


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """:return: the parsed and checked arguments of ``reproduce`` (a usage error, exit code 2, otherwise)"""
    assert DESCRIPTION is not None
    parser = argparse.ArgumentParser(prog=PROG, description=DESCRIPTION.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    reproduce = commands.add_parser("reproduce", help="run the paper's protocol", description=DESCRIPTION)
    reproduce.formatter_class = argparse.RawDescriptionHelpFormatter
    reproduce.add_argument("--env", nargs="+", choices=sorted(ENVS), default=["CartPole"])
    reproduce.add_argument("--seeds", type=int, default=20, help="seeds per arm (and beta, and normalisation)")
    reproduce.add_argument("--episodes", type=int, default=2000, help="episodes per run, a multiple of the batch")
    add_runner_arguments(reproduce, "runs/paper")
    reproduce.add_argument(
        "--arms", nargs="+", choices=ARMS, default=["rs", "reinforce", "reinforce_value", "reinforce_const"]
    )
    reproduce.add_argument("--betas", nargs="+", type=float, default=list(DEFAULT_BETAS), help="betas of the sweep arm")
    reproduce.add_argument(
        "--loss-normalizations", nargs="+", choices=LOSS_NORMALIZATIONS, default=["step"], help="for every arm but the sweep"
    )
    reproduce.add_argument(
        "--episodes-per-update", type=int, default=EPISODES_PER_UPDATE, help="the batch (1: Algorithm 1 as written)"
    )
    reproduce.add_argument("--adam-eps", type=float, default=ADAM_EPS, help="Adam's eps (the authors' code: 1e-8)")
    risky = commands.add_parser(
        "risky-path", help="benchmark 2a: learned routes on SlipperyGridEnv against the exact DP", description=RISKY_DOC
    )
    risky.formatter_class = argparse.RawDescriptionHelpFormatter
    risky.add_argument("--seeds", type=int, default=10, help="seeds per arm and beta")
    risky.add_argument("--arms", nargs="+", choices=risky_path.ARMS, default=list(risky_path.DEFAULT_ARMS))
    risky.add_argument("--betas", nargs="+", type=float, default=list(risky_path.BETAS))
    risky.add_argument("--timesteps", type=int, default=risky_path.TIMESTEPS, help="training steps per run")
    add_runner_arguments(risky, "runs/risky_path")
    robust = commands.add_parser(
        "robustness", help="benchmark 2b: models trained on nominal physics, evaluated on perturbed physics",
        description=robustness.__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )  # fmt: skip
    robust.add_argument("--env", nargs="+", choices=robustness.ENVS, default=list(robustness.ENVS))
    robust.add_argument("--arms", nargs="+", choices=robustness.ARMS, default=list(robustness.DEFAULT_ARMS))
    robust.add_argument("--betas", nargs="+", type=float, default=list(robustness.BETAS), help="of the rsreinforce arm")
    robust.add_argument("--seeds", type=int, default=10, help="seeds per arm (and beta)")
    robust.add_argument("--timesteps", type=int, default=None, help="training steps per run (default: the env's budget)")
    add_runner_arguments(robust, "runs/robustness")
    args = parser.parse_args(argv)
    if args.command == "reproduce":
        return reproduce_checks(parser, args)
    return common_checks(parser, args)


def common_checks(parser: argparse.ArgumentParser, args: argparse.Namespace) -> argparse.Namespace:
    """:return: ``args``, if the options every command has are in range; a usage error otherwise"""
    if args.seeds < 1:
        parser.error(f"--seeds must be >= 1, got {args.seeds}")
    if args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    if args.ray_address is not None and args.backend != "ray":
        parser.error("--ray-address needs --backend ray")
    if any(not math.isfinite(beta) for beta in args.betas):
        parser.error("--betas must be finite numbers")
    timesteps = getattr(args, "timesteps", None)  # None: robustness's per-env default
    if timesteps is not None and timesteps < 1:
        parser.error(f"--timesteps must be >= 1, got {args.timesteps}")
    return args


def reproduce_checks(parser: argparse.ArgumentParser, args: argparse.Namespace) -> argparse.Namespace:
    """:return: ``args``, if every value is in range; a usage error otherwise"""
    if args.episodes_per_update < 1:
        parser.error(f"--episodes-per-update must be >= 1, got {args.episodes_per_update}")
    if args.episodes < args.episodes_per_update or args.episodes % args.episodes_per_update:
        batch = args.episodes_per_update
        parser.error(f"--episodes must be a positive multiple of --episodes-per-update ({batch}), got {args.episodes}")
    if not (math.isfinite(args.adam_eps) and args.adam_eps > 0):
        parser.error(f"--adam-eps must be a positive number, got {args.adam_eps}")
    return common_checks(parser, args)


def main(argv: Sequence[str] | None = None) -> None:
    """Run every missing run of the arguments, then write the outputs."""
    args = parse_args(argv)
    try:  # before any run: a missing extra must not surface after hours of training
        require_extra("experiments", *EXTRA_MODULES, feature=PROG)
    except MissingExtraError as error:
        sys.exit(f"{PROG}: error: {error}")
    try:
        if args.command == "robustness":
            require_extra("zoo", "rl_zoo3", feature=f"{PROG} robustness")
        if args.backend == "ray":
            require_extra("ray", "ray", feature=f"{PROG} --backend ray")
    except MissingExtraError as error:
        sys.exit(f"{PROG}: error: {error}")
    from sb3_rsreinforce.experiments.report import write_outputs  # SciPy and Matplotlib

    args.out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    specs: list[Run]
    if args.command == "reproduce":
        specs = list(build_specs(args))
    elif args.command == "risky-path":
        specs = list(risky_path.build_runs(args.arms, args.betas, args.seeds, args.timesteps))
    else:
        specs = list(robustness.build_runs(args.env, args.arms, args.betas, args.seeds, args.timesteps))
    try:
        run_all(specs, args.out, args.workers, args.backend, args.ray_address)
    except KeyboardInterrupt:
        print("\ninterrupted: finished runs are kept; rerun the same command to go on", file=sys.stderr)
        raise SystemExit(130) from None
    except SweepFailed as error:  # no summary from part of the runs
        sys.exit(f"{PROG}: error: {error}")
    if args.command == "reproduce":
        summary = write_outputs(args.out)  # reads every run under OUT itself (also runs of earlier commands)
    else:
        records = [record for spec in specs if (record := read_run(spec, args.out)) is not None]
        benchmark = risky_path if args.command == "risky-path" else robustness
        summary = benchmark.write_outputs(records, args.out)
    print(f"{len(summary)} groups, {time.perf_counter() - start:.0f} s; wrote {args.out}/summary.md and the other outputs")


if __name__ == "__main__":
    main()
