
import pytest
import torch
from torch import nn

from quadgen.training.trainer import (
    CheckpointError,
    Trainer,
    TrainerConfig,
    TrainingDiverged,
    load_checkpoint,
    lr_factor,
)

TARGET_W = torch.tensor([[1.5, -2.0, 0.5]])


def _batch(gen: torch.Generator, step: int) -> dict[str, torch.Tensor]:
    x = torch.randn(16, 3, generator=gen)
    return {"x": x, "y": x @ TARGET_W.T}


def _make(tmp_path, steps=40, **kw):
    torch.manual_seed(0)
    model = nn.Linear(3, 1)

    def loss_fn(batch):
        err = model(batch["x"]) - batch["y"]
        return (err**2).mean(), {"mse": float((err.detach()**2).mean())}

    cfg = TrainerConfig(steps=steps, batch_size=16, lr=0.05, checkpoint_every=10, log_every=5, **kw)
    return model, Trainer("linear", model, cfg, tmp_path, _batch, loss_fn, progress=False)


def test_training_reduces_loss_and_logs(tmp_path):
    model, trainer = _make(tmp_path, steps=200, schedule="constant")
    history = trainer.fit()
    assert history[-1]["loss"] < 0.01 * history[0]["loss"]
    assert all({"loss", "lr", "mse", "samples_per_s"} <= set(h) for h in history)
    assert torch.allclose(model.weight.detach(), TARGET_W, atol=0.05)


def test_resume_after_kill_matches_uninterrupted_run(tmp_path):
    full_model, full = _make(tmp_path / "full")
    full.fit()

    part_model, part = _make(tmp_path / "part")
    inner = part.loss_fn

    def killed_at_23(batch):
        if part.step == 23:  # dies after the checkpoint of step 20
            raise KeyboardInterrupt
        return inner(batch)

    part.loss_fn = killed_at_23
    with pytest.raises(KeyboardInterrupt):
        part.fit()
    resumed_model, resumed = _make(tmp_path / "part")
    assert resumed.resume() and resumed.step == 20
    resumed.fit()
    assert resumed.step == 40
    assert torch.allclose(resumed_model.weight, full_model.weight, atol=1e-6)


def test_nan_loss_stops_with_clear_error_and_keeps_last_good_checkpoint(tmp_path):
    torch.manual_seed(0)
    model = nn.Linear(3, 1)

    def loss_fn(batch):
        loss = (model(batch["x"]) - batch["y"]).pow(2).mean()
        if trainer.step >= 25:
            loss = loss * float("nan")
        return loss, {}

    cfg = TrainerConfig(steps=50, lr=0.01, checkpoint_every=10, log_every=5)
    trainer = Trainer("nan", model, cfg, tmp_path, _batch, loss_fn, progress=False)
    with pytest.raises(TrainingDiverged, match="step 25"):
        trainer.fit()
    state = load_checkpoint(tmp_path / "last.pt")
    assert state["step"] == 20
    assert all(torch.isfinite(v).all() for v in state["model"].values())


def test_corrupt_checkpoint_is_reported(tmp_path):
    path = tmp_path / "last.pt"
    path.write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(CheckpointError, match="corrupt"):
        load_checkpoint(path)
    _, trainer = _make(tmp_path)
    with pytest.raises(CheckpointError, match=str(path)):
        trainer.fit()


@pytest.mark.parametrize("schedule", ["constant", "linear", "cosine", "cosine_restarts"])
def test_lr_schedules(schedule):
    cfg = TrainerConfig(steps=100, lr=1e-3, min_lr=1e-5, schedule=schedule, restart_period=10)
    factors = [lr_factor(cfg, s) for s in range(100)]
    assert factors[0] == pytest.approx(1.0)
    assert all(1e-2 - 1e-12 <= f <= 1.0 + 1e-12 for f in factors)
    if schedule in ("linear", "cosine"):
        assert all(a >= b - 1e-12 for a, b in zip(factors, factors[1:]))
        assert factors[-1] < 0.05
    if schedule == "cosine_restarts":
        # restarts at 10, 30, 70 (period 10, then 20, then 40)
        assert factors[10] == pytest.approx(1.0) and factors[30] == pytest.approx(1.0)
        assert factors[9] < 0.1


class _Payload:
    """An object whose unpickling would run code (here it only records that it did)."""

    ran = False

    def __reduce__(self):
        return (_mark_ran, ())


def _mark_ran():
    _Payload.ran = True
    return None


def test_checkpoint_with_code_is_refused_not_run(tmp_path):
    """Checkpoints load with weights_only=True: a file carrying a pickled callable is refused
    before anything in it runs (opening someone else's run directory executes nothing)."""
    path = tmp_path / "last.pt"
    torch.save({"model": {}, "step": 1, "extra": _Payload()}, path)
    with pytest.raises(CheckpointError, match="corrupt or unreadable"):
        load_checkpoint(path)
    assert _Payload.ran is False
