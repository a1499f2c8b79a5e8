"""MuJoCo as a reference engine.

MuJoCo reads URDF through its own compiler, whose defaults differ from URDF's meaning
in ways that change every dynamic quantity; the adapter inserts a ``<mujoco>``
element with ``<compiler fusestatic="false" inertiafromgeom="false"
balanceinertia="false" discardvisual="true"/>`` (keep fixed links as bodies, take mass
only from ``<inertial>``, never alter an inertia) and then, on the compiled model:
gravity set; constraints off (joint limits, contacts, equality constraints such as the
mimic coupling, friction loss) and springs and dampers off through
``opt.disableflags``, and ``dof_armature`` zeroed, unless the user keeps the joint
dynamics. ``mj_inverse`` gives tau, ``mj_fullM`` the mass matrix, ``qfrc_bias`` C qd + g,
``mj_jac``/``mj_jacDot`` the Jacobians, and ``mj_forward`` with ``qfrc_applied`` the
forward dynamics.

MuJoCo refuses a body that has a joint and no mass or no rotational inertia ("mass and
inertia of moving bodies must be larger than mjMINVAL"): such links get
:data:`cbkit.converters.urdf.MINIMAL_MASS` (when massless) and an isotropic
:data:`~cbkit.converters.urdf.MINIMAL_INERTIA` added here. MuJoCo also refuses an inertia
that violates the triangle inequality; the adapter then loads it with
``balanceinertia="true"``, which changes that inertia. Both are reported in
``describe()``.
"""

from __future__ import annotations

import mujoco
import numpy as np
from lxml import etree

from cbkit.converters.urdf import MINIMAL_INERTIA, MINIMAL_MASS

from . import Engine
from cbkit.errors import EngineError

__all__ = ["MujocoEngine", "ENGINE"]

_COMPILER = dict(fusestatic="false", inertiafromgeom="false", balanceinertia="false", discardvisual="true")


def _compile(text: str) -> tuple[mujoco.MjModel, list[str]]:
    """Compile, collecting MuJoCo's warnings (it would print them) for describe()."""
    warnings: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda message: warnings.append(" ".join(str(message).split())))
    try:
        return mujoco.MjModel.from_xml_string(text), warnings
    finally:
        mujoco.set_mju_user_warning(previous)


def _mujoco_text(text: str, weightless: tuple[str, ...], compiler: dict) -> str:
    """The URDF with MuJoCo's compiler settings, and :data:`MINIMAL_MASS` (when it has
    none) and :data:`MINIMAL_INERTIA` added to each link of ``weightless``."""
    root = etree.fromstring(text.encode())
    ext = etree.Element("mujoco")
    etree.SubElement(ext, "compiler", **compiler)
    root.insert(0, ext)
    for link in root.iter("link"):
        if link.get("name") not in weightless:
            continue
        inertial = link.find("inertial")
        if inertial is None:
            inertial = etree.SubElement(link, "inertial")
        mass = inertial.find("mass")
        if mass is None:
            mass = etree.SubElement(inertial, "mass", value="0")
        if float(mass.get("value", 0.0)) <= 0.0:
            mass.set("value", repr(MINIMAL_MASS))
        inertia = inertial.find("inertia")
        if inertia is None:
            inertia = etree.SubElement(inertial, "inertia", ixy="0", ixz="0", iyz="0")
        for key in ("ixx", "iyy", "izz"):
            inertia.set(key, repr(float(inertia.get(key, 0.0)) + MINIMAL_INERTIA))
    return etree.tostring(root, encoding="unicode")


