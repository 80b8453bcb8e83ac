"""Every profile trains: the first steps of each network at the cpu and paper sizes, ours and RSMT.

The cpu profile once failed at its first CMoE step (``loss is nan at step 0``):
its 25-frame autoregressive crops through wide, randomly initialised experts
overflowed. Step counts are cut to two; network sizes, batch sizes, crop
length and the longest sampler transition stay as the profile sets them.
"""

import math
from pathlib import Path

import pytest

from quadgen.baselines.rsmt import train_rsmt
from quadgen.stages.config import generator_profile, rsmt_profile
from quadgen.training.generator import train_generator

TRAINERS = ("pae_train", "cmoe_train", "sampler_train", "phase_predictor_train")


@pytest.fixture(scope="module")
def dataset(mocap_dir: Path, tmp_path_factory):
    """The profiles' own data set: the AlienGo retarget of the dog takes plus the AlienGo clips
    (the cpu CMoE's first batch of it is the one that overflowed)."""
    from quadgen.stages.config import load_config
    from quadgen.stages.data_prep import dataset_stage, load_dataset, retarget_stage

    cfg = load_config("cpu", overrides=[f"paths.data_dir={mocap_dir}"])
    out = tmp_path_factory.mktemp("profile_data")
    retarget_stage(cfg, out / "retarget", progress=lambda _: None)
    dataset_stage(cfg, out / "retarget", out / "dataset")
    return load_dataset(out / "dataset")


def _short(cfg_dict: dict, trainers) -> dict:
    seq = cfg_dict["sequences"]
    over = {t: {"steps": 2, "checkpoint_every": 1, "log_every": 1} for t in trainers if t in cfg_dict}
    # the longest transition the profile trains on, from the first step
    over["sequences"] = {"transition_min": seq["transition_max"], "curriculum_fraction": 0.0}
    over["progress"] = False
    over["threads"] = 1
    return over


@pytest.mark.parametrize("profile", ["cpu", "paper"])
def test_generator_profile_trains_its_first_steps(profile, dataset, tmp_path):
    base = generator_profile(profile)
    cfg = generator_profile(profile, overrides={**_short(base.to_dict(), TRAINERS), "device": "cpu"})
    losses: dict[str, list[float]] = {}
    train_generator(dataset, cfg, tmp_path, on_metrics=lambda step, rec: [
        losses.setdefault(k.split("/")[0], []).append(v) for k, v in rec.items() if k.endswith("/loss")])
    assert set(losses) == {"pae", "cmoe", "sampler", "phase_predictor"}
    assert all(math.isfinite(v) for vals in losses.values() for v in vals)
    for net in ("pae", "cmoe", "sampler", "phase_predictor"):
        assert (tmp_path / net / "model.pt").exists()


@pytest.mark.parametrize("profile", ["cpu", "paper"])
def test_rsmt_profile_trains_its_first_steps(profile, dataset, tmp_path):
    base = rsmt_profile(profile)
    cfg = rsmt_profile(profile, overrides={**_short(base.to_dict(), ("pae_train", "cmoe_train", "sampler_train")),
                                           "device": "cpu"})
    losses: list[float] = []
    train_rsmt(dataset, cfg, tmp_path, on_metrics=lambda step, rec: losses.extend(
        v for k, v in rec.items() if k.endswith("/loss")))
    assert losses and all(math.isfinite(v) for v in losses)
    assert (tmp_path / "rsmt.json").exists()


@pytest.mark.parametrize("profile", ["cpu", "paper"])
def test_untrained_cmoe_training_rollout_stays_finite(profile, dataset):
    """The CMoE's first training rollout (own frame fed back, the encoder seeing it and the true next
    frame) over the profile's crop length stays finite. With random wide experts the encoder's latent
    grows with the drift, the drift with the latent, and the cpu size overflowed within ~22 frames."""
    import torch

    from quadgen.models.cmoe import CMoEDecoder
    from quadgen.training.generator import CMoELoss
    from quadgen.training.sequences import SegmentFrames
    from quadgen.robots.spec import get_kinematics, get_robot

    cfg = generator_profile(profile).resolved(dataset.fps, dataset.gaits)
    torch.manual_seed(0)
    model = CMoEDecoder(cfg.cmoe).train()
    frames = SegmentFrames(dataset, "train")
    n = frames.num_frames
    frames.set_phases(torch.zeros(n, cfg.cmoe.phase_dim), torch.zeros(n, cfg.cmoe.phase_dim // 2),
                      torch.zeros(n, cfg.cmoe.phase_dim // 2))
    model.fit_normalizers(*frames.transitions())
    spec = get_robot(dataset.robot)
    loss = CMoELoss(model, get_kinematics(dataset.robot), spec.lower.float(), spec.upper.float(),
                    cfg.cmoe_loss_weights, cfg.foot_height_threshold, spec.foot_radius, 1 / dataset.fps,
                    torch.device("cpu"))
    gen = torch.Generator().manual_seed(0)
    for step in range(8):
        batch = frames.crop_batch(gen, cfg.cmoe_train.batch_size, cfg.sequences.crop_frames)
        batch["seed"] = torch.tensor(step)
        with torch.no_grad():
            total, _ = loss(batch)
        assert torch.isfinite(total), f"batch {step}: loss {float(total)}"
