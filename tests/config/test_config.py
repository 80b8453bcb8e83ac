
import pytest

from quadgen.stages.config import PROFILES, ConfigError, load_config, parse_override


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


# ------------------------------------------------------------------ ranges, origins, one schema
@pytest.mark.parametrize("override, key", [
    ("data.fps=.inf", "data.fps"),
    ("data.fps=0", "data.fps"),
    ("data.split.test_fraction=1.0", "data.split.test_fraction"),
    ("data.split.test_fraction=0", "data.split.test_fraction"),
    ("generator.cmoe.num_experts=0", "generator.cmoe.num_experts"),
    ("generator.cmoe.encoder_hidden=[64, 0]", "generator.cmoe.encoder_hidden.1"),
    ("generator.pae_train.steps=0", "generator.pae_train.steps"),
    ("generator.sampler.style_dropout=1.0", "generator.sampler.style_dropout"),
    ("evaluation.inbetween.lengths=[10, 0]", "evaluation.inbetween.lengths.1"),
    ("amp.device=gpu", "amp.device"),
    ("generator.device=cuda:x", "generator.device"),
    ("tracking.tracking_uri=ftp://host/x", "tracking.tracking_uri"),
    ("rsmt.pae.phase_channels=0", "rsmt.pae.phase_channels"),
    ("amp.env.no_such_term=1", "amp.env.no_such_term"),
])
def test_out_of_range_values_are_refused_naming_the_set_key(override, key):
    with pytest.raises(ConfigError) as info:
        load_config("smoke", overrides=[override])
    message = str(info.value)
    assert len(message.splitlines()) == 1
    assert message.startswith(f"--set {override.split('=')[0]}: ") and f"'{key}'" in message
    assert "smoke.yaml" not in message


def test_values_in_range_are_accepted():
    cfg = load_config("smoke", overrides=["amp.device=cuda:1", "tracking.tracking_uri=http://127.0.0.1:5000",
                                          "data.split.test_fraction=0.3", "evaluation.inbetween.lengths=[5]"])
    assert cfg.amp.device == "cuda:1" and cfg.data.split.test_fraction == 0.3
    assert cfg.evaluation.inbetween.lengths == (5,)
    for uri in ("", "runs/mlflow", "file:///tmp/mlruns", "sqlite:///x.db", "https://mlflow.example.org"):
        assert load_config("smoke", overrides=[f"tracking.tracking_uri={uri!r}"]).tracking.tracking_uri == uri


def test_a_bad_value_in_the_file_names_the_file(tmp_path):
    bad = tmp_path / "smoke.yaml"
    bad.write_text("generator:\n  cmoe: {num_experts: 0}\n")
    with pytest.raises(ConfigError, match=r"smoke\.yaml: key 'generator\.cmoe\.num_experts'"):
        load_config(path=bad)


def test_every_invalid_value_is_one_line():
    with pytest.raises(ConfigError) as info:
        load_config("smoke", overrides=["data.fps=-1", "amp.device=tpu"])
    lines = str(info.value).splitlines()
    assert len(lines) == 2
    assert lines[0].startswith("--set data.fps: ") and lines[1].startswith("--set amp.device: ")


