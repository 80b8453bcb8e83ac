"""The one dict-to-dataclass builder against the builders it is meant to replace, and deep_merge."""

import dataclasses
import json

import pytest

from quadgen.stages.config import generator_profile, rsmt_profile
from quadgen.data.split import SplitConfig
from quadgen.models.cmoe import CMoEConfig
from quadgen.models.pae import PAEConfig
from quadgen.models.registry import build_model, model_config
from quadgen.training.generator import GeneratorConfig
from quadgen.utils.mapping import dataclass_from_mapping, deep_merge


def _nested(cfg) -> dict[str, type]:
    return {f.name: type(getattr(cfg, f.name)) for f in dataclasses.fields(cfg)
            if dataclasses.is_dataclass(getattr(cfg, f.name))}


@pytest.mark.parametrize("profile", ["tiny", "smoke"])
def test_builds_what_the_training_documents_build(profile):
    """GeneratorConfig / RSMTConfig read back from their JSON documents (training.pipeline.config_from_dict)."""
    for cfg in (generator_profile(profile), rsmt_profile(profile)):
        doc = json.loads(json.dumps(cfg.to_dict()))
        ours = dataclass_from_mapping(type(cfg), doc, type(cfg).__name__, nested=_nested(cfg), tuples=True,
                                      error=TypeError)
        assert ours == type(cfg).from_dict(doc) == cfg


def test_builds_what_the_model_registry_builds():
    """A network's config from its checkpoint's model dict (models.registry.build_model): lists back to tuples."""
    cfg = CMoEConfig(encoder_hidden=(32, 16), gate_hidden=(8,), expert_hidden=(16, 16))
    model = build_model({"class_name": "CMoE", **dataclasses.asdict(cfg)})
    values = {k: v for k, v in json.loads(json.dumps(model_config(model))).items() if k != "class_name"}
    assert isinstance(values["encoder_hidden"], list)
    assert dataclass_from_mapping(CMoEConfig, values, "CMoE", tuples=True) == model.cfg == cfg


def test_unknown_keys_are_named_with_their_section():
    with pytest.raises(TypeError, match=r"GeneratorConfig\.pae: unknown key\(s\) \['widht'\]"):
        dataclass_from_mapping(GeneratorConfig, {"pae": {"widht": 3}}, "GeneratorConfig",
                               nested={"pae": PAEConfig}, error=TypeError)
    with pytest.raises(ValueError, match=r"split: unknown key\(s\) \['ratio'\]; known keys"):
        dataclass_from_mapping(SplitConfig, {"ratio": 0.5}, "split")
    assert dataclass_from_mapping(SplitConfig, None, "split") == SplitConfig()


def test_deep_merge_merges_nested_mappings_and_replaces_the_rest():
    base = {"a": {"b": 1, "c": [1, 2]}, "d": 1}
    merged = deep_merge(base, {"a": {"c": [3]}, "d": {"e": 2}})
    assert merged == {"a": {"b": 1, "c": [3]}, "d": {"e": 2}}
    assert base == {"a": {"b": 1, "c": [1, 2]}, "d": 1}  # the inputs are left as they were
