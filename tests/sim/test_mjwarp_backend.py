"""The MuJoCo Warp backend against the MuJoCo backend (same model, same starts, same actions).

Runs on the Warp CPU device by default; ``QUADGEN_MJWARP_TEST_DEVICE=cuda`` runs the same checks on a GPU
(``benchmarks/gpu_check.py`` does). Skipped, with the reason, where the ``gpu`` extra is not installed.

Tolerances. MuJoCo steps in float64, MuJoCo Warp in float32 with its own reduction order, so the two
trajectories separate from the first step (by ~1e-7 relative) and contacts amplify that; a robot that
tumbles amplifies it most. The setup: 6 robots, 250 policy steps (5 s) of trot-like targets from standing
still to a swing that topples robots 4 and 5, per-robot friction, trunk mass and PD gains, one push.
Measured on the Warp CPU device (mujoco-warp 4.0.0, warp-lang 1.20.1), largest differences:

=======================  =================  ======================  ===================
quantity                 upright robots     fallen, before the      fallen, after it
                                            fall                    (tumbling)
=======================  =================  ======================  ===================
base position (m)        1.3e-6             < 1e-5                  7.5e-4
base quaternion          1.2e-5             < 1e-4                  3.8e-3
joint angles (rad)       3.1e-5             < 1e-4                  4.3e-2
toe contacts disagreeing 0 of 4000          0                       0
fall step                                   identical
=======================  =================  ======================  ===================

The bounds (``TOL_*``) are set well above these and proved tight enough to matter by
``test_tolerances_catch_a_2_percent_gain_change``: MuJoCo itself with the PD gain 2 % off (a fifth of
the gain randomisation range, REFERENCE section 3) moves even the least disturbed upright robot by
4.8e-3 m, 6e-3 and 2.6e-2 rad, beyond every bound.
"""

from __future__ import annotations

import math
import os
from dataclasses import replace

import pytest
import torch

from quadgen.sim.registry import BackendUnavailable, mjwarp_missing_reason, resolve_training_backend

MISSING = mjwarp_missing_reason()
needs_mjwarp = pytest.mark.skipif(MISSING is not None, reason=f"mjwarp backend not testable: {MISSING}")
DEVICE = os.environ.get("QUADGEN_MJWARP_TEST_DEVICE", "cpu")

N = 6
STEPS = 250
PARTS = ("trunk", "hip")
#: base position (m), upright robots and fallen ones before the fall: measured 1.3e-6 (float32 resolution
#: of a 0.3 m height is 3e-8 m, accumulated over 1000 physics steps); the 2 % gain change moves it 4.8e-3.
TOL_BASE_POS = 2e-4
#: base quaternion components (~0.1 deg): measured 1.2e-5; the 2 % gain change: 6e-3.
TOL_BASE_QUAT = 2e-3
#: joint angles (rad): measured 3.1e-5; the 2 % gain change: 2.6e-2; the env's action resolution
#: (action_scale 0.25 x float32) is far finer, the policy's noise (std ~1 x 0.25 rad) far coarser.
TOL_JOINT_POS = 2e-3
#: toe contacts: share of upright (robot, step) samples with any toe disagreeing; measured 0. A disagreement is a
#: touchdown or lift-off one policy step earlier or later, which the env's air-time filter absorbs.
TOL_CONTACT_MISMATCH = 0.005
#: after a robot has fallen: where it comes to rest (m) and its joint angles (rad). Tumbling is chaotic,
#: measured 7.5e-4 m and 4.3e-2 rad; 2 cm is a tenth of the trunk's width, 0.2 rad a joint-limit margin.
TOL_FALLEN_BASE_POS = 2e-2
TOL_FALLEN_JOINT_POS = 0.2


def _start_state(n: int):
    from quadgen.sim.mujoco_backend import standing_state
    from quadgen.utils import rotations as rot

    g = torch.Generator().manual_seed(0)
    s0 = standing_state("aliengo", n)
    pos = s0.base_pos_w.clone()
    pos[:, 2] += torch.linspace(0.0, 0.05, n)  # dropped from up to 5 cm
    q = s0.joint_pos.clone() + 0.1 * (2 * torch.rand(n, 12, generator=g) - 1)
    return replace(s0, base_pos_w=pos, base_quat_w=rot.yaw_quaternion(torch.linspace(-1.0, 1.0, n)), joint_pos=q)


