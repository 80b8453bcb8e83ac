"""Stage outputs: atomic when short, resumable when long, keyed on config + inputs + code."""

import pytest

from quadgen.config import load_config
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
    assert stage.code_fingerprint("data") != stage.code_fingerprint("robots")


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
