"""
SB3's own tests, with our algorithms in their SB3 parents' places: RSReinforce in A2C's, RSPPO in PPO's, RSDQN in
DQN's, RSSAC in SAC's, RSTD3 in TD3's, RSDDPG in DDPG's, at two betas each; and sb3-contrib's, with RSQRDQN in
QR-DQN's place and RSTQC in TQC's (``--algos rsqrdqn rstqc``: ``make contrib-tests``). Every test file of SB3's sdist by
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
import fnmatch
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
NOT_AN_IMAGE = "test_cnn.py::test_image_like_input[True-*]"
"""A CnnPolicy on float observations with ``normalize_images=True``: ours raise a ValueError at construction that
names the fix (``check_policy_observations``), where SB3's NatureCNN fails an assert; the test expects the
AssertionError. With ``normalize_images=False`` it trains, and passes."""
NONZERO = "beta != 0"
"""An expected failure only at ``beta != 0``: at ``beta == 0`` the member is its parent and passes."""
EXPECTED: dict[str, dict[str, str | None]] = {
    "rsreinforce": {
        # learn(n) ends with whole episodes, so num_timesteps passes n (SB3 expects n exactly, or n + n_steps)
        "test_save_load.py::test_set_env": None,
        # EvalCallback's test with a VecNormalize eval env: it checks that the eval env's statistics were synchronised
        # at the last evaluation; RSReinforce's learn(100) goes on to finish its episodes, and the training env's
        # statistics move on after that evaluation
        "test_callbacks.py::test_eval_friendly_error": None,
        # DummyMultidimensionalAction's episodes never end: a Monte Carlo gradient needs complete episodes, and
        # RSReinforce says so in one line after episode_step_cap steps (SB3's on-policy algorithms bootstrap);
        # Pendulum and CartPole pass
        "test_spaces.py::test_action_spaces[env2-*]": None,
        NOT_AN_IMAGE: None,
        # GAE's advantages and the value bootstrapped at a timeout: RSReinforce has neither (Monte Carlo returns of
        # whole episodes; its buffer's `advantages` are the exponential weights)
        "test_gae.py::test_gae_computation": None,
        "test_gae.py::test_infinite_horizon": None,
        # the rollout buffer must hold whole episodes: a plain RolloutBuffer is refused with a TypeError naming
        # EpisodeRolloutBuffer
        "test_buffers.py::test_custom_rollout_buffer": None,
        # budgets sized for A2C's bootstrapped update every 5 steps: learn(1200) runs whole episodes of 100 steps
        # until num_timesteps reaches the budget, 2000 steps and 2 RSReinforce updates (n_episodes=10); the first
        # discrete identity env passes, the second at beta 0 only, the third and the Box one do not (with 10 times
        # the budget the Box case reaches 100, threshold 90)
        "test_identity.py::test_discrete[env1-*]": NONZERO,
        "test_identity.py::test_discrete[env2-*]": None,
        "test_identity.py::test_continuous": None,
    },
    "rsppo": {
        # SB3's warning names the class (self.__class__.__name__): "run RSPPO on the GPU", where the test matches
        # "run PPO on the GPU"; the rest of the test passes with the name changed
        "test_run.py::test_ppo_warnings": None,
        NOT_AN_IMAGE: None,
    },
    "rsdqn": {
        # reads the run folder DQN_1; ours is RSDQN_1 (learn's tb_log_name, as RSPPO's is RSPPO_1)
        "test_callbacks.py::test_eval_callback_logs_are_written_with_the_correct_timestep": None,
        # one seed's success rate (> 0.9 after 1500 steps), which DQN itself reaches at seed 0 only: at seeds 0 to 3,
        # DQN 0.92, 0.62, 0.14, 0.72 (mean 0.60) and RSDQN at beta -0.01 0.44, 0.96, 0.84, 0.72 (mean 0.74);
        # at beta 0 RSDQN is DQN and passes
        "test_her.py::test_performance_her": NONZERO,
        NOT_AN_IMAGE: None,
    },
    "rssac": {NOT_AN_IMAGE: None},
    "rstd3": {NOT_AN_IMAGE: None},
    "rsddpg": {},  # SB3's test_cnn.py builds TD3, not DDPG
    "rsqrdqn": {NOT_AN_IMAGE: None},  # sb3-contrib's test_cnn.py: the same test as SB3's
    "rstqc": {NOT_AN_IMAGE: None},
}
"""Per algorithm, the tests that fail by design, each with its reason, and at which betas (None: every beta). A pattern
with brackets excuses the parametrized cases it matches (fnmatch on ``file::name[ids]``); one without, every case of
the test."""


def excused(test: str, pattern: str) -> bool:
    """
    :return: whether the failed ``test`` (``file::name[ids]``) is one that ``pattern`` excuses: the same test, and with
        brackets, ids that match the pattern's (fnmatch, ``*`` for any algorithm's class)
    """
    name, _, ids = test.partition("[")
    expected_name, brackets, expected_ids = pattern.partition("[")
    if name != expected_name:
        return False
    return not brackets or fnmatch.fnmatchcase(ids.removesuffix("]"), expected_ids.removesuffix("]"))


def expected_at(algo: str, beta: float) -> list[str]:
    """:return: the patterns of ``algo``'s expected failures at ``beta``"""
    return [pattern for pattern, betas in EXPECTED[algo].items() if betas is None or (betas == NONZERO and beta != 0)]


