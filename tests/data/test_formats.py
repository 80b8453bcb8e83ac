"""Readers, writers and atomic writes, on the real mocap files and small synthetic ones."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
import torch

from quadgen.data.clip import MotionClip
from quadgen.data.formats import (
    SOURCES,
    MotionFormatError,
    compare_amp_derived,
    iter_motion_files,
    load_motion_json,
    read_binary,
    read_clip,
    write_amp_json,
    write_binary,
)
from quadgen.data.formats.amp_json import AMP_BLOCKS, AMP_JOINT_PERM
from quadgen.data.formats.motion_imitation import urdf_base_rotation
from quadgen.utils import rotations as rot
from quadgen.utils.io import atomic_dir, atomic_path, atomic_write_json, atomic_write_text
from quadgen.utils.safe_files import OUTPUT_MARKER

EXPECTED_COUNTS = {"amp_a1": 13, "arclab_aliengo": 2, "motion_imitation_laikago": 10}



def _axis(c: MotionClip, v) -> torch.Tensor:
    return rot.rotate(c.root_quat, torch.tensor(v, dtype=torch.float64).expand(c.num_frames, 3))


def _no_temporaries(directory: Path) -> bool:
    return not [p for p in directory.iterdir() if p.name.startswith((".tmp-", ".old-"))]


def _clips_equal(a: MotionClip, b: MotionClip, atol: float, quat_atol: float | None = None) -> None:
    assert (a.name, a.robot, a.source, a.licence) == (b.name, b.robot, b.source, b.licence)
    assert a.fps == pytest.approx(b.fps, rel=1e-12)
    assert a.num_frames == b.num_frames
    torch.testing.assert_close(a.root_pos, b.root_pos, atol=atol, rtol=0)
    torch.testing.assert_close(a.joint_pos, b.joint_pos, atol=atol, rtol=0)
    # q and -q are one rotation; clips keep a continuous hemisphere, compare up to one sign.
    sign = torch.sign((a.root_quat * b.root_quat).sum(-1, keepdim=True))
    torch.testing.assert_close(a.root_quat, sign * b.root_quat, atol=atol if quat_atol is None else quat_atol, rtol=0)
    assert torch.equal(a.synthetic, b.synthetic)


# ------------------------------------------------------------- real files
def test_every_real_file_reads(mocap_dir: Path) -> None:
    counts = dict.fromkeys(EXPECTED_COUNTS, 0)
    for path in iter_motion_files(mocap_dir):
        clip = read_clip(path)
        folder = path.parent.name
        counts[folder] += 1
        assert clip.robot == SOURCES[folder].robot
        assert clip.source == f"{folder}/{path.name}"
        assert clip.licence == SOURCES[folder].licence
        assert clip.name == path.stem
        assert clip.num_frames >= 30
        assert clip.root_pos.dtype == torch.float64
        torch.testing.assert_close(clip.root_quat.norm(dim=-1), torch.ones(clip.num_frames, dtype=torch.float64))
        # Every clip stands on its legs: trunk 0.2-0.6 m up, body z axis mostly up.
        assert 0.15 < float(clip.root_pos[:, 2].mean()) < 0.6, path
        assert float(_axis(clip, [0, 0, 1])[:, 2].min()) > 0.8, path
        # Format-specific meta survives, so a writer can reproduce the header.
        assert clip.meta["format"] in ("amp_json", "motion_imitation")
    assert counts == EXPECTED_COUNTS


def test_fps_from_frame_duration(mocap_dir: Path) -> None:
    assert read_clip(mocap_dir / "amp_a1/trot0.txt").fps == pytest.approx(1 / 0.01677)
    assert read_clip(mocap_dir / "arclab_aliengo/walk_turn.txt").fps == pytest.approx(1 / 0.033)
    assert read_clip(mocap_dir / "motion_imitation_laikago/dog_trot.txt").fps == pytest.approx(1 / 0.01667)


def test_licence_strings_name_the_terms(mocap_dir: Path) -> None:
    a1 = read_clip(mocap_dir / "amp_a1/trot0.txt").licence
    assert "CC BY-NC 4.0" in a1 and "BSD-3-Clause" in a1 and "AI4Animation" in a1
    ali = read_clip(mocap_dir / "arclab_aliengo/limp_tripod.txt").licence
    assert "GPLv2" in ali and "academic use" in ali
    lai = read_clip(mocap_dir / "motion_imitation_laikago/dog_trot.txt").licence
    assert "Apache-2.0" in lai and "CC BY-NC 4.0" in lai


def test_amp_leg_permutation_against_file_columns(mocap_dir: Path) -> None:
    """The AMP file's legs are FL, FR, RL, RR; ours FR, FL, RR, RL."""
    path = mocap_dir / "amp_a1/trot1.txt"
    _, table = load_motion_json(path, 61)
    clip = read_clip(path)
    t = torch.from_numpy(table)
    torch.testing.assert_close(clip.joint_pos[:, 0:3], t[:, 10:13])  # FR  <- file leg 1
    torch.testing.assert_close(clip.joint_pos[:, 3:6], t[:, 7:10])  # FL  <- file leg 0
    torch.testing.assert_close(clip.joint_pos[:, 6:9], t[:, 16:19])  # RR  <- file leg 3
    torch.testing.assert_close(clip.joint_pos[:, 9:12], t[:, 13:16])  # RL  <- file leg 2
    assert sorted(AMP_JOINT_PERM) == list(range(12))
    # The file's own toe columns confirm its order: leg 0 is front-left, leg 1 front-right.
    toes = t[:, AMP_BLOCKS["toe_pos_base"]].reshape(-1, 4, 3)
    assert float(toes[:, 0, 0].mean()) > 0.1 and float(toes[:, 0, 1].mean()) > 0.05  # FL: front, left
    assert float(toes[:, 1, 0].mean()) > 0.1 and float(toes[:, 1, 1].mean()) < -0.05  # FR: front, right
    assert float(toes[:, 2, 0].mean()) < -0.1 and float(toes[:, 2, 1].mean()) > 0.05  # RL: rear, left
    assert float(toes[:, 3, 0].mean()) < -0.1 and float(toes[:, 3, 1].mean()) < -0.05  # RR: rear, right


