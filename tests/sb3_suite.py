"""
SB3's own tests, with our algorithms in their SB3 parents' places: RSReinforce in A2C's, RSPPO in PPO's, RSDQN in
DQN's, RSSAC in SAC's, at two betas each. Opt-in and slow (several minutes), outside the test
suite: ``make sb3-tests``.

    python tests/sb3_suite.py [--algos rsreinforce rsppo] [--betas -0.01 0] [--files test_sde.py ...] [--json out.json]

It downloads the sdist of the installed SB3 from the registry (``pip download --no-deps --no-binary :all:
stable-baselines3==VERSION``, which carries the tests), runs the chosen test files with ``tests/sb3_suite_plugin.py``
(which rebinds the parent's name to ours, and keeps only the tests that build it), and prints the counts per
algorithm and beta, and every failure. Exit code 1 if a test fails that is not one of ``EXPECTED``: the known
differences of an algorithm that learns from whole episodes.
"""

import argparse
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
FILES = (
    "test_save_load.py", "test_callbacks.py", "test_predict.py", "test_spaces.py", "test_dict_env.py", "test_sde.py",
    "test_logger.py", "test_vec_normalize.py",
)  # fmt: skip
EXPECTED = {
    "rsreinforce": {
        # learn(n) ends with whole episodes, so num_timesteps passes n (SB3 expects n exactly, or n + n_steps)
        "test_save_load.py::test_set_env",
        # evaluate_policy's "friendly error" test counts steps of a fixed-length rollout; ours ends with an episode
        "test_callbacks.py::test_eval_friendly_error",
        # DummyMultidimensionalAction's episodes never end: a Monte Carlo gradient needs complete episodes, and
        # RSReinforce says so in one line after episode_step_cap steps (SB3's on-policy algorithms bootstrap)
        "test_spaces.py::test_action_spaces",
    },
    "rsppo": set(),
    "rsdqn": {
        # reads the run folder DQN_1; ours is RSDQN_1 (learn's tb_log_name, as RSPPO's is RSPPO_1)
        "test_callbacks.py::test_eval_callback_logs_are_written_with_the_correct_timestep",
    },
    "rssac": set(),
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algos", nargs="+", choices=sorted(EXPECTED), default=sorted(EXPECTED))
    parser.add_argument("--betas", nargs="+", type=float, default=[-0.01, 0.0])
    parser.add_argument("--files", nargs="+", default=list(FILES), help="SB3's test files to run")
    parser.add_argument("--json", type=Path, default=None, help="write the counts and failures here")
    args = parser.parse_args()
    results = []
    with tempfile.TemporaryDirectory(prefix="sb3-tests-") as folder:
        tests = sb3_tests(Path(folder))
        for algo in args.algos:
            for beta in args.betas:
                results.append(run(tests, args.files, algo, beta))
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
