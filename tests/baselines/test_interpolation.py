"""The trivial in-between baselines on hand-made states, and on the real test windows."""

import math

import pytest
import torch

from quadgen.baselines.interpolation import hold_last_frame, interpolate_states, linear_interpolation
from quadgen.models import state as st
from quadgen.utils import rotations as rot


def _state(x: float, yaw: float, joint: float) -> torch.Tensor:
    pos = torch.tensor([[x, 0.0, 0.4]], dtype=torch.float64)
    quat = rot.yaw_quaternion(torch.tensor([yaw], dtype=torch.float64))
    return st.pack_state(pos, quat, torch.full((1, 12), joint, dtype=torch.float64))


def test_lerp_ends_on_the_target_and_is_linear_in_between():
    start, target = _state(0.0, 0.0, 0.2), _state(1.0, 1.2, -0.4)
    context = torch.cat([_state(-0.1, 0.0, 0.2), start]).unsqueeze(0)  # (1, 2, 21)
    out = linear_interpolation(context, target, 4)
    assert out.shape == (1, 4, st.STATE_DIM)
    assert torch.allclose(out[0, -1], target[0], atol=1e-12)
    # frame k at alpha = k / 4: position and joints linear, yaw along the shortest arc
    for k in range(1, 5):
        a = k / 4
        assert out[0, k - 1, 0].item() == pytest.approx(a, abs=1e-12)
        assert out[0, k - 1, st.JOINTS].tolist() == pytest.approx([0.2 - 0.6 * a] * 12, abs=1e-12)
        yaw = float(st.heading_of(out[0, k - 1]))
        assert yaw == pytest.approx(1.2 * a, abs=1e-9)


def test_slerp_takes_the_short_way_round():
    start, target = _state(0.0, 3.0, 0.0), _state(0.0, -3.0, 0.0)  # 0.28 rad apart across +-pi
    mid = interpolate_states(start, target, torch.tensor([0.5], dtype=torch.float64))
    assert abs(float(st.heading_of(mid[0, 0]))) == pytest.approx(math.pi, abs=1e-9)


def test_hold_repeats_the_last_context_frame():
    context = torch.cat([_state(0.0, 0.0, 0.1), _state(0.3, 0.5, 0.2)]).unsqueeze(0)
    out = hold_last_frame(context, _state(2.0, 0.0, 0.0), 6)
    assert out.shape == (1, 6, st.STATE_DIM)
    assert torch.equal(out[0], context[0, -1].expand(6, -1))


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match="n_frames"):
        linear_interpolation(torch.zeros(1, 2, 21), torch.zeros(1, 21), 0)
    with pytest.raises(ValueError, match="target"):
        hold_last_frame(torch.zeros(2, 2, 21), torch.zeros(1, 21), 3)