@pytest.mark.parametrize("folder", ["amp_a1", "arclab_aliengo"])
def test_fk_toes_agree_with_amp_file_columns(mocap_dir: Path, folder: str) -> None:
    """Our FK on our permuted joints reproduces the file's own base-frame toe columns.

    A wrong leg permutation would put toes ~0.2-0.4 m (a body length) or
    ~0.1-0.2 m (a body width) off. Measured: at most 7e-6 m on every A1 and
    AlienGo file, i.e. the files' 5-decimal rounding, so the URDFs agree too.
    Velocities are forward differences in the base frame, as in the files,
    and agree to the rounding of the positions divided by dt (< 1e-3).
    """
    worst = 0.0
    for path in iter_motion_files(mocap_dir, [folder]):
        report = compare_amp_derived(path)
        worst = max(worst, report["toe_pos_base"]["max_abs"])
        assert report["root_pos"]["max_abs"] == 0.0
        assert report["joint_pos"]["max_abs"] == 0.0
        assert report["root_quat_xyzw"]["max_abs"] < 1e-5
        assert report["toe_pos_base"]["max_abs"] < 2e-5, (path.name, report["toe_pos_base"])
        for block in ("base_lin_vel", "joint_vel", "toe_vel_base"):
            assert report[block]["max_abs"] < 1e-3, (path.name, block, report[block])
        # The files' angular velocity has outliers where the stored quaternion
        # switches hemisphere (the original script then stored a ~2 pi turn).
        assert report["base_ang_vel"]["p95_abs"] < 5e-3, (path.name, report["base_ang_vel"])
    assert 0.0 < worst < 2e-5
    print(f"{folder}: FK toe positions vs file columns, max abs difference {worst:.2e} m")


