"""Left-right mirror of clips: an involution, consistent with forward kinematics, and the FL-up tripod."""

import pytest
import torch

from quadgen.data.dataset import DatasetConfig
from quadgen.data.dataset_build import build_dataset, lifted_front_foot
from quadgen.data.formats import read_clip
from quadgen.data.mirror import LEG_SWAP, mirror_clip


@pytest.fixture(scope="module")
def limp(mocap_dir):
    return read_clip(mocap_dir / "arclab_aliengo" / "limp_tripod.txt")


def test_mirror_twice_is_the_identity(limp):
    back = mirror_clip(mirror_clip(limp))
    assert torch.equal(back.root_pos, limp.root_pos) and torch.equal(back.joint_pos, limp.joint_pos)
    assert torch.equal(back.root_quat, limp.root_quat)


def test_mirrored_toes_are_the_reflected_toes_of_the_other_side(limp):
    """Forward kinematics of the mirrored clip (an independent computation from the URDF) puts each toe
    where the reflection y -> -y puts the toe of the opposite leg: float64 FK, so to 1e-9 m."""
    mirrored = mirror_clip(limp)
    expected = limp.foot_pos_world[:, list(LEG_SWAP)].clone()
    expected[..., 1] = -expected[..., 1]
    assert torch.allclose(mirrored.foot_pos_world, expected, atol=1e-9)


def test_dataset_tripod_holds_the_left_front_foot_up(limp, mocap_dir):
    """The real clip lifts its right front foot; the data set's real-derived tripod lifts the left one."""
    assert lifted_front_foot(limp, DatasetConfig()) == "FR"
    ds = build_dataset([limp])
    real = [s for s in ds.segments_for("tripod") if not bool(s.clip.synthetic.any())]
    assert real and all(s.clip.name.startswith("limp_tripod~mirror") for s in real)
    assert all(lifted_front_foot(s.clip, ds.config) == "FL" for s in real)
    kept = build_dataset([limp], DatasetConfig(tripod_lifted_foot=None))
    assert all(lifted_front_foot(s.clip, kept.config) == "FR" for s in kept.segments_for("tripod")
               if not bool(s.clip.synthetic.any()))
    with pytest.raises(ValueError, match="tripod_lifted_foot"):
        DatasetConfig(tripod_lifted_foot="left")


def test_real_and_synthetic_tripods_lift_the_same_foot():
    from quadgen.data.augment import TripodAugmentConfig

    with pytest.raises(ValueError, match="differ"):
        DatasetConfig(tripod_lifted_foot="FL", augment=TripodAugmentConfig(lifted_foot="FR"))
