"""One AMP policy per (gait, data arm, seed): build its data, its environment, train, export.

The library function behind ``quadgen run amp``; the Prefect task around it
only adds caching and MLflow. A policy's directory holds::

    policy.json            what was trained on what (gait, arm, seed, clip counts,
                           command ranges, the environment config, iterations)
    checkpoints/model_<it>.pt   rsl-rl checkpoints with the discriminator (resume point)
    export/policy.pt       TorchScript actor (observation normaliser inside)
    export/policy.onnx     the same actor as ONNX
    history.json           per-iteration scalars (learning curves)

Data arms (the paper's comparison): ``mocap`` uses the gait's expert clips
only (its training clips, plus the tripod's real test clip, less every clip the
feasibility gate of data prep failed; every arm's added clips pass the same gate); ``generated`` adds the generator's in-between clips of the gait;
the controls ``timescaled`` (the mocap replayed faster and slower) and
``lerp`` (linear in-betweens between the generated clips' ends) add as many
speeds without a generator (:mod:`quadgen.data.controls`).
The commands a gait is trained on span the forward speeds and yaw rates of the expert clips the
policy is given, outside a floor that makes standing a poor answer (:func:`expert_commands`).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from quadgen.data.clip import MotionClip
from quadgen.data.controls import linear_inbetween, time_scaled_clips
from quadgen.data.feasibility.gate import gate_clips
from quadgen.data.formats import read_clip
from quadgen.metrics.locomotion import mean_swing_time
from quadgen.rl.config import rl_train_config
from quadgen.rl.export import export_policy, load_policy
from quadgen.rl.motion_library import MotionLibrary, group_share_weights
from quadgen.rl.runner import MemoryLogWriter, make_runner, train
from quadgen.sim.config import CommandConfig, EnvConfig
from quadgen.sim.env import LocomotionEnv
from quadgen.sim.registry import make_backend, resolve_training_backend
from quadgen.stages.config import AmpConfig
from quadgen.utils.io import atomic_write_json, read_json_document
from quadgen.utils.schema import build_component
from quadgen.vocabulary import ARMS_FROM_GENERATED

POLICY_DOC = "policy.json"
POLICY_FORMAT = "quadgen.amp_policy_run"


@dataclass(frozen=True)
class PolicyJob:
    gait: str
    arm: str
    seed: int

    @property
    def name(self) -> str:
        return f"{self.gait}-{self.arm}-s{self.seed}"


def policy_jobs(amp: AmpConfig) -> list[PolicyJob]:
    return [PolicyJob(g, a, s) for g in amp.gaits for a in amp.arms for s in amp.gait_seeds(g)]


def expert_commands(library: MotionLibrary, margin: float, commands: CommandConfig) -> dict[str, Any]:
    """The command ranges of a policy from the expert frames it is given (``library``, as it samples them).

    * vx: the 10-90 % forward speeds widened by ``margin``, on one side of the floor
      ``commands.min_forward_speed`` (forward, unless the data go mostly backward): a range reaching
      into (-floor, floor) starts at the floor, one below it is the floor alone. A floor of 0 keeps
      the widened quantile range as it is.
    * curriculum start: the 25-75 % forward speeds (``CommandConfig`` clips it into the vx range).
    * yaw rate: the 10-90 % yaw rates, widened to hold 0 and clipped into ``commands.yaw_rate``
      (the configured bound).

    Returns ``{"lin_vel_x", "curriculum_start", "yaw_rate", "expert"}``, ``expert`` holding the
    quantiles they came from (for policy.json)."""
    q = library.velocity_quantiles((0.1, 0.25, 0.75, 0.9))
    vx10, vx25, vx75, vx90 = (round(v, 4) for v in q["vx"])
    yaw10, _, _, yaw90 = (round(v, 4) for v in q["yaw_rate"])
    lo, hi = vx10 - margin, vx90 + margin
    floor = commands.min_forward_speed
    if floor > 0:
        if hi >= -lo:  # forward
            lo, hi = max(lo, floor), max(hi, floor)
        else:
            lo, hi = min(lo, -floor), min(hi, -floor)
    bound_lo, bound_hi = commands.yaw_rate
    yaw = (min(max(min(yaw10, 0.0), bound_lo), bound_hi), max(min(max(yaw90, 0.0), bound_hi), bound_lo))
    return {"lin_vel_x": (round(lo, 4), round(hi, 4)), "curriculum_start": (vx25, vx75),
            "yaw_rate": tuple(round(v, 4) for v in yaw),
            "expert": {"vx_quantiles_10_25_75_90": [vx10, vx25, vx75, vx90], "yaw_rate_quantiles_10_90": [yaw10, yaw90],
                       "margin": margin, "min_forward_speed": floor, "stand_share": commands.stand_share,
                       "yaw_rate_bound": [bound_lo, bound_hi]}}


def env_config(amp: AmpConfig, gait_speed_range: tuple[float, float] | None = None, num_envs: int | None = None,
               swing_time_s: float | None = None, curriculum_start: tuple[float, float] | None = None,
               yaw_rate: tuple[float, float] | None = None):
    """The training environment: ``amp.env`` overrides, ``amp.num_envs``, the gait's forward speeds,
    the command curriculum's start range, the yaw-rate range (:func:`expert_commands`) and, unless
    ``amp.env.rewards.feet_air_time_target`` is given, the gait's swing time as the
    ``feet_air_time`` target. Values given in ``amp.env`` win over the gait's, except the yaw-rate
    range: given there it is the bound :func:`expert_commands` clips the data's into."""
    values = amp.env.model_dump(mode="json")  # the keys given in amp.env
    values["num_envs"] = int(num_envs or amp.num_envs)
    if gait_speed_range is not None:
        commands = values.setdefault("commands", {})
        commands.setdefault("lin_vel_x", list(gait_speed_range))
    if curriculum_start is not None:
        values.setdefault("commands", {}).setdefault("curriculum_start", list(curriculum_start))
    if yaw_rate is not None:
        values.setdefault("commands", {})["yaw_rate"] = list(yaw_rate)
    if swing_time_s is not None and math.isfinite(swing_time_s) and swing_time_s > 0:
        values.setdefault("rewards", {}).setdefault("feet_air_time_target", round(float(swing_time_s), 4))
    return build_component(EnvConfig, values, "amp.env")


