"""The README's numbers come from the commands it names."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_readme_estimator_tables_are_what_the_benchmark_prints():
    output = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "estimators.py")], capture_output=True, text=True, check=True
    ).stdout.strip()
    assert sum(line.startswith("| --- |") for line in output.splitlines()) == 3
    assert output in (ROOT / "README.md").read_text()
