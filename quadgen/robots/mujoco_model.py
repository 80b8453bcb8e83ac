"""MuJoCo model of a robot, built from the same URDF as the torch FK.

MuJoCo reads URDF directly once the file carries a ``<mujoco><compiler .../>
</mujoco>`` element (REFERENCE.md section 4). It is added to a *string copy*
of the installed URDF (never to the file) with

* ``meshdir`` = the URDF's folder and ``strippath="false"`` so that the
  relative mesh paths (``meshes/trunk.obj``) resolve;
* ``fusestatic="false"`` so links hanging on fixed joints (toes, IMU, the
  A1's shoulder links) stay bodies: the toe body frame *is* the URDF toe link
  frame, which the FK calls ``foot_pos``;
* ``discardvisual="false"`` to keep the visual meshes for rendering. MuJoCo's
  URDF import puts visual geoms in group 1 with contype = conaffinity = 0, so
  they never collide; only the URDF collision shapes do.

The URDF has no floating base, so a free joint (named ``root``) is put on the
trunk body. MuJoCo's free joint places the *body frame* of the trunk, i.e. the
URDF trunk link frame -- the same point the FK's ``root_pos`` names (not the
centre of mass). For Laikago the free joint's quaternion is the chassis
orientation ``q_root * urdf_base_rotation``; :func:`set_state` does that.

The spec's joint limits are written onto the 12 hinges (the AlienGo thigh is
``continuous`` in the URDF and would otherwise be unlimited in MuJoCo).
"""

from __future__ import annotations

import re
from collections import OrderedDict
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np

from quadgen.robots.spec import get_kinematics
from quadgen.robots.spec import ROBOT_NAMES, get_robot
from quadgen.utils.arrays import float_vector

ROOT_JOINT = "root"


def _urdf_with_compiler(name: str) -> str:
    spec = get_robot(name)
    text = spec.urdf_path.read_text()
    m = re.search(r"<robot\b[^>]*>", text)
    if m is None:
        raise ValueError(f"{spec.urdf_path}: no <robot> element")
    # Laikago: its toe *visual* spheres have radius 0, which MuJoCo rejects,
    # and every inertia tensor is 0; drop visuals and bound the inertia (only
    # kinematics of the Laikago are used in quadgen).
    laikago = name == "laikago"
    attrs = {
        "meshdir": str(spec.urdf_path.parent),
        "strippath": "false",
        "fusestatic": "false",
        "discardvisual": "true" if laikago else "false",
    }
    if laikago:
        attrs["boundinertia"] = "1e-6"
    compiler = " ".join(f"{k}={quoteattr(v)}" for k, v in attrs.items())
    element = f"<mujoco><compiler {compiler}/></mujoco>"
    return text[: m.end()] + element + text[m.end():]


def build_mujoco_spec(name: str = "aliengo", ground: bool = True) -> mujoco.MjSpec:
    """Editable ``MjSpec`` of the robot (free-floating trunk, spec joint limits),
    with a ground plane at z = 0 and a light when ``ground``. Callers may add
    actuators, sensors, cameras before ``compile()``."""
    robot = get_robot(name)
    spec = mujoco.MjSpec.from_string(_urdf_with_compiler(robot.name))
    spec.modelname = robot.name
    trunk = spec.body(robot.trunk_link)
    if trunk is None:
        raise ValueError(f"{robot.urdf_path}: MuJoCo import has no body {robot.trunk_link!r}")
    trunk.add_freejoint(name=ROOT_JOINT)
    for i, jn in enumerate(robot.joint_names):
        j = spec.joint(jn)
        if j is None:
            raise ValueError(f"{robot.urdf_path}: MuJoCo import lost joint {jn!r}")
        j.range = [float(robot.lower[i]), float(robot.upper[i])]
        j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    if ground:
        spec.worldbody.add_geom(
            name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05],
            rgba=[0.5, 0.55, 0.6, 1.0],
        )
        spec.worldbody.add_light(name="sun", pos=[0.0, 0.0, 4.0], dir=[0.0, 0.0, -1.0], diffuse=[0.8, 0.8, 0.8])
    return spec


def build_mujoco_model(name: str = "aliengo", ground: bool = True) -> mujoco.MjModel:
    return build_mujoco_spec(name, ground).compile()


