"""A recorded batch of policy episodes, the input of every locomotion metric and figure.

Arrays are numpy, time-major ``(T, N, ...)``: T policy steps of N parallel
episodes sharing one command schedule per episode. ``alive[t, n]`` is False
from the step an episode terminated (fell) onwards; metrics only count alive
steps. Saved as one ``.npz`` (atomically) with the scalar metadata as JSON.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from quadgen.utils.io import atomic_path

ARRAY_FIELDS = (
    "time", "command", "base_pos_w", "base_quat_w", "base_lin_vel_b", "base_ang_vel_b",
    "joint_pos", "joint_vel", "joint_torque", "joint_target", "foot_contact", "alive",
)


@dataclass
class Rollout:
    time: np.ndarray  # (T,) seconds since the episode start
    command: np.ndarray  # (T, N, 3) commanded vx, vy (m/s, heading frame), yaw rate (rad/s)
    base_pos_w: np.ndarray  # (T, N, 3)
    base_quat_w: np.ndarray  # (T, N, 4) w, x, y, z
    base_lin_vel_b: np.ndarray  # (T, N, 3)
    base_ang_vel_b: np.ndarray  # (T, N, 3)
    joint_pos: np.ndarray  # (T, N, 12)
    joint_vel: np.ndarray  # (T, N, 12)
    joint_torque: np.ndarray  # (T, N, 12) mean applied torque over the policy step
    joint_target: np.ndarray  # (T, N, 12) PD targets the policy asked for
    foot_contact: np.ndarray  # (T, N, 4) bool, FR, FL, RR, RL
    alive: np.ndarray  # (T, N) bool
    meta: dict[str, Any] = field(default_factory=dict)  # simulator, robot, gait, policy_dt, seed, ...

    @property
    def num_steps(self) -> int:
        return int(self.time.shape[0])

    @property
    def num_episodes(self) -> int:
        return int(self.alive.shape[1])

    @property
    def policy_dt(self) -> float:
        return float(self.meta.get("policy_dt", self.time[1] - self.time[0] if self.num_steps > 1 else 0.02))

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        arrays = {name: np.asarray(getattr(self, name)) for name in ARRAY_FIELDS}
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, meta=np.array(json.dumps(self.meta, sort_keys=True)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Rollout":
        path = Path(path)
        with np.load(path, allow_pickle=False) as z:
            missing = [n for n in ARRAY_FIELDS if n not in z.files]
            if missing:
                raise ValueError(f"{path}: not a quadgen rollout, missing arrays {missing}")
            arrays = {n: z[n] for n in ARRAY_FIELDS}
            meta = json.loads(str(z["meta"])) if "meta" in z.files else {}
        return cls(meta=meta, **arrays)

    def episode(self, n: int) -> "Rollout":
        """Episode ``n`` alone (N = 1)."""
        sub = {f.name: getattr(self, f.name)[:, n:n + 1] for f in fields(self) if f.name not in ("time", "meta")}
        return Rollout(time=self.time, meta=dict(self.meta), **sub)
