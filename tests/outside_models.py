"""Models cbkit did not write: a small URDF writer independent of cbkit's exporter (plain
string formatting, no yourdfpy, no cbkit.converters), and full-inertia versions of the
thesis robots.

:func:`urdf_of_robot` writes a C-B robot as URDF from the conventions' definitions alone
(``docs/conventions.md``): body frame of link i = frame i moved by its joint (R
``Rz(theta)``, P ``Rz(theta) Tz(h)``, S ``Rz(theta) Ry(phi)``, F none), so the URDF joint
origin of joint i is what joint i-1 adds after its own motion, derived here per type:

* after an R joint: ``Tz(h) Tx(r) Rx(alpha) Ry(beta)``;
* after a P joint: ``Tx(r) Rx(alpha) Ry(beta)`` (its Rz(theta) and Tz(h) are in the body);
* after an S joint: ``Tz(a) Ry(-phi) Rx(alpha) Ry(beta)``, since
  ``Ry(-phi) Tz(a cos phi) Tx(a sin phi) = Tz(a) Ry(-phi)``: the ``Ry(-phi)`` is a
  revolute joint mimicking phi with multiplier -1;
* after an F link: its whole ``Rz(theta) Tz(h) Tx(r) Rx(alpha) Ry(beta)``.

Each inertial is written in a frame rotated by a seeded random rpy from the body frame,
with the tensor rotated to match: an importer or engine that ignores the inertial's
rotation, or mixes up the products, gets a different robot.
"""

from __future__ import annotations

import numpy as np

from cbkit.model import JointType, Link, Robot


