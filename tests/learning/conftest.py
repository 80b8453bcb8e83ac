import pytest

from .stats import a1_dataset, walk_turn_expert


@pytest.fixture(scope="module")
def expert(mocap_dir):
    return walk_turn_expert(mocap_dir)


@pytest.fixture(scope="module")
def dataset(mocap_dir):
    return a1_dataset(mocap_dir)
