import pytest
import torch


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """These tests run many small tensor ops; on shared 2-core machines torch's
    intra-op thread pool makes them 10-30x slower when other processes hold
    the cores, so run them single-threaded (and restore the setting)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