def _rot(axis: str, t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def _T(R=np.eye(3), p=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def _rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF rpy (R = Rz(y) Ry(p) Rx(r)) of a rotation matrix."""
    p = np.arcsin(-np.clip(R[2, 0], -1, 1))
    return float(np.arctan2(R[2, 1], R[2, 2])), float(p), float(np.arctan2(R[1, 0], R[0, 0]))


def _origin(T: np.ndarray) -> str:
    x, y, z = (f"{v:.17g}" for v in T[:3, 3])
    r, p, w = (f"{v:.17g}" for v in _rpy(T[:3, :3]))
    return f'<origin xyz="{x} {y} {z}" rpy="{r} {p} {w}"/>'


def tensor_of(I6) -> np.ndarray:
    """The tensor of products-convention [Ixx, Iyy, Izz, Ixy, Iyz, Ixz] (eq. 3.14)."""
    xx, yy, zz, xy, yz, xz = I6
    return np.array([[xx, -xy, -xz], [-xy, yy, -yz], [-xz, -yz, zz]], dtype=float)


def _inertial(mass: float, com, I: np.ndarray, R: np.ndarray) -> str:
    """An inertial at com whose frame is rotated by R from the link frame; I is the tensor
    in the link frame, written as R^T I R in the rotated frame."""
    J = R.T @ I @ R
    return (f'<inertial>{_origin(_T(R, com))}<mass value="{mass:.17g}"/>'
            f'<inertia ixx="{J[0, 0]:.17g}" iyy="{J[1, 1]:.17g}" izz="{J[2, 2]:.17g}" '
            f'ixy="{J[0, 1]:.17g}" iyz="{J[1, 2]:.17g}" ixz="{J[0, 2]:.17g}"/></inertial>')


def _random_rotation(rng) -> np.ndarray:
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q * np.sign(np.linalg.det(Q))


def _com_in_body(joint, link: Link) -> np.ndarray:
    """C.G. in the body frame: ``com``, or mu along J_i..J_{i+1} at the reference pose."""
    if link.com is not None:
        return np.array(link.com, dtype=float)
    mu = link.mu
    if joint.type is JointType.R:
        return mu * np.array([joint.r, 0.0, joint.h])
    if joint.type is JointType.P:
        return np.array([mu * joint.r, 0.0, (mu - 1.0) * joint.h])
    if joint.type is JointType.S:
        return np.array([0.0, 0.0, mu * joint.a])
    return mu * (_rot("z", joint.theta) @ np.array([joint.r, 0.0, joint.h]))


def _after(joint) -> np.ndarray:
    """What joint i adds after its own motion (see the module docstring); for S without
    the Ry(-phi), which is the mimic joint."""
    tw = _T(_rot("x", joint.alpha) @ _rot("y", joint.beta))
    if joint.type is JointType.R:
        return _T(p=(0, 0, joint.h)) @ _T(p=(joint.r, 0, 0)) @ tw
    if joint.type is JointType.P:
        return _T(p=(joint.r, 0, 0)) @ tw
    if joint.type is JointType.S:
        return tw
    return _T(_rot("z", joint.theta)) @ _T(p=(0, 0, joint.h)) @ _T(p=(joint.r, 0, 0)) @ tw


def _limit(lo, hi) -> str:
    return f'<limit lower="{lo:.17g}" upper="{hi:.17g}" effort="1000" velocity="100"/>'


#: mass [kg] and inertia [kg m^2] of the S mechanism's connecting links (MuJoCo refuses
#: massless moving bodies); their effect on tau is below 1e-10 N m
TINY = 1e-12


def urdf_of_robot(robot: Robot, seed: int = 0) -> str:
    """URDF text of ``robot``: joints named as ``robot.variable_names``, the end effector
    link ``tip`` (C-B frame n+1) and the payload a point mass there."""
    rng = np.random.default_rng(seed)
    names = iter(robot.variable_names)
    links, joints = ['<link name="base"/>'], []
    parent, origin = "base", np.eye(4)
    tiny = f'<inertial><mass value="{TINY}"/><inertia ixx="{TINY}" iyy="{TINY}" izz="{TINY}" ixy="0" iyz="0" ixz="0"/></inertial>'
    for i, (joint, link) in enumerate(zip(robot.joints, robot.links), start=1):
        body = f"body{i}"
        inertial = _inertial(link.mass, _com_in_body(joint, link), tensor_of(link.inertia), _random_rotation(rng))
        links.append(f'<link name="{body}">{inertial}</link>')
        lim = joint.variable_limits
        if joint.type is JointType.F:
            joints.append(f'<joint name="fixed{i}" type="fixed"><parent link="{parent}"/><child link="{body}"/>{_origin(origin)}</joint>')
            parent = body
        elif joint.type in (JointType.R, JointType.P):
            kind = "revolute" if joint.type is JointType.R else "prismatic"
            o = origin if joint.type is JointType.R else origin @ _T(_rot("z", joint.theta))
            joints.append(f'<joint name="{next(names)}" type="{kind}"><parent link="{parent}"/><child link="{body}"/>'
                          f'{_origin(o)}<axis xyz="0 0 1"/>{_limit(*lim[0])}</joint>')
            parent = body
        else:
            theta, phi = next(names), next(names)
            links += [f'<link name="yaw{i}">{tiny}</link>', f'<link name="tilt{i}">{tiny}</link>']
            joints += [
                f'<joint name="{theta}" type="revolute"><parent link="{parent}"/><child link="yaw{i}"/>{_origin(origin)}'
                f'<axis xyz="0 0 1"/>{_limit(*lim[0])}</joint>',
                f'<joint name="{phi}" type="revolute"><parent link="yaw{i}"/><child link="{body}"/>{_origin(np.eye(4))}'
                f'<axis xyz="0 1 0"/>{_limit(*lim[1])}</joint>',
                f'<joint name="{phi}_back" type="revolute"><parent link="{body}"/><child link="tilt{i}"/>'
                f'{_origin(_T(p=(0, 0, joint.a)))}<axis xyz="0 1 0"/>{_limit(-lim[1][1], -lim[1][0])}'
                f'<mimic joint="{phi}" multiplier="-1" offset="0"/></joint>',
            ]
            parent = f"tilt{i}"
        origin = _after(joint)
    links.append('<link name="tip"/>')
    joints.append(f'<joint name="tip_joint" type="fixed"><parent link="{parent}"/><child link="tip"/>{_origin(origin)}</joint>')
    if robot.payload:
        links.append(f'<link name="load"><inertial><mass value="{robot.payload:.17g}"/>'
                     '<inertia ixx="0" iyy="0" izz="0" ixy="0" iyz="0" ixz="0"/></inertial></link>')
        joints.append('<joint name="load_joint" type="fixed"><parent link="tip"/><child link="load"/></joint>')
    return f'<robot name="outside">{"".join(links)}{"".join(joints)}</robot>'


def full_inertia(robot: Robot, seed: int) -> Robot:
    """The robot with every link's inertia replaced by a full, rotated tensor (principal
    moments obeying the triangle inequality, a random orientation): non-zero products of
    inertia in every link, seeded."""
    rng = np.random.default_rng(seed)
    links = []
    for link in robot.links:
        a, b = rng.uniform(0.2, 2.0, 2)
        p = np.array([a, b, rng.uniform(abs(a - b) + 0.05, a + b - 0.05)])
        Q = _random_rotation(rng)
        I = Q @ np.diag(p) @ Q.T
        links.append(Link(mass=link.mass, inertia=(I[0, 0], I[1, 1], I[2, 2], -I[0, 1], -I[1, 2], -I[0, 2]),
                          mu=link.mu, com=link.com))
    return Robot(name=robot.name + " (full inertia)", joints=robot.joints, links=tuple(links), source=robot.source,
                 gravity=robot.gravity, payload=robot.payload)


def random_urdf(seed: int) -> str:
    """A random serial URDF: 3-6 movable joints (revolute, continuous, prismatic) about
    oblique unit axes of either sign, fixed joints with massive links between some of
    them, origins with random rpy, full inertia tensors in rotated inertial frames, and
    a massless tool link ``tip`` at the end."""
    rng = np.random.default_rng(seed)
    links, joints = ['<link name="base"/>'], []
    parent = "base"
    kinds = rng.choice(["revolute", "continuous", "prismatic"], int(rng.integers(3, 7)), p=[0.5, 0.2, 0.3])
    for k, kind in enumerate(kinds):
        if rng.uniform() < 0.4:  # a fixed joint and a massive link before this one
            name = f"fixed_link{k}"
            links.append(f'<link name="{name}">{_random_inertial(rng)}</link>')
            joints.append(f'<joint name="fix{k}" type="fixed"><parent link="{parent}"/><child link="{name}"/>'
                          f'{_origin(_random_pose(rng))}</joint>')
            parent = name
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        lim = "" if kind == "continuous" else (_limit(-0.5, 0.5) if kind == "prismatic" else _limit(-2.5, 2.5))
        if kind == "continuous":
            lim = '<limit effort="1000" velocity="100"/>'
        links.append(f'<link name="l{k}">{_random_inertial(rng)}</link>')
        joints.append(f'<joint name="j{k}" type="{kind}"><parent link="{parent}"/><child link="l{k}"/>'
                      f'{_origin(_random_pose(rng))}<axis xyz="{axis[0]:.17g} {axis[1]:.17g} {axis[2]:.17g}"/>{lim}</joint>')
        parent = f"l{k}"
    links.append('<link name="tip"/>')
    joints.append(f'<joint name="tip_joint" type="fixed"><parent link="{parent}"/><child link="tip"/>'
                  f'{_origin(_random_pose(rng))}</joint>')
    return f'<robot name="random{seed}">{"".join(links)}{"".join(joints)}</robot>'


def _random_pose(rng) -> np.ndarray:
    return _T(_random_rotation(rng), rng.uniform(-0.4, 0.4, 3))


def _random_inertial(rng) -> str:
    a, b = rng.uniform(0.01, 0.2, 2)
    p = np.array([a, b, rng.uniform(abs(a - b) + 0.005, a + b - 0.005)])
    Q = _random_rotation(rng)
    return _inertial(float(rng.uniform(0.5, 5.0)), rng.uniform(-0.2, 0.2, 3), Q @ np.diag(p) @ Q.T, _random_rotation(rng))


def outside_urdf_files() -> list:
    """Every example-robot-data and pybullet_data URDF with a movable joint (revolute,
    continuous or prismatic in its text; a cheap filter, no parse), sorted: the models
    the whole-robot tests run over (a file cbkit or Pinocchio refuses is skipped there
    with the refusal as the reason)."""
    import importlib.util
    import re
    from pathlib import Path

    from cbkit.converters.example_robots import example_robot_urdf

    folders = [example_robot_urdf("ur_description/urdf/ur5_robot.urdf").parents[2]]
    spec = importlib.util.find_spec("pybullet_data")
    if spec is not None and spec.origin:
        folders.append(Path(spec.origin).parent)
    movable = re.compile(rb'type\s*=\s*["\'](revolute|continuous|prismatic)["\']')
    return [p for folder in folders for p in sorted(folder.rglob("*.urdf")) if movable.search(p.read_bytes())]