def _targets(k: int, n: int) -> torch.Tensor:
    """Trot-like joint targets, from standing still (robot 0) to a swing large enough to fall (robots 4, 5;
    twice the swing the first version used, since the stance with rear thighs at 1.0 no longer falls from it)."""
    from quadgen.robots.spec import get_robot

    q0 = get_robot("aliengo").default_joint_pos.float()
    g = torch.Generator().manual_seed(1)
    phase = torch.rand(n, 1, generator=g) * 2 * math.pi
    amplitude = torch.tensor([0.05, 0.15, 0.25] * 4) * torch.linspace(0.0, 2.0, n).unsqueeze(1)
    diagonal = torch.tensor([0.0] * 3 + [math.pi] * 6 + [0.0] * 3)  # FR+RL against FL+RR
    return q0 + amplitude * torch.sin(2 * math.pi * 2.0 * k * 0.02 + phase + diagonal)


def _randomize(backend, n: int, kp_scale: float = 1.0) -> None:
    from quadgen.robots.spec import get_robot

    spec = get_robot("aliengo")
    ids = torch.arange(n)
    backend.set_friction(ids, torch.linspace(0.4, 1.5, n))
    backend.set_added_base_mass(ids, torch.linspace(-1.0, 1.0, n))
    backend.set_pd_gains(ids, spec.kp * kp_scale * torch.linspace(0.9, 1.1, n), spec.kd * torch.ones(n))


def _run(backend, n: int = N, steps: int = STEPS) -> dict[str, torch.Tensor]:
    backend.reset_to(torch.arange(n), _start_state(n))
    out: dict[str, list] = {k: [] for k in ("base_pos_w", "base_quat_w", "joint_pos", "foot_contact", "body_contact")}
    for k in range(steps):
        if k == 100:
            backend.push(torch.tensor([1, 3]), torch.tensor([[0.4, 0.0, 0.0], [0.0, -0.3, 0.0]]))
        state = backend.step(_targets(k, n).to(getattr(backend, "device", "cpu")), 4)
        for key in out:
            out[key].append(getattr(state, key).detach().cpu())
    return {k: torch.stack(v) for k, v in out.items()}


def _fall_steps(run: dict) -> torch.Tensor:
    """(N,) the first policy step with body contact, STEPS for robots that never fell."""
    contact = run["body_contact"]
    return torch.where(contact.any(0), contact.float().argmax(0), torch.full((contact.shape[1],), STEPS))


def _differences(a: dict, b: dict) -> dict[str, float]:
    """Largest differences of b from a while a's robots are upright, and after a's falls."""
    fall = _fall_steps(a)
    upright = torch.arange(STEPS).unsqueeze(1) < fall.unsqueeze(0)  # (steps, N)

    def worst(key: str, mask: torch.Tensor) -> float:
        d = (a[key] - b[key]).abs().flatten(2).amax(2)
        return float(d[mask].max()) if bool(mask.any()) else 0.0

    return {
        "base_pos_w": worst("base_pos_w", upright),
        "base_quat_w": worst("base_quat_w", upright),
        "joint_pos": worst("joint_pos", upright),
        "contact_mismatch": float((a["foot_contact"] != b["foot_contact"]).any(2)[upright].float().mean()),
        "fallen_base_pos_w": worst("base_pos_w", ~upright),
        "fallen_joint_pos": worst("joint_pos", ~upright),
    }


def _within(diff: dict[str, float]) -> bool:
    return (diff["base_pos_w"] <= TOL_BASE_POS and diff["base_quat_w"] <= TOL_BASE_QUAT
            and diff["joint_pos"] <= TOL_JOINT_POS and diff["contact_mismatch"] <= TOL_CONTACT_MISMATCH)


@pytest.fixture(scope="module")
def mujoco_run():
    from quadgen.sim.mujoco_backend import MujocoBackend

    backend = MujocoBackend("aliengo", N, 0.005, num_threads=1, randomize_per_env=True, body_contact_parts=PARTS)
    _randomize(backend, N)
    return _run(backend)


