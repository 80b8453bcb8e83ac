"""Filmstrips: a row of snapshots of a motion (a generated in-between clip or a policy rollout).

Two ways to draw a snapshot:

* ``"mujoco"``: MuJoCo's offscreen renderer (``mujoco.Renderer``) on the
  robot's MuJoCo model (:func:`quadgen.robots.mujoco_model.build_mujoco_model`,
  the same URDF as the torch FK), with the meshes, shadows and a checker floor.
* ``"stick"``: a 3D matplotlib stick figure from the torch FK, every link
  joined to its parent, feet marked, a ground grid. Needs no OpenGL.

Why MuJoCo renders in a child process: MuJoCo picks its OpenGL backend from
``MUJOCO_GL`` once, when ``mujoco`` is first imported (and PyOpenGL from
``PYOPENGL_PLATFORM`` when it is), and quadgen imports mujoco everywhere. A
process cannot switch backends afterwards, and a broken GL stack can take the
process down with it. So the frames are handed to ``python -m
quadgen.reports.filmstrip`` run with ``MUJOCO_GL`` set (``egl`` first: a GPU
or Mesa's software EGL; then ``osmesa``: Mesa's off-screen library, Debian
package ``libosmesa6``), and the images come back in a ``.npz``. The first
backend that works is remembered for the process. ``method="auto"`` falls
back to the stick figure (and says why in the result) when none works.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from quadgen.robots.spec import get_kinematics
from quadgen.utils.io import atomic_path

__all__ = [
    "FilmstripResult",
    "MUJOCO_BACKENDS",
    "frame_indices",
    "mujoco_render_backend",
    "render_mujoco_images",
    "figure_stick_filmstrip",
    "figure_image_filmstrip",
    "render_filmstrip",
    "filmstrip_from_clip",
    "filmstrip_from_rollout",
]

#: OpenGL backends tried for MuJoCo, in order.
MUJOCO_BACKENDS = ("egl", "osmesa")
METHODS = ("auto", "mujoco", "stick")
#: (backend -> None when it works, else the reason) learnt in this process
_BACKEND_STATUS: dict[str, str | None] = {}
#: what each backend needs, added to its failure reason (Debian package names)
BACKEND_NEEDS = {
    "egl": "needs libEGL with a GPU or Mesa driver (Debian: libegl1 libegl-mesa0 libgl1-mesa-dri)",
    "osmesa": "needs Mesa's off-screen library libOSMesa (Debian: libosmesa6)",
}
LEG_COLORS = {"FR": "#0072B2", "FL": "#D55E00", "RR": "#009E73", "RL": "#CC79A7"}


@dataclass(frozen=True)
class FilmstripResult:
    path: Path
    method: str  # "mujoco" or "stick"
    backend: str | None  # the MUJOCO_GL backend that rendered, None for the stick figure
    frame_indices: tuple[int, ...]  # which input frames the panels show, left to right
    fallback_reason: str | None = None  # why "auto" fell back to the stick figure


def frame_indices(num_frames: int, num_panels: int) -> np.ndarray:
    """``num_panels`` frame indices evenly spread from the first to the last frame (both included)."""
    if num_frames < 1:
        raise ValueError("filmstrip: the motion has no frames")
    if num_panels < 1:
        raise ValueError(f"filmstrip: num_panels must be >= 1, got {num_panels}")
    return np.round(np.linspace(0, num_frames - 1, num_panels)).astype(int)


def _as_np(x: Any, name: str, width: int) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        x = x.detach().cpu().numpy()
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != width:
        raise ValueError(f"filmstrip: {name} must be (T, {width}), got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"filmstrip: {name} has non-finite values")
    return a


# ----------------------------------------------------------------------------- MuJoCo (child process)
def _worker_env(backend: str) -> dict[str, str]:
    env = dict(os.environ)
    env["MUJOCO_GL"] = backend
    env["PYOPENGL_PLATFORM"] = backend
    env.setdefault("OMP_NUM_THREADS", "1")
    return env


def _run_worker(backend: str, request: dict[str, Any], timeout: float) -> np.ndarray:
    """Render ``request`` in ``python -m quadgen.reports.filmstrip`` under ``MUJOCO_GL=backend``; (P, H, W, 3) uint8."""
    with tempfile.TemporaryDirectory(prefix="quadgen-filmstrip-") as tmp:
        req, out = Path(tmp) / "request.npz", Path(tmp) / "images.npz"
        np.savez(req, **request)
        proc = subprocess.run([sys.executable, "-m", "quadgen.reports.filmstrip", str(req), str(out)],
                              env=_worker_env(backend), capture_output=True, text=True, timeout=timeout)
        if proc.returncode != 0 or not out.exists():
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
            raise RuntimeError(f"MUJOCO_GL={backend}: renderer exited with {proc.returncode}: " + " | ".join(tail))
        with np.load(out) as z:
            return z["images"]


def render_mujoco_images(root_pos: np.ndarray, root_quat: np.ndarray, joint_pos: np.ndarray, robot: str,
                         width: int = 320, height: int = 240, backends: Sequence[str] = MUJOCO_BACKENDS,
                         camera: dict[str, float] | None = None, timeout: float = 300.0) -> tuple[np.ndarray, str]:
    """MuJoCo images (P, H, W, 3) uint8 of P poses and the backend that rendered them.

    The camera follows each pose's root from the side; ``camera`` overrides
    ``distance`` (m), ``azimuth``, ``elevation`` (degrees). Renders with the
    first backend that :func:`mujoco_render_backend` finds working;
    RuntimeError ("not available", with every backend's reason) when none
    does, or with the renderer's own error when rendering the robot fails.
    """
    cam = {"distance": 1.6, "azimuth": 120.0, "elevation": -15.0, **(camera or {})}
    request = {"robot": np.array(robot), "root_pos": np.asarray(root_pos, float), "root_quat": np.asarray(root_quat, float),
               "joint_pos": np.asarray(joint_pos, float), "size": np.array([height, width]),
               "camera": np.array([cam["distance"], cam["azimuth"], cam["elevation"]], float)}
    backend = mujoco_render_backend(backends)
    if backend is None:
        reasons = "; ".join(str(_BACKEND_STATUS.get(b)) for b in backends)
        raise RuntimeError(f"MuJoCo offscreen rendering is not available: {reasons}")
    try:
        return _run_worker(backend, request, timeout), backend
    except subprocess.TimeoutExpired as exc:
        raise RuntimeError(f"MUJOCO_GL={backend}: rendering {len(request['root_pos'])} frames timed out "
                           f"after {timeout} s") from exc


def mujoco_render_backend(backends: Sequence[str] = MUJOCO_BACKENDS) -> str | None:
    """The first backend in ``backends`` whose OpenGL context renders an empty MuJoCo scene here, or None.

    Probes only the GL stack (no robot, no torch import in the child), so a
    fault in the robot rendering itself is not mistaken for "no OpenGL".
    Learnt once per process and shared with :func:`render_mujoco_images`.
    """
    for backend in backends:
        if backend in _BACKEND_STATUS:
            if _BACKEND_STATUS[backend] is None:
                return backend
            continue
        try:
            _run_worker(backend, {"probe": np.array(True)}, timeout=120.0)
        except (RuntimeError, subprocess.TimeoutExpired, OSError) as exc:
            need = BACKEND_NEEDS.get(backend)
            _BACKEND_STATUS[backend] = f"{exc}" + (f" [{need}]" if need else "")
            continue
        _BACKEND_STATUS[backend] = None
        return backend
    return None


def _worker_main(request_path: str, out_path: str) -> None:
    """Child process: render the poses of the request with the backend MUJOCO_GL names."""
    import mujoco

    with np.load(request_path) as z:
        req = {k: z[k] for k in z.files}
    if "probe" in req:  # can this backend make a GL context and render at all?
        empty = mujoco.MjModel.from_xml_string("<mujoco><worldbody><light pos='0 0 1'/></worldbody></mujoco>")
        with mujoco.Renderer(empty, 16, 16) as renderer:
            renderer.update_scene(mujoco.MjData(empty))
            images = renderer.render()[None].copy()
        with atomic_path(out_path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, images=images)
        return
    # imported here, in the child, after MUJOCO_GL chose the GL backend: mujoco reads it once, at import
    from quadgen.robots.mujoco_model import MujocoJointMap, build_mujoco_spec

    robot = str(req["robot"])
    height, width = (int(v) for v in req["size"])
    spec = build_mujoco_spec(robot, ground=True)
    # a checker floor and a light sky make motion across the ground visible
    tex = spec.add_texture(name="floor_tex", type=mujoco.mjtTexture.mjTEXTURE_2D,
                           builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=256, height=256,
                           rgb1=[0.82, 0.84, 0.86], rgb2=[0.68, 0.71, 0.74])
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     width=64, height=64, rgb1=[1.0, 1.0, 1.0], rgb2=[0.85, 0.9, 0.95])
    mat = spec.add_material(name="floor_mat", texrepeat=[2, 2], texuniform=True, reflectance=0.05)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    floor = spec.geom("ground")
    floor.material = mat.name
    floor.rgba = [1.0, 1.0, 1.0, 1.0]
    floor.size = [30.0, 30.0, 0.05]
    model = spec.compile()
    model.vis.global_.offwidth = max(width, int(model.vis.global_.offwidth))
    model.vis.global_.offheight = max(height, int(model.vis.global_.offheight))
    data = mujoco.MjData(model)
    jm = MujocoJointMap.from_model(model, robot)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.azimuth, cam.elevation = (float(v) for v in req["camera"])
    images = []
    with mujoco.Renderer(model, height, width) as renderer:
        for p, q, j in zip(req["root_pos"], req["root_quat"], req["joint_pos"]):
            jm.set_state(model, data, p, q, j)
            cam.lookat[:] = [p[0], p[1], 0.6 * p[2]]
            renderer.update_scene(data, camera=cam)
            images.append(renderer.render().copy())
    with atomic_path(out_path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, images=np.stack(images))


# ----------------------------------------------------------------------------- figures
def _new_figure(width: float, height: float, dpi: int = 110):
    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _panel_label(index: int, times: np.ndarray | None) -> str:
    return f"frame {index}" if times is None else f"t = {times[index]:.2f} s"


def figure_image_filmstrip(images: np.ndarray, labels: Sequence[str], title: str | None = None):
    """A row of images (P, H, W, 3), one axes each, labelled below."""
    n = len(images)
    h, w = images.shape[1:3]
    fig = _new_figure(2.2 * n, 2.2 * h / w + 0.6)
    axes = np.atleast_1d(fig.subplots(1, n, squeeze=False)[0])
    for ax, img, label in zip(axes, images, labels):
        ax.imshow(img)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_xlabel(label, fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def figure_stick_filmstrip(root_pos: np.ndarray, root_quat: np.ndarray, joint_pos: np.ndarray, robot: str,
                           labels: Sequence[str], title: str | None = None, half_width: float = 0.5):
    """A row of 3D stick figures of P poses from the torch FK: links joined parent to child, feet as dots,
    a ground grid, each panel centred on its pose's root (side view)."""
    fk = get_kinematics(robot)
    out = fk.forward(torch.as_tensor(root_pos), torch.as_tensor(root_quat), torch.as_tensor(joint_pos))
    links, feet = out.link_pos.numpy(), out.foot_pos.numpy()
    parents = np.asarray(fk.link_parents)
    child = np.flatnonzero(parents >= 0)
    colors = [LEG_COLORS.get(fk.link_names[c][:2], "0.15") for c in child]
    # the link moved by each hip joint: the trunk is drawn as the outline through them
    hip_idx = np.asarray(fk.joint_child_indices)[0::3]
    n = len(links)
    fig = _new_figure(2.4 * n, 2.4)
    grid = np.linspace(-half_width, half_width, 7)
    for k in range(n):
        ax = fig.add_subplot(1, n, k + 1, projection="3d")
        cx, cy = links[k, 0, 0], links[k, 0, 1]
        for g in grid:  # ground grid at z = 0 around the root
            ax.plot([cx - half_width, cx + half_width], [cy + g, cy + g], [0, 0], color="0.85", linewidth=0.5)
            ax.plot([cx + g, cx + g], [cy - half_width, cy + half_width], [0, 0], color="0.85", linewidth=0.5)
        seg_from, seg_to = links[k, parents[child]], links[k, child]
        for a, b, c in zip(seg_from, seg_to, colors):
            if np.linalg.norm(b - a) > 1e-6:
                ax.plot(*np.stack([a, b]).T, color=c, linewidth=2.0, solid_capstyle="round")
        hips = links[k, hip_idx][[0, 1, 3, 2, 0]]  # FR, FL, RL, RR, back to FR: the trunk outline
        ax.plot(*hips.T, color="0.15", linewidth=2.4)
        ax.scatter(*feet[k].T, color=[LEG_COLORS[l] for l in LEG_COLORS], s=14, depthshade=False)
        ax.set_xlim(cx - half_width, cx + half_width)
        ax.set_ylim(cy - half_width, cy + half_width)
        ax.set_zlim(0.0, 2 * half_width * 0.6)
        ax.set_box_aspect((1, 1, 0.6))
        ax.view_init(elev=15, azim=-60)
        ax.set_axis_off()
        ax.set_title(labels[k], fontsize=8, y=0.0)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=0.9 if title else 1.0, wspace=0.0)
    return fig


