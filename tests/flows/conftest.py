"""Shared, session-scoped flow runs: the smoke paper flow is run once (twice: cold, then cached)
and every flow test that only reads its outputs uses it."""

from pathlib import Path

import pytest

from quadgen.stages.config import load_config

FAST = ["generator.pae_train.steps=40", "generator.cmoe_train.steps=50", "generator.sampler_train.steps=50",
        "generator.phase_predictor_train.steps=20", "generator.progress=false", "rsmt.progress=false",
        "evaluation.inbetween.lengths=[10, 20]", "amp.iterations=2", "amp.generated_per_gait=4",
        "amp.env.num_threads=1"]  # one MuJoCo thread a policy, as at the cpu profile: torch follows it


@pytest.fixture(scope="session")
def paper_run(tmp_path_factory, mocap_dir, prefect_server):
    from flows.paper import paper_flow

    root = tmp_path_factory.mktemp("paper")
    cfg = load_config("smoke", overrides=[f"paths.run_root={root / 'runs'}", f"paths.reports_dir={root / 'reports'}",
                                          f"paths.data_dir={mocap_dir}", *FAST])
    first = paper_flow(cfg)
    stamps = {name: (Path(d) / "_SUCCESS").stat().st_mtime_ns for name, d in first.policies.items()}
    second = paper_flow(cfg)
    return cfg, first, second, stamps
