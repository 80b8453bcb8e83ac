"""A small URDF reader: links, joints and the toe collision spheres.

Only what quadgen needs from a URDF is read: the kinematic tree (joint type,
parent, child, origin ``xyz``/``rpy``, axis, limits), link masses and inertial
frames, and collision spheres (the toe contact radius). Meshes, materials,
transmissions and Gazebo tags are ignored. Everything else in the package --
forward kinematics, IK, the MuJoCo and PyBullet builders -- is derived from this
one parse of the same file, so the robot can never disagree with itself.

URDF semantics followed (ROS URDF specification, wiki.ros.org/urdf/XML):

* a joint's ``origin`` is the child link frame expressed in the parent link
  frame; ``rpy`` is extrinsic roll about x, then pitch about y, then yaw about z
  (``R = Rz(yaw) Ry(pitch) Rx(roll)``);
* a missing ``origin`` is the identity, a missing ``axis`` is ``(1, 0, 0)``;
* ``continuous`` joints have no position limits (``lower``/``upper`` are None
  here even when a file writes them); ``revolute`` joints must have them.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

Vec3 = tuple[float, float, float]

SUPPORTED_JOINT_TYPES = ("fixed", "revolute", "continuous", "prismatic", "floating", "planar")


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    type: str
    parent: str
    child: str
    origin_xyz: Vec3 = (0.0, 0.0, 0.0)
    origin_rpy: Vec3 = (0.0, 0.0, 0.0)
    axis: Vec3 = (1.0, 0.0, 0.0)
    lower: float | None = None
    upper: float | None = None
    effort: float | None = None
    velocity: float | None = None

    @property
    def movable(self) -> bool:
        return self.type != "fixed"


@dataclass(frozen=True)
class UrdfLink:
    name: str
    mass: float = 0.0
    inertial_xyz: Vec3 = (0.0, 0.0, 0.0)
    inertial_rpy: Vec3 = (0.0, 0.0, 0.0)
    # (radius, centre xyz in the link frame) of every <collision><sphere>.
    collision_spheres: tuple[tuple[float, Vec3], ...] = ()


@dataclass(frozen=True)
class UrdfModel:
    """Parsed URDF; ``joints`` keep the file order."""

    name: str
    path: Path
    links: dict[str, UrdfLink]
    joints: tuple[UrdfJoint, ...]
    root: str
    _by_child: dict[str, UrdfJoint] = field(repr=False, default_factory=dict)

    def joint(self, name: str) -> UrdfJoint:
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(f"{self.path}: no joint named {name!r}")

    def parent_joint(self, link: str) -> UrdfJoint | None:
        """Joint whose child is ``link`` (None for the root link)."""
        if link not in self.links:
            raise KeyError(f"{self.path}: no link named {link!r}")
        return self._by_child.get(link)

    def children(self, link: str) -> list[UrdfJoint]:
        return [j for j in self.joints if j.parent == link]

    def chain_to(self, link: str) -> list[UrdfJoint]:
        """Joints from the root down to ``link``, root first."""
        out: list[UrdfJoint] = []
        cur = link
        while (j := self.parent_joint(cur)) is not None:
            out.append(j)
            cur = j.parent
        return out[::-1]

    @property
    def total_mass(self) -> float:
        return float(sum(l.mass for l in self.links.values()))

    def sphere_radius(self, link: str) -> float:
        """Largest collision-sphere radius of ``link`` (the toe contact radius)."""
        spheres = self.links[link].collision_spheres
        if not spheres:
            raise ValueError(f"{self.path}: link {link!r} has no collision sphere")
        return max(r for r, _ in spheres)


def _floats(text: str | None, n: int, default: tuple[float, ...], where: str) -> tuple[float, ...]:
    if text is None:
        return default
    parts = text.split()
    if len(parts) != n:
        raise ValueError(f"{where}: expected {n} numbers, got {text!r}")
    try:
        return tuple(float(p) for p in parts)
    except ValueError as exc:
        raise ValueError(f"{where}: not numbers: {text!r}") from exc


def _opt_float(el: ET.Element | None, attr: str, where: str) -> float | None:
    if el is None or el.get(attr) is None:
        return None
    try:
        return float(el.get(attr))
    except ValueError as exc:
        raise ValueError(f"{where}: attribute {attr}={el.get(attr)!r} is not a number") from exc


def _origin(el: ET.Element | None, where: str) -> tuple[Vec3, Vec3]:
    o = None if el is None else el.find("origin")
    if o is None:
        return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    xyz = _floats(o.get("xyz"), 3, (0.0, 0.0, 0.0), f"{where} origin xyz")
    rpy = _floats(o.get("rpy"), 3, (0.0, 0.0, 0.0), f"{where} origin rpy")
    return xyz, rpy  # type: ignore[return-value]


def _parse_link(el: ET.Element, path: Path) -> UrdfLink:
    """One ``<link>``: its name, inertial mass and origin, and collision spheres."""
    name = el.get("name")
    if not name:
        raise ValueError(f"{path}: a <link> has no name")
    where = f"{path}: link {name!r}"
    mass = 0.0
    ixyz: Vec3 = (0.0, 0.0, 0.0)
    irpy: Vec3 = (0.0, 0.0, 0.0)
    inertial = el.find("inertial")
    if inertial is not None:
        m = _opt_float(inertial.find("mass"), "value", f"{where} mass")
        mass = 0.0 if m is None else m
        ixyz, irpy = _origin(inertial, f"{where} inertial")
    spheres = []
    for col in el.findall("collision"):
        sph = col.find("geometry/sphere")
        if sph is not None:
            r = _opt_float(sph, "radius", f"{where} collision sphere")
            if r is None:
                raise ValueError(f"{where}: collision sphere without radius")
            cxyz, _ = _origin(col, f"{where} collision")
            spheres.append((r, cxyz))
    return UrdfLink(name, mass, ixyz, irpy, tuple(spheres))


def _parse_joint(el: ET.Element, path: Path, links: dict[str, UrdfLink]) -> UrdfJoint:
    """One ``<joint>`` between two of ``links``: type, origin, axis and limits, checked."""
    name = el.get("name")
    jtype = el.get("type")
    where = f"{path}: joint {name!r}"
    if not name or not jtype:
        raise ValueError(f"{path}: a <joint> lacks name or type")
    if jtype not in SUPPORTED_JOINT_TYPES:
        raise ValueError(f"{where}: unknown joint type {jtype!r}")
    p, c = el.find("parent"), el.find("child")
    if p is None or c is None or not p.get("link") or not c.get("link"):
        raise ValueError(f"{where}: missing parent or child link")
    parent, child = p.get("link"), c.get("link")
    for ln in (parent, child):
        if ln not in links:
            raise ValueError(f"{where}: refers to unknown link {ln!r}")
    xyz, rpy = _origin(el, where)
    axis_el = el.find("axis")
    axis = _floats(None if axis_el is None else axis_el.get("xyz"), 3, (1.0, 0.0, 0.0), f"{where} axis")
    if jtype != "fixed" and sum(a * a for a in axis) < 1e-12:
        raise ValueError(f"{where}: zero axis")
    lim = el.find("limit")
    lower = _opt_float(lim, "lower", f"{where} limit")
    upper = _opt_float(lim, "upper", f"{where} limit")
    if jtype == "continuous":
        lower = upper = None
    elif jtype in ("revolute", "prismatic") and (lower is None or upper is None):
        raise ValueError(f"{where}: {jtype} joint needs <limit lower upper>")
    return UrdfJoint(
        name=name, type=jtype, parent=parent, child=child,
        origin_xyz=xyz, origin_rpy=rpy, axis=axis,  # type: ignore[arg-type]
        lower=lower, upper=upper,
        effort=_opt_float(lim, "effort", f"{where} limit"),
        velocity=_opt_float(lim, "velocity", f"{where} limit"),
    )


def parse_urdf_string(text: str, path: Path | str = "<string>") -> UrdfModel:
    """Parse URDF text (``path`` names it in errors); one root link, one parent joint per link."""
    path = Path(path)
    try:
        root_el = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ValueError(f"{path}: not valid XML: {exc}") from exc
    if root_el.tag != "robot":
        raise ValueError(f"{path}: root element is <{root_el.tag}>, expected <robot>")

    links: dict[str, UrdfLink] = {}
    for el in root_el.findall("link"):
        link = _parse_link(el, path)
        if link.name in links:
            raise ValueError(f"{path}: duplicate link {link.name!r}")
        links[link.name] = link

    joints: list[UrdfJoint] = []
    by_child: dict[str, UrdfJoint] = {}
    for el in root_el.findall("joint"):
        j = _parse_joint(el, path, links)
        if j.child in by_child:
            raise ValueError(f"{path}: joint {j.name!r}: link {j.child!r} has two parent joints")
        by_child[j.child] = j
        joints.append(j)

    roots = [n for n in links if n not in by_child]
    if len(roots) != 1:
        raise ValueError(f"{path}: expected one root link, found {roots}")
    return UrdfModel(
        name=root_el.get("name", path.stem), path=path, links=links,
        joints=tuple(joints), root=roots[0], _by_child=by_child,
    )


def parse_urdf(path: str | Path) -> UrdfModel:
    """Parse a URDF file; every error names the file and the element."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"URDF not found: {path}")
    return parse_urdf_string(path.read_text(), path)
