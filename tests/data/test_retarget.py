"""Dog keypoint reader, smoothing filters and retargeting, on the real takes.

Where a bound has a source it is written beside it: the keypoints' own noise
(:func:`_stance_noise`, how far a planted toe keypoint wanders from one fixed
ground point, computed here from the raw keypoints), physics (link lengths),
or an independent implementation (the public A1 clips of AMP_for_hardware, cut
from the same takes). The residual IK bounds (toe vs its own pinned target)
are engineering targets, noted as measured.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from quadgen.data import filters
from quadgen.data.clip import MotionClip
from quadgen.data.formats import MotionFormatError, read_clip
from quadgen.data.formats.dog_keypoints import (
    DOG_LICENCE,
    LEG_KEYPOINTS,
    KeypointTake,
    iter_dog_takes,
    read_dog_keypoints,
)
from quadgen.data.retarget import (
    JOINT_LABELS,
    PUBLIC_A1_SEGMENTS,
    RetargetConfig,
    compare_with_reference,
    find_alignment,
    retarget_all,
    retarget_take,
)
from quadgen.utils import rotations as rot

TAKES = {
    "pace": 39, "run00": 567, "run02": 203, "run04": 1263, "trot": 33, "turn00": 1079,
    "walk00": 593, "walk01": 1072, "walk02": 911, "walk03": 548, "walk05": 1077, "walk06": 1348,
    "walk09": 4336,
}
TOES = [t for _, t in LEG_KEYPOINTS]


def _take(mocap_dir: Path, name: str) -> KeypointTake:
    return read_dog_keypoints(mocap_dir / "ai4animation_dog_keypoints" / f"dog_{name}_joint_pos.txt")


@pytest.fixture(scope="module")
def walk03(mocap_dir: Path) -> KeypointTake:
    return _take(mocap_dir, "walk03")


# ------------------------------------------------------------------ reader
def test_all_takes_read_z_up(mocap_dir: Path) -> None:
    paths = iter_dog_takes(mocap_dir)
    assert [p.name for p in paths] == sorted(f"dog_{n}_joint_pos.txt" for n in TAKES)
    for p in paths:
        take = read_dog_keypoints(p)
        assert take.num_frames == TAKES[take.name], take.name
        assert take.fps == 60.0
        assert take.positions.dtype == torch.float64 and take.positions.shape == (TAKES[take.name], 27, 3)
        assert take.source == f"ai4animation_dog_keypoints/{p.name}"
        assert take.licence == DOG_LICENCE and "CC BY-NC 4.0" in take.licence
        z = take.positions[..., 2]
        toes = z[:, TOES]
        # z is up: the pelvis stands well above the ground (0.4-0.5 m when the dog
        # stands; several takes include lying down), the toes are the lowest
        # points and rest on z ~ 0 (the file's ground plane).
        assert float(z[:, 0].quantile(0.9)) > 0.3, take.name
        assert float(toes.min(dim=1).values.median()) < 0.03, take.name
        assert float(toes.min()) > -0.05, take.name
        assert float(z.max()) < 1.0, take.name
        assert bool((z[:, 0] > toes.min(dim=1).values).all()), take.name


def test_z_up_conversion_is_plus_90_about_x(tmp_path: Path) -> None:
    row = np.arange(81, dtype=float) / 10.0
    f = tmp_path / "dog_unit_joint_pos.txt"
    f.write_text(",\t".join(f"{v:.5f}" for v in row) + "\n")
    take = read_dog_keypoints(f)
    raw = torch.tensor(row).view(27, 3)
    expected = torch.stack([raw[:, 0], -raw[:, 2], raw[:, 1]], dim=-1)
    torch.testing.assert_close(take.positions[0], expected)
    assert take.name == "unit"


def test_short_takes_are_excerpts_of_walks(mocap_dir: Path) -> None:
    """dog_trot (33 lines) and dog_pace (39) are one frame a line like the rest:
    short cuts of walk03 / walk00, moved and turned about the vertical."""
    for short, long_name, start in (("trot", "walk03", 416), ("pace", "walk00", 226)):
        a = _take(mocap_dir, short).positions
        b = _take(mocap_dir, long_name).positions[start:start + a.shape[0]]
        x, y = b.reshape(-1, 3), a.reshape(-1, 3)
        xc, yc = x - x.mean(0), y - y.mean(0)
        u, _, vt = torch.linalg.svd(xc.T @ yc)
        d = torch.diag(torch.tensor([1.0, 1.0, float(torch.sign(torch.det(vt.T @ u.T)))], dtype=torch.float64))
        r = vt.T @ d @ u.T
        assert float((xc @ r.T - yc).abs().max()) < 1e-4, short
        assert abs(float(r[2, 2]) - 1.0) < 1e-6  # a turn about z (vertical) only


@pytest.mark.parametrize(
    "content, words",
    [
        ("", ["empty"]),
        ("1,2,3\n", ["line 1", "3 comma-separated values", "81"]),
        (",".join(["1"] * 81) + "\n" + ",".join(["1"] * 80) + "\n", ["line 2", "80", "81"]),
        (",".join(["1"] * 80 + ["nan"]) + "\n", ["line 1", "column 80", "nan"]),
        (",".join(["1"] * 81) + "\n" + ",".join(["1"] * 40 + ["inf"] + ["1"] * 40) + "\n", ["line 2", "column 40"]),
        (",".join(["1"] * 80 + ["abc"]) + "\n", ["line 1", "'abc'", "not a number"]),
        (",".join(["1"] * 81) + "\n\n" + ",".join(["1"] * 81) + "\n", ["line 2", "blank"]),
    ],
)
def test_reader_errors_name_file_and_line(tmp_path: Path, content: str, words: list[str]) -> None:
    f = tmp_path / "dog_bad_joint_pos.txt"
    f.write_text(content)
    with pytest.raises(MotionFormatError) as info:
        read_dog_keypoints(f)
    msg = str(info.value)
    assert "dog_bad_joint_pos.txt" in msg
    for w in words:
        assert w in msg, (w, msg)
    with pytest.raises(MotionFormatError, match="does not exist"):
        read_dog_keypoints(tmp_path / "missing.txt")


def test_reader_accepts_crlf_and_trailing_blank_lines(tmp_path: Path) -> None:
    f = tmp_path / "dog_crlf_joint_pos.txt"
    f.write_bytes((((",".join(["0.5"] * 81) + "\r\n") * 3) + "\r\n\r\n").encode())
    assert read_dog_keypoints(f).positions.shape == (3, 27, 3)


# ----------------------------------------------------------------- filters
def test_filters_preserve_ramp_and_attenuate_noise() -> None:
    fps = 60.0
    t = torch.arange(240, dtype=torch.float64) / fps
    ramp = torch.stack([2.0 * t - 1.0, -0.5 * t + 3.0, torch.full_like(t, 0.25)], dim=-1)   # (T, 3)
    batch = ramp.unsqueeze(1).expand(-1, 4, -1)                                              # (T, 4, 3)
    for method in ("butterworth", "savgol"):
        y = filters.smooth(batch, fps, method=method, cutoff_hz=8.0)
        assert y.shape == batch.shape and y.dtype == torch.float64
        assert float((y - batch).abs().max()) < 1e-6, method  # no lag, no end effects
        hf = torch.sin(2 * math.pi * 22.0 * t)                                              # 22 Hz
        lf = torch.sin(2 * math.pi * 1.0 * t)                                               # 1 Hz
        yh = filters.smooth(hf, fps, method=method, cutoff_hz=8.0, window=9, polyorder=2)
        yl = filters.smooth(lf, fps, method=method, cutoff_hz=8.0, window=9, polyorder=2)
        assert float(yh[20:-20].std()) < 0.2 * float(hf.std()), method
        assert float((yl - lf)[20:-20].abs().max()) < 0.02, method
    # noisy ramp: the filter removes most of the white noise
    g = torch.Generator().manual_seed(0)
    noise = 0.01 * torch.randn(ramp.shape, generator=g, dtype=torch.float64)
    y = filters.butterworth(ramp + noise, fps, 6.0)
    assert float((y - ramp).std()) < 0.5 * float(noise.std())
    # very short tracks pass through
    short = ramp[:3]
    torch.testing.assert_close(filters.butterworth(short, fps, 6.0), short)
    with pytest.raises(ValueError):
        filters.butterworth(ramp, fps, 40.0)  # above Nyquist


def test_smooth_rotations_unit_and_constant() -> None:
    q = rot.from_rotvec(torch.tensor([0.3, -0.2, 1.0], dtype=torch.float64)).expand(50, 4)
    out = filters.smooth_rotations(q, 60.0, cutoff_hz=6.0)
    torch.testing.assert_close(out.norm(dim=-1), torch.ones(50, dtype=torch.float64))
    torch.testing.assert_close(rot.canonical(out), rot.canonical(q), atol=1e-9, rtol=0)


# --------------------------------------------------------------- retarget
@pytest.mark.parametrize("robot", ["aliengo", "a1"])
def test_retarget_short_take(walk03: KeypointTake, robot: str) -> None:
    from quadgen.robots.spec import get_robot

    take = walk03.slice(300, 500)
    clip, q = retarget_take(take, robot)
    spec = get_robot(robot)
    assert isinstance(clip, MotionClip)
    assert clip.robot == robot and clip.fps == 60.0 and clip.num_frames == 200
    assert clip.source == walk03.source and clip.licence == walk03.licence
    assert clip.meta["take"] == take.name and clip.meta["retarget_config"]["scale"] == "body_length"
    for x in (clip.root_pos, clip.root_quat, clip.joint_pos):
        assert bool(torch.isfinite(x).all())
    assert q["joint_limit_violations_after_clamp"] == 0
    clip.check_joint_limits(spec.lower, spec.upper)
    # before the clamp: the clamp moves a joint by < 0.03 rad, i.e. < 6 mm at the
    # end of a 0.2 m link, below the keypoints' stance noise (3-13 mm per take)
    assert q["joint_limit_excess_max_rad"] < 0.03
    # measured: toe error mean 0.3-0.6 mm, max ~2-3 cm (front legs over-stretched at
    # the end of a stride); penetration < 1 mm
    assert q["toe_error_mean_m"] < 0.005
    assert q["toe_error_p95_m"] < 0.01
    assert q["penetration_max_m"] < 0.003
    assert q["frames"] == 200 and q["seconds"] == pytest.approx(199 / 60.0, abs=1e-3)
    # the dog walks at ~1 m/s; heading turned so that travel is along +x
    disp = clip.root_pos[-1, :2] - clip.root_pos[0, :2]
    assert float(disp[0]) > 1.0 and abs(float(disp[1])) < 0.3 * float(disp[0])
    assert 0.5 < q["mean_speed_mps"] < 2.0
    # trunk at a plausible height for the robot (standing pose height 0.29 / 0.37 m)
    assert 0.7 * spec.standing_height < float(clip.root_pos[:, 2].mean()) < 1.3 * spec.standing_height
    # feet touch the ground: the lowest toe sphere bottom of each frame is near z = 0
    fh = clip.foot_height.min(dim=1).values
    assert float(fh.median()) < 0.005


def test_pinning_reduces_slip(walk03: KeypointTake) -> None:
    take = walk03.slice(100, 400)
    _, pinned = retarget_take(take, "aliengo", RetargetConfig(pin_contacts=True))
    _, free = retarget_take(take, "aliengo", RetargetConfig(pin_contacts=False))
    # same contact frames in both (detected before pinning)
    assert pinned["contact_fraction"] == pytest.approx(free["contact_fraction"])
    assert 0.3 < pinned["contact_fraction"] < 0.9
    # measured on walk03: 0.008 vs 0.088 m/s
    assert pinned["slip_speed_mps"] < 0.4 * free["slip_speed_mps"]
    assert pinned["slip_distance_m"] < 0.4 * free["slip_distance_m"]


def test_retarget_all_aliengo(mocap_dir: Path) -> None:
    results = retarget_all(mocap_dir, "aliengo")
    assert [q["take"] for _, q in results] == sorted(TAKES)
    for clip, q in results:
        assert q["joint_limit_violations_after_clamp"] == 0, q["take"]
        # before the clamp (measured 0-51 joint-frames a take, excess <= 0.019 rad):
        # the clamp moves a joint by < 0.03 rad (< 6 mm at a 0.2 m link end, below
        # the stance noise) on < 0.5 % of the joint-frames
        assert q["joint_limit_violations"] < 0.005 * 12 * clip.num_frames, q["take"]
        assert q["joint_limit_excess_max_rad"] < 0.03, q["take"]
        assert bool(torch.isfinite(clip.joint_pos).all()), q["take"]
        # measured: 0.13-0.81 mm per take
        assert q["toe_error_mean_m"] < 0.003, q["take"]
        assert q["penetration_max_m"] < 0.005, q["take"]
        assert q["slip_speed_mps"] < 0.05, q["take"]


def test_joint_limit_violations_are_counted_before_the_clamp(walk03: KeypointTake) -> None:
    """IK clamps its own solutions, so without joint smoothing nothing reaches
    the final clamp (0 violations exactly); the default 12 Hz joint smoothing
    overshoots the limits where the IK rests on them (measured on walk03: 11
    joint-frames), and those are counted, then clamped onto the limit."""
    _, raw = retarget_take(walk03, "aliengo", RetargetConfig(joint_cutoff_hz=None))
    assert raw["joint_limit_violations"] == 0 and raw["joint_limit_excess_max_rad"] == 0.0
    _, smooth = retarget_take(walk03, "aliengo", RetargetConfig())
    assert smooth["joint_limit_violations"] > 0
    assert smooth["joint_limit_excess_max_rad"] > 1e-6
    assert smooth["joint_limit_violations_after_clamp"] == 0
    # every counted joint-frame was clamped onto a limit
    assert smooth["joint_at_limit_fraction"] * 12 * walk03.num_frames >= smooth["joint_limit_violations"]


def _stance_noise(toes: torch.Tensor, fps: float, config: RetargetConfig) -> torch.Tensor:
    """The keypoints' own noise at the toes, (T, 4) metres, 0 in swing.

    A planted foot does not move, so over each stance run (toe low and slow by
    the retarget's own thresholds, at least ``min_contact_frames`` long) the
    distance of the toe keypoint from one fixed point (the run's mean ground
    position: horizontal mean, ground height) is measurement noise plus skin
    and toe-joint motion; retargeting cannot be asked to follow it."""
    lowest = toes[..., 2].min(dim=1).values
    z = toes[..., 2] - torch.quantile(lowest, config.ground_quantile)
    speed = torch.zeros(toes.shape[:2], dtype=toes.dtype)
    speed[1:-1] = (toes[2:, :, :2] - toes[:-2, :, :2]).norm(dim=-1) * (0.5 * fps)
    stance = (z < config.contact_height) & (speed < config.contact_speed)
    first = stance & ~torch.cat([torch.zeros(1, 4, dtype=torch.bool), stance[:-1]])
    run = torch.cumsum(first.long(), dim=0) * stance                      # (T, 4), 0 = swing
    run = run + (run > 0) * (torch.arange(4) * toes.shape[0])              # runs unique over feet
    n = int(run.max()) + 1
    flat = run.reshape(-1)
    count = torch.bincount(flat, minlength=n).to(toes.dtype)
    mean_xy = torch.zeros(n, 2, dtype=toes.dtype).index_add_(0, flat, toes[..., :2].reshape(-1, 2))
    mean_xy = mean_xy / count.clamp_min(1.0).unsqueeze(1)
    dev = torch.cat([toes[..., :2] - mean_xy[run], z.unsqueeze(-1)], dim=-1).norm(dim=-1)
    keep = (run > 0) & (count[run] >= config.min_contact_frames)
    return torch.where(keep, dev, torch.zeros_like(dev))


def test_toes_follow_the_dog_within_the_keypoint_noise(mocap_dir: Path) -> None:
    """Fidelity to the dog (toe vs the scaled dog toe before pinning), all takes.

    Bound: 2 x the take's stance noise + 1 mm. Pinning moves each stance toe by
    its noise (1 x); the raised-cosine blend carries those offsets into up to
    ``blend_frames`` swing frames either side of a run at a mean weight of 1/2,
    at most as many frame-equivalents again (the second 1 x); 1 mm is the IK's
    own residual (measured 0.1-1 mm mean). Measured ratio 1.1-1.8; with pinning
    off the toes follow the dog to < 1.5 mm."""
    cfg = RetargetConfig()
    for path in iter_dog_takes(mocap_dir):
        take = read_dog_keypoints(path)
        _, q = retarget_take(take, "aliengo", cfg)
        noise = _stance_noise(take.positions[:, TOES] * q["scale"], take.fps, cfg)
        assert q["toe_error_vs_dog_mean_m"] < 2.0 * float(noise.mean()) + 1e-3, (take.name, q, float(noise.mean()))
    _, free = retarget_take(read_dog_keypoints(path).slice(0, 600), "aliengo", RetargetConfig(pin_contacts=False))
    assert free["toe_error_vs_dog_mean_m"] < 1.5e-3


def test_matches_every_public_a1_clip(mocap_dir: Path) -> None:
    """The 13 public A1 clips (an independent retargeting, AMP_for_hardware) from
    five takes: each is found at its own take frames, and our joint angles agree
    with it within twice the joint-angle size of the take's stance noise (both
    retargetings see the same keypoints and each removes up to that noise in its
    own way; angle = noise / the A1 calf length, measured per clip 0.03-0.07 rad
    against bounds 0.07-0.11)."""
    from quadgen.robots.spec import get_kinematics

    kin = get_kinematics("a1")
    zero = kin.forward(torch.zeros(3, dtype=torch.float64), torch.tensor([1.0, 0, 0, 0], dtype=torch.float64),
                       torch.zeros(12, dtype=torch.float64))
    names = list(kin.link_names)
    calf = float((zero.link_pos[names.index("FR_toe")] - zero.link_pos[names.index("FR_lower")]).norm())
    assert 0.15 < calf < 0.25  # the A1 calf is 0.2 m
    cfg = RetargetConfig.public_a1_like()
    cache: dict[str, tuple[KeypointTake, MotionClip, float]] = {}
    takes = set()
    for ref_name, (take_name, start, stop) in PUBLIC_A1_SEGMENTS.items():
        if take_name not in cache:
            take = _take(mocap_dir, take_name)
            ours, q = retarget_take(take, "a1", cfg)
            noise = float(_stance_noise(take.positions[:, TOES] * q["scale"], take.fps, cfg).mean())
            cache[take_name] = (take, ours, noise)
        take, ours, noise = cache[take_name]
        takes.add(take_name)
        reference = read_clip(mocap_dir / "amp_a1" / f"{ref_name}.txt")
        offset, _ = find_alignment(ours, reference)
        assert offset == start, ref_name
        c = compare_with_reference(ours, reference, (start, stop))
        assert c["joint_mae_rad"] < 2.0 * noise / calf, (ref_name, c["joint_mae_rad"], noise)
        assert c["joint_correlation_mean"] > 0.8, ref_name
    assert len(takes) >= 5


def test_config_errors(walk03: KeypointTake) -> None:
    take = walk03.slice(0, 50)
    for bad in (dict(scale="huge"), dict(scale=-1.0), dict(heading="sideways"), dict(root_position="tail"),
                dict(forward="tail"), dict(toe_height="air"), dict(filter="median")):
        with pytest.raises(ValueError):
            retarget_take(take, "a1", RetargetConfig(**bad))


# ---------------------------------------------------- public A1 comparison
def test_matches_public_a1_trot0(mocap_dir: Path, walk03: KeypointTake) -> None:
    take_name, start, stop = PUBLIC_A1_SEGMENTS["trot0"]
    assert take_name == "walk03"
    reference = read_clip(mocap_dir / "amp_a1" / "trot0.txt")
    assert reference.robot == "a1" and reference.num_frames == stop - start == 33
    assert reference.fps == pytest.approx(1.0 / 0.01677)

    ours, _ = retarget_take(walk03, "a1", RetargetConfig.public_a1_like())
    # the public clip was cut from exactly these take frames
    offset, _ = find_alignment(ours, reference)
    assert offset == start
    c = compare_with_reference(ours, reference, (start, stop))
    assert c["frames_compared"] == 33
    assert set(c["joint_mae_per_joint_rad"]) == set(JOINT_LABELS)
    # measured 0.044 rad (per joint 0.02-0.07), root height bias -3 mm,
    # orientation 0.06 rad after the yaw offset is removed
    assert c["joint_mae_rad"] < 0.07
    assert max(c["joint_mae_per_joint_rad"].values()) < 0.15
    assert abs(c["root_height_bias_m"]) < 0.015
    assert c["orientation_error_mean_rad"] < 0.1
    assert c["joint_correlation_mean"] > 0.9
    assert abs(rot.wrap_angle(torch.tensor(c["yaw_offset_rad"]))) < 0.1  # same 0.47 pi heading turn

    # The default geometry (limb-based trunk, body-length scale) differs from the
    # public one by a pitch of ~0.1 rad and straighter front legs: measured 0.099 rad.
    default, _ = retarget_take(walk03, "a1")
    d = compare_with_reference(default, reference, (start, stop))
    assert d["joint_mae_rad"] < 0.15
    assert d["joint_mae_offset_removed_rad"] < 0.08
