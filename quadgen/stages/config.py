"""Profiles: every number a user may change, validated before any work starts.

A profile is a YAML file in ``configs/`` (``smoke``, ``cpu``, ``paper``) that
overrides the embedded defaults below; the defaults alone are a complete,
valid configuration. Loading merges defaults <- profile file <- ``--set``
overrides, then validates the result with pydantic: an unknown key, a value
of the wrong type or out of its range fails with :class:`ConfigError` naming
the file (or ``--set KEY``) and the dotted key, before anything is read or
written.

Each component owns its config type (a dataclass with its defaults and value
ranges beside the code that uses it: ``RetargetConfig``, ``GeneratorConfig``,
``EnvConfig``, ...); this module composes them into one schema. The numbers of
a profile (network sizes, step counts, trainer settings) live in its YAML file;
the code keeps the schema and the defaults. Sections that are applied on top of
values computed per policy (``amp.env``, ``amp.algorithm``, ``policy_eval.env``)
and RSMT, whose budget follows the generator's, are typed overlays
(:func:`quadgen.utils.schema.overlay_model`): every key is checked against the
component's schema, and only the keys given are applied.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import re
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, create_model, model_validator

from quadgen.baselines.config import RSMTConfig, rsmt_from_generator
from quadgen.data.config import DatasetConfig, GaitConfig, RetargetConfig, SplitConfig, TripodAugmentConfig
from quadgen.data.feasibility.config import CommandRange, FeasibilityConfig, GaitChecks
from quadgen.errors import ConfigError
from quadgen.evaluation.config import ClaimsConfig, EpisodeConfig, StabilityConfig, SweepConfig
from quadgen.evaluation.targets import AmpTargets
from quadgen.metrics.config import InbetweenBenchmarkConfig, IntervalConfig
from quadgen.models.config import FootLockConfig
from quadgen.rl.config import RLTrainConfig
from quadgen.robots.zoo import CONTROLLED_ROBOTS, DEFAULT_ROBOT
from quadgen.sim.config import EnvConfig, MjwarpConfig
from quadgen.stages.ops_config import ClusterConfig, Schedules, ServicesConfig
from quadgen.training.config import GeneratorConfig
from quadgen.utils.mapping import deep_merge
from quadgen.utils.safe_files import UnsafePathError, read_text_file
from quadgen.utils.schema import Device, Overlay, Seed, build_component, format_errors, overlay_model
from quadgen.vocabulary import ARMS, ARMS_FROM_GENERATED, FOOT_NAMES, GAITS, PROFILES, SIMULATORS, TABLE1_ARMS

__all__ = ["ARMS", "ARMS_FROM_GENERATED", "ConfigError", "PROFILES", "QuadgenConfig", "build_component",
           "generator_profile", "load_config", "rsmt_profile"]

REPO_ROOT = Path(__file__).resolve().parents[2]
#: Profiles of the generator and RSMT only (``configs/tiny.yaml``: the test suite's trainings).
TRAINING_PROFILES = ("tiny", *PROFILES)


class Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True, allow_inf_nan=False)


def _tracking_uri(value: str) -> str:
    """Empty (the embedded store), a path, or a file:, sqlite:, http(s): or databricks URI."""
    scheme = re.match(r"^([a-zA-Z][a-zA-Z0-9+.-]*):", value)
    if value and scheme and len(scheme.group(1)) > 1 and scheme.group(1).lower().split("+")[0] not in (
            "file", "sqlite", "http", "https", "databricks", "postgresql", "mysql"):
        raise ValueError("expected a path or a file:, sqlite:, http(s):, databricks, postgresql or mysql URI")
    return value


class PathsConfig(Section):
    #: Motion data directory. Empty: $QUADGEN_DATA_DIR, else ``../shared/mocap`` beside the repo.
    data_dir: str = ""
    #: Root under which every flow writes ``<run_root>/<profile>/<stage>/<key>/``.
    run_root: str = "runs"
    #: Where ``quadgen report`` writes tables and figures: ``<reports_dir>/<profile>/``.
    reports_dir: str = "reports"


class TrackingConfig(Section):
    #: MLflow tracking URI. Empty: an embedded SQLite store ``<run_root>/mlflow.db``.
    tracking_uri: Annotated[str, AfterValidator(_tracking_uri)] = ""
    experiment_prefix: str = "quadgen"
    log_artifacts: bool = True
    #: Register trained models in the MLflow model registry as ``<prefix>-<model>-<profile>``.
    register_models: bool = True


class DownloadConfig(Section):
    #: Base URL of a mirror laid out like the data directory (``<base>/amp_a1/trot0.txt``).
    base_url: str = ""
    #: Total seconds one attempt at one file may take (not per read: a trickling server is cut off too).
    timeout_s: float = Field(default=60.0, gt=0)
    retries: int = Field(default=3, ge=0)


def per_gait(name: str, hint: Any) -> type[Overlay]:
    """A section with one optional key per gait (``gallop``, ``tripod``, ...) of type ``hint``; unknown
    gaits are refused by name, and ``model_dump()`` gives only the gaits set."""
    return create_model(name, __base__=Overlay, **{g: (hint | None, None) for g in GAITS})


FeasibilityChecks = per_gait("FeasibilityChecks", overlay_model(GaitChecks))
FeasibilityCommands = per_gait("FeasibilityCommands", overlay_model(CommandRange))
GaitSeeds = per_gait("GaitSeeds", Annotated[list[Seed], Field(min_length=1)])
GaitEnvs = per_gait("GaitEnvs", overlay_model(EnvConfig))


class FeasibilitySection(Overlay):
    """``data.feasibility``: keys given on top of :class:`FeasibilityConfig`'s defaults, each range-checked
    here and the whole built once more (:meth:`FeasibilityConfig.from_mapping`) before any work."""

    checks: FeasibilityChecks | None = None  # type: ignore[valid-type]
    commands: FeasibilityCommands | None = None  # type: ignore[valid-type]
    lifted_foot: Literal[FOOT_NAMES] | None = None
    smooth_s: Annotated[float, Field(ge=0)] | None = None
    joint_limit_tolerance: Annotated[float, Field(ge=0)] | None = None

    @model_validator(mode="after")
    def _builds(self) -> "FeasibilitySection":
        FeasibilityConfig.from_mapping(self.model_dump(mode="json"), "data.feasibility")
        return self


class DataConfig(Section):
    #: a robot of the zoo that quadgen trains for (quadgen.robots.zoo.CONTROLLED_ROBOTS).
    robot: Literal[CONTROLLED_ROBOTS] = DEFAULT_ROBOT
    fps: float = Field(default=30.0, gt=0, le=1000)
    #: Raw dog takes to retarget (names like ``run04``); empty list: every take found.
    takes: list[str] = Field(default_factory=list)
    #: Use the robot clips of the data directory that fit the robot (AlienGo clips; A1 clips for the A1).
    use_robot_clips: bool = True
    retarget: RetargetConfig = Field(default_factory=RetargetConfig)
    gait: GaitConfig = Field(default_factory=GaitConfig)
    split: SplitConfig = Field(default_factory=SplitConfig)
    augment: TripodAugmentConfig = Field(default_factory=TripodAugmentConfig)
    dataset: DatasetConfig = Field(default_factory=DatasetConfig)
    #: The feasibility gate of the AMP expert clips (quadgen.data.feasibility.FeasibilityConfig: ``checks``
    #: per gait, ``commands`` per gait, ``lifted_foot``, ``smooth_s``, ``joint_limit_tolerance``); keys not
    #: given keep the defaults, and each gait's yaw-rate command is ``amp.env.commands.yaw_rate`` unless set.
    feasibility: FeasibilitySection = Field(default_factory=FeasibilitySection)
    download: DownloadConfig = DownloadConfig()


def _unique_arms(arms: list[str]) -> list[str]:
    repeated = sorted({a for a in arms if arms.count(a) > 1})
    if repeated:
        raise ValueError(f"each arm at most once; repeated: {', '.join(repeated)}")
    return arms


class EvaluationConfig(Section):
    #: Frames generated by the exported (MLflow) generator model per call.
    export_frames: int = Field(default=40, ge=1)
    #: The in-between benchmark.
    inbetween: InbetweenBenchmarkConfig = Field(default_factory=InbetweenBenchmarkConfig)
    #: Seeds of the Table I comparison (each trains ours and RSMT once).
    table1_seeds: list[Seed] = Field(default_factory=lambda: [0], min_length=1)
    #: Transition length of Table I; empty: the mean over the benchmark's lengths.
    table1_length: int | None = Field(default=None, ge=1)
    #: Fair-comparison rows of Table I (quadgen.reports.table1_arms), each trained over
    #: ``table1_seeds`` with the headline's budget: ``rsmt_corrected`` (RSMT with ours'
    #: target correction), ``ours_uncorrected`` (ours without it), ``ours_predictor`` (ours
    #: with the first phase from the phase predictor, as ``quadgen generate`` without --context).
    table1_arms: Annotated[list[Literal[TABLE1_ARMS]], AfterValidator(_unique_arms)] = Field(default_factory=list)


class InferenceConfig(Section):
    """How a trained generator is run (evaluation, ``quadgen generate``); never part of a training key."""

    #: Footskate cleanup after the rollout (quadgen.models.foot_lock); off: the networks' raw motion.
    foot_lock: FootLockConfig = Field(default_factory=FootLockConfig)


Arm = Literal[ARMS]
Gait = Literal[GAITS]


class AmpConfig(Section):
    """AMP policy training (quadgen.rl): one policy per (gait, data arm, seed)."""

    gaits: list[Gait] = Field(default_factory=lambda: list(GAITS), min_length=1)
    #: ``mocap``: the real clips of the gait only; ``generated``: real clips plus the generator's in-between
    #: clips; ``timescaled`` (control): real clips plus the same clips replayed at ``timescale_factors``
    #: x speed; ``lerp`` (control): real clips plus linear in-betweens between the generated clips'
    #: first and last frames (quadgen.data.controls). The added clips of every arm get ``added_clip_share``.
    arms: list[Arm] = Field(default_factory=lambda: ["mocap", "generated", "timescaled"], min_length=1)
    #: Playback speeds of the ``timescaled`` control: 0.5-1.2 x spans the generated arm's speeds
    #: (each gait's 10-90 % data speeds) from its mocap's interquartile speeds.
    timescale_factors: list[Annotated[float, Field(gt=0.0, le=4.0)]] = Field(default_factory=lambda: [0.5, 0.6, 0.7, 0.8, 0.9, 1.1, 1.2], min_length=1)
    seeds: list[Seed] = Field(default_factory=lambda: [0], min_length=1)
    #: Per-gait seed lists that replace ``seeds`` for the gaits named (issue 22's grid: more seeds where
    #: the arm gaps are small, e.g. 5 for trotting and pacing, 3 for gallop and tripod).
    seeds_by_gait: GaitSeeds = Field(default_factory=GaitSeeds)  # type: ignore[valid-type]
    #: Robots simulated at once per policy: the one key for it (``amp.env.num_envs`` is refused; the
    #: default is the environment's own, EnvConfig.num_envs).
    num_envs: int = Field(default=EnvConfig.num_envs, ge=1)
    iterations: int = Field(default=3, ge=1)
    #: Checkpoint every this many iterations (the last good one is always kept).
    save_interval: int = Field(default=50, ge=1)
    #: In-between clips per gait made for the ``generated`` arm (``quadgen generate dataset``).
    generated_per_gait: int = Field(default=8, ge=1)
    generated_frames: tuple[Annotated[int, Field(ge=2)], Annotated[int, Field(ge=2)]] = (30, 60)
    #: Fraction of the expert samples (discriminator pairs and reference resets) drawn from the clips an
    #: arm adds to the mocap (generated, time-scaled, interpolated); the rest from the mocap. Not by
    #: duration: 64 generated clips would otherwise make >98 % of the samples.
    added_clip_share: float = Field(default=0.5, ge=0.0, le=1.0)
    #: Commands of a gait span the forward speeds its data covers (10-90 % quantiles), widened by this (m/s).
    command_margin: float = Field(default=0.1, ge=0)
    #: Policies trained at once by the local process pool (a cluster uses its own workers).
    max_workers: int = Field(default=1, ge=1)
    #: torch device of the policy update ("cpu", "cuda", "cuda:1"); with ``backend: mjwarp`` also the rollouts'.
    device: Device = "cpu"
    #: Simulator of the training rollouts: ``mujoco`` (CPU cores), ``mjwarp`` (MuJoCo Warp on ``device``,
    #: the ``gpu`` extra), ``auto`` (mjwarp on CUDA when a GPU and the extra are there, else mujoco on the
    #: CPU, saying so). Evaluation always runs in CPU MuJoCo and PyBullet.
    backend: Literal["mujoco", "mjwarp", "auto"] = "mujoco"
    #: MuJoCo Warp settings.
    mjwarp: MjwarpConfig = Field(default_factory=MjwarpConfig)
    #: Overrides of the environment (EnvConfig); ``num_envs`` and, unless given here, the gait's
    #: command range, curriculum start and swing time come from the policy job.
    env: overlay_model(EnvConfig) = Field(default_factory=overlay_model(EnvConfig))
    #: Per-gait overrides of ``env``, merged onto it for the gaits named (e.g. the tripod's reward balance);
    #: a gait not named trains on ``env`` alone, and its policies' cache keys do not depend on this section.
    env_by_gait: GaitEnvs = Field(default_factory=GaitEnvs)  # type: ignore[valid-type]
    #: Overrides of PPO + AMP (RLTrainConfig); iterations, save interval, seed and device come from above.
    algorithm: overlay_model(RLTrainConfig) = Field(default_factory=overlay_model(RLTrainConfig))

    def gait_seeds(self, gait: str) -> list[int]:
        """The policy seeds trained for ``gait``."""
        return list(getattr(self.seeds_by_gait, gait, None) or self.seeds)

    def for_gait(self, gait: str) -> AmpConfig:
        """This config as the policies of ``gait`` see it: ``env_by_gait.<gait>`` merged onto ``env``
        (nested keys one by one), ``env_by_gait`` itself emptied."""
        over = getattr(self.env_by_gait, gait, None)
        update: dict[str, Any] = {"env_by_gait": GaitEnvs()}
        if over is not None:
            merged = deep_merge(self.env.model_dump(mode="json"), over.model_dump(mode="json"))
            update["env"] = type(self.env).model_validate(merged)
        return self.model_copy(update=update)


class PolicyEvalConfig(Section):
    """Cross-simulator evaluation of the trained policies (quadgen.evaluation)."""

    simulators: list[Literal[SIMULATORS]] = Field(default_factory=lambda: list(SIMULATORS), min_length=1)
    #: The command sweep.
    sweep: SweepConfig = Field(default_factory=SweepConfig)
    #: Overrides of the evaluation environment, applied on the policy's training environment
    #: (randomisation off unless set here).
    env: overlay_model(EnvConfig) = Field(default_factory=overlay_model(EnvConfig))
    #: The tracking experiment of the paper's claims.
    claims: ClaimsConfig = Field(default_factory=ClaimsConfig)
    #: How each evaluation episode starts and is randomised (sweep, tracking and stability alike).
    episodes: EpisodeConfig = Field(default_factory=EpisodeConfig)
    #: The stability thresholds of the paper's claims (push, friction, payload searches).
    stability: StabilityConfig = Field(default_factory=StabilityConfig)
    #: The intervals and tests of the arm verdicts (and the alpha of the thresholds' Wilson intervals).
    statistics: IntervalConfig = Field(default_factory=IntervalConfig)


class ReportConfig(Section):
    """``quadgen report build``: what the report draws beyond the tables."""

    #: Gaits whose generated clip and policy rollout get a filmstrip.
    filmstrip_gaits: list[Gait] = Field(default_factory=lambda: ["trotting"])
    #: ``auto``: MuJoCo offscreen rendering when an OpenGL backend works, else a stick figure from the FK.
    filmstrip_method: Literal["auto", "mujoco", "stick"] = "auto"
    #: ``quadgen report amp``: the thresholds its targets table checks each policy against.
    amp_targets: AmpTargets = Field(default_factory=AmpTargets)


class GenerateConfig(Section):
    """``quadgen generate``: bounds and progress of one in-between motion."""

    #: Upper bound of ``--frames`` (the generation is autoregressive, ~20 ms a frame on one CPU core).
    max_frames: int = Field(default=3000, ge=1, le=1_000_000)
    #: Seconds between progress lines (rate, ETA) of a generation that takes longer than this.
    progress_every_s: float = Field(default=5.0, gt=0, le=3600)


class QuadgenConfig(Section):
    profile: Literal[PROFILES] = "smoke"
    seed: Seed = 0
    paths: PathsConfig = PathsConfig()
    tracking: TrackingConfig = TrackingConfig()
    data: DataConfig = DataConfig()
    #: The generator's networks, trainers and losses. Trainer seeds are offsets: a run at
    #: ``seed: s`` trains with ``10 * s + offset`` (:func:`generator_config`).
    generator: GeneratorConfig = Field(default_factory=GeneratorConfig)
    #: RSMT's own recipe on top of the generator's budget (quadgen.baselines.rsmt.rsmt_from_generator).
    rsmt: overlay_model(RSMTConfig) = Field(default_factory=overlay_model(RSMTConfig))
    evaluation: EvaluationConfig = EvaluationConfig()
    inference: InferenceConfig = InferenceConfig()
    amp: AmpConfig = AmpConfig()
    policy_eval: PolicyEvalConfig = PolicyEvalConfig()
    report: ReportConfig = ReportConfig()
    #: Local Prefect and MLflow servers (``quadgen services up``).
    services: ServicesConfig = ServicesConfig()
    #: Scheduled flow runs that ``quadgen serve`` registers.
    schedules: Schedules = Field(default_factory=list)
    #: Where fan-out tasks run: local processes, or a Dask / Ray cluster.
    cluster: ClusterConfig = ClusterConfig()
    generate: GenerateConfig = GenerateConfig()

    # ------------------------------------------------------------- derived
    def data_dir(self) -> Path:
        if self.paths.data_dir:
            return Path(self.paths.data_dir).expanduser().resolve()
        env = os.environ.get("QUADGEN_DATA_DIR")
        if env:
            return Path(env).expanduser().resolve()
        return (REPO_ROOT.parent / "shared" / "mocap").resolve()

    def run_root(self) -> Path:
        root = Path(self.paths.run_root).expanduser()
        return (root if root.is_absolute() else Path.cwd() / root).resolve()

    def stage_dir(self, stage: str) -> Path:
        return self.run_root() / self.profile / stage

    def reports_dir(self) -> Path:
        root = Path(self.paths.reports_dir).expanduser()
        return (root if root.is_absolute() else Path.cwd() / root).resolve() / self.profile

    def tracking_uri(self) -> str:
        if self.tracking.tracking_uri:
            return self.tracking.tracking_uri
        return f"sqlite:///{self.run_root() / 'mlflow.db'}"

    def section_hash(self, *sections: str) -> str:
        """Stable hash of the named sections: the cache key of a stage. With none, the hash
        of everything that decides results (not ``services``, ``schedules``, ``cluster``:
        where and when a flow runs does not change what it computes)."""
        payload = self.model_dump(mode="json")
        if sections:
            payload = {name: payload[name] for name in sections}
        else:
            for name in ("services", "schedules", "cluster"):
                payload.pop(name, None)
        text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------- loading
def config_dir() -> Path:
    return Path(os.environ.get("QUADGEN_CONFIG_DIR", REPO_ROOT / "configs"))


def parse_override(text: str) -> dict[str, Any]:
    """``data.fps=60`` -> ``{"data": {"fps": 60}}`` (the value parsed as YAML)."""
    if "=" not in text:
        raise ConfigError(f"--set {text}: expected KEY=VALUE, e.g. data.fps=60")
    key, raw = text.split("=", 1)
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        raise ConfigError(f"--set {key.strip()}: value is not valid YAML: {str(exc).splitlines()[0]}") from None
    out: dict[str, Any] = value
    for part in reversed(key.strip().split(".")):
        if not part:
            raise ConfigError(f"--set {key.strip()}: empty key part")
        out = {part: out}
    return out


#: bytes a profile file may have (the shipped ones are under 20 kB)
MAX_PROFILE_BYTES = 4 * 2**20


def _yaml_problem(exc: yaml.YAMLError) -> str:
    """One line of a YAML error: the problem and where (PyYAML's own message spans 4-7 lines)."""
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    context = getattr(exc, "context", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    return f"{problem}{where}{f' ({context})' if context else ''}"


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a key given twice in one mapping: the later one would silently
    replace the earlier (two ``data:`` blocks in one profile lose the first block's settings)."""

    def construct_mapping(self, node, deep=False):
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} given twice in one mapping", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _read_yaml(path: Path) -> dict[str, Any]:
    if not path.exists():
        raise ConfigError(f"{path}: profile file not found")
    try:
        raw = yaml.load(read_text_file(path, MAX_PROFILE_BYTES, "profile file"), Loader=_UniqueKeyLoader) or {}
    except UnsafePathError as exc:  # a FIFO, a device, too large, not UTF-8
        raise ConfigError(str(exc)) from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {_yaml_problem(exc)}") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: top level must be a mapping, got {type(raw).__name__}")
    return raw


def load_config(
    profile: str = "smoke",
    overrides: list[str] | None = None,
    path: str | Path | None = None,
) -> QuadgenConfig:
    """Load and validate a profile. ``path`` loads a YAML file instead of a named profile.

    A file without a ``generator:`` (``rsmt:``) section trains the generator (RSMT) of the
    named profile's file in :func:`config_dir`."""
    if path is None:
        if profile not in PROFILES:
            raise ConfigError(f"unknown profile '{profile}': choose one of {', '.join(PROFILES)}")
        path = config_dir() / f"{profile}.yaml"
    path = Path(path)
    raw = _read_yaml(path)
    raw.setdefault("profile", profile if path.stem not in PROFILES else path.stem)
    named = config_dir() / f"{raw['profile']}.yaml"
    if ("generator" not in raw or "rsmt" not in raw) and raw["profile"] in PROFILES and named.exists() \
            and named.resolve() != path.resolve():
        own = _read_yaml(named)
        for section in ("generator", "rsmt"):
            if section not in raw and section in own:
                raw[section] = own[section]
    merged = raw
    origins: dict[tuple[str, ...], str] = {}
    for text in overrides or []:
        parsed = parse_override(text)
        merged = deep_merge(merged, parsed)
        key = text.split("=", 1)[0].strip()
        origins[tuple(key.split("."))] = f"--set {key}"
    try:
        cfg = QuadgenConfig.model_validate(merged)
    except ValidationError as exc:
        raise ConfigError(format_errors(str(path), exc, origins=origins)) from None
    _check_derived(cfg, str(path), origins)
    return cfg


def _check_derived(cfg: QuadgenConfig, where: str, origins: dict[tuple[str, ...], str]) -> None:
    """The overlays applied onto whole configs must build (the rules across fields in the
    component's ``__post_init__``): RSMT on the generator's budget, the AMP environment and
    PPO + AMP trainer of a policy, the evaluation environment."""
    def origin(section: str) -> str:
        return next((o for path, o in origins.items() if ".".join(path).startswith(section)), where)

    amp = cfg.amp
    overlays = [("amp.env", amp.env, "amp.num_envs"),
                ("policy_eval.env", cfg.policy_eval.env, "policy_eval.sweep (commands x episodes_per_command)")]
    overlays += [(f"amp.env_by_gait.{g}", getattr(amp.env_by_gait, g), "amp.num_envs")
                 for g in GAITS if getattr(amp.env_by_gait, g, None) is not None]
    for section, overlay, owner in overlays:
        if "num_envs" in overlay.model_fields_set:  # silently replaced by the owner's value otherwise
            raise ConfigError(f"{origin(section)}: key '{section}.num_envs': not used; {owner} sets the number "
                              f"of robots (one value, one key)")
    build_component(EnvConfig, {**amp.env.model_dump(), "num_envs": amp.num_envs}, "amp.env", origin("amp.env"))
    for gait in GAITS:  # each gait's merged environment builds too (its ranges across fields)
        if getattr(amp.env_by_gait, gait, None) is not None:
            section = f"amp.env_by_gait.{gait}"
            build_component(EnvConfig, {**amp.for_gait(gait).env.model_dump(), "num_envs": amp.num_envs}, section,
                            origin(section))
    build_component(RLTrainConfig, {**amp.algorithm.model_dump(), "max_iterations": amp.iterations,
                                    "save_interval": amp.save_interval, "seed": cfg.seed, "device": amp.device},
                    "amp.algorithm", origin("amp.algorithm"))
    build_component(EnvConfig, cfg.policy_eval.env.model_dump(), "policy_eval.env", origin("policy_eval.env"))
    try:
        rsmt_config(cfg)
    except ConfigError as exc:
        raise ConfigError(f"{origin('rsmt')}: {str(exc).split(': ', 1)[-1]}") from None


# ---------------------------------------------------------------- generator and RSMT of a profile
def seeded_generator(gen: GeneratorConfig, seed: int) -> GeneratorConfig:
    """``gen`` with each trainer's seed offset by ``10 * seed`` (the profile gives offsets 1-4), so the
    Table I seeds train four different, reproducible networks each."""
    out = copy.deepcopy(gen)
    for name in ("pae_train", "cmoe_train", "sampler_train", "phase_predictor_train"):
        trainer = getattr(out, name)
        trainer.seed = trainer.seed + 10 * int(seed)
    return out


def generator_config(cfg: QuadgenConfig) -> GeneratorConfig:
    """The generator a run of ``cfg`` trains: the profile's ``generator:`` section at ``cfg.seed``."""
    return seeded_generator(cfg.generator, cfg.seed)


def rsmt_config(cfg: QuadgenConfig) -> RSMTConfig:
    """RSMT of a run of ``cfg``: the generator's budget with the ``rsmt:`` recipe applied."""
    try:
        return rsmt_from_generator(generator_config(cfg), cfg.rsmt.model_dump())
    except (TypeError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"config: key 'rsmt': {exc}") from None


def with_section_overrides(cfg: QuadgenConfig, section: str, overrides: dict[str, Any]) -> QuadgenConfig:
    """``cfg`` with the nested ``overrides`` merged onto its ``section`` (``generator`` or ``rsmt``), validated
    like a profile (a Table I arm, :mod:`quadgen.reports.table1_arms`)."""
    if section not in ("generator", "rsmt"):
        raise ValueError(f"with_section_overrides: section must be 'generator' or 'rsmt', got {section!r}")
    merged = deep_merge(cfg.model_dump(), {section: dict(overrides)})
    try:
        out = QuadgenConfig.model_validate(merged)
    except ValidationError as exc:
        raise ConfigError(format_errors(f"table1 arm ({section})", exc)) from None
    _check_derived(out, f"table1 arm ({section})", {})
    return out


def _training_sections(name: str, kind: str = "generator") -> dict[str, Any]:
    if name not in TRAINING_PROFILES:
        raise ConfigError(f"unknown {kind} profile '{name}': choose one of {', '.join(TRAINING_PROFILES)}")
    return _read_yaml(config_dir() / f"{name}.yaml")


def generator_profile(name: str, seed: int = 0, overrides: dict[str, Any] | None = None) -> GeneratorConfig:
    """The ``generator:`` section of ``configs/<name>.yaml`` (``tiny``: the test suite's, ``smoke``,
    ``cpu``, ``paper``) with ``overrides`` (a nested mapping) merged on, at ``seed``."""
    path = config_dir() / f"{name}.yaml"
    values = deep_merge(_training_sections(name).get("generator", {}), dict(overrides or {}))
    return seeded_generator(build_component(GeneratorConfig, values, "generator", str(path)), seed)


def rsmt_profile(name: str, seed: int = 0, overrides: dict[str, Any] | None = None,
                 generator_overrides: dict[str, Any] | None = None) -> RSMTConfig:
    """RSMT of ``configs/<name>.yaml``: the budget of :func:`generator_profile` (with
    ``generator_overrides``) and the file's ``rsmt:`` recipe with ``overrides`` merged on."""
    path = config_dir() / f"{name}.yaml"
    recipe = deep_merge(_training_sections(name, "RSMT").get("rsmt", {}), dict(overrides or {}))
    model = overlay_model(RSMTConfig)
    try:
        recipe = model.model_validate(recipe).model_dump()
    except ValidationError as exc:
        raise ConfigError(format_errors(str(path), exc, prefix=("rsmt",))) from None
    try:
        return rsmt_from_generator(generator_profile(name, seed, generator_overrides), recipe)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"{path}: key 'rsmt': {exc}") from None


def component_configs(cfg: QuadgenConfig) -> dict[str, Any]:
    """Every component config of ``cfg`` with its defaults filled in, by dotted key."""
    return {
        "data.retarget": cfg.data.retarget,
        "data.gait": cfg.data.gait,
        "data.split": cfg.data.split,
        "data.augment": cfg.data.augment,
        "data.dataset": cfg.data.dataset,
        "evaluation.inbetween": cfg.evaluation.inbetween,
        "policy_eval.sweep": cfg.policy_eval.sweep,
        "policy_eval.env": build_component(EnvConfig, cfg.policy_eval.env.model_dump(), "policy_eval.env"),
        "amp.mjwarp": cfg.amp.mjwarp,
        "policy_eval.claims": cfg.policy_eval.claims,
        "policy_eval.episodes": cfg.policy_eval.episodes,
        "policy_eval.stability": cfg.policy_eval.stability,
        "policy_eval.statistics": cfg.policy_eval.statistics,
    }