@needs_mjwarp
def test_same_trajectories_as_mujoco(mujoco_run):
    from quadgen.sim.mjwarp_backend import MjwarpBackend

    backend = MjwarpBackend("aliengo", N, 0.005, device=DEVICE, body_contact_parts=PARTS)
    _randomize(backend, N)
    warp_run = _run(backend)
    diff = _differences(mujoco_run, warp_run)
    print("mjwarp vs mujoco, largest differences:", diff)
    assert diff["base_pos_w"] <= TOL_BASE_POS, diff
    assert diff["base_quat_w"] <= TOL_BASE_QUAT, diff
    assert diff["joint_pos"] <= TOL_JOINT_POS, diff
    assert diff["contact_mismatch"] <= TOL_CONTACT_MISMATCH, diff
    # the same robots fell, at the same policy step, and came to rest at about the same place
    assert torch.equal(_fall_steps(mujoco_run), _fall_steps(warp_run))
    assert 0 < int((_fall_steps(mujoco_run) < STEPS).sum()) < N, "the setup should have upright and fallen robots"
    assert diff["fallen_base_pos_w"] <= TOL_FALLEN_BASE_POS, diff
    assert diff["fallen_joint_pos"] <= TOL_FALLEN_JOINT_POS, diff
    assert backend.num_failures == 0


def test_tolerances_catch_a_2_percent_gain_change(mujoco_run):
    from quadgen.sim.mujoco_backend import MujocoBackend

    backend = MujocoBackend("aliengo", N, 0.005, num_threads=1, randomize_per_env=True, body_contact_parts=PARTS)
    _randomize(backend, N, kp_scale=1.02)
    diff = _differences(mujoco_run, _run(backend))
    print("mujoco with kp x 1.02 vs mujoco:", diff)
    assert diff["base_pos_w"] > TOL_BASE_POS and diff["base_quat_w"] > TOL_BASE_QUAT, diff
    assert diff["joint_pos"] > TOL_JOINT_POS and not _within(diff), diff


@needs_mjwarp
def test_reset_places_the_state_and_returned_states_are_snapshots():
    from quadgen.sim.mjwarp_backend import MjwarpBackend

    backend = MjwarpBackend("aliengo", 3, 0.005, device=DEVICE, body_contact_parts=PARTS)
    start = _start_state(3)
    backend.reset_to(torch.tensor([0, 2]), replace(start, base_pos_w=start.base_pos_w[[0, 2]],
                                                   base_quat_w=start.base_quat_w[[0, 2]],
                                                   base_lin_vel_w=torch.tensor([[0.5, 0.0, 0.0], [0.0, 0.2, 0.0]]),
                                                   base_ang_vel_w=torch.tensor([[0.0, 0.0, 1.0], [0.3, 0.0, 0.0]]),
                                                   joint_pos=start.joint_pos[[0, 2]],
                                                   joint_vel=start.joint_vel[[0, 2]]))
    state = backend.state()
    assert state.base_pos_w.device.type == torch.device(DEVICE).type
    cpu = {k: getattr(state, k).cpu() for k in ("base_pos_w", "base_lin_vel_w", "base_ang_vel_w", "joint_pos")}
    assert torch.allclose(cpu["base_pos_w"][[0, 2]], start.base_pos_w[[0, 2]], atol=1e-6)
    assert torch.allclose(cpu["joint_pos"][[0, 2]], start.joint_pos[[0, 2]], atol=1e-6)
    # world-frame angular velocity in, world-frame angular velocity out (MuJoCo keeps it in the body frame)
    assert torch.allclose(cpu["base_ang_vel_w"][[0, 2]], torch.tensor([[0.0, 0.0, 1.0], [0.3, 0.0, 0.0]]), atol=1e-6)
    # robot 1 kept its standing start
    from quadgen.robots.spec import get_robot

    assert abs(float(cpu["base_pos_w"][1, 2]) - get_robot("aliengo").ground_standing_height) < 1e-6
    # toe positions are those of the state (FK), not of a substep earlier
    from quadgen.robots.spec import get_kinematics

    fk = get_kinematics("aliengo").forward(state.base_pos_w.cpu().double(), state.base_quat_w.cpu().double(),
                                           state.joint_pos.cpu().double()).foot_pos
    assert torch.allclose(state.foot_pos_w.cpu().double(), fk, atol=1e-4)
    before = state.joint_pos.clone()
    backend.step(_targets(0, 3).to(state.joint_pos.device), 4)
    assert torch.equal(state.joint_pos, before), "a returned state must not change when the simulation steps"