# ----------------------------------------------------------------------------- entry points
def render_filmstrip(root_pos: Any, root_quat: Any, joint_pos: Any, robot: str, path: str | Path,
                     num_panels: int = 6, title: str | None = None, method: str = "auto",
                     times: Any = None, width: int = 320, height: int = 240,
                     camera: dict[str, float] | None = None) -> FilmstripResult:
    """Write a filmstrip of ``num_panels`` evenly spaced poses of a motion to ``path`` (PNG, atomically).

    ``root_pos`` (T, 3), ``root_quat`` (T, 4, w-x-y-z), ``joint_pos`` (T, 12,
    canonical order): body pose and joints per frame; ``times`` (T,) seconds
    label the panels (else frame numbers). ``method``: ``"mujoco"``
    (RuntimeError when no OpenGL backend works), ``"stick"``, or ``"auto"``
    (MuJoCo when it works, else the stick figure). Returns a
    :class:`FilmstripResult` naming the method used.
    """
    if method not in METHODS:
        raise ValueError(f"filmstrip: method must be one of {METHODS}, got {method!r}")
    rp, rq, jp = _as_np(root_pos, "root_pos", 3), _as_np(root_quat, "root_quat", 4), _as_np(joint_pos, "joint_pos", 12)
    if not len(rp) == len(rq) == len(jp):
        raise ValueError(f"filmstrip: root_pos, root_quat, joint_pos have {len(rp)}, {len(rq)}, {len(jp)} frames")
    t = None if times is None else np.asarray(times, dtype=float).reshape(-1)
    if t is not None and len(t) != len(rp):
        raise ValueError(f"filmstrip: {len(t)} times for {len(rp)} frames")
    idx = frame_indices(len(rp), num_panels)
    labels = [_panel_label(int(i), t) for i in idx]
    pose = (rp[idx], rq[idx] / np.linalg.norm(rq[idx], axis=1, keepdims=True), jp[idx])
    fallback = backend = None
    fig = None
    if method in ("auto", "mujoco"):
        try:
            images, backend = render_mujoco_images(*pose, robot=robot, width=width, height=height, camera=camera)
            fig = figure_image_filmstrip(images, labels, title)
        except RuntimeError as exc:
            if method == "mujoco":
                raise
            fallback = str(exc)
    if fig is None:
        fig = figure_stick_filmstrip(*pose, robot=robot, labels=labels, title=title)
    final = Path(path)
    with atomic_path(final) as tmp:
        fig.savefig(tmp, format=final.suffix.lstrip(".").lower() or "png")
    return FilmstripResult(path=final, method="mujoco" if backend else "stick", backend=backend,
                           frame_indices=tuple(int(i) for i in idx), fallback_reason=fallback)


