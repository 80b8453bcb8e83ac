"""The sizes and slices of the frame state and velocity (:mod:`quadgen.models.state` documents them).

Plain numbers, no torch: the networks' config dataclasses (:mod:`quadgen.models.config`) default
their input sizes to them, and the profile schema reads those configs.
"""

from __future__ import annotations

ROOT_POS = slice(0, 3)
ROOT_ROT6D = slice(3, 9)
JOINTS = slice(9, None)
ROOT_DIM = 9
DEFAULT_NUM_JOINTS = 12
STATE_DIM = ROOT_DIM + DEFAULT_NUM_JOINTS  # 21
VELOCITY_DIM = 3  # (v_forward, v_left, yaw_rate)
