"""C-B robots to URDF (``docs/conventions.md``, "URDF export"); yourdfpy writes the XML.

Layout of the exported tree, for joint i (1-based) of type (``link<i>`` is the link's own
name when it has one, the joint names the variables' names)

* R: revolute ``theta<i>`` about z, child ``link<i>``;
* P: prismatic ``h<i>`` along z (its constant Rz(theta_i) folded into the origin),
  child ``link<i>``;
* S: revolute ``theta<i>`` about z -> ``link<i>_yaw`` -> revolute ``phi<i>``
  about y -> ``link<i>`` (carries the mass) -> revolute ``phi<i>_mimic`` about y at
  (0, 0, a) mimicking ``phi<i>`` with multiplier -1 -> ``link<i>_tip``; the two
  connecting links carry only :data:`MINIMAL_MASS` so that every engine loads them;
* U (universal; URDF has no such joint): revolute ``theta<i>`` about z at (0, 0, h) ->
  ``link<i>_cross`` (the cross, which carries only :data:`MINIMAL_MASS`, as an S joint's
  yaw link: the C-B model's cross is massless) -> revolute ``alpha<i>`` about the cross'
  x axis -> ``link<i>`` (carries the mass), in the C-B body frame (a named frame of the
  link's own name, an import's, is then a child of it);
* F (fixed C-B link): fixed joint ``fixed<i>``, child ``link<i>``.

The joint's origin is what the parent link's T adds after that joint's own motion (the
tree's parent, i-1 in a chain; identity for a joint on the base). C-B frame 1 is a fixed
link ``cb_frame1`` on the base (none when the root floats), and frame i+1, link i's tip,
``cb_frame<i+1>``. A mimic joint carries
its ``<mimic>``; a link whose named frame is its URDF frame (an import) is written in that
frame, so a URDF read into C-B and written back keeps its link frames. Every C-B frame
k = 1..n+1 is a fixed link ``cb_frame<k>``, and the payload a fixed link ``payload`` at
the end-effector point. URDF joint names are cbkit's variable names, so a URDF tool
orders and names the variables as cbkit does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yourdfpy
from lxml import etree

from cbkit.errors import URDFExportError
from cbkit.model import Joint, JointType, Robot
from cbkit.notation import after_motion, com_in_body, frame_with_z, shape_matrix

__all__ = ["to_urdf", "from_urdf", "write_urdf", "EXPORT_MARK", "frame_link_name", "EFFORT_PLACEHOLDER", "VELOCITY_PLACEHOLDER",
           "MINIMAL_MASS", "MINIMAL_INERTIA"]

#: URDF requires effort and velocity limits; the thesis gives none. These values are
#: written so that URDF tools accept the file; cbkit reads nothing from them.
EFFORT_PLACEHOLDER = 1.0e4
VELOCITY_PLACEHOLDER = 1.0e2

#: Mass [kg] and isotropic inertia [kg m^2] of the two connecting links of an S-joint
#: mechanism (``link<i>_yaw``, ``link<i>_tip``), which the C-B model does not have: MuJoCo
#: refuses a body with a joint and no mass (its limit mjMINVAL is 1e-15). At 1e-12 their
#: loads are below 1e-9 N m on a robot of a few metres, far under the validation
#: tolerances (1e-9 relative); ``tests/test_engines.py`` measures the difference.
MINIMAL_MASS = 1.0e-12
MINIMAL_INERTIA = 1.0e-12


def rpy_matrix(rpy) -> np.ndarray:
    """URDF's rotation of roll, pitch, yaw: ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def matrix_rpy(R: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw of a rotation matrix, exact at and near gimbal lock.

    The usual formulas (``roll = atan2(R21, R22)``, ``yaw = atan2(R10, R00)``) divide two
    entries of size cos(pitch): near pitch +-pi/2 the rounding of a composed matrix
    (1e-16) turns roll and yaw by up to 1e-16 / cos(pitch) each (a Tiago hand, 2e-12 rad
    off the lock: 3.7e-6 rad). Here pitch comes from ``atan2(-R20, cos)``, and the
    combination of roll and yaw the matrix depends on most from O(1) entries:
    ``R12 - R01 = (1 + sin p) sin(y - r)``, ``R11 + R02 = (1 + sin p) cos(y - r)``,
    ``R12 + R01 = -(1 - sin p) sin(y + r)``, ``R11 - R02 = (1 - sin p) cos(y + r)``; the
    other combination, which R weighs by cos(pitch) only, from the usual formulas. Of these splits (and each turned by pi in roll and yaw) and the usual
    formulas, the candidate whose :func:`rpy_matrix` is closest to R is returned."""
    R = np.asarray(R, dtype=float)[:3, :3]
    p = float(np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0])))
    r0, y0 = float(np.arctan2(R[2, 1], R[2, 2])), float(np.arctan2(R[1, 0], R[0, 0]))  # the usual formulas
    difference = float(np.arctan2(R[1, 2] - R[0, 1], R[1, 1] + R[0, 2]))  # y - r
    total = float(np.arctan2(-(R[1, 2] + R[0, 1]), R[1, 1] - R[0, 2]))  # y + r
    candidates = [(r0, p, y0)]
    for t, d in ((total, y0 - r0), (y0 + r0, difference)):  # one combination exact, the other as R weighs it
        r, y = (t - d) / 2, (t + d) / 2
        candidates += [(r, p, y), (r + np.pi, p, y + np.pi)]
    wrap = lambda a: float(np.arctan2(np.sin(a), np.cos(a))) if abs(a) > np.pi else float(a)  # noqa: E731
    candidates = [tuple(wrap(a) for a in c) for c in candidates]
    return min(candidates, key=lambda c: float(np.abs(rpy_matrix(c) - R).max()))


#: the largest difference [m or 1] allowed between an origin cbkit means and the one its
#: written text reads back as (full-precision floats, the best rpy branch)
ORIGIN_TOLERANCE = 1e-14


class _Writer(yourdfpy.URDF):
    """yourdfpy (0.0.60) writes a joint without its ``<mimic>`` element although it
    reads it; this adds it with yourdfpy's own ``_write_mimic``. Origins are written at
    full precision (``repr`` of each float) with the rpy branch that reproduces the
    matrix (:func:`matrix_rpy`), read back and checked."""

    def _write_joint(self, xml_parent, joint):
        super()._write_joint(xml_parent, joint)
        if joint.mimic is not None:
            self._write_mimic(xml_parent[-1], joint.mimic)

    def _write_origin(self, xml_parent, origin):
        if origin is None:
            return
        T = np.asarray(origin, dtype=float)
        xyz, rpy = T[:3, 3], matrix_rpy(T[:3, :3])
        element = etree.SubElement(xml_parent, "origin", attrib={"xyz": " ".join(repr(float(v)) for v in xyz),
                                                                  "rpy": " ".join(repr(float(v)) for v in rpy)})
        back_xyz = np.array([float(v) for v in element.get("xyz").split()])
        back = rpy_matrix([float(v) for v in element.get("rpy").split()])
        error = max(float(np.abs(back - T[:3, :3]).max()), float(np.abs(back_xyz - xyz).max()))
        if not error <= ORIGIN_TOLERANCE:
            where = (f"{xml_parent.tag} {xml_parent.get('name')!r}" if xml_parent.get("name") is not None
                     else f"an <{xml_parent.tag}>")
            raise URDFExportError(f"{where}: key 'origin' reads back {error:.1e} off the pose meant (rpy "
                                  f"{element.get('rpy')}): its rotation is not orthonormal or not finite")


def frame_link_name(k: int) -> str:
    """Name of the fixed URDF link of C-B frame k (1-based; n+1 is the end effector)."""
    return f"cb_frame{k}"


def _segment_visual(p0: np.ndarray, p1: np.ndarray, radius: float) -> yourdfpy.Visual | None:
    """A cylinder from p0 to p1 (body-frame points), or None for a zero-length one."""
    d = p1 - p0
    length = float(np.linalg.norm(d))
    if length < 1e-9:
        return None
    origin = np.eye(4)
    origin[:3, :3] = frame_with_z(d)  # the cylinder's local z along the segment
    origin[:3, 3] = (p0 + p1) / 2
    return yourdfpy.Visual(origin=origin, geometry=yourdfpy.Geometry(cylinder=yourdfpy.Cylinder(radius=radius, length=length)))


def _segments(joint: Joint) -> list[tuple[np.ndarray, np.ndarray]]:
    """The link's shape, in its body frame, as straight segments (J_i to J_{i+1})."""
    o = np.zeros(3)
    if joint.type is JointType.F:
        return [(o, shape_matrix(joint.theta, joint.h, joint.r, joint.alpha, joint.beta)[:3, 3])]
    if joint.type is JointType.R:
        up = np.array([0.0, 0, joint.h])
        return [(o, up), (up, np.array([joint.r, 0, joint.h]))]
    if joint.type is JointType.P:
        return [(np.array([0.0, 0, -joint.h]), o), (o, np.array([joint.r, 0.0, 0]))]
    if joint.type is JointType.U:
        return []  # the tip is at the cross, the body's origin
    return [(o, np.array([0.0, 0, joint.a]))]


