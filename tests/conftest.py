"""Settings every test runs under: a fixed torch thread count and fixed seeds.

Results must not depend on the machine: torch's default thread count follows the CPU
(and ``OMP_NUM_THREADS``), and float reductions split over a different number of threads
round differently. Every test therefore runs with ``THREADS`` torch threads (1: on a
shared machine extra threads spin rather than work), set again before each test in case
a library call changed it, and with the global RNGs seeded. ``ECL_TEST_THREADS=2``
reruns the suite with two threads: no test's outcome may change.
"""

from __future__ import annotations

import os
import random

import numpy as np
import pytest
import torch


def _threads() -> int:
    raw = os.environ.get("ECL_TEST_THREADS", "1")
    try:
        n = int(raw)
    except ValueError:
        n = 0
    if n < 1:
        raise pytest.UsageError(f"ECL_TEST_THREADS must be a positive integer, got {raw!r}")
    return n


THREADS = _threads()
SEED = 0


@pytest.fixture(autouse=True, scope="session")
def session_threads():
    """Before any module- or session-scoped fixture trains something."""
    before = torch.get_num_threads()
    torch.set_num_threads(THREADS)
    yield
    torch.set_num_threads(before)


@pytest.fixture(autouse=True)
def fixed_threads_and_seeds(session_threads):
    torch.set_num_threads(THREADS)
    torch.manual_seed(SEED)
    np.random.seed(SEED)
    random.seed(SEED)
    yield
