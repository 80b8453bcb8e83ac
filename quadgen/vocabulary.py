"""The project's vocabulary: the names every layer agrees on, each listed once.

A leaf module (it imports nothing of quadgen): configs validate against these
names, tables and figures are ordered by them, the command line offers them.
Adding a gait, a simulator, an in-between method or a data arm starts here
(``docs/ARCHITECTURE.md``, "to add X, touch Y").

Paper: "In-between Motion Generation Based Multi-Style Quadruped Robot
Locomotion" -- the four styles of its dataset and Table I, the comparison of
its generator with RSMT (Song et al. 2023), the AMP data arms.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

# ------------------------------------------------------------------ gaits
#: the dataset's styles (the generator's style classes), in the paper's table order.
GAITS: tuple[str, ...] = ("gallop", "tripod", "trotting", "pacing")
#: raw per-frame footfall labels of :mod:`quadgen.data.gait` (before mapping to a style).
GAIT_LABELS: tuple[str, ...] = ("stand", "tripod", "trot", "pace", "walk", "gallop", "unknown")
#: raw label -> dataset style, for the labels that are a style.
STYLE_OF_LABEL: dict[str, str] = {"gallop": "gallop", "tripod": "tripod", "trot": "trotting", "pace": "pacing"}
#: the raw labels (but ``unknown``) as the columns of data prep's per-clip label table, in its order.
LABEL_COLUMNS: tuple[str, ...] = ("trot", "pace", "gallop", "tripod", "walk", "stand")

# ------------------------------------------------------------- body order
#: canonical leg order (joints are ``3 * leg + part``) and foot order: front right, front left, rear right, rear left.
LEG_NAMES: tuple[str, ...] = ("FR", "FL", "RR", "RL")
FOOT_NAMES: tuple[str, ...] = LEG_NAMES
#: the three joints of a leg, hip to foot.
PART_NAMES: tuple[str, ...] = ("hip", "thigh", "calf")
#: robot parts a simulator backend can report as touching the ground (``RobotState.body_contact``).
BODY_PARTS: tuple[str, ...] = ("trunk", *PART_NAMES)

# ------------------------------------------------------------- profiles
#: the run profiles of ``configs/`` (``quadgen run ... --profile``).
PROFILES: tuple[str, ...] = ("smoke", "cpu", "paper")

# ------------------------------------------------------------- simulators
#: simulators a trained policy is evaluated in (the sim-to-sim check).
SIMULATORS: tuple[str, ...] = ("mujoco", "pybullet")

# ------------------------------------------------------------- AMP arms
#: the data arms of the AMP experiment, in table order.
ARMS: tuple[str, ...] = ("mocap", "generated", "timescaled", "lerp")
#: arms whose added clips come from the generator's in-between clips.
ARMS_FROM_GENERATED: tuple[str, ...] = ("generated", "lerp")
#: control arms: they add clips that are not the generator's (time-scaled mocap, linear in-betweens).
CONTROL_ARMS: tuple[str, ...] = ("timescaled", "lerp")


# -------------------------------------------------------- in-between methods
@dataclass(frozen=True)
class Method:
    """One row family of Table I.

    ``kind``: ``trivial`` (a closed-form in-between of
    :mod:`quadgen.baselines.interpolation`, named by ``interpolation``),
    ``learned`` (a trained generator: ours or a retrained baseline) or
    ``reference`` (the test windows themselves, the floor of every metric).
    ``required``: Table I cannot be built without it. ``variant_of``: for a
    fair-comparison arm (:data:`TABLE1_ARMS`), the learned method it is a
    variant of (the same training with one setting changed).
    """

    name: str
    label: str
    kind: Literal["trivial", "learned", "reference"]
    required: bool = False
    interpolation: str | None = None
    variant_of: str | None = None


#: every in-between method, in Table I's row order (the reference last).
METHOD_REGISTRY: dict[str, Method] = {m.name: m for m in (
    Method("hold", "hold last frame", "trivial", interpolation="hold_last_frame"),
    Method("lerp", "linear interpolation", "trivial", interpolation="linear_interpolation"),
    Method("rsmt", "RSMT", "learned", required=True),
    Method("rsmt_corrected", "RSMT + target correction", "learned", variant_of="rsmt"),
    Method("ours", "ours", "learned", required=True),
    Method("ours_uncorrected", "ours, no target correction", "learned", variant_of="ours"),
    Method("ours_predictor", "ours, phase predictor", "learned", variant_of="ours"),
    Method("ground_truth", "ground truth", "reference"),
)}
#: the fair-comparison arms Table I may add (``evaluation.table1_arms``; :mod:`quadgen.reports.table1_arms`).
TABLE1_ARMS: tuple[str, ...] = tuple(n for n, m in METHOD_REGISTRY.items() if m.variant_of is not None)
#: the methods that are rows of Table I (every method but the reference).
TABLE_METHODS: tuple[str, ...] = tuple(n for n, m in METHOD_REGISTRY.items() if m.kind != "reference")
#: the methods Table I cannot do without.
REQUIRED_METHODS: tuple[str, ...] = tuple(n for n, m in METHOD_REGISTRY.items() if m.required)
#: the methods scored without training (trivial in-betweens and the reference).
UNTRAINED_METHODS: tuple[str, ...] = tuple(n for n, m in METHOD_REGISTRY.items() if m.kind != "learned")
#: the paper's own method.
OURS = "ours"
GROUND_TRUTH = "ground_truth"
