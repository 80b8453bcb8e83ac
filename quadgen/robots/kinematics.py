"""Batched, differentiable forward kinematics in torch, built from the URDF.

Why our own FK instead of asking MuJoCo or PyBullet: the motion generator's
losses (L_pos of the paper, the foot-contact loss) need link positions of
millions of predicted poses *with gradients*, on whatever device the network
runs on. The simulators serve as the ground truth that the tests compare this
module against (to 1e-5 m, see ``tests/robots``).

How it is fast: at construction the kinematic tree is sorted breadth-first, so
the links of one depth form a contiguous block whose parents all sit in the
previous block. ``forward`` then runs one fixed group of tensor ops per *depth*
(5 or 6 for these robots), not per link and never per pose: gather the parent
poses, compose with the constant joint origin and the joint rotation
``exp(q * axis)`` (quaternions, w-x-y-z), concatenate the blocks.

Frames:

* ``root_pos``/``root_quat`` are the pose of the *body frame* (x forward,
  y left, z up) at the origin of the URDF trunk link frame. For robots whose
  URDF trunk is not x-forward/z-up (Laikago), the trunk link frame is the body
  frame rotated by ``urdf_base_rotation``: ``q_trunk = q_root * q_base``;
  ``forward`` applies it, so callers never see the URDF's odd axes.
* ``link_pos``/``link_quat`` are the world poses of every URDF link frame (the
  joint frames of the URDF, not the centres of mass), in ``link_names`` order.
* ``foot_pos`` are the toe link origins = centres of the toe collision spheres.
  The sole touches the ground ``foot_radius`` below that point.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import torch
from torch import Tensor

from quadgen.utils import rotations as rot
from quadgen.robots.urdf import UrdfModel, parse_urdf

_IDENTITY = (1.0, 0.0, 0.0, 0.0)


class FKResult(NamedTuple):
    link_pos: Tensor   # (..., L, 3) world positions of the link frames
    link_quat: Tensor  # (..., L, 4) world orientations, w-x-y-z
    foot_pos: Tensor   # (..., 4, 3) world toe positions (FR, FL, RR, RL)


class _Level(NamedTuple):
    parent: Tensor      # (n,) long, index into the previous level's block
    xyz: Tensor         # (n, 3) joint origin translation in the parent frame
    quat: Tensor        # (n, 4) joint origin rotation
    axis: Tensor        # (n, 3) unit joint axis in the child frame
    qidx: Tensor        # (n,) long, index into the 12 joint angles (0 for fixed)
    mask: Tensor        # (n,) 1 for a movable joint, 0 for fixed
    has_joint: bool     # any movable joint in this level
    identity_origin: bool  # every origin rotation is the identity


def _rpy_quat(rpy: Sequence[float]) -> Tensor:
    r = torch.tensor(rpy, dtype=torch.float64)
    return rot.from_euler_xyz(r[0], r[1], r[2])


class RobotKinematics:
    """Forward kinematics of one robot (see the module docstring for frames).

    Args:
        urdf: parsed URDF.
        joint_names: the 12 actuated joints in canonical order (FR, FL, RR, RL
            x hip, thigh, calf); ``joint_pos[..., i]`` drives ``joint_names[i]``.
        foot_links: the 4 toe links, FR, FL, RR, RL.
        base_rotation: ``urdf_base_rotation`` of the robot spec (w, x, y, z).
    """

    def __init__(
        self,
        urdf: UrdfModel,
        joint_names: Sequence[str],
        foot_links: Sequence[str],
        base_rotation: Sequence[float] | Tensor = _IDENTITY,
    ) -> None:
        self.urdf = urdf
        self.joint_names = tuple(joint_names)
        self.foot_links = tuple(foot_links)
        qindex = {n: i for i, n in enumerate(self.joint_names)}
        if len(qindex) != len(self.joint_names):
            raise ValueError(f"{urdf.path}: duplicate joint names {self.joint_names}")

        # Breadth-first levels; children in file order.
        levels: list[list[str]] = [[urdf.root]]
        while True:
            nxt = [j.child for ln in levels[-1] for j in urdf.children(ln)]
            if not nxt:
                break
            levels.append(nxt)
        self.link_names: tuple[str, ...] = tuple(n for lv in levels for n in lv)
        self.link_index = {n: i for i, n in enumerate(self.link_names)}
        parents = [-1]

        seen_joints = set()
        self._levels64: list[_Level] = []
        for d in range(1, len(levels)):
            prev = {n: i for i, n in enumerate(levels[d - 1])}
            par, xyz, quat, axis, qidx, mask = [], [], [], [], [], []
            for ln in levels[d]:
                j = urdf.parent_joint(ln)
                assert j is not None
                if j.type in ("prismatic", "floating", "planar"):
                    raise NotImplementedError(f"{urdf.path}: joint {j.name!r} of type {j.type} is not supported")
                par.append(prev[j.parent])
                parents.append(self.link_index[j.parent])
                xyz.append(j.origin_xyz)
                quat.append(_rpy_quat(j.origin_rpy))
                a = torch.tensor(j.axis, dtype=torch.float64)
                axis.append(a / a.norm())
                if j.movable:
                    if j.name not in qindex:
                        raise ValueError(f"{urdf.path}: movable joint {j.name!r} is not one of the 12 joint_names")
                    qidx.append(qindex[j.name])
                    mask.append(1.0)
                    seen_joints.add(j.name)
                else:
                    qidx.append(0)
                    mask.append(0.0)
            quat_t = torch.stack(quat)
            self._levels64.append(_Level(
                parent=torch.tensor(par, dtype=torch.long),
                xyz=torch.tensor(xyz, dtype=torch.float64),
                quat=quat_t,
                axis=torch.stack(axis),
                qidx=torch.tensor(qidx, dtype=torch.long),
                mask=torch.tensor(mask, dtype=torch.float64),
                has_joint=any(m > 0 for m in mask),
                identity_origin=bool(torch.allclose(quat_t, torch.tensor(_IDENTITY, dtype=torch.float64), atol=1e-15)),
            ))
        missing = set(self.joint_names) - seen_joints
        if missing:
            raise ValueError(f"{urdf.path}: joint_names not found among movable joints: {sorted(missing)}")
        for f in self.foot_links:
            if f not in self.link_index:
                raise ValueError(f"{urdf.path}: foot link {f!r} not in the URDF")
        self.link_parents: tuple[int, ...] = tuple(parents)
        self.foot_indices: tuple[int, ...] = tuple(self.link_index[f] for f in self.foot_links)
        # Link (child) index of each of the 12 joints.
        self.joint_child_indices: tuple[int, ...] = tuple(
            self.link_index[urdf.joint(n).child] for n in self.joint_names
        )
        bq = torch.as_tensor(base_rotation, dtype=torch.float64)
        self.base_rotation = rot.normalize(bq)
        self._base_identity = bool(torch.allclose(self.base_rotation, torch.tensor(_IDENTITY, dtype=torch.float64)))
        self._cache: dict[tuple[torch.dtype, torch.device], tuple[list[_Level], Tensor, Tensor]] = {}

    @property
    def num_links(self) -> int:
        return len(self.link_names)

    def _consts(self, dtype: torch.dtype, device: torch.device):
        key = (dtype, device)
        c = self._cache.get(key)
        if c is None:
            lv = [
                _Level(
                    parent=l.parent.to(device), xyz=l.xyz.to(device, dtype), quat=l.quat.to(device, dtype),
                    axis=l.axis.to(device, dtype), qidx=l.qidx.to(device), mask=l.mask.to(device, dtype),
                    has_joint=l.has_joint, identity_origin=l.identity_origin,
                )
                for l in self._levels64
            ]
            c = (lv, self.base_rotation.to(device, dtype), torch.tensor(self.foot_indices, device=device))
            self._cache[key] = c
        return c

    def forward(self, root_pos: Tensor, root_quat: Tensor, joint_pos: Tensor) -> FKResult:
        """World poses of every link for body poses and joint angles.

        Shapes ``(..., 3)``, ``(..., 4)`` (w, x, y, z, body frame), ``(..., 12)``
        (canonical order); leading dims broadcast. Computed in the dtype and on
        the device of ``joint_pos``; differentiable in all three inputs.
        """
        if root_pos.shape[-1] != 3 or root_quat.shape[-1] != 4 or joint_pos.shape[-1] != len(self.joint_names):
            raise ValueError(
                f"forward expects (...,3), (...,4), (...,{len(self.joint_names)}); got "
                f"{tuple(root_pos.shape)}, {tuple(root_quat.shape)}, {tuple(joint_pos.shape)}"
            )
        dtype, device = joint_pos.dtype, joint_pos.device
        if not dtype.is_floating_point:
            raise TypeError(f"joint_pos must be floating point, got {dtype}")
        root_pos = root_pos.to(device, dtype)
        root_quat = root_quat.to(device, dtype)
        batch = torch.broadcast_shapes(root_pos.shape[:-1], root_quat.shape[:-1], joint_pos.shape[:-1])
        root_pos = root_pos.expand(batch + (3,))
        root_quat = root_quat.expand(batch + (4,))
        joint_pos = joint_pos.expand(batch + (joint_pos.shape[-1],))
        levels, base_q, foot_idx = self._consts(dtype, device)

        trunk_q = root_quat if self._base_identity else rot.multiply(root_quat, base_q.expand_as(root_quat))
        pos_blocks = [root_pos.unsqueeze(-2)]
        quat_blocks = [trunk_q.unsqueeze(-2)]
        for lv in levels:
            n = lv.parent.shape[0]
            pp = pos_blocks[-1].index_select(-2, lv.parent)
            pq = quat_blocks[-1].index_select(-2, lv.parent)
            p = pp + rot.rotate(pq, lv.xyz.expand(batch + (n, 3)))
            local = None if lv.identity_origin else lv.quat.expand(batch + (n, 4))
            if lv.has_joint:
                half = 0.5 * joint_pos.index_select(-1, lv.qidx) * lv.mask
                jq = torch.cat([torch.cos(half).unsqueeze(-1), torch.sin(half).unsqueeze(-1) * lv.axis], dim=-1)
                local = jq if local is None else rot.multiply(local, jq)
            q = pq if local is None else rot.multiply(pq, local)
            pos_blocks.append(p)
            quat_blocks.append(q)
        link_pos = torch.cat(pos_blocks, dim=-2)
        link_quat = torch.cat(quat_blocks, dim=-2)
        return FKResult(link_pos, link_quat, link_pos.index_select(-2, foot_idx))

    __call__ = forward

    def foot_positions_base(self, joint_pos: Tensor) -> Tensor:
        """Toe positions ``(..., 4, 3)`` in the body frame (x forward, z up) at
        the trunk link origin; equals the URDF trunk frame when
        ``urdf_base_rotation`` is the identity (AlienGo, A1)."""
        zeros = torch.zeros(3, dtype=joint_pos.dtype, device=joint_pos.device)
        ident = torch.tensor(_IDENTITY, dtype=joint_pos.dtype, device=joint_pos.device)
        return self.forward(zeros, ident, joint_pos).foot_pos

    def joint_axes_zero(self) -> tuple[Tensor, Tensor]:
        """Positions and unit axes ``(12, 3)`` of the 12 joints in the body
        frame at zero joint angles (float64): the screw axes of the
        product-of-exponentials form used by the analytic IK."""
        q0 = torch.zeros(len(self.joint_names), dtype=torch.float64)
        out = self.forward(torch.zeros(3, dtype=torch.float64), torch.tensor(_IDENTITY, dtype=torch.float64), q0)
        idx = list(self.joint_child_indices)
        local_axes = torch.stack([
            torch.tensor(self.urdf.joint(n).axis, dtype=torch.float64) for n in self.joint_names
        ])
        local_axes = local_axes / local_axes.norm(dim=-1, keepdim=True)
        axes = rot.rotate(out.link_quat[idx], local_axes)
        return out.link_pos[idx], axes

    @classmethod
    def from_spec(cls, spec) -> "RobotKinematics":
        """The kinematics of a :class:`~quadgen.robots.spec.RobotSpec` (its URDF, joints, feet, base rotation)."""
        return cls(parse_urdf(spec.urdf_path), spec.joint_names, spec.foot_links, spec.urdf_base_rotation)