PARENTS = {
    "rsreinforce": "A2C", "rsppo": "PPO", "rsdqn": "DQN", "rssac": "SAC", "rstd3": "TD3", "rsddpg": "DDPG",
    "rsqrdqn": "QRDQN", "rstqc": "TQC",
}  # fmt: skip
MEMBERS = {
    "rsreinforce": "RSReinforce",
    "rsppo": "RSPPO",
    "rsdqn": "RSDQN",
    "rssac": "RSSAC",
    "rstd3": "RSTD3",
    "rsddpg": "RSDDPG",
    "rsqrdqn": "RSQRDQN",
    "rstqc": "RSTQC",
}
DISTRIBUTIONS = {"rsqrdqn": "sb3-contrib", "rstqc": "sb3-contrib"}
"""Whose suite holds each parent's tests: ``stable-baselines3``'s, but for these."""
SUITE_NAMES = {"stable-baselines3": "SB3", "sb3-contrib": "sb3-contrib"}
COMMANDS = {"stable-baselines3": "make sb3-tests", "sb3-contrib": "make contrib-tests"}


def distribution(algo: str) -> str:
    """:return: the distribution whose test suite builds ``algo``'s parent"""
    return DISTRIBUTIONS.get(algo, "stable-baselines3")


def counts_sentence(algo: str, rows: list[dict], version: str) -> str:
    """
    The sentence of a member's page that gives its counts (``tests/test_docs.py`` holds the pages to it): per beta,
    the tests passed of those that build the parent (passed, failed and errored; the skipped apart).

    :param rows: the harness's results for ``algo``, one per beta
    """
    parent = PARENTS[algo]
    parts = []
    for index, row in enumerate(sorted(rows, key=lambda row: row["beta"])):
        built = row.get("passed", 0) + row.get("failed", 0) + row.get("error", 0)
        tests = f"of the {built} tests that build {parent}" if index == 0 else f"of {built}"
        beta = f"`beta = {row['beta']:g}`" if index == 0 else f"{row['beta']:g}"
        parts.append(f"{row.get('passed', 0)} {tests} at {beta} ({row.get('skipped', 0)} skipped)")
    suite = distribution(algo)
    return (
        f"In {parent}'s place in every test file of {SUITE_NAMES[suite]} {version}'s suite (`{COMMANDS[suite]}`), "
        f"{MEMBERS[algo]} passes " + " and ".join(parts) + "."
    )


def sb3_tests(folder: Path, suite: str = "stable-baselines3") -> Path:
    """
    The tests folder of ``suite`` (``stable-baselines3`` or ``sb3-contrib``) from the sdist of the installed version,
    downloaded into ``folder``; :return: the folder
    """
    version = metadata.version(suite)
    command = [sys.executable, "-m", "pip", "download", "-q", "--no-deps", "--no-binary", ":all:", "-d", str(folder)]
    subprocess.run([*command, f"{suite}=={version}"], check=True)
    stem = suite.replace("-", "_")
    [sdist] = folder.glob(f"{stem}-*.tar.gz")
    with tarfile.open(sdist) as archive:
        archive.extractall(folder, filter="data")
    return folder / f"{stem}-{version}" / "tests"


