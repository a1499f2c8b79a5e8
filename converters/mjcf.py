"""MuJoCo's MJCF in and out of C-B notation.

**In** (:func:`from_mjcf`, and ``cbkit.load_robot("model.xml")``): the file is compiled by
MuJoCo itself (``mujoco.MjModel.from_xml_path``), the format's reference, so that every
rule of its compiler holds exactly as in MuJoCo: degrees or radians (``compiler angle``),
euler sequences, ``autolimits``, defaults and classes, ``<include>``, ``<frame>``, and the
mass properties computed from geoms where the file relies on them (``inertiafromgeom``,
densities, shell inertia). cbkit then reads the *compiled* model (the body tree,
``body_pos``/``body_quat``, ``jnt_type``/``jnt_axis``/``jnt_pos``/``qpos0``, ``jnt_range``,
``body_mass``/``body_ipos``/``body_iquat``/``body_inertia``, the equality constraints,
``opt.gravity``) and builds the C-B tree with :func:`cbkit.converters.bodies.tree_robot`:

* hinge -> R, slide -> P (the variable is MuJoCo's ``qpos`` of that joint, named as the
  joint); free -> the floating base (type X: cbkit's ``q[:7]`` is MuJoCo's
  ``qpos[:7]`` with the quaternion as x, y, z, w instead of w, x, y, z); a body without
  joints is rigid with its parent; every body and every site is a named frame;
* ``<equality><joint>`` with a linear ``polycoef`` (``a0 a1 0 0 0``) and two joints is a
  coupling (a C-B mimic joint: ``y = a1 x + (y0 + a0 - a1 x0)``); an inactive one is
  ignored with a warning;
* ``<equality><connect>`` is a ``point`` loop closure and ``<equality><weld>`` a ``weld``
  (``Robot.loops``, named as the equality: its two ends are frames ``<loop>.body1`` and
  ``<loop>.body2``, placed as MuJoCo's engine places them from the compiled ``eq_data``:
  the anchors, ``relpose``, or the reference-pose offset the compiler computes where
  they are unset; by sites: the sites' frames); a weld with ``torquescale`` 0 is a point
  closure; an inactive one (``active="false"``) is left out with a note. A mechanism's
  ``Robot.actuated`` is the joints its ``<actuator>`` elements drive (every joint when none
  names one), said in a note; its home pose (``qpos0``) must assemble;
* refused, naming the file and the element: a ball joint (cbkit's S joint is the
  thesis' two-variable spherical pair, not a 3-rotation ball), a tendon or flex equality,
  a ``distance`` equality (MuJoCo 3 removed it), a loop both of whose ends ride on one C-B
  link, a mechanism that does not assemble at ``qpos0``, a polynomial coupling, a coupling
  to no joint (a locked joint),
  gravity not along -Z, a non-finite number anywhere in the file (MuJoCo replaces a NaN
  mass by a geom's density mass with a mere warning), an ``<include>`` that points out
  of the model's folder, anything MuJoCo's compiler refuses (its message, with the
  element and line it names);
* not part of a C-B robot and ignored: geoms (but for the mass they give),
  actuators, tendons, contacts, joint damping, stiffness, friction loss and limits' softness;
  ``armature`` (which MuJoCo adds to the mass matrix) is ignored with a warning.

**Out** (:func:`to_mjcf`, :func:`write_mjcf`, ``cbkit export --format mjcf``): a model
MuJoCo compiles to the same dynamics: ``<compiler angle="radian" inertiafromgeom="false"
fusestatic="false" balanceinertia="false" autolimits="false"/>``, each link's mass properties
as given (``<inertial pos quat=identity mass fullinertia>``), no geoms, no limits,
damping or armature unless asked (``limits=True`` writes ``range`` and
``limited="true"``), couplings (mimic joints, the S joint's mechanism) as
``<equality><joint polycoef>``. MuJoCo refuses a moving body without mass, so a massless
link with a single child is written in one body with it (MuJoCo applies a body's joints
in order, each in the frame the ones before it moved: the same kinematics).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
from lxml import etree

from cbkit.errors import CBKitError, CBKitWarning
from cbkit.model import BASE, JointType, Robot, inertia_tensor
from cbkit.notation import after_motion, com_in_body, shape_matrix
from cbkit.robotfile import MAX_JOINTS

from .bodies import Body, BodyJoint, RobotImportError, tree_robot

__all__ = ["from_mjcf", "to_mjcf", "write_mjcf", "MJCFImportError", "MJCFExportError", "is_mjcf", "MJCF_MARK",
           "mjcf_joint_map"]


class MJCFImportError(RobotImportError):
    """An MJCF file that cannot be read as a C-B robot; the message names the file and the
    element (body, joint, equality, line)."""


class MJCFExportError(CBKitError):
    """A robot that cannot be written as MJCF, or a file that may not be written."""


#: safe whatever the lxml version: no entity resolved, nothing fetched, nothing recovered
_PARSER = etree.XMLParser(resolve_entities=False, no_network=True, remove_comments=True, recover=False,
                          huge_tree=False)

#: the deepest chain of ``<include>`` followed (MuJoCo refuses recursion itself)
_MAX_INCLUDE_DEPTH = 20


def is_mjcf(spec) -> bool:
    """True for a path whose name ends in ``.xml`` (any case)."""
    return Path(str(spec)).suffix.lower() == ".xml"


def _mujoco():
    try:
        import mujoco
    except ImportError:
        raise MJCFImportError("MJCF needs MuJoCo, which is not installed: pip install 'cbkit[engines]'") from None
    return mujoco


def _parse(path: Path, label: str, what: str) -> etree._Element:
    from cbkit.errors import InputError
    from cbkit.files import read_regular_file

    try:
        text = read_regular_file(path, what)
    except InputError as exc:
        raise MJCFImportError(exc.one_line()) from None
    if not text.strip():
        raise MJCFImportError(f"{label}: the file is empty; an MJCF model is a <mujoco> element")
    try:
        return etree.fromstring(text, _PARSER)
    except etree.XMLSyntaxError as exc:
        raise MJCFImportError(f"{label}: not well-formed XML: {' '.join(str(exc).split())}") from None


def _check_numbers(root, label: str) -> None:
    """Every number of every attribute (and of an element's text, where SDFormat keeps its
    values) finite: MuJoCo reads 'nan' and carries on."""
    for el in root.iter():
        if not isinstance(el.tag, str):
            continue
        for key, value in list(el.attrib.items()) + [(None, el.text or "")]:
            for token in value.split():
                try:
                    v = float(token)
                except ValueError:
                    continue
                if not math.isfinite(v):
                    where = f"<{el.tag}{' name=' + repr(el.get('name')) if el.get('name') else ''}> (line {el.sourceline})"
                    what = "its text" if key is None else f"attribute {key!r}"
                    raise MJCFImportError(f"{label}: {where}: {what} holds a non-finite number {token!r}")


def _check_tree_of_files(path: Path, label: str) -> None:
    """The main file and every file it includes: well-formed XML, finite numbers, and no
    ``<include>`` (or ``<model>`` asset) outside the model's folder."""
    folder = path.resolve().parent
    todo, seen = [(path, label, 0)], set()
    while todo:
        file, shown, depth = todo.pop()
        root = _parse(file, shown, "MJCF")
        if depth == 0 and root.tag != "mujoco":
            hint = " (a URDF: give it a .urdf name)" if root.tag == "robot" else ""
            raise MJCFImportError(f"{label}: the document is <{root.tag}>, not <mujoco>{hint}")
        _check_numbers(root, shown)
        for el in root.iter("replicate"):  # copies multiply down the nesting: bounded before MuJoCo makes them
            copies, up = 1, el
            while up is not None:
                if up.tag == "replicate":
                    try:
                        copies *= max(1, int(up.get("count", "1")))
                    except ValueError:
                        break  # MuJoCo's own message
                up = up.getparent()
            if copies > MAX_JOINTS:
                raise MJCFImportError(f"{shown}: <replicate> (line {el.sourceline}) makes {copies:,} copies; a robot has "
                                      f"at most {MAX_JOINTS:,} joints (MAX_JOINTS)")
        _check_assets(root, folder, shown)
        for el in root.iter("distance"):
            if el.getparent() is not None and el.getparent().tag == "equality":
                raise MJCFImportError(f"{shown}: <equality><distance> (line {el.sourceline}): MuJoCo 3 removed the "
                                      "distance equality (its compiler refuses the element); model the rod as a body "
                                      "with a connect at each end")
        for el in root.iter("include", "model"):
            name = el.get("file")
            if name is None:
                continue
            target = (folder / name).resolve()
            if not target.is_relative_to(folder):
                raise MJCFImportError(f"{shown}: <{el.tag} file={name!r}> (line {el.sourceline}) points outside the "
                                      f"model's folder {str(folder)!r}; cbkit reads no file outside it")
            if el.tag == "include" and target not in seen:
                if depth >= _MAX_INCLUDE_DEPTH:
                    raise MJCFImportError(f"{shown}: <include file={name!r}> (line {el.sourceline}): includes nested "
                                          f"deeper than {_MAX_INCLUDE_DEPTH}")
                seen.add(target)
                if target.exists():  # a missing one: MuJoCo's own message
                    todo.append((target, str(target), depth + 1))


