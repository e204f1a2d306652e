"""Shared fixtures. The directory is put on sys.path so that worker processes spawned by the
runner can import the test-only planners in ``bench_test_planners``."""
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))


@pytest.fixture(scope="module")
def one_torch_thread():
    """Tiny per-step tensors: one thread avoids thread synchronisation on a shared machine."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="session")
def sphere():
    from cmpbench import make_scenario

    return make_scenario("sphere-v1")
