"""Left-right (sagittal) mirror of a motion clip, by the robot's body symmetry.

The quadrupeds here are symmetric about their x-z body plane, so the mirror of
a feasible motion is feasible: the world is reflected through the plane y = 0
(root y negated; rotation ``R' = M R M`` with ``M = diag(1, -1, 1)``, i.e. the
quaternion (w, x, y, z) becomes (w, -x, y, -z)); the right and left legs swap
(FR <-> FL, RR <-> RL) and the hip ab/adduction angles change sign (their
axes point along x on both sides), thigh and calf angles are kept.

Used to turn the one real tripod clip, which holds its right front foot up,
into a real-derived tripod with the left front foot up, the paper's tripod.
"""

from __future__ import annotations

import torch

from quadgen.data.clip import MotionClip

#: canonical leg order FR, FL, RR, RL -> the order of the mirrored legs
LEG_SWAP = (1, 0, 3, 2)
#: per joint (hip, thigh, calf) of a leg: sign under the mirror
JOINT_SIGN = (-1.0, 1.0, 1.0)


def mirror_joint_positions(joint_pos: torch.Tensor) -> torch.Tensor:
    """Joint angles (..., 12) of the mirrored robot."""
    legs = joint_pos.unflatten(-1, (4, 3))[..., list(LEG_SWAP), :]
    sign = torch.tensor(JOINT_SIGN, dtype=joint_pos.dtype, device=joint_pos.device)
    return (legs * sign).flatten(-2)


def mirror_clip(clip: MotionClip, name: str | None = None) -> MotionClip:
    """The clip reflected left-right; frames keep their synthetic flags, meta records the derivation."""
    pos = clip.root_pos.clone()
    pos[:, 1] = -pos[:, 1]
    quat = clip.root_quat * torch.tensor([1.0, -1.0, 1.0, -1.0], dtype=clip.root_quat.dtype)
    meta = dict(clip.meta)
    meta["derived"] = f"sagittal mirror of {clip.name}"
    return clip.replace(name=name or f"{clip.name}~mirror", root_pos=pos, root_quat=quat,
                        joint_pos=mirror_joint_positions(clip.joint_pos), synthetic=clip.synthetic.clone(),
                        meta=meta)
