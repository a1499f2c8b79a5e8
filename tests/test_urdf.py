"""URDF export: the file loads in yourdfpy and Pinocchio with the right structure."""

from __future__ import annotations

import io

import numpy as np
import pinocchio as pin
import yourdfpy

import cbkit
from cbkit.converters.urdf import MINIMAL_MASS, frame_link_name, to_urdf
from cbkit.model import JointType


def test_loads_in_yourdfpy_and_pinocchio(bundled, tmp_path):
    path = tmp_path / "robot.urdf"
    path.write_text(to_urdf(bundled))
    urdf = yourdfpy.URDF.load(str(path), load_meshes=False)
    assert tuple(urdf.actuated_joint_names) == bundled.variable_names
    for k in range(1, bundled.n + 2):
        assert frame_link_name(k) in urdf.link_map
    model = pin.buildModelFromUrdf(str(path), mimic=True)
    assert model.nq == bundled.dof
    data = model.createData()
    # the whole mass, payload included, is in the model, plus the two connecting links of
    # each S-joint mechanism (MINIMAL_MASS each, so that MuJoCo loads them)
    pin.computeTotalMass(model, data)
    spherical = sum(j.type is JointType.S for j in bundled.joints)
    np.testing.assert_allclose(data.mass[0], bundled.total_mass + 2 * spherical * MINIMAL_MASS, rtol=1e-15)
    # limits are the robot's
    lim = np.array([[model.lowerPositionLimit[model.joints[model.getJointId(n)].idx_q],
                     model.upperPositionLimit[model.joints[model.getJointId(n)].idx_q]] for n in bundled.variable_names])
    np.testing.assert_allclose(lim, bundled.limits, atol=1e-15)


def test_s_joint_is_a_mimic_mechanism():
    robot = cbkit.load_robot("unimate_2000")
    urdf = yourdfpy.URDF.load(io.BytesIO(to_urdf(robot).encode()), load_meshes=False)
    mimic = urdf.joint_map["phi1_mimic"].mimic
    assert mimic.joint == "phi1" and mimic.multiplier == -1.0
    np.testing.assert_allclose(urdf.joint_map["phi1_mimic"].origin[:3, 3], [0, 0, robot.joints[0].a])


def test_random_chains_export(random_chain):
    model = pin.buildModelFromXML(to_urdf(random_chain), mimic=True)
    assert model.nq == random_chain.dof