def run(tests: Path, files: list[str], algo: str, beta: float) -> dict:
    """Run ``files`` with ``algo`` in its parent's place; :return: the counts and the failed tests"""
    environment = {**os.environ, "SB3_SUITE_ALGO": algo, "SB3_SUITE_BETA": str(beta), "MPLBACKEND": "Agg"}
    environment["PYTHONPATH"] = os.pathsep.join([str(HERE), environment.get("PYTHONPATH", "")])
    command = [sys.executable, "-m", "pytest", "-p", "sb3_suite_plugin", "-p", "no:cacheprovider", "-q", "-rfE"]
    command += ["-o", "addopts=", "--rootdir", str(tests), *files]
    result = subprocess.run(command, cwd=tests, env=environment, capture_output=True, text=True)
    summary = result.stdout.strip().splitlines()[-1] if result.stdout.strip() else ""
    counts = {kind: int(number) for number, kind in re.findall(r"(\d+) (passed|failed|deselected|skipped|error)", summary)}
    # -rfE: a line for every failure and every error (an error in a fixture or at collection is not a pass)
    failed = sorted(set(re.findall(r"^(?:FAILED|ERROR) (\S+(?:\[[^\]]*\])?)", result.stdout, flags=re.M)))
    if result.returncode not in (0, 1):  # 1: tests failed; anything else: pytest itself did not run them
        output = result.stdout[-3000:] + result.stderr[-3000:]
        sys.exit(f"tests/sb3_suite.py: error: pytest exited with {result.returncode}:\n{output}")
    return {"algo": algo, "beta": beta, **counts, "failed_tests": failed, "tail": summary}


NEEDED = {"ale_py": "ale-py", "pandas": "pandas", "matplotlib": "matplotlib"}
"""What SB3's test files import beyond our dev extra (``ale_py``: test_utils.py's Atari envs), by module and package."""
NEEDED_BY = {"ale_py": "test_utils.py"}
"""The one file that needs a module, where only one does: without it, the module is not needed."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algos", nargs="+", choices=sorted(EXPECTED), default=sorted(set(EXPECTED) - set(DISTRIBUTIONS)))
    parser.add_argument("--betas", nargs="+", type=float, default=[-0.01, 0.0])
    parser.add_argument("--files", nargs="+", default=None, help="SB3's test files to run (default: every one)")
    parser.add_argument(
        "--json", type=Path, default=None, help="write the counts and failures here (make sb3-tests: the docs')"
    )
    args = parser.parse_args()
    needed = {
        module: package
        for module, package in NEEDED.items()
        if args.files is None or NEEDED_BY.get(module) in (None, *args.files)
    }
    missing = [package for module, package in needed.items() if importlib.util.find_spec(module) is None]
    if missing:
        sys.exit(f"tests/sb3_suite.py: error: SB3's tests import what is not installed: pip install {' '.join(missing)}")
    suites = {distribution(algo) for algo in args.algos}
    if len(suites) > 1:
        sys.exit("tests/sb3_suite.py: error: --algos mixes SB3's members and sb3-contrib's (rsqrdqn, rstqc): run each apart")
    [suite] = suites
    results = []
    with tempfile.TemporaryDirectory(prefix="sb3-tests-") as folder:
        tests = sb3_tests(Path(folder), suite)
        files = args.files or sorted(path.name for path in tests.glob("test_*.py"))
        for algo in args.algos:
            for beta in args.betas:
                results.append(run(tests, files, algo, beta))
                row = results[-1]
                print(f"{algo} at beta {beta:g}: {row['tail']}", flush=True)
    unexpected, stale = [], []
    print("\n| algo | beta | passed | failed | errors | skipped | failed tests |\n| --- | --- | --- | --- | --- | --- | --- |")
    for row in results:
        names = ", ".join(row["failed_tests"]) or "-"
        numbers = " | ".join(str(row.get(kind, 0)) for kind in ("passed", "failed", "error", "skipped"))
        print(f"| {row['algo']} | {row['beta']:g} | {numbers} | {names} |")
        patterns = expected_at(row["algo"], row["beta"])
        where = f"{row['algo']} (beta {row['beta']:g})"
        unexpected += [f"{where}: {name}" for name in row["failed_tests"] if not any(excused(name, p) for p in patterns)]
        stale += [  # an expected failure of a file that ran, which failed nowhere: it passes now, or it is misnamed
            f"{where}: {pattern}"
            for pattern in patterns
            if pattern.split("::")[0] in files and not any(excused(name, pattern) for name in row["failed_tests"])
        ]
    if args.files is None:  # the whole suite: the sentence of each member's page
        for algo in args.algos:
            print("\n" + counts_sentence(algo, [row for row in results if row["algo"] == algo], metadata.version(suite)))
    if args.json:  # the docs' counts are read from this file (tests/test_docs.py)
        document = {suite.replace("-", "_"): metadata.version(suite), "files": files, "results": results}
        args.json.write_text(json.dumps(document, indent=2) + "\n")
    problems = []
    if unexpected:
        problems.append("failures beyond the expected ones:\n  " + "\n  ".join(unexpected))
    if stale:
        problems.append("expected failures that did not fail (mend EXPECTED):\n  " + "\n  ".join(stale))
    if problems:
        sys.exit("tests/sb3_suite.py: error: " + "\n".join(problems))


if __name__ == "__main__":
    main()