def _minimal_inertial() -> yourdfpy.Inertial:
    return yourdfpy.Inertial(origin=np.eye(4), mass=MINIMAL_MASS, inertia=MINIMAL_INERTIA * np.eye(3))


def _limit(lo: float, hi: float) -> yourdfpy.Limit:
    return yourdfpy.Limit(effort=EFFORT_PLACEHOLDER, velocity=VELOCITY_PLACEHOLDER, lower=float(lo), upper=float(hi))


def _link_frame_offset(robot: Robot, i: int) -> np.ndarray:
    """The URDF frame of C-B link i in its body frame: the named frame of the same name
    (an imported robot's own URDF link frame) when a URDF joint can carry it (a rotation,
    and for a revolute joint a shift along its axis only), else the body frame itself."""
    name = robot.link_names[i]
    if robot.joints[i].type is JointType.U:
        return np.eye(4)  # two turns about crossed axes carry the body frame only
    for f in robot.frames:
        if f.name == name and f.link == i:
            O = f.matrix
            if robot.joints[i].type is JointType.P or np.abs(O[:2, 3]).max() < 1e-15:
                return O
    return np.eye(4)


def _root_name(robot: Robot) -> str:
    """The URDF root link of a fixed-base robot: the imported file's own root (the named
    frame on the base at the identity), so that the root keeps its name and its place;
    else ``base_link`` (or ``cb_base``, ``cb_base_link``: the first no link or frame has)."""
    for f in robot.frames:
        if (f.link < 0 and np.array_equal(f.matrix, np.eye(4)) and f.name not in robot.link_names
                and f.name != "payload" and not f.name.startswith("cb_frame")):
            return f.name
    names = set(robot.link_names) | {f.name for f in robot.frames}
    return next(b for b in ("base_link", "cb_base", "cb_base_link") if b not in names)