def test_hip_and_toe_lateral_signs(mocap_dir: Path) -> None:
    """Canonical legs FR, FL, RR, RL: right hips at y < 0, left at y > 0, front at x > 0.

    Checked on the hip links (fixed on the trunk, so every frame must
    agree) and on the mean toe position (dogs put their feet under the body,
    so single toes may cross the midline).
    """
    from quadgen.robots.spec import get_kinematics

    side = torch.tensor([-1.0, 1.0, -1.0, 1.0], dtype=torch.float64)  # FR, FL, RR, RL
    front = torch.tensor([1.0, 1.0, -1.0, -1.0], dtype=torch.float64)
    for rel in ("amp_a1/trot1.txt", "amp_a1/pace1.txt", "arclab_aliengo/walk_turn.txt",
                "motion_imitation_laikago/dog_trot.txt"):
        clip = read_clip(mocap_dir / rel)
        fk = get_kinematics(clip.robot)
        names = list(fk.link_names)
        hips = [next(i for i, n in enumerate(names) if n in (f"{leg}_hip", f"{leg}_hip_motor"))
                for leg in ("FR", "FL", "RR", "RL")]
        out = fk.forward(clip.root_pos, clip.root_quat, clip.joint_pos)
        rel_pos = out.link_pos[:, hips] - clip.root_pos.unsqueeze(1)
        hip_base = rot.rotate_inverse(clip.root_quat.unsqueeze(1).expand(-1, 4, -1), rel_pos)
        assert (hip_base[..., 1] * side > 0.02).all(), rel
        assert (hip_base[..., 0] * front > 0.1).all(), rel
        toes = clip.foot_pos_base.mean(dim=0)
        assert (toes[:, 1] * side > 0).all(), (rel, toes)
        assert (toes[:, 0] * front > 0.05).all(), (rel, toes)
        # Feet hang below the trunk, and the lowest toe is near the ground.
        assert (clip.foot_pos_base[..., 2] < -0.1).all(), rel
        assert float(clip.foot_height.min(dim=1).values.abs().median()) < 0.05, rel


def test_laikago_base_rotation_removed(mocap_dir: Path) -> None:
    """After removing the URDF base rotation the body x axis points along travel, z up."""
    expected = torch.tensor([0.5, 0.5, 0.5, 0.5], dtype=torch.float64)
    torch.testing.assert_close(urdf_base_rotation("laikago"), expected)
    for name, direction in (("dog_trot", 1.0), ("dog_pace", 1.0), ("dog_backwards_trot", -1.0)):
        clip = read_clip(mocap_dir / f"motion_imitation_laikago/{name}.txt")
        travel = clip.root_pos[-1] - clip.root_pos[0]
        travel[2] = 0.0
        travel = travel / travel.norm()
        x = _axis(clip, [1, 0, 0])
        assert float((x @ travel).mean()) * direction > 0.98, name
        assert float(_axis(clip, [0, 0, 1])[:, 2].min()) > 0.98, name
        assert clip.meta["urdf_base_rotation_removed"] == pytest.approx(expected.tolist(), abs=1e-12)


def test_robot_argument_and_unknown_folder(tmp_path: Path, mocap_dir: Path) -> None:
    copy = tmp_path / "trot0.txt"
    copy.write_bytes((mocap_dir / "amp_a1/trot0.txt").read_bytes())
    with pytest.raises(MotionFormatError, match="cannot tell which robot") as err:
        read_clip(copy)
    assert str(copy) in str(err.value)
    clip = read_clip(copy, robot="a1")
    assert clip.robot == "a1" and clip.source == str(copy)
    assert "unknown" in clip.licence
    # The argument overrides the folder convention.
    assert read_clip(mocap_dir / "amp_a1/trot0.txt", robot="aliengo").robot == "aliengo"


def test_source_relative_to_data_dir_env(tmp_path: Path, mocap_dir: Path, monkeypatch) -> None:
    sub = tmp_path / "mine"
    sub.mkdir()
    (sub / "t.txt").write_bytes((mocap_dir / "amp_a1/trot0.txt").read_bytes())
    monkeypatch.setenv("QUADGEN_DATA_DIR", str(tmp_path))
    assert read_clip(sub / "t.txt", robot="a1").source == "mine/t.txt"


# ---------------------------------------------------------- AMP round trip
@pytest.mark.parametrize("rel", ["amp_a1/pace1.txt", "arclab_aliengo/limp_tripod.txt",
                                 "motion_imitation_laikago/dog_trot.txt"])
