"""The constant part of a robot's chain, packed once per robot for the compiled kernels.

Everything about a link that does not change while the robot moves lives here, in named
fields that are slices of two contiguous buffers (``ints`` and ``links``), so that a
kernel call passes two arrays, not a dozen. This module is the one statement of the
layout: the row constants (``KR`` ... ``SCALARS``, :data:`LINK_ROWS`, :data:`WORK_ROWS`)
and joint codes (``R_`` ... ``X_``, :data:`JOINT_CODES`) below, and :data:`FIELDS`, the
named views built from them; :func:`chain_arrays` packs by them and ``cbkit._kernels``
indexes by the same names (:data:`LAYOUT_CONSTANTS`; the tests hold the kernels' values
equal to these, name by name).

Each C-B factor's constant part comes from :func:`cbkit.notation.after_motion` and
:func:`cbkit.notation.shape_matrix`; only the joint's own motion (``Rz(theta)``,
``Tz(h)``, the S joint's ``Ry(phi)``) is left for the kernels to form.

This module is the backend layer's: the model knows nothing of it.
"""

from __future__ import annotations

import dataclasses
import functools
import weakref
from dataclasses import dataclass

import numpy as np

from .notation import com_in_body
from .model import JointType, Robot
from .notation import after_motion, shape_matrix

__all__ = ["Chain", "chain_arrays", "dynamics_chain", "near_origin", "per_robot", "placement_links", "placement_statics",
           "workspace", "JOINT_CODES", "FIELDS", "LINK_ROWS", "WORK_ROWS", "LAYOUT_CONSTANTS"]

# The kernels' integer code of each joint type (R, P, S, F, X, U).
R_, P_, S_, F_, X_, U_ = 0, 1, 2, 3, 4, 5
#: The kernels' integer code of each joint type.
JOINT_CODES = {JointType.R: R_, JointType.P: P_, JointType.S: S_, JointType.F: F_, JointType.X: X_, JointType.U: U_}

# The first row of each field in a link's block of rows of 3 floats: after_motion's
# rotation (3 rows) and translation, a P joint's Rz(theta) (3 rows), centre of mass,
# inertia tensor (3 rows), then (S joint's a, mass, U joint's h).
KR, KT, RZ0, COM, IB, SCALARS = 0, 3, 4, 7, 8, 11
#: Rows of 3 floats a link.
LINK_ROWS = SCALARS + 1

#: The link buffer's layout: field -> (index into a link's (LINK_ROWS, 3) block, meaning).
#: Every field is a slice of the block, never a reshape, and the kernels index the same
#: rows by the constants above.
FIELDS: dict[str, tuple[tuple, str]] = {
    "tip_rotation": ((slice(KR, KR + 3),), "rotation of after_motion(joint): body frame -> frame i+1"),
    "tip_offset": ((KT,), "translation of after_motion(joint), body frame [m]"),
    "slide_rotation": ((slice(RZ0, RZ0 + 3),), "a P joint's constant Rz(theta): frame i -> body frame"),
    "com": ((COM,), "centre of mass in the body frame [m]"),
    "inertia": ((slice(IB, IB + 3),), "inertia tensor about the centre of mass, body frame [kg m^2]"),
    "s_length": ((SCALARS, 0), "an S joint's a, from J_i to J_{i+1} along the body z axis [m]"),
    "mass": ((SCALARS, 1), "link mass [kg]"),
    "u_height": ((SCALARS, 2), "a U joint's h, from J_i to the cross (the body origin) along z_i [m]"),
}

#: Rows of 3 floats a frame of scratch for the single-state kernels (:func:`workspace`; the
#: kernels lay out a frame's rows themselves, the last of them WORK_ROWS - 1).
WORK_ROWS = 20

#: The names under which ``cbkit._kernels`` must hold these same values. numba caches the
#: compiled kernels by ``_kernels.py``'s own time stamp, so after a change here touch
#: that file (or clear its ``__pycache__``) for the kernels to recompile.
LAYOUT_CONSTANTS = ("R_", "P_", "S_", "F_", "X_", "U_", "KR", "KT", "RZ0", "COM", "IB", "SCALARS", "WORK_ROWS")


