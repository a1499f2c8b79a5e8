"""PyBullet (``pybullet``) as a reference engine.

One ``DIRECT`` physics client per adapter (no GUI, no shared server), disconnected when
the adapter is collected. ``loadURDF`` is given the normalised URDF with
``flags=URDF_USE_INERTIA_FROM_FILE`` (by default PyBullet recomputes every link's
inertia tensor from its collision shapes, and from a 0.05 m sphere-like default where a
link has none: 10 % on the UR5's tau and 39 % on its M) and without
``URDF_MERGE_FIXED_LINKS`` (fixed links stay links, so their frames exist);
``useFixedBase=True`` (the root welded to the world). PyBullet also reads a link with
no ``<inertial>`` as 1 kg with unit inertia (its parser's documented default), so the
adapter gives each such link an explicit zero ``<inertial>``, which is what URDF means.
Its reader cuts a line at 8191 characters (a newline wherever the cut falls: a number cut
in two), so the adapter writes the file one element a line (:func:`short_lines`).
Link frames are the centre-of-mass frame ``getLinkState`` returns times its inverse
local inertial frame (its ``worldLinkFramePosition/Orientation`` are rounded to single
precision: 1e-7 on the UR5). Gravity by ``setGravity``; link and joint damping are forces of ``stepSimulation`` only,
which no query here calls (set to zero all the same).

``calculateInverseDynamics`` gives tau, ``calculateMassMatrix`` M, the inverse
dynamics at zero acceleration the bias and at rest g; ``calculateJacobian`` the
Jacobian of the link frame's origin (``localPosition`` zero: measured on the
``rotated_inertial`` probe, the point is taken in the link frame, not about the centre of
mass as PyBullet's guide says). PyBullet
has no call for d/dt(J) qd or for forward dynamics outside ``stepSimulation``: d/dt(J) qd
is differentiated in closed form from PyBullet's own Jacobian columns and link frames
(each joint axis turns with the angular velocity of the link it hangs from), and qdd is ``solve(M, tau - bias)`` from PyBullet's M and bias. Mimic joints are read as
independent joints (PyBullet's multibody ignores ``<mimic>``) and coupled back with G.

Floating base (``useFixedBase=False``), measured on solo12 against Pinocchio: PyBullet's
base is the root's centre-of-mass frame; ``calculateMassMatrix`` orders the base block
(angular, linear) of the centre of mass in that frame; ``calculateInverseDynamics``
takes 7 + n positions, 6 + n rates and accelerations, the base's first as (position,
quaternion x, y, z, w), (w, v) of the centre of mass in its frame and its *classical*
acceleration there, and returns the base's (force, moment about the centre of mass) in
that frame. It reads the quaternion through roll, pitch and yaw but composes them as
Rx Ry Rz (a quaternion's own rotation is Rz Ry Rx), which near a pitch of 90 degrees
loses the orientation: as every base quantity is in the base's own frame and only
gravity sees the orientation, the adapter passes the identity and sets gravity to its
components in the base's centre-of-mass frame before each call (each adapter has its own
physics client).
Jacobians of a free base are built from PyBullet's link frames (exact).
"""

from __future__ import annotations

import os
import sys
import tempfile
import weakref
from contextlib import contextmanager
from importlib import metadata

import numpy as np
from lxml import etree


@contextmanager
def _c_quiet():
    """Both C-level streams to /dev/null meanwhile: PyBullet prints its build banner (on
    stderr from a script, stdout under some loaders) when imported and connected."""
    import ctypes

    libc = ctypes.CDLL(None)
    sys.stdout.flush()
    sys.stderr.flush()
    libc.fflush(None)
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.dup2(null, 2)
    try:
        yield
    finally:
        libc.fflush(None)
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved + [null]:
            os.close(fd)


@contextmanager
def _c_stdout(into: list | None = None):
    """PyBullet's C code prints to the process's standard output (its build banner at
    import, ``b3Warning`` lines while loading): send file descriptor 1 to a temporary
    file meanwhile, and append its non-empty lines to ``into``."""
    import ctypes
    import re

    libc = ctypes.CDLL(None)
    sys.stdout.flush()
    libc.fflush(None)
    saved = os.dup(1)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 1)
        try:
            yield
        finally:
            libc.fflush(None)  # C's stdio buffer, before fd 1 is given back
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)
            if into is not None:
                tmp.seek(0)
                text = tmp.read().decode(errors="replace")
                for chunk in re.split(r"b3Warning\[[^\]]*\]:", text):
                    chunk = " ".join(chunk.split())
                    if chunk and " " not in chunk and into:  # PyBullet prints the element's name as a warning of its own
                        into[-1] = f"{into[-1]}: {chunk}"
                    elif chunk:
                        into.append(chunk)


