"""The one motion-clip type every stage of quadgen exchanges.

A :class:`MotionClip` holds only the primary state of a robot motion:

* ``root_pos``   (T, 3) world position of the trunk link frame, metres, z up;
* ``root_quat``  (T, 4) world orientation of the trunk, **(w, x, y, z)**;
* ``joint_pos``  (T, 12) joint angles in the canonical order of
  :mod:`quadgen.robots` (legs FR, FL, RR, RL, each hip, thigh, calf), radians.

Everything else (velocities, foot positions, contacts) is derived from those
by batched tensor code, so it can never disagree with the state. Tensors are
float64 on the CPU; models cast to float32 where they need to.

Source file and licence travel with the clip so that every derived dataset
can say where its frames came from.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import torch
from torch import Tensor

from quadgen.errors import QuadgenError
from quadgen.robots.spec import get_kinematics, get_robot
from quadgen.utils import rotations as rot

NUM_JOINTS = 12
NUM_FEET = 4


class ClipError(QuadgenError, ValueError):
    """A clip's content is invalid. The message names the clip's source and the problem."""


@dataclass(eq=False)
class MotionClip:
    name: str
    robot: str
    fps: float
    root_pos: Tensor
    root_quat: Tensor
    joint_pos: Tensor
    source: str = ""
    licence: str = ""
    synthetic: Tensor | None = None  # (T,) bool, True for frames made by augmentation
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.root_pos = torch.as_tensor(self.root_pos, dtype=torch.float64)
        self.root_quat = torch.as_tensor(self.root_quat, dtype=torch.float64)
        self.joint_pos = torch.as_tensor(self.joint_pos, dtype=torch.float64)
        if self.synthetic is None:
            self.synthetic = torch.zeros(self.root_pos.shape[0], dtype=torch.bool)
        else:
            self.synthetic = torch.as_tensor(self.synthetic, dtype=torch.bool)
        self.check()

    # ------------------------------------------------------------------ checks
    def _where(self) -> str:
        return self.source or self.name

    def check(self, quat_tolerance: float = 1e-3) -> None:
        """Raise :class:`ClipError` naming the source and the field at fault."""
        T = self.root_pos.shape[0]
        expected = {
            "root_pos": (T, 3),
            "root_quat": (T, 4),
            "joint_pos": (T, NUM_JOINTS),
            "synthetic": (T,),
        }
        for name, shape in expected.items():
            value = getattr(self, name)
            if tuple(value.shape) != shape:
                raise ClipError(f"{self._where()}: field '{name}' has shape {tuple(value.shape)}, expected {shape}")
        if T == 0:
            raise ClipError(f"{self._where()}: clip has no frames")
        if not (self.fps > 0):
            raise ClipError(f"{self._where()}: fps must be positive, got {self.fps}")
        for name in ("root_pos", "root_quat", "joint_pos"):
            value = getattr(self, name)
            bad = ~torch.isfinite(value)
            if bad.any():
                frame = int(bad.any(dim=-1).nonzero()[0])
                raise ClipError(f"{self._where()}: field '{name}' has a non-finite value at frame {frame}")
        norm_err = (self.root_quat.norm(dim=-1) - 1.0).abs()
        if (norm_err > quat_tolerance).any():
            frame = int(norm_err.argmax())
            raise ClipError(
                f"{self._where()}: root quaternion at frame {frame} is not unit "
                f"(norm {float(self.root_quat[frame].norm()):.4f})"
            )
        self.root_quat = rot.make_continuous(rot.normalize(self.root_quat), dim=0)

    def check_joint_limits(self, lower: Tensor, upper: Tensor, tolerance: float = 1e-6) -> None:
        below = self.joint_pos < lower - tolerance
        above = self.joint_pos > upper + tolerance
        bad = below | above
        if bad.any():
            frame, joint = (int(i) for i in bad.nonzero()[0])
            value = float(self.joint_pos[frame, joint])
            raise ClipError(
                f"{self._where()}: joint {joint} at frame {frame} is {value:.4f} rad, outside "
                f"[{float(lower[joint]):.4f}, {float(upper[joint]):.4f}] ({int(bad.sum())} values outside the limits)"
            )

    # -------------------------------------------------------------- basic info
    @property
    def num_frames(self) -> int:
        return int(self.root_pos.shape[0])

    @property
    def dt(self) -> float:
        return 1.0 / self.fps

    @property
    def duration(self) -> float:
        return (self.num_frames - 1) / self.fps

    def replace(self, **changes: Any) -> "MotionClip":
        return dataclasses.replace(self, **changes)

    def slice(self, start: int, stop: int, name: str | None = None) -> "MotionClip":
        meta = dict(self.meta)
        meta["frame_range"] = (meta.get("frame_range", (0, self.num_frames))[0] + start,
                               meta.get("frame_range", (0, self.num_frames))[0] + stop)
        return MotionClip(
            name=name or f"{self.name}[{start}:{stop}]",
            robot=self.robot,
            fps=self.fps,
            root_pos=self.root_pos[start:stop],
            root_quat=self.root_quat[start:stop],
            joint_pos=self.joint_pos[start:stop],
            source=self.source,
            licence=self.licence,
            synthetic=self.synthetic[start:stop],
            meta=meta,
        )

    # ---------------------------------------------------------- derived state
    @cached_property
    def joint_vel(self) -> Tensor:
        """(T, 12) rad/s by central differences (one-sided at the ends)."""
        return _time_derivative(self.joint_pos, self.dt)

    @cached_property
    def root_lin_vel_world(self) -> Tensor:
        return _time_derivative(self.root_pos, self.dt)

    @cached_property
    def base_lin_vel(self) -> Tensor:
        """(T, 3) trunk linear velocity in the trunk frame."""
        return rot.rotate_inverse(self.root_quat, self.root_lin_vel_world)

    @cached_property
    def base_ang_vel(self) -> Tensor:
        """(T, 3) trunk angular velocity in the trunk frame."""
        return rot.angular_velocity(self.root_quat, self.dt, frame="body")

    @cached_property
    def projected_gravity(self) -> Tensor:
        g = torch.tensor([0.0, 0.0, -1.0], dtype=torch.float64).expand(self.num_frames, 3)
        return rot.rotate_inverse(self.root_quat, g)

    @cached_property
    def _kinematics(self):
        return get_kinematics(self.robot)

    @cached_property
    def foot_pos_world(self) -> Tensor:
        """(T, 4, 3) toe positions in the world, from forward kinematics."""
        return self._kinematics.forward(self.root_pos, self.root_quat, self.joint_pos).foot_pos

    @cached_property
    def foot_pos_base(self) -> Tensor:
        """(T, 4, 3) toe positions in the trunk frame (relative to the trunk origin)."""
        rel = self.foot_pos_world - self.root_pos.unsqueeze(1)
        return rot.rotate_inverse(self.root_quat.unsqueeze(1).expand(-1, NUM_FEET, -1), rel)

    @cached_property
    def foot_vel_world(self) -> Tensor:
        return _time_derivative(self.foot_pos_world, self.dt)

    @cached_property
    def foot_height(self) -> Tensor:
        """(T, 4) height of the toe sphere's lowest point above the ground plane z=0."""
        return self.foot_pos_world[..., 2] - get_robot(self.robot).foot_radius

    def foot_contact(self, height_threshold: float = 0.03, speed_threshold: float = 0.6) -> Tensor:
        """(T, 4) bool: toe near the ground and not moving fast horizontally.

        Both conditions are needed: a swing foot passes low at its start and end,
        and a stance foot of noisy mocap jitters a few centimetres.
        """
        speed = self.foot_vel_world[..., :2].norm(dim=-1)
        return (self.foot_height < height_threshold) & (speed < speed_threshold)

    def summary(self) -> dict[str, Any]:
        speed = self.root_lin_vel_world[:, :2].norm(dim=-1)
        return {
            "name": self.name,
            "robot": self.robot,
            "fps": self.fps,
            "frames": self.num_frames,
            "seconds": round(self.duration, 4),
            "mean_speed_mps": round(float(speed.mean()), 4),
            "max_speed_mps": round(float(speed.max()), 4),
            "mean_height_m": round(float(self.root_pos[:, 2].mean()), 4),
            "synthetic_frames": int(self.synthetic.sum()),
            "source": self.source,
            "licence": self.licence,
        }


def _time_derivative(x: Tensor, dt: float) -> Tensor:
    """Central differences along dim 0, one-sided at both ends."""
    if x.shape[0] < 2:
        return torch.zeros_like(x)
    d = torch.empty_like(x)
    d[1:-1] = (x[2:] - x[:-2]) / (2 * dt)
    d[0] = (x[1] - x[0]) / dt
    d[-1] = (x[-1] - x[-2]) / dt
    return d
