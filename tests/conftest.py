import pytest
import torch as th


@pytest.fixture(autouse=True)
def _torch_threads_restored():
    """The experiment runner sets one torch thread in its own process (here, with --workers 1): undo it after
    each test, so that no test's numbers depend on which tests ran before it."""
    threads = th.get_num_threads()
    yield
    th.set_num_threads(threads)