with _c_quiet():
    import pybullet

from . import Engine
from cbkit.errors import EngineError

__all__ = ["PyBulletEngine", "ENGINE", "pybullet_text", "refuse_crashing_input", "mjcf_reading"]


def mjcf_reading(path) -> dict:
    """What PyBullet's ``loadMJCF`` reads of an MJCF file, against MuJoCo's compiler (the
    format's reference), to say per model why PyBullet is no party to its comparison:
    ``{"multibodies": n, "joints": [its moving joints], "mujoco_joints": [MuJoCo's, free
    ones included] or None (MuJoCo refuses the file), "dropped": [MuJoCo's joints PyBullet
    has not], "free_dropped": [of those, the free joints], "extra": [PyBullet's joints MuJoCo
    has not], "error": PyBullet's refusal or ""}``. One ``DIRECT`` client, disconnected
    after; PyBullet's output silenced."""
    out = {"multibodies": 0, "joints": [], "mujoco_joints": None, "dropped": [], "free_dropped": [], "extra": [],
           "error": ""}
    client = pybullet.connect(pybullet.DIRECT)
    try:
        with _c_quiet():
            ids = pybullet.loadMJCF(str(path), physicsClientId=client)
        out["multibodies"] = len(ids)
        for b in ids:
            for j in range(pybullet.getNumJoints(b, physicsClientId=client)):
                info = pybullet.getJointInfo(b, j, physicsClientId=client)
                if info[2] != pybullet.JOINT_FIXED:
                    out["joints"].append(info[1].decode(errors="replace"))
    except pybullet.error as exc:
        out["error"] = " ".join(str(exc).split()) or "loadMJCF failed"
    finally:
        pybullet.disconnect(client)
    try:
        import mujoco

        m = mujoco.MjModel.from_xml_path(str(path))
    except Exception:  # MuJoCo's refusal is cbkit's row (MuJoCo's compiler reads MJCF for cbkit)
        return out
    names = [m.joint(k).name for k in range(m.njnt)]
    free = {m.joint(k).name for k in range(m.njnt) if m.jnt_type[k] == mujoco.mjtJoint.mjJNT_FREE}
    out["mujoco_joints"] = names
    out["dropped"] = [n for n in names if n not in out["joints"]]
    out["free_dropped"] = [n for n in out["dropped"] if n in free]
    out["extra"] = [n for n in out["joints"] if n not in names]
    return out

