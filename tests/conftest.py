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


@pytest.fixture(scope="session")
def a1_dataset(mocap_dir: Path):
    """The gait data set of the 13 public A1 clips (the tiny trainings' data)."""
    from quadgen.data.dataset_build import build_dataset
    from quadgen.data.formats import read_clip

    clips = [read_clip(p) for p in sorted((mocap_dir / "amp_a1").glob("*.txt")) if "LICENSE" not in p.name]
    return build_dataset(clips)


@pytest.fixture(scope="session")
def tiny_generator(tmp_path_factory, a1_dataset):
    """The tiny generator, trained once per session in its own directory, with
    the metrics that training logged: whichever test asks first, the training
    (and its records) happen here, so no test depends on the order."""
    from quadgen.stages.config import generator_profile
    from quadgen.training import generator as G

    out = tmp_path_factory.mktemp("tiny_generator")
    records: list = []
    G.train_generator(a1_dataset, generator_profile("tiny"), out,
                      on_metrics=lambda step, rec: records.append((step, rec)))
    return out, records


@pytest.fixture(scope="session")
def mujoco_render_backend():
    """The MUJOCO_GL backend that renders offscreen here, or None.

    Rendering is a CI requirement (.ci/run installs OSMesa when missing): with
    CI=true a machine that cannot render fails the tests that need it instead of
    skipping them."""
    from quadgen.reports import filmstrip

    backend = filmstrip.mujoco_render_backend()
    if backend is None and os.environ.get("CI", "").lower() == "true":
        pytest.fail("CI=true but MuJoCo cannot render offscreen (tried MUJOCO_GL=egl, osmesa); "
                    ".ci/run installs libosmesa6 for this")
    return backend
