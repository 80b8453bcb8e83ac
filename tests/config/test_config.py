
import pytest

from quadgen.config import PROFILES, ConfigError, load_config, parse_override


@pytest.mark.parametrize("profile", PROFILES)
def test_every_profile_loads(profile):
    cfg = load_config(profile)
    assert cfg.profile == profile
    assert cfg.data.robot in ("aliengo", "a1")


def test_unknown_key_is_named(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("data:\n  fps: 30\n  frames_per_secnd: 60\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml: unknown key 'data\.frames_per_secnd'"):
        load_config(path=bad)


def test_wrong_type_is_named(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("data:\n  fps: fast\n")
    with pytest.raises(ConfigError, match=r"key 'data\.fps'"):
        load_config(path=bad)


def test_unknown_key_in_component_section_is_named():
    with pytest.raises(ConfigError, match=r"unknown key 'data\.retarget\.no_such_option'"):
        load_config("smoke", overrides=["data.retarget.no_such_option=1"])


def test_unknown_profile_and_bad_yaml(tmp_path):
    with pytest.raises(ConfigError, match="unknown profile 'huge'"):
        load_config("huge")
    broken = tmp_path / "broken.yaml"
    broken.write_text("data: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(path=broken)


def test_overrides_parse_and_apply():
    assert parse_override("data.fps=60") == {"data": {"fps": 60}}
    assert parse_override("data.takes=[run04, trot]") == {"data": {"takes": ["run04", "trot"]}}
    cfg = load_config("smoke", overrides=["data.fps=60", "seed=3"])
    assert cfg.data.fps == 60.0 and cfg.seed == 3
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        parse_override("data.fps")


def test_section_hash_changes_only_with_its_section():
    a = load_config("smoke")
    b = load_config("smoke", overrides=["seed=9"])
    c = load_config("smoke", overrides=["data.fps=25"])
    assert a.section_hash("data") == b.section_hash("data")
    assert a.section_hash("data") != c.section_hash("data")


def test_paths_resolve(tmp_path, monkeypatch):
    monkeypatch.setenv("QUADGEN_DATA_DIR", str(tmp_path))
    cfg = load_config("smoke")
    assert cfg.data_dir() == tmp_path.resolve()
    cfg = load_config("smoke", overrides=[f"paths.run_root={tmp_path / 'r'}"])
    assert cfg.tracking_uri() == f"sqlite:///{(tmp_path / 'r' / 'mlflow.db').resolve()}"
    assert cfg.stage_dir("dataset") == (tmp_path / "r" / "smoke" / "dataset").resolve()
