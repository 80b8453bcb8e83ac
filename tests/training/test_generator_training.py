"""Generator training: sequence tensors, an end-to-end tiny training of the four networks, resume.

The tiny generator is trained once per session by the ``tiny_generator``
fixture (tests/conftest.py), which also keeps the metrics that training
logged; tests/test_generate.py uses the same one.
"""

import json

import pytest
import torch

from quadgen.stages.config import TRAINING_PROFILES, ConfigError, generator_profile
from quadgen.models import state as st
from quadgen.training import generator as G
from quadgen.training.sequences import PAEWindows, SegmentFrames, SequenceConfig, transition_length
from quadgen.training.trainer import CheckpointError


@pytest.fixture(scope="module")
def dataset(a1_dataset):
    return a1_dataset


@pytest.fixture(scope="module")
def trained(tiny_generator):
    return tiny_generator


# ----------------------------------------------------------------------------- sequences
def test_segment_frames_batches_are_deterministic_and_inside_segments(dataset):
    f = SegmentFrames(dataset, "train")
    assert f.num_frames == sum(s.num_frames for s in dataset.segments_for(split="train"))
    f.set_phases(torch.zeros(f.num_frames, 10), torch.zeros(f.num_frames, 5), torch.zeros(f.num_frames, 5))
    a = f.crop_batch(torch.Generator().manual_seed(3), 64, 12)
    b = f.crop_batch(torch.Generator().manual_seed(3), 64, 12)
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert a["s"].shape == (64, 12, st.STATE_DIM) and a["v"].shape == (64, 12, 3) and a["p"].shape == (64, 12, 10)
    starts = f.sample_starts(torch.Generator().manual_seed(4), 500, 12)
    seg = f.segment[starts]
    assert torch.equal(f.segment[starts + 11], seg)  # never crosses a segment boundary
    # consecutive crop rows are consecutive frames of the segment
    assert torch.equal(f.position[starts + 11], f.position[starts] + 11)
    s = f.sampler_batch(torch.Generator().manual_seed(5), 8, 3, 7)
    assert s["s"].shape == (8, 10, st.STATE_DIM) and int(s["transition"]) == 7


def test_gait_balance(dataset):
    f = SegmentFrames(dataset, "train")
    frac = f.frames_per_gait()
    total = sum(frac.values())
    g = torch.Generator().manual_seed(0)
    bal = torch.bincount(f.gait[f.sample_starts(g, 8000, 8, balance=1.0)], minlength=4).double() / 8000
    prop = torch.bincount(f.gait[f.sample_starts(g, 8000, 1, balance=0.0)], minlength=4).double() / 8000
    assert torch.allclose(bal, torch.full((4,), 0.25, dtype=torch.float64), atol=0.03)
    expected = torch.tensor([frac[x] / total for x in f.gaits], dtype=torch.float64)
    assert torch.allclose(prop, expected, atol=0.03)


def test_short_segments_are_counted(dataset):
    f = SegmentFrames(dataset, "train")
    rep = f.length_report({"crop61": 61, "crop2": 2})
    short = [n for n in f.segment_lengths if n < 61]
    assert rep["crop61"]["skipped_segments"] == len(short) > 0
    assert rep["crop2"]["skipped_segments"] == 0
    assert rep["crop61"]["per_gait"]["gallop"]["skipped_segments"] == rep["crop61"]["per_gait"]["gallop"]["segments"]
    with pytest.raises(ValueError, match="no segment"):
        f.start_weights(10_000, 1.0)


def test_pae_windows_padded_and_unpadded(dataset):
    f = SegmentFrames(dataset, "train")
    padded = PAEWindows(f, 61, pad_edges=True)
    assert padded.num_windows == f.num_frames and padded.skipped_segments == 0
    w = padded.batch(torch.Generator().manual_seed(0), 16)["windows"]
    assert w.shape == (16, 12, 61)
    inner = PAEWindows(f, 61, pad_edges=False)
    assert inner.skipped_segments == sum(n < 61 for n in f.segment_lengths)
    assert inner.num_windows == sum(max(0, n - 60) for n in f.segment_lengths)


def test_transition_curriculum():
    cfg = SequenceConfig(transition_min=20, transition_max=40, curriculum_fraction=0.5)
    g = torch.Generator().manual_seed(0)
    early = [transition_length(cfg, 0, 1000, g) for _ in range(50)]
    late = [transition_length(cfg, 900, 1000, g) for _ in range(200)]
    assert set(early) == {20}
    assert min(late) >= 20 and max(late) == 40


