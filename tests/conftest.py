import os
from pathlib import Path

import pytest


def _data_dir() -> Path:
    env = os.environ.get("QUADGEN_DATA_DIR")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1].parent / "shared" / "mocap"


@pytest.fixture(scope="session")
def mocap_dir() -> Path:
    path = _data_dir()
    if not (path / "README.md").exists():
        pytest.fail(f"mocap data directory not found at {path}; set QUADGEN_DATA_DIR")
    return path


def pytest_configure(config):
    # Small tensors on a 2-core machine run far faster on one thread, and the
    # results do not depend on how busy the other core is.
    import torch

    torch.set_num_threads(1)


@pytest.fixture(scope="session")
def prefect_server():
    """One real, temporary Prefect server (and database) for every flow run of the session."""
    from prefect.testing.utilities import prefect_test_harness

    with prefect_test_harness(server_startup_timeout=120):
        yield
