"""Speed targets that used to be unit-test asserts, printed as figures instead.

    python benchmarks/unit_timings.py

A shared 2-core runner makes absolute times flaky as pass/fail tests; here
each figure is printed beside its target (best of several runs, one torch
thread) and the script exits 0 whatever it measures:

* binary clip load, 10k frames: target < 50 ms (``read_binary``)
* batched resampling, 200k query times on a 2000-frame clip: target < 1 s
  (``resample_times``; a frame-by-frame Python loop takes tens of seconds)
* batched FK at batch 4096 vs one pose at a time: target >= 5x cheaper per pose
* the paper flow's cached rerun is faster than the cold run: see
  ``benchmarks/paper_flow.py``, which times both (no longer asserted in tests/flows/test_paper_flow.py)
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import torch

from quadgen.data.clip import MotionClip
from quadgen.data.formats import read_binary, write_binary
from quadgen.data.resample import resample_times
from quadgen.robots.spec import get_kinematics, get_robot
from quadgen.utils import rotations as rot


def _clip(frames: int, fps: float) -> MotionClip:
    g = torch.Generator().manual_seed(0)
    t = torch.arange(frames, dtype=torch.float64) / fps
    return MotionClip(
        name="benchmark", robot="aliengo", fps=fps,
        root_pos=torch.stack([t, torch.sin(t), 0.35 + 0.01 * torch.cos(t)], -1),
        root_quat=rot.normalize(rot.yaw_quaternion(0.3 * t) + 0.01 * torch.randn(frames, 4, generator=g,
                                                                                dtype=torch.float64)),
        joint_pos=0.3 * torch.randn(frames, 12, generator=g, dtype=torch.float64),
        source="benchmarks/unit_timings.py", licence="CC0 benchmark data",
    )


def _best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        path = write_binary(_clip(10_000, 50.0), Path(tmp) / "big.qclip.npz")
        read_binary(path)  # page cache and imports
        t = _best(lambda: read_binary(path), 10)
        print(f"binary load, 10k frames: {t * 1e3:.2f} ms (best of 10; target < 50 ms)")

    clip = _clip(2000, 50.0)
    times = torch.rand(200_000, dtype=torch.float64, generator=torch.Generator().manual_seed(1)) * clip.duration
    resample_times(clip, times[:10])
    t = _best(lambda: resample_times(clip, times), 3)
    print(f"resample_times, 200k times: {t:.3f} s (best of 3; target < 1 s)")

    kin, spec = get_kinematics("aliengo"), get_robot("aliengo")
    g = torch.Generator().manual_seed(5)
    n = 4096
    p = torch.randn(n, 3, generator=g)
    r = rot.normalize(torch.randn(n, 4, generator=g))
    lo, hi = spec.lower.float(), spec.upper.float()
    q = lo + (hi - lo) * torch.rand(n, 12, generator=g)
    kin.forward(p, r, q)
    batched = _best(lambda: kin.forward(p, r, q), 5) / n
    looped = _best(lambda: [kin.forward(p[i], r[i], q[i]) for i in range(32)], 3) / 32
    print(f"FK per pose: batched {batched * 1e6:.2f} us, one at a time {looped * 1e6:.1f} us, "
          f"ratio {looped / batched:.0f}x (target >= 5x)")


if __name__ == "__main__":
    main()
