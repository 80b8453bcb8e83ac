"""The prepared device check of the MuJoCo Warp backend: one script, under 8 minutes on a GPU machine.

Stages (each one's numbers are written to ``<out>/gpu_check.json`` as soon as it ends, so a run cut
short still leaves what it measured):

1. ``install``     the ``gpu`` extra (mujoco-warp, warp-lang, pinned in constraints.txt) when missing;
                   ``--wheels DIR`` installs from a folder of wheels (a machine without a registry);
2. ``equivalence`` tests/sim/test_mjwarp_backend.py on ``--device`` (QUADGEN_MJWARP_TEST_DEVICE);
3. ``throughput``  the AMP env loop (actor MLP [512, 256, 128] + ``LocomotionEnv.step`` with domain
                   randomisation + the discriminator's style reward) and bare physics, at each
                   ``--robots`` count, on mjwarp; the CPU MuJoCo backend at the smallest count for scale;
4. ``training``    trotting (mocap arm) with ``quadgen.stages.policy.train_policy`` at ``--train-robots``
                   for ``--minutes`` (paper networks and PPO/AMP settings), the end-to-end rate from
                   rsl-rl's ``Perf/total_fps``;
5. ``evaluation``  the trained policy in CPU MuJoCo and PyBullet through
                   ``quadgen.stages.evaluation.evaluate_trained_policy`` at fixed commands (mixed
                   placement: trained on the device, judged by the CPU simulators);
6. figures         throughput bars, learning curves, command tracking and gait phase per simulator.

On a GPU machine (defaults: CUDA, 1024 and 4096 robots, 3 minutes of training)::

    python benchmarks/gpu_check.py --out "$OUT"

The small CPU-device mode (the Warp CPU device; a check that everything runs, not a speed figure)::

    python benchmarks/gpu_check.py --device cpu --robots 16 --minutes 0.5 --out reports/gpu/cpu_device

Prints one line per stage and ``gpu_check: ok`` (or the failed stages) at the end; exit 1 if a stage failed.
"""

from __future__ import annotations

import argparse
import datetime
import importlib.util
import json
import math
import os
import platform
import re
import subprocess
import sys
import time
import traceback
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
GPU_PINS = ("mujoco-warp==4.0.0", "warp-lang==1.20.1")
EVAL_COMMANDS = ((0.5, 0.0, 0.0), (1.0, 0.0, 0.0))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--device", default="cuda", help="Warp/torch device of rollouts and updates (cuda, cuda:1, cpu)")
    p.add_argument("--robots", type=int, nargs="+", default=[1024, 4096], help="robot counts of the throughput stage")
    p.add_argument("--train-robots", type=int, default=None, help="robots of the trotting training (default: the largest --robots)")
    p.add_argument("--minutes", type=float, default=3.0, help="wall-clock budget of the trotting training")
    p.add_argument("--throughput-steps", type=int, default=100, help="timed policy steps per throughput size")
    p.add_argument("--eval-robots", type=int, default=8)
    p.add_argument("--eval-seconds", type=float, default=20.0)
    p.add_argument("--out", default=os.environ.get("OUT", str(REPO / "runs" / "gpu_check")))
    p.add_argument("--wheels", default=None, help="install the extra from this folder of wheels (no registry)")
    p.add_argument("--skip", nargs="*", default=[], choices=["install", "equivalence", "throughput", "training", "evaluation"])
    args = p.parse_args(argv)
    args.train_robots = args.train_robots or max(args.robots)
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("MPLBACKEND", "Agg")
    started = time.perf_counter()
    report: dict = {"format": "quadgen.gpu_check", "started_utc": _utc(), "args": vars(args) | {"out": str(out)},
                    "commit": _git("rev-parse", "HEAD"), "stages": {}}
    failed: list[str] = []

    def stage(name: str, fn) -> None:
        if name in args.skip:
            report["stages"][name] = {"skipped": True}
            return
        t0 = time.perf_counter()
        print(f"[gpu_check] {name} ...", flush=True)
        try:
            result = fn()
            result["seconds"] = round(time.perf_counter() - t0, 1)
        except Exception as exc:  # a failed stage is recorded and the next ones still run
            failed.append(name)
            result = {"error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()[-4000:],
                      "seconds": round(time.perf_counter() - t0, 1)}
        report["stages"][name] = result
        report["total_seconds"] = round(time.perf_counter() - started, 1)
        _write_json(out / "gpu_check.json", report)
        summary = {k: v for k, v in result.items() if k not in ("traceback", "log_tail", "per_size", "runs")}
        print(f"[gpu_check] {name}: {json.dumps(summary, default=str)[:1500]}", flush=True)

    stage("install", lambda: install_extra(args.wheels))
    report["environment"] = environment(args.device)
    stage("equivalence", lambda: equivalence(args.device, out))
    stage("throughput", lambda: throughput(args.device, args.robots, args.throughput_steps, out))
    stage("training", lambda: training(args.device, args.train_robots, args.minutes, out))
    if "training" not in failed and "training" not in args.skip:
        stage("evaluation", lambda: evaluation(out, args.eval_robots, args.eval_seconds))
    report["figures"] = figures(out, report)
    report["total_seconds"] = round(time.perf_counter() - started, 1)
    report["failed_stages"] = failed
    _write_json(out / "gpu_check.json", report)
    print(f"[gpu_check] {report['total_seconds']} s in all; numbers in {out / 'gpu_check.json'}")
    print("gpu_check: ok" if not failed else f"gpu_check: failed stages {failed}")
    return 1 if failed else 0


