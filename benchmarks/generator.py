"""Motion generator throughput: training samples/s, generation frames/s and GFLOP/s vs the matmul peak.

    python benchmarks/generator.py [--threads N] [--quick]

Prints, side by side for the ``smoke`` and ``paper`` network sizes:

* training throughput (samples/s) of each of the four networks, a few
  optimisation steps each on synthetic batches of the profile's shapes;
* generation throughput (frames/s) at batch 1 and batch 256 (40-frame
  transitions, eval mode, inference_mode);
* achieved GFLOP/s of generation (FLOPs of the generation counted with
  ``torch.utils.flop_counter.FlopCounterMode``: matmuls / convolutions /
  bmm only, elementwise work is not counted) against the fp32 matmul peak
  of this machine, measured in the same run with a large ``torch.matmul``;
* the two target checks: paper-size batch-256 generation at >= 30 % of the
  matmul peak, batch-1 generation >= 15x real time at 30 fps (>= 450 frames/s).

Weights are random (throughput does not depend on them). Runs in about
two to three minutes on a 2-core CPU.
"""

from __future__ import annotations

import argparse
import time

import torch

from quadgen.stages.config import generator_profile
from quadgen.stages.generate import Generator
from quadgen.models import state as st
from quadgen.models.cmoe import CMoEDecoder
from quadgen.models.pae import PeriodicAutoencoder
from quadgen.models.phase_predictor import PhasePredictor
from quadgen.models.sampler import InBetweenSampler
from quadgen.robots.spec import get_kinematics, get_robot
from quadgen.training import generator as G
from quadgen.utils import rotations as rot

ROBOT = "aliengo"
GAITS = ("gallop", "tripod", "trotting", "pacing")
FPS = 30.0


def matmul_peak(n: int = 2048, seconds: float = 3.0) -> float:
    a, b = torch.randn(n, n), torch.randn(n, n)
    torch.matmul(a, b)
    reps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        torch.matmul(a, b)
        reps += 1
    dt = (time.perf_counter() - t0) / reps
    return 2.0 * n**3 / dt / 1e9


def _states(*lead, gen: torch.Generator) -> torch.Tensor:
    spec = get_robot(ROBOT)
    T = lead[-1] if len(lead) > 1 else 1
    x = torch.arange(T, dtype=torch.float32) * 0.03
    pos = torch.zeros(*lead, 3)
    pos[..., 0] = x if len(lead) > 1 else 0.0
    pos[..., 2] = spec.standing_height
    yaw = 0.3 * torch.randn(*lead[:-1] or (1,), generator=gen)
    q = rot.yaw_quaternion(yaw.reshape(*lead[:-1], *([1] if len(lead) > 1 else [])).expand(*lead)) if len(lead) > 1 \
        else rot.yaw_quaternion(yaw.expand(*lead))
    j = spec.default_joint_pos.float() + 0.2 * torch.randn(*lead, 12, generator=gen)
    return st.pack_state(pos, q.float(), j)


def build(profile: str):
    cfg = generator_profile(profile).resolved(FPS, GAITS)
    torch.manual_seed(0)
    return cfg, PeriodicAutoencoder(cfg.pae), CMoEDecoder(cfg.cmoe), InBetweenSampler(cfg.sampler), PhasePredictor(cfg.phase_predictor)


def time_steps(loss_fn, model, batch, steps: int, params=None) -> float:
    """Seconds per optimisation step (one warm-up step first)."""
    params = params if params is not None else [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=1e-4)
    model.train()
    loss, _ = loss_fn(batch)
    loss.backward()
    t0 = time.perf_counter()
    for _ in range(steps):
        opt.zero_grad(set_to_none=True)
        loss, _ = loss_fn(batch)
        loss.backward()
        opt.step()
    return (time.perf_counter() - t0) / steps


