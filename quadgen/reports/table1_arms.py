"""The fair-comparison arms of Table I: ours and RSMT, each with one setting changed, on the same budget.

Issue 23: the headline comparison gave ours the target correction
(``sampler.target_correction: linear``, :func:`quadgen.models.sampler.target_correction`)
and RSMT none, and it measured ours with phases from the PAE on the context frames,
never through the first-frame phase predictor that ``quadgen generate`` uses when it
has only a start and a target. Each arm below answers one of those questions:

* ``rsmt_corrected``: RSMT trained and evaluated with the same correction as ours
  (in its sampler's training rollout and at inference), so "ours vs RSMT" can be
  asked with the correction on both sides;
* ``ours_uncorrected``: ours trained and evaluated without it, so "ours vs the lerp"
  can be asked of the generator alone (hold-last-frame plus the correction *is* the lerp);
* ``ours_predictor``: the headline generator evaluated with the first frame's phase
  from the phase predictor on the start frame (earlier context frames still warm up the
  sampler's LSTM; :meth:`quadgen.training.trained_generator.Generator.generate`).

An arm is data: which training it varies (``trains``), the nested overrides of that
training's profile section (``generator:`` for ours, ``rsmt:`` for RSMT; the budget is
never overridden, so every arm trains the steps and batch of the headline), and the
phase source at evaluation. The list a profile runs is ``evaluation.table1_arms``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, Mapping

from quadgen.vocabulary import METHOD_REGISTRY, TABLE1_ARMS

__all__ = ["Table1Arm", "ARM_SPECS", "arm_spec", "endpoint_corrected_methods", "headline_text"]


@dataclass(frozen=True)
class Table1Arm:
    """One fair-comparison row of Table I.

    ``name``: its :data:`quadgen.vocabulary.METHOD_REGISTRY` name. ``trains``: the learned
    method whose training it varies (``ours``: the generator flow; ``rsmt``: the RSMT flow).
    ``overrides``: nested keys merged onto that method's profile section (``generator:`` or
    ``rsmt:``); empty: the headline networks themselves are reused. ``phase_source``: the
    generator's ``phase_source`` at evaluation (ours only: ``auto`` = the PAE on the context,
    ``predictor`` = the first-frame phase predictor). ``question``: what the arm answers.
    """

    name: str
    trains: Literal["ours", "rsmt"]
    overrides: Mapping[str, Any] = field(default_factory=dict)
    phase_source: Literal["auto", "predictor"] = "auto"
    question: str = ""

    @property
    def retrains(self) -> bool:
        """The arm needs networks of its own (else it evaluates the headline networks another way)."""
        return bool(self.overrides)


ARM_SPECS: dict[str, Table1Arm] = {a.name: a for a in (
    Table1Arm("rsmt_corrected", "rsmt", {"sampler": {"target_correction": "linear"}},
              question="ours vs RSMT with the target correction on both sides"),
    Table1Arm("ours_uncorrected", "ours", {"sampler": {"target_correction": "none"}},
              question="the generator alone vs the lerp (no correction)"),
    Table1Arm("ours_predictor", "ours", {}, phase_source="predictor",
              question="the deployment path: the first phase from the phase predictor on the start frame"),
)}

if set(ARM_SPECS) != set(TABLE1_ARMS) or any(METHOD_REGISTRY[n].variant_of != a.trains for n, a in ARM_SPECS.items()):
    raise ImportError("quadgen.reports.table1_arms: ARM_SPECS and quadgen.vocabulary.TABLE1_ARMS disagree")


def arm_spec(name: str) -> Table1Arm:
    """The arm ``name``; an unknown name raises ``ValueError`` listing the known ones."""
    if name not in ARM_SPECS:
        raise ValueError(f"unknown Table I arm {name!r}; choose from {', '.join(ARM_SPECS)}")
    return ARM_SPECS[name]


def endpoint_corrected_methods(ours_correction: str, rsmt_correction: str, arms: tuple[str, ...] | list[str] = ()
                               ) -> tuple[str, ...]:
    """The learned methods of a table whose last frame is set to the target by the correction.

    ``ours_correction`` / ``rsmt_correction``: ``sampler.target_correction`` of the headline
    generator and of RSMT; an arm's own override wins for that arm, and ``ours_predictor``
    shares the headline generator (and so its correction).
    """
    out = []
    if ours_correction != "none":
        out.append("ours")
    if rsmt_correction != "none":
        out.append("rsmt")
    for name in arms:
        a = arm_spec(name)
        base = ours_correction if a.trains == "ours" else rsmt_correction
        if a.overrides.get("sampler", {}).get("target_correction", base) != "none":
            out.append(name)
    return tuple(out)


def headline_text(target_correction: str, foot_lock: bool, context_frames: int) -> str:
    """Which configuration Table I's row "ours" is: the profile's generator with the inference defaults."""
    return (f"the generator this profile trains with the inference defaults of `quadgen generate`: "
            f"sampler.target_correction={target_correction} (in training and at inference), inference.foot_lock "
            f"{'on' if foot_lock else 'off'}; its phases come from the PAE on the {context_frames} context frames "
            "only, as for RSMT (`quadgen generate --context N` instead runs the PAE over the whole start clip). "
            "`quadgen generate` without --context takes the first phase from the phase predictor: that is the row "
            "'ours, phase predictor' (evaluation.table1_arms: ours_predictor), which still gives the sampler the "
            "same context frames.")