#: the compiler's folder attribute for each kind of asset file (``assetdir`` sets both)
_ASSET_DIRS = {"mesh": "meshdir", "skin": "meshdir", "hfield": "meshdir", "texture": "texturedir"}


def _check_assets(root, folder: Path, label: str) -> None:
    """Every asset file MuJoCo would read (mesh, skin, height field, texture) a regular
    file of at most MAX_MODEL_BYTES where it exists: MuJoCo's read of a pipe (``mesh.stl``
    a FIFO) waits for a writer without end (measured); a device is no asset either. (A missing one gets MuJoCo's own message; assets may live outside the
    model's folder, as a ``meshdir="../meshes"`` puts them.)"""
    import os
    import stat

    from cbkit.files import MAX_MODEL_BYTES

    compiler = {}
    for el in root.iter("compiler"):
        compiler.update(el.attrib)
    for el in root.iter(*_ASSET_DIRS):
        name = el.get("file")
        if not name:
            continue
        sub = compiler.get(_ASSET_DIRS[el.tag], compiler.get("assetdir", ""))
        target = Path(name) if Path(name).is_absolute() else folder / sub / name
        where = f"<{el.tag} file={name!r}> (line {el.sourceline})"
        try:
            st = os.stat(target)
        except OSError:
            continue
        real = os.path.realpath(target)
        if not stat.S_ISREG(st.st_mode) or real.startswith(("/proc/", "/sys/", "/dev/")):
            raise MJCFImportError(f"{label}: {where}: {real} is not a regular file (MuJoCo's read of a pipe waits for "
                                  "a writer without end)")
        if st.st_size > MAX_MODEL_BYTES:
            raise MJCFImportError(f"{label}: {where}: {st.st_size:,} bytes; an asset is at most {MAX_MODEL_BYTES:,} "
                                  "bytes (MAX_MODEL_BYTES)")