def test_amp_json_round_trip(tmp_path: Path, mocap_dir: Path, rel: str) -> None:
    clip = read_clip(mocap_dir / rel)
    clip.synthetic[3:7] = True
    clip.meta["frame_range"] = (0, clip.num_frames)
    out = write_amp_json(clip, tmp_path / "out.txt")
    again = read_clip(out)
    _clips_equal(clip, again, atol=1e-5)
    assert again.meta["frame_range"] == [0, clip.num_frames]
    assert _no_temporaries(tmp_path)
    # Plain AMP code sees the standard layout: 61 columns, FrameDuration, MotionWeight.
    doc = json.loads(out.read_text())
    assert doc["FrameDuration"] == pytest.approx(1 / clip.fps)
    assert "MotionWeight" in doc and doc["LoopMode"] == "Wrap"
    frames = np.asarray(doc["Frames"])
    assert frames.shape == (clip.num_frames, 61)
    # Our written derived columns agree with our own FK and differences exactly.
    report = compare_amp_derived(out)
    # (8-decimal values; velocities divide that rounding by dt)
    assert max(r["max_abs"] for r in report.values()) < 1e-5


def test_written_amp_velocities_are_forward_differences(tmp_path: Path) -> None:
    T, fps = 20, 50.0
    t = torch.arange(T, dtype=torch.float64) / fps
    yaw = 0.8 * t  # constant yaw rate 0.8 rad/s
    clip = MotionClip(
        name="line", robot="a1", fps=fps,
        root_pos=torch.stack([1.5 * t, 0.2 * t, torch.full_like(t, 0.3)], -1),
        root_quat=rot.yaw_quaternion(yaw),
        joint_pos=torch.tensor([0.0, 0.9, -1.8] * 4, dtype=torch.float64) + 0.1 * t.unsqueeze(-1),
    )
    doc = json.loads(write_amp_json(clip, tmp_path / "line.txt").read_text())
    f = torch.tensor(doc["Frames"], dtype=torch.float64)
    # base angular velocity: (0, 0, 0.8) in the base frame
    torch.testing.assert_close(f[:, 34:37], torch.tensor([0, 0, 0.8], dtype=torch.float64).expand(T, 3), atol=1e-7, rtol=0)
    # base linear velocity: world (1.5, 0.2, 0) turned into the base frame of the *current* frame
    v_world = torch.tensor([1.5, 0.2, 0.0], dtype=torch.float64).expand(T, 3)
    torch.testing.assert_close(f[:, 31:34], rot.rotate_inverse(clip.root_quat, v_world), atol=1e-7, rtol=0)
    torch.testing.assert_close(f[:, 37:49], torch.full((T, 12), 0.1, dtype=torch.float64), atol=1e-6, rtol=0)


# ---------------------------------------------------------------- binary
def _synthetic_clip(T: int, robot: str = "aliengo") -> MotionClip:
    from quadgen.robots.spec import get_robot

    g = torch.Generator().manual_seed(0)
    t = torch.arange(T, dtype=torch.float64) / 50.0
    return MotionClip(
        name="synthetic", robot=robot, fps=50.0,
        root_pos=torch.stack([t, torch.sin(t), 0.35 + 0.01 * torch.cos(t)], -1),
        root_quat=rot.normalize(rot.yaw_quaternion(0.3 * t) + 0.01 * torch.randn(T, 4, generator=g, dtype=torch.float64)),
        # around the middle of the robot's joint ranges: the readers refuse angles far outside them
        joint_pos=(get_robot(robot).lower + get_robot(robot).upper) / 2
        + 0.3 * torch.randn(T, 12, generator=g, dtype=torch.float64),
        source="generated/by/test", licence="CC0 test data",
        synthetic=torch.arange(T) % 7 == 0,
        meta={"gait": "trot", "frame_range": (3, 3 + T), "nested": {"a": [1, 2]}},
    )


def test_binary_round_trip_is_exact(tmp_path: Path) -> None:
    clip = _synthetic_clip(500)
    path = write_binary(clip, tmp_path / "c.qclip.npz")
    assert path.name == "c.qclip.npz" and path.exists()
    assert _no_temporaries(tmp_path)
    again = read_binary(path)
    # Stored bit for bit; only MotionClip's re-normalisation on construction
    # may move a quaternion component by one ulp.
    _clips_equal(clip, again, atol=0.0, quat_atol=1e-15)
    assert again.meta["gait"] == "trot" and again.meta["nested"] == {"a": [1, 2]}
    assert again.meta["frame_range"] == [3, 503]
    # read_clip tells the format from the content, whatever the name says.
    other = tmp_path / "no_suffix.bin"
    other.write_bytes(path.read_bytes())
    _clips_equal(clip, read_clip(other), atol=0.0, quat_atol=1e-15)