@dataclass(frozen=True, eq=False)
class Chain:
    """A robot's constant link data, as the kernels read it.

    Attributes
    ----------
    n, dof, nv : int
        Joints, tree coordinates (every joint's variables, mimic joints' too: the kernels
        compute on the uncoupled tree) and their velocities (one less with a free joint).
    ints : ndarray, shape (4 n,), int64
        Joint type codes (:data:`JOINT_CODES`), then each joint's first index in the tree
        coordinates, each joint's parent link (-1: the base; ``Robot.parents``), and each
        joint's first index in the velocities (``Robot.velocity_offsets``).
    links : ndarray, shape (n, 12, 3), float64
        Each link's constant data, the fields of :data:`FIELDS` (read-only).

    A Chain holds nothing that changes: the single-state kernels' scratch is the caller's
    (:func:`workspace`), and the batched kernels make their own, one per thread.
    """

    n: int
    dof: int
    nv: int
    ints: np.ndarray
    links: np.ndarray

    def field(self, name: str) -> np.ndarray:
        """One field of every link as a read-only view, shape (n,) + its shape (see
        :data:`FIELDS` for the frame and unit)."""
        return self.links[(slice(None),) + FIELDS[name][0]]

    @property
    def joint_codes(self) -> np.ndarray:
        """Joint type codes, shape (n,) (:data:`JOINT_CODES`)."""
        return self.ints[:self.n]

    @functools.cached_property
    def joint_frames(self) -> bool:
        """Whether every joint is R, P or F (a fixed root, no S joint): the kernels' forward
        dynamics then runs in the bodies' own frames (``cbkit._kernels._aba_local_range``).
        Worked out once per chain."""
        return bool(np.isin(self.joint_codes, (R_, P_, F_)).all())

    @functools.cached_property
    def body_frame_tau(self) -> bool:
        """Whether tau alone runs in the bodies' own frames (``cbkit._kernels._rnea_local_range``):
        every joint R, P or F, on a fixed or a free root (no S or U joint). Worked out once per chain."""
        return bool(np.isin(self.joint_codes, (R_, P_, F_, X_)).all())

    @property
    def offsets(self) -> np.ndarray:
        """Each joint's first index in ``q``, shape (n,)."""
        return self.ints[self.n:2 * self.n]

    @property
    def parents(self) -> np.ndarray:
        """Each joint's parent link, -1 for the base, shape (n,)."""
        return self.ints[2 * self.n:3 * self.n]

    @property
    def velocity_offsets(self) -> np.ndarray:
        """Each joint's first index in qd, qdd and tau, shape (n,)."""
        return self.ints[3 * self.n:]


def _build(robot: Robot) -> Chain:
    n = robot.n
    links = np.zeros((n, LINK_ROWS, 3))
    values = {
        "tip_rotation": [after_motion(j)[:3, :3] for j in robot.joints],
        "tip_offset": [after_motion(j)[:3, 3] for j in robot.joints],
        "slide_rotation": [shape_matrix(j.theta, 0.0, 0.0, 0.0, 0.0)[:3, :3] for j in robot.joints],
        "com": com_in_body(robot),
        "inertia": [link.inertia_matrix for link in robot.links],
        "s_length": [j.a for j in robot.joints],
        "mass": [link.mass for link in robot.links],
        "u_height": [j.h if j.type is JointType.U else 0.0 for j in robot.joints],
    }
    for name, (index, _) in FIELDS.items():
        links[(slice(None),) + index] = np.asarray(values[name], dtype=float)
    ints = np.array([JOINT_CODES[j.type] for j in robot.joints] + list(robot.offsets) + list(robot.parents)
                    + list(robot.velocity_offsets), dtype=np.int64)
    for a in (ints, links):
        a.setflags(write=False)
    return Chain(n=n, dof=robot.nx, nv=sum(j.type.nvel for j in robot.joints), ints=ints, links=links)


def workspace(chain: Chain) -> np.ndarray:
    """A new scratch buffer for the single-state kernels (``cbkit._kernels.rnea_one``,
    ``rnea_tau_one``), shape (n + 1, WORK_ROWS, 3): what Pinocchio calls the model's
    ``Data``. The caller owns it; two threads that run those kernels at once need one each
    (the kernels hold the GIL, so one buffer per robot serves a single Python thread, as
    :mod:`cbkit.dynamics` keeps it)."""
    return np.empty((chain.n + 1, WORK_ROWS, 3))


