"""Throughput of the whole AMP environment loop against MuJoCo's stepping ceiling.

One policy step of the loop = actor inference (MLP [512, 256, 128] ELU on the
48-dim observation), ``LocomotionEnv.step`` (physics, observations, rewards,
terminations, resets), and the AMP style reward (discriminator MLP
[1024, 512] -> 1 on the 86-dim (s, s') pair). The ceiling is the same MuJoCo
model stepped by ``mujoco.batch.Batch.rollout`` on every core, with no task
code at all: physics steps/s / decimation = policy steps/s equivalent. Since issue 22 the
ceiling is a *replay*: the env's own recorded joint targets, resets and randomisation, applied to
the same robots through ``Batch.rollout`` (the same contacts, the same falls); the standing-robot
rollout is printed beside it.

    .venv/bin/python benchmarks/sim_throughput.py [--steps 100] [--envs 16 64 256]

Prints one line per size and ``ratio: X`` (environment / ceiling at 64 envs),
then the end-to-end figure: policy steps/s of whole training iterations
(rollout, style reward, PPO, discriminator, logging) at the cpu profile's size
against the env-only rate at that size, ``training ratio: Y`` (goals: X >= 0.5,
Y >= 0.6; issues 13 and 22).
"""

from __future__ import annotations

import argparse
import os
import time

import mujoco.batch
import numpy as np
import torch
from torch import nn

from quadgen.robots.spec import get_robot
from quadgen.sim.config import EnvConfig
from quadgen.sim.env import LocomotionEnv
from quadgen.sim.mujoco_backend import MujocoBackend, build_locomotion_model
from quadgen.sim.registry import make_backend
from quadgen.sim.observations import AMP_OBS_DIM, POLICY_OBS_DIM, amp_observation


