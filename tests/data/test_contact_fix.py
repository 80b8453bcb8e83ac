"""Ground-contact repair (quadgen.data.contact_fix) on the real video-extracted AlienGo tripod."""

from __future__ import annotations

import pytest
import torch

from quadgen.data.config import ContactFixConfig
from quadgen.data.contact_fix import fix_ground_contact, run_means
from quadgen.data.dataset import DatasetConfig
from quadgen.data.dataset_build import build_dataset
from quadgen.data.feasibility.gate import gate_clip
from quadgen.data.feasibility.measures import majority_frames
from quadgen.data.footfall import smooth_contacts
from quadgen.data.formats import read_clip
from quadgen.data.gait import clip_contacts
from quadgen.data.resample import resample
from quadgen.robots.spec import get_robot

FL, FR = 1, 0


@pytest.fixture(scope="module")
def limp(mocap_dir):
    return resample(read_clip(mocap_dir / "arclab_aliengo" / "limp_tripod.txt", robot="aliengo"), 30.0)


def test_run_means_average_each_contiguous_run():
    mask = torch.tensor([[1, 0], [1, 1], [0, 1], [1, 0]], dtype=torch.bool)
    values = torch.arange(8, dtype=torch.float64).reshape(4, 2, 1)  # foot 0: 0, 2, 4, 6; foot 1: 1, 3, 5, 7
    means = run_means(values, mask)[..., 0]
    assert means.tolist() == [[1.0, 0.0], [1.0, 4.0], [0.0, 4.0], [6.0, 0.0]]


def test_the_repair_locks_stance_toes_on_the_ground(limp):
    fixed, rep = fix_ground_contact(limp)
    spec = get_robot("aliengo")
    before = gate_clip(limp, "tripod")
    after = gate_clip(fixed, "tripod")
    assert {"skating", "penetration"} <= set(before.failed)  # what the video extraction gives
    assert "skating" not in after.failed and "penetration" not in after.failed, after.failed
    assert after.figures["penetration_max_m"] < 1e-9 and after.figures["skating_worst_foot_mps"] < 1e-6
    # the same rule reads the same footfalls: the repair moves toes, not the gait
    assert torch.equal(clip_contacts(fixed), clip_contacts(limp))
    # every contact run rests on z = 0 at one place
    contact = smooth_contacts(clip_contacts(limp), majority_frames(ContactFixConfig().smooth_s, limp.fps))
    toes = fixed.foot_pos_world
    assert float((toes[..., 2][contact] - spec.foot_radius).abs().max()) < 1e-6
    steady = contact[1:] & contact[:-1]
    assert float((toes[1:, :, :2] - toes[:-1, :, :2]).norm(dim=-1)[steady].max()) < 1e-6
    # the held-up paw (FR before mirroring) is clear of the ground by the configured margin
    assert float(fixed.foot_height[:, FR].min()) == pytest.approx(ContactFixConfig().held_clearance_m, abs=1e-6)
    assert rep["root_lift_m"] >= 0 and rep["ik_residual_max_m"] < 1e-6
    fixed.check_joint_limits(spec.lower, spec.upper)
    # trunk orientation and horizontal path are kept
    assert torch.equal(fixed.root_quat, limp.root_quat) and torch.equal(fixed.root_pos[:, :2], limp.root_pos[:, :2])


def test_the_dataset_repairs_the_real_tripod_before_mirroring(limp):
    ds = build_dataset([limp])
    real = [s for s in ds.segments_for("tripod") if not bool(s.clip.synthetic.any())]
    assert real and all(s.clip.name.startswith("limp_tripod~mirror") for s in real)
    assert ds.report["contact_fix"][0]["clip"] == "limp_tripod"
    for s in real:
        assert s.clip.foot_height.min() > -1e-9
        assert s.clip.foot_height[:, FL].min() > 0.05  # the mirrored clip holds FL up
    off = build_dataset([limp], DatasetConfig(contact_fix=ContactFixConfig(enabled=False)))
    assert "contact_fix" not in off.report
    assert min(float(s.clip.foot_height.min()) for s in off.segments_for("tripod")
               if not bool(s.clip.synthetic.any())) < -0.05