def _kept(cache: dict, robot: Robot, build):
    """``build(robot)``, made on first use and kept in ``cache`` while the robot lives: the
    one rule for what is derived per robot (:func:`per_robot` keeps it in one store; a hot
    path that looks its entry up itself passes its own dict)."""
    hit = cache.get(id(robot))
    if hit is not None and hit[0]() is robot:
        return hit[1]
    value = build(robot)
    key = id(robot)
    cache[key] = (weakref.ref(robot, lambda _, key=key, cache=cache: cache.pop(key, None)), value)
    return value


_DERIVED: dict = {}  # build -> {id(robot): (weakref, value)}: everything derived per robot, by what derives it


def per_robot(robot: Robot, build):
    """``build(robot)``, made on first use and kept while the robot lives (one store for
    every such value, keyed by ``build``)."""
    return _kept(_DERIVED.setdefault(build, {}), robot, build)


def chain_arrays(robot: Robot) -> Chain:
    """The robot's :class:`Chain`, built on first use and kept while the robot lives."""
    return per_robot(robot, _build)



def near_origin(robot: Robot) -> Robot:
    """The robot the dynamics are computed on: its fixed placement on the base without its
    translation.

    The fixed links that hang from the base through fixed links only (a URDF's mounting
    joints, a C-B table's leading F links) place the moving robot; their translation
    moves every link below them by a constant, which changes no joint force, no moment
    about a moving joint's centre, no tau, no M and no forward dynamics (gravity is
    uniform; an external wrench is given about a frame's origin); the moments on the
    placement links themselves, about their own joint centres, which do not move with the
    rest, :func:`cbkit.dynamics.inverse_dynamics` puts back (:func:`placement_statics`).
    With it, a robot mounted 100 km from the base origin would compute with coordinates
    of 1e5 m and lose ten digits of M to rounding; without it every coordinate is the
    robot's own size (tests: results at 1 m, 1 km and 100 km equal to 1e-12). Their
    rotation stays (it turns gravity). A floating root is put at the origin by the kernels
    themselves, and the kinematics (FK, Jacobians, energies, centres of mass) use the
    robot as placed.

    Returns ``robot`` itself when nothing is to be removed; kept while the robot lives.
    """
    return per_robot(robot, _placement)[0]


def placement_statics(robot: Robot) -> tuple | None:
    """What the moments on the placement links need, children before parents: ``(i,
    c_i - J_i, T_i - J_i, children of i)`` with J_i link i's joint centre, c_i its centre
    of mass and T_i its tip (every child's joint centre), base frame, as placed [m];
    None when :func:`near_origin` is the robot itself."""
    return per_robot(robot, _placement)[1]


def _placement(robot: Robot) -> tuple[Robot, tuple | None]:
    """:func:`near_origin`'s twin and :func:`placement_statics`' table, from the placement
    links' shape matrices (fixed links: their frames do not depend on q)."""
    placement = placement_links(robot)
    moved = [i for i in placement if robot.joints[i].h or robot.joints[i].r]
    if not moved:
        return robot, None
    joints = list(robot.joints)
    for i in moved:
        joints[i] = dataclasses.replace(joints[i], h=0.0, r=0.0)
    com = com_in_body(robot)
    frame, tip, rows = {}, {}, []
    for i in placement:  # parents first
        p = robot.parents[i]
        frame[i] = tip[p] if p >= 0 else np.eye(4)
        tip[i] = frame[i] @ after_motion(robot.joints[i])
        J = frame[i][:3, 3]
        rows.append((i, frame[i][:3, :3] @ com[i], tip[i][:3, 3] - J, robot.children[i]))
    return dataclasses.replace(robot, joints=tuple(joints)), tuple(reversed(rows))


def placement_links(robot: Robot) -> tuple[int, ...]:
    """The fixed links that hang from a fixed base through fixed links only (0-based): the
    robot's placement on its base, which :func:`near_origin` moves to the origin."""
    placement: list[int] = []
    if not robot.floating:
        for i, (joint, parent) in enumerate(zip(robot.joints, robot.parents)):
            if joint.type is JointType.F and (parent < 0 or parent in placement):
                placement.append(i)
    return tuple(placement)


def dynamics_chain(robot: Robot) -> Chain:
    """The packed chain the dynamics kernels run on: :func:`chain_arrays` of :func:`near_origin`."""
    return chain_arrays(near_origin(robot))
