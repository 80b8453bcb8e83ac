import onnx
import pytest
import torch
from rsl_rl.models import MLPModel
from tensordict import TensorDict

from quadgen.rl.export import ExportError, check_onnx, export_policy, load_policy


@pytest.fixture(scope="module")
def actor():
    torch.manual_seed(0)
    obs = TensorDict({"policy": torch.randn(3, 48)}, batch_size=[3])
    model = MLPModel(obs, {"actor": ["policy"]}, "actor", 12, hidden_dims=[32, 16], activation="elu",
                     obs_normalization=True, distribution_cfg={"class_name": "GaussianDistribution", "init_std": 0.5})
    # non-trivial normaliser statistics, so an export that drops the normaliser fails
    model.obs_normalizer.update(3.0 * torch.randn(200, 48) + 1.5)
    model.eval()
    return model


def test_round_trip_matches_the_torch_actor(actor, tmp_path):
    paths = export_policy(actor, tmp_path / "export")
    assert sorted(p.name for p in (tmp_path / "export").iterdir()) == ["policy.onnx", "policy.pt"]
    obs = 2.0 * torch.randn(7, 48) + 1.0
    with torch.no_grad():
        expected = actor(TensorDict({"policy": obs}, batch_size=[7]))  # deterministic: the Gaussian's mean
        raw = actor.mlp(obs)
    assert (raw - expected).abs().max() > 1e-2  # the normaliser matters for these inputs
    for kind in ("torchscript", "onnx"):
        policy = load_policy(paths[kind])
        assert (policy.obs_dim, policy.action_dim) == (48, 12)
        got = policy(obs)
        assert got.shape == (7, 12) and got.dtype == torch.float32
        torch.testing.assert_close(got, expected, atol=1e-5, rtol=1e-5, msg=kind)
        # another batch size through the same file (dynamic batch dimension)
        torch.testing.assert_close(policy(obs[:1]), expected[:1], atol=1e-5, rtol=1e-5, msg=kind)
        with pytest.raises(ValueError, match=r"\(N, 48\)"):
            policy(torch.zeros(2, 47))
    model = check_onnx(paths["onnx"])
    assert [i.name for i in model.graph.input] == ["obs"] and [o.name for o in model.graph.output] == ["actions"]
    assert not list((tmp_path / "export").glob("*.data"))  # weights inline: one self-contained file


def test_bad_files_are_named(tmp_path):
    bad = tmp_path / "broken.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(ExportError, match="broken.onnx"):
        load_policy(bad)
    other = tmp_path / "other.onnx"
    graph = onnx.helper.make_graph(
        [onnx.helper.make_node("Identity", ["obs"], ["actions"])], "g",
        [onnx.helper.make_tensor_value_info("obs", onnx.TensorProto.FLOAT, [None, 48])],
        [onnx.helper.make_tensor_value_info("actions", onnx.TensorProto.FLOAT, [None, 48])])
    onnx.save(onnx.helper.make_model(graph), str(other))
    with pytest.raises(ExportError, match="field 'format'"):
        load_policy(other)
    with pytest.raises(ValueError, match="unknown policy file type"):
        (tmp_path / "p.txt").write_text("x")
        load_policy(tmp_path / "p.txt")
    with pytest.raises(FileNotFoundError, match="missing.pt"):
        load_policy(tmp_path / "missing.pt")
