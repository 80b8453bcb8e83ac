"""Every malformed input fails with a MotionFormatError that names the file and the problem."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from quadgen.data.formats import MotionFormatError, read_binary, read_clip, write_binary
from quadgen.data.formats.amp_json import read_amp_json
from quadgen.data.formats.motion_imitation import read_motion_imitation

HEADER = '{\n"LoopMode": "Wrap",\n"FrameDuration": 0.02,\n"MotionWeight": 1,\n"Frames":\n[\n'


def _mi_frame(i: int) -> list[float]:
    # motion_imitation Laikago frame: quaternion (x, y, z, w) with the URDF base rotation baked in.
    return [0.01 * i, 0.0, 0.42, 0.5, 0.5, 0.5, 0.5] + [0.0, 0.6, -1.2] * 4


def _amp_frame(i: int) -> list[float]:
    return [0.01 * i, 0.0, 0.3, 0.0, 0.0, 0.0, 1.0] + [0.0, 0.9, -1.8] * 4 + [0.0] * 42


def _write(tmp_path: Path, rows: list[str] | list[list], name: str = "clip.txt", folder: str = "amp_a1") -> Path:
    d = tmp_path / folder
    d.mkdir(exist_ok=True)
    p = d / name
    lines = [r if isinstance(r, str) else json.dumps(r) for r in rows]
    p.write_text(HEADER + ",\n".join("  " + line for line in lines) + "\n]\n}\n")
    return p


def _fails(path: Path, *fragments: str, reader=read_clip, **kwargs) -> str:
    with pytest.raises(MotionFormatError) as err:
        reader(path, **kwargs)
    message = str(err.value)
    assert str(path) in message, message
    for fragment in fragments:
        assert fragment in message, message
    return message


def test_valid_synthetic_files_read(tmp_path: Path) -> None:
    amp = read_clip(_write(tmp_path, [_amp_frame(i) for i in range(5)]))
    assert amp.num_frames == 5 and amp.robot == "a1" and amp.fps == pytest.approx(50.0)
    mi = read_clip(_write(tmp_path, [_mi_frame(i) for i in range(5)], folder="motion_imitation_laikago"))
    assert mi.robot == "laikago"
    np.testing.assert_allclose(mi.root_quat.numpy(), [[1.0, 0, 0, 0]] * 5, atol=1e-12)


def test_empty_file(tmp_path: Path) -> None:
    p = tmp_path / "amp_a1" / "empty.txt"
    p.parent.mkdir()
    p.write_text("")
    _fails(p, "file is empty")
    p.write_text("  \n\t\n")
    _fails(p, "file is empty")


def test_truncated_json(tmp_path: Path, mocap_dir: Path) -> None:
    text = (mocap_dir / "amp_a1/trot0.txt").read_text()
    p = tmp_path / "amp_a1" / "trunc.txt"
    p.parent.mkdir()
    p.write_text(text[: len(text) // 2])
    _fails(p, "truncated or malformed JSON", "line", "column")
    p.write_text('{"FrameDuration": 0.02, "Frames": [[1, 2,, 3]]}')
    _fails(p, "truncated or malformed JSON", "line 1")


def test_missing_and_invalid_fields(tmp_path: Path) -> None:
    p = tmp_path / "amp_a1" / "fields.txt"
    p.parent.mkdir()
    p.write_text(json.dumps({"FrameDuration": 0.02}))
    _fails(p, "'Frames' is missing")
    p.write_text(json.dumps({"Frames": [_amp_frame(0)]}))
    _fails(p, "'FrameDuration' is missing")
    for bad in (-0.02, 0, "fast", True, None):
        p.write_text(json.dumps({"FrameDuration": bad, "Frames": [_amp_frame(0)]}))
        _fails(p, "'FrameDuration' must be a positive number")
    p.write_text(json.dumps({"FrameDuration": 0.02, "Frames": []}))
    _fails(p, "'Frames' is empty")
    p.write_text(json.dumps({"FrameDuration": 0.02, "Frames": {"0": _amp_frame(0)}}))
    _fails(p, "'Frames' is a JSON dict")
    p.write_text(json.dumps([_amp_frame(0)]))
    _fails(p, "top level is a JSON list")
    p.write_text(json.dumps({"FrameDuration": 0.02, "Frames": [_amp_frame(0), 3.0]}))
    _fails(p, "frame 1 is a float")


def test_wrong_number_of_columns(tmp_path: Path) -> None:
    p = _write(tmp_path, [_amp_frame(i)[:60] for i in range(4)])
    _fails(p, "unknown motion format", "frame 0 has 60 values", "61 (AMP JSON)", "19 (motion_imitation JSON)")
    _fails(p, "every frame has 60 values, expected 61", reader=read_amp_json)
    p = _write(tmp_path, [_amp_frame(i) for i in range(4)], name="amp_as_mi.txt")
    _fails(p, "every frame has 61 values, expected 19", reader=read_motion_imitation)


def test_ragged_rows(tmp_path: Path) -> None:
    rows = [_amp_frame(i) for i in range(8)]
    rows[5] = rows[5][:59]
    _fails(_write(tmp_path, rows), "frame 5 has 59 values, expected 61", "ragged")
    rows = [_mi_frame(i) for i in range(8)]
    rows[2] = rows[2] + [0.0]
    _fails(_write(tmp_path, rows, name="mi.txt"), "frame 2 has 20 values, expected 19", "ragged")


@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_values(tmp_path: Path, token: str) -> None:
    rows = [json.dumps(_amp_frame(i)) for i in range(6)]
    values = rows[3][1:-1].split(", ")
    values[10] = token
    rows[3] = "[" + ", ".join(values) + "]"
    parsed = {"NaN": "nan", "Infinity": "inf", "-Infinity": "-inf"}[token]
    # the value as read and how many such values the file holds
    _fails(_write(tmp_path, rows), "frame 3, column 10", f"is {parsed} (", "non-finite", "1 in all")


def test_null_and_string_values(tmp_path: Path) -> None:
    rows = [_amp_frame(i) for i in range(4)]
    rows[2][5] = None
    _fails(_write(tmp_path, rows), "frame 2, column 5", "null")
    rows = [_amp_frame(i) for i in range(4)]
    rows[1][0] = "0.5"
    _fails(_write(tmp_path, rows, name="s.txt"), "frame 1, column 0", "'0.5'", "expected a number")
    rows = [_amp_frame(i) for i in range(4)]
    rows[1][8] = [1.0]
    _fails(_write(tmp_path, rows, name="l.txt"), "frame 1, column 8", "expected a number")
    rows = [[[v] for v in _amp_frame(i)] for i in range(3)]  # every value wrapped in a list
    _fails(_write(tmp_path, rows, name="n.txt"), "frame 0, column 0", "is a list")


def test_non_unit_quaternion(tmp_path: Path) -> None:
    rows = [_amp_frame(i) for i in range(5)]
    rows[2][3:7] = [0.0, 0.0, 0.0, 0.9]
    _fails(_write(tmp_path, rows), "frame 2", "quaternion", "norm 0.90000")
    rows = [_mi_frame(i) for i in range(5)]
    rows[4][3:7] = [0.0, 0.0, 0.0, 0.0]
    _fails(_write(tmp_path, rows, name="mi.txt", folder="motion_imitation_laikago"), "frame 4", "quaternion")
    # Rounded files: off by less than the tolerance is accepted and normalised.
    rows = [_amp_frame(i) for i in range(5)]
    rows[1][3:7] = [0.0, 0.0, 0.0, 1.004]
    clip = read_clip(_write(tmp_path, rows, name="ok.txt"))
    np.testing.assert_allclose(clip.root_quat.norm(dim=-1).numpy(), 1.0, atol=1e-12)


def test_not_text(tmp_path: Path) -> None:
    p = tmp_path / "amp_a1" / "garbage.txt"
    p.parent.mkdir()
    p.write_bytes(b"\xff\xfe\x00\x01binary junk")
    _fails(p, "not UTF-8")
    _fails(tmp_path / "amp_a1" / "missing.txt", "does not exist")
    _fails(tmp_path / "amp_a1", "is a directory")


def test_unknown_format_argument(tmp_path: Path) -> None:
    p = _write(tmp_path, [_amp_frame(i) for i in range(3)])
    _fails(p, "unknown format 'bvh'", format="bvh")


def test_robot_cannot_be_told(tmp_path: Path) -> None:
    p = _write(tmp_path, [_amp_frame(i) for i in range(3)], folder="elsewhere")
    _fails(p, "cannot tell which robot", "robot=")
    assert read_clip(p, robot="aliengo").robot == "aliengo"


def test_unknown_robot_name(tmp_path: Path) -> None:
    p = _write(tmp_path, [_amp_frame(i) for i in range(3)])
    _fails(p, "unknown robot 'spot'", robot="spot")


def test_joint_limits_opt_in(tmp_path: Path) -> None:
    rows = [_amp_frame(i) for i in range(6)]
    rows[4][7 + 3 + 2] = -0.5  # file leg 1 (FR) calf -> canonical joint 2, 0.42 rad beyond the A1's -0.916
    p = _write(tmp_path, rows)
    assert read_clip(p).num_frames == 6  # the default reads (within the plausibility margin)
    msg = _fails(p, "joint 2 at frame 4", "outside", check_limits=True)
    assert "a1" in msg


def test_bad_binary_files(tmp_path: Path) -> None:
    from quadgen.data.clip import MotionClip
    import torch

    clip = MotionClip(
        name="b", robot="aliengo", fps=50.0,
        root_pos=torch.zeros(10, 3), root_quat=torch.tensor([[1.0, 0, 0, 0]]).repeat(10, 1),
        joint_pos=torch.zeros(10, 12),
    )
    good = write_binary(clip, tmp_path / "b.qclip.npz")
    data = good.read_bytes()
    trunc = tmp_path / "trunc.qclip.npz"
    trunc.write_bytes(data[: len(data) // 2])
    _fails(trunc, "truncated or corrupt")
    _fails(trunc, "truncated or corrupt", reader=read_binary)
    junk = tmp_path / "junk.qclip.npz"
    junk.write_bytes(b"definitely not a zip")
    _fails(junk, "truncated or corrupt", format="binary")
    _fails(junk, "not a motion file quadgen reads", ".qclip.npz")  # not a zip, not JSON: the formats it takes are named
    _fails(good, "robot 'aliengo'", "robot='a1'", robot="a1")
    npy = tmp_path / "single.npy"
    np.save(npy, np.zeros(3))
    _fails(npy, "single .npy array", format="binary")
    # An archive with the arrays but foreign metadata.
    other = tmp_path / "other.qclip.npz"
    with open(other, "wb") as fh:
        np.savez(fh, root_pos=np.zeros((2, 3)), root_quat=np.zeros((2, 4)), joint_pos=np.zeros((2, 12)),
                 synthetic=np.zeros(2, bool), metadata=np.frombuffer(b'{"format": "x"}', dtype=np.uint8))
    _fails(other, "not a quadgen.qclip archive")
    with open(other, "wb") as fh:
        np.savez(fh, root_pos=np.zeros((2, 3)))
    _fails(other, "lacks the entries")
    # A newer version than this code knows is refused, not misread.
    meta = json.dumps({"format": "quadgen.qclip", "version": 99, "name": "n", "robot": "aliengo", "fps": 50.0})
    with open(other, "wb") as fh:
        np.savez(fh, root_pos=np.zeros((2, 3)), root_quat=np.zeros((2, 4)), joint_pos=np.zeros((2, 12)),
                 synthetic=np.zeros(2, bool), metadata=np.frombuffer(meta.encode(), dtype=np.uint8))
    _fails(other, "version 99")
    # Arrays whose content the clip rejects: the clip's own check, with the file named.
    meta = json.dumps({"format": "quadgen.qclip", "version": 1, "name": "n", "robot": "aliengo", "fps": 50.0})
    with open(other, "wb") as fh:
        np.savez(fh, root_pos=np.zeros((2, 3)), root_quat=np.zeros((2, 4)), joint_pos=np.zeros((2, 12)),
                 synthetic=np.zeros(2, bool), metadata=np.frombuffer(meta.encode(), dtype=np.uint8))
    _fails(other, "quaternion")