# ------------------------------------------------------------------ stages
def install_extra(wheels: str | None) -> dict:
    have = {m: importlib.util.find_spec(m) is not None for m in ("warp", "mujoco_warp")}
    if all(have.values()):
        return {"installed_before": True}
    cmd = [sys.executable, "-m", "pip", "install", "-q", "-c", str(REPO / "constraints.txt"), *GPU_PINS]
    if wheels:
        cmd[4:4] = ["--no-index", "--find-links", str(wheels)]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"pip install of the gpu extra failed: {proc.stderr.strip()[-800:]}")
    importlib.invalidate_caches()
    return {"installed_before": False, "install_seconds": round(time.perf_counter() - t0, 1), "command": " ".join(cmd)}


def environment(device: str) -> dict:
    import torch

    info = {"python": platform.python_version(), "torch": torch.__version__, "device": device,
            "torch_cuda": torch.cuda.is_available(), "cpu_count": os.cpu_count(), "host": platform.node()}
    if torch.cuda.is_available():
        info["gpu"] = torch.cuda.get_device_name(0)
    try:
        import mujoco
        import mujoco_warp
        import warp

        info.update(mujoco=mujoco.__version__, mujoco_warp=mujoco_warp.__version__, warp=warp.__version__,
                    warp_cuda=bool(warp.is_cuda_available()))
    except Exception as exc:
        info["import_error"] = f"{type(exc).__name__}: {exc}"
    return info


