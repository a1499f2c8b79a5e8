"""The shape matrix against elementary transforms built here, and the V_j derivatives
against central finite differences."""

from __future__ import annotations

import numpy as np
import pytest

import cbkit
import cbkit.kinematics
import cbkit.notation
from cbkit.model import Joint, JointType


def rot(axis: int, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    T = np.eye(4)
    T[i, i], T[i, j], T[j, i], T[j, j] = c, -s, s, c
    return T


def trans(axis: int, d: float) -> np.ndarray:
    T = np.eye(4)
    T[axis, 3] = d
    return T


def test_shape_matrix_is_the_cb_product():
    rng = np.random.default_rng(1)
    for theta, h, r, alpha, beta in rng.uniform(-3, 3, (20, 5)):
        expected = rot(2, theta) @ trans(2, h) @ trans(0, r) @ rot(0, alpha) @ rot(1, beta)
        np.testing.assert_allclose(cbkit.shape_matrix(theta, h, r, alpha, beta), expected, atol=1e-15)


def test_shape_matrix_batches():
    x = np.random.default_rng(2).uniform(-1, 1, (3, 4, 5))
    T = cbkit.shape_matrix(*np.moveaxis(x, -1, 0))
    assert T.shape == (3, 4, 4, 4)
    np.testing.assert_allclose(T[2, 1], cbkit.shape_matrix(*x[2, 1]), atol=0)


def test_eq_2_3_entries_by_hand():
    # theta = 90 deg, alpha = 90 deg, beta = 0: X_{i+1} = Y_i, Z_{i+1} = -X_i... by eq. 2.3:
    # column 0 = (c0 cb - s0 sa sb, s0 cb + c0 sa sb, -ca sb) = (0, 1, 0)
    # column 2 = (c0 sb + s0 sa cb, s0 sb - c0 sa cb, ca cb) = (1, 0, 0); position (r c0, r s0, h) = (0, 2, 3)
    T = cbkit.shape_matrix(np.pi / 2, 3.0, 2.0, np.pi / 2, 0.0)
    np.testing.assert_allclose(T[:3, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(T[:3, 2], [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(T[:3, 3], [0, 2, 3], atol=1e-15)


JOINTS = [
    Joint(JointType.R, h=0.3, r=0.7, alpha=0.4, beta=-1.1),
    Joint(JointType.P, theta=0.8, r=0.5, alpha=-0.6, beta=0.9, limits=(0.0, 1.0)),
    Joint(JointType.S, a=0.9, alpha=0.3, beta=1.2, phi_limits=(-1.0, 1.0)),
]


@pytest.mark.parametrize("joint", JOINTS, ids=lambda j: j.type.value)
def test_variable_matrices_multiply_to_T_and_differentiate(joint):
    rng = np.random.default_rng(3)
    eps = 1e-5
    for x in rng.uniform(-1, 1, (5, joint.type.nvars)):
        factors = cbkit.notation.variable_matrices(joint, x)
        T = np.eye(4)
        for f in factors:
            T = T @ f.V
        np.testing.assert_allclose(T, cbkit.notation.joint_matrix(joint, x), atol=1e-15)
        for k, f in enumerate(factors):
            step = np.zeros_like(x)
            step[k] = eps
            up = cbkit.notation.variable_matrices(joint, x + step)[k].V
            down = cbkit.notation.variable_matrices(joint, x - step)[k].V
            np.testing.assert_allclose(f.dV, (up - down) / (2 * eps), atol=1e-9)
            np.testing.assert_allclose(f.ddV, (up - 2 * f.V + down) / eps**2, atol=1e-5)


def test_s_joint_orientation_does_not_depend_on_phi():
    j = JOINTS[2]
    a = cbkit.notation.joint_matrix(j, [0.4, -0.7])
    b = cbkit.notation.joint_matrix(j, [0.4, 0.6])
    np.testing.assert_allclose(a[:3, :3], b[:3, :3], atol=1e-15)
    # eq. 2.7: h = a cos(phi), r = a sin(phi)
    np.testing.assert_allclose(np.linalg.norm(a[:3, 3]), j.a, atol=1e-15)


def test_shape_parameters_inverts_the_shape_matrix():
    """T = shape(theta, h, r, alpha, beta) Rz(gamma) for any rigid transform, with
    |gamma| <= 90 deg; beta = +-90 deg (gimbal lock) included."""
    from cbkit.notation import shape_parameters

    rng = np.random.default_rng(4)
    for k in range(500):
        x = rng.uniform(-3, 3, 6)
        if k % 4 == 0:
            x[4] = np.sign(x[4]) * np.pi / 2
        T = cbkit.shape_matrix(*x[:5]) @ cbkit.shape_matrix(x[5], 0, 0, 0, 0)
        params, gamma = shape_parameters(T)
        assert abs(gamma) <= np.pi / 2 + 1e-12
        np.testing.assert_allclose(cbkit.shape_matrix(*params) @ cbkit.shape_matrix(gamma, 0, 0, 0, 0), T, atol=1e-13)
    # a half turn about Z needs no residual: Rz(pi) = Rx(pi) Ry(pi)
    params, gamma = shape_parameters(cbkit.shape_matrix(np.pi, 0, 0, 0, 0))
    assert gamma == 0.0


def test_shape_parameters_near_the_bryant_gimbal_rebuild_the_transform():
    """Near beta = +-90 deg the entries alpha and gamma come from are of size cos(beta):
    gamma was taken from them too and inherited 1e-16 / cos(beta) of error (1.6e-5 rad on
    anymal_c's hip, beta 5e-12 from 90 deg). Now gamma comes from what Rx(alpha) Ry(beta)
    leave, and the product rebuilds the transform to rounding; at the gimbal itself
    (cos(beta) <= 1e-12) alpha = 0 is chosen, which costs at most that cos(beta)."""
    from cbkit.notation import shape_matrix, shape_parameters

    rng = np.random.default_rng(11)
    worst_regular = worst_gimbal = 0.0
    for k in range(3000):
        th, h, r, a, b, g = rng.uniform(-np.pi, np.pi, 6)
        b = np.sign(b) * np.pi / 2 + rng.normal() * 10.0 ** rng.uniform(-17, -3)
        T = shape_matrix(th, h, r, a, b) @ shape_matrix(g, 0, 0, 0, 0)
        params, gamma = shape_parameters(T)
        err = float(np.abs(shape_matrix(*params) @ shape_matrix(gamma, 0, 0, 0, 0) - T).max())
        if abs(np.cos(b)) > 1e-11:
            worst_regular = max(worst_regular, err)
        else:
            worst_gimbal = max(worst_gimbal, err)
    assert worst_regular < 1e-14 and worst_gimbal < 1e-11