def _compile(path: Path, label: str):
    mujoco = _mujoco()
    said: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda message: said.append(" ".join(str(message).split())))
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except Exception as exc:  # MuJoCo raises ValueError with the element and line
        raise MJCFImportError(f"{label}: MuJoCo's compiler refused it: {' '.join(str(exc).split())}") from None
    finally:
        mujoco.set_mju_user_warning(previous)
    return model, said


def _quat_matrix(wxyz) -> np.ndarray:
    from cbkit.notation import quaternion_matrix

    w, x, y, z = (float(v) for v in wxyz)
    return quaternion_matrix((x, y, z, w))


def _pose(pos, quat) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = _quat_matrix(quat)
    T[:3, 3] = pos
    return T


def mujoco_bodies(model, label: str, loops: list | None = None) -> tuple[list[Body], dict, list[str], list]:
    """The bodies of a compiled ``mujoco.MjModel`` (world excluded), the joint couplings
    of its equality constraints, notes (what was ignored) and the sites (name, body
    index, pose in the body).

    ``loops``: a list that receives the loop closures of the active ``connect`` and
    ``weld`` equalities (:func:`_loop_closure`: ``(name, type, element, ((frame, body
    index, pose), (frame, body index, pose)))``); without it (None: the engines' reader,
    which compares trees) those equalities are refused as before.

    Raises
    ------
    MJCFImportError
        A ball joint, a tendon or flex equality, a loop-closing one when ``loops`` is
        None, a non-linear joint equality, naming it.
    """
    import mujoco

    T = mujoco.mjtJoint
    kinds = {int(T.mjJNT_HINGE): "hinge", int(T.mjJNT_SLIDE): "slide", int(T.mjJNT_FREE): "free"}
    body_names = [model.body(b).name or f"body{b}" for b in range(model.nbody)]
    joint_names = []
    for k in range(model.njnt):
        b = int(model.jnt_bodyid[k])
        joint_names.append(model.joint(k).name or f"{body_names[b]}.joint{k - int(model.body_jntadr[b])}")
    bodies: list[Body] = []
    for b in range(1, model.nbody):
        joints = []
        for k in range(int(model.body_jntadr[b]), int(model.body_jntadr[b]) + int(model.body_jntnum[b])):
            jtype = int(model.jnt_type[k])
            if jtype == int(T.mjJNT_BALL):
                raise MJCFImportError(f"{label}: joint {joint_names[k]!r} (body {body_names[b]!r}) is a ball joint (three "
                                      "rotations, a quaternion in qpos); cbkit's S joint is the thesis' two-variable "
                                      "spherical pair, not a ball: not expressible in C-B")
            kind = kinds[jtype]
            if kind == "free" and np.abs(model.jnt_pos[k]).max() > 0:
                raise MJCFImportError(f"{label}: free joint {joint_names[k]!r} (body {body_names[b]!r}) has pos "
                                      f"{model.jnt_pos[k].tolist()}; cbkit's free joint moves the body's own frame")
            limited = bool(model.jnt_limited[k]) and kind != "free"
            ref = float(model.qpos0[model.jnt_qposadr[k]]) if kind != "free" else 0.0
            joints.append(BodyJoint(name=joint_names[k], kind=kind, axis=np.array(model.jnt_axis[k], dtype=float),
                                    anchor=np.array(model.jnt_pos[k], dtype=float), ref=ref,
                                    limits=tuple(float(v) for v in model.jnt_range[k]) if limited else None))
        R = _quat_matrix(model.body_iquat[b])
        bodies.append(Body(name=body_names[b], parent=int(model.body_parentid[b]) - 1,
                           pose=_pose(model.body_pos[b], model.body_quat[b]), joints=tuple(joints),
                           mass=float(model.body_mass[b]), com=np.array(model.body_ipos[b], dtype=float),
                           inertia=R @ np.diag(np.asarray(model.body_inertia[b], dtype=float)) @ R.T))
    couplings: dict = {}
    notes: list[str] = []
    E = mujoco.mjtEq
    kinds_eq = {int(E.mjEQ_CONNECT): "connect", int(E.mjEQ_WELD): "weld", int(E.mjEQ_TENDON): "tendon",
                int(E.mjEQ_DISTANCE): "distance"}
    for e in range(model.neq):
        eq_name = model.equality(e).name or f"#{e + 1}"
        etype = int(model.eq_type[e])
        kind = kinds_eq.get(etype, "flex")
        if kind in ("connect", "weld") and loops is not None:
            closure = _loop_closure(model, e, kind, body_names)
            if not bool(model.eq_active0[e]):
                notes.append(f"<equality><{kind}> {eq_name!r} is inactive (active=\"false\"): not a loop closure "
                             "of the robot (MuJoCo holds it only once it is switched on)")
            else:
                loops.append(closure)
            continue
        if etype != int(E.mjEQ_JOINT):
            what = {"tendon": "a tendon's length (a tendon is no part of a C-B robot)",
                    "flex": "a flex (a deformable body is no part of a C-B robot)",
                    "distance": "a distance (MuJoCo 3 removed it)"}.get(kind, "a pair of bodies (a loop closure; "
                                                                       "the engines' reader compares open trees)")
            raise MJCFImportError(f"{label}: <equality><{kind}> {eq_name!r} constrains {what}; cbkit refuses it")
        j1, j2 = int(model.eq_obj1id[e]), int(model.eq_obj2id[e])
        if not bool(model.eq_active0[e]):
            notes.append(f"<equality><joint> {eq_name!r} is inactive: ignored")
            continue
        c = [float(v) for v in model.eq_data[e][:5]]
        if j2 < 0:
            raise MJCFImportError(f"{label}: <equality><joint> {eq_name!r} locks joint {joint_names[j1]!r} at a "
                                  "value (no joint2); C-B has no locked joint")
        if any(c[2:]):
            raise MJCFImportError(f"{label}: <equality><joint> {eq_name!r}: polycoef {c} is not linear "
                                  "(a0 a1 0 0 0); C-B couples joints linearly only")
        if joint_names[j1] in couplings:
            raise MJCFImportError(f"{label}: <equality><joint> {eq_name!r}: joint {joint_names[j1]!r} is coupled "
                                  "twice")
        y0, x0 = float(model.qpos0[model.jnt_qposadr[j1]]), float(model.qpos0[model.jnt_qposadr[j2]])
        couplings[joint_names[j1]] = (joint_names[j2], c[1], y0 + c[0] - c[1] * x0)
    sites = [(model.site(k).name or f"{body_names[int(model.site_bodyid[k])]}.site{k}", int(model.site_bodyid[k]) - 1,
              _pose(model.site_pos[k], model.site_quat[k])) for k in range(model.nsite)]
    armed = [joint_names[k] for k in range(model.njnt) if
             np.any(model.dof_armature[model.jnt_dofadr[k]:model.jnt_dofadr[k] + (6 if kinds.get(
                 int(model.jnt_type[k])) == "free" else 1)])]
    if armed:
        notes.append(f"armature on {len(armed)} joint(s) ({', '.join(armed[:4])}{', ...' if len(armed) > 4 else ''}), "
                     "which MuJoCo adds to the mass matrix, is not part of a C-B robot: ignored")
    return bodies, couplings, notes, sites