def _body_names(robot: Robot, offsets) -> list[str]:
    """The URDF link carrying each C-B link's mass: its name, or (a link whose own URDF
    frame no joint can carry: that frame a child) ``<name>.body``."""
    body_names = list(robot.link_names)
    for i, name in enumerate(robot.link_names):
        own = [f for f in robot.frames if f.name == name and f.link == i]
        if own and not np.array_equal(own[0].matrix, offsets[i]):
            body_names[i] = next(b for b in (f"{name}.body{k or ''}" for k in range(robot.n + 2))
                                 if b not in set(robot.link_names) | {f.name for f in robot.frames})
    return body_names


def _build(robot: Robot) -> yourdfpy.Robot:
    z, y = np.array([0.0, 0, 1]), np.array([0.0, 1, 0])
    names = robot.variable_names
    var_name = {}  # tree coordinate -> the URDF joint name
    for i, j in enumerate(robot.joints):
        for k in range(j.type.nvars):
            var_name[robot.offsets[i] + k] = None
    free = iter(names)
    for i, j in enumerate(robot.joints):
        if j.mimic is None:
            for k in range(j.type.nvars):
                var_name[robot.offsets[i] + k] = next(free)
    for i, j in enumerate(robot.joints):
        if j.mimic is not None:
            var_name[robot.offsets[i]] = j.name or f"{j.type.variables[0]}{i + 1}"
    coms = com_in_body(robot)
    scale = sum(abs(j.h) + abs(j.r) + abs(j.a) for j in robot.joints)
    radius = float(np.clip(0.02 * scale / 2, 0.01, 0.15))
    offsets = [_link_frame_offset(robot, i) for i in range(robot.n)]
    body_names = _body_names(robot, offsets)
    taken = set(body_names)
    base_name = _root_name(robot)
    links = [] if robot.floating else [yourdfpy.Link(name=base_name)]
    joints: list[yourdfpy.Joint] = []

    def fixed(name: str, parent: str, origin: np.ndarray) -> None:
        joints.append(yourdfpy.Joint(name=f"{name}_joint", type="fixed", parent=parent, child=name, origin=origin))

    attach: list[tuple[str, np.ndarray]] = []  # each link's tip: (URDF link, its frame -> the tip frame)
    if not robot.floating:  # C-B frame 1, the base (a floating robot's world has no URDF link)
        links.append(yourdfpy.Link(name=frame_link_name(1)))
        fixed(frame_link_name(1), base_name, np.eye(4))
    for i, (joint, link) in enumerate(zip(robot.joints, robot.links), start=1):
        k = robot.offsets[i - 1]
        p = robot.parents[i - 1]
        parent, origin = (base_name, np.eye(4)) if p < 0 else attach[p]
        if joint.type is not JointType.X:
            siblings = robot.children[p] if p >= 0 else [c for c, pp in enumerate(robot.parents) if pp < 0]
            if len(siblings) > 1:
                # where the tree branches, each child through a fixed joint whose name sorts as cbkit
                # orders the joints: URDF readers (urdfdom, hence Pinocchio) take child joints by
                # name, and a mimic joint must come after its leader
                mount = f"{frame_link_name(i)}_mount"
                links.append(yourdfpy.Link(name=mount))
                joints.append(yourdfpy.Joint(name=f"cb_branch{i:05d}", type="fixed", parent=parent, child=mount,
                                             origin=origin))
                parent, origin = mount, np.eye(4)
        O = offsets[i - 1]
        Oi = np.linalg.inv(O)
        com = np.eye(4)
        com[:3, 3] = coms[i - 1]
        R = O[:3, :3]
        body = yourdfpy.Link(  # the inertial frame is the body frame moved to the centre of mass
            name=body_names[i - 1],
            inertial=yourdfpy.Inertial(origin=Oi @ com, mass=float(link.mass), inertia=link.inertia_matrix),
            visuals=[v for v in (_segment_visual(a, b, radius) for a, b in _segments(joint)) if v is not None],
        )
        for v in body.visuals:
            v.origin = Oi @ v.origin
        if joint.type is JointType.X:  # the floating root: the URDF's root link, loaded free by the engines
            links.append(body)
            attach.append((body.name, Oi @ after_motion(joint)))
            links.append(yourdfpy.Link(name=frame_link_name(2)))
            fixed(frame_link_name(2), *attach[-1])
            continue
        lim = joint.variable_limits
        mimic = None
        if joint.mimic is not None:
            mimic = yourdfpy.Mimic(joint=var_name[robot.offsets[joint.mimic.leader]],
                                   multiplier=float(joint.mimic.multiplier), offset=float(joint.mimic.offset))
        if joint.type is JointType.F:
            joints.append(yourdfpy.Joint(name=joint.name or f"fixed{i}", type="fixed", parent=parent, child=body.name,
                                         origin=origin @ O))
            links.append(body)
            tip = (body.name, Oi @ after_motion(joint))
        elif joint.type is JointType.R:
            joints.append(yourdfpy.Joint(var_name[k], "revolute", parent, body.name, origin @ O, R.T @ z,
                                         limit=_limit(*lim[0]), mimic=mimic))
            links.append(body)
            tip = (body.name, Oi @ after_motion(joint))
        elif joint.type is JointType.P:
            o = origin @ shape_matrix(joint.theta, 0.0, 0.0, 0.0, 0.0) @ O
            joints.append(yourdfpy.Joint(var_name[k], "prismatic", parent, body.name, o, R.T @ z, limit=_limit(*lim[0]),
                                         mimic=mimic))
            links.append(body)
            tip = (body.name, Oi @ after_motion(joint))
        elif joint.type is JointType.U:  # two revolute joints through a cross of minimal mass (O is the identity)
            cross = f"{body.name}_cross"
            links += [yourdfpy.Link(name=cross, inertial=_minimal_inertial()), body]
            joints.append(yourdfpy.Joint(var_name[k], "revolute", parent, cross,
                                         origin @ shape_matrix(0.0, joint.h, 0.0, 0.0, 0.0), z, limit=_limit(*lim[0])))
            joints.append(yourdfpy.Joint(var_name[k + 1], "revolute", cross, body.name, np.eye(4), np.array([1.0, 0, 0]),
                                         limit=_limit(*lim[1])))
            tip = (body.name, after_motion(joint))
        else:
            yaw, tipl = f"{body.name}_yaw", f"{body.name}_tip"
            links += [yourdfpy.Link(name=yaw, inertial=_minimal_inertial()), body,
                      yourdfpy.Link(name=tipl, inertial=_minimal_inertial())]
            joints.append(yourdfpy.Joint(var_name[k], "revolute", parent, yaw, origin, z, limit=_limit(*lim[0])))
            joints.append(yourdfpy.Joint(var_name[k + 1], "revolute", yaw, body.name, O, R.T @ y, limit=_limit(*lim[1])))
            joints.append(
                yourdfpy.Joint(
                    f"{var_name[k + 1]}_mimic", "revolute", body.name, tipl, Oi @ shape_matrix(0.0, joint.a, 0.0, 0.0, 0.0),
                    R.T @ y, limit=_limit(-lim[1][1], -lim[1][0]),
                    mimic=yourdfpy.Mimic(joint=var_name[k + 1], multiplier=-1.0, offset=0.0),
                )
            )
            tip = (tipl, after_motion(joint))
        attach.append(tip)
        links.append(yourdfpy.Link(name=frame_link_name(i + 1)))  # C-B frame i+1: link i's tip
        fixed(frame_link_name(i + 1), *tip)
    for f in robot.frames:  # named frames other than the links' own
        if f.link >= 0 and f.name == body_names[f.link]:
            continue  # the link's own frame, carried by its joint
        if f.name in taken or f.name in (base_name, "payload") or f.name.startswith("cb_frame"):
            continue
        if f.link < 0 and robot.floating:
            continue  # the world has no URDF link when the root floats
        host, pose = (base_name, f.matrix) if f.link < 0 else (body_names[f.link], np.linalg.inv(offsets[f.link]) @ f.matrix)
        if f.link >= 0 and robot.joints[f.link].type is JointType.S:
            continue  # on an S link's body: its URDF link is the body already named
        links.append(yourdfpy.Link(name=f.name))
        fixed(f.name, host, pose)
        taken.add(f.name)
    parent, origin = attach[-1]
    payload_inertial = None
    if robot.payload > 0:
        payload_inertial = yourdfpy.Inertial(origin=np.eye(4), mass=float(robot.payload), inertia=np.zeros((3, 3)))
    links.append(yourdfpy.Link(name="payload", inertial=payload_inertial))
    fixed("payload", parent, origin)
    return yourdfpy.Robot(name=robot.name.replace(" ", "_"), links=links, joints=joints)