@dataclass(frozen=True)
class MujocoJointMap:
    """Where the canonical quantities live in a compiled model.

    ``qpos_adr``/``qvel_adr``: addresses of the 12 canonical joints;
    ``foot_body_ids``: toe bodies FR, FL, RR, RL; ``link_body_ids``: a body per
    FK link, in ``RobotKinematics.link_names`` order; ``root_qpos_adr``
    (7 values: position, quaternion w-x-y-z) and ``root_qvel_adr`` (6 values)
    of the free joint.
    """

    robot: str
    qpos_adr: np.ndarray
    qvel_adr: np.ndarray
    foot_body_ids: np.ndarray
    link_body_ids: np.ndarray
    trunk_body_id: int
    root_qpos_adr: int
    root_qvel_adr: int
    base_rotation: np.ndarray  # (4,) w, x, y, z

    @classmethod
    def from_model(cls, model: mujoco.MjModel, robot: str | None = None) -> "MujocoJointMap":
        robot = robot or _robot_of(model)
        spec, kin = get_robot(robot), get_kinematics(robot)

        def obj_id(kind, name):
            i = mujoco.mj_name2id(model, kind, name)
            if i < 0:
                raise ValueError(f"MuJoCo model of {robot!r} has no {kind.name} named {name!r}")
            return i

        jids = [obj_id(mujoco.mjtObj.mjOBJ_JOINT, n) for n in spec.joint_names]
        root = obj_id(mujoco.mjtObj.mjOBJ_JOINT, ROOT_JOINT)
        return cls(
            robot=robot,
            qpos_adr=np.array([model.jnt_qposadr[j] for j in jids]),
            qvel_adr=np.array([model.jnt_dofadr[j] for j in jids]),
            foot_body_ids=np.array([obj_id(mujoco.mjtObj.mjOBJ_BODY, n) for n in spec.foot_links]),
            link_body_ids=np.array([obj_id(mujoco.mjtObj.mjOBJ_BODY, n) for n in kin.link_names]),
            trunk_body_id=obj_id(mujoco.mjtObj.mjOBJ_BODY, spec.trunk_link),
            root_qpos_adr=int(model.jnt_qposadr[root]),
            root_qvel_adr=int(model.jnt_dofadr[root]),
            base_rotation=spec.urdf_base_rotation.numpy().copy(),
        )

    def set_state(self, model, data, root_pos, root_quat_wxyz, joint_pos, joint_vel=None) -> None:
        """Place the robot: body-frame pose of the trunk link origin (w, x, y, z)
        and 12 canonical joint angles; velocities zero unless ``joint_vel``.
        Runs ``mj_forward`` so positions in ``data`` are up to date."""
        pos = float_vector(root_pos, 3)
        quat = _quat_mul(float_vector(root_quat_wxyz, 4), self.base_rotation)
        q = float_vector(joint_pos, 12)
        a = self.root_qpos_adr
        data.qpos[a:a + 3] = pos
        data.qpos[a + 3:a + 7] = quat / np.linalg.norm(quat)
        data.qpos[self.qpos_adr] = q
        data.qvel[:] = 0.0
        if joint_vel is not None:
            data.qvel[self.qvel_adr] = float_vector(joint_vel, 12)
        mujoco.mj_forward(model, data)

    def foot_positions(self, data) -> np.ndarray:
        return data.xpos[self.foot_body_ids].copy()

    def link_positions(self, data) -> np.ndarray:
        return data.xpos[self.link_body_ids].copy()



def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.empty(4)
    mujoco.mju_mulQuat(out, a, b)
    return out


def _robot_of(model: mujoco.MjModel) -> str:
    """Robot name from the model name that :func:`build_mujoco_spec` sets."""
    name = bytes(model.names[: model.names.index(b"\0")]).decode()
    if name not in ROBOT_NAMES:
        raise ValueError(f"MuJoCo model {name!r} was not built by build_mujoco_spec; pass robot=")
    return name


_MAPS: "OrderedDict[int, tuple[mujoco.MjModel, MujocoJointMap]]" = OrderedDict()


def _joint_map(model: mujoco.MjModel) -> MujocoJointMap:
    hit = _MAPS.get(id(model))
    if hit is not None and hit[0] is model:
        _MAPS.move_to_end(id(model))
        return hit[1]
    jm = MujocoJointMap.from_model(model)
    _MAPS[id(model)] = (model, jm)
    while len(_MAPS) > 8:
        _MAPS.popitem(last=False)
    return jm


def set_state(model, data, root_pos, root_quat_wxyz, joint_pos) -> None:
    """:meth:`MujocoJointMap.set_state` for a model from :func:`build_mujoco_model`
    (numpy or torch inputs; ``root_quat_wxyz`` is the body orientation)."""
    _joint_map(model).set_state(model, data, root_pos, root_quat_wxyz, joint_pos)


def foot_positions(model, data) -> np.ndarray:
    """(4, 3) world toe positions (toe body origins, FR, FL, RR, RL)."""
    return _joint_map(model).foot_positions(data)


def link_positions(model, data) -> np.ndarray:
    """(L, 3) world link-frame origins in ``RobotKinematics.link_names`` order."""
    return _joint_map(model).link_positions(data)