def test_binary_of_a_real_clip(tmp_path: Path, mocap_dir: Path) -> None:
    clip = read_clip(mocap_dir / "motion_imitation_laikago/dog_spin.txt")
    again = read_clip(write_binary(clip, tmp_path / "spin.qclip.npz"))
    _clips_equal(clip, again, atol=0.0, quat_atol=1e-15)
    assert again.meta["mi_header"] == clip.meta["mi_header"]
    assert again.meta["format"] == "binary"


def test_binary_round_trip_of_10k_frames(tmp_path: Path) -> None:
    # the load time (target < 50 ms) is a figure of benchmarks/unit_timings.py, not a test
    clip = _synthetic_clip(10_000)
    again = read_binary(write_binary(clip, tmp_path / "big.qclip.npz"))
    assert again.num_frames == 10_000
    _clips_equal(clip, again, atol=0.0, quat_atol=1e-15)


# ---------------------------------------------------------- limit checks
def test_check_limits_on_real_files(mocap_dir: Path) -> None:
    """Real retargeted files may exceed the URDF limits slightly; the check is opt-in."""
    from quadgen.robots.spec import get_robot

    for path in iter_motion_files(mocap_dir):
        clip = read_clip(path)  # default: no limit check, always reads
        spec = get_robot(clip.robot)
        lower = torch.as_tensor(spec.lower, dtype=torch.float64)
        upper = torch.as_tensor(spec.upper, dtype=torch.float64)
        excess = torch.maximum(lower - clip.joint_pos, clip.joint_pos - upper).clamp_min(0).max()
        if float(excess) > 0:
            with pytest.raises(MotionFormatError, match="outside") as err:
                read_clip(path, check_limits=True)
            assert str(path) in str(err.value)
            read_clip(path, check_limits=True, limit_tolerance=float(excess) + 1e-9)
        else:
            read_clip(path, check_limits=True)


@pytest.mark.parametrize("fmt", ["binary", "amp_json", "motion_imitation"])
def test_read_options_act_alike_in_every_format(tmp_path: Path, fmt: str) -> None:
    """read_clip's keywords (one ReadOptions for every reader) mean the same in each format.

    ``name`` / ``source`` override the file's; without them a binary or AMP clip keeps the name it
    stores and a motion_imitation clip is named after its file; ``check_limits`` refuses a joint
    0.3 rad past the robot's limit unless ``limit_tolerance`` covers the excess.
    """
    from quadgen.robots.spec import get_robot

    spec = get_robot("aliengo")
    lower = torch.as_tensor(spec.lower, dtype=torch.float64)
    upper = torch.as_tensor(spec.upper, dtype=torch.float64)
    joints = ((lower + upper) / 2).repeat(6, 1)
    joints[4, 2] = upper[2] + 0.3
    root_pos = torch.tensor([0.0, 0.0, 0.35], dtype=torch.float64).repeat(6, 1)
    clip = MotionClip(name="stored", robot="aliengo", fps=50.0, root_pos=root_pos,
                      root_quat=torch.tensor([[1.0, 0.0, 0.0, 0.0]], dtype=torch.float64).repeat(6, 1),
                      joint_pos=joints)
    if fmt == "binary":
        path = write_binary(clip, tmp_path / "orig.qclip.npz")
    elif fmt == "amp_json":
        path = write_amp_json(clip, tmp_path / "orig.json")
    else:
        path = tmp_path / "orig.json"
        rows = torch.cat([root_pos, torch.tensor([[0.0, 0.0, 0.0, 1.0]]).repeat(6, 1), joints], 1)
        path.write_text(json.dumps({"FrameDuration": 0.02, "Frames": rows.tolist()}))
    plain = read_clip(path, robot="aliengo")
    assert plain.name == ("orig" if fmt == "motion_imitation" else "stored")
    assert plain.meta["format"] == fmt
    asked = read_clip(path, robot="aliengo", name="asked", source="asked/source")
    assert (asked.name, asked.source, asked.robot) == ("asked", "asked/source", "aliengo")
    with pytest.raises(MotionFormatError, match="outside") as err:
        read_clip(path, robot="aliengo", check_limits=True, limit_tolerance=0.29)
    assert str(path) in str(err.value)
    assert read_clip(path, robot="aliengo", check_limits=True, limit_tolerance=0.31).num_frames == 6


