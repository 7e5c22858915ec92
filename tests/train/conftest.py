"""Test set-up for the models package: one torch thread.

The networks here are tiny; with several torch threads on a busy 2-core
machine the threads mostly wait for each other, so one thread is faster.
"""

import pytest
import torch


@pytest.fixture(autouse=True, scope="session")
def _one_torch_thread():
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)