@needs_mjwarp
def test_a_non_finite_robot_is_restored_and_reported_fallen():
    from quadgen.sim.mjwarp_backend import MjwarpBackend

    backend = MjwarpBackend("aliengo", 3, 0.005, device=DEVICE, body_contact_parts=PARTS)
    before = backend.state()
    backend.push(torch.tensor([1]), torch.tensor([[float("nan"), 0.0, 0.0]]))
    targets = _targets(0, 3).to(before.joint_pos.device)
    state = backend.step(targets, 4)
    assert backend.num_failures == 1
    assert state.body_contact.cpu().tolist() == [False, True, False]
    assert bool(torch.isfinite(state.joint_pos).all() and torch.isfinite(state.base_pos_w).all())
    # kept its pre-step state; the others stepped
    assert torch.allclose(state.joint_pos[1], before.joint_pos[1])
    assert not torch.allclose(state.joint_vel[0], before.joint_vel[0])
    backend.reset_to(torch.tensor([1]), _start_state(1))
    assert not bool(backend.state().body_contact[1])


@needs_mjwarp
def test_env_on_mjwarp_matches_the_env_on_mujoco():
    """The whole task (observations, rewards, terminations, resets, randomisation) on the mjwarp backend."""
    from quadgen.stages.config import build_component
    from quadgen.sim.config import EnvConfig
    from quadgen.sim.env import LocomotionEnv
    from quadgen.sim.registry import make_backend

    cfg = build_component(EnvConfig, {"num_envs": 4, "num_threads": 1, "episode_length_s": 1.0}, "env")
    envs = [LocomotionEnv(cfg, backend=make_backend(name, cfg, DEVICE if name == "mjwarp" else "cpu"),
                          device=DEVICE if name == "mjwarp" else "cpu", seed=3) for name in ("mujoco", "mjwarp")]
    g = torch.Generator().manual_seed(4)
    worst_obs = worst_reward = 0.0
    resets = 0
    for _ in range(75):  # 1.5 s: every robot times out once (and is reset) at 1 s
        actions = 0.3 * torch.randn(4, 12, generator=g)
        (obs_a, rew_a, done_a, _), (obs_b, rew_b, done_b, _) = (env.step(actions.to(env.device)) for env in envs)
        assert torch.equal(done_a, done_b.cpu())
        resets += int(done_a.sum())
        worst_obs = max(worst_obs, float((obs_a["policy"] - obs_b["policy"].cpu()).abs().max()))
        worst_reward = max(worst_reward, float((rew_a - rew_b.cpu()).abs().max()))
    print(f"env on mjwarp vs mujoco: observations {worst_obs:.2e}, rewards {worst_reward:.2e}, resets {resets}")
    assert resets >= 4
    # observations hold joint velocities (rad/s, unscaled): 0.05 is 1 % of their typical 5 rad/s swing
    assert worst_obs < 0.05
    # rewards: 1e-2 of the largest task term (velocity tracking, at most task_weight = 0.2 per step)
    assert worst_reward < 2e-3
    for env in envs:
        env.close()