def _rpy(R: np.ndarray) -> np.ndarray:
    """URDF roll, pitch, yaw of a rotation (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    return np.array([np.arctan2(R[2, 1], R[2, 2]), np.arctan2(-R[2, 0], np.hypot(R[2, 1], R[2, 2])),
                     np.arctan2(R[1, 0], R[0, 0])])


def _rpy_matrix(rpy) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _tensor(el) -> np.ndarray:
    g = lambda k: float(el.get(k, 0.0))  # noqa: E731
    return np.array([[g("ixx"), g("ixy"), g("ixz")], [g("ixy"), g("iyy"), g("iyz")], [g("ixz"), g("iyz"), g("izz")]])


def _unrotated_root_inertial(inertial) -> bool:
    """Write the root's inertia in its link's axes (``rpy`` 0): PyBullet's inverse
    dynamics and Jacobians take a rotated inertial frame of the base for a rotated world
    (measured on the Panda with its base inertia given an rpy: g off by 87 N m, J by 2).
    The same body; False when it was not rotated."""
    el, origin = inertial.find("inertia"), inertial.find("origin")
    if el is None or origin is None or all(float(a) == 0.0 for a in origin.get("rpy", "0 0 0").split()):
        return False
    R = _rpy_matrix([float(a) for a in origin.get("rpy").split()])
    I = R @ _tensor(el) @ R.T
    origin.set("rpy", "0 0 0")
    for key, (i, j) in zip(("ixx", "iyy", "izz", "ixy", "ixz", "iyz"), ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))):
        el.set(key, repr(float(I[i, j])))
    return True


def _principal_inertial(inertial) -> bool:
    """Rewrite an ``<inertial>`` with products of inertia in its principal axes (numpy's
    ``eigh``; the axes ordered so the pitch stays far from +-90 degrees): the same
    body, which PyBullet then need not diagonalise itself. False when already diagonal."""
    from itertools import permutations

    el = inertial.find("inertia")
    if el is None:
        return False
    I = _tensor(el)
    if I[0, 1] == 0.0 and I[0, 2] == 0.0 and I[1, 2] == 0.0:
        return False
    lam, V = np.linalg.eigh(I)
    origin = inertial.find("origin")
    xyz = "0 0 0" if origin is None else origin.get("xyz", "0 0 0")
    R0 = _rpy_matrix([float(x) for x in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()])
    best = None
    for perm in permutations(range(3)):
        W = V[:, perm]
        if np.linalg.det(W) < 0:
            W = W * np.array([1.0, 1.0, -1.0])
        R = R0 @ W
        if best is None or abs(R[2, 0]) < abs(best[0][2, 0]):
            best = (R, lam[list(perm)])
    R, moments = best
    if origin is None:
        origin = etree.SubElement(inertial, "origin")
    origin.set("xyz", xyz)
    origin.set("rpy", " ".join(repr(float(a)) for a in _rpy(R)))
    for key, value in zip(("ixx", "iyy", "izz"), moments):
        el.set(key, repr(float(value)))
    for key in ("ixy", "ixz", "iyz"):
        el.set(key, "0")
    return True


def pybullet_text(text: str, root_link: str, floating: bool = False) -> tuple[str, list[str], list[str]]:
    """The URDF as the adapter gives it to PyBullet: an explicit zero ``<inertial>`` on
    every link that has none (which PyBullet would read as 1 kg with unit inertia), every
    inertia with products of inertia below the root rewritten in its principal axes
    (PyBullet diagonalises it with an iterative Jacobi method whose residue moved M by
    2e-11 on seeded chains), and the root's inertia in its link's axes (see
    :func:`_unrotated_root_inertial`; a free root is written in its principal axes like
    the others, as the adapter maps its inertial frame explicitly); returns the text and
    the names of the links rewritten."""
    root = etree.fromstring(text.encode())
    added, rotated = [], []
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            inertial = etree.SubElement(link, "inertial")
            etree.SubElement(inertial, "mass", value="0")
            etree.SubElement(inertial, "inertia", ixx="0", ixy="0", ixz="0", iyy="0", iyz="0", izz="0")
            added.append(link.get("name"))
        elif (_unrotated_root_inertial if link.get("name") == root_link and not floating else _principal_inertial)(inertial):
            rotated.append(link.get("name"))
    _unit_axes(root)
    return short_lines(root), added, rotated


#: PyBullet's reader takes a URDF file in lines of at most this many characters
#: (``BulletURDFImporter::loadURDF``: ``readLine(fileId, destBuffer, 8192)``, the rest of a
#: longer line becomes a line of its own: a newline inside whatever lies at the cut)
PYBULLET_LINE = 8191


#: PyBullet's getLinkState fails ("getLinkState failed.") on every link of a body with
#: this many joints or more, fixed ones included (measured on chains: 127 answer, 128 fail)
PYBULLET_MAX_JOINTS = 128


def short_lines(root) -> str:
    """The URDF's text one element a line (whitespace between elements only, which URDF
    ignores), so that no line reaches :data:`PYBULLET_LINE`: PyBullet cuts longer lines,
    and a cut inside a number changes the number (random tree seed 15, written on one
    line of 8237 characters: the cut fell in link_12's ``<inertia>``, which PyBullet then
    found "bad" and set to zero: tau off by 0.16 N m)."""
    for el in root.iter():
        if el.text is not None and not el.text.strip():
            el.text = None
        if el.tail is not None and not el.tail.strip():
            el.tail = None
    text = etree.tostring(root, encoding="unicode", pretty_print=True)
    longest = max(text.splitlines(), key=len, default="")
    if len(longest) >= PYBULLET_LINE:
        raise EngineError(f"pybullet: an element of {len(longest)} characters on one line ({longest[:60]}...): PyBullet's "
                          f"reader cuts lines at {PYBULLET_LINE} characters")
    return text


def _cut_note(text: str) -> str:
    """What PyBullet's line cut does to ``text``, or nothing when no line is that long."""
    cut = long_lines(text)
    if not cut:
        return ""
    return (f" (line {', '.join(map(str, cut[:5]))} of the file reaches {PYBULLET_LINE} characters, and PyBullet's "
            f"reader cuts it in two: a newline inside whatever lies at the cut)")


