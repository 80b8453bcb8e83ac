"""Find trained artefacts from what a user types: a path, ``latest``, or an MLflow run id."""

from __future__ import annotations

import json
from pathlib import Path

import mlflow
from mlflow.tracking import MlflowClient

from quadgen.errors import QuadgenError
from quadgen.stages.config import QuadgenConfig


class NotFound(QuadgenError):
    """What the user named (a path, ``latest``, a run id) leads to no finished output."""


def completed_outputs(cfg: QuadgenConfig, stage: str, marker: str) -> list[Path]:
    """Finished stage directories holding ``marker``, newest first, of this profile only (``latest`` under
    ``--profile cpu`` never means a smoke generator)."""
    root = cfg.stage_dir(stage)
    found = [p.parent for p in root.glob(f"*/{marker}") if (p.parent / "_SUCCESS").exists()]
    return sorted(found, key=lambda p: (p / "_SUCCESS").stat().st_mtime, reverse=True)


def resolve_output(cfg: QuadgenConfig, what: str, stage: str, marker: str) -> Path:
    if what == "latest":
        found = completed_outputs(cfg, stage, marker)
        if not found:
            raise NotFound(f"no trained {stage} under {cfg.stage_dir(stage)}: run "
                           f"'quadgen run {stage} --profile {cfg.profile}' first")
        return found[0]
    path = Path(what)
    if path.exists():
        return path.parent if path.is_file() else path
    # an MLflow run id (MLflow is imported only here: resolving a path or 'latest' needs none)

    cfg.run_root().mkdir(parents=True, exist_ok=True)  # the store of a fresh run root (as tasks.tracking.configure)
    try:
        run = MlflowClient(tracking_uri=cfg.tracking_uri()).get_run(what)
    except mlflow.exceptions.MlflowException:
        raise NotFound(f"'{what}' is neither a path, 'latest', nor an MLflow run id in {cfg.tracking_uri()}") from None
    out = run.data.params.get("output_dir")
    if not out or not (Path(out) / marker).exists():
        raise NotFound(f"MLflow run {what} has no local output with {marker} (param output_dir={out!r})")
    return Path(out)


def latest_policies(cfg: QuadgenConfig) -> dict[str, Path]:
    """The newest finished policy of every (gait, arm, seed) of ``amp.gaits x amp.arms x amp.gait_seeds(gait)``
    under this profile's run folder, whatever code version trained it (``<gait>-<arm>-s<seed>`` -> dir).
    Refuses when one is missing, naming it."""
    folder = cfg.run_root() / cfg.profile / "amp"
    done = [p.parent for p in folder.glob("*/policy.json") if (p.parent / "_SUCCESS").exists()]
    newest: dict[str, Path] = {}
    for d in sorted(done, key=lambda p: (p / "_SUCCESS").stat().st_mtime, reverse=True):
        doc = json.loads((d / "policy.json").read_text())
        newest.setdefault(f"{doc['gait']}-{doc['arm']}-s{doc['seed']}", d)
    wanted = [f"{g}-{a}-s{s}" for g in cfg.amp.gaits for a in cfg.amp.arms for s in cfg.amp.gait_seeds(g)]
    missing = [w for w in wanted if w not in newest]
    if missing:
        raise NotFound(f"no finished policy under {folder} for {', '.join(missing)}: "
                       f"run 'quadgen run amp --profile {cfg.profile}' first")
    return {w: newest[w] for w in wanted}