class MujocoEngine(Engine):
    name = "mujoco"

    def _load(self) -> list[str]:
        weightless = self.model.weightless_moving_links()
        compiler = dict(_COMPILER)
        try:
            m, warnings = _compile(_mujoco_text(self.model.text, weightless, compiler))
        except ValueError as exc:
            if "balanceinertia" not in str(exc):
                raise
            compiler["balanceinertia"] = "true"
            m, warnings = _compile(_mujoco_text(self.model.text, weightless, compiler))
            self.settings.append(f"an inertia violates the triangle inequality, which MuJoCo refuses ("
                                 f"{' '.join(str(exc).split())}): loaded with balanceinertia=true, which changes it")
        self.settings += [f"MuJoCo warned: {w}" for w in warnings]
        self.settings.append("compiler: " + ", ".join(f"{k}={v}" for k, v in compiler.items()))
        if weightless:
            self.settings.append(f"moving links without mass or rotational inertia given {MINIMAL_INERTIA:g} kg m^2 "
                                 f"(and {MINIMAL_MASS:g} kg if massless), which MuJoCo requires: {', '.join(weightless)}")
        m.opt.gravity[:] = (0.0, 0.0, -self.gravity_magnitude)
        if not self.keep:
            bits = mujoco.mjtDisableBit
            m.opt.disableflags |= int(bits.mjDSBL_CONSTRAINT) | int(bits.mjDSBL_SPRING) | int(bits.mjDSBL_DAMPER)
            m.dof_armature[:] = 0.0
            self.settings.append("constraints off (limits, contacts, equality/mimic, friction loss); "
                                 "springs and dampers off; armature zeroed")
        self.mm, self.md = m, mujoco.MjData(m)
        names, qadr, vadr = [], [], []
        for k in range(m.njnt):
            if int(m.jnt_type[k]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                raise EngineError(f"mujoco: {self.model.label}: joint {m.joint(k).name!r} is a free or ball joint")
            names.append(m.joint(k).name)
            qadr.append(m.jnt_qposadr[k])
            vadr.append(m.jnt_dofadr[k])
        self._qadr, self._vadr = np.array(qadr, int), np.array(vadr, int)
        self._bodies: dict[str, int] = {}
        self._M = np.zeros((m.nv, m.nv))
        return names

    def version(self) -> str:
        return mujoco.__version__

    def _set(self, x, v) -> None:
        d = self.md
        d.qpos[self._qadr] = x
        d.qvel[:] = 0.0
        d.qvel[self._vadr] = v
        d.qacc[:] = 0.0
        mujoco.mj_forward(self.mm, d)

    def _frame(self, link: str) -> np.ndarray:
        if link not in self._bodies:
            bid = mujoco.mj_name2id(self.mm, mujoco.mjtObj.mjOBJ_BODY, link)
            if bid < 0:
                raise EngineError(f"mujoco: {self.model.label}: no body {link!r}")
            self._bodies[link] = bid
        b = self._bodies[link]
        T = np.eye(4)
        T[:3, :3] = self.md.xmat[b].reshape(3, 3)
        T[:3, 3] = self.md.xpos[b]
        return T

    def _inverse_dynamics(self, a) -> np.ndarray:
        self.md.qacc[self._vadr] = a
        mujoco.mj_inverse(self.mm, self.md)
        return self.md.qfrc_inverse[self._vadr].copy()

    def _mass_matrix(self) -> np.ndarray:
        mujoco.mj_fullM(self.mm, self.md, self._M)  # MuJoCo 4: (model, data, dst)
        return self._M[np.ix_(self._vadr, self._vadr)].copy()

    def _bias(self) -> np.ndarray:
        return self.md.qfrc_bias[self._vadr].copy()

    def _gravity(self) -> np.ndarray:
        return self.md.qfrc_bias[self._vadr].copy()  # set with zero rates

    def _body(self, link: str) -> int:
        self._frame(link)
        return self._bodies[link]

    def _point_jacobian(self, fn, link: str) -> np.ndarray:
        b = self._body(link)
        jp, jr = np.zeros((3, self.mm.nv)), np.zeros((3, self.mm.nv))
        fn(self.mm, self.md, jp, jr, self.md.xpos[b].copy(), b)
        return np.concatenate([jp, jr])[:, self._vadr]

    def _jacobian(self, link: str) -> np.ndarray:
        return self._point_jacobian(mujoco.mj_jac, link)

    def _jacobian_dot_qd(self, link: str) -> np.ndarray:
        return self._point_jacobian(mujoco.mj_jacDot, link) @ self.md.qvel[self._vadr]

    def _forward_dynamics(self, tau) -> np.ndarray:
        d = self.md
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[self._vadr] = tau
        mujoco.mj_forward(self.mm, d)
        qacc = d.qacc[self._vadr].copy()
        d.qfrc_applied[:] = 0.0
        return qacc


ENGINE = MujocoEngine