def long_lines(text: str) -> list[int]:
    """The line numbers (1-based) of ``text`` that PyBullet's reader cuts."""
    return [k + 1 for k, line in enumerate(text.split("\n")) if len(line) >= PYBULLET_LINE]


def load_text(text: str, client: int, fixed_base: bool, flags: int) -> int:
    """``pybullet.loadURDF`` of URDF text (PyBullet reads files only): written to a
    temporary file, loaded on ``client``, the file removed; the body's id."""
    fd, path = tempfile.mkstemp(suffix=".urdf", prefix="cbkit-pybullet-")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        return pybullet.loadURDF(path, useFixedBase=fixed_base, flags=flags, physicsClientId=client)
    finally:
        os.unlink(path)


def _unit_axes(root) -> None:
    """Every joint axis of unit length, the axis URDF means: PyBullet normalises it too,
    but prints a warning on the process's stdout at every inverse dynamics call (so it is
    done in the text as loaded, too: it changes nothing PyBullet computes)."""
    for axis in root.iter("axis"):
        xyz = np.array([float(v) for v in axis.get("xyz", "1 0 0").split()])
        if np.linalg.norm(xyz) > 0 and abs(np.linalg.norm(xyz) - 1.0) > 0:
            axis.set("xyz", " ".join(repr(float(v)) for v in xyz / np.linalg.norm(xyz)))


def refuse_crashing_input(text: str, label: str) -> None:
    """Refuse, before ``loadURDF`` sees it, what is known to end the process inside
    PyBullet (no Python ``try`` catches it): a ``<joint name="">`` (a segmentation fault in
    its URDF importer, measured with pybullet 3.2.x). Anything else that crashes it is
    caught by the worker pre-check of :func:`~cbkit.validation.engines.load_engine`.

    Raises
    ------
    EngineError
        ``pybullet: refused (a joint without a name): <file>: ...``.
    """
    root = etree.fromstring(text.encode())
    for joint in root.findall("joint"):
        if not joint.get("name"):
            parent, child = joint.find("parent"), joint.find("child")
            ends = (f" from {parent.get('link')!r} to {child.get('link')!r}" if parent is not None and child is not None
                    else "")
            raise EngineError(f"pybullet: refused (a joint without a name): {label}: the joint{ends} is named \"\"; "
                              "PyBullet's loadURDF ends the process on it (a segmentation fault)")


def _disconnect(client: int) -> None:
    try:
        if pybullet.isConnected(physicsClientId=client):
            pybullet.disconnect(physicsClientId=client)
    except Exception:  # interpreter shutting down
        pass