def _mlp(sizes: list[int], act: type[nn.Module]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(act())
    return nn.Sequential(*layers)


def _discriminator() -> nn.Module:
    try:  # the project's own, when it exists
        from quadgen.rl.discriminator import Discriminator  # type: ignore

        return Discriminator(AMP_OBS_DIM)
    except Exception:
        return _mlp([2 * AMP_OBS_DIM, 1024, 512, 1], nn.ReLU)


def _style_reward(disc: nn.Module, s: torch.Tensor, s_next: torch.Tensor) -> torch.Tensor:
    if hasattr(disc, "style_reward"):
        return disc.style_reward(s, s_next)
    d = disc(torch.cat([s, s_next], dim=-1)).squeeze(-1)
    return (1.0 - 0.25 * (d - 1.0).square()).clamp(min=0.0)


def env_steps_per_s(num_envs: int, steps: int, threads: int, rollout_steps: int = 24,
                    per_step_style: bool = False) -> float:
    """The env loop as training runs it: the style reward of each ``rollout_steps`` (PPO's
    num_steps_per_env) pairs is scored in one batch at the rollout's end (quadgen.rl.amp_ppo).
    ``per_step_style``: the loop before issue 13, the discriminator scoring every step and the
    AMP observation recomputed from the state after each step."""
    if per_step_style:
        rollout_steps = 1
    cfg = EnvConfig(num_envs=num_envs, num_threads=threads)
    env = LocomotionEnv(cfg, seed=0)
    torch.manual_seed(0)  # the replay ceiling re-runs this loop: the same actor gives the same trajectory
    actor = _mlp([POLICY_OBS_DIM, 512, 256, 128, 12], nn.ELU)
    disc = _discriminator()
    pairs_s, pairs_next, rewards = [], [], []
    with torch.inference_mode():
        obs = env.get_observations()
        amp = env.get_amp_observations()
        for i in range(steps + 10):
            if i == 10:  # warm-up done
                start = time.perf_counter()
            actions = actor(obs["policy"])
            obs, reward, dones, extras = env.step(actions)
            pairs_s.append(amp)
            pairs_next.append(extras["amp_obs_next"])
            rewards.append(reward)
            amp = amp_observation(env.last_state) if per_step_style else env.get_amp_observations().clone()
            if len(pairs_s) == rollout_steps or i == steps + 9:
                style = _style_reward(disc, torch.cat(pairs_s), torch.cat(pairs_next))
                _ = torch.cat(rewards) + env.style_weight * style
                pairs_s, pairs_next, rewards = [], [], []
    elapsed = time.perf_counter() - start
    env.close()
    return steps * num_envs / elapsed


def training_vs_env_steps_per_s(profile: str = "cpu", iterations: int = 3, threads: int | None = None,
                                num_envs: int | None = None) -> tuple[float, float]:
    """(end-to-end training policy steps/s, env-only policy steps/s) at ``profile``'s AMP size.

    Training = rsl-rl's loop with quadgen's AMPPPO: rollout (actor, env, AMP pairs), the batched
    style reward, returns, PPO's epochs, the discriminator steps, logging. Env-only = the same
    env stepped by the same actor (stochastic, no gradients) for as many steps. The expert is
    three synthetic trot clips (the data do not change the cost)."""
    import dataclasses

    from quadgen.stages.config import load_config
    from quadgen.data.gait import ideal_clip
    from quadgen.rl.motion_library import MotionLibrary
    from quadgen.stages.policy import env_config, train_config
    from quadgen.rl.runner import make_runner

    cfg = load_config(profile)
    ecfg = env_config(cfg.amp, num_envs=num_envs)
    ecfg = dataclasses.replace(ecfg, num_threads=threads)
    rcfg = dataclasses.replace(train_config(cfg.amp, 0), console="none", device="cpu")
    clips = [ideal_clip(ecfg.robot, "trot", 90, speed=v, name=f"trot{i}") for i, v in enumerate((0.5, 1.0, 1.5))]
    expert = MotionLibrary(clips, ecfg.step_dt)
    env = LocomotionEnv(ecfg, reference=expert, seed=0)
    try:
        runner = make_runner(env, expert, rcfg, log_dir=None)
        runner.learn(1)  # warm-up
        start = time.perf_counter()
        runner.learn(iterations)
        steps = iterations * rcfg.ppo.num_steps_per_env * ecfg.num_envs
        train_rate = steps / (time.perf_counter() - start)
        actor = runner.alg.actor
        with torch.inference_mode():
            obs = env.get_observations()
            start = time.perf_counter()
            for _ in range(iterations * rcfg.ppo.num_steps_per_env):
                obs, _, _, _ = env.step(actor(obs, stochastic_output=True))
            env_rate = steps / (time.perf_counter() - start)
    finally:
        env.close()
    return train_rate, env_rate


#: The backend calls that change the simulated state or model between physics steps (resets and the
#: domain randomisation): the replay applies them again at the same step.
STATE_CHANGING_CALLS = ("reset_to", "set_friction", "set_added_base_mass", "set_pd_gains", "push")


def record_env_physics(num_envs: int, steps: int, threads: int) -> tuple[list[np.ndarray], list[list], np.ndarray]:
    """Run the env loop of :func:`env_steps_per_s` (same seed, same actor) untimed and record what its
    MuJoCo backend was asked to do: the joint targets of every policy step, the resets and randomisation
    calls before each step, and the final qpos (to check that the replay is the same physics)."""
    cfg = EnvConfig(num_envs=num_envs, num_threads=threads)
    backend = make_backend("mujoco", cfg)  # wrapped before the env's first resets
    targets: list[np.ndarray] = []
    events: list[list] = [[]]

    def recording(name):
        inner = getattr(backend, name)

        def call(*args):
            events[-1].append((name, tuple(a.clone() if isinstance(a, torch.Tensor) else a for a in args)))
            return inner(*args)
        return call

    inner_step = backend.step

    def step(joint_targets, decimation):
        targets.append(joint_targets.detach().to("cpu", torch.float64).numpy().copy())
        events.append([])
        return inner_step(joint_targets, decimation)

    for name in STATE_CHANGING_CALLS:
        setattr(backend, name, recording(name))
    backend.step = step
    env = LocomotionEnv(cfg, backend=backend, seed=0)
    torch.manual_seed(0)
    actor = _mlp([POLICY_OBS_DIM, 512, 256, 128, 12], nn.ELU)
    with torch.inference_mode():
        obs = env.get_observations()
        for _ in range(steps + 10):
            obs, _, _, _ = env.step(actor(obs["policy"]))
    final_qpos = np.array(backend.batch.bind("qpos"), copy=True)
    env.close()
    return targets, events, final_qpos


def replay_ceiling_steps_per_s(num_envs: int, steps: int, decimation: int, threads: int) -> tuple[float, float]:
    """Policy-step equivalents per second of MuJoCo's batched rollout replaying the env's own recorded
    joint targets, resets and randomisation on the same robots (issue 22's like-for-like ceiling: the same
    contacts and the same flailing and falling as the env, minus every line of task code).

    Returns (rate, max |qpos difference| at the end against the env's own run): a difference near zero
    says the replay was the same physics."""
    targets, events, final_qpos = record_env_physics(num_envs, steps, threads)
    replay = MujocoBackend(EnvConfig().robot, num_envs, EnvConfig().physics_dt, num_threads=threads,
                           randomize_per_env=True)
    replay.batch.reset()
    ctrl = replay.batch.bind("ctrl")
    warmup = len(targets) - steps
    start = time.perf_counter()
    for k, target in enumerate(targets):
        if k == warmup:
            start = time.perf_counter()
        for name, args in events[k]:
            getattr(replay, name)(*args)
        ctrl[:] = target
        replay.batch.rollout(nstep=decimation, record=())
    elapsed = time.perf_counter() - start
    for name, args in events[len(targets)]:  # the resets after the last step, as in the env's run
        getattr(replay, name)(*args)
    difference = float(np.abs(np.array(replay.batch.bind("qpos")) - final_qpos).max())
    replay.close()
    return steps * num_envs / elapsed, difference


def ceiling_steps_per_s(num_envs: int, steps: int, decimation: int, threads: int) -> float:
    """Policy-step equivalents per second of bare stepping (standing robots)."""
    robot = get_robot("aliengo")
    model = build_locomotion_model("aliengo", 0.005)
    batch = mujoco.batch.Batch(model, num_envs, nthread=threads)
    qpos = batch.bind("qpos")
    qpos[:] = model.qpos0
    qpos[:, 2] = robot.ground_standing_height
    qpos[:, 7:] = robot.default_joint_pos.numpy()
    batch.bind("ctrl")[:] = robot.default_joint_pos.numpy()
    batch.forward()
    batch.rollout(nstep=10 * decimation, record=())
    start = time.perf_counter()
    batch.rollout(nstep=steps * decimation, record=())
    return steps * num_envs / (time.perf_counter() - start)


def rollout_ceiling_steps_per_s(num_envs: int, steps: int, decimation: int, threads: int) -> float:
    """The same ceiling with ``mujoco.rollout`` (one MjData per thread, full-physics state vectors)."""
    import mujoco.rollout

    robot = get_robot("aliengo")
    model = build_locomotion_model("aliengo", 0.005)
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0
    data.qpos[2] = robot.ground_standing_height
    data.qpos[7:] = robot.default_joint_pos.numpy()
    mujoco.mj_forward(model, data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state0, spec)
    initial = np.tile(state0, (num_envs, 1))
    control = np.tile(robot.default_joint_pos.numpy(), (num_envs, steps * decimation, 1))
    datas = [mujoco.MjData(model) for _ in range(threads)]
    with mujoco.rollout.Rollout(nthread=threads) as runner:
        runner.rollout(model, datas, initial, control[:, :10 * decimation])
        start = time.perf_counter()
        runner.rollout(model, datas, initial, control)
        return steps * num_envs / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100, help="policy steps timed per size")
    parser.add_argument("--envs", type=int, nargs="+", default=[16, 64, 256])
    parser.add_argument("--threads", type=int, default=os.cpu_count() or 1, help="simulation threads (all cores)")
    parser.add_argument("--torch-threads", type=int, default=1, help="threads of the actor and discriminator")
    parser.add_argument("--repeats", type=int, default=3,
                        help="alternate env and ceiling runs this often and keep the best of each (shared machines are noisy)")
    parser.add_argument("--baseline", action="store_true",
                        help="also time the env loop as it was before issue 13 (style scored every step)")
    parser.add_argument("--profile", default="cpu", help="profile whose AMP size the training figure uses")
    parser.add_argument("--training-iterations", type=int, default=20,
                        help="timed training iterations of the end-to-end figure (0 skips it)")
    args = parser.parse_args()
    torch.set_num_threads(args.torch_threads)
    decimation = EnvConfig().decimation
    print(f"cores {os.cpu_count()}, simulation threads {args.threads}, torch threads {args.torch_threads}, "
          f"decimation {decimation}, best of {args.repeats}")
    ratios = {}
    for n in args.envs:
        env_rate = batch = replay = before = 0.0
        difference = float("nan")
        for _ in range(args.repeats):
            env_rate = max(env_rate, env_steps_per_s(n, args.steps, args.threads))
            if args.baseline:
                before = max(before, env_steps_per_s(n, args.steps, args.threads, per_step_style=True))
            rate, difference = replay_ceiling_steps_per_s(n, args.steps, decimation, args.threads)
            replay = max(replay, rate)
            batch = max(batch, ceiling_steps_per_s(n, args.steps, decimation, args.threads))
        ratios[n] = env_rate / replay
        print(f"envs {n:4d}: env loop {env_rate:9.0f} policy steps/s | ceiling: replay of the env's targets "
              f"{replay:8.0f} policy steps/s (final qpos differs by {difference:.1e}) | standing robots "
              f"{batch:8.0f} | env/ceiling {ratios[n]:.2f} (env/standing {env_rate / batch:.2f})"
              + (f" | per-step style (before) {before:.0f} = {before / replay:.2f}" if args.baseline else ""),
              flush=True)
    if 64 in ratios:
        print(f"ratio: {ratios[64]:.2f}")
    if args.training_iterations > 0:
        train_rate, env_rate = training_vs_env_steps_per_s(args.profile, args.training_iterations, args.threads)
        print(f"{args.profile} profile training: end to end {train_rate:.0f} policy steps/s | env only "
              f"{env_rate:.0f} policy steps/s | training/env {train_rate / env_rate:.2f}")
        print(f"training ratio: {train_rate / env_rate:.2f}")


if __name__ == "__main__":
    main()
