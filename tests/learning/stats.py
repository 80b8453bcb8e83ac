"""The statistics the learning tests assert on, one function per test, each a pure function of a seed.

A learning test trains something small and checks that it learnt. On a CPU, 30-40 RL iterations or a
few hundred gradient steps amplify float differences (MKL and oneDNN pick other kernels on another
instruction set, another thread count sums in another order) into another policy. So one seed is a
draw, not a result: each test measures its statistic over several seeds and asserts on the median
and on k of n seeds, with thresholds set from the measured distribution and a margin below its worst
seed (the distributions are written in the tests' docstrings).

Seed 0 of every function reproduces the single-seed test it replaced, bit for bit on one machine.

Print the distributions (the numbers the docstrings quote) with::

    python -m tests.learning.stats --seeds 0-6 [--only style,ppo,disc,generator,rsmt]

run from the repository root; set ``ATEN_CPU_CAPABILITY=avx2 ONEDNN_MAX_CPU_ISA=AVX2
MKL_ENABLE_INSTRUCTIONS=AVX2`` to force the AVX2 kernels on an AVX-512 machine.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import torch

from quadgen.baselines import rsmt as rsmt_lib
from quadgen.baselines.interpolation import hold_last_frame, linear_interpolation
from quadgen.stages.config import generator_profile, rsmt_profile
from quadgen.data.dataset_build import build_dataset
from quadgen.data.formats import read_clip
from quadgen.training.trained_generator import load_generator
from quadgen.metrics.inbetween import InbetweenBenchmarkConfig, evaluate_inbetween
from quadgen.models.pae import PeriodicAutoencoder
from quadgen.rl.config import rl_train_config
from quadgen.rl.discriminator import Discriminator
from quadgen.rl.export import deterministic_actions
from quadgen.rl.motion_library import MotionLibrary
from quadgen.rl.runner import MemoryLogWriter, make_runner, train
from quadgen.sim.config import EnvConfig, RandomizationConfig, RewardConfig
from quadgen.sim.env import LocomotionEnv
from quadgen.training import generator as generator_training

#: robots per environment in the RL learning statistics
NUM_ENVS = 64


# ----------------------------------------------------------------------------- summaries
def summary(values: Sequence[float]) -> dict[str, float]:
    """min / median / max / mean of a statistic over seeds (what the docstrings quote)."""
    v = [float(x) for x in values]
    return {"n": len(v), "min": min(v), "median": statistics.median(v), "max": max(v), "mean": statistics.fmean(v)}


def count_above(values: Sequence[float], threshold: float) -> int:
    """How many seeds clear ``threshold`` (strictly above)."""
    return sum(float(v) > threshold for v in values)


def count_below(values: Sequence[float], threshold: float) -> int:
    """How many seeds stay strictly under ``threshold``."""
    return sum(float(v) < threshold for v in values)


# ----------------------------------------------------------------------------- RL: data and env
def walk_turn_expert(data_dir: Path) -> MotionLibrary:
    """The expert pairs of the arclab AlienGo walk-turn clip (the RL learning tests' reference)."""
    return MotionLibrary([read_clip(Path(data_dir) / "arclab_aliengo" / "walk_turn.txt")], policy_dt=0.02)


def learning_env(expert: MotionLibrary, rewards: RewardConfig, seed: int, command=None,
                 num_envs: int = NUM_ENVS) -> LocomotionEnv:
    # randomisation off: the learning signal, not robustness, is under test
    env = LocomotionEnv(EnvConfig(num_envs=num_envs, num_threads=1, rewards=rewards, episode_length_s=5.0,
                                  randomization=RandomizationConfig(enabled=False)), reference=expert, seed=seed)
    if command is not None:
        env.set_fixed_command(torch.tensor(command))
    return env


def small_rl(iterations: int, seed: int, disc_hidden=(128, 64)):
    """A small actor-critic and discriminator; the RL seed is ``seed + 1`` (seed 0: the old tests' 1)."""
    return rl_train_config({
        "policy": {"actor_hidden_dims": [64, 64], "critic_hidden_dims": [64, 64], "init_noise_std": 0.5},
        "ppo": {"num_steps_per_env": 24, "num_learning_epochs": 5, "num_mini_batches": 4},
        "amp": {"disc_hidden_dims": list(disc_hidden), "replay_capacity": 20_000, "batch_size": 256},
        "max_iterations": iterations, "save_interval": 10_000, "console": "none", "seed": seed + 1,
    })


def _trained_and_initial(expert, make_env, cfg, iterations: int, work: Path):
    runner = make_runner(make_env(), expert, cfg, log_dir=work, writer=MemoryLogWriter())
    runner.save(str(work / "initial.pt"))
    train(runner, iterations=iterations)
    initial = make_runner(make_env(), expert, cfg, log_dir=None)
    initial.load(str(work / "initial.pt"))
    return initial, runner


# ----------------------------------------------------------------------------- RL statistics
def discriminator_separation(expert: MotionLibrary, seed: int) -> dict[str, float]:
    """Random actions (N(0, 1), 0.25 rad joint-target noise) on the real env against expert pairs, 1280 of
    each; the discriminator trains 200 steps with its own loss (LSGAN + gradient penalty) on 75 % and is
    judged on the rest: the share of held-out pairs on the right side of 0, and the style-reward gap."""
    env = learning_env(expert, RewardConfig(), seed, num_envs=32)
    g = torch.Generator().manual_seed(seed)
    s, s_next = [], []
    for _ in range(40):
        s.append(env.get_amp_observations().clone())
        _, _, _, extras = env.step(torch.randn(32, 12, generator=g))
        s_next.append(extras["amp_obs_next"].clone())  # before any reset: a true transition
    ps, ps_next = torch.cat(s), torch.cat(s_next)
    es, es_next = expert.sample_amp_pairs(ps.shape[0], torch.Generator().manual_seed(seed + 1))
    k = int(0.75 * ps.shape[0])
    torch.manual_seed(seed)
    disc = Discriminator(hidden=(128, 64))
    disc.update_normalizer(es[:k], es_next[:k], ps[:k], ps_next[:k])
    opt = torch.optim.Adam(disc.parameters(), lr=1e-3)
    gb = torch.Generator().manual_seed(seed + 2)
    for _ in range(200):
        i, j = torch.randint(0, k, (256,), generator=gb), torch.randint(0, k, (256,), generator=gb)
        loss = disc.loss(es[i], es_next[i], ps[j], ps_next[j], grad_penalty_weight=10.0)
        opt.zero_grad()
        loss.total.backward()
        opt.step()
    disc.eval()
    with torch.no_grad():
        expert_right = float((disc(es[k:], es_next[k:]) > 0).float().mean())
        policy_right = float((disc(ps[k:], ps_next[k:]) < 0).float().mean())
        gap = float(disc.style_reward(es[k:], es_next[k:]).mean() - disc.style_reward(ps[k:], ps_next[k:]).mean())
    return {"expert_right": expert_right, "policy_right": policy_right, "style_gap": gap}


def _policy_pairs(runner, make_env, steps: int = 100) -> tuple[torch.Tensor, torch.Tensor]:
    """(s, s') AMP observation pairs of deterministic actions, ``steps`` steps of every robot."""
    env = make_env()
    obs = env.get_observations()
    s, s_next = [], []
    with torch.no_grad():
        for _ in range(steps):
            s.append(env.get_amp_observations().clone())
            obs, _, _, extras = env.step(deterministic_actions(runner, obs["policy"]))
            s_next.append(extras["amp_obs_next"].clone())
    return torch.cat(s), torch.cat(s_next)


def mmd_to_expert(pairs: tuple[torch.Tensor, torch.Tensor], expert: MotionLibrary, seed: int,
                  n: int = 2000) -> float:
    """Squared maximum mean discrepancy (Gretton et al. 2012, "A Kernel Two-Sample Test") between
    ``n`` policy pairs and ``n`` expert pairs, on [s, s'] standardised by the expert's statistics, with a
    Gaussian kernel of the median-heuristic bandwidth taken over the expert sample. A judge no training
    saw: 0 when the two distributions agree, larger the more they differ."""
    g = torch.Generator().manual_seed(seed + 7)
    es, es_next = expert.sample_amp_pairs(n, g)
    x = torch.cat(pairs, dim=-1).double()
    x = x[torch.randperm(x.shape[0], generator=g)[:n]]
    y = torch.cat([es, es_next], dim=-1).double()
    mu, sd = y.mean(0), y.std(0).clamp_min(1e-6)
    x, y = (x - mu) / sd, (y - mu) / sd
    bandwidth2 = torch.cdist(y, y).pow(2).median().clamp_min(1e-12)

    def k(a, b):
        return torch.exp(-torch.cdist(a, b).pow(2) / bandwidth2)

    return float(k(x, x).mean() + k(y, y).mean() - 2 * k(x, y).mean())


def _mean_style(disc, pairs) -> float:
    with torch.no_grad():
        return float(disc.style_reward(*pairs).mean())


def style_gain(expert: MotionLibrary, seed: int, work: Path, iterations: int = 30) -> dict[str, float]:
    """``iterations`` AMP iterations with the style reward alone (task and regularisation weights 0). The
    discriminator keeps moving, so the initial and the trained policy are both scored (deterministic
    actions, 100 steps, 64 robots) by the same, final discriminator; ``ratio`` = trained / initial."""
    rewards = RewardConfig(task_weight=0.0, regularization_weight=0.0, style_weight=1.0)

    def make_env():
        return learning_env(expert, rewards, seed)

    initial, runner = _trained_and_initial(expert, make_env, small_rl(iterations, seed), iterations, work)
    disc = runner.alg.discriminator
    disc.eval()
    initial_pairs, trained_pairs = _policy_pairs(initial, make_env), _policy_pairs(runner, make_env)
    before, after = _mean_style(disc, initial_pairs), _mean_style(disc, trained_pairs)
    mmd0, mmd1 = mmd_to_expert(initial_pairs, expert, seed), mmd_to_expert(trained_pairs, expert, seed)
    return {"before": before, "after": after, "ratio": after / before,
            "mmd_before": mmd0, "mmd_after": mmd1, "mmd_ratio": mmd1 / mmd0}


def _tracking(runner, make_env, steps: int = 100) -> tuple[float, float]:
    """(mean linear-velocity tracking term, mean forward speed m/s) of deterministic actions."""
    env = make_env()
    obs = env.get_observations()
    track, speed = [], []
    with torch.no_grad():
        for _ in range(steps):
            obs, _, _, extras = env.step(deterministic_actions(runner, obs["policy"]))
            track.append(float(extras["log"]["reward/track_lin_vel_xy_exp"]))
            speed.append(float(env.last_state.base_lin_vel_b[:, 0].mean()))
    return sum(track) / steps, sum(speed) / steps


def tracking_gain(expert: MotionLibrary, seed: int, work: Path, iterations: int = 40) -> dict[str, float]:
    """``iterations`` of PPO on the task reward (task weight 1, regularisation 0.5, style 0), the command
    pinned at 0.5 m/s forward; initial vs trained policy with deterministic actions (100 steps, 64 robots):
    the tracking term exp(-4 |v_cmd - v|^2) and the mean forward speed."""
    rewards = RewardConfig(preset="paper", combination="weighted", task_weight=1.0, regularization_weight=0.5,
                           style_weight=0.0)

    def make_env():
        return learning_env(expert, rewards, seed, command=[0.5, 0.0, 0.0])

    # the discriminator is unused (style weight 0): keep it small
    cfg = small_rl(iterations, seed, disc_hidden=(32,))
    initial, runner = _trained_and_initial(expert, make_env, cfg, iterations, work)
    (track0, speed0), (track1, speed1) = _tracking(initial, make_env), _tracking(runner, make_env)
    return {"track_before": track0, "track_after": track1, "track_ratio": track1 / track0,
            "speed_before": speed0, "speed_after": speed1, "speed_gain": speed1 - speed0}


# ----------------------------------------------------------------------------- in-between statistics
def a1_dataset(data_dir: Path):
    """The gait data set of the 13 public A1 clips (the tiny trainings' data)."""
    clips = [read_clip(p) for p in sorted((Path(data_dir) / "amp_a1").glob("*.txt")) if "LICENSE" not in p.name]
    return build_dataset(clips)


#: the tiny trainings' benchmark: test split, 3 context frames, every 2nd start; the A1 set has synthetic
#: tripods only, included here where learning is the question
GENERATOR_WINDOWS = InbetweenBenchmarkConfig(lengths=(10,), context_frames=3, stride=2, max_sequences=512,
                                             include_synthetic=True)
RSMT_WINDOWS = InbetweenBenchmarkConfig(lengths=(7,), context_frames=3, stride=2, max_sequences=512,
                                        include_synthetic=True)


def _pooled(rows, metric: str) -> float:
    """Sequence-weighted mean of ``metric`` over the gait rows."""
    n = sum(r["sequences"] for r in rows)
    return sum(r[metric] * r["sequences"] for r in rows) / n


def _against_hold(model, dataset, cfg: InbetweenBenchmarkConfig) -> dict[str, float]:
    """Pooled ratios to hold-last-frame (whole transition, last frame), the worst gait's, and the lerp's."""
    ours = evaluate_inbetween(model, dataset, cfg)
    hold = evaluate_inbetween(hold_last_frame, dataset, cfg)
    lerp = evaluate_inbetween(linear_interpolation, dataset, cfg)
    if any(o["sequences"] != h["sequences"] or o["sequences"] == 0 for o, h in zip(ours, hold)):
        counts = [(o["sequences"], h["sequences"]) for o, h in zip(ours, hold)]
        raise AssertionError(f"window counts differ or are empty: {counts}")
    out = {}
    for metric, short in (("l2_pos_mean", "whole"), ("l2_pos_last", "last")):
        out[f"{short}_vs_hold"] = _pooled(ours, metric) / _pooled(hold, metric)
        out[f"worst_gait_{short}_vs_hold"] = max(o[metric] / h[metric] for o, h in zip(ours, hold))
    out["whole_vs_lerp"] = _pooled(ours, "l2_pos_mean") / _pooled(lerp, "l2_pos_mean")
    out["lerp_whole_vs_hold"] = _pooled(lerp, "l2_pos_mean") / _pooled(hold, "l2_pos_mean")
    return out


#: the control of a learning statistic: the same networks after one gradient step of each trainer, i.e.
#: what the statistic reads when nothing was learnt (the target correction and the data are the same)
UNTRAINED = {name: {"steps": 1, "checkpoint_every": 1, "log_every": 1}
             for name in ("pae_train", "cmoe_train", "sampler_train", "phase_predictor_train")}


def generator_scores(dataset, seed: int, work: Path, untrained: bool = False) -> dict[str, float]:
    """The tiny generator (``configs/tiny.yaml`` at ``seed``; ``untrained``: one step per network, the
    control) against hold-last and the lerp (target reach on both phase paths is a by-construction check
    of tests/test_generate.py)."""
    cfg = generator_profile("tiny", seed=seed, overrides=UNTRAINED if untrained else None)
    generator_training.train_generator(dataset, cfg, work)
    gen = load_generator(work)
    out = _against_hold(gen.as_model(), dataset, GENERATOR_WINDOWS)
    # the networks' own output, before the target correction that makes hold-last into the lerp
    gen.sampler.cfg.target_correction = "none"
    raw = _against_hold(gen.as_model(), dataset, GENERATOR_WINDOWS)
    out |= {f"raw_{k}": v for k, v in raw.items() if not k.startswith("lerp")}
    out |= training_loss_ratios(work)
    return out


def training_loss_ratios(work: Path) -> dict[str, float]:
    """Per network of ``generator.json``: mean logged loss of the last quarter over the first quarter."""
    doc = json.loads((work / "generator.json").read_text())
    out = {}
    for net, entry in doc["networks"].items():
        losses = torch.tensor([loss for _, loss in generator_training.model_info(work / entry["path"])["loss_history"]])
        q = max(1, len(losses) // 4)
        out[f"{net}_loss_last_over_first"] = float(losses[-q:].mean() / losses[:q].mean())
    return out


def rsmt_scores(dataset, seed: int, work: Path, untrained: bool = False) -> dict[str, float]:
    """Tiny RSMT (``configs/tiny.yaml`` at ``seed``; ``untrained``: the one-step control) against
    hold-last and the lerp."""
    rsmt_lib.train_rsmt(dataset, rsmt_profile("tiny", seed=seed, generator_overrides=UNTRAINED if untrained else None),
                        work)
    return _against_hold(rsmt_lib.load_rsmt(work).as_model(), dataset, RSMT_WINDOWS)


def pae_sine(seed: int) -> dict[str, float]:
    """A PAE (3 channels, 2 phase channels, 31-frame windows at 15 fps) trained 100 AdamW steps on sines of
    2 Hz with random phases: final loss over the first, and the worst relative error of the learned
    frequency and of the phase's advance speed (cycles/s) against 2 Hz over the strong channels."""
    torch.manual_seed(seed)
    n, fps, f0 = 31, 15.0, 2.0
    pae = PeriodicAutoencoder(input_channels=3, phase_channels=2, window=n, fps=fps)
    opt = torch.optim.AdamW(pae.parameters(), lr=3e-3, weight_decay=1e-4)
    t = (torch.arange(n) - (n - 1) / 2) / fps
    amp = torch.tensor([1.0, 0.5, -0.8]).view(1, 3, 1)

    def batch(b=16):
        return amp * torch.sin(2 * math.pi * (f0 * t + torch.rand(b, 1, 1)))

    first = None
    for _ in range(100):
        out = pae(batch())
        loss = ((out.reconstruction - out.target) ** 2).mean()
        first = first if first is not None else loss.item()
        opt.zero_grad()
        loss.backward()
        opt.step()
    pae.eval()
    with torch.no_grad():
        m = pae.phase_manifold(batch(32))
        strong = m.amplitude.mean(0) > 0.1
        shifted = amp * torch.sin(2 * math.pi * f0 * (t + torch.arange(8).view(8, 1, 1) / fps))
        S = pae.phase_manifold(shifted).shift
    if not bool(strong.any()):
        return {"loss_last_over_first": loss.item() / first, "strong_channels": 0.0,
                "frequency_rel_error": math.inf, "phase_speed_rel_error": math.inf}
    dS = torch.remainder(S[1:] - S[:-1] + 0.5, 1.0) - 0.5
    speed = (dS.mean(0) * fps).abs()[strong]
    return {"loss_last_over_first": loss.item() / first, "strong_channels": float(strong.sum()),
            "frequency_rel_error": float(((m.frequency.mean(0)[strong] - f0).abs() / f0).max()),
            "phase_speed_rel_error": float(((speed - f0).abs() / f0).max())}


# ----------------------------------------------------------------------------- over seeds
def over_seeds(measure: Callable[[int, Path], dict[str, float]], seeds: Sequence[int]) -> dict[str, list[float]]:
    """``measure(seed, work_dir)`` for every seed, each in a fresh temporary directory: {statistic: [per seed]}."""
    table: dict[str, list[float]] = {}
    for seed in seeds:
        with tempfile.TemporaryDirectory(prefix=f"learning_{seed}_") as work:
            for key, value in measure(int(seed), Path(work)).items():
                table.setdefault(key, []).append(float(value))
    return table


def _seed_list(text: str) -> list[int]:
    if "-" in text:
        lo, hi = text.split("-")
        return list(range(int(lo), int(hi) + 1))
    return [int(s) for s in text.split(",")]


def main(argv: list[str] | None = None) -> int:
    from tests.conftest import _data_dir  # the tests' own data-directory rule

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="0-4", help="e.g. 0-6 or 0,3,5")
    p.add_argument("--only", default="pae,disc,style,ppo,generator,rsmt",
                   help="also: generator_untrained, rsmt_untrained (the one-step controls)")
    p.add_argument("--iterations", type=int, default=None, help="RL iterations (default: each test's own)")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    seeds, data_dir = _seed_list(args.seeds), _data_dir()
    chosen = args.only.split(",")
    expert = walk_turn_expert(data_dir) if {"disc", "style", "ppo"} & set(chosen) else None
    dataset = a1_dataset(data_dir) if any(c.startswith(("generator", "rsmt")) for c in chosen) else None
    its = {} if args.iterations is None else {"iterations": args.iterations}
    measures = {
        "disc": lambda s, w: discriminator_separation(expert, s),
        "pae": lambda s, w: pae_sine(s),
        "style": lambda s, w: style_gain(expert, s, w, **its),
        "ppo": lambda s, w: tracking_gain(expert, s, w, **its),
        "generator": lambda s, w: generator_scores(dataset, s, w),
        "rsmt": lambda s, w: rsmt_scores(dataset, s, w),
        "generator_untrained": lambda s, w: generator_scores(dataset, s, w, untrained=True),
        "rsmt_untrained": lambda s, w: rsmt_scores(dataset, s, w, untrained=True),
    }
    print(json.dumps({"cpu_capability": torch.backends.cpu.get_cpu_capability(), "seeds": seeds}), flush=True)
    for name in chosen:
        table = over_seeds(measures[name], seeds)
        print(json.dumps({"test": name, **its, "per_seed": table,
                          "summary": {k: summary(v) for k, v in table.items()}}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
