"""Absurd or hostile input to the readers and to `quadgen generate`: one line and exit 2, never a traceback."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e  # real CLI processes (and the session's tiny generator)
REPO = Path(__file__).resolve().parents[2]


def quadgen(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    env = os.environ | {"PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-m", "quadgen.cli", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


def refused(out: subprocess.CompletedProcess, *needles: str) -> str:
    """Exit 2, one error line naming each needle, no traceback."""
    err = out.stderr.strip()
    assert out.returncode == 2, (out.returncode, out.stdout[-500:], err[-2000:])
    assert "Traceback" not in err, err[-2000:]
    lines = [line for line in err.splitlines() if line.startswith("quadgen: error:")]
    assert len(lines) == 1, err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def amp_clip(tmp_path: Path, frame_duration: float = 1 / 60, joint: float | None = None, root_x: float | None = None,
             frames: int = 8) -> Path:
    rows = []
    for i in range(frames):
        row = [0.01 * i, 0.0, 0.3, 0.0, 0.0, 0.0, 1.0] + [0.0, 0.9, -1.8] * 4 + [0.0] * 42
        if joint is not None and i == 3:
            row[8] = joint  # file leg FL thigh
        if root_x is not None and i == 5:
            row[0] = root_x
        rows.append(row)
    folder = tmp_path / "amp_a1"
    folder.mkdir(exist_ok=True)
    path = folder / f"clip_{len(list(folder.iterdir()))}.txt"
    path.write_text(json.dumps({"LoopMode": "Wrap", "FrameDuration": frame_duration, "EnableCycleOffsetPosition": True,
                                "EnableCycleOffsetRotation": True, "MotionWeight": 1.0, "Frames": rows}))
    return path


@pytest.mark.parametrize("kind, needles", [
    ("frame_duration_1e9", ("FrameDuration", "1000000000")),
    ("joint_1000", ("joint", "1000 rad", "a1")),
    ("joint_1e30", ("joint", "1e+30 rad")),
    ("root_1e30", ("root position x", "1e+30 m")),
])
def test_physically_impossible_clips_are_refused(tmp_path, kind, needles):
    path = {"frame_duration_1e9": lambda: amp_clip(tmp_path, frame_duration=1e9),
            "joint_1000": lambda: amp_clip(tmp_path, joint=1000.0),
            "joint_1e30": lambda: amp_clip(tmp_path, joint=1e30),
            "root_1e30": lambda: amp_clip(tmp_path, root_x=1e30)}[kind]()
    line = refused(quadgen("data", "inspect", str(path), cwd=tmp_path), str(path), *needles)
    assert len(line) < 400


def test_a_plausible_clip_still_reads(tmp_path):
    out = quadgen("data", "inspect", str(amp_clip(tmp_path, joint=1.2)), "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["frames"] == 8


def test_symlink_loop_and_oversized_file_are_one_line(tmp_path):
    (tmp_path / "a.txt").symlink_to(tmp_path / "b.txt")
    (tmp_path / "b.txt").symlink_to(tmp_path / "a.txt")
    refused(quadgen("data", "inspect", str(tmp_path / "a.txt"), cwd=tmp_path), "symbolic link loop")
    big = tmp_path / "amp_a1" / "big.txt"
    big.parent.mkdir()
    with big.open("wb") as fh:  # sparse: 93 MB on paper, nothing on disk; refused before a byte is read
        fh.truncate(93 * 10**6)
    refused(quadgen("data", "inspect", str(big), cwd=tmp_path), "88.7 MiB", "larger than")


def test_raw_dog_keypoint_take_is_inspected(tmp_path, mocap_dir):
    take = mocap_dir / "ai4animation_dog_keypoints" / "dog_trot_joint_pos.txt"
    out = quadgen("data", "inspect", str(take), "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout)
    assert info["frames"] == len(take.read_text().strip().splitlines()) and info["keypoints"] == 27
    other = tmp_path / "notes.txt"
    other.write_text("hello\n")
    refused(quadgen("data", "inspect", str(other), cwd=tmp_path), "AMP JSON", "keypoint")


@pytest.fixture(scope="module")
def generate_base(tiny_generator, mocap_dir):
    gdir, _ = tiny_generator
    clip = mocap_dir / "amp_a1" / "trot0.txt"
    return ["generate", "--generator", str(gdir), "--from", f"{clip}:5", "--to", f"{clip}:30"]


@pytest.mark.parametrize("extra, needles", [
    (["--frames", "0"], ("--frames 0", "[1, 3000]")),
    (["--frames", "-5"], ("--frames -5",)),
    (["--frames", "100000"], ("--frames 100000", "generate.max_frames")),
    (["--style", "moonwalk"], ("--style 'moonwalk'", "trotting")),
    (["--context", "-3"], ("--context -3",)),
    (["--config", "/"], ("--config /", "directory")),
    (["--set", "seed=!!python/name:os.system"], ("--set",)),
])
def test_generate_refuses_bad_arguments(tmp_path, generate_base, extra, needles):
    out = quadgen(*generate_base, "--out", str(tmp_path / "m.json"), *extra, cwd=tmp_path)
    refused(out, *needles)
    assert not (tmp_path / "m.json").exists()


def test_generate_refuses_an_unusable_out(tmp_path, generate_base):
    refused(quadgen(*generate_base, "--out", str(tmp_path), cwd=tmp_path), "--out", "is a directory")
    refused(quadgen(*generate_base, "--out", "/proc/quadgen-test.json", cwd=tmp_path), "--out /proc/quadgen-test.json")


def test_generate_accepts_a_mis_cased_style_and_reports_progress(tmp_path, generate_base):
    out = quadgen(*generate_base, "--out", str(tmp_path / "m.json"), "--style", "Trotting", "--frames", "400",
                  "--set", "generate.progress_every_s=0.01", cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "style trotting" in out.stdout
    lines = [line for line in out.stderr.splitlines() if line.startswith("generate 400 frames:")]
    assert len(lines) >= 2 and "frames/s" in lines[0] and "ETA" in lines[0] and lines[-1].endswith("done"), out.stderr
    assert json.loads((tmp_path / "m.json").read_text())["Frames"].__len__() == 401
