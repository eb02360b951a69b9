import numba
import pytest


@pytest.fixture(autouse=True)
def _numba_threads_back():
    """`chahan bench --threads N` sets numba's threads for the rest of the process, as a command
    should; run in-process here, it must not leave them to the tests that follow."""
    before = numba.get_num_threads()
    yield
    numba.set_num_threads(before)
