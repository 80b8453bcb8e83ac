"""Stage outputs: atomic when short, resumable when long, keyed on config + inputs + code."""

import pytest

from quadgen.stages.config import load_config
from tasks import stage


@pytest.fixture()
def cfg(tmp_path):
    return load_config("smoke", overrides=[f"paths.run_root={tmp_path}"])


def test_run_stage_is_atomic_and_cached(cfg):
    def failing(tmp):
        (tmp / "half.txt").write_text("half")
        raise RuntimeError("killed")

    with pytest.raises(RuntimeError):
        stage.run_stage(cfg, "demo", "k1", failing)
    assert not stage.stage_dir(cfg, "demo", "k1").exists()

    calls = []

    def build(tmp):
        calls.append(1)
        (tmp / "out.txt").write_text("done")
        return {"n": 1}

    out, summary, cached = stage.run_stage(cfg, "demo", "k1", build)
    assert (out / "out.txt").read_text() == "done" and summary["n"] == 1 and not cached
    out2, _, cached2 = stage.run_stage(cfg, "demo", "k1", build)
    assert out2 == out and cached2 and len(calls) == 1


def test_resumable_stage_keeps_partial_work_after_a_kill(cfg):
    def first_attempt(work):
        (work / "checkpoint").write_text("step 5")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        stage.run_resumable_stage(cfg, "train", "k", first_attempt)
    partial = stage.stage_dir(cfg, "train", "k").with_name("k.partial")
    assert (partial / "checkpoint").exists()

    def second_attempt(work):
        return {"resumed_from": (work / "checkpoint").read_text()}

    out, summary, cached = stage.run_resumable_stage(cfg, "train", "k", second_attempt)
    assert summary["resumed_from"] == "step 5" and not cached
    assert stage.is_complete(out) and not partial.exists()


def test_keys_follow_config_inputs_and_code(cfg):
    other = load_config("smoke", overrides=[f"paths.run_root={cfg.run_root()}", "data.fps=25"])
    base = stage.stage_key(cfg, ("data",), {"takes": "a"}, "code1")
    assert base == stage.stage_key(cfg, ("data",), {"takes": "a"}, "code1")
    assert base != stage.stage_key(other, ("data",), {"takes": "a"}, "code1")
    assert base != stage.stage_key(cfg, ("data",), {"takes": "b"}, "code1")
    assert base != stage.stage_key(cfg, ("data",), {"takes": "a"}, "code2")
    assert stage.code_fingerprint("quadgen.stages.data_prep") != stage.code_fingerprint("quadgen.robots.spec")