def training_throughput(profile: str, steps: int) -> dict[str, float]:
    cfg, pae, cmoe, sampler, pred = build(profile)
    g = torch.Generator().manual_seed(0)
    spec, kin = get_robot(ROBOT), get_kinematics(ROBOT)
    lower, upper = spec.lower.float(), spec.upper.float()
    dev = torch.device("cpu")
    out = {}
    B = cfg.pae_train.batch_size
    out["pae"] = B / time_steps(G.PAELoss(pae), pae, {"windows": torch.randn(B, 12, cfg.pae.window, generator=g)}, steps)
    B, Lc = cfg.cmoe_train.batch_size, cfg.sequences.crop_frames
    s = _states(B, Lc, gen=g)
    batch = {"s": s, "v": st.sequence_velocity(s, 1 / FPS), "p": torch.randn(B, Lc, cfg.cmoe.phase_dim, generator=g),
             "seed": torch.tensor(1)}
    loss = G.CMoELoss(cmoe, kin, lower, upper, cfg.cmoe_loss_weights, cfg.foot_height_threshold, spec.foot_radius,
                      1 / FPS, dev)
    out["cmoe"] = B / time_steps(loss, cmoe, batch, steps)
    B, C, n = cfg.sampler_train.batch_size, cfg.sequences.context_frames, cfg.sequences.transition_max
    I = cfg.pae.phase_channels
    s = _states(B, C + n, gen=g)
    batch = {"s": s, "p": torch.randn(B, C + n, 2 * I, generator=g), "amplitude": torch.rand(B, C + n, I, generator=g),
             "frequency": torch.rand(B, C + n, I, generator=g) * 3, "v": st.sequence_velocity(s, 1 / FPS),
             "gait": torch.randint(0, 4, (B,), generator=g), "transition": torch.tensor(n), "seed": torch.tensor(1)}
    cmoe.eval()
    cmoe.requires_grad_(False)
    loss = G.SamplerLoss(sampler, cmoe, kin, lower, upper, cfg.sampler_loss_weights, cfg.foot_height_threshold,
                         spec.foot_radius, 1 / FPS, C, dev, cfg.sampler_distance)
    out["sampler"] = B / time_steps(loss, sampler, batch, steps)
    B = cfg.phase_predictor_train.batch_size
    batch = {"features": torch.randn(B, cfg.phase_predictor.input_dim, generator=g),
             "phase": torch.randn(B, 2 * I, generator=g), "frequency": torch.rand(B, I, generator=g), "seed": torch.tensor(1)}
    out["phase_predictor"] = B / time_steps(G.PhasePredictorLoss(pred, cfg.phase_predictor_loss_weights, dev), pred, batch, steps)
    out["_sampler_transition"] = n
    out["_crop"] = Lc
    return out


def generation(profile: str, batch: int, n_frames: int, reps: int, fast: bool = True) -> dict[str, float]:
    from torch.utils.flop_counter import FlopCounterMode

    cfg, pae, cmoe, sampler, pred = build(profile)
    gen = Generator(pae, cmoe, sampler, pred, robot=ROBOT, fps=FPS, gaits=GAITS, info={"context_frames": 1}, fast=fast)
    g = torch.Generator().manual_seed(1)
    start, target = _states(batch, gen=g), _states(batch, gen=g)
    target[:, 0] += 1.0
    gen.generate(start, target, n_frames, "trotting")
    counter = FlopCounterMode(display=False)
    with counter:
        gen.generate(start, target, n_frames, "trotting")
    flops = counter.get_total_flops()
    t0 = time.perf_counter()
    for _ in range(reps):
        gen.generate(start, target, n_frames, "trotting")
    dt = (time.perf_counter() - t0) / reps
    return {"frames_per_s": batch * n_frames / dt, "gflops": flops / dt / 1e9, "flop_per_frame": flops / (batch * n_frames),
            "s_per_call": dt}