def train_config(amp: AmpConfig, seed: int, device: str | None = None):
    """PPO + AMP settings of a policy; ``device``: where the update runs (default ``amp.device``)."""
    values = amp.algorithm.model_dump(mode="json")  # the keys given in amp.algorithm
    values.update({"max_iterations": amp.iterations, "save_interval": amp.save_interval, "seed": seed,
                   "device": amp.device if device is None else device})
    return rl_train_config(values, "amp.algorithm")


def generated_clips(generated_dir: str | Path | None, gait: str, robot: str) -> list[MotionClip]:
    """The generator's in-between clips of ``gait`` (AMP JSON files of ``quadgen generate dataset``)."""
    if generated_dir is None:
        return []
    folder = Path(generated_dir) / gait
    files = sorted(folder.glob("*.json")) if folder.is_dir() else []
    return [read_clip(f, robot=robot) for f in files]


def _gated(clips: list[MotionClip], dataset, job: PolicyJob, what: str,
           tally: dict[str, Any] | None = None) -> list[MotionClip]:
    """``clips`` that pass the feasibility gate data prep ran with (all of them for a dataset never gated).
    ``tally`` (when given) gets the arm's candidates, passed clips and the names left out."""
    cfg = dataset.feasibility_config()
    if cfg is None or not clips:
        if tally is not None:
            tally.update(candidates=len(clips), passed=len(clips), left_out=[])
        return clips
    kept, results = gate_clips(clips, job.gait, cfg)
    failed = [r for r in results if not r.passed]
    if tally is not None:
        tally.update(candidates=len(clips), passed=len(kept), left_out=[r.clip for r in failed])
    if failed:
        print(f"[amp] {job.name}: {len(kept)} of {len(clips)} {what} clips pass the feasibility gate; left out: "
              + ", ".join(f"{r.clip} ({';'.join(r.failed)})" for r in failed[:5])
              + (f" and {len(failed) - 5} more" if len(failed) > 5 else ""), flush=True)
    return kept


