"""Expert motion data for AMP: (s, s') pairs for the discriminator and full
states for reference state initialisation.

After the motion loader of Escontrela et al. 2022 (and Peng et al. 2021,
"AMP: Adversarial Motion Priors for Stylized Physics-based Character
Control"): a clip is drawn with probability proportional to weight x
duration (weights from :func:`group_share_weights` give mocap and added clips
fixed shares), a time uniformly inside it, and the frames around that time are
interpolated, so the expert pairs are exactly one *policy* step apart
whatever the frame rate of the data (30 fps here, a 0.02 s policy step).

Everything is precomputed into flat tensors (all frames of all clips one
after the other), so sampling is a handful of batched gathers:

* AMP observations (:func:`quadgen.sim.observations.clip_amp_observation`)
  are interpolated **linearly, component by component** (joint angles, toe
  positions in the trunk frame, trunk-frame velocities, height). Between two
  frames 1/30 s apart this differs from the observation of the interpolated
  pose by far less than the noise of the data, and it keeps s and s' on the
  same footing as the frames themselves.
* Full states for :meth:`sample_states` interpolate the root position,
  velocities and joints linearly and the root quaternion by slerp.
"""

from __future__ import annotations

import math
from typing import Iterable, Sequence

import torch
from torch import Tensor

from quadgen.data.clip import MotionClip
from quadgen.errors import QuadgenError
from quadgen.sim.observations import AMP_OBS_DIM, clip_amp_observation
from quadgen.sim.state import ReferenceState
from quadgen.utils import rotations as rot

#: A time this close (in frames) to a frame is taken as that frame, so a pair
#: sampled on the frame grid reproduces the frames exactly.
_ON_FRAME_TOLERANCE = 1e-6


class MotionLibraryError(QuadgenError, ValueError):
    """Bad clips or weights for a motion library; the message names the clip."""


