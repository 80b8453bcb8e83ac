"""The inference section changes how a trained generator runs, never which generator is trained."""

import json

import pytest

from quadgen.stages.config import load_config
from quadgen.errors import ConfigError
from tasks.generator import generator_key


def test_foot_lock_is_outside_the_training_key(tmp_path):
    (tmp_path / "manifest.json").write_text(json.dumps({"content_hash": "0" * 64}))
    off = load_config("smoke")
    on = load_config("smoke", overrides=["inference.foot_lock.enabled=true", "inference.foot_lock.max_offset=0.05"])
    assert on.inference.foot_lock.enabled and on.inference.foot_lock.max_offset == 0.05
    assert not off.inference.foot_lock.enabled
    assert generator_key(on, str(tmp_path)) == generator_key(off, str(tmp_path))
    changed = load_config("smoke", overrides=["generator.sampler_train.steps=7"])
    assert generator_key(changed, str(tmp_path)) != generator_key(off, str(tmp_path))


@pytest.mark.parametrize("bad", ["inference.foot_lock.max_offset=5", "inference.foot_lock.release_frames=-1",
                                 "inference.foot_lock.height_threshold=0"])
def test_foot_lock_values_are_range_checked(bad):
    with pytest.raises(ConfigError, match="--set inference.foot_lock"):
        load_config("smoke", overrides=[bad])