def _loop_closure(model, e: int, kind: str, body_names: list[str]):
    """The loop closure of equality ``e`` (a ``connect`` or ``weld``) as MuJoCo's engine
    holds it, read from the compiled ``eq_data`` (the compiler has already put the
    reference-pose offset in it where ``relpose`` or the second anchor is unset):

    * by sites (``site1``/``site2``): the two sites' frames (a connect their origins);
    * a body ``connect``: ``body1`` at ``eq_data[0:3]`` to ``body2`` at ``eq_data[3:6]``;
    * a body ``weld``: ``body1`` at ``eq_data[3:6]`` turned by the quaternion
      ``eq_data[6:10]`` (relpose) to ``body2`` at ``eq_data[0:3]``: MuJoCo's residual is
      zero exactly when these two frames coincide (``tests/test_mjcf_loops.py`` holds it to
      MuJoCo's own constraint residual, ``efc_pos``);
    * a weld with ``torquescale`` 0 holds no rotation: a point closure (a note says so);
      any other torquescale weights the rotation rows of a soft constraint and leaves the
      rigid weld as it is.

    Returns ``(name, type, element, ((frame, body, pose), (frame, body, pose)))``, body
    indices as :func:`mujoco_bodies`' (the world -1), frames named ``<loop>.body1`` and
    ``<loop>.body2``."""
    import mujoco

    name = model.equality(e).name or f"{kind}{e + 1}"
    element = f"<equality><{kind}> {name!r}"
    data = np.asarray(model.eq_data[e], dtype=float)
    i1, i2 = int(model.eq_obj1id[e]), int(model.eq_obj2id[e])
    if int(model.eq_objtype[e]) == int(mujoco.mjtObj.mjOBJ_SITE):
        ends = [(int(model.site_bodyid[i]), _pose(model.site_pos[i], model.site_quat[i])) for i in (i1, i2)]
    elif kind == "connect":
        ends = [(i1, _pose(data[0:3], (1, 0, 0, 0))), (i2, _pose(data[3:6], (1, 0, 0, 0)))]
    else:
        quat = data[6:10] / np.linalg.norm(data[6:10])
        ends = [(i1, _pose(data[3:6], quat)), (i2, _pose(data[0:3], (1, 0, 0, 0)))]
    loop_type = "point" if kind == "connect" or float(data[10]) == 0.0 else "weld"
    frames = tuple((f"{name}.body{k + 1}", b - 1, pose) for k, (b, pose) in enumerate(ends))
    return name, loop_type, element, frames


def _actuated(model, joint_names: list[str]) -> tuple[list[str], list[str]]:
    """The joints MuJoCo's ``<actuator>`` elements drive (``trntype`` joint or joint in
    parent), in the model's joint order, and the actuators that drive something else
    (a tendon, a site, a body: named, their joints not counted)."""
    import mujoco

    T = mujoco.mjtTrn
    joints, others = set(), []
    for a in range(model.nu):
        kind = int(model.actuator_trntype[a])
        if kind in (int(T.mjTRN_JOINT), int(T.mjTRN_JOINTINPARENT)):
            joints.add(int(model.actuator_trnid[a][0]))
        else:
            others.append(model.actuator(a).name or f"#{a + 1}")
    return [joint_names[k] for k in sorted(joints)], others


