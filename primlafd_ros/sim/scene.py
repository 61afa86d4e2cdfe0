"""MJCF of the insertion world: the arm from its robot description (a DH table or a URDF,
:mod:`core.robot_description`), the F/T sensor, gripper, peg, and the hole plate generated from
the task's hole outline. :func:`build_arm` is the same arm and tool without the world: the
controller's own model of the robot (a real cell has no scene).

MuJoCo collides convex hulls only, so the plate's top face (a square minus the hole) is split
into convex pieces and each is extruded to a prism; a floor box closes the blind hole at the
task's depth. Non-convex pegs (RJ45 latch, coding key) are split the same way. Only peg and
plate collide. The plate is a mocap body, so each trial's perturbed hole pose is set without
recompiling.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from shapely.geometry import Polygon

from primlafd_ros.core.tasks import geometry
from primlafd_ros.core.robot.description import RobotDescription, resolve_robot
from primlafd_ros.core.robot.sensor_mounting import sensor_mounting
from primlafd_ros.core.tasks.library import Task
from primlafd_ros.core.transforms import quaternion_from_matrix

PLATE_MARGIN = 0.025   # plate extends this far beyond the hole on every side (m)
FLOOR_THICKNESS = 0.005

# Contact settings that hold a 1 mm clearance without jamming or sinking (ARCHITECTURE.md, "Measured facts").
OPTION = ('<option timestep="{dt}" integrator="implicitfast" cone="elliptic" impratio="10">'
          '<flag speculative="enable" multiccd="disable"/></option>')
CONTACT = 'condim="4" friction="0.3 0.005 0.0001" solref="0.01 1" solimp="0.9 0.95 0.001"'


def _fmt(v) -> str:
    return " ".join(f"{float(x):.9g}" for x in np.ravel(v))


def _quat_rx(a: float) -> np.ndarray:
    return np.array([math.cos(a / 2), math.sin(a / 2), 0.0, 0.0])


def _quat_rz(a: float) -> np.ndarray:
    return np.array([math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)])


def _quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = p
    w2, x2, y2, z2 = q
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def _prism_vertices(outline: np.ndarray, z0: float, z1: float) -> np.ndarray:
    n = len(outline)
    return np.vstack([np.c_[outline, np.full(n, z0)], np.c_[outline, np.full(n, z1)]])


@dataclass(frozen=True)
class SceneInfo:
    xml: str
    plate_pieces: tuple            # convex outlines of the plate's top face (hole frame, m)
    peg_pieces: tuple              # convex outlines of the peg (tip frame, m)


def _dh_arm(d: RobotDescription) -> tuple[list, list, list, np.ndarray, np.ndarray]:
    """The arm's bodies from its DH rows (the project's YAML), exactly as the scene always wrote them."""
    bodies_open, bodies_close, actuators = [], [], []
    prev_pos, prev_q = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])   # link 1 sits at the base frame
    for i, link in enumerate(d.links):
        j, name = link.dh, link.name
        off = math.radians(j["theta_offset"])
        child = np.array([j["a"] * math.cos(off), j["a"] * math.sin(off), j["d"]])
        child_q = _quat_mul(_quat_rz(off), _quat_rx(math.radians(j["alpha"])))
        lo, hi = j["range"]
        link_len = float(np.linalg.norm(child))
        geom = (f'<geom name="link{i + 1}" type="capsule" fromto="0 0 0 {_fmt(child)}" size="{j["radius"]}" mass="{j["mass"]}"/>'
                if link_len > 1e-6 else
                f'<geom name="link{i + 1}" type="sphere" size="{j["radius"]}" mass="{j["mass"]}"/>')
        bodies_open.append(
            f'<body name="link{i + 1}" pos="{_fmt(prev_pos)}" quat="{_fmt(prev_q)}">'
            + _inertial(link) +
            f'<joint name="{name}" axis="0 0 1" range="{lo} {hi}" armature="{j.get("armature", 0)}" damping="{j.get("damping", 0)}"/>'
            f'{geom}')
        bodies_close.append("</body>")
        actuators.append(f'<motor name="{name}_motor" joint="{name}" ctrlrange="{-j["torque_limit"]} {j["torque_limit"]}" ctrllimited="true"/>')
        prev_pos, prev_q = child, child_q
    return bodies_open, bodies_close, actuators, prev_pos, prev_q


def _inertial(link) -> str:
    """The link's inertial element where the description gives one (else the geoms' mass serves)."""
    if link.com is None:
        return ""
    i = link.inertia
    return (f'<inertial pos="{_fmt(link.com)}" mass="{link.mass:.9g}" '
            f'fullinertia="{_fmt([i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]])}"/>')


def _chain_arm(d: RobotDescription) -> tuple[list, list, list, np.ndarray, np.ndarray]:
    """The arm's bodies from its links' joint frames (a URDF): one body per moving link at its
    joint frame, the inertial as given, a massless capsule to the next joint to draw it."""
    bodies_open, bodies_close, actuators = [], [], []
    nxt = [link.origin for link in d.links[1:]] + [d.flange]
    for i, (link, to) in enumerate(zip(d.links, nxt)):
        span = to[:3, 3]
        geom = (f'<geom name="link{i + 1}" type="capsule" fromto="0 0 0 {_fmt(span)}" size="{link.radius}" mass="0"/>'
                if np.linalg.norm(span) > 1e-6 else
                f'<geom name="link{i + 1}" type="sphere" size="{link.radius}" mass="0"/>')
        bodies_open.append(
            f'<body name="link{i + 1}" pos="{_fmt(link.origin[:3, 3])}" '
            f'quat="{_fmt(quaternion_from_matrix(link.origin[:3, :3]))}">'
            + _inertial(link) +
            f'<joint name="{link.name}" axis="{_fmt(link.axis)}" range="{math.degrees(link.lower):.9g} '
            f'{math.degrees(link.upper):.9g}" armature="{link.armature:.9g}" damping="{link.damping:.9g}"/>{geom}')
        bodies_close.append("</body>")
        actuators.append(f'<motor name="{link.name}_motor" joint="{link.name}" ctrlrange="{-link.effort:.9g} '
                         f'{link.effort:.9g}" ctrllimited="true"/>')
    return bodies_open, bodies_close, actuators, d.flange[:3, 3].copy(), quaternion_from_matrix(d.flange[:3, :3])


def _arm_and_tool(task: Task, d: RobotDescription) -> tuple[str, str, list, list, tuple]:
    """The arm's bodies with the flange, sensor, gripper and peg inside (and their closing tags),
    the assets, the actuators and the peg's convex pieces."""
    s, g = d.ft_sensor, d.gripper
    bodies_open, bodies_close, actuators, prev_pos, prev_q = (_dh_arm if d.kind == "dh" else _chain_arm)(d)
    # ------------------------------------------------------------------ flange, sensor, tool, peg
    peg_pieces = [task.peg] if geometry.is_convex(task.peg) else geometry.convex_decomposition(Polygon(task.peg))
    peg_top = task.peg_length + g["finger_length"]
    peg_area = Polygon(task.peg).area
    peg_mass = max(1e-3, g["peg_density"] * peg_area * peg_top)
    assets = []
    peg_geoms = []
    for k, piece in enumerate(peg_pieces):
        assets.append(f'<mesh name="peg{k}" vertex="{_fmt(_prism_vertices(piece, 0.0, peg_top))}"/>')
        piece_mass = peg_mass * Polygon(piece).area / peg_area
        peg_geoms.append(f'<geom name="peg{k}" type="mesh" mesh="peg{k}" mass="{piece_mass:.6g}" contype="1" conaffinity="0" {CONTACT} rgba="0.9 0.5 0.1 1"/>')
    gz = g["size"][2]
    tcp_pos, tcp_rot = sensor_mounting(task, d).tcp_in_sensor()
    flange = (
        f'<body name="flange" pos="{_fmt(prev_pos)}" quat="{_fmt(prev_q)}">'
        f'<site name="flange"/>'
        f'<geom name="ft_sensor_body" type="cylinder" size="{s["radius"]} {s["height"] / 2}" pos="0 0 {s["height"] / 2}" mass="{s["mass"] / 2}" rgba="0.6 0.6 0.6 1"/>'
        f'<body name="tool" pos="0 0 {s["height"]}">'
        f'<site name="ft_sensor"/>'
        f'<geom name="ft_sensor_tool_side" type="cylinder" size="{s["radius"]} 0.001" pos="0 0 0.001" mass="{s["mass"] / 2}" rgba="0.6 0.6 0.6 1"/>'
        f'<geom name="gripper" type="box" size="{_fmt(np.array(g["size"]) / 2)}" pos="0 0 {gz / 2}" mass="{g["mass"]}" rgba="0.2 0.2 0.25 1"/>'
        f'<body name="peg" pos="{" ".join(repr(float(v)) for v in tcp_pos)}" quat="{_fmt(quaternion_from_matrix(tcp_rot))}">'
        f'<site name="peg_tip"/>'
        + "".join(peg_geoms) +
        '</body></body></body>')
    return "".join(bodies_open) + flange, "".join(bodies_close), assets, actuators, tuple(peg_pieces)