def test_profiles_are_consistent():
    for name in TRAINING_PROFILES:
        c = generator_profile(name).resolved(30.0, ("gallop", "tripod", "trotting", "pacing"))
        assert c.cmoe.phase_dim == 2 * c.pae.phase_channels == 2 * c.sampler.phase_channels
        assert c.sampler.latent_dim == c.cmoe.latent_dim
        assert c.phase_predictor.input_dim == st.STATE_DIM + 4
        assert G.GeneratorConfig.from_dict(c.to_dict()).to_dict() == c.to_dict()
    paper = generator_profile("paper")
    assert paper.cmoe.latent_dim == 32 and paper.cmoe.num_experts == 8 and paper.sampler.lstm_hidden == 1024
    assert paper.sequences.crop_frames == 25 and paper.sequences.context_frames == 10
    # cpu and paper train what their benchmark evaluates: its context and every length it scores
    from quadgen.stages.config import load_config

    for name in ("cpu", "paper"):
        seq, bench = generator_profile(name).sequences, load_config(name).evaluation.inbetween
        assert seq.context_frames == bench.context_frames
        lengths = bench.lengths
        assert seq.transition_min <= min(lengths) and seq.transition_max >= max(lengths)
    with pytest.raises(ValueError, match="unknown generator profile"):
        generator_profile("huge")
    c = generator_profile("smoke", overrides={"cmoe_train": {"steps": 7}, "cmoe": {"expert_hidden": [32, 32]}})
    assert c.cmoe_train.steps == 7 and c.cmoe.expert_hidden == (32, 32) and c.pae_train.steps == 300
    with pytest.raises(ConfigError, match=r"unknown key 'generator\.cmoe_train\.stepz'"):
        generator_profile("smoke", overrides={"cmoe_train": {"stepz": 7}})


# ----------------------------------------------------------------------------- end to end
def test_end_to_end_training(trained):
    out, records = trained
    doc = json.loads((out / "generator.json").read_text())
    assert doc["format"] == G.GENERATOR_FORMAT and doc["robot"] == "a1" and doc["fps"] == 30.0
    assert set(doc["networks"]) == set(G.NETWORKS)
    for net in G.NETWORKS:
        path = out / doc["networks"][net]["path"]
        assert path.exists() and doc["networks"][net]["parameters"] > 0
        hist = G.model_info(path)["loss_history"]
        losses = torch.tensor([l for _, l in hist])
        assert len(hist) >= 5 and bool(torch.isfinite(losses).all()), net
        assert hist[-1][0] == doc["networks"][net]["steps"]
        # the machine its floats came from, with the thread count the training ran with (tiny: threads 1)
        machine = doc["networks"][net]["machine"]
        assert machine["torch_threads"] == "1" and machine["cpu_isa"] and machine["torch_cpu_capability"]
        # that the losses fall is a learning claim, measured over seeds in tests/learning/
    # the session fixture always trains, so the logged metrics are always there
    assert records
    terms = next(rec for _, rec in records if "cmoe/kl" in rec)
    assert {"cmoe/kl", "cmoe/foot", "cmoe/pos", "cmoe/rot", "cmoe/ori", "cmoe/root_pos", "cmoe/joint_limit"} <= set(terms)
    terms = next(rec for _, rec in records if "sampler/phase" in rec)
    assert {"sampler/last_frame_pos", "sampler/amplitude", "sampler/frequency", "sampler/foot"} <= set(terms)
    assert doc["sequences"]["cmoe"]["frames_needed"] == 8
    assert doc["transition_range_trained"] == [6, 10]


def test_finished_networks_are_not_retrained(trained, dataset):
    out, _ = trained
    mtimes = {n: (out / n / "model.pt").stat().st_mtime_ns for n in G.NETWORKS}
    records: list = []
    G.train_generator(dataset, generator_profile("tiny"), out, on_metrics=lambda s, r: records.append((s, r)))
    assert records == []
    assert mtimes == {n: (out / n / "model.pt").stat().st_mtime_ns for n in G.NETWORKS}


def test_changed_config_is_refused(trained, dataset):
    out, _ = trained
    cfg = generator_profile("tiny")
    cfg.pae_train.steps += 1
    with pytest.raises(CheckpointError, match="different"):
        G.train_pae(dataset, cfg, out)


class _Kill(Exception):
    pass


def test_resume_after_kill_continues_and_matches(trained, dataset, tmp_path):
    ref, _ = trained
    cfg = generator_profile("tiny")
    G.train_pae(dataset, cfg, tmp_path)
    G.compute_phases(dataset, cfg, tmp_path)
    kill_at = 3 * cfg.cmoe_train.checkpoint_every + 2

    def killer(step, rec):
        if step >= kill_at:
            raise _Kill

    with pytest.raises(_Kill):
        G.train_cmoe(dataset, cfg, tmp_path, on_metrics=killer)
    assert not (tmp_path / "cmoe" / "model.pt").exists()
    saved = torch.load(tmp_path / "cmoe" / "last.pt", weights_only=False)["step"]
    assert saved == 3 * cfg.cmoe_train.checkpoint_every
    pae_mtime = (tmp_path / "pae" / "model.pt").stat().st_mtime_ns
    steps: list[int] = []
    G.train_cmoe(dataset, cfg, tmp_path, on_metrics=lambda s, r: steps.append(s))
    assert steps and min(steps) > saved and max(steps) == cfg.cmoe_train.steps
    assert (tmp_path / "pae" / "model.pt").stat().st_mtime_ns == pae_mtime
    # the resumed run ends where the uninterrupted one did (deterministic batches and RNG)
    a = G.load_model(tmp_path / "cmoe" / "model.pt").state_dict()
    b = G.load_model(ref / "cmoe" / "model.pt").state_dict()
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=1e-5, atol=1e-6)