def from_mjcf(path, name: str | None = None) -> Robot:
    """A robot from an MJCF file, compiled by MuJoCo (see the module docstring).

    Parameters
    ----------
    path : str or Path
    name : str, optional
        The robot's name; by default the model's (``<mujoco model=...>``), else the file's stem.

    Returns
    -------
    Robot
        ``q`` is MuJoCo's ``qpos`` in its order (a free joint's quaternion as x, y, z, w;
        coupled joints left out), ``qd`` its ``qvel`` but for a free joint, whose linear
        velocity cbkit takes in the body's frame (MuJoCo: in the world's); gravity is
        ``-opt.gravity[2]``.

    Raises
    ------
    MJCFImportError
        Naming the file and the element.
    """
    path = Path(path)
    label = str(path)
    _check_tree_of_files(path, label)
    model, said = _compile(path, label)
    if model.njnt > MAX_JOINTS:
        raise MJCFImportError(f"{label}: {model.njnt:,} joints; a robot has at most {MAX_JOINTS:,} (MAX_JOINTS)")
    g = np.asarray(model.opt.gravity, dtype=float)
    if abs(g[0]) > 0 or abs(g[1]) > 0:
        raise MJCFImportError(f"{label}: <option gravity={' '.join(f'{v:g}' for v in g)}> is not along Z; cbkit's "
                              "gravity acts along -Z of the base")
    closures: list = []
    bodies, couplings, notes, sites = mujoco_bodies(model, label, loops=closures)
    try:
        model_name = model.names[:model.names.index(b"\0")].decode() if model.names else ""
    except ValueError:
        model_name = ""
    used = {b.name for b in bodies} | {nm for nm, _, _ in sites}
    for k, (nm, kind, element, frames) in enumerate(closures):  # the ends' frames named apart from every body and site
        closures[k] = (nm, kind, element, loop_end_names(frames, used))
    ends = [end for *_, frames in closures for end in frames]
    try:
        robot = tree_robot(bodies, label=label, name=name or model_name or path.stem,
                           source=f"imported from {label} (MJCF, compiled by MuJoCo {_mujoco().__version__})",
                           gravity=float(-g[2]), couplings=couplings, sites=sites + ends)
    except RobotImportError as exc:
        raise MJCFImportError(str(exc)) from None
    if closures:
        joint_names = [model.joint(k).name or f"{model.body(int(model.jnt_bodyid[k])).name}.joint"
                       f"{k - int(model.body_jntadr[int(model.jnt_bodyid[k])])}" for k in range(model.njnt)]
        driven, others = _actuated(model, joint_names)
        try:
            robot, more = with_loops(robot, closures, label, driven, "the joints <actuator> drives",
                                    "MuJoCo's reference pose (qpos0)")
        except RobotImportError as exc:
            raise MJCFImportError(str(exc)) from None
        if others and robot.actuated is not None:
            more.append(f"actuator(s) {', '.join(others[:4])} drive no joint (a tendon, site or body): not counted")
        notes += more
    for note in notes + [f"MuJoCo warned: {w}" for w in said]:
        warnings.warn(f"{label}: {note}", CBKitWarning, stacklevel=2)
    return robot


def loop_end_names(frames, used: set) -> tuple:
    """A loop's end frames ``(name, body, pose)`` with each name made apart from ``used``
    (every body, site and end named so far: ``.loop`` appended until it is), which it
    then joins: the one naming rule of the MJCF and SDF importers' loop ends."""
    named = []
    for frame, body, pose in frames:
        while frame in used:
            frame += ".loop"
        used.add(frame)
        named.append((frame, body, pose))
    return tuple(named)


def with_loops(robot: Robot, closures: list, label: str, driven: list[str], source: str,
               home: str, guess: np.ndarray | None = None) -> tuple[Robot, list[str]]:
    """The tree with its loop closures (``Robot.loops``) and the joints ``driven`` (by the
    file's ``source``: MJCF's ``<actuator>``, Drake's actuators of an SDFormat file) as
    ``actuated`` (every joint when none is driven); one place for MJCF and SDFormat.

    ``closures``: ``(name, type, element, ((frame, ...), (frame, ...)))``, the frames
    already among ``robot.frames``. Refused, naming the file and the element
    (:class:`~cbkit.converters.bodies.RobotImportError`): a closure both of whose ends
    ride on one C-B link, a mechanism whose home pose (``home``, said in the message) does
    not assemble (its actuated values held, the passive ones solved from ``guess``, the
    home pose itself when None). Returns the robot and the notes that state the actuated
    joints."""
    from dataclasses import replace

    from cbkit.loops import AssemblyError, assemble
    from cbkit.errors import ModelError
    from cbkit.model import Loop

    elements = {nm: element for nm, _, element, _ in closures}
    loops = []
    for nm, kind, element, frames in closures:
        try:
            loops.append(Loop(nm, kind, frames=tuple(f for f, *_ in frames)))
        except ModelError as exc:
            raise RobotImportError(f"{label}: {element}: {exc.one_line()}") from None
    notes = [f"{elements[nm]} holds no rotation (torquescale 0): a point closure" for nm, kind, element, _ in closures
             if kind == "point" and element.startswith("<equality><weld>")]
    movable = {nm for nm, j in zip(robot.joint_names, robot.joints) if j.type.nvars and j.mimic is None
               and j.type is not JointType.X}
    actuated = [nm for nm in driven if nm in movable]
    if actuated and set(actuated) != movable:
        notes.append(f"actuated ({source}): {', '.join(actuated)}; the other {len(movable) - len(actuated)} "
                     f"joint(s) passive")
        chosen = tuple(actuated)
    else:
        notes.append(f"every joint actuated ({source}: " + ("every joint" if actuated else "none") + ")")
        chosen = None
    try:
        robot = replace(robot, loops=tuple(loops), actuated=chosen)
    except ModelError as exc:
        text = exc.one_line()
        element = next((elements[nm] for nm in elements if f"loop {nm!r}" in text), "a loop")
        raise RobotImportError(f"{label}: {element}: {text}") from None
    try:
        assemble(robot, robot.home[(list(range(7)) if robot.floating else []) + list(robot.actuated_variables)],
               guess=guess)
    except AssemblyError as exc:
        element = next((elements[nm] for nm in elements if f"loop {nm!r}" in str(exc)), "a loop")
        raise RobotImportError(f"{label}: {element}: the mechanism does not assemble at {home}: "
                               f"{exc.one_line()}") from None
    return robot, notes