# ----------------------------------------------------------- atomic writes
def test_atomic_path_keeps_previous_file_on_error(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    atomic_write_text(target, "old content\n")
    with pytest.raises(RuntimeError, match="midway"):
        with atomic_path(target) as tmp:
            assert tmp.parent == tmp_path and tmp.name.endswith("out.txt")
            with open(tmp, "w") as fh:
                fh.write("half of the new")
                fh.flush()
                raise RuntimeError("writer failed midway")
    assert target.read_text() == "old content\n"
    assert _no_temporaries(tmp_path)
    with atomic_path(target) as tmp:
        tmp.write_text("new content\n")
    assert target.read_text() == "new content\n"
    assert _no_temporaries(tmp_path)


def test_atomic_path_without_writing_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        with atomic_path(tmp_path / "never.txt"):
            pass
    assert not (tmp_path / "never.txt").exists()


def test_atomic_write_json(tmp_path: Path) -> None:
    target = tmp_path / "sub" / "o.json"
    atomic_write_json(target, {"a": 1, "b": [1.5, "x"]})
    assert json.loads(target.read_text()) == {"a": 1, "b": [1.5, "x"]}
    with pytest.raises(TypeError):
        atomic_write_json(target, {"bad": object()})
    with pytest.raises(ValueError):
        atomic_write_json(target, {"nan": math.nan})
    assert json.loads(target.read_text()) == {"a": 1, "b": [1.5, "x"]}
    assert _no_temporaries(target.parent)


def test_binary_writer_failing_midway_keeps_old_file(tmp_path: Path, monkeypatch) -> None:
    import quadgen.data.formats.binary as binary

    target = tmp_path / "c.qclip.npz"
    write_binary(_synthetic_clip(50), target)
    before = target.read_bytes()

    def broken_savez(fh, **arrays):
        fh.write(b"PK\x03\x04 partial archive")
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(binary.np, "savez", broken_savez)
    with pytest.raises(OSError, match="simulated"):
        write_binary(_synthetic_clip(80), target)
    assert target.read_bytes() == before
    assert _no_temporaries(tmp_path)
    monkeypatch.undo()
    assert read_binary(target).num_frames == 50


def test_amp_writer_failing_midway_keeps_old_file(tmp_path: Path, mocap_dir: Path, monkeypatch) -> None:
    import quadgen.utils.io as qio

    clip = read_clip(mocap_dir / "amp_a1/trot0.txt")
    target = tmp_path / "trot0.txt"
    write_amp_json(clip, target)
    before = target.read_bytes()
    real_fdopen = os.fdopen

    class HalfWriter:
        def __init__(self, fh):
            self.fh = fh

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()
            return False

        def write(self, data):
            self.fh.write(data[: len(data) // 2])
            self.fh.flush()
            raise OSError("killed while writing (simulated)")

    monkeypatch.setattr(qio.os, "fdopen", lambda fd, mode: HalfWriter(real_fdopen(fd, mode)))
    with pytest.raises(OSError, match="simulated"):
        write_amp_json(clip.slice(0, 10), target)
    monkeypatch.undo()
    assert target.read_bytes() == before
    assert _no_temporaries(tmp_path)


def test_atomic_dir(tmp_path: Path) -> None:
    target = tmp_path / "shard"
    with atomic_dir(target) as d:
        (d / "a.txt").write_text("1")
        (d / "sub").mkdir()
        (d / "sub" / "b.txt").write_text("2")
    assert (target / "sub" / "b.txt").read_text() == "2"
    # A failing rewrite leaves the old directory whole.
    with pytest.raises(RuntimeError):
        with atomic_dir(target) as d:
            (d / "a.txt").write_text("new")
            raise RuntimeError("stage crashed")
    assert (target / "a.txt").read_text() == "1" and (target / "sub" / "b.txt").exists()
    # A successful rewrite replaces it entirely (no stale files survive).
    with atomic_dir(target) as d:
        (d / "c.txt").write_text("3")
    # (and it carries the marker that says quadgen wrote it: only such a directory is ever replaced)
    assert sorted(p.name for p in target.iterdir()) == sorted([OUTPUT_MARKER, "c.txt"])
    assert _no_temporaries(tmp_path)
    (tmp_path / "file").write_text("x")
    with pytest.raises(FileExistsError):
        with atomic_dir(tmp_path / "file") as d:
            (d / "x").write_text("y")
    assert (tmp_path / "file").read_text() == "x"
    assert _no_temporaries(tmp_path)