def arm_clips(dataset, job: PolicyJob, generated_dir: str | Path | None, policy_dt: float,
              amp: AmpConfig | None = None, tally: dict[str, Any] | None = None) -> list[MotionClip]:
    """The clips ``job.arm`` adds to the gait's expert mocap (none for ``mocap``), those that pass the
    feasibility gate (data prep's thresholds: :meth:`GaitDataset.feasibility_config`); ``tally`` gets the
    gate's counts of the added clips."""
    min_duration = 2 * policy_dt  # a clip must hold one (s, s') pair
    if job.arm == "mocap":
        return []
    if job.arm == "timescaled":
        factors = amp.timescale_factors if amp is not None else AmpConfig().timescale_factors
        scaled = time_scaled_clips(dataset.expert_clips(job.gait), factors, min_duration_s=min_duration)
        return _gated(scaled, dataset, job, "time-scaled", tally)
    if job.arm not in ARMS_FROM_GENERATED:
        raise ValueError(f"{job.name}: unknown data arm {job.arm!r}")
    extra = [c for c in generated_clips(generated_dir, job.gait, dataset.robot) if c.duration >= min_duration]
    if not extra:
        raise ValueError(f"{job.name}: the {job.arm} arm needs generated clips of {job.gait!r} in {generated_dir}")
    extra = [linear_inbetween(c) for c in extra] if job.arm == "lerp" else extra
    kept = _gated(extra, dataset, job, job.arm, tally)
    if not kept:
        # not an error: the arm's data is what the generator made, and none of it is a gait a robot can perform.
        # The policy then imitates the mocap alone, and policy.json / the report's expert table say so.
        print(f"[amp] {job.name}: none of the {len(extra)} {job.arm} clips of {job.gait!r} passes the feasibility "
              "gate (data.feasibility): this policy imitates the gait's mocap alone", flush=True)
    return kept


def motion_library(dataset, job: PolicyJob, generated_dir: str | Path | None, policy_dt: float, device="cpu",
                   amp: AmpConfig | None = None, tally: dict[str, Any] | None = None):
    """The expert data of ``job``: the gait's expert mocap (:meth:`GaitDataset.expert_clips`: its training
    clips, plus its real test clips for the gaits of ``data.dataset.expert_real_test_gaits``, less those the
    feasibility gate failed) plus the arm's clips, those at ``amp.added_clip_share`` of the samples.
    Returns (library, number of added clips); ``library.clip_names`` lists every clip used."""
    mocap = dataset.expert_clips(job.gait)
    if not mocap:
        raise ValueError(f"{job.name}: no expert clip of {job.gait!r} passes the feasibility gate "
                         f"(left out: {dataset.expert_left_out(job.gait)}); see feasibility_gate.md beside the dataset")
    added: dict[str, Any] = {}
    extra = arm_clips(dataset, job, generated_dir, policy_dt, amp, added)
    if tally is not None:  # the feasibility gate's figures of this job's expert data, for policy.json
        tally.update(mocap_passed=len(mocap), mocap_left_out=dataset.expert_left_out(job.gait),
                     added_candidates=added.get("candidates", 0), added_passed=added.get("passed", 0),
                     added_left_out=added.get("left_out", []))
    weights = group_share_weights(mocap, extra, amp.added_clip_share) if amp is not None and extra else None
    return MotionLibrary(mocap + extra, policy_dt, weights=weights, device=device), len(extra)


def _recording_writer(inner=None):
    """A LogWriter that keeps every scalar (for the learning-curve figure) and forwards all to ``inner``."""
    class RecordingLogWriter(MemoryLogWriter):
        def add_scalar(self, tag, scalar_value, global_step) -> None:
            super().add_scalar(tag, scalar_value, global_step)
            if inner is not None:
                inner.add_scalar(tag, scalar_value, global_step)

        def flush(self) -> None:
            if inner is not None and hasattr(inner, "flush"):
                inner.flush()

        def store_config(self, env_cfg, train_cfg) -> None:
            if inner is not None:
                inner.store_config(env_cfg, train_cfg)

        def stop(self) -> None:
            if inner is not None:
                inner.stop()

    return RecordingLogWriter()