def test_config_error_is_a_user_error_exit_2(capsys):
    from quadgen.cli import main
    from quadgen.errors import QuadgenError

    assert issubclass(ConfigError, QuadgenError)
    assert main(["config", "show", "--profile", "smoke", "--set", "generator.cmoe.latent_dim=0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--set generator.cmoe.latent_dim" in err[0] and "Traceback" not in err[0]


def test_profile_numbers_live_in_the_yaml(tmp_path, monkeypatch):
    """The generator and RSMT of a profile come from its YAML file: change the file, the config changes."""
    import shutil

    from quadgen.stages.config import REPO_ROOT, generator_profile, rsmt_profile

    for name in ("smoke", "tiny"):
        shutil.copy(REPO_ROOT / "configs" / f"{name}.yaml", tmp_path / f"{name}.yaml")
    text = (tmp_path / "smoke.yaml").read_text()
    assert "num_experts: 4," in text
    (tmp_path / "smoke.yaml").write_text(text.replace("num_experts: 4,", "num_experts: 3,"))
    monkeypatch.setenv("QUADGEN_CONFIG_DIR", str(tmp_path))
    assert load_config("smoke").generator.cmoe.num_experts == 3
    assert generator_profile("smoke").cmoe.num_experts == 3
    assert rsmt_profile("smoke").cmoe.num_experts == 3  # RSMT follows the generator's sizes
    assert generator_profile("tiny").pae_train.steps < generator_profile("smoke").pae_train.steps


def test_generator_seeds_are_offsets_of_the_run_seed():
    from quadgen.stages.config import generator_config, rsmt_config

    base, other = load_config("smoke"), load_config("smoke", overrides=["seed=2"])
    seeds = [getattr(generator_config(base), f"{n}_train").seed for n in ("pae", "cmoe", "sampler", "phase_predictor")]
    assert seeds == [1, 2, 3, 4]
    assert [getattr(generator_config(other), f"{n}_train").seed for n in ("pae", "cmoe", "sampler",
                                                                          "phase_predictor")] == [21, 22, 23, 24]
    assert rsmt_config(other).cmoe_train.seed == 22


def test_overlay_sections_keep_only_the_keys_given():
    import yaml

    from quadgen.stages.config import config_dir

    given = yaml.safe_load((config_dir() / "smoke.yaml").read_text())["amp"].get("env", {})
    cfg = load_config("smoke", overrides=["amp.env.commands.lin_vel_x=[0.2, 0.8]"])
    expected = {**given, "commands": {**given.get("commands", {}), "lin_vel_x": [0.2, 0.8]}}
    assert cfg.amp.env.model_dump(mode="json") == expected  # the profile's keys and the override, nothing else
    assert "episode_length_s" not in cfg.amp.env.model_dump(mode="json")
    assert load_config("smoke").policy_eval.env.model_dump() == {}


def test_no_section_is_a_free_form_mapping():
    """Every section of the profile schema is typed (a model, a component dataclass or an overlay)."""
    import dataclasses
    import typing

    from pydantic import BaseModel

    from quadgen.stages.config import QuadgenConfig

    def walk(model: type[BaseModel], where: str):
        for name, field in model.model_fields.items():
            hint = field.annotation
            assert typing.get_origin(hint) is not dict or name.endswith("weights"), f"{where}.{name}: {hint}"
            if isinstance(hint, type) and issubclass(hint, BaseModel):
                walk(hint, f"{where}.{name}")
            elif dataclasses.is_dataclass(hint):
                for f in dataclasses.fields(hint):
                    assert "Any" not in str(f.type) or f.name.endswith("weights"), f"{where}.{name}.{f.name}"

    walk(QuadgenConfig, "config")


def test_config_does_not_import_back_from_its_components():
    """quadgen/config.py composes the components' configs at import time; no component imports
    quadgen.stages.config back (no cycle), and config.py imports nothing inside its functions."""
    import ast

    from quadgen.stages.config import REPO_ROOT
    from tasks import stage

    closure = stage.import_closure("quadgen.stages.config")
    importers = [name for name, path in closure.items() if name != "quadgen.stages.config"
                 and "quadgen.stages.config" in stage.imported_names(path, name)]
    assert importers == []
    tree = ast.parse((REPO_ROOT / "quadgen" / "stages" / "config.py").read_text())
    nested = [n.lineno for f in ast.walk(tree) if isinstance(f, ast.FunctionDef)
              for n in ast.walk(f) if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert nested == []


def test_a_key_given_twice_in_a_profile_is_refused_with_its_line(tmp_path):
    """Two ``data:`` blocks in one profile: YAML would keep only the second; the loader names the key and line."""
    from quadgen.errors import ConfigError
    from quadgen.stages.config import load_config

    profile = tmp_path / "twice.yaml"
    profile.write_text("profile: smoke\ndata:\n  fps: 30.0\namp:\n  iterations: 2\ndata:\n  robot: aliengo\n")
    with pytest.raises(ConfigError) as err:
        load_config(path=profile)
    message = str(err.value)
    assert "'data' given twice" in message and "line 6" in message and "\n" not in message


@pytest.mark.parametrize("name", ["smoke", "cpu", "paper", "tiny"])
def test_the_shipped_profiles_give_no_key_twice(name):
    from quadgen.stages.config import config_dir, load_config

    load_config(path=config_dir() / f"{name}.yaml")  # raises ConfigError on a repeated key