@needs_mjwarp
def test_amp_smoke_training_on_mjwarp_then_evaluated_in_cpu_mujoco(mocap_dir, tmp_path):
    """A few AMP iterations with mjwarp rollouts, exported, then judged by the CPU MuJoCo evaluation."""
    from quadgen.stages.config import build_component
    from quadgen.data.formats import read_clip
    from quadgen.evaluation.policy import evaluate_policy
    from quadgen.evaluation.sweep import SweepConfig
    from quadgen.metrics.locomotion import pattern_from_values
    from quadgen.rl.config import rl_train_config
    from quadgen.rl.export import export_policy, load_policy
    from quadgen.rl.motion_library import MotionLibrary
    from quadgen.rl.runner import MemoryLogWriter, make_runner, train
    from quadgen.sim.config import EnvConfig
    from quadgen.sim.env import LocomotionEnv
    from quadgen.sim.registry import make_backend

    clip = read_clip(mocap_dir / "arclab_aliengo" / "walk_turn.txt", robot="aliengo")
    ecfg = build_component(EnvConfig, {"num_envs": 8}, "env")
    lib = MotionLibrary([clip], policy_dt=ecfg.step_dt)
    cfg = rl_train_config({"max_iterations": 3, "save_interval": 1, "console": "none", "device": DEVICE,
                           "policy": {"actor_hidden_dims": [32], "critic_hidden_dims": [32]},
                           "amp": {"disc_hidden_dims": [32], "num_updates": 1},
                           "ppo": {"num_steps_per_env": 8, "num_mini_batches": 1, "num_learning_epochs": 1}})
    env = LocomotionEnv(ecfg, backend=make_backend("mjwarp", ecfg, DEVICE), reference=lib, device=DEVICE)
    writer = MemoryLogWriter(str(tmp_path / "ck"))
    runner = make_runner(env, lib, cfg, tmp_path / "ck", writer=writer)
    summary = train(runner, 3)
    env.close()
    assert summary["iterations_done"] == 3 and summary["checkpoint"]
    style = [v for _, v in writer.history["Loss/amp_style_reward"]]
    assert len(style) == 3 and all(math.isfinite(v) for v in style)
    paths = export_policy(runner, tmp_path / "export")
    policy = load_policy(paths["torchscript"])  # exported for the CPU whatever device trained it
    sweep = SweepConfig(axes=("vx",), vx_points=2, episodes_per_command=1, seconds=0.5, settle_s=0.1, max_envs=2)
    metrics, rollout = evaluate_policy(policy, "trotting", "mujoco", replace(ecfg, num_threads=1), sweep,
                                       pattern_from_values([0.5] * 4, [0.0, 0.5, 0.5, 0.0]))
    assert rollout.meta["simulator"] == "mujoco" and rollout.num_episodes == 2
    assert all(math.isfinite(metrics[k]) for k in ("track_rmse_vx", "survival_time_s", "torque_mean_abs"))


def test_backend_resolution(monkeypatch):
    import quadgen.sim.registry as registry

    assert resolve_training_backend("mujoco", "cuda") == ("mujoco", "cuda", None)
    monkeypatch.setattr(registry, "mjwarp_missing_reason", lambda: "mujoco-warp is not installed (test)")
    with pytest.raises(BackendUnavailable, match="mujoco-warp is not installed"):
        resolve_training_backend("mjwarp", "cuda")
    backend, device, note = resolve_training_backend("auto", "cuda")
    assert backend == "mujoco" and "mujoco-warp is not installed" in note and "CPU" in note
    if MISSING is None:
        monkeypatch.setattr(registry, "mjwarp_missing_reason", lambda: None)
        monkeypatch.setattr(registry, "warp_cuda_available", lambda: False)
        with pytest.raises(BackendUnavailable, match="no CUDA GPU"):
            resolve_training_backend("mjwarp", "cuda:0")
        assert resolve_training_backend("mjwarp", "cpu") == ("mjwarp", "cpu", None)
        assert resolve_training_backend("auto", "cuda")[0] == "mujoco"
        monkeypatch.setattr(registry, "warp_cuda_available", lambda: True)
        assert resolve_training_backend("auto", "cpu") == ("mjwarp", "cuda", None)
        assert resolve_training_backend("auto", "cuda:1") == ("mjwarp", "cuda:1", None)
    with pytest.raises(BackendUnavailable, match="unknown simulator backend"):
        registry.make_backend("bullet", None)


def test_mjwarp_settings_are_validated():
    from quadgen.stages.config import ConfigError, build_component
    from quadgen.sim.config import MjwarpConfig

    assert build_component(MjwarpConfig, {"njmax": 128}, "amp.mjwarp").njmax == 128
    with pytest.raises(ConfigError, match="unknown key"):
        build_component(MjwarpConfig, {"nconmx": 3}, "amp.mjwarp")
    with pytest.raises((ConfigError, ValueError), match="nconmax"):
        build_component(MjwarpConfig, {"nconmax": 0}, "amp.mjwarp")