def to_urdf(robot: Robot) -> str:
    """The robot as URDF text.

    Parameters
    ----------
    robot : Robot

    Returns
    -------
    str
        A URDF document; Pinocchio reads it with ``buildModelFromUrdf(path, mimic=True)``
        (or ``buildModelFromXML(text, mimic=True)``) and then has ``nq == robot.dof``.
    """
    try:
        model = _Writer(robot=_build(robot), build_scene_graph=False, load_meshes=False)
        xml = model.write_xml()
    except Exception as exc:  # yourdfpy raises assorted types
        raise URDFExportError(f"{robot.name}: cannot write URDF: {exc}") from exc
    if robot.loops:
        xml = _with_loops(robot, xml)
    return etree.tostring(xml, pretty_print=True, xml_declaration=True, encoding="UTF-8").decode("utf-8")


#: the namespace of Drake's URDF extensions (``drake:ball_constraint``)
DRAKE_NS = "http://drake.mit.edu"


def loop_anchor(robot: Robot, frame: str) -> tuple[str, np.ndarray]:
    """The URDF link that carries a loop's frame and the frame's origin in that link [m]:
    the link's body (``link<i>``, the base's root link) and the frame's position in it, so
    that the anchor is a body an engine keeps (a fixed frame link may be merged away)."""
    from cbkit.kinematics import resolve_frame

    _, link, pose = resolve_frame(robot, frame)
    if link < 0:
        return _root_name(robot), pose[:3, 3]
    offsets = [_link_frame_offset(robot, i) for i in range(robot.n)]
    return _body_names(robot, offsets)[link], (np.linalg.inv(offsets[link]) @ pose)[:3, 3]


