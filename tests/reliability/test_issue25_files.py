"""Issue 25, files: `--out` never deletes a user's files; FIFOs, devices and zip bombs are refused before
reading; unwritable run roots, bad profile files, huge seeds, a data folder that is not one and argparse
errors are one line and exit 2. Real CLI processes on real files."""

import json
import os
import sqlite3
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.e2e  # real CLI processes
REPO = Path(__file__).resolve().parents[2]
TAKES = "[trot, pace]"


def quadgen(*args: str, cwd: Path, timeout: float = 300, env: dict | None = None) -> subprocess.CompletedProcess:
    env = (env or os.environ) | {"PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-m", "quadgen.cli", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


def refused(out: subprocess.CompletedProcess, *needles: str) -> str:
    """Exit 2, exactly one stderr line, `quadgen: error: ...` naming each needle, no traceback or usage block."""
    err = out.stderr.strip()
    assert out.returncode == 2, (out.returncode, out.stdout[-500:], err[-3000:])
    assert "Traceback" not in err and "usage:" not in err, err[-3000:]
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("quadgen: error:"), err[-3000:]
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def prep_args(root: Path) -> list[str]:
    return ["--profile", "smoke", "--set", f"paths.run_root={root}", "--set", f"data.takes={TAKES}"]


# ------------------------------------------------------------------ item 1: --out keeps what it did not write
def test_atomic_dir_replaces_only_its_own_output(tmp_path):
    from quadgen.utils.io import atomic_dir
    from quadgen.utils.safe_files import OUTPUT_MARKER, UnsafePathError

    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "keep.txt").write_text("x")
    with pytest.raises(UnsafePathError, match="did not write"):
        with atomic_dir(mine) as tmp:
            (tmp / "a.txt").write_text("new")
    assert (mine / "keep.txt").read_text() == "x" and sorted(p.name for p in mine.iterdir()) == ["keep.txt"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp-")], "temporary left behind"

    ours = tmp_path / "ours"
    for text in ("first", "second"):  # a new directory, then our own output replaced
        with atomic_dir(ours) as tmp:
            (tmp / "a.txt").write_text(text)
        assert (ours / "a.txt").read_text() == text and (ours / OUTPUT_MARKER).is_file()
    empty = tmp_path / "empty"
    empty.mkdir()
    with atomic_dir(empty) as tmp:
        (tmp / "a.txt").write_text("into an empty directory")
    assert (empty / "a.txt").exists()


def test_data_prep_out_onto_a_users_directory_keeps_their_files(tmp_path, mocap_dir):
    env = os.environ | {"QUADGEN_DATA_DIR": str(mocap_dir)}
    root = tmp_path / "runs"
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "keep.txt").write_text("x\n")
    out = quadgen("data", "prep", *prep_args(root), "--out", str(mine), cwd=tmp_path, env=env)
    refused(out, str(mine), "did not write")
    assert sorted(p.name for p in mine.iterdir()) == ["keep.txt"] and (mine / "keep.txt").read_text() == "x\n"
    assert not (root / "smoke" / "dataset").exists(), "the dataset was built before --out was refused"

    new = tmp_path / "new"
    for _ in range(2):  # a fresh directory, then the same one again: quadgen's own output is replaced
        ok = quadgen("data", "prep", *prep_args(root), "--out", str(new), cwd=tmp_path, env=env)
        assert ok.returncode == 0, ok.stderr[-3000:]
        assert (new / "manifest.json").is_file() and (new / ".quadgen-output").is_file()


