"""
SB3's own tests, with our algorithms in their SB3 parents' places: RSReinforce in A2C's, RSPPO in PPO's, RSDQN in
DQN's, RSSAC in SAC's, RSTD3 in TD3's, RSDDPG in DDPG's, at two betas each. Every test file of SB3's sdist by
default: the plugin keeps the tests that build the parent, so a file that never builds it runs nothing. Opt-in and
slow (about 12 minutes), outside the test suite: ``make sb3-tests``.

    python tests/sb3_suite.py [--algos rsreinforce rsppo] [--betas -0.01 0] [--files test_sde.py ...] [--json out.json]

It needs ``pip install ale-py`` beside the dev extra (test_utils.py imports it). It downloads the sdist of the
installed SB3 from the registry (``pip download --no-deps --no-binary :all: stable-baselines3==VERSION``, which
carries the tests), runs the chosen test files with ``tests/sb3_suite_plugin.py``
(which rebinds the parent's name to ours, and keeps only the tests that build it), and prints the counts per
algorithm and beta, and every failure. Exit code 1 if a test fails that is not one of ``EXPECTED``: the known
differences, each with its reason.
"""

import argparse
import importlib.util
import json
import os
import re
import subprocess
import sys
import tarfile
import tempfile
from importlib import metadata
from pathlib import Path

HERE = Path(__file__).resolve().parent
NOT_AN_IMAGE = "test_cnn.py::test_image_like_input"
"""A CnnPolicy on observations that are not images: ours raise a ValueError at construction that names the fix
(``check_policy_observations``), where SB3's NatureCNN fails an assert; the test expects the AssertionError."""
EXPECTED = {
    "rsreinforce": {
        # learn(n) ends with whole episodes, so num_timesteps passes n (SB3 expects n exactly, or n + n_steps)
        "test_save_load.py::test_set_env",
        # evaluate_policy's "friendly error" test counts steps of a fixed-length rollout; ours ends with an episode
        "test_callbacks.py::test_eval_friendly_error",
        # DummyMultidimensionalAction's episodes never end: a Monte Carlo gradient needs complete episodes, and
        # RSReinforce says so in one line after episode_step_cap steps (SB3's on-policy algorithms bootstrap)
        "test_spaces.py::test_action_spaces",
        NOT_AN_IMAGE,
        # GAE's advantages and the value bootstrapped at a timeout: RSReinforce has neither (Monte Carlo returns of
        # whole episodes; its buffer's `advantages` are the exponential weights)
        "test_gae.py::test_gae_computation",
        "test_gae.py::test_infinite_horizon",
        # the rollout buffer must hold whole episodes: a plain RolloutBuffer is refused with a TypeError naming
        # EpisodeRolloutBuffer
        "test_buffers.py::test_custom_rollout_buffer",
        # budgets sized for A2C's bootstrapped update every 5 steps: 1200 steps are 12 episodes of 100 steps, one
        # RSReinforce update (n_episodes=10); with 10 times the budget the Box case reaches 100 (threshold 90)
        "test_identity.py::test_discrete",
        "test_identity.py::test_continuous",
    },
    "rsppo": {
        # SB3's warning names the class (self.__class__.__name__): "run RSPPO on the GPU", where the test matches
        # "run PPO on the GPU"; the rest of the test passes with the name changed
        "test_run.py::test_ppo_warnings",
        NOT_AN_IMAGE,
    },
    "rsdqn": {
        # reads the run folder DQN_1; ours is RSDQN_1 (learn's tb_log_name, as RSPPO's is RSPPO_1)
        "test_callbacks.py::test_eval_callback_logs_are_written_with_the_correct_timestep",
        # one seed's success rate (> 0.9 after 1500 steps), which DQN itself reaches at seed 0 only: at seeds 0 to 3,
        # DQN 0.92, 0.62, 0.14, 0.72 (mean 0.60) and RSDQN at beta -0.01 0.44, 0.96, 0.84, 0.72 (mean 0.74);
        # at beta 0 RSDQN is DQN and passes
        "test_her.py::test_performance_her",
        NOT_AN_IMAGE,
    },
    "rssac": {NOT_AN_IMAGE},
    "rstd3": {NOT_AN_IMAGE},
    "rsddpg": set(),  # SB3's test_cnn.py builds TD3, not DDPG
}
"""Per algorithm, the tests (file::name, any parameters) that fail by design, each with its reason."""