def build_arm(task: Task, description: RobotDescription | None = None) -> str:
    """MJCF of the arm holding this task's peg and nothing else: the controller's model of the
    robot (TCP = peg tip), built from the robot description and the tool alone."""
    d = description or resolve_robot()
    arm, close, assets, actuators, _ = _arm_and_tool(task, d)
    return f"""<mujoco model="arm_{d.name}_{task.name}">
  <compiler angle="degree" autolimits="true"/>
  {OPTION.format(dt=d.control["timestep"])}
  <default><geom contype="0" conaffinity="0"/></default>
  <asset>{"".join(assets)}</asset>
  <worldbody>{arm}{close}</worldbody>
  <actuator>{"".join(actuators)}</actuator>
</mujoco>"""


def build_scene(task: Task, description: RobotDescription | None = None) -> SceneInfo:
    d = description or resolve_robot()
    arm, close, assets, actuators, peg_pieces = _arm_and_tool(task, d)
    # ------------------------------------------------------------------ plate
    region = geometry.plate_region(task.hole, PLATE_MARGIN)
    plate_pieces = geometry.convex_decomposition(region)
    plate_geoms = []
    for k, piece in enumerate(plate_pieces):
        assets.append(f'<mesh name="plate{k}" vertex="{_fmt(_prism_vertices(piece, -task.depth, 0.0))}"/>')
        plate_geoms.append(f'<geom name="plate{k}" type="mesh" mesh="plate{k}" contype="0" conaffinity="1" {CONTACT} rgba="0.3 0.5 0.8 1"/>')
    minx, miny, maxx, maxy = region.bounds
    plate_geoms.append(
        f'<geom name="floor" type="box" size="{(maxx - minx) / 2} {(maxy - miny) / 2} {FLOOR_THICKNESS / 2}" '
        f'pos="{(minx + maxx) / 2} {(miny + maxy) / 2} {-task.depth - FLOOR_THICKNESS / 2}" contype="0" conaffinity="1" {CONTACT} rgba="0.3 0.5 0.8 1"/>')
    hole = task.nominal_hole_pose
    xml = f"""<mujoco model="primlafd_{task.name}">
  <compiler angle="degree" autolimits="true"/>
  {OPTION.format(dt=d.control["timestep"])}
  <visual><global offwidth="1280" offheight="960"/></visual>
  <default><geom contype="0" conaffinity="0" rgba="0.95 0.8 0.1 1"/></default>
  <asset>{"".join(assets)}</asset>
  <worldbody>
    <light pos="0.4 0 1.5" dir="0 0 -1"/>
    <geom name="base" type="cylinder" size="0.09 0.02" pos="0 0 0.02" rgba="0.3 0.3 0.3 1"/>
    {arm}{close}
    <body name="hole" mocap="true" pos="{_fmt(hole.xyz)}">
      <site name="hole"/>
      {"".join(plate_geoms)}
    </body>
  </worldbody>
  <equality>
    <!-- fault injection (Simulator.jam): welds the peg to the plate where it is; off until asked -->
    <weld name="jam" body1="hole" body2="peg" active="false"/>
  </equality>
  <actuator>{"".join(actuators)}</actuator>
  <sensor>
    <force name="ft_force" site="ft_sensor"/>
    <torque name="ft_torque" site="ft_sensor"/>
  </sensor>
</mujoco>"""
    return SceneInfo(xml=xml, plate_pieces=tuple(plate_pieces), peg_pieces=tuple(peg_pieces))
