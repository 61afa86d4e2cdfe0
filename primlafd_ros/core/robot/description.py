"""The robot as configuration: an arm (a DH table in the project's YAML, or a URDF) plus the tool
it carries (F/T sensor, gripper) and the control rate.

:func:`load_robot` reads either format into one :class:`RobotDescription`: a serial chain of
revolute :class:`Link` s, each with the pose of its joint in its parent's frame, its axis, limits
and inertial parameters, and the flange's pose in the last link. The simulated scene and the
controller's arm model are both built from it (``sim/scene.py``); nothing else knows which arm
it is.

* **DH YAML** (``sim_assets/lrmate200id.yaml``, ``sim_assets/ur5e.yaml``): standard DH,
  ``T_i = Rz(q_i + theta_offset) Tz(d) Tx(a) Rx(alpha)``; per joint ``a``, ``alpha`` (deg), ``d``,
  ``theta_offset`` (deg), ``mass``, ``radius`` (a capsule from joint to joint; its inertia unless
  ``com`` and ``inertia`` are given: the centre of mass in DH frame i and the tensor about it,
  ``[ixx, iyy, izz, ixy, ixz, iyz]``, in that frame), ``armature``, ``damping``,
  ``torque_limit``, ``range`` (deg).
* **URDF**: the chain of revolute / continuous joints from the root link to ``tip_link`` (default:
  the last link; fixed joints on the way are folded into the next pose), ``<inertial>`` of every
  moving link required, ``<limit effort lower upper>``, ``<dynamics damping>``. Meshes are not
  read. The tool and the control rate come from ``sim_assets/tool.yaml`` (or ``tool:`` in a
  YAML that names the URDF: ``robot: {urdf: FILE, tip_link: tool0}``).

A bad description raises :class:`RobotDescriptionError` naming the file and what is wrong.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path

import numpy as np
import yaml

from primlafd_ros.core.resources import asset_path
from primlafd_ros.core.transforms import rpy_to_matrix


class RobotDescriptionError(ValueError):
    """A robot description that cannot be used: missing file, wrong format, missing field."""


@dataclass(frozen=True)
class Link:
    """One moving link and the revolute joint that moves it."""
    name: str                      # the joint's name (as in joint_states)
    origin: np.ndarray             # 4x4: the joint frame in the parent link's frame (q = 0)
    axis: np.ndarray               # the joint axis in the joint frame
    lower: float                   # rad
    upper: float
    effort: float                  # N m
    damping: float = 0.0
    armature: float = 0.0
    mass: float = 0.0
    com: np.ndarray | None = None          # in the link (joint) frame; None: from the capsule geom
    inertia: np.ndarray | None = None      # 3x3 about com, in the link frame
    radius: float = 0.03                   # the capsule drawn from this joint to the next
    dh: dict | None = field(default=None, compare=False)    # the DH row it came from, if any


@dataclass(frozen=True)
class RobotDescription:
    name: str
    source: str                    # the file it came from
    kind: str                      # "dh" or "urdf"
    links: tuple                   # of Link, base to tip
    flange: np.ndarray             # 4x4: the flange in the last link's frame
    ft_sensor: dict
    gripper: dict
    control: dict
    home: np.ndarray               # joint angles (rad) the inverse kinematics starts from (home_deg; else 0)

    @property
    def joint_names(self) -> tuple:
        return tuple(link.name for link in self.links)

    @property
    def torque_limits(self) -> np.ndarray:
        return np.array([link.effort for link in self.links])

    def check_joint_names(self, names) -> None:
        """Joint states must name exactly this arm's joints (any order)."""
        names = list(names)
        if sorted(names) != sorted(self.joint_names):
            raise RobotDescriptionError(
                f"joint states name {len(names)} joint(s) {names}, the robot description {self.source} "
                f"has {len(self.joint_names)}: {list(self.joint_names)}")


DEFAULT_ROBOT = "lrmate200id.yaml"
TOOL_FILE = "tool.yaml"
_TOOL_KEYS = ("ft_sensor", "gripper", "control")
_DH_KEYS = {"a", "alpha", "d", "theta_offset", "mass", "radius", "armature", "damping", "torque_limit", "range",
            "com", "inertia"}