def _project_copy(tmp_path):
    """quadgen/, tasks/ and flows/ copied, so a test can edit a module without touching the repo."""
    import shutil

    for package in stage.PROJECT_PACKAGES:
        shutil.copytree(stage.PROJECT_ROOT / package, tmp_path / package,
                        ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


def test_amp_key_covers_a_module_used_only_indirectly(tmp_path):
    """AMP's expert clips pass quadgen.data.feasibility.measures.measure_clip (through stages.policy and the
    gate): editing that function must change the AMP stage's code fingerprint, and so its cache key."""
    from tasks.amp import AMP_CODE

    root = _project_copy(tmp_path)
    closure = stage.import_closure(*AMP_CODE, root=root)
    assert "quadgen.data.feasibility.measures" in closure and "quadgen.reports.report" not in closure
    before = stage.code_fingerprint(*AMP_CODE, root=root)
    assert before == stage.code_fingerprint(*AMP_CODE)  # the copy hashes like the repo
    source = root / "quadgen" / "data" / "feasibility" / "measures.py"
    text = source.read_text()
    assert "def measure_clip(" in text
    source.write_text(text.replace("def measure_clip(", "def measure_clip(  # edited\n", 1))
    assert stage.code_fingerprint(*AMP_CODE, root=root) != before
    # a module outside the closure does not change it
    source.write_text(text)
    (root / "quadgen" / "reports" / "report.py").write_text("# edited\n")
    assert stage.code_fingerprint(*AMP_CODE, root=root) == before


def test_amp_policy_key_changes_with_an_indirectly_used_module(tmp_path, monkeypatch, cfg):
    """The AMP stage's cache key itself (not only the fingerprint) changes when
    quadgen.data.feasibility.measures.measure_clip changes; the repo is not touched (a copy is hashed)."""
    import json

    from quadgen.stages.policy import PolicyJob
    from tasks.amp import policy_key

    dataset = tmp_path / "dataset"
    dataset.mkdir()
    (dataset / "manifest.json").write_text(json.dumps({"content_hash": "abc"}))
    root = _project_copy(tmp_path / "copy")
    monkeypatch.setattr(stage, "PROJECT_ROOT", root)
    job = PolicyJob("trotting", "mocap", 0)
    before = policy_key(cfg, job, str(dataset), None)
    assert before == policy_key(cfg, job, str(dataset), None)
    source = root / "quadgen" / "data" / "feasibility" / "measures.py"
    source.write_text(source.read_text().replace("def measure_clip(", "def measure_clip(  # edited\n", 1))
    assert policy_key(cfg, job, str(dataset), None) != before


def test_closure_follows_module_strings_and_in_function_imports(tmp_path):
    """rsl-rl builds the algorithm from the string "quadgen.rl.amp_ppo:AMPPPO"; the simulator
    registry imports its backends inside functions: both belong to the AMP code."""
    from tasks.amp import AMP_CODE

    closure = stage.import_closure(*AMP_CODE)
    assert {"quadgen.rl.amp_ppo", "quadgen.sim.mujoco_backend", "quadgen.sim.pybullet_backend"} <= set(closure)
    with pytest.raises(ValueError, match="not a module"):
        stage.code_fingerprint("quadgen.no_such_module")


def test_prefect_cache_key_changes_when_the_output_is_deleted(cfg):
    key_fn = stage.prefect_cache_key("demo")
    params = {"cfg": cfg, "key": "k1"}
    assert key_fn(None, params) is None  # no output: no caching, and no result record persisted
    stage.run_stage(cfg, "demo", "k1", lambda tmp: {})
    present = key_fn(None, params)
    assert present is not None and present == key_fn(None, params)
    import shutil

    shutil.rmtree(stage.stage_dir(cfg, "demo", "k1"))
    assert key_fn(None, params) is None  # deleted: recomputed, never a path to nothing


def test_imports_for_annotations_only_do_not_count(tmp_path):
    """Data prep's entry imports the profile schema under ``if TYPE_CHECKING:`` only: that import never
    runs, so the data stages' key does not follow the AMP or training code."""
    from tasks.data_prep import DATA_CODE

    closure = stage.import_closure(*DATA_CODE)
    assert "quadgen.data.retarget" in closure and "quadgen.robots.kinematics" in closure
    # the feasibility gate reads the default yaw command range of the torch-free env config, nothing else of sim
    assert not [m for m in closure if m.startswith(("quadgen.rl", "quadgen.training", "quadgen.sim"))
                and m not in ("quadgen.sim", "quadgen.sim.config")]
    assert "quadgen.stages.config" not in closure
    root = _project_copy(tmp_path)
    before = stage.code_fingerprint(*DATA_CODE, root=root)
    policy = root / "quadgen" / "stages" / "policy.py"
    policy.write_text(policy.read_text() + "\n# edited\n")
    assert stage.code_fingerprint(*DATA_CODE, root=root) == before
    retarget = root / "quadgen" / "data" / "retarget.py"
    retarget.write_text(retarget.read_text() + "\n# edited\n")
    assert stage.code_fingerprint(*DATA_CODE, root=root) != before


def test_stage_keys_from_many_threads_at_once():
    """Flows compute stage keys in worker threads; CPython 3.11's ast.parse fails when called
    concurrently ('AST constructor recursion depth mismatch'), which once failed the smoke flow."""
    from concurrent.futures import ThreadPoolExecutor

    stage._IMPORTS.clear()  # parse again, from every thread at once
    entries = ("quadgen.stages.policy", "quadgen.stages.evaluation", "quadgen.training.generator")
    with ThreadPoolExecutor(max_workers=8) as pool:
        prints = list(pool.map(lambda i: stage.code_fingerprint(entries[i % 3]), range(48)))
    for i, fp in enumerate(prints):
        assert fp == prints[i % 3]
