"""The F/T sensor's mounting on the tool: one transform for the scene, the policy and ingestion."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from primlafd_ros.core.robot.sensor_mounting import SensorMounting, sensor_mounting
from primlafd_ros.core.tasks.library import TaskLibrary
from primlafd_ros.core.transforms import rpy_to_matrix
from primlafd_ros.sim.scene import build_scene

LIB = TaskLibrary.load()


def test_a_point_force_on_the_tool_is_carried_to_the_tip():
    """A force F at a point p of the tool (TCP frame): the sensor measures it at its own origin in
    its own axes; carried back, the force is F and the torque about the tip is p x F."""
    rng = np.random.default_rng(11)
    for _ in range(20):
        m = SensorMounting(rpy_to_matrix(rng.uniform(-3, 3, 3)), rng.normal(scale=0.1, size=3))
        p, f = rng.normal(scale=0.02, size=3), rng.normal(scale=10, size=3)
        r = m.rotation
        wrench_sensor = np.concatenate([r.T @ f, r.T @ np.cross(p - m.origin, f)])
        assert np.allclose(m.force(wrench_sensor), f, atol=1e-12)
        assert np.allclose(m.torque(wrench_sensor), np.cross(p, f), atol=1e-12)
        assert m.torque(wrench_sensor[:3]) is None          # a force-only reading


@pytest.mark.parametrize("name", LIB.names())
def test_the_scene_hangs_the_peg_from_the_sensor_by_the_mounting(name):
    task = LIB[name]
    model = mujoco.MjModel.from_xml_string(build_scene(task).xml)
    data = mujoco.MjData(model)
    data.qpos[:] = np.radians([10, 30, -20, 40, 50, 60])
    mujoco.mj_forward(model, data)
    site = lambda n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, n)  # noqa: E731
    r_tip, p_tip = data.site_xmat[site("peg_tip")].reshape(3, 3), data.site_xpos[site("peg_tip")]
    r_s, p_s = data.site_xmat[site("ft_sensor")].reshape(3, 3), data.site_xpos[site("ft_sensor")]
    m = sensor_mounting(task)
    assert np.allclose(r_tip.T @ r_s, m.rotation, atol=1e-9)
    assert np.allclose(r_tip.T @ (p_s - p_tip), m.origin, atol=1e-9)
    assert m.origin[2] > task.peg_length        # the sensor sits above the peg, along the TCP's z


@pytest.mark.parametrize("rotation, origin, needle", [
    (np.diag([1.0, 1.0, -1.0]), np.zeros(3), "proper 3x3 rotation"),      # a reflection
    (2 * np.eye(3), np.zeros(3), "proper 3x3 rotation"),
    (np.eye(3), [0.0, np.nan, 0.0], "origin must be 3 finite numbers"),
    (np.eye(3), [0.0, 0.1], "origin must be 3 finite numbers"),
])
def test_a_bad_mounting_is_refused_by_name(rotation, origin, needle):
    with pytest.raises(ValueError, match=needle):
        SensorMounting(rotation, origin)