def load_robot(path: str | Path | None = None) -> RobotDescription:
    """The robot in ``path`` (DH YAML or URDF); default: the FANUC LR Mate 200iD."""
    p = Path(path) if path else asset_path(DEFAULT_ROBOT)
    if not p.is_file():
        raise RobotDescriptionError(f"robot description {p}: no such file")
    try:
        text = p.read_text()
    except OSError as exc:
        raise RobotDescriptionError(f"robot description {p}: {exc.strerror or exc}") from None
    if text.lstrip().startswith("<"):
        return from_urdf(text, str(p), tool_sections(None, str(p)))
    try:
        d = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise RobotDescriptionError(f"robot description {p}: not YAML or URDF ({exc})") from None
    return from_mapping(d, str(p))


@lru_cache(maxsize=None)
def _resolved(path: str | None) -> RobotDescription:
    return load_robot(path)


def resolve_robot(path: str | Path | None = None) -> RobotDescription:
    """The robot in ``path`` (DH YAML or URDF; ``None`` or ``""``: the FANUC), read once per file:
    what a command line or a node parameter names, resolved once and handed down as this object."""
    return _resolved(str(shipped_or_path(path)) if path else None)


def shipped_or_path(path: str | Path) -> Path:
    """``path`` itself where it is a file; else a description the package ships, named as
    ``ur5e``, ``ur5e.urdf`` or ``sim_assets/ur5e.yaml`` from any directory (a bare name is
    its YAML); else ``path`` (whose reading then says it is missing)."""
    given = Path(path).expanduser()
    if given.is_file():
        return given.resolve()
    name = given.name if given.suffix else f"{given.name}.yaml"
    if given.parent in (Path("."), Path("sim_assets")) and asset_path(name).is_file():
        return asset_path(name).resolve()
    return given.resolve()


def robot_from_parameters(robot: str = "", urdf: str = "") -> RobotDescription:
    """A node's robot: the ``robot_description`` parameter's URDF text if given (as
    robot_state_publisher takes it), else the ``robot`` file, else the FANUC."""
    if urdf.strip():
        return from_urdf(urdf, "the robot_description parameter", tool_sections(None, "robot_description"))
    return resolve_robot(robot)


def robot_parameter(robot: RobotDescription | None) -> str:
    """The ``robot`` node parameter that names this description to the graph's nodes ('': the
    FANUC). Only a description read from a file can be named so."""
    if robot is None:
        return ""
    if not Path(robot.source).is_file():
        raise RobotDescriptionError(f"the robot {robot.name} came from {robot.source}, not a file: "
                                    "nodes take a robot description file (or the controller its URDF text)")
    return robot.source


def from_mapping(d, source: str) -> RobotDescription:
    """A DH YAML (``robot: {joints: [...]}``) or a YAML naming a URDF (``robot: {urdf: FILE}``)."""
    if not isinstance(d, dict) or not isinstance(d.get("robot"), dict):
        raise RobotDescriptionError(f"robot description {source}: expected a mapping with a 'robot' section")
    r = d["robot"]
    tool = tool_sections(d, source)
    if "urdf" in r:
        urdf = Path(r["urdf"])
        urdf = urdf if urdf.is_absolute() else Path(source).parent / urdf
        if not urdf.is_file():
            raise RobotDescriptionError(f"robot description {source}: urdf {urdf}: no such file")
        desc = from_urdf(urdf.read_text(), str(urdf), tool, tip_link=r.get("tip_link"))
        return _with_home(desc, r.get("home_deg"), source)
    return _from_dh(r, source, tool)


def tool_sections(d: dict | None, source: str) -> dict:
    """ft_sensor, gripper and control: the description's own, else ``sim_assets/tool.yaml``'s."""
    defaults = yaml.safe_load(asset_path(TOOL_FILE).read_text())
    out = {}
    for k in _TOOL_KEYS:
        v = (d or {}).get(k, defaults.get(k))
        if not isinstance(v, dict):
            raise RobotDescriptionError(f"robot description {source}: section '{k}' must be a mapping")
        out[k] = v
    return out


def _num(v, what: str, source: str) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        x = math.nan
    if not math.isfinite(x):
        raise RobotDescriptionError(f"robot description {source}: {what} must be a finite number, got {v!r}")
    return x