class MotionLibrary:
    """Samples expert AMP pairs and reference states from motion clips.

    Implements :class:`quadgen.sim.backend.ReferenceSampler`.

    Args:
        clips: the expert clips (any frame rate, each at least two policy steps long).
        policy_dt: seconds between s and s' (the environment's policy step).
        weights: per-clip sampling weight (default 1); the probability of a clip
            is proportional to weight x duration.
        device: where the precomputed tensors live and samples are made.
    """

    def __init__(self, clips: Sequence[MotionClip], policy_dt: float, weights: Sequence[float] | None = None,
                 device: str | torch.device = "cpu") -> None:
        clips = list(clips)
        if not clips:
            raise MotionLibraryError("motion library: no clips given")
        if not (policy_dt > 0 and math.isfinite(policy_dt)):
            raise MotionLibraryError(f"motion library: policy_dt must be positive, got {policy_dt}")
        if weights is None:
            weights = [1.0] * len(clips)
        weights = [float(w) for w in weights]
        if len(weights) != len(clips):
            raise MotionLibraryError(f"motion library: {len(weights)} weights for {len(clips)} clips")
        for clip, w in zip(clips, weights):
            if not (w >= 0 and math.isfinite(w)):
                raise MotionLibraryError(f"clip {_clip_label(clip)}: weight must be finite and >= 0, got {w}")
            if clip.duration < 2 * policy_dt - 1e-9:
                raise MotionLibraryError(
                    f"clip {_clip_label(clip)}: {clip.num_frames} frames at {clip.fps:g} fps last "
                    f"{clip.duration:.4f} s, shorter than two policy steps (2 x {policy_dt:g} s)"
                )
        robots = sorted({c.robot for c in clips})
        if len(robots) > 1:
            raise MotionLibraryError(f"motion library: clips of several robots {robots}; use one robot")
        if sum(weights) <= 0:
            raise MotionLibraryError("motion library: every clip has weight 0")

        self.device = torch.device(device)
        self.policy_dt = float(policy_dt)
        self.robot = robots[0]
        self.clip_names = [c.name for c in clips]

        f64 = dict(dtype=torch.float64, device=self.device)
        frames = torch.tensor([c.num_frames for c in clips], dtype=torch.long, device=self.device)
        self.clip_num_frames = frames
        self.clip_start = torch.cumsum(frames, 0) - frames
        self.clip_fps = torch.tensor([c.fps for c in clips], **f64)
        self.clip_duration = torch.tensor([c.duration for c in clips], **f64)
        self.clip_weight = torch.tensor(weights, **f64)
        mass = self.clip_weight * self.clip_duration
        self.clip_probability = mass / mass.sum()

        def cat(get) -> Tensor:
            return torch.cat([torch.as_tensor(get(c)) for c in clips], dim=0).to(self.device)

        # float32 like the simulator's states; interpolation weights are float64
        self.amp_obs = cat(clip_amp_observation).float()  # (F, 43)
        self.root_pos = cat(lambda c: c.root_pos).float()
        self.root_quat = cat(lambda c: c.root_quat).float()
        self.root_lin_vel_w = cat(lambda c: c.root_lin_vel_world).float()
        self.root_ang_vel_w = cat(lambda c: rot.rotate(c.root_quat, c.base_ang_vel)).float()
        self.joint_pos = cat(lambda c: c.joint_pos).float()
        self.joint_vel = cat(lambda c: c.joint_vel).float()

    # ------------------------------------------------------------ building
    @classmethod
    def from_dataset(cls, dataset, gait: str, split: str = "train", extra_clips: Iterable[MotionClip] = (),
                     policy_dt: float = 0.02, weights: Sequence[float] | None = None,
                     device: str | torch.device = "cpu", extra_share: float | None = None) -> "MotionLibrary":
        """The clips of ``gait``/``split`` of a :class:`~quadgen.data.dataset.GaitDataset`,
        plus ``extra_clips`` (the generated clips of the ``generated`` arm, the time-scaled ones of
        the control). ``extra_share``: the fraction of samples drawn from the extra clips (see
        :func:`group_share_weights`); None: every clip by its duration."""
        mocap, extra = list(dataset.clips(gait, split)), list(extra_clips)
        clips = mocap + extra
        if not clips:
            raise MotionLibraryError(f"dataset has no clips for gait {gait!r}, split {split!r} and no extra clips")
        if extra_share is not None and weights is None and mocap and extra:
            weights = group_share_weights(mocap, extra, extra_share)
        return cls(clips, policy_dt, weights=weights, device=device)

    # -------------------------------------------------------------- info
    @property
    def num_clips(self) -> int:
        return len(self.clip_names)

    @property
    def num_frames(self) -> int:
        return int(self.amp_obs.shape[0])

    @property
    def obs_dim(self) -> int:
        return AMP_OBS_DIM

    @property
    def total_duration(self) -> float:
        return float(self.clip_duration.sum())

    def __repr__(self) -> str:
        return (f"MotionLibrary(robot={self.robot!r}, clips={self.num_clips}, frames={self.num_frames}, "
                f"seconds={self.total_duration:.2f}, policy_dt={self.policy_dt})")

    def frame_velocities(self) -> tuple[Tensor, Tensor, Tensor]:
        """Per frame of every clip, (F,) each: forward speed in the heading frame (m/s), yaw rate
        (rad/s, the world z angular velocity) and the frame's share of the samples (its clip's
        probability spread evenly over the clip's frames)."""
        yaw = rot.yaw_of(self.root_quat)
        v = self.root_lin_vel_w
        vx = torch.cos(yaw) * v[:, 0] + torch.sin(yaw) * v[:, 1]
        share = (self.clip_probability / self.clip_num_frames).repeat_interleave(self.clip_num_frames)
        return vx, self.root_ang_vel_w[:, 2], share

    def velocity_quantiles(self, quantiles: Sequence[float]) -> dict[str, list[float]]:
        """``{"vx": [...], "yaw_rate": [...]}``: quantiles of the expert frames as the library samples
        them (each clip by its share, :meth:`frame_velocities`), so the added clips of an arm count
        as much as they are drawn."""
        vx, yaw_rate, share = self.frame_velocities()
        return {"vx": weighted_quantiles(vx, share, quantiles), "yaw_rate": weighted_quantiles(yaw_rate, share, quantiles)}

    # ----------------------------------------------------------- sampling
    def sample_clips(self, n: int, generator: torch.Generator | None = None) -> Tensor:
        """(n,) clip indices drawn with probability proportional to weight x duration."""
        return torch.multinomial(self.clip_probability, n, replacement=True, generator=generator)

    def _uniform(self, n: int, generator: torch.Generator | None) -> Tensor:
        return torch.rand(n, dtype=torch.float64, device=self.device, generator=generator)

    def _frame_blend(self, clip_ids: Tensor, times: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Flat indices of the frames around ``times`` (s) and the blend weight of the later one."""
        pos = times.to(torch.float64) * self.clip_fps[clip_ids]
        snapped = pos.round()
        pos = torch.where((pos - snapped).abs() < _ON_FRAME_TOLERANCE, snapped, pos)
        last = (self.clip_num_frames[clip_ids] - 1).to(torch.float64)
        pos = torch.minimum(pos.clamp_min(0.0), last)
        lower = torch.minimum(pos.floor(), last - 1).long()  # the last frame is reached with blend 1
        blend = pos - lower
        first = self.clip_start[clip_ids] + lower
        return first, first + 1, blend

    def _lerp(self, table: Tensor, first: Tensor, second: Tensor, blend: Tensor) -> Tensor:
        w = blend.to(table.dtype).unsqueeze(-1)
        return table[first] * (1 - w) + table[second] * w

    def amp_obs_at(self, clip_ids: Tensor, times: Tensor) -> Tensor:
        """(n, 43) AMP observations of clips ``clip_ids`` at ``times`` (s), linearly interpolated."""
        clip_ids = clip_ids.to(self.device)
        return self._lerp(self.amp_obs, *self._frame_blend(clip_ids, times.to(self.device)))

    def sample_amp_pairs(self, n: int, generator: torch.Generator | None = None) -> tuple[Tensor, Tensor]:
        """``(s, s_next)``, each (n, 43): expert transitions one policy step apart."""
        clip_ids = self.sample_clips(n, generator)
        times = self._uniform(n, generator) * (self.clip_duration[clip_ids] - self.policy_dt)
        return self.amp_obs_at(clip_ids, times), self.amp_obs_at(clip_ids, times + self.policy_dt)

    def states_at(self, clip_ids: Tensor, times: Tensor, zero_xy: bool = True) -> ReferenceState:
        """Full states at ``times``: slerp for the root quaternion, linear for the rest.

        ``zero_xy`` sets the horizontal root position to 0 (the environment
        places each robot at its own origin); height and orientation are kept.
        """
        clip_ids = clip_ids.to(self.device)
        first, second, blend = self._frame_blend(clip_ids, times.to(self.device))
        base_pos = self._lerp(self.root_pos, first, second, blend)
        if zero_xy:
            base_pos[:, :2] = 0.0
        quat = rot.slerp(self.root_quat[first], self.root_quat[second], blend.to(self.root_quat.dtype))
        return ReferenceState(
            base_pos_w=base_pos,
            base_quat_w=quat,
            base_lin_vel_w=self._lerp(self.root_lin_vel_w, first, second, blend),
            base_ang_vel_w=self._lerp(self.root_ang_vel_w, first, second, blend),
            joint_pos=self._lerp(self.joint_pos, first, second, blend),
            joint_vel=self._lerp(self.joint_vel, first, second, blend),
        )

    def sample_states(self, n: int, generator: torch.Generator | None = None) -> ReferenceState:
        """``n`` reference states at uniform random times of weighted random clips."""
        clip_ids = self.sample_clips(n, generator)
        times = self._uniform(n, generator) * self.clip_duration[clip_ids]
        return self.states_at(clip_ids, times)


def weighted_quantiles(values: Tensor, weights: Tensor, quantiles: Sequence[float]) -> list[float]:
    """Quantiles of ``values`` (n,) under ``weights`` (n,): linear between the midpoints of the
    sorted values' weight (equal weights give the Hazen quantiles)."""
    order = values.argsort()
    v, w = values[order].double(), weights[order].double().clamp_min(0.0)
    if v.numel() == 0 or float(w.sum()) <= 0:
        raise MotionLibraryError("weighted quantiles: no values with positive weight")
    if v.numel() == 1:
        return [float(v[0])] * len(quantiles)
    cdf = (w.cumsum(0) - 0.5 * w) / w.sum()
    out = []
    for q in quantiles:
        i = int(torch.searchsorted(cdf, torch.tensor(float(q), dtype=cdf.dtype)).clamp(1, v.numel() - 1))
        lo_c, hi_c = float(cdf[i - 1]), float(cdf[i])
        t = 0.0 if hi_c <= lo_c else min(max((float(q) - lo_c) / (hi_c - lo_c), 0.0), 1.0)
        out.append(float(v[i - 1] + t * (v[i] - v[i - 1])))
    return out


def group_share_weights(first: Sequence[MotionClip], second: Sequence[MotionClip], second_share: float) -> list[float]:
    """Clip weights (for ``first + second``) under which a duration-weighted draw picks a clip of
    ``second`` with probability ``second_share``, and within each group by duration.

    The generated arm's 64+ in-between clips outlast a gait's few mocap clips many times over, so
    a plain draw by duration would give >98 % generated expert samples; a fixed share keeps the
    mocap's weight in the prior whatever the amount of added data."""
    if not 0.0 <= second_share <= 1.0:
        raise MotionLibraryError(f"motion library: the added clips' share must be in [0, 1], got {second_share}")
    d1 = sum(c.duration for c in first)
    d2 = sum(c.duration for c in second)
    return [(1.0 - second_share) / d1] * len(first) + [second_share / d2] * len(second)


def _clip_label(clip: MotionClip) -> str:
    return f"'{clip.name}'" + (f" ({clip.source})" if clip.source and clip.source != clip.name else "")