# --- out -------------------------------------------------------------------------------

#: the comment that marks an MJCF cbkit wrote (``cbkit export`` replaces only those)
MJCF_MARK = "written by cbkit export (MJCF)"


def _g(v: float) -> str:
    return repr(float(v)) if v != 0 else "0"


def _vec(values) -> str:
    return " ".join(_g(v) for v in values)


def _wxyz(R: np.ndarray) -> list[float]:
    """A unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method)."""
    m = R
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    return q


def _place(el, T: np.ndarray) -> None:
    if np.abs(T[:3, 3]).max() > 0:
        el.set("pos", _vec(T[:3, 3]))
    if np.abs(T[:3, :3] - np.eye(3)).max() > 0:
        el.set("quat", _vec(_wxyz(T[:3, :3])))


def mjcf_joint_map(robot: Robot) -> list[tuple[str, int, float]]:
    """The MuJoCo joints :func:`to_mjcf` writes, in its order: ``(name, column,
    multiplier)``, each joint's value being ``multiplier * q_cb[column]`` plus a constant
    (its velocity ``multiplier * qd_cb[column]``), where ``column`` indexes cbkit's ``qd``
    (a free joint: its first entry; its six follow). The projection a test needs to hold
    the exported model's dynamics to cbkit's."""
    return [(nm, col, mult) for nm, col, mult, *_ in _joint_plan(robot)[0]]


def _names(robot: Robot) -> tuple[list[str], list[list[str]]]:
    """Body name per link and MuJoCo joint names per C-B joint (S: theta, phi, back)."""
    var_names = list(robot.variable_names)
    joint_vars: list[list[str]] = []
    k = 0
    for j in robot.joints:
        if j.mimic is not None:
            joint_vars.append([j.name or f"joint{len(joint_vars) + 1}"])
            continue
        if j.type is JointType.X:
            joint_vars.append([j.name or "root"])
            k += 7
            continue
        count = j.type.nvars
        names = var_names[k:k + count]
        k += count
        if j.type is JointType.S:
            names = names + [f"{names[1]}.back"]
        joint_vars.append(names)
    return list(robot.link_names), joint_vars


def _joint_plan(robot: Robot):
    """The MuJoCo joints in order with their cbkit column, multiplier and offset; and the
    couplings ``(follower, leader, multiplier, offset)`` as MuJoCo joint names."""
    _, joint_vars = _names(robot)
    col_of: dict[int, int] = {}
    col = 0
    for i, j in enumerate(robot.joints):
        if j.mimic is None and j.type.nvel:
            col_of[i] = col
            col += j.type.nvel
    plan, couple = [], []
    for i, j in enumerate(robot.joints):
        names = joint_vars[i]
        if j.type is JointType.F:
            continue
        if j.mimic is not None:
            leader = robot.joints[j.mimic.leader]
            plan.append((names[0], col_of[j.mimic.leader], j.mimic.multiplier, j.mimic.offset))
            couple.append((names[0], joint_vars[j.mimic.leader][0], j.mimic.multiplier, j.mimic.offset))
            del leader
        elif j.type is JointType.S:
            plan += [(names[0], col_of[i], 1.0, 0.0), (names[1], col_of[i] + 1, 1.0, 0.0),
                     (names[2], col_of[i] + 1, -1.0, 0.0)]
            couple.append((names[2], names[1], -1.0, 0.0))
        else:
            plan.append((names[0], col_of[i], 1.0, 0.0))
    return plan, couple