def dh_transform(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """Standard DH: Rz(theta) Tz(d) Tx(a) Rx(alpha), angles in rad."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1.0]])


def _from_dh(r: dict, source: str, tool: dict) -> RobotDescription:
    joints, names = r.get("joints"), r.get("joint_names")
    if not isinstance(joints, list) or not joints:
        raise RobotDescriptionError(f"robot description {source}: robot.joints must be a list of DH rows")
    if not isinstance(names, list) or len(names) != len(joints):
        raise RobotDescriptionError(f"robot description {source}: robot.joint_names must name each of the "
                                    f"{len(joints)} joints, got {names!r}")
    links, origin = [], np.eye(4)
    for i, (j, name) in enumerate(zip(joints, names)):
        where = f"joint {i + 1} ({name})"
        if not isinstance(j, dict):
            raise RobotDescriptionError(f"robot description {source}: {where} must be a mapping")
        unknown = sorted(set(j) - _DH_KEYS)
        if unknown:
            raise RobotDescriptionError(f"robot description {source}: {where}: unknown key(s) {unknown}")
        for k in ("a", "alpha", "d", "theta_offset", "mass", "torque_limit", "range"):
            if k not in j:
                raise RobotDescriptionError(f"robot description {source}: {where}: '{k}' missing")
        v = {k: _num(j[k], f"{where} {k}", source) for k in ("a", "alpha", "d", "theta_offset", "mass", "torque_limit")}
        lo, hi = (_num(x, f"{where} range", source) for x in j["range"])
        com = inertia = None
        if ("com" in j) != ("inertia" in j):
            raise RobotDescriptionError(f"robot description {source}: {where}: give both 'com' and 'inertia' or neither")
        child = dh_transform(v["a"], math.radians(v["alpha"]), v["d"], math.radians(v["theta_offset"]))
        if "com" in j:
            c = np.array([_num(x, f"{where} com", source) for x in j["com"]])
            ixx, iyy, izz, ixy, ixz, iyz = (_num(x, f"{where} inertia", source) for x in j["inertia"])
            tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
            # given in DH frame i (the link's far end); the link body sits at joint i
            com = child[:3, :3] @ c + child[:3, 3]
            inertia = child[:3, :3] @ tensor @ child[:3, :3].T
        links.append(Link(name=str(name), origin=origin, axis=np.array([0.0, 0.0, 1.0]), lower=math.radians(lo),
                          upper=math.radians(hi), effort=v["torque_limit"], damping=float(j.get("damping", 0.0)),
                          armature=float(j.get("armature", 0.0)), mass=v["mass"], com=com, inertia=inertia,
                          radius=float(j.get("radius", 0.03)), dh=dict(j)))
        origin = child
    desc = RobotDescription(name=str(r.get("name", Path(source).stem)), source=source, kind="dh", links=tuple(links),
                            flange=origin, home=np.zeros(len(links)), **tool)
    return _with_home(desc, r.get("home_deg"), source)


def _with_home(desc: RobotDescription, home_deg, source: str) -> RobotDescription:
    if home_deg is None:
        return desc
    if not isinstance(home_deg, list) or len(home_deg) != len(desc.links):
        raise RobotDescriptionError(f"robot description {source}: home_deg must give {len(desc.links)} angles")
    return replace(desc, home=np.radians([_num(x, "home_deg", source) for x in home_deg]))


# ---------------------------------------------------------------------------------------------- URDF
def _origin(el, source: str, where: str) -> np.ndarray:
    t = np.eye(4)
    o = el.find("origin") if el is not None else None
    if o is not None:
        try:
            xyz = [float(x) for x in o.get("xyz", "0 0 0").split()]
            rpy = [float(x) for x in o.get("rpy", "0 0 0").split()]
        except ValueError:
            raise RobotDescriptionError(f"robot description {source}: {where}: bad <origin>") from None
        if len(xyz) != 3 or len(rpy) != 3:
            raise RobotDescriptionError(f"robot description {source}: {where}: <origin> needs 3 xyz and 3 rpy")
        t[:3, :3], t[:3, 3] = rpy_to_matrix(rpy), xyz
    return t


def from_urdf(text: str, source: str, tool: dict, tip_link: str | None = None) -> RobotDescription:
    """The serial chain of a URDF, root to ``tip_link`` (the flange)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise RobotDescriptionError(f"robot description {source}: not a readable URDF ({exc})") from None
    if root.tag != "robot":
        raise RobotDescriptionError(f"robot description {source}: expected <robot>, got <{root.tag}>")
    links = {el.get("name"): el for el in root.findall("link")}
    joints = root.findall("joint")
    by_child = {}
    for j in joints:
        parent, child = j.find("parent"), j.find("child")
        if parent is None or child is None:
            raise RobotDescriptionError(f"robot description {source}: joint {j.get('name')!r} needs <parent> and <child>")
        by_child[child.get("link")] = j
    children = {}
    for j in joints:
        children.setdefault(j.find("parent").get("link"), []).append(j)
    roots = [n for n in links if n not in by_child]
    if len(roots) != 1:
        raise RobotDescriptionError(f"robot description {source}: expected one root link, found {roots}")
    if tip_link is None:                      # the end of the chain from the root
        tip_link = roots[0]
        while children.get(tip_link):
            if len(children[tip_link]) > 1:
                raise RobotDescriptionError(f"robot description {source}: link {tip_link!r} branches; "
                                            "name the flange with tip_link")
            tip_link = children[tip_link][0].find("child").get("link")
    if tip_link not in links:
        raise RobotDescriptionError(f"robot description {source}: tip_link {tip_link!r} is not a link")
    chain, n = [], tip_link
    while n in by_child:
        chain.append(by_child[n])
        n = by_child[n].find("parent").get("link")
    chain.reverse()
    out, pending = [], np.eye(4)             # fixed joints fold into the next joint's origin
    for j in chain:
        kind, name = j.get("type"), j.get("name")
        where = f"joint {name!r}"
        t = pending @ _origin(j, source, where)
        if kind == "fixed":
            pending = t
            continue
        if kind not in ("revolute", "continuous"):
            raise RobotDescriptionError(f"robot description {source}: {where} is {kind!r}; only revolute, "
                                        "continuous and fixed joints are supported")
        pending = np.eye(4)
        axis_el = j.find("axis")
        axis = np.array([float(x) for x in (axis_el.get("xyz") if axis_el is not None else "1 0 0").split()])
        if axis.shape != (3,) or not np.linalg.norm(axis) > 0:
            raise RobotDescriptionError(f"robot description {source}: {where}: bad <axis>")
        lim, dyn = j.find("limit"), j.find("dynamics")
        if lim is None or lim.get("effort") is None:
            raise RobotDescriptionError(f"robot description {source}: {where}: <limit effort=...> missing "
                                        "(the controller's torque limit)")
        lower, upper = ((-2 * math.pi, 2 * math.pi) if kind == "continuous" else
                        (_num(lim.get("lower", "nan"), f"{where} lower", source),
                         _num(lim.get("upper", "nan"), f"{where} upper", source)))
        child = j.find("child").get("link")
        inertial = links[child].find("inertial")
        if inertial is None or inertial.find("mass") is None or inertial.find("inertia") is None:
            raise RobotDescriptionError(f"robot description {source}: link {child!r} has no <inertial> with "
                                        "<mass> and <inertia> (the arm model needs every moving link's)")
        ie = inertial.find("inertia")
        i = {k: _num(ie.get(k, "0"), f"link {child!r} inertia {k}", source)
             for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
        tensor = np.array([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]],
                           [i["ixz"], i["iyz"], i["izz"]]])
        io = _origin(inertial, source, f"link {child!r} inertial")
        out.append(Link(name=name, origin=t, axis=axis / np.linalg.norm(axis), lower=lower, upper=upper,
                        effort=_num(lim.get("effort"), f"{where} effort", source),
                        damping=float(dyn.get("damping", 0.0)) if dyn is not None else 0.0,
                        mass=_num(inertial.find("mass").get("value"), f"link {child!r} mass", source),
                        com=io[:3, 3].copy(), inertia=io[:3, :3] @ tensor @ io[:3, :3].T))
    if not out:
        raise RobotDescriptionError(f"robot description {source}: no revolute joint from the root to {tip_link!r}")
    return RobotDescription(name=root.get("name", Path(source).stem), source=source, kind="urdf", links=tuple(out),
                            flange=pending, home=np.zeros(len(out)), **tool)