def _cross(a, b) -> np.ndarray:
    """The cross product of two 3-vectors (numpy's np.cross costs 20 times more on them)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _quaternion_xyzw(R: np.ndarray) -> np.ndarray:
    """The unit quaternion (x, y, z, w) of a rotation matrix, in double precision
    (Shepperd's method: from the largest of the trace and the diagonal)."""
    t = np.trace(R)
    k = int(np.argmax([t, R[0, 0], R[1, 1], R[2, 2]]))
    if k == 0:
        r = np.sqrt(1.0 + t) * 2.0
        q = [(R[2, 1] - R[1, 2]) / r, (R[0, 2] - R[2, 0]) / r, (R[1, 0] - R[0, 1]) / r, 0.25 * r]
    elif k == 1:
        r = np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2.0
        q = [0.25 * r, (R[0, 1] + R[1, 0]) / r, (R[0, 2] + R[2, 0]) / r, (R[2, 1] - R[1, 2]) / r]
    elif k == 2:
        r = np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2.0
        q = [(R[0, 1] + R[1, 0]) / r, 0.25 * r, (R[1, 2] + R[2, 1]) / r, (R[0, 2] - R[2, 0]) / r]
    else:
        r = np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2.0
        q = [(R[0, 2] + R[2, 0]) / r, (R[1, 2] + R[2, 1]) / r, 0.25 * r, (R[1, 0] - R[0, 1]) / r]
    q = np.array(q)
    return q / np.linalg.norm(q)


def _rigid_inverse(T: np.ndarray) -> np.ndarray:
    """The inverse of a rigid transform (R^T, -R^T p): exact, and a tenth of np.linalg.inv's cost."""
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def _pose(position, orientation) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.array(pybullet.getMatrixFromQuaternion(orientation)).reshape(3, 3)
    T[:3, 3] = position
    return T



class PyBulletEngine(Engine):
    name = "pybullet"

    #: the loadURDF flags of the normalisation (what --as-loaded leaves out)
    FLAGS = pybullet.URDF_USE_INERTIA_FROM_FILE

    def _load(self) -> list[str]:
        from .mjcf_model import PYBULLET_MJCF, is_mjcf_model

        if is_mjcf_model(self.model):
            raise EngineError(f"pybullet: {self.model.label}: MJCF not compared: {PYBULLET_MJCF}")
        refuse_crashing_input(self.model.text, self.model.label)
        root = self.model.links[self.model.root]
        if self.floating and root.mass <= 0.0:
            raise EngineError(f"pybullet: {self.model.label}: cannot float the root link {self.model.root!r}: it has no "
                              "mass, and PyBullet makes a base of mass 0 a fixed base")
        if self.as_loaded:  # the lines as the file has them: PyBullet cuts those too long, as it would for its user
            tree = etree.fromstring(self.model.text.encode())
            _unit_axes(tree)
            text, added, rotated = etree.tostring(tree, encoding="unicode"), [], []
        else:
            text, added, rotated = pybullet_text(self.model.text, self.model.root, self.floating)
        flags = 0 if self.as_loaded else self.FLAGS
        with _c_quiet():  # its build banner
            self.client = pybullet.connect(pybullet.DIRECT)
        self._finalizer = weakref.finalize(self, _disconnect, self.client)
        c = self.client
        printed: list[str] = []
        try:
            with _c_stdout(printed):
                self.body = load_text(text, c, not self.floating, flags)
        except pybullet.error as exc:
            raise EngineError(f"pybullet: cannot load {self.model.label}: {exc}; it printed: {' '.join(printed)}"
                              + _cut_note(text)) from None
        if long_lines(text):  # as loaded only: the adapter's own text has short lines
            self.settings.append("as loaded:" + _cut_note(text))
        if self.as_loaded:
            self.settings.append("as loaded: loadURDF(useFixedBase=True, flags=0): PyBullet recomputes every link's inertia "
                                 "tensor from its collision shapes (the compared text has none, so from PyBullet's default "
                                 "shape) and reads a link without <inertial> as 1 kg with unit inertia")
        else:
            self.settings.append("DIRECT client; loadURDF(useFixedBase=True, flags=URDF_USE_INERTIA_FROM_FILE): inertia as "
                                 "written (not from collision shapes), fixed links kept (no URDF_MERGE_FIXED_LINKS); the "
                                 f"file written one element a line (PyBullet's reader cuts lines at {PYBULLET_LINE} "
                                 "characters)")
        self.settings += [f"PyBullet warned: {w}" for w in printed]
        if added:
            self.settings.append(f"links without <inertial> given an explicit zero one (PyBullet reads none as 1 kg, unit "
                                 f"inertia): {', '.join(added)}")
        if rotated:
            self.settings.append(f"inertias rewritten as the same body: in their principal axes below the root (PyBullet's "
                                 f"own iterative diagonalisation leaves ~1e-11 of M), the root's unrotated (PyBullet's "
                                 f"inverse dynamics reads a rotated base inertial frame as a rotated world): {', '.join(rotated)}")
        pybullet.setGravity(0.0, 0.0, -self.gravity_magnitude, physicsClientId=c)
        b = self.body
        names, dofs = [], []
        self._links: dict[str, int] = {self.model.root: -1}
        for k in range(pybullet.getNumJoints(b, physicsClientId=c)):
            info = pybullet.getJointInfo(b, k, physicsClientId=c)
            self._links[info[12].decode()] = k
            pybullet.changeDynamics(b, k, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0, physicsClientId=c)
            kind = info[2]
            if kind == pybullet.JOINT_FIXED:
                continue
            if kind not in (pybullet.JOINT_REVOLUTE, pybullet.JOINT_PRISMATIC):
                raise EngineError(f"pybullet: {self.model.label}: joint {info[1].decode()!r} is of PyBullet type {kind}")
            names.append(info[1].decode())
            dofs.append(k)
        self.settings.append("link, joint and base damping set to 0 (forces of stepSimulation only, never called here)")
        self.settings.append("mimic joints: PyBullet's multibody ignores <mimic>; computed as own joints")
        self._dofs = dofs
        self._com: dict[int, np.ndarray] = {}
        if self.floating:
            self.settings.append("floating: useFixedBase=False; the base is PyBullet's centre-of-mass frame of the root; "
                                 "calculateInverseDynamics takes the base quaternion through Euler angles composed in the "
                                 "other order (measured on solo12), so the adapter passes the identity and sets gravity "
                                 "in the base's frame before each call; base rates (w, v) of the centre of mass and its "
                                 "classical acceleration in that frame, forces (f, m about it) back")
        self._paths: dict[str, list] = {}
        self._axes: dict[str, np.ndarray] = {}
        return names

    def version(self) -> str:
        return metadata.version("pybullet")

    # -- state ---------------------------------------------------------------------
    def _set(self, x, v) -> None:
        x, v = np.array(x, float), np.array(v, float)
        self._frames = {}  # the link frames of the state set (_frame)
        self._vq = v
        if self.floating:
            self._root_state(x[:7], v[:6])
            x = x[7:]
        self._xq = x
        n = len(self._dofs)
        if n:  # one call for every joint (a call per joint was a tenth of the zoo's PyBullet time)
            rates = v[len(v) - n:]
            pybullet.resetJointStatesMultiDof(self.body, self._dofs, [[float(a)] for a in x[:n]],
                                              targetVelocities=[[float(a)] for a in rates], physicsClientId=self.client)

    def _root_state(self, q7, v6) -> None:
        """Place the free base and build the map of cbkit's root layout to what PyBullet's
        floating-base queries take: rates ``(w_c, v_c) = T (v, w)`` of the centre of mass in
        its frame, accelerations ``T a + o`` (classical), forces ``(f, m) -> T^T (m, f)``."""
        from .layouts import quaternion_matrix

        Tin = self._inertial(-1)
        R_in, c = Tin[:3, :3], Tin[:3, 3]
        R = quaternion_matrix(q7[3:7])
        Rc, pc = R @ R_in, q7[:3] + R @ c
        quat = _quaternion_xyzw(Rc)  # scipy's from_matrix was a tenth of the zoo's PyBullet time
        pybullet.resetBasePositionAndOrientation(self.body, pc.tolist(), quat.tolist(), physicsClientId=self.client)
        v, w = v6[:3], v6[3:]
        pybullet.resetBaseVelocity(self.body, (R @ (v + _cross(w, c))).tolist(), (R @ w).tolist(),
                                   physicsClientId=self.client)
        # calculateInverseDynamics reads the quaternion's roll, pitch, yaw and composes them as Rx Ry Rz, which near
        # a pitch of 90 degrees loses the orientation (measured on G1: g off by 0.26 at the identity). Its base
        # quantities are in the base's frame, so only gravity sees the orientation: it gets the identity, and
        # gravity expressed in the base's centre-of-mass frame (each adapter has its own client)
        self._pb_base = [*pc.tolist(), 0.0, 0.0, 0.0, 1.0]
        self._g_local = Rc.T @ np.array([0.0, 0.0, -self.gravity_magnitude])
        skew = np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])
        T = np.zeros((6, 6))
        T[:3, 3:] = R_in.T  # w_c
        T[3:, :3], T[3:, 3:] = R_in.T, -R_in.T @ skew  # v_c = R_in^T (v + w x c)
        self._T = T
        self._o = np.concatenate([np.zeros(3), R_in.T @ _cross(w, v + _cross(w, c))])
        self._R, self._p = R, q7[:3]

    def _inertial(self, k: int) -> np.ndarray:
        """4x4 centre-of-mass frame of link ``k`` in its link frame."""
        if k not in self._com:
            info = pybullet.getDynamicsInfo(self.body, k, physicsClientId=self.client)
            self._com[k] = _pose(info[3], info[4])
        return self._com[k]



    def _index(self, link: str) -> int:
        if link not in self._links:
            raise EngineError(f"pybullet: {self.model.label}: no link {link!r}")
        return self._links[link]

    def _frame(self, link: str) -> np.ndarray:
        """``link``'s frame at the state set, once per state (``_set`` forgets them):
        getLinkState recomputes the whole forward kinematics at each call, and the
        Jacobians ask for every joint's child on a link's path (the zoo's time went there)."""
        memo = self.__dict__.setdefault("_frames", {})
        if link not in memo:
            memo[link] = self._link_frame(link)
        return memo[link].copy()

    def _link_frame(self, link: str) -> np.ndarray:
        k = self._index(link)
        c = self.client
        if k < 0:
            pos, orn = pybullet.getBasePositionAndOrientation(self.body, physicsClientId=c)  # the inertial frame
            return _pose(pos, orn) @ np.linalg.inv(self._inertial(-1))
        try:
            s = pybullet.getLinkState(self.body, k, computeForwardKinematics=True, physicsClientId=c)
        except pybullet.error:
            joints = pybullet.getNumJoints(self.body, physicsClientId=c)
            if joints >= PYBULLET_MAX_JOINTS:
                raise EngineError(f"pybullet: cannot give link frames of {self.model.label}: its body has {joints} joints "
                                  f"(fixed ones too) and PyBullet's getLinkState fails on every link of a body with "
                                  f"{PYBULLET_MAX_JOINTS} or more (measured: 127 answer, 128 fail)") from None
            raise EngineError(f"pybullet: getLinkState failed on {self.model.label}, link {link!r}") from None
        # the centre-of-mass frame (s[0], s[1]) times the inverse local inertial frame: the link frame PyBullet
        # returns directly (s[4], s[5]) passes through single precision (errors of 1e-7 on the UR5)
        inverse = self.__dict__.setdefault("_local_inverse", {})  # the local inertial frame is constant per link
        if k not in inverse:
            inverse[k] = _rigid_inverse(_pose(s[2], s[3]))
        return _pose(s[0], s[1]) @ inverse[k]

    # -- dynamics --------------------------------------------------------------------
    def _id(self, x, v, a) -> np.ndarray:
        if self.floating:  # cbkit's root layout in, PyBullet's floating-base layout through, cbkit's out
            pybullet.setGravity(*map(float, self._g_local), physicsClientId=self.client)
            x = self._pb_base + list(x)
            v = np.concatenate([self._T @ v[:6], v[6:]])
            a = np.concatenate([self._T @ a[:6] + (self._o if np.any(self._vq) else 0.0), a[6:]])
        out = np.array(self._call(pybullet.calculateInverseDynamics, self.body, list(map(float, x)),
                                  list(map(float, v)), list(map(float, a)), physicsClientId=self.client))
        if self.floating:
            out[:6] = self._T.T @ np.concatenate([out[3:6], out[:3]])  # (f, m) -> dual of (w_c, v_c) -> cbkit
        return out

    def _inverse_dynamics(self, a) -> np.ndarray:
        return self._id(self._xq, self._vq, a)

    def _call(self, fn, *args, **kwargs):
        """A PyBullet call; the first of each kind with its C-level output caught into the
        settings (building its inverse-dynamics tree, it prints ``b3Warning`` lines to the
        process's standard output, e.g. of a non-unit joint axis)."""
        quiet = self.__dict__.setdefault("_called", set())
        printed: list[str] = []
        try:
            if fn.__name__ in quiet:
                return fn(*args, **kwargs)
            with _c_stdout(printed):
                out = fn(*args, **kwargs)
        except (SystemError, pybullet.error) as exc:  # its C code failed (and may have said why on stdout)
            said = f"; it printed: {' '.join(printed)}" if printed else ""
            raise EngineError(f"pybullet: {fn.__name__} failed on {self.model.label}: {exc}{said}") from None
        quiet.add(fn.__name__)
        self.settings += [f"PyBullet warned: {w}" for w in printed]
        return out

    def _mass_matrix(self) -> np.ndarray:
        M = np.array(self._call(pybullet.calculateMassMatrix, self.body, list(map(float, self._xq)),
                                physicsClientId=self.client))
        if self.floating:  # its base block is (angular, linear) of the centre of mass, in its frame
            Tf = np.eye(len(M))
            Tf[:6, :6] = self._T
            M = Tf.T @ M @ Tf
        return M

    def _bias(self) -> np.ndarray:
        return self._id(self._xq, self._vq, np.zeros(len(self._vq)))

    def _gravity(self) -> np.ndarray:
        zero = np.zeros(len(self._vq))
        return self._id(self._xq, zero, zero)

    def _jacobian_at(self, link: str, x) -> np.ndarray:
        k = self._index(link)
        n = len(self._dofs)
        if k < 0:
            return np.zeros((6, n))  # the fixed root does not move
        zero = [0.0] * n  # localPosition 0: the link frame's origin (measured: not the centre of mass)
        lin, ang = pybullet.calculateJacobian(self.body, k, [0.0, 0.0, 0.0], list(map(float, x)), zero, zero,
                                              physicsClientId=self.client)
        return np.concatenate([np.array(lin).reshape(3, n), np.array(ang).reshape(3, n)])

    def _jacobian(self, link: str) -> np.ndarray:
        if not self.floating:
            return self._jacobian_at(link, self._xq)
        # floating: the columns from PyBullet's link frames (its calculateJacobian of a free base takes the base's
        # state from the tree it builds, not from the simulation), exact: base (v, w) in the root frame, then joints
        p = self._frame(link)[:3, 3]
        R, pb = self._R, self._p
        skew = lambda a: np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])  # noqa: E731
        J = np.zeros((6, 6 + len(self._dofs)))
        J[:3, :3], J[:3, 3:6], J[3:, 3:6] = R, -skew(p - pb) @ R, R
        for k, revolute, child in self._path(link):
            j = self.model.joints[self.tree_joints[k]]
            T = self._frame(child)
            z = T[:3, :3] @ self._axis(j.name)
            J[:, 6 + k] = np.concatenate([_cross(z, p - T[:3, 3]), z]) if revolute else np.concatenate([z, np.zeros(3)])
        return J

    def _axis(self, joint: str) -> np.ndarray:
        """The unit axis of a joint in its child link's frame, as the URDF gives it."""
        if joint not in self._axes:
            from lxml import etree as _et

            root = _et.fromstring(self.model.text.encode())
            for el in root.findall("joint"):  # the robot's joints, not a <transmission>'s references
                axis = el.find("axis")
                xyz = np.array([1.0, 0.0, 0.0]) if axis is None else np.array([float(a) for a in axis.get("xyz", "1 0 0").split()])
                self._axes[el.get("name")] = xyz / np.linalg.norm(xyz) if np.linalg.norm(xyz) > 0 else xyz
        return self._axes[joint]

    def _path(self, link: str) -> list[tuple[int, bool, str]]:
        """The movable tree joints from the root to ``link``, root first, as (index in
        tree order, revolute, child link)."""
        if link not in self._paths:
            parent_of = {j.child: j for j in self.model.joints.values()}
            index = {n: k for k, n in enumerate(self.tree_joints)}
            out, at = [], link
            while at in parent_of:
                j = parent_of[at]
                if j.name in index:
                    out.append((index[j.name], j.type != "prismatic", j.child))
                at = j.parent
            self._paths[link] = out[::-1]
        return self._paths[link]

    def _jacobian_dot_qd(self, link: str) -> np.ndarray:
        """d/dt(J) v from PyBullet's own Jacobian columns and link frames: with z_j, o_j
        joint j's world axis and origin, w the angular velocity of the link it moves
        from, d/dt z_j = w x z_j, and a revolute column z_j x (p - o_j) changes at
        d/dt z_j x (p - o_j) + z_j x (dp/dt - do_j/dt)."""
        J, v = self._jacobian(link), self._vq
        p = self._frame(link)[:3, 3]
        p_dot = J[:3] @ v
        w = np.zeros(3)
        lin, ang = np.zeros(3), np.zeros(3)
        seen: list[tuple[np.ndarray, np.ndarray, bool, float]] = []
        off = 0
        if self.floating:  # the root: (v, w) constant in its frame at a = 0; its origin pb moves at R v
            off = 6
            R, pb = self._R, self._p
            v_w, w = R @ v[:3], R @ v[3:6]
            lin += R @ _cross(v[3:6], v[:3]) + _cross(w, p_dot - v_w)
            seen.append((None, pb, None, (v_w, w)))
        for k, revolute, child in self._path(link):
            k = k + off
            z = J[3:, k] if revolute else J[:3, k]
            o = self._frame(child)[:3, 3]
            z_dot = _cross(w, z)
            if revolute:
                o_dot = np.zeros(3)
                for zi, oi, ri, vi in seen:
                    o_dot = o_dot + (vi[0] + _cross(vi[1], o - oi) if zi is None else
                                     (_cross(zi, o - oi) if ri else zi) * vi)
                lin += (_cross(z_dot, p - o) + _cross(z, p_dot - o_dot)) * v[k]
                ang += z_dot * v[k]
                w = w + z * v[k]
            else:
                lin += z_dot * v[k]
            seen.append((z, o, revolute, v[k]))
        return np.concatenate([lin, ang])


ENGINE = PyBulletEngine