def to_mjcf(robot: Robot, *, limits: bool = False) -> str:
    """The robot as MJCF text MuJoCo compiles to the same dynamics (module docstring).

    Parameters
    ----------
    robot : Robot
    limits : bool
        Write each joint's limits as ``range`` with ``limited="true"`` (default: none, as
        no joint dynamics are asked for).

    Returns
    -------
    str
        One ``<mujoco>`` document: a body per C-B link (a massless link with one child in
        its child's body), named as the links, MuJoCo joints named as cbkit's variables
        (an S joint: ``<name>.theta``, ``<name>.phi`` and ``<name>.phi.back`` coupled to
        ``-phi``), every frame of ``robot.frames`` a site, the payload in the last link's
        inertial. MuJoCo's ``qpos`` of a floating base is ``x y z qw qx qy qz``.

    Raises
    ------
    MJCFExportError
        Names MuJoCo would refuse (a link named ``world``, two bodies or joints of one name);
        a universal (U) joint, which this writer does not write yet (its URDF export does).
    """
    for i, j in enumerate(robot.joints):
        if j.type is JointType.U:
            raise MJCFExportError(f"{robot.name}: joint {i + 1} ({j.name or robot.joint_names[i]}) is a universal (U) "
                                  "joint, which the MJCF export does not write yet (export it as URDF)")
    link_names, joint_vars = _names(robot)
    n = robot.n
    coms = com_in_body(robot)
    masses = [l.mass for l in robot.links]
    inertias = [l.inertia_matrix for l in robot.links]
    coms = [np.array(c) for c in coms]
    if robot.payload:  # a point mass at the end-effector point, rigidly on link n
        last = n - 1
        j = robot.joints[last]
        K = after_motion(j) if j.type is not JointType.S else shape_matrix(0, j.a, 0, 0, 0)
        p, m0, mp = K[:3, 3], masses[last], robot.payload
        c = (m0 * coms[last] + mp * p) / (m0 + mp)
        I = inertias[last].copy()
        for m, x in ((m0, coms[last]), (mp, p)):
            d = x - c
            I = I + m * (d @ d * np.eye(3) - np.outer(d, d))
        masses[last], coms[last], inertias[last] = m0 + mp, c, I
    for what, names in (("body", link_names), ("joint", [v for vs in joint_vars for v in vs])):
        seen = set()
        for nm in names:
            if nm in seen:
                raise MJCFExportError(f"{robot.name}: two {what}s would be named {nm!r} in MJCF")
            seen.add(nm)
    if "world" in link_names:
        raise MJCFExportError(f"{robot.name}: a link is named 'world', MuJoCo's name for its world body")

    children = {i: list(c) for i, c in enumerate(robot.children)}
    loop_frames, loop_eqs = _loop_equalities(robot)
    frames_on: dict[int, list] = {}
    for f in robot.frames + loop_frames:
        frames_on.setdefault(f.link, []).append(f)
    root = etree.Element("mujoco", model=robot.name)
    etree.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", fusestatic="false",
                     balanceinertia="false", autolimits="false")
    etree.SubElement(root, "option", gravity=f"0 0 {_g(-robot.gravity)}")
    world = etree.SubElement(root, "worldbody")
    for f in frames_on.get(BASE, []):
        _place(etree.SubElement(world, "site", name=f.name), f.matrix)

    def carries(i: int) -> bool:
        return masses[i] != 0.0 or bool(np.any(inertias[i])) or bool(frames_on.get(i))

    def joint(body_el, name: str, kind: str, O: np.ndarray, axis: int, lim) -> None:
        """A MuJoCo joint about axis ``axis`` (0 x, 1 y, 2 z) of the C-B frame at ``O`` in the
        body's (moved) frame; the offset O is the same after it (its motion is O R O^-1)."""
        el = etree.SubElement(body_el, "joint", name=name, type=kind, pos=_vec(O[:3, 3]), axis=_vec(O[:3, axis]))
        if limits and lim is not None:
            el.set("range", _vec(lim))
            el.set("limited", "true")

    def mass_and_sites(body_el, O: np.ndarray, i: int) -> None:
        for fr in frames_on.get(i, []):
            _place(etree.SubElement(body_el, "site", name=fr.name), O @ fr.matrix)
        if masses[i] == 0.0 and not np.any(inertias[i]):
            return
        R = O[:3, :3]
        I = R @ inertias[i] @ R.T
        body_el.insert(0, etree.Element("inertial", pos=_vec(R @ coms[i] + O[:3, 3]), mass=_g(masses[i]),
                                        fullinertia=_vec([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])))

    named = {(f.link, f.name): f.matrix for f in robot.frames}

    def write(i: int, parent_el, place: np.ndarray, W: np.ndarray | None = None):
        """Link i, and each massless link's only child after it, in one body placed at
        ``place @ W`` (``place``: link i's joint frame in the parent body's frame). ``O`` is
        the current C-B frame in the body's frame as its joints so far moved it: a joint
        about an axis of that frame leaves O as it is; only the constant parts of T_i
        change it. Mass and sites go on the body's last link only (the body's frame is the
        one its last joint leaves), so a link carrying either ends the body. ``W`` puts the
        body's frame on the frame named as its last link where there is one (an imported
        link's own frame: a URDF link's, an MJCF body's), found by a first pass
        (``W=None``) that writes nothing and returns that frame in the body's."""
        dry = W is None
        body = etree.Element("body") if dry else etree.SubElement(parent_el, "body")
        if not dry:
            _place(body, place @ W)
        O, at = (np.eye(4) if dry else np.linalg.inv(W)), i
        while True:
            body.set("name", link_names[at])  # named as its last link, which carries its mass
            jt, names = robot.joints[at], joint_vars[at]
            if jt.type is JointType.X:
                etree.SubElement(body, "freejoint", name=names[0])
            elif jt.type is JointType.R:
                joint(body, names[0], "hinge", O, 2, jt.limits)
            elif jt.type is JointType.P:
                O = O @ shape_matrix(jt.theta, 0, 0, 0, 0)
                joint(body, names[0], "slide", O, 2, jt.limits)
            elif jt.type is JointType.S:
                joint(body, names[0], "hinge", O, 2, jt.limits)
                joint(body, names[1], "hinge", O, 1, jt.phi_limits)
            ends = carries(at)
            if dry and (ends or jt.type is JointType.S or len(children.get(at, [])) != 1
                        or robot.joints[children[at][0]].type is JointType.X):
                own = named.get((at, link_names[at]))  # the body's frame: link at's body frame, or its named frame
                return np.eye(4) if robot.joints[i].type is JointType.X or own is None else O @ own
            if ends:
                mass_and_sites(body, O, at)
            if jt.type is JointType.S:  # the tip: Tz(a), then -phi about y (coupled), then Rx(alpha) Ry(beta)
                O = O @ shape_matrix(0, jt.a, 0, 0, 0)
                if ends:  # the body's frame is link i's: the -phi joint needs a body of its own
                    body = etree.SubElement(body, "body", name=f"{link_names[at]}.tip")
                    _place(body, O)
                    O = np.eye(4)
                lim = None if jt.phi_limits is None else (-jt.phi_limits[1], -jt.phi_limits[0])
                joint(body, names[2], "hinge", O, 1, lim)
                O = O @ shape_matrix(0, 0, 0, jt.alpha, jt.beta)
                ends = False
            else:
                O = O @ after_motion(jt)
            kids = children.get(at, [])
            if not ends and len(kids) == 1 and robot.joints[kids[0]].type is not JointType.X:
                at = kids[0]
                continue
            for c in kids:
                write(c, body, O, write(c, None, O))
            return None

    for i in range(n):
        if robot.parents[i] == BASE:
            write(i, world, np.eye(4), write(i, None, np.eye(4)))
    _, couple = _joint_plan(robot)
    if couple or loop_eqs:
        eq = etree.SubElement(root, "equality")
        for follower, leader, mult, off in couple:
            etree.SubElement(eq, "joint", name=f"{follower}.coupling", joint1=follower, joint2=leader,
                             polycoef=f"{_g(off)} {_g(mult)} 0 0 0")
        for tag, attrib in loop_eqs:
            etree.SubElement(eq, tag, **attrib)
    return etree.tostring(root, pretty_print=True, encoding="unicode")


