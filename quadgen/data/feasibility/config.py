"""Thresholds of the feasibility gate: which expert clips a robot can be asked to follow.

:class:`FeasibilityConfig` is meant for ``configs/`` (a ``data.feasibility`` section of the
profiles, read by :func:`quadgen.stages.data_prep.feasibility_config`, which fills each gait's
yaw-rate command from the profile's ``amp.env.commands.yaw_rate`` unless the section sets it);
:meth:`FeasibilityConfig.from_mapping` validates every value against its range (the field
types) before any clip is measured.

Each gait has its own :class:`GaitChecks`; a threshold set to ``None`` is not checked (its
figure is still reported). The defaults were set by measuring every clip of the AlienGo
dataset that ``quadgen run data_prep --profile smoke`` builds (39 segments;
``reports/ablations/feasibility_gate.md`` lists every figure):

* every gait: no frame with a joint outside the robot's limits (none has one); toe spheres at
  most 2 cm into the ground (the retargeted mocap: at most 1.1 mm; the video-extracted tripod:
  8.8 cm; the AlienGo toe sphere's radius is 2.65 cm); the worst foot's mean stance slip at
  most 0.2 m/s (the retargeted mocap: 0.017-0.15 m/s, but for a turn on the spot, 0.32; the
  video-extracted tripod: 0.81); at most half of the
  expert pairs turning outside the command's yaw rate (the cpu profile's +-0.5 rad/s);
* tripod, as supported as the one real tripod (the mirrored ``limp_tripod``, a dog's limp): at
  least 30 % of the frames on three or more feet (it has 35 %) and 30 % with the whole-body
  centre of mass strictly inside the support polygon (33 %); the lifted foot (the paper's FL)
  down in at most 5 % of the frames (the AMP target for the policies; it has 0 %); a median
  forward speed of at least 0.2 m/s (the gait labeller's ``locomotion_speed``: a dog standing
  with a paw up is no tripod gait; it has 0.66 m/s).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

from quadgen.utils.schema import NonNegativeFloat, Probability, build_component
from quadgen.vocabulary import FOOT_NAMES, GAITS


@dataclass(frozen=True)
class GaitChecks:
    """One gait's thresholds; ``None`` switches a check off."""

    #: frames with at least three feet down, at least this share
    min_support3_share: Probability | None = None
    #: the lifted foot (``FeasibilityConfig.lifted_foot``) down, at most this share of the frames
    max_lifted_contact_share: Probability | None = None
    #: frames whose centre of mass is strictly inside a support polygon of >= 3 feet, at least this share
    min_com_inside_share: Probability | None = None
    #: median forward speed (m/s, heading frame), at least
    min_median_forward_speed: float | None = None
    #: frames whose forward speed lies outside the command's ``lin_vel_x``, at most this share
    max_speed_outside_share: Probability | None = None
    #: expert pairs whose yaw rate lies outside the command's ``yaw_rate``, at most this share
    max_yaw_outside_share: Probability | None = 0.5
    #: the worst foot's mean horizontal toe speed while in contact (m/s), at most
    max_skating_mps: NonNegativeFloat | None = 0.2
    #: deepest toe-sphere penetration below z = 0 (m), at most
    max_penetration_m: NonNegativeFloat | None = 0.02
    #: frames with a joint outside the robot's limits (before any clamp), at most this share
    max_joint_limit_share: Probability | None = 0.0


@dataclass(frozen=True)
class CommandRange:
    """The velocity commands a policy trained on the clip is given; ``None``: that axis is not checked."""

    #: forward speed (m/s, heading frame)
    lin_vel_x: tuple[float, float] | None = None
    #: yaw rate (rad/s); the cpu profile's ``amp.env.commands.yaw_rate``
    yaw_rate: tuple[float, float] | None = (-0.5, 0.5)

    def __post_init__(self) -> None:
        for name in ("lin_vel_x", "yaw_rate"):
            value = getattr(self, name)
            if value is not None and not value[0] <= value[1]:
                raise ValueError(f"{name}: the lower end {value[0]} is above the upper end {value[1]}")


def _default_checks() -> dict[str, GaitChecks]:
    tripod = GaitChecks(min_support3_share=0.3, max_lifted_contact_share=0.05, min_com_inside_share=0.3,
                        min_median_forward_speed=0.2)
    return {gait: tripod if gait == "tripod" else GaitChecks() for gait in GAITS}


@dataclass(frozen=True)
class FeasibilityConfig:
    """The gate's settings: the checks per gait, the commands and how contacts are read."""

    checks: dict[str, GaitChecks] = field(default_factory=_default_checks)
    #: per gait; a gait missing here gets ``CommandRange()`` (only the yaw rate is checked)
    commands: dict[str, CommandRange] = field(default_factory=dict)
    #: the foot a tripod holds up (``data.dataset.tripod_lifted_foot``)
    lifted_foot: str = "FL"
    #: running majority over this many seconds on the contacts before feet are counted (the gait labeller's ``smooth_s``)
    smooth_s: NonNegativeFloat = 0.05
    #: a joint is outside its limits when it passes them by more than this (rad)
    joint_limit_tolerance: NonNegativeFloat = 1e-6

    def __post_init__(self) -> None:
        unknown = sorted((set(self.checks) | set(self.commands)) - set(GAITS))
        if unknown:
            raise ValueError(f"unknown gait(s) {unknown}; the gaits are {list(GAITS)}")
        missing = sorted(set(GAITS) - set(self.checks))
        if missing:
            raise ValueError(f"checks: no entry for gait(s) {missing}")
        if self.lifted_foot not in FOOT_NAMES:
            raise ValueError(f"lifted_foot must be one of {list(FOOT_NAMES)}, got {self.lifted_foot!r}")

    def command(self, gait: str) -> CommandRange:
        return self.commands.get(gait, CommandRange())

    def to_mapping(self) -> dict[str, Any]:
        """JSON-able values that :meth:`from_mapping` reads back into an equal config."""
        return {
            "checks": {g: dict(vars(c)) for g, c in self.checks.items()},
            "commands": {g: {k: None if v is None else list(v) for k, v in vars(c).items()}
                         for g, c in self.commands.items()},
            "lifted_foot": self.lifted_foot, "smooth_s": self.smooth_s,
            "joint_limit_tolerance": self.joint_limit_tolerance,
        }

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], where: str = "config") -> "FeasibilityConfig":
        """Validated from a mapping (a ``checks`` entry may give only some gaits: the others keep their defaults)."""
        values = dict(values)
        if isinstance(values.get("checks"), Mapping):
            defaults = {g: vars(c) for g, c in _default_checks().items()}
            values["checks"] = {g: {**defaults.get(g, {}), **dict(v)} if isinstance(v, Mapping) else v
                                for g, v in {**defaults, **values["checks"]}.items()}
        return build_component(cls, values, "feasibility", where)