def filmstrip_from_clip(clip, path: str | Path, robot: str | None = None, **kwargs: Any) -> FilmstripResult:
    """Filmstrip of a :class:`quadgen.data.clip.MotionClip` (e.g. a generated in-between clip)."""
    robot = robot or getattr(clip, "robot", None)
    if not robot:
        raise ValueError(f"filmstrip of clip {getattr(clip, 'name', '?')!r}: pass robot=")
    times = np.arange(clip.num_frames) / float(clip.fps)
    kwargs.setdefault("title", getattr(clip, "name", None))
    return render_filmstrip(clip.root_pos, clip.root_quat, clip.joint_pos, robot, path, times=times, **kwargs)


def filmstrip_from_rollout(rollout, path: str | Path, episode: int = 0, robot: str | None = None,
                           **kwargs: Any) -> FilmstripResult:
    """Filmstrip of one episode of a :class:`quadgen.metrics.rollout.Rollout`, alive steps only."""
    robot = robot or rollout.meta.get("robot")
    if not robot:
        raise ValueError("filmstrip of a rollout: its meta has no 'robot'; pass robot=")
    alive = np.asarray(rollout.alive[:, episode], dtype=bool)
    if not alive.any():
        raise ValueError(f"filmstrip of a rollout: episode {episode} is never alive")
    n = int(np.argmax(~alive)) if not alive.all() else len(alive)
    return render_filmstrip(rollout.base_pos_w[:n, episode], rollout.base_quat_w[:n, episode],
                            rollout.joint_pos[:n, episode], robot, path, times=rollout.time[:n], **kwargs)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: python -m quadgen.reports.filmstrip REQUEST.npz OUT.npz (internal MuJoCo render worker)")
    _worker_main(sys.argv[1], sys.argv[2])