def _with_loops(robot: Robot, xml):
    """The exported tree and its loops in what an engine reads from a URDF: each ``point``
    loop a ``<drake:ball_constraint>`` (Drake's extension: body A, p_AP, body B, p_BQ;
    other URDF readers ignore it and read the tree). URDF and its extensions hold no
    hinge, weld, distance or coupling closure: such a loop is left out with a
    :class:`~cbkit.errors.CBKitWarning` naming it, and a comment in the file."""
    import warnings

    from cbkit.errors import CBKitWarning

    tree = xml.getroot() if hasattr(xml, "getroot") else xml
    root = etree.Element("robot", nsmap={"drake": DRAKE_NS}, attrib=dict(tree.attrib))
    root.text, root[:] = tree.text, list(tree)
    left = []
    for loop in robot.loops:
        if loop.type != "point":
            left.append(loop)
            root.append(etree.Comment(f" cbkit: loop {loop.name!r} ({loop.type}) not written: URDF and Drake's URDF "
                                      "extensions hold point loops only (drake:ball_constraint) "))
            continue
        el = etree.SubElement(root, f"{{{DRAKE_NS}}}ball_constraint")
        (a, pa), (b, pb) = (loop_anchor(robot, f) for f in loop.frames)
        etree.SubElement(el, f"{{{DRAKE_NS}}}ball_constraint_body_A", name=a)
        etree.SubElement(el, f"{{{DRAKE_NS}}}ball_constraint_p_AP", value=" ".join(f"{v:.17g}" for v in pa))
        etree.SubElement(el, f"{{{DRAKE_NS}}}ball_constraint_body_B", name=b)
        etree.SubElement(el, f"{{{DRAKE_NS}}}ball_constraint_p_BQ", value=" ".join(f"{v:.17g}" for v in pb))
    if left:
        warnings.warn(f"{robot.name}: the URDF holds the spanning tree and the point loops only: "
                      + ", ".join(f"loop {l.name!r} ({l.type})" for l in left) + " not written",
                      CBKitWarning, stacklevel=3)
    return root