def sb3_tests(folder: Path) -> Path:
    """SB3's tests folder from the sdist of the installed version, downloaded into ``folder``; :return: the folder"""
    version = metadata.version("stable-baselines3")
    command = [sys.executable, "-m", "pip", "download", "-q", "--no-deps", "--no-binary", ":all:", "-d", str(folder)]
    subprocess.run([*command, f"stable-baselines3=={version}"], check=True)
    [sdist] = folder.glob("stable_baselines3-*.tar.gz")
    with tarfile.open(sdist) as archive:
        archive.extractall(folder, filter="data")
    return folder / f"stable_baselines3-{version}" / "tests"


def run(tests: Path, files: list[str], algo: str, beta: float) -> dict:
    """Run ``files`` with ``algo`` in its parent's place; :return: the counts and the failed tests"""
    environment = {**os.environ, "SB3_SUITE_ALGO": algo, "SB3_SUITE_BETA": str(beta), "MPLBACKEND": "Agg"}
    environment["PYTHONPATH"] = os.pathsep.join([str(HERE), environment.get("PYTHONPATH", "")])
    command = [sys.executable, "-m", "pytest", "-p", "sb3_suite_plugin", "-p", "no:cacheprovider", "-q", "-rf"]
    command += ["-o", "addopts=", "--rootdir", str(tests), *files]
    result = subprocess.run(command, cwd=tests, env=environment, capture_output=True, text=True)
    counts = {
        kind: int(number) for number, kind in re.findall(r"(\d+) (passed|failed|deselected|skipped|error)", result.stdout)
    }
    failed = sorted(set(re.findall(r"^FAILED (\S+?)(?:\[|\s|$)", result.stdout, flags=re.M)))
    failed += sorted(set(re.findall(r"^ERROR (\S+?)(?:\[|\s|$)", result.stdout, flags=re.M)))
    if result.returncode not in (0, 1):  # 1: tests failed; anything else: pytest itself did not run them
        output = result.stdout[-3000:] + result.stderr[-3000:]
        sys.exit(f"tests/sb3_suite.py: error: pytest exited with {result.returncode}:\n{output}")
    return {"algo": algo, "beta": beta, **counts, "failed_tests": failed, "tail": result.stdout.strip().splitlines()[-1]}


NEEDED = {"ale_py": "ale-py", "pandas": "pandas", "matplotlib": "matplotlib"}
"""What SB3's test files import beyond our dev extra (``ale_py``: test_utils.py's Atari envs), by module and package."""


def main() -> None:
    missing = [package for module, package in NEEDED.items() if importlib.util.find_spec(module) is None]
    if missing:
        sys.exit(f"tests/sb3_suite.py: error: SB3's tests import what is not installed: pip install {' '.join(missing)}")
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algos", nargs="+", choices=sorted(EXPECTED), default=sorted(EXPECTED))
    parser.add_argument("--betas", nargs="+", type=float, default=[-0.01, 0.0])
    parser.add_argument("--files", nargs="+", default=None, help="SB3's test files to run (default: every one)")
    parser.add_argument("--json", type=Path, default=None, help="write the counts and failures here")
    args = parser.parse_args()
    results = []
    with tempfile.TemporaryDirectory(prefix="sb3-tests-") as folder:
        tests = sb3_tests(Path(folder))
        files = args.files or sorted(path.name for path in tests.glob("test_*.py"))
        for algo in args.algos:
            for beta in args.betas:
                results.append(run(tests, files, algo, beta))
                row = results[-1]
                print(f"{algo} at beta {beta:g}: {row['tail']}", flush=True)
    unexpected = []
    print("\n| algo | beta | passed | failed | skipped | failed tests |\n| --- | --- | --- | --- | --- | --- |")
    for row in results:
        names = ", ".join(row["failed_tests"]) or "-"
        numbers = " | ".join(str(row.get(kind, 0)) for kind in ("passed", "failed", "skipped"))
        print(f"| {row['algo']} | {row['beta']:g} | {numbers} | {names} |")
        unexpected += [
            f"{row['algo']} (beta {row['beta']:g}): {name}"
            for name in row["failed_tests"]
            if name not in EXPECTED[row["algo"]]
        ]
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    if unexpected:
        sys.exit("tests/sb3_suite.py: error: failures beyond the expected ones:\n  " + "\n  ".join(unexpected))


if __name__ == "__main__":
    main()
