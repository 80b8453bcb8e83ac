"""The metric registry against what the benchmark computes, and ``by_construction`` against the methods."""

import math

import pytest
import torch

from quadgen.baselines.interpolation import hold_last_frame, linear_interpolation
from quadgen.stages.evaluation import COMPARISON_METRICS, UNITS
from quadgen.metrics import spec
from quadgen.metrics.inbetween import _summarise, per_sequence_metrics
from quadgen.models import state as st
from quadgen.models.sampler import target_correction
from quadgen.reports.table1 import PAPER_TABLE1
from quadgen.robots.spec import get_robot
from quadgen.utils import rotations as rot
from quadgen.vocabulary import METHOD_REGISTRY

ROBOT = "aliengo"
DT = 1 / 30


def walking(batch: int, frames: int, seed: int) -> torch.Tensor:
    """Random-ish walking windows (B, T, 21): the default pose drifting forward with joint and yaw noise."""
    gen = torch.Generator().manual_seed(seed)
    robot = get_robot(ROBOT)
    t = torch.arange(frames, dtype=torch.float64) * DT
    pos = torch.zeros(batch, frames, 3, dtype=torch.float64)
    pos[..., 0] = 0.6 * t + 0.05 * torch.rand(batch, 1, generator=gen, dtype=torch.float64)
    pos[..., 2] = robot.standing_height + 0.02 * torch.sin(12 * t)
    yaw = 0.2 * torch.randn(batch, 1, generator=gen, dtype=torch.float64) * t
    joints = robot.default_joint_pos + 0.2 * torch.sin(10 * t[:, None] + torch.arange(12))
    joints = joints.expand(batch, frames, 12) + 0.02 * torch.randn(batch, frames, 12, generator=gen,
                                                                    dtype=torch.float64)
    return st.pack_state(pos, rot.yaw_quaternion(yaw), joints)


@pytest.fixture(scope="module")
def windows():
    return walking(4, 10 + 12, seed=1)


def scores(pred: torch.Tensor, windows: torch.Tensor) -> dict[str, float]:
    per = per_sequence_metrics(pred, windows[:, 10:], windows[:, :10], ROBOT, "trotting", dt=DT)
    return {k: v for k, v in _summarise(per, bootstrap=0).items() if not k.startswith("_")}


def test_the_registry_names_exactly_what_the_benchmark_computes(windows):
    got = scores(windows[:, 10:], windows)
    assert list(got) == list(spec.METRIC_NAMES)
    per = per_sequence_metrics(windows[:, 10:], windows[:, 10:], windows[:, :10], ROBOT, "trotting", dt=DT)
    for name, (num, den) in spec.POOLED.items():
        assert num in per and den in per, name


def test_table1_blocks_are_the_papers_and_keys_are_unique():
    blocks = spec.TABLE1_BLOCKS + spec.PLAUSIBILITY_BLOCKS
    assert [b.key for b in spec.TABLE1_BLOCKS] == list(PAPER_TABLE1)
    assert len({b.key for b in blocks}) == len(blocks)
    assert all(spec.METRIC_SPECS[b.metric].ci for b in blocks)  # every Table I number has an interval
    assert spec.HIGHER_IS_BETTER == ("style_accuracy",)


def test_by_construction_names_real_methods():
    for s in spec.INBETWEEN_METRICS:
        assert set(s.by_construction) <= set(METHOD_REGISTRY), s.name


@pytest.mark.parametrize("method", ["lerp", "ours", "ground_truth"])
def test_methods_marked_by_construction_score_zero_there_and_hold_does_not(method, windows):
    context, target = windows[:, :10], windows[:, -1]
    if method == "lerp":
        pred = linear_interpolation(context, target, 12)
    elif method == "ours":  # any rollout, then the output correction every profile uses
        pred = target_correction(hold_last_frame(context, target, 12) + 0.01, target, "linear")
    else:
        pred = windows[:, 10:]
    got = scores(pred, windows)
    marked = [s.name for s in spec.INBETWEEN_METRICS if method in s.by_construction]
    assert marked
    for name in marked:
        assert got[name] == pytest.approx(0.0, abs=1e-9), name
    held = scores(hold_last_frame(context, target, 12), windows)
    for name in marked:
        assert held[name] > 1e-3 and not math.isnan(held[name]), name


def test_locomotion_specs_say_what_the_amp_comparison_uses():
    """Direction and unit of every AMP comparison metric, as evaluation.stage builds the rows with them."""
    assert list(spec.LOCOMOTION_SPECS) == list(COMPARISON_METRICS)
    for name, s in spec.LOCOMOTION_SPECS.items():
        assert (s.higher_is_better, s.unit) == (COMPARISON_METRICS[name], UNITS[name]), name