#: the comment that marks a URDF cbkit wrote (``cbkit export-urdf`` overwrites only those)
EXPORT_MARK = "written by cbkit export-urdf"


def write_urdf(robot: Robot, path, *, force: bool = False) -> Path:
    """Write :func:`to_urdf` of the robot to ``path``, complete or not at all.

    An existing file is replaced only if cbkit wrote it (it carries :data:`EXPORT_MARK`)
    or ``force``; a symbolic link is never written through, a device or a pipe never
    written (``-o -`` of ``cbkit export-urdf`` is stdout).

    Raises
    ------
    URDFExportError
        The file exists and is not cbkit's (without ``force``), or is a symbolic link, a
        device or a pipe.
    """
    from cbkit.files import carries_mark, write_text_atomic

    path = Path(path)
    if path.is_symlink():
        raise URDFExportError(f"{path}: is a symbolic link; cbkit does not write through links")
    if path.exists() and not path.is_file():  # a device or a pipe: '-o -' writes to stdout
        raise URDFExportError(f"{path}: not a regular file; cbkit writes URDF files only (give '-o -' for stdout)")
    if path.exists() and not force and not carries_mark(path, EXPORT_MARK):
        raise URDFExportError(f"{path}: exists and was not written by cbkit; give --force to replace it")
    text = to_urdf(robot)
    text = text.replace("?>\n", f"?>\n<!-- {EXPORT_MARK} {robot.name!r}: C-B frames as cb_frame<k> links -->\n", 1)
    return write_text_atomic(path, text)
from .urdf_reader import from_urdf  # noqa: E402  (import side of this module)