def test_generate_dataset_out_onto_a_users_directory_keeps_their_files(tmp_path, tiny_generator, a1_dataset):
    gdir, _ = tiny_generator
    ddir = tmp_path / "dataset-stage"  # laid out as a data-prep stage: <stage>/dataset/
    a1_dataset.save(ddir / "dataset")
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "keep.txt").write_text("x\n")
    base = ["generate", "--generator", str(gdir), "dataset", "--per-gait", "1", "--dataset", str(ddir)]
    refused(quadgen(*base, "--out", str(mine), cwd=tmp_path), str(mine), "did not write")
    assert sorted(p.name for p in mine.iterdir()) == ["keep.txt"]
    ok = quadgen(*base, "--out", str(tmp_path / "generated"), cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr[-3000:]
    again = quadgen(*base, "--out", str(tmp_path / "generated"), cwd=tmp_path)  # our own output: replaced
    assert again.returncode == 0, again.stderr[-3000:]


# ------------------------------------------------------------------ items 2-4: FIFOs, devices, zip bombs
def test_fifos_are_refused_without_hanging(tmp_path, mocap_dir):
    fifo = tmp_path / "f.json"
    os.mkfifo(fifo)
    refused(quadgen("data", "inspect", str(fifo), cwd=tmp_path, timeout=60), "f.json", "FIFO")
    refused(quadgen("config", "show", "--config", str(fifo), cwd=tmp_path, timeout=60), "f.json", "FIFO")
    clip = mocap_dir / "amp_a1" / "trot0.txt"
    out = quadgen("generate", "--generator", str(tmp_path / "none"), "--from", f"{fifo}:3", "--to", f"{clip}:5",
                  "--out", str(tmp_path / "m.json"), cwd=tmp_path, timeout=60)
    assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr[-2000:]


def test_a_device_is_refused_before_reading(tmp_path):
    refused(quadgen("data", "inspect", "/dev/zero", cwd=tmp_path, timeout=60), "/dev/zero", "device")


def _bomb(path: Path, uncompressed: int) -> Path:
    """A .qclip.npz whose root_pos unpacks to ``uncompressed`` bytes of zeros (a few hundred kB on disk)."""
    header = {"descr": "<f4", "fortran_order": False, "shape": (uncompressed // 12, 3)}
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        with zf.open("root_pos.npy", "w", force_zip64=True) as fh:
            np.lib.format.write_array_header_1_0(fh, header)
            chunk = bytes(1 << 20)
            for _ in range(uncompressed // len(chunk)):
                fh.write(chunk)
        zf.writestr("metadata.npy", b"")
    return path


def test_a_zip_bomb_is_refused_by_its_uncompressed_size(tmp_path):
    bomb = _bomb(tmp_path / "bomb.qclip.npz", 256 * 2**20)
    assert bomb.stat().st_size < 2 * 2**20
    line = refused(quadgen("data", "inspect", str(bomb), cwd=tmp_path, timeout=120), "bomb.qclip.npz",
                   "unpacks to 256.0 MiB", "before decompressing")
    assert len(line) < 400


def test_an_npy_header_claiming_more_than_it_holds_is_refused(tmp_path, mocap_dir):
    from quadgen.data.formats import MotionFormatError, read_binary, read_clip, write_binary

    good = write_binary(read_clip(mocap_dir / "amp_a1" / "trot0.txt"), tmp_path / "good.qclip.npz")
    path = tmp_path / "liar.qclip.npz"  # a real clip whose root_pos header claims 24 TB in a few bytes
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(path, "w") as zf:
        for member in src.infolist():
            if member.filename != "root_pos.npy":
                zf.writestr(member, src.read(member))
        with zf.open("root_pos.npy", "w") as fh:
            np.lib.format.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False, "shape": (10**12, 3)})
    with pytest.raises(MotionFormatError, match="claims"):
        read_binary(path)


# ------------------------------------------------------------------ items 7-10, 13: one line, exit 2
def test_an_unwritable_run_root_is_one_line(tmp_path, mocap_dir):
    env = os.environ | {"QUADGEN_DATA_DIR": str(mocap_dir)}
    # EPERM: sysfs refuses new entries even to root
    refused(quadgen("run", "data_prep", "--set", "paths.run_root=/sys/quadgen-test-runs", cwd=tmp_path, env=env,
                    timeout=120), "/sys/quadgen-test-runs", "run root")
    if os.geteuid() != 0:  # EACCES: a read-only directory (root writes it anyway)
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o555)
        refused(quadgen("run", "data_prep", "--set", f"paths.run_root={locked / 'runs'}", cwd=tmp_path, env=env,
                        timeout=120), "run root")


def test_bad_profile_files_are_one_line(tmp_path):
    latin1 = tmp_path / "latin1.yaml"
    latin1.write_bytes("profile: smoke\n# caf\xe9\n".encode("latin-1"))
    refused(quadgen("config", "show", "--config", str(latin1), cwd=tmp_path), "latin1.yaml", "not UTF-8")
    broken = tmp_path / "broken.yaml"
    broken.write_text("amp:\n  gaits: [trotting,\nseed: 1\n")
    refused(quadgen("config", "show", "--config", str(broken), cwd=tmp_path), "broken.yaml", "not valid YAML",
            "line")
    tabs = tmp_path / "tabs.yaml"
    tabs.write_text("amp:\n\tnum_envs: 4\n")
    refused(quadgen("config", "show", "--config", str(tabs), cwd=tmp_path), "tabs.yaml", "line 2")


def test_huge_seeds_are_refused(tmp_path):
    huge = "99999999999999999999999"
    refused(quadgen("generate", "--seed", huge, cwd=tmp_path), "--seed", huge)
    refused(quadgen("config", "show", "--set", f"seed={huge}", cwd=tmp_path), "--set seed", "less than or equal")
    refused(quadgen("config", "show", "--set", "amp.seeds=[0, -1]", cwd=tmp_path), "amp.seeds")
    assert quadgen("config", "show", "--set", "seed=12345", cwd=tmp_path).returncode == 0


def test_a_data_dir_that_is_not_a_data_folder_is_refused_before_any_work(tmp_path):
    root = tmp_path / "runs"
    empty = tmp_path / "not-data"
    empty.mkdir()
    (empty / "notes.txt").write_text("hello\n")
    for data_dir, problem in ((empty, "not a motion data folder"), (tmp_path / "missing", "does not exist")):
        out = quadgen("run", "data_prep", "--set", f"paths.run_root={root}", "--set", f"paths.data_dir={data_dir}",
                      cwd=tmp_path, timeout=300)
        refused(out, str(data_dir), problem, "paths.data_dir")
    if (root / "mlflow.db").exists():
        with sqlite3.connect(root / "mlflow.db") as db:
            assert db.execute("SELECT count(*) FROM runs").fetchone()[0] == 0, "a run was left in mlflow.db"


def test_argparse_errors_are_one_line(tmp_path):
    refused(quadgen("run", "nope", cwd=tmp_path), "invalid choice", "'nope'")
    refused(quadgen("run", "paper", "--bogus", cwd=tmp_path), "--bogus")
    refused(quadgen("generate", "--frames", "many", cwd=tmp_path), "--frames", "many")
    refused(quadgen(cwd=tmp_path), "command")


# ------------------------------------------------------------------ item 14: negative frames, documented
def test_negative_frames_are_documented(tmp_path):
    out = quadgen("generate", "--help", cwd=tmp_path)
    assert out.returncode == 0
    assert "negative FRAME counts from the end" in " ".join(out.stdout.split())
    assert "`trot0.txt:-5` the fifth from the end" in " ".join((REPO / "README.md").read_text().split())


def test_clip_sources_in_inspect_are_json(tmp_path, mocap_dir):
    """`data inspect --json` of a take outside the data folder names the file itself (item 17)."""
    folder = tmp_path / "arclab_aliengo"
    folder.mkdir()
    take = folder / "dog_trot_joint_pos.txt"
    take.write_bytes((mocap_dir / "ai4animation_dog_keypoints" / "dog_trot_joint_pos.txt").read_bytes())
    out = quadgen("data", "inspect", str(take), "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    assert json.loads(out.stdout)["source"] == str(take)