#: [m] a hinge loop's second pair of sites, this far along the two frames' common z axis
HINGE_ARM = 1.0


def _loop_equalities(robot: Robot):
    """The loops as MuJoCo equalities: the sites they need beyond ``robot.frames`` (a loop
    frame that is a link name: a site ``<link>.loop_site`` at the link's frame) and each
    loop's ``(tag, attributes)``, named as the loop: ``point`` a ``connect`` between the two
    frames' sites, ``weld`` a ``weld``, ``hinge`` two ``connect`` (``<loop>`` at the
    origins, ``<loop>.axis`` between the sites :data:`HINGE_ARM` along each frame's z: the
    origins and the axes coincide), ``coupling`` a ``joint`` equality ``q_b = offset +
    ratio q_a`` (polycoef; both joints' reference positions are 0). ``distance`` is refused:
    MuJoCo 3 removed its ``distance`` equality."""
    from cbkit.kinematics import resolve_frame
    from cbkit.model import Frame

    names = {f.name for f in robot.frames}
    extra, sites, eqs = [], {}, []

    def site(f: str) -> str:
        if f not in names and f not in sites:
            sites[f] = f"{f}.loop_site"
            extra.append(Frame(sites[f], robot.link_names.index(f)))
        return sites.get(f, f)

    for loop in robot.loops:
        if loop.type == "distance":
            raise MJCFExportError(f"{robot.name}: loop {loop.name!r}: MuJoCo 3 removed the distance equality; a "
                                  "distance loop cannot be written to MJCF (model the rod as a body with point loops)")
        if loop.type == "coupling":
            a, b = loop.joints
            eqs.append(("joint", {"name": loop.name, "joint1": b, "joint2": a,
                                  "polycoef": f"{_g(loop.offset)} {_g(loop.ratio)} 0 0 0"}))
            continue
        s1, s2 = (site(f) for f in loop.frames)
        eqs.append(("weld" if loop.type == "weld" else "connect", {"name": loop.name, "site1": s1, "site2": s2}))
        if loop.type == "hinge":
            arm = np.eye(4)
            arm[2, 3] = HINGE_ARM
            ends = []
            for k, f in enumerate(loop.frames):
                _, link, pose = resolve_frame(robot, f)
                ends.append(f"{loop.name}.axis{k + 1}")
                extra.append(Frame(ends[-1], link, tuple((pose @ arm).ravel().tolist())))
            eqs.append(("connect", {"name": f"{loop.name}.axis", "site1": ends[0], "site2": ends[1]}))
    return tuple(extra), eqs


def write_mjcf(robot: Robot, path, *, force: bool = False, limits: bool = False) -> Path:
    """Write :func:`to_mjcf` of the robot to ``path``, complete or not at all: after MuJoCo
    compiled it (a model MuJoCo refuses is never written).

    An existing file is replaced only if cbkit wrote it (it carries :data:`MJCF_MARK`) or
    ``force``; a symbolic link is never written through, a device or a pipe never written.

    Raises
    ------
    MJCFExportError
    """
    from cbkit.files import carries_mark, write_text_atomic

    path = Path(path)
    if path.is_symlink():
        raise MJCFExportError(f"{path}: is a symbolic link; cbkit does not write through links")
    if path.exists() and not path.is_file():
        raise MJCFExportError(f"{path}: not a regular file; cbkit writes MJCF files only (give '-o -' for stdout)")
    if path.exists() and not force and not carries_mark(path, MJCF_MARK):
        raise MJCFExportError(f"{path}: exists and was not written by cbkit; give --force to replace it")
    text = to_mjcf(robot, limits=limits)
    check_compiles(text, robot.name)
    text = f"<!-- {MJCF_MARK} {robot.name!r} -->\n" + text
    return write_text_atomic(path, text)


def check_compiles(text: str, label: str) -> None:
    """MuJoCo compiles ``text``, or :class:`MJCFExportError` with its message."""
    try:
        mujoco = _mujoco()
    except MJCFImportError as exc:
        raise MJCFExportError(str(exc)) from None
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda message: None)
    try:
        mujoco.MjModel.from_xml_string(text)
    except Exception as exc:
        raise MJCFExportError(f"{label}: MuJoCo refuses the MJCF written: {' '.join(str(exc).split())}") from None
    finally:
        mujoco.set_mju_user_warning(previous)
