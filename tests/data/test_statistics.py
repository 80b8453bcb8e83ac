"""Dataset statistics: the forward speed of quadgen.data.statistics is the generator state's, bit for bit."""

from __future__ import annotations

import torch

from quadgen.data.statistics import forward_speed, gait_velocity_ranges
from quadgen.models import state as st


def _state_speed(clip) -> torch.Tensor:
    s = st.pack_state(clip.root_pos, clip.root_quat, clip.joint_pos)
    return st.sequence_velocity(s, 1.0 / clip.fps)[:, 0]


def test_forward_speed_is_the_state_velocity_of_real_clips(a1_dataset):
    dataset = a1_dataset
    segments = [s for g in dataset.gaits for s in dataset.segments_for(g, "train")]
    assert segments
    for segment in segments:
        assert torch.equal(forward_speed(segment.clip), _state_speed(segment.clip)), segment.clip.name


def test_gait_velocity_ranges_are_ordered_quantiles(a1_dataset):
    dataset = a1_dataset
    ranges = gait_velocity_ranges(dataset, ("train",))
    assert set(ranges) <= set(dataset.gaits) and ranges
    for low, high in ranges.values():
        assert low <= high
    wide = gait_velocity_ranges(dataset, ("train",), quantiles=(0.0, 1.0))
    assert all(wide[g][0] <= ranges[g][0] and ranges[g][1] <= wide[g][1] for g in ranges)