def train_policy(job: PolicyJob, dataset, amp: AmpConfig, work_dir: str | Path,
                 generated_dir: str | Path | None = None, writer=None,
                 on_iteration: Callable[[int, dict[str, float]], None] | None = None) -> dict[str, Any]:
    """Train (or resume) the policy of ``job`` in ``work_dir``; returns the ``policy.json`` document."""
    work = Path(work_dir)
    amp = amp.for_gait(job.gait)  # amp.env_by_gait.<gait> merged onto amp.env

    base = env_config(amp)  # the gait's amp.env alone: the policy step, the command floor and yaw bound
    gate: dict[str, Any] = {}
    library, n_generated = motion_library(dataset, job, generated_dir, base.step_dt, amp=amp, tally=gate)
    commands = expert_commands(library, amp.command_margin, base.commands)
    ecfg = env_config(amp, commands["lin_vel_x"], swing_time_s=mean_swing_time(dataset.clips(job.gait, "train")),
                      curriculum_start=commands["curriculum_start"], yaw_rate=commands["yaw_rate"])
    # mixed placement: rollouts (mjwarp) and the update on the device; evaluation stays in CPU simulators
    backend, device, note = resolve_training_backend(amp.backend, amp.device)
    if note:
        print(f"[amp] {note}", flush=True)
    env = LocomotionEnv(ecfg, backend=make_backend(backend, ecfg, device, amp.mjwarp), reference=library,
                        device=device if backend == "mjwarp" else "cpu", seed=job.seed)
    try:
        rcfg = train_config(amp, job.seed, device)
        recorder = _recording_writer(writer)
        runner = make_runner(env, library, rcfg, work / "checkpoints", writer=recorder)
        result = train(runner, amp.iterations, resume_from=work / "checkpoints",
                       init_at_random_ep_len=rcfg.init_at_random_ep_len)
        paths = export_policy(runner, work / "export")
    finally:
        env.close()
    if recorder.history:
        atomic_write_json(work / "history.json", recorder.history)
    doc = {
        "format": POLICY_FORMAT,
        "gait": job.gait, "arm": job.arm, "seed": job.seed, "robot": ecfg.robot,
        "simulator": {"backend": backend, "device": device},
        "expert": {"clips": library.num_clips, "clip_names": list(library.clip_names), "added_clips": n_generated,
                   "generated_clips": n_generated if job.arm == "generated" else 0,
                   "added_clip_share": amp.added_clip_share if n_generated else 0.0,
                   "seconds": round(float(library.total_duration), 3), "gate": gate},
        "command_ranges": {"lin_vel_x": list(ecfg.commands.lin_vel_x), "lin_vel_y": list(ecfg.commands.lin_vel_y),
                           "yaw_rate": list(ecfg.commands.yaw_rate)},
        "commands_from_expert": commands["expert"],
        "env": json.loads(json.dumps(dataclasses.asdict(ecfg))),
        "train": json.loads(json.dumps(dataclasses.asdict(rcfg))),
        "iterations_done": result["iterations_done"],
        "resumed_from": result["resumed_from"],
        "checkpoint": Path(result["checkpoint"]).relative_to(work).as_posix() if result["checkpoint"] else None,
        "export": {k: Path(p).relative_to(work).as_posix() for k, p in paths.items()},
        "train_seconds": round(result["seconds"], 2),
    }
    atomic_write_json(work / POLICY_DOC, doc)
    return doc


def read_policy_doc(policy_dir: str | Path) -> dict[str, Any]:
    return read_json_document(Path(policy_dir) / POLICY_DOC, POLICY_FORMAT)


def load_trained_policy(policy_dir: str | Path, policy_file: str | Path | None = None):
    """(policy callable obs (N, 48) -> actions (N, 12), its document, its env config).

    ``policy_file``: run this exported file (TorchScript ``.pt`` or ``.onnx``) instead of the directory's
    TorchScript export."""
    doc = read_policy_doc(policy_dir)
    policy = load_policy(Path(policy_file) if policy_file else Path(policy_dir) / doc["export"]["torchscript"])
    ecfg = build_component(EnvConfig, doc["env"], "env", str(Path(policy_dir) / POLICY_DOC))
    return policy, doc, ecfg


