"""The generator and the policies are logged to a real MLflow store as models from code
(their state dicts / TorchScript as artifacts): no pickle is written, and they load back and
give the outputs of the models they were made from."""

from __future__ import annotations

import json
from pathlib import Path

import mlflow
import numpy as np
import pytest
import torch
from mlflow.tracking import MlflowClient

from quadgen.stages.config import load_config
from tasks import tracking

pytestmark = pytest.mark.e2e


def _no_pickle(model_dir: Path) -> None:
    files = [p for p in model_dir.rglob("*") if p.is_file()]
    assert files
    assert not [p for p in files if p.suffix in (".pkl", ".pickle") or p.name == "python_model.pkl"], files
    mlmodel = (model_dir / "MLmodel").read_text()
    assert "python_model.pkl" not in mlmodel and "serialization_format" not in mlmodel
    assert "model_code_path" in mlmodel  # MLflow's models-from-code flavour


def test_policy_model_from_code(tmp_path):
    from rsl_rl.models import MLPModel
    from tensordict import TensorDict

    from quadgen.rl.export import export_policy
    from quadgen.stages.policy import PolicyJob
    from tasks.amp import log_policy

    cfg = load_config("smoke", overrides=[f"paths.run_root={tmp_path}"])
    torch.manual_seed(0)
    obs = TensorDict({"policy": torch.randn(3, 48)}, batch_size=[3])
    actor = MLPModel(obs, {"actor": ["policy"]}, "actor", 12, hidden_dims=[16], activation="elu",
                     obs_normalization=True, distribution_cfg={"class_name": "GaussianDistribution", "init_std": 0.5})
    actor.eval()
    work = tmp_path / "work"
    export_policy(actor, work / "export")
    (work / "policy.json").write_text(json.dumps({"gait": "trotting"}))
    job = PolicyJob(gait="trotting", arm="mocap", seed=0)
    with tracking.stage_run(cfg, "amp", "train_policy-trotting-mocap-s0", None) as run_id:
        log_policy(cfg, run_id, job, work)
    client = MlflowClient(cfg.tracking_uri())
    model_dir = Path(mlflow.artifacts.download_artifacts(f"runs:/{run_id}/policy", tracking_uri=cfg.tracking_uri()))
    _no_pickle(model_dir)
    mlflow.set_tracking_uri(cfg.tracking_uri())
    model = mlflow.pyfunc.load_model(f"runs:/{run_id}/policy")
    x = np.random.default_rng(1).normal(size=(5, 48)).astype(np.float32)
    with torch.no_grad():
        expected = actor(TensorDict({"policy": torch.from_numpy(x)}, batch_size=[5])).numpy()
    np.testing.assert_allclose(model.predict(x), expected, rtol=1e-5, atol=1e-6)
    assert "quadgen-policy-trotting-mocap-smoke" in {m.name for m in client.search_registered_models()}


def test_generator_model_from_code(tmp_path, tiny_generator, a1_dataset):
    from quadgen.stages.generate import clip_state, load_generator
    from quadgen.models.export import InbetweenExport
    from tasks.generator import log_generator_models

    gen_dir, _ = tiny_generator
    cfg = load_config("smoke", overrides=[f"paths.run_root={tmp_path}", "evaluation.export_frames=8"])
    with tracking.stage_run(cfg, "generator", "train_generator", None) as run_id:
        log_generator_models(cfg, run_id, Path(gen_dir), a1_dataset)
    model_dir = Path(mlflow.artifacts.download_artifacts(f"runs:/{run_id}/generator", tracking_uri=cfg.tracking_uri()))
    _no_pickle(model_dir)
    mlflow.set_tracking_uri(cfg.tracking_uri())
    model = mlflow.pyfunc.load_model(f"runs:/{run_id}/generator")
    export = InbetweenExport(load_generator(gen_dir), n_frames=8).eval()
    clip = a1_dataset.segments[0].clip
    packed = export.pack(clip_state(clip, 0).unsqueeze(0).float(), clip_state(clip, 8).unsqueeze(0).float(),
                         [export.gaits[0]])
    with torch.no_grad():
        expected = export(packed).numpy()
    out = model.predict(packed.numpy())
    assert out.shape == (1, 8, 21)
    np.testing.assert_allclose(out, expected, rtol=1e-5, atol=1e-6)
