"""One torch thread for both test suites (tests/ and experiments/tests/), and for the processes the tests start.

The networks here are tiny: a second thread adds CPU time, not speed. And the thread count changes float rounding,
which a learning run amplifies, so a fixed count keeps every test's numbers independent of what ran before it (the
experiment runner also sets one thread in its own process, here with --workers 1).
"""

import os

import pytest
import torch as th

os.environ["OMP_NUM_THREADS"] = "1"  # inherited by the subprocesses (zoo commands, workers, fresh installs)
th.set_num_threads(1)


@pytest.fixture(autouse=True)
def _one_torch_thread():
    yield
    th.set_num_threads(1)
