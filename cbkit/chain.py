"""The constant part of a robot's chain, packed once per robot for the compiled kernels.

Everything about a link that does not change while the robot moves lives here, in named
arrays that are views into two contiguous buffers (``ints`` and ``floats``), so that a
kernel call passes two arrays, not a dozen. :data:`FLOAT_FIELDS` is the one statement of
the float buffer's layout: :func:`chain_arrays` packs by it and ``cbkit._kernels`` unpacks
by it (the tests hold the kernels' unpacking equal to these named views).

Each C-B factor's constant part comes from :func:`cbkit.notation.after_motion` and
:func:`cbkit.notation.shape_matrix`; only the joint's own motion (``Rz(theta)``,
``Tz(h)``, the S joint's ``Ry(phi)``) is left for the kernels to form.

This module is the backend layer's: the model knows nothing of it.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from .notation import com_in_body
from .model import JointType, Robot
from .notation import after_motion, shape_matrix

__all__ = ["Chain", "chain_arrays", "JOINT_CODES", "FLOAT_FIELDS", "WORK_PER_FRAME"]

#: The kernels' integer code of each joint type.
JOINT_CODES = {JointType.R: 0, JointType.P: 1, JointType.S: 2, JointType.F: 3}

#: The float buffer, in order: field name, shape per link, meaning. ``cbkit._kernels``
#: unpacks in this order.
FLOAT_FIELDS: tuple[tuple[str, tuple[int, ...], str], ...] = (
    ("tip_rotation", (3, 3), "rotation of after_motion(joint): body frame -> frame i+1"),
    ("tip_offset", (3,), "translation of after_motion(joint), body frame [m]"),
    ("slide_rotation", (3, 3), "a P joint's constant Rz(theta): frame i -> body frame"),
    ("s_length", (), "an S joint's a, from J_i to J_{i+1} along the body z axis [m]"),
    ("com", (3,), "centre of mass in the body frame [m]"),
    ("mass", (), "link mass [kg]"),
    ("inertia", (3, 3), "inertia tensor about the centre of mass, body frame [kg m^2]"),
)

#: Floats of scratch per frame that the single-state kernels use (``Chain.work``).
WORK_PER_FRAME = 51


@dataclass(frozen=True, eq=False)
class Chain:
    """A robot's constant link data, as the kernels read it.

    Attributes
    ----------
    n, dof : int
        Joints and joint variables.
    ints : ndarray, shape (2 n,), int64
        Joint type codes (:data:`JOINT_CODES`), then each joint's first index in ``q``.
    floats : ndarray, float64
        The fields of :data:`FLOAT_FIELDS`, each ``(n,) + shape`` in C order, one after
        another.
    work : ndarray, float64
        Scratch for the single-state kernels (their only memory besides the result; they
        hold the GIL, so one buffer per robot is safe).
    """

    n: int
    dof: int
    ints: np.ndarray
    floats: np.ndarray
    work: np.ndarray

    def field(self, name: str) -> np.ndarray:
        """One float field as a read-only view, shape ``(n,) + shape`` (see
        :data:`FLOAT_FIELDS` for the frame and unit)."""
        start = 0
        for key, shape, _ in FLOAT_FIELDS:
            size = self.n * int(np.prod(shape, dtype=int))
            if key == name:
                return self.floats[start:start + size].reshape((self.n,) + shape)
            start += size
        raise KeyError(name)

    @property
    def joint_codes(self) -> np.ndarray:
        """Joint type codes, shape (n,) (:data:`JOINT_CODES`)."""
        return self.ints[:self.n]

    @property
    def offsets(self) -> np.ndarray:
        """Each joint's first index in ``q``, shape (n,)."""
        return self.ints[self.n:]


def _build(robot: Robot) -> Chain:
    n = robot.n
    values = {
        "tip_rotation": np.array([after_motion(j)[:3, :3] for j in robot.joints]),
        "tip_offset": np.array([after_motion(j)[:3, 3] for j in robot.joints]),
        "slide_rotation": np.array([shape_matrix(j.theta, 0.0, 0.0, 0.0, 0.0)[:3, :3] for j in robot.joints]),
        "s_length": np.array([j.a for j in robot.joints], dtype=float),
        "com": com_in_body(robot),
        "mass": np.array([link.mass for link in robot.links], dtype=float),
        "inertia": np.array([link.inertia_matrix for link in robot.links]).reshape(n, 3, 3),
    }
    floats = np.concatenate([values[name].reshape(-1) for name, _, _ in FLOAT_FIELDS])
    ints = np.array([JOINT_CODES[j.type] for j in robot.joints] + list(robot.offsets), dtype=np.int64)
    for a in (ints, floats):
        a.setflags(write=False)
    return Chain(n=n, dof=robot.dof, ints=ints, floats=floats, work=np.empty(WORK_PER_FRAME * (n + 1)))


_CACHE: dict[int, tuple[weakref.ref, Chain]] = {}


def chain_arrays(robot: Robot) -> Chain:
    """The robot's :class:`Chain`, built on first use and kept while the robot lives."""
    hit = _CACHE.get(id(robot))
    if hit is not None and hit[0]() is robot:
        return hit[1]
    chain = _build(robot)
    key = id(robot)
    _CACHE[key] = (weakref.ref(robot, lambda _, key=key: _CACHE.pop(key, None)), chain)
    return chain