def memory_bandwidth(mb: int = 256, seconds: float = 1.0) -> float:
    """GB/s of reading a large fp32 tensor (``sum``), the bound of batch-1 generation (weights read each frame)."""
    x = torch.ones(mb * (1 << 20) // 4)
    x.sum()
    reps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        x.sum()
        reps += 1
    return x.numel() * 4 * reps / (time.perf_counter() - t0) / 1e9


def weight_bytes(profile: str) -> int:
    """Bytes of the sampler + CMoE parameters read by one generated frame (PAE and predictor run once per call)."""
    _, _, cmoe, sampler, _ = build(profile)
    return sum(p.numel() * p.element_size() for m in (cmoe, sampler) for p in m.parameters()) - sum(
        p.numel() * p.element_size() for p in cmoe.encoder.parameters())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    threads = torch.get_num_threads()
    t_all = time.perf_counter()
    print(f"torch {torch.__version__}, {threads} threads")
    peak = matmul_peak(seconds=1.5 if args.quick else 2.5)
    bw = memory_bandwidth()
    print(f"fp32 matmul peak (2048^3 torch.matmul): {peak:.1f} GFLOP/s; memory read bandwidth: {bw:.1f} GB/s\n")

    tr = {"smoke": training_throughput("smoke", 2 if args.quick else 3), "paper": training_throughput("paper", 1)}
    print("training throughput, samples/s (synthetic batches of the profile's shapes, Adam step included)")
    print(f"{'network':<18}{'smoke':>12}{'paper':>12}")
    for net in G.NETWORKS:
        print(f"{net:<18}{tr['smoke'][net]:>12.1f}{tr['paper'][net]:>12.2f}")
    print(f"(CMoE crops {tr['smoke']['_crop']} / {tr['paper']['_crop']} frames, sampler transitions "
          f"{tr['smoke']['_sampler_transition']} / {tr['paper']['_sampler_transition']} frames)\n")

    n = 40
    rows = []
    for p in ("smoke", "cpu", "paper"):
        for b, th in ((1, 1), (1, threads), (256, threads)):
            if b == 1 and th == 1 and threads == 1 and rows and rows[-1][:3] == (p, 1, 1):
                continue
            torch.set_num_threads(th)
            reps = 2 if b == 256 else 3
            rows.append((p, b, th, "fused", generation(p, b, n, reps)))
        torch.set_num_threads(threads)
    torch.set_num_threads(threads)
    for p, b in (("smoke", 1), ("paper", 256)):
        rows.append((p, b, threads, "reference", generation(p, b, n, 2, fast=False)))
    print(f"generation throughput ({n}-frame transitions, eval, inference_mode; FLOPs = matmul/bmm/conv only)")
    print(f"{'size':<7}{'batch':>6}{'thr':>4}{'path':>10}{'frames/s':>11}{'x realtime':>11}{'MFLOP/fr':>10}"
          f"{'GFLOP/s':>9}{'% peak':>8}")
    for p, b, th, path, r in rows:
        print(f"{p:<7}{b:>6}{th:>4}{path:>10}{r['frames_per_s']:>11.0f}{r['frames_per_s'] / FPS:>11.1f}"
              f"{r['flop_per_frame'] / 1e6:>10.2f}{r['gflops']:>9.2f}{100 * r['gflops'] / peak:>8.1f}")
    wb = {p: weight_bytes(p) for p in ("smoke", "cpu", "paper")}
    print("batch-1 bound from memory traffic (sampler + decoder weights read once per frame): " + ", ".join(
        f"{p} {wb[p] / 1e6:.1f} MB -> <= {bw * 1e9 / wb[p]:.0f} frames/s" for p in wb))

    def best(p, b):
        return max((r for q, bb, _, path, r in rows if q == p and bb == b and path == "fused"),
                   key=lambda r: r["frames_per_s"])

    big = best("paper", 256)
    print("\ntarget checks")
    print(f"  paper batch-256 generation >= 30% of matmul peak: {100 * big['gflops'] / peak:.1f}% "
          f"({big['gflops']:.1f} of {peak:.1f} GFLOP/s) -> {'PASS' if big['gflops'] >= 0.3 * peak else 'MISS'}")
    for p in ("smoke", "cpu", "paper"):
        one = best(p, 1)
        ok = one["frames_per_s"] >= 15 * FPS
        print(f"  {p} batch-1 generation >= 450 frames/s (15x real time at 30 fps): {one['frames_per_s']:.0f} frames/s "
              f"-> {'PASS' if ok else 'MISS'}")
    print(f"\nwall time {time.perf_counter() - t_all:.0f} s")


if __name__ == "__main__":
    main()