def equivalence(device: str, out: Path) -> dict:
    env = os.environ | {"QUADGEN_MJWARP_TEST_DEVICE": device, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    cmd = [sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider", str(REPO / "tests/sim/test_mjwarp_backend.py")]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=REPO)
    log = proc.stdout + proc.stderr
    (out / "equivalence.log").write_text(log)
    result = {"returncode": proc.returncode, "summary": (re.findall(r"^=*\s*(\d+ passed.*|.*failed.*)$", log, re.M) or ["?"])[-1]}
    for label, pattern in (("mjwarp_vs_mujoco", r"mjwarp vs mujoco, largest differences: (\{.*\})"),
                           ("mujoco_gain_2pct_vs_mujoco", r"mujoco with kp x 1.02 vs mujoco: (\{.*\})")):
        m = re.search(pattern, log)
        if m:
            result[label] = json.loads(m.group(1).replace("'", '"'))
    m = re.search(r"env on mjwarp vs mujoco: (.*)", log)
    if m:
        result["env_on_mjwarp_vs_mujoco"] = m.group(1).strip()
    if proc.returncode != 0:
        raise RuntimeError(f"equivalence tests failed ({result['summary']}); see equivalence.log")
    return result


def throughput(device: str, sizes: list[int], steps: int, out: Path) -> dict:
    per_size = [_env_rate("mjwarp", device, n, steps) for n in sizes]
    baseline = _env_rate("mujoco", "cpu", min(sizes), max(10, steps // 4))
    return {"per_size": per_size, "cpu_mujoco_baseline": baseline,
            "env_policy_steps_per_s": {str(r["robots"]): r["env_policy_steps_per_s"] for r in per_size},
            "physics_policy_steps_per_s": {str(r["robots"]): r["physics_policy_steps_per_s"] for r in per_size},
            "cpu_mujoco_env_policy_steps_per_s": {str(baseline["robots"]): baseline["env_policy_steps_per_s"]}}


def _env_rate(backend: str, device: str, n: int, steps: int) -> dict:
    import torch
    from torch import nn

    from quadgen.rl.discriminator import Discriminator
    from quadgen.sim.config import EnvConfig
    from quadgen.sim.env import LocomotionEnv
    from quadgen.sim.observations import AMP_OBS_DIM, POLICY_OBS_DIM
    from quadgen.sim.registry import make_backend

    cfg = EnvConfig(num_envs=n)  # the training env: randomisation on, 20 s episodes
    t0 = time.perf_counter()
    env_device = device if backend == "mjwarp" else "cpu"
    env = LocomotionEnv(cfg, backend=make_backend(backend, cfg, device), device=env_device)
    build_s = time.perf_counter() - t0
    dims = [POLICY_OBS_DIM, 512, 256, 128, 12]
    layers: list[nn.Module] = []
    for i in range(len(dims) - 1):
        layers += [nn.Linear(dims[i], dims[i + 1])] + ([nn.ELU()] if i < len(dims) - 2 else [])
    actor = nn.Sequential(*layers).to(env_device)
    disc = Discriminator(AMP_OBS_DIM).to(env_device)

    def sync() -> None:
        if torch.device(env_device).type == "cuda":
            torch.cuda.synchronize(env_device)

    def loop(k: int) -> float:
        sync()
        t = time.perf_counter()
        with torch.no_grad():
            for _ in range(k):
                s = env.get_amp_observations()
                _, _, _, extras = env.step(actor(env.get_observations()["policy"]))
                disc.style_reward(s, extras["amp_obs_next"])
        sync()
        return time.perf_counter() - t

    warm_s = loop(5)  # kernels, the CUDA graph
    env_s = loop(steps)
    targets = env.default_joint_pos.expand(n, -1).contiguous()
    sync()
    t = time.perf_counter()
    for _ in range(steps):
        env.backend.step(targets, cfg.decimation)
    sync()
    physics_s = time.perf_counter() - t
    failures = int(getattr(env.backend, "num_failures", 0))
    env.close()
    peak = torch.cuda.max_memory_allocated(env_device) / 2**20 if torch.device(env_device).type == "cuda" else None
    return {"backend": backend, "device": device, "robots": n, "steps": steps, "build_s": round(build_s, 2),
            "warmup_s": round(warm_s, 2), "env_policy_steps_per_s": round(n * steps / env_s),
            "physics_policy_steps_per_s": round(n * steps / physics_s), "simulation_failures": failures,
            "torch_peak_mib": None if peak is None else round(peak)}


def _trotting_config(device: str, robots: int, iterations: int, run_root: Path):
    from quadgen.stages.config import load_config

    # the paper profile's AMP settings (networks, PPO, AMP), one trotting policy, the mjwarp backend
    sets = [f"paths.run_root={run_root}", "amp.gaits=[trotting]", "amp.arms=[mocap]", "amp.seeds=[0]",
            f"amp.num_envs={robots}", f"amp.iterations={iterations}", "amp.save_interval=25",
            "amp.backend=mjwarp", f"amp.device={device}"]
    return load_config("paper", overrides=sets)


def _dataset(cfg, out: Path):
    from quadgen.stages.data_prep import dataset_stage, load_dataset, retarget_stage

    stage_dir = out / "dataset"
    if not (stage_dir / "dataset").exists():
        retarget_stage(cfg, out / "retarget", progress=lambda *_: None)
        dataset_stage(cfg, out / "retarget", stage_dir)
    return load_dataset(stage_dir)


def training(device: str, robots: int, minutes: float, out: Path) -> dict:
    from quadgen.stages.policy import PolicyJob, train_policy

    job = PolicyJob("trotting", "mocap", 0)
    work = out / "policy"
    cfg = _trotting_config(device, robots, 2, out / "runs")
    dataset = _dataset(cfg, out)
    t0 = time.perf_counter()
    train_policy(job, dataset, cfg.amp, work)  # two iterations: compile, capture, measure
    first_s = time.perf_counter() - t0
    history = json.loads((work / "history.json").read_text())
    per_it = history["Perf/collection_time"][-1][1] + history["Perf/learning_time"][-1][1]
    budget = max(0.0, minutes * 60.0 - first_s)
    iterations = 2 + max(1, int(budget / max(per_it, 1e-3) * 0.9))
    cfg = _trotting_config(device, robots, iterations, out / "runs")
    doc = train_policy(job, dataset, cfg.amp, work)  # resumes after the two
    total_s = time.perf_counter() - t0
    history = json.loads((work / "history.json").read_text())
    fps = [v for _, v in history["Perf/total_fps"]][1:] or [v for _, v in history["Perf/total_fps"]]
    rewards = [v for _, v in history.get("Train/mean_reward", [])]
    steps_per_it = cfg.amp.num_envs * 24
    return {"robots": robots, "iterations": doc["iterations_done"], "seconds_total": round(total_s, 1),
            "first_two_iterations_s": round(first_s, 1), "seconds_per_iteration": round(per_it, 3),
            "policy_steps": doc["iterations_done"] * steps_per_it,
            "amp_training_policy_steps_per_s_median": round(sorted(fps)[len(fps) // 2]),
            "mean_reward_first_last": [round(rewards[0], 3), round(rewards[-1], 3)] if rewards else None,
            "simulator": doc.get("simulator"), "policy_dir": str(work)}


def evaluation(out: Path, robots: int, seconds: float) -> dict:
    from quadgen.stages.config import load_config
    from quadgen.stages.evaluation import evaluate_trained_policy

    cfg = load_config("paper", overrides=[f"paths.run_root={out / 'runs'}"])
    dataset = _dataset(cfg, out)
    runs = []
    for sim in ("mujoco", "pybullet"):
        for command in EVAL_COMMANDS:
            where = out / "evaluation" / f"{sim}_vx{command[0]:.1f}".replace(".", "p")
            r = evaluate_trained_policy(cfg, out / "policy", sim, dataset, where, fixed_command=command,
                                        seconds=seconds, episodes=robots)
            m = r["metrics"]
            runs.append({"simulator": sim, "command": list(command), "robots": robots, "seconds": seconds,
                         "dir": str(where), **{k: m.get(k) for k in ("mean_vx", "track_rmse_vx", "fall_rate",
                                                                      "survival_time_s", "footfall_similarity")}})
    return {"runs": runs, "table": [{k: (round(v, 3) if isinstance(v, float) else v) for k, v in r.items() if k != "dir"}
                                    for r in runs]}


def figures(out: Path, report: dict) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    made: list[str] = []
    fig_dir = out / "figures"
    fig_dir.mkdir(exist_ok=True)
    thr = report["stages"].get("throughput", {})
    if thr.get("per_size"):
        rows = thr["per_size"] + [thr["cpu_mujoco_baseline"]]
        labels = [f"{r['backend']} {r['device']}\n{r['robots']} robots" for r in rows]
        fig, ax = plt.subplots(figsize=(6, 3.2), dpi=120)
        x = range(len(rows))
        ax.bar([i - 0.2 for i in x], [r["env_policy_steps_per_s"] for r in rows], 0.4, label="AMP env loop")
        ax.bar([i + 0.2 for i in x], [r["physics_policy_steps_per_s"] for r in rows], 0.4, label="physics only")
        ax.set_xticks(list(x), labels, fontsize=7)
        ax.set_ylabel("policy steps / s")
        ax.set_yscale("log")
        ax.legend(fontsize=7)
        ax.set_title(f"throughput ({report.get('environment', {}).get('gpu') or report['args']['device']})", fontsize=9)
        fig.tight_layout()
        fig.savefig(fig_dir / "throughput.png")
        plt.close(fig)
        made.append("figures/throughput.png")
    from quadgen.reports.figures import plot_command_tracking, plot_gait_phase, plot_learning_curves

    history = out / "policy" / "history.json"
    if history.exists():
        plot_learning_curves(json.loads(history.read_text()), fig_dir / "learning_curves.png")
        made.append("figures/learning_curves.png")
    for r in report["stages"].get("evaluation", {}).get("runs", []):
        if r["command"][0] != EVAL_COMMANDS[0][0]:
            continue
        from quadgen.metrics.rollout import Rollout

        rollout = Rollout.load(Path(r["dir"]) / "rollout.npz")
        name = f"{r['simulator']}_vx{r['command'][0]:.1f}".replace(".", "p")
        plot_command_tracking(rollout, fig_dir / f"tracking_{name}.png")
        plot_gait_phase(rollout, fig_dir / f"gait_phase_{name}.png", seconds=min(3.0, rollout.time[-1]))
        made += [f"figures/tracking_{name}.png", f"figures/gait_phase_{name}.png"]
    return made


# ------------------------------------------------------------------ helpers
def _utc() -> str:
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def _git(*args: str) -> str | None:
    proc = subprocess.run(["git", "-C", str(REPO), *args], capture_output=True, text=True)
    return proc.stdout.strip() if proc.returncode == 0 else None


def _write_json(path: Path, doc: dict) -> None:
    from quadgen.utils.io import atomic_write_json

    atomic_write_json(path, json.loads(json.dumps(doc, default=_plain)))


def _plain(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return str(x)


if __name__ == "__main__":
    sys.exit(main())
