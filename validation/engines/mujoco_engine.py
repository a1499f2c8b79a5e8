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
inertia of moving bodies must be larger than mjMINVAL"), and an inertia whose smallest
principal moment is not above it ("inertia must have positive eigenvalues"). The adapter
repairs only the links MuJoCo names in those errors, one at a time, and by the least it
accepts: :data:`MUJOCO_MINIMAL` kg (when massless) and an isotropic :data:`MUJOCO_MINIMAL`
kg m^2 added, ten times more while MuJoCo still refuses that link (a fixed point mass such as SO-101's ``gripper_frame_link`` needs nothing).
Every repaired link is listed in ``describe()`` and in :attr:`MujocoEngine.repaired`,
which the diagnosis counts as a cause of what it moves. MuJoCo also refuses an inertia
that violates the triangle inequality; the adapter then loads it with
``balanceinertia="true"``, which changes that inertia (also reported).

Floating, the adapter adds a link named ``world`` and a URDF joint of type
``floating`` from it to the root: MuJoCo's URDF parser makes the first its world body
and the second a free joint on the root body, whose layout is its own (qpos
``x, y, z, qw, qx, qy, qz``; qvel linear velocity in the world frame, angular in the
body's), mapped by :class:`~cbkit.validation.engines.layouts.BaseMap`.
An MJCF (:class:`~.mjcf_model.MjcfModel`) is compiled from its file as it stands
(``MjModel.from_xml_path``: the compiler cbkit's MJCF reader uses, so this engine is no
independent reader of MJCF), then normalised as above, its actuators off too
(``mjDSBL_ACTUATION``) and gravity compensation zeroed; where ``dof_armature`` was not
zero, ``mj_setConst`` recomputes what the compiler derived from it.
MuJoCo writes ``MUJOCO_LOG.TXT`` into the working folder when it reports an error; the
adapter points its error and warning handlers at Python while it compiles, so nothing
is written there.
"""

from __future__ import annotations

from contextlib import contextmanager

import mujoco
import numpy as np
from lxml import etree

import re

from . import Engine
from .mjcf_model import is_mjcf_model
from .layouts import BaseMap, base_positions
from cbkit.errors import EngineError

__all__ = ["MujocoEngine", "ENGINE"]

#: the mass [kg] and isotropic inertia [kg m^2] given to a link MuJoCo refuses as it
#: stands: the smallest power of ten MuJoCo 3 accepts (its mjMINVAL is 1e-15, and an
#: inertia of 2e-15 is refused as "inertia must have positive eigenvalues"; measured)
MUJOCO_MINIMAL = 1e-14

#: a link still refused is given ten times more, up to this [kg m^2] (balanceinertia can
#: leave a rank-one inertia with 1e-14 short of positive: ANYmal C's hatch needs 1e-13)
MUJOCO_MINIMAL_LIMIT = 1e-9

_COMPILER = dict(fusestatic="false", inertiafromgeom="false", balanceinertia="false", discardvisual="true")


@contextmanager
def _collected_warnings(into: list):
    """MuJoCo's warnings appended to ``into`` instead of printed and written to
    ``MUJOCO_LOG.TXT`` in the working folder (its default handler does both)."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda message: into.append(" ".join(str(message).split())))
    try:
        yield into
    finally:
        mujoco.set_mju_user_warning(previous)


def _compile(text: str) -> tuple[mujoco.MjModel, list[str]]:
    """Compile, collecting MuJoCo's warnings for describe()."""
    warnings: list[str] = []
    with _collected_warnings(warnings):
        return mujoco.MjModel.from_xml_string(text), warnings


_FREE = "cbkit_floating_base"


def _floating_text(text: str, root_link: str) -> str:
    """The URDF with a link ``world`` and a ``floating`` joint from it to the root."""
    root = etree.fromstring(text.encode())
    etree.SubElement(root, "link", name="world")
    joint = etree.SubElement(root, "joint", name=_FREE, type="floating")
    etree.SubElement(joint, "parent", link="world")
    etree.SubElement(joint, "child", link=root_link)
    return etree.tostring(root, encoding="unicode")


def _mujoco_text(text: str, weightless: dict, compiler: dict) -> str:
    """The URDF with MuJoCo's compiler settings, and for each link of ``weightless``
    (name to amount) that much mass [kg] (when it has none) and isotropic inertia
    [kg m^2] added."""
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
        amount = weightless[link.get("name")]
        if float(mass.get("value", 0.0)) <= 0.0:
            mass.set("value", repr(amount))
        inertia = inertial.find("inertia")
        if inertia is None:
            inertia = etree.SubElement(inertial, "inertia", ixy="0", ixz="0", iyz="0")
        for key in ("ixx", "iyy", "izz"):
            inertia.set(key, repr(float(inertia.get(key, 0.0)) + amount))
    return etree.tostring(root, encoding="unicode")


class MujocoEngine(Engine):
    name = "mujoco"

    def _load_mjcf(self):
        """The file compiled by MuJoCo itself (``MjModel.from_xml_path``: the compiler cbkit
        reads it with, so not an independent reading); returns the model."""
        warnings: list[str] = []
        with _collected_warnings(warnings):
            m = mujoco.MjModel.from_xml_path(str(self.model.path))
        self.repaired = {}
        self.settings.append("read by MuJoCo's compiler (MjModel.from_xml_path), the reader cbkit's MJCF import uses: "
                             "agreement with cbkit checks the computation, not the reading")
        self.settings += [f"MuJoCo warned: {w}" for w in warnings]
        if self.as_loaded:
            self.settings.append("as loaded: the file's own compiler settings, armature, damping, limits and actuators")
        return m

    def _load(self) -> list[str]:
        if is_mjcf_model(self.model):
            return self._finish(self._load_mjcf())
        text = self.model.text
        if self.floating:
            if self.model.root == "world":
                raise EngineError(f"mujoco: {self.model.label}: the root link is named 'world', which MuJoCo's URDF parser "
                                  "makes its (fixed) world body; it cannot float")
            text = _floating_text(text, self.model.root)
        compiler = dict(discardvisual="true") if self.as_loaded else dict(_COMPILER)
        weightless: dict[str, float] = {}
        for _ in range(6 * len(self.model.links) + 2):  # each retry repairs one link more, or more, or balances
            try:
                m, warnings = _compile(_mujoco_text(text, weightless, compiler))
                break
            except ValueError as exc:
                message = " ".join(str(exc).split())
                named = re.search(r"Element name '([^']*)'", message)
                link = named.group(1) if named else None
                if ("mjMINVAL" in message or "positive eigenvalues" in message) and link in self.model.links and \
                        weightless.get(link, 0.0) < MUJOCO_MINIMAL_LIMIT:
                    weightless[link] = 10 * weightless[link] if link in weightless else MUJOCO_MINIMAL
                elif "balanceinertia" in message and compiler.get("balanceinertia", "false") == "false":
                    compiler["balanceinertia"] = "true"
                    self.settings.append(f"an inertia violates the triangle inequality, which MuJoCo refuses ({message}): "
                                         "loaded with balanceinertia=true, which changes it")
                else:
                    raise
        else:
            raise EngineError(f"mujoco: {self.model.label}: still refused after repairing {', '.join(weightless)}")
        #: the links MuJoCo refused and what each was given (kg m^2, and kg if massless), in the order it named them
        self.repaired = dict(weightless)
        self.settings += [f"MuJoCo warned: {w}" for w in warnings]
        if self.as_loaded:
            self.settings.append("as loaded: MuJoCo's URDF defaults (fusestatic: fixed links fused into their parents, their "
                                 "frames composed here from the fixed joints; inertiafromgeom=auto; limit, friction-loss and "
                                 "damping forces on)")
        else:
            self.settings.append("compiler: " + ", ".join(f"{k}={v}" for k, v in compiler.items()))
        if weightless:
            self.settings.append("links MuJoCo refused (moving without mass or rotational inertia, or an inertia without "
                                 "positive eigenvalues) given the least isotropic inertia it accepts (and as much mass if "
                                 "massless): " + ", ".join(f"{k} {v:g} kg m^2" for k, v in weightless.items()))
        return self._finish(m)

    def _finish(self, m) -> list[str]:
        """Gravity, the normalisation, and the joints of the compiled model ``m``."""
        mjcf = is_mjcf_model(self.model)
        if not mjcf and not self.floating and mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, self.model.root) < 0:
            self.settings.append(f"fused_root: the static root {self.model.root!r} fused into the world body "
                                 "(fusestatic); its frame, and those of the links fixed to it, are the world's")
        m.opt.gravity[:] = (0.0, 0.0, -self.gravity_magnitude)
        if self.as_loaded:
            m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)  # no geometry is compared
        elif not self.keep:
            bits = mujoco.mjtDisableBit
            m.opt.disableflags |= int(bits.mjDSBL_CONSTRAINT) | int(bits.mjDSBL_SPRING) | int(bits.mjDSBL_DAMPER)
            armed = bool(np.any(m.dof_armature))
            m.dof_armature[:] = 0.0
            self.settings.append("constraints off (limits, contacts, equality/mimic, friction loss); "
                                 "springs and dampers off; armature zeroed" + (" (and the constants derived from it "
                                                                              "recomputed: mj_setConst)" if armed else ""))
            if mjcf:
                m.opt.disableflags |= int(bits.mjDSBL_ACTUATION)
                self.settings.append("actuators off (a position servo pushes at ctrl = 0); gravity compensation "
                                     "zeroed" if np.any(m.body_gravcomp) else "actuators off (a position servo pushes "
                                     "at ctrl = 0)")
                m.body_gravcomp[:] = 0.0
            if armed:
                mujoco.mj_setConst(m, mujoco.MjData(m))  # the armature is in dof_M0 and the inverse weights
        self.mm, self.md = m, mujoco.MjData(m)
        names, qadr, vadr = [], [], []
        self._free = None
        for k in range(m.njnt):
            if self.floating and int(m.jnt_type[k]) == int(mujoco.mjtJoint.mjJNT_FREE) and (
                    m.joint(k).name == _FREE if not mjcf else m.body(int(m.jnt_bodyid[k])).name == self.model.root):
                self._free = (int(m.jnt_qposadr[k]), int(m.jnt_dofadr[k]))
                continue
            if int(m.jnt_type[k]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                raise EngineError(f"mujoco: {self.model.label}: joint {m.joint(k).name!r} is a free or ball joint")
            names.append(m.joint(k).name or (f"{m.body(int(m.jnt_bodyid[k])).name}.joint"
                                             f"{k - int(m.body_jntadr[m.jnt_bodyid[k]])}" if mjcf else ""))
            qadr.append(m.jnt_qposadr[k])
            vadr.append(m.jnt_dofadr[k])
        if self.floating and self._free is None:
            raise EngineError(f"mujoco: {self.model.label}: MuJoCo's URDF parser made no free joint of the root")
        self._qadr, self._vadr = np.array(qadr, int), np.array(vadr, int)
        if self.floating:  # the free joint's six dofs first, in MuJoCo's layout
            self._vsel = np.concatenate([self._free[1] + np.arange(6), self._vadr])
        else:
            self._vsel = self._vadr
        self._map = None
        self._bodies: dict[str, int] = {}
        self._M = np.zeros((m.nv, m.nv))
        return names

    def version(self) -> str:
        return mujoco.__version__

    #: warnings MuJoCo raised while computing (e.g. "Nan, Inf or huge value in QACC"), in order
    runtime_warnings: list

    def _guard(self):
        if not hasattr(self, "runtime_warnings"):
            self.runtime_warnings = []
        return _collected_warnings(self.runtime_warnings)

    def _set(self, x, v) -> None:
        d = self.md
        d.qvel[:] = 0.0
        if self.floating:
            self._map = BaseMap("mujoco", x[:7], v[:6])
            a = self._free[0]
            d.qpos[a:a + 7] = base_positions("mujoco", x[:7])
            x, v = x[7:], self._map.velocity(v)
        d.qpos[self._qadr] = x
        d.qvel[self._vsel] = v
        d.qacc[:] = 0.0
        mujoco.mj_forward(self.mm, d)

    def _locate(self, link: str) -> tuple[int, np.ndarray | None]:
        """The body that carries ``link`` and the link's fixed offset on it (None: the
        link is that body). A link MuJoCo fused into its parent (``fusestatic``, as
        loaded) is found through its fixed joints."""
        if link not in self._bodies:
            bid = mujoco.mj_name2id(self.mm, mujoco.mjtObj.mjOBJ_BODY, link)
            if bid < 0 and is_mjcf_model(self.model) and self.model.body_id(link) is not None:
                bid = self.model.body_id(link)  # a body the file leaves unnamed: by its index
            offset = None
            if bid < 0:
                parent_of = {j.child: j for j in self.model.joints.values()}
                at, offset = link, np.eye(4)
                while bid < 0 and at in parent_of and parent_of[at].type == "fixed":
                    offset = parent_of[at].origin @ offset
                    at = parent_of[at].parent
                    bid = mujoco.mj_name2id(self.mm, mujoco.mjtObj.mjOBJ_BODY, at)
                if bid < 0 and at == self.model.root and not self.floating:
                    bid = 0  # the static root fused into the world body (fusestatic, as loaded): the world's frame
                if bid < 0:
                    raise EngineError(f"mujoco: {self.model.label}: no body {link!r}")
            self._bodies[link] = (bid, offset)
        return self._bodies[link]

    def _frame(self, link: str) -> np.ndarray:
        b, offset = self._locate(link)
        T = np.eye(4)
        T[:3, :3] = self.md.xmat[b].reshape(3, 3)
        T[:3, 3] = self.md.xpos[b]
        return T if offset is None else T @ offset

    def _inverse_dynamics(self, a) -> np.ndarray:
        self.md.qacc[self._vsel] = a if self._map is None else self._map.acceleration(a)
        mujoco.mj_inverse(self.mm, self.md)
        tau = self.md.qfrc_inverse[self._vsel].copy()
        return tau if self._map is None else self._map.force(tau)

    def _engine_M(self) -> np.ndarray:
        mujoco.mj_fullM(self.mm, self.md, self._M)  # MuJoCo 4: (model, data, dst)
        return self._M[np.ix_(self._vsel, self._vsel)].copy()

    def _mass_matrix(self) -> np.ndarray:
        M = self._engine_M()
        return M if self._map is None else self._map.matrix(M)

    def _bias(self) -> np.ndarray:
        b = self.md.qfrc_bias[self._vsel].copy()
        return b if self._map is None else self._map.bias(b, self._engine_M())

    def _gravity(self) -> np.ndarray:
        return self._bias()  # set with zero rates

    def _point_jacobian(self, fn, link: str) -> np.ndarray:
        b, _ = self._locate(link)
        jp, jr = np.zeros((3, self.mm.nv)), np.zeros((3, self.mm.nv))
        fn(self.mm, self.md, jp, jr, self._frame(link)[:3, 3].copy(), b)
        return np.concatenate([jp, jr])[:, self._vsel]

    def _jacobian(self, link: str) -> np.ndarray:
        J = self._point_jacobian(mujoco.mj_jac, link)
        return J if self._map is None else self._map.jacobian(J)

    def _jacobian_dot_qd(self, link: str) -> np.ndarray:
        out = self._point_jacobian(mujoco.mj_jacDot, link) @ self.md.qvel[self._vsel]
        if self._map is not None:  # at a = 0 the free joint's acceleration is the map's offset
            out = out + self._point_jacobian(mujoco.mj_jac, link)[:, :6] @ self._map.o
        return out

    def _forward_dynamics(self, tau) -> np.ndarray:
        d = self.md
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[self._vsel] = tau if self._map is None else self._map.force_to_engine(tau)
        mujoco.mj_forward(self.mm, d)
        qacc = d.qacc[self._vsel].copy()
        d.qfrc_applied[:] = 0.0
        return qacc if self._map is None else self._map.acceleration_back(qacc)


ENGINE = MujocoEngine
