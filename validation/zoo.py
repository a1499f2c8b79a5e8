"""The table of public robot models (``docs/zoo.md``): every URDF of example-robot-data and
of PyBullet's bundled data (``pybullet_data``) that describes a robot (a movable joint at
least), whole, floating where it is a tree (it branches) and fixed where it is a chain,
and every MJCF model of pybullet_data and Gymnasium (whole, floating as the file says),
through every installed engine and C-B (the model imported whole), normalised and
``--as-loaded``.

    python -m cbkit.validation.zoo [--jobs 2] [--states 20] [--output docs/zoo.md] [--match TEXT] [--json FILE]

The models come from :data:`MODEL_LISTS`, functions that each yield ``(label, path,
format)``; a format joins the table with its list there and its comparison options in
:data:`FORMATS` (a model of a format without them is a row "not compared", saying so).
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

from .compare import AGREE, DISAGREE, THREAD_VARIABLES, compare_many, one_thread_per_worker, row_verdict
from .engines import read_urdf

__all__ = ["zoo_models", "zoo_sources", "zoo_markdown", "urdf_models", "sdf_models", "sdf_row", "MODEL_LISTS", "FORMATS", "duplicates",
           "one_thread_per_worker", "main"]


def _collections() -> list[tuple[str, Path]]:
    """``(short name, folder)`` of the installed collections of public models."""
    from importlib import metadata

    roots = []
    try:
        dist = metadata.distribution("example-robot-data")
        roots.append(("erd", Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))))
    except metadata.PackageNotFoundError:
        pass
    try:
        import pybullet_data

        roots.append(("pybullet_data", Path(pybullet_data.getDataPath())))
    except ImportError:
        pass
    return roots


def urdf_models() -> Iterator[tuple[str, Path, str]]:
    """``(label, path, "urdf")`` of every URDF of the collections with a movable joint in
    its text (a cheap filter, no parse), sorted within each collection."""
    for short, root in _collections():
        for path in sorted(root.rglob("*.urdf")):
            text = path.read_text(errors="replace")
            if any(f'type="{t}"' in text for t in ("revolute", "continuous", "prismatic")):
                yield f"{short}: {path.relative_to(root).as_posix()}", path, "urdf"


def mjcf_models() -> Iterator[tuple[str, Path, str]]:
    """``(label, path, "mjcf")`` of every MJCF model pybullet_data and Gymnasium ship
    (:func:`cbkit.converters.shipped_models.mjcf_model_files`) with a joint that is not
    free in its text (a cheap filter, no compile: a lone free body is no robot), labelled
    ``pybullet_data: mjcf/<file>`` and ``gymnasium: <file>``."""
    import re

    from cbkit.converters.shipped_models import mjcf_model_files

    movable = re.compile(r"<joint\b(?![^>]*\btype\s*=\s*[\"']free)[^>]*>")
    for source, path in mjcf_model_files():
        if movable.search(path.read_text(errors="replace")):
            yield f"{source}: {'mjcf/' if source == 'pybullet_data' else ''}{path.name}", path, "mjcf"


#: an SDFormat joint that moves (a cheap filter on the text, as for URDF)
_SDF_MOVING = r"<joint\b[^>]*\btype\s*=\s*[\"'](revolute|revolute2|prismatic|continuous|ball|universal|screw|gearbox)"


def sdf_models() -> Iterator[tuple[str, Path, str]]:
    """``(label, path, "sdf")`` of every SDFormat file of the collections with a moving
    joint in its text (worlds of static shapes are no robot), sorted within each."""
    import re

    moving = re.compile(_SDF_MOVING)
    for short, root in _collections():
        for path in sorted(root.rglob("*.sdf")):
            if moving.search(path.read_text(errors="replace")):
                yield f"{short}: {path.relative_to(root).as_posix()}", path, "sdf"


#: the zoo's model lists, one function per format, each yielding ``(label, path, format)``
#: (another format's loader appends its own)
MODEL_LISTS: list = [urdf_models, mjcf_models, sdf_models]


def zoo_models() -> Iterator[tuple[str, Path, str]]:
    """Every model of :data:`MODEL_LISTS`, in their order."""
    for models in MODEL_LISTS:
        yield from models()


def _urdf_options(path: Path) -> dict:
    """How the zoo compares a URDF: whole, floating where it is a tree (:func:`_is_tree`);
    ``{"error": ...}`` where the file cannot be read as URDF at all."""
    from cbkit.errors import CBKitError

    try:
        model = read_urdf(path, whole=True)
    except CBKitError as exc:
        return {"error": exc.one_line()}
    return {"whole": True, "floating": _is_tree(model)}


def _mjcf_options(path: Path) -> dict:
    """How the zoo compares an MJCF: whole, floating as the file says (every installed
    engine with an MJCF reader: :func:`~cbkit.validation.compare.compare_urdf` leaves
    PyBullet out and says why); ``{"error": ...}`` where the engines' model cannot be
    read (MuJoCo's compiler, cbkit's reader, refuses the file)."""
    from cbkit.errors import CBKitError

    from .engines import read_mjcf

    try:
        model = read_mjcf(path)
    except CBKitError as exc:
        return {"error": exc.one_line()}
    return {"whole": True, "floating": model.floats}


#: per format, ``(options of a model, the comparison of many models with their options)``
#: (the comparison takes compare_many's arguments)
def _compare_models(*args, **kwargs) -> list:
    """:func:`~cbkit.validation.compare.compare_many` (looked up at each call): URDF and MJCF
    alike, so that both run in one pool (each worker starts once)."""
    return compare_many(*args, **kwargs)


def _sdf_options(path: Path) -> dict:
    """An SDFormat file is compared whole, floating where its file leaves a link free (as
    Drake's ``Finalize`` floats it); both readers run in the comparison (:func:`sdf_row`)."""
    return {"whole": True}


#: the compared quantities of an SDF row: (label, tolerance key)
SDF_QUANTITIES = (("tau", "tau"), ("M", "mass_matrix"), ("g", "gravity"))


def _drake_sdf(path: Path):
    """Drake's own reading of an SDFormat file, as an engine holds it: its parser, then
    ``Finalize`` (which floats a link no joint holds); Drake's log silenced meanwhile
    (its warnings are its parser's, not a refusal)."""
    import logging

    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    logger = logging.getLogger("drake")
    level = logger.level
    logger.setLevel(logging.CRITICAL)
    try:
        plant = MultibodyPlant(0.0)
        Parser(plant).AddModels(str(path))
        plant.Finalize()
    finally:
        logger.setLevel(level)
    return plant


def _drake_sdf_terms(robot, plant, q, qd, qdd) -> dict:
    """Drake's tau, M and g at cbkit's states, in cbkit's variables: Drake's joints by the
    names cbkit's variables carry, a free root through Drake's layout
    (:func:`~cbkit.validation.engines.layouts.engine_base_state`; ``M = T^T M_e T``,
    ``tau = T^T tau_e``)."""
    import numpy as np

    from cbkit.errors import EngineError
    from pydrake.multibody.tree import MultibodyForces

    from .engines.layouts import base_velocity_map, engine_base_state

    k0, v0 = (7, 6) if robot.floating else (0, 0)
    joints = []
    for name in robot.variable_names[k0:]:
        if not plant.HasJointNamed(name):
            raise EngineError(f"Drake's plant has no joint {name!r} (cbkit's variable)")
        joints.append(plant.GetJointByName(name))
    qi, vi = [j.position_start() for j in joints], [j.velocity_start() for j in joints]
    free = sorted(plant.GetFloatingBaseBodies())
    if len(free) != (1 if robot.floating else 0) or plant.num_positions() != robot.nq or \
            plant.num_velocities() != robot.nv:
        raise EngineError(f"Drake's plant has {plant.num_positions()} positions, {plant.num_velocities()} velocities "
                          f"and {len(free)} free bodies; cbkit's robot {robot.nq}, {robot.nv} and "
                          f"{1 if robot.floating else 0}")
    if free:
        body = plant.get_body(free[0])
        fq, fv = body.floating_positions_start(), body.floating_velocities_start_in_v()
        order = list(range(fv, fv + 6)) + vi
    else:
        order = vi
    ctx = plant.CreateDefaultContext()
    forces = MultibodyForces(plant)
    n = len(q)
    out = {"tau": np.empty((n, robot.nv)), "M": np.empty((n, robot.nv, robot.nv)), "g": np.empty((n, robot.nv))}
    for s in range(n):
        qe, ve, ae = np.zeros(plant.num_positions()), np.zeros(robot.nv), np.zeros(robot.nv)
        qe[qi], ve[vi], ae[vi] = q[s, k0:], qd[s, v0:], qdd[s, v0:]
        Tf = np.eye(robot.nv)
        if free:
            qe[fq:fq + 7], ve[fv:fv + 6], ae[fv:fv + 6] = engine_base_state("drake", q[s, :7], qd[s, :6], qdd[s, :6])
            Tf[:6, :6] = base_velocity_map("drake", q[s, :7])
        plant.SetPositions(ctx, qe)
        plant.SetVelocities(ctx, ve)
        g_e = plant.CalcGravityGeneralizedForces(ctx)
        tau_e = plant.CalcInverseDynamics(ctx, ae, forces) - g_e
        M_e = plant.CalcMassMatrix(ctx)[np.ix_(order, order)]
        out["M"][s] = Tf.T @ M_e @ Tf
        out["tau"][s] = Tf.T @ tau_e[order]
        out["g"][s] = Tf.T @ -g_e[order]
    return out


def sdf_row(path, states: int = 20, seed: int = 0) -> dict:
    """One SDFormat file through cbkit (:func:`cbkit.converters.sdf.from_sdf`) and Drake
    (its parser and ``Finalize``: :func:`_drake_sdf`), as a row of the many-files table
    (:func:`~cbkit.validation.compare.comparison_summary`'s keys): a party that cannot
    read it is ``refused`` with its reason (the row is then "not compared", never
    "agree"); where both read it, tau, M and g on ``states`` seeded states (cbkit's
    :func:`~cbkit.randomize.random_states`) with the validation's metric and tolerances,
    each quantity beyond tolerance (a non-finite error included) ``unexplained``."""
    import time
    import warnings

    import numpy as np

    from cbkit.errors import CBKitError, CBKitWarning
    from cbkit.randomize import random_states
    from cbkit.rigid_body import all_terms

    from .compare import AGREE, DISAGREE, NOT_COMPARED
    from .suite import robot_floors, scaled_error
    from .tolerances import tolerance, within

    start = time.perf_counter()
    path = Path(path)
    refused: dict = {}
    robot = plant = None
    try:
        from cbkit.converters.sdf import from_sdf

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CBKitWarning)
            robot = from_sdf(path)
    except CBKitError as exc:
        refused["cbkit"] = exc.one_line()
    try:
        plant = _drake_sdf(path)
    except ImportError as exc:
        refused["drake"] = f"not installed ({exc})"
    except Exception as exc:  # Drake's parser raises RuntimeError with its message and the line
        refused["drake"] = " ".join(str(exc).split())
    row = {"urdf": str(path), "agree": False, "verdict": NOT_COMPARED, "pairs": {}, "refused": refused,
           "unexplained": [], "skipped": [], "go_on": ""}
    if robot is not None and plant is not None:
        try:
            q, qd, qdd = random_states(robot, states, seed)
            with np.errstate(all="ignore"):
                mine = all_terms(robot, q, qd, qdd)
                theirs = _drake_sdf_terms(robot, plant, q, qd, qdd)
        except CBKitError as exc:
            refused["drake"] = exc.one_line()
        else:
            ours = {"tau": mine.tau, "M": mine.mass_matrix, "g": mine.gravity}
            floors = robot_floors(robot)
            row["errors"] = {"cbkit vs drake": {}}
            row["floating"] = bool(robot.floating)
            for label, key in SDF_QUANTITIES:
                _, rel = scaled_error(theirs[label], ours[label], floors[key])
                worst = float(np.max(np.where(np.isfinite(rel), rel, np.inf)))
                row["errors"]["cbkit vs drake"][label] = worst
                if not np.all(within(rel, tolerance(key))):
                    row["unexplained"].append({"pair": "cbkit vs drake", "quantity": label, "error": worst})
            bad = [u["quantity"] for u in row["unexplained"]]
            row["pairs"]["cbkit vs drake"] = ("disagree: " + ", ".join(f"unexplained {b}" for b in bad)) if bad \
                else "agree"
            row["agree"] = not bad and not refused
            row["verdict"] = DISAGREE if bad else (AGREE if not refused else NOT_COMPARED)
    row["seconds"] = time.perf_counter() - start
    return row


def _compare_sdf(tasks, jobs: int = 1, options=None, states: int = 20, **_) -> list:
    """:func:`sdf_row` of each file, in the engine worker process
    (:func:`~cbkit.validation.engines.isolated.run_isolated`: a Drake abort ends that
    process, not the zoo; the file's row then says so). No normalisation applies (Drake's
    inverse dynamics and mass matrix hold no damping, armature or limit): a file's row as
    loaded is its normalised one; each file is compared once."""
    from cbkit.errors import EngineError

    from .engines.isolated import WorkerUnavailable, run_isolated

    from cbkit.validation import zoo  # by its importable name: run as ``python -m``, this module is __main__

    done: dict = {}
    out = []
    for t in tasks:
        key = str(t)
        if key not in done:
            try:
                done[key] = run_isolated(zoo.sdf_row, key, states, what="drake")
            except WorkerUnavailable:
                done[key] = zoo.sdf_row(key, states)
            except EngineError as exc:
                done[key] = {"urdf": key, "agree": False, "pairs": {}, "refused": {}, "skipped": [], "go_on": "",
                             "error": f"the comparison's worker process failed on it: {exc.one_line()}"}
        out.append(dict(done[key]))
    return out


FORMATS: dict = {"urdf": (_urdf_options, _compare_models), "mjcf": (_mjcf_options, _compare_models),
                 "sdf": (_sdf_options, _compare_sdf)}


def zoo_sources(models=None) -> dict[str, dict]:
    """``{path: compare options}`` of the zoo's models (:func:`zoo_models`, or ``models``):
    for a URDF ``floating`` where it is a tree, a fixed whole model for a chain; a model
    that cannot be read, or of a format the zoo cannot compare yet, gets ``{"error": ...}``
    (its row is "not compared", with that reason)."""
    out = {}
    for label, path, fmt in (zoo_models() if models is None else models):
        if fmt not in FORMATS:
            out[str(path)] = {"error": f"{label}: the zoo has no comparison of {fmt} models"}
            continue
        out[str(path)] = FORMATS[fmt][0](Path(path))
    return out


def _is_tree(model) -> bool:
    """The movable joints branch: the leaves hang from two different last movable joints
    (a UR5's ee_link and tool0 hang from wrist_3: a chain). A root named ``world`` is
    fixed by its name."""
    if model.root == "world":
        return False
    parents = {j.parent for j in model.joints.values()}
    parent_of = {j.child: j for j in model.joints.values()}
    last = set()
    for leaf in (l for l in model.links if l not in parents):
        at = leaf
        while at in parent_of and parent_of[at].type not in ("revolute", "continuous", "prismatic"):
            at = parent_of[at].parent
        if at in parent_of:
            last.add(parent_of[at].name)
    return len(last) > 1


def _short(path: str) -> str:
    for marker in ("example-robot-data/robots/", "pybullet_data/"):
        if marker in path:
            return ("erd: " if marker.startswith("example") else "pybullet_data: ") + path.split(marker, 1)[1]
    return path


def _reason(text: str) -> str:
    """A refusal without the file's path and the engine's name (the row and column say them)."""
    import re

    text = re.sub(r"^\w+: ", "", text)
    text = re.sub(r"(cannot load )?/\S+?\.(urdf|xml|sdf):? ?", "", text)
    return text.strip()


def _cause_keys(row: dict) -> list[str]:
    """The causes of a row's disagreements, one key each: a finding's element, or
    ``unexplained <quantity>`` for a quantity nothing explains (in any pair)."""
    return sorted({c.strip() for v in row.get("pairs", {}).values() if v.startswith("disagree")
                   for c in v.split(":", 1)[1].split(",")}, key=lambda c: (not c.startswith("unexplained"), c))


def _causes(row: dict) -> list[str]:
    """The causes of a row's disagreements: every unexplained quantity first, with its
    pairs and errors (never hidden by another quantity's named cause), then the named
    causes."""
    keys = _cause_keys(row)
    named = [k for k in keys if not k.startswith("unexplained")]
    unexplained = row.get("unexplained")
    if not unexplained:  # a row without the list: the pairs' keys name the quantities
        return keys
    by_quantity: dict = {}
    for u in unexplained:
        by_quantity.setdefault(u["quantity"], []).append(f"{u['pair']} {u['error']:.1e}")
    return [f"unexplained {q} ({', '.join(v)})" for q, v in by_quantity.items()] + named


def _refusals(row: dict) -> list[str]:
    """Who could not load the model and why, cbkit included (it is a party)."""
    if "error" in row:
        return [f"cbkit: {_reason(row['error'])}"]
    return [f"{k}: {_reason(v)}" for k, v in sorted(row.get("refused", {}).items(), key=lambda kv: kv[0] != "cbkit")]


def _verdict(row: dict) -> tuple[str, list[str]]:
    """``agree``, ``disagree`` (the causes, then who could not load it) or ``not compared``
    (``not loaded by X: why`` for each party X that refused it): the verdict of ``cbkit compare``
    (:func:`~cbkit.validation.compare.row_verdict`), so that a model cbkit refuses while
    the engines agree is ``not compared``, never ``agree``."""
    verdict = row_verdict(row)
    if verdict == AGREE:
        return "agree", []
    causes, refused = _causes(row), _refusals(row)
    if verdict == DISAGREE:
        return "disagree", causes + [f"not loaded by {r}" for r in refused]
    return "not compared", [f"not loaded by {r}" for r in refused] or ["fewer than two parties computed"]


#: what was investigated on the way to this table (kept with the generator, so that the page
#: it writes always carries it)
NOTES = """## What was investigated

* Found by this table and fixed in the adapters (each now has a test): PyBullet's
  floating-base `calculateInverseDynamics` composes the base quaternion's roll, pitch,
  yaw as Rx Ry Rz and loses the orientation near a pitch of 90 degrees (G1's g was off by
  0.26 at the identity; the adapter passes the identity and rotates gravity); cbkit's own
  PyBullet Jacobian and axis reader took `<transmission>` joint references for joints
  (J off by 1.4 on SO-101 and Talos); Drake aborts the whole process on a joint whose
  lower limit is above its upper one (a C++ assertion, which also broke the process pool:
  the adapter removes those limits, and a killed worker's file is retried alone); Drake
  refuses two transmissions with one actuator name (the xArm files; transmissions are
  dropped when the joint dynamics are normalised).
* `not_positive_definite`, `triangle_inequality`, `massless_with_inertia`: the files'
  own inertias, which each engine replaces or refuses its own way (MuJoCo refuses an
  inertia without positive eigenvalues: those models are "not loaded" by MuJoCo).
* `mujoco_repair`: massless moving links (fingers, sensor frames) that MuJoCo refuses,
  given the least it accepts; on a floating humanoid that moves MuJoCo's answers by more
  than the tolerances.
* `engine_failure`: non-finite qdd where M is singular (a massless leaf on a joint), named
  with the massless link.
* PyBullet cannot float a root of mass 0 (it makes such a base fixed): "not loaded" by
  PyBullet with that reason; MuJoCo and Drake cannot float a root named `world`.
* `fused_root` (as loaded): MuJoCo's URDF defaults fuse a static root into the world body
  (`fusestatic`); the adapter reads its frame as the world's. These rows said "not loaded
  by mujoco: no body 'base_link'" (15 of them) although MuJoCo had loaded the file.
* The nine files a strict XML reading refused while urdfdom reads them (six minitaur files
  declared `<?xml version="0.0" ?>`, `diff_ring.urdf`'s declaration after a comment,
  `iris.urdf`'s +-1e16 rad limits, `cube_no_rotation.urdf`'s lower limits above the upper)
  are read by C-B now, so their rows compare C-B too.
* `cube_no_rotation.urdf`'s FD disagreements are left unexplained on purpose: at rest the
  parties' qdd are rounding noise (1e-15 against 1e-31 rad/s^2), judged against an
  acceleration floor of 1e-300 because the robot has no length (every origin and centre of
  mass at zero: `validation/suite.py`, `metric_floors`). Its `engine_failure` is
  Pinocchio's d/dt(J) qd of 4e+284 at one state.
* Time: the run was 25 min on this machine; profiled, 63 % of it was PyBullet's
  floating-base Jacobians (every `getLinkState` recomputing the forward kinematics, every
  state set again for each Jacobian link, numpy's cross product on 3-vectors), fixed in the
  adapter and in `Engine.jacobian`; Talos, UR5 and minitaur in both modes went from 275 s to
  58 s. Then (profiled again, Tiago dual alone: 41 s wall, 19 CPU s) most of what remained
  was numpy's OpenBLAS running two threads in each of the two workers on two shared cores:
  its threads only waited on each other (one 110 x 110 solve and product, 0.05 s alone, took
  0.4 to 2.4 s under the other jobs' load). Each worker now computes on one thread
  (`one_thread_per_worker`: OpenBLAS, OpenMP, numba); Tiago dual alone 15 s. On 11 models
  (Tiago dual, Talos, iCub, UR5, solo12, A1, ANYmal B and C, KUKA, two MJCF humanoids and
  an ant) with `--jobs 2`, interleaved runs at a load average of 8 to 12: before 807 and 464
  s wall, 141 and 106 CPU s; after 167 and 177 s wall, 30 and 35 CPU s. The whole zoo (155
  models) back to back at a load average of 3.5 to 5: before 320 s wall, 219 CPU s; after
  148 s wall, 145 CPU s. A file with another's bytes would be compared once (none here).
  The minute the issue asks for is not reached on this machine: the wall time is also the
  other jobs' (2 to 12 runnable processes on two cores this evening), a worker recompiles
  the kernels when another process edited them, and the CPU time is now the engines' own
  per-state calls and loads.
* As loaded, no model agrees: PyBullet's inertia from collision shapes alone moves every
  model with an inertia (and MuJoCo's limit forces, Drake's damping where the file has
  them)."""


#: what the MJCF rows are and what was found on them (with the generator, as NOTES)
MJCF_NOTES = """## The MJCF models

Each MJCF file is read by cbkit with MuJoCo's own compiler (`from_mjcf`), and by each engine with
its own parser: MuJoCo `MjModel.from_xml_path` (the same compiler as cbkit's reader, so
cbkit vs mujoco checks cbkit's computation on one reading, not the reading: the finding
`mjcf_reader` on every row), Pinocchio `buildModelFromMJCF` and Drake `Parser.AddModels`
(the independent readers). PyBullet's `loadMJCF` is its own partial importer, which the
adapter does not read MJCF through (`pybullet_mjcf`; what it reads and drops of each model:
"PyBullet's MJCF reader" below). The normalisation zeroes the
armature in every engine (cbkit's reading has none: `armature`), turns MuJoCo's
constraints, springs, dampers and actuators off, and recomputes MuJoCo's derived constants
(`mj_setConst`). Causes found on these files, each measured on a minimal file in
`tests/test_engines_mjcf.py`:

* `drake_joint_order`: Drake's MJCF parser places a body with several joints after its
  earlier joints, so a hinge before the body's last joint turns about the parent's origin
  instead of its anchor (the humanoids: every quantity of Drake's moves);
* `pinocchio_world_weld`: Pinocchio's MJCF parser welds a jointless body of the world at
  the world's origin (pybullet_data's humanoids and ant: frames 1.4 or 0.75 m lower,
  dynamics unchanged);
* `mjcf_mass`: a parser's total mass differs from MuJoCo's compiler's, with both numbers:
  half cheetah's `settotalmass="14"` (MuJoCo scales the geoms' 21.2 kg to 14 kg; Pinocchio
  and Drake ignore it), the swimmer (Pinocchio computes no mass from its geoms);
* Pinocchio's parser reads only the first body tree of `<worldbody>` (reacher's and
  pusher's targets are other trees): not loaded by Pinocchio, naming the joints it lacks;
* refused by MuJoCo's compiler (so by cbkit): pybullet_data's files written for old MuJoCo
  (global coordinates, `type="fixed"`, missing materials and tendons), which no current
  MuJoCo reads; a gravity not along -Z (the inverted double pendulum's 1e-5 m/s^2 along X)
  is refused by cbkit, compared by the engines."""


#: what the SDF rows are (with the generator, as NOTES)
SDF_NOTES = """## The SDFormat models

Each SDFormat file with a moving joint (example-robot-data's Cassie files, pybullet_data's
grippers and KUKA files) is read by cbkit (`from_sdf`, `load_robot("x.sdf")`: Drake's parser
without `Finalize`, its bodies and joints turned into a C-B tree) and by Drake as an engine
(`Parser.AddModels`, then `Finalize`, which floats a link no joint holds). Where both read it,
tau, M and g are compared on 20 seeded states (a free link through Drake's floating layout).
As cbkit reads SDFormat with Drake's parser, a file Drake's parser refuses is refused by
both with Drake's message, and cbkit vs Drake checks cbkit's conversion of Drake's reading
and its computation, not the reading. Drake models no loop (its `Finalize` refuses Cassie's
rods: "not loaded by drake"); cbkit reads the loops as loop closures where its importer does.
No normalisation applies (Drake's inverse dynamics and mass matrix hold no damping, armature
or limit): a file's as-loaded row is its normalised one."""


def zoo_markdown(rows: dict, seconds: float, jobs: int, states: int, cpu: float | None = None,
                 load: tuple | None = None) -> str:
    """The page: counts, then one row per model with both verdicts and their causes.
    ``cpu``: the run's CPU seconds (its processes' and their children's); ``load``: the
    machine's 1-minute load average at the start and at the end (other jobs share it)."""
    timing = f"{seconds / 60:.1f} min" + (f", {cpu:.0f} CPU s" if cpu is not None else "") + \
        f" with --jobs {jobs} on a shared 2-core machine" + (
            f", load average {load[0]:.1f} at the start and {load[1]:.1f} at the end" if load else "")
    counts = {mode: Counter(_verdict(r[mode])[0] for r in rows.values()) for mode in ("normalised", "as loaded")}
    by_cause = Counter(c for r in rows.values() for c in _cause_keys(r["normalised"]))
    by_reason = Counter(x[:110] for r in rows.values() for x in _refusals(r["normalised"]))
    formats = Counter(r.get("format", "urdf") for r in rows.values())
    lines = ["# The public robot models through every engine", "",
             "Every URDF and SDFormat file of example-robot-data and pybullet_data and every MJCF model of "
             "pybullet_data and Gymnasium, "
             f"with a movable joint: {len(rows)} models, {' and '.join(f'{v} {k.upper()}' for k, v in sorted(formats.items()))}; "
             "whole (every link or body), a URDF floating where the model is a tree, an MJCF as its file says, through "
             "Pinocchio, MuJoCo, Drake and PyBullet (those installed; PyBullet reads no MJCF here; an SDFormat file "
             "through Drake), "
             f"{states} seeded states each, normalised and `--as-loaded`. Regenerate with "
             f"`python -m cbkit.validation.zoo --jobs {jobs}` ({timing}). C-B is a party: each URDF imported whole by `from_urdf` (floating where it is a tree), "
             "each MJCF by `from_mjcf`.", "",
             "A model **agrees** when every party loaded it, C-B included, and every pair agrees within tolerance on "
             "every quantity (a non-finite error never does); **disagree** when any pair differs beyond tolerance, "
             "each unexplained quantity named with its pairs and errors; **not compared** when a party could not "
             "load it (C-B refusing a file the engines agree on is not compared, not agreeing). Identical findings "
             "are one line with the joints they name (docs/engines.md, \"Verdicts\").", "",
             "| | agree | disagree | not compared |", "|---|---|---|---|"]
    for mode, c in counts.items():
        lines.append(f"| {mode} | {c['agree']} | {c['disagree']} | {c['not compared']} |")
    if len(formats) > 1:
        lines += ["", "| format | mode | agree | disagree | not compared |", "|---|---|---|---|---|"]
        for fmt in sorted(formats):
            for mode in ("normalised", "as loaded"):
                c = Counter(_verdict(r[mode])[0] for r in rows.values() if r.get("format", "urdf") == fmt)
                lines.append(f"| {fmt} | {mode} | {c['agree']} | {c['disagree']} | {c['not compared']} |")
    same = sorted((r["label"], r["same_as"]) for r in rows.values() if r.get("same_as"))
    lines += ["", "Files with the same bytes as another (SHA-256; compared once, each row repeats its original's "
              "verdicts): " + ("; ".join(f"{a} = {b}" for a, b in same) or "none") + "."]
    lines += ["", "Causes of the normalised disagreements (models): "
              + (", ".join(f"`{k}` {v}" for k, v in by_cause.most_common()) or "none") + ".", "",
              "Why an engine did not load a model (normalised; models): "
              + ("; ".join(f"{k} ({v})" for k, v in by_reason.most_common()) or "none") + ".", "",
              NOTES, ""]
    if "sdf" in formats:
        sd = [r for r in rows.values() if r.get("format") == "sdf"]
        sd_counts = Counter(_verdict(r["normalised"])[0] for r in sd)
        sd_reasons = Counter(x[:110] for r in sd for x in _refusals(r["normalised"]))
        lines += [SDF_NOTES, "",
                  f"The {len(sd)} SDFormat files: {sd_counts['agree']} agree, {sd_counts['disagree']} disagree, "
                  f"{sd_counts['not compared']} not compared.", "",
                  "Why a party did not read an SDFormat file (models): "
                  + ("; ".join(f"{k} ({v})" for k, v in sd_reasons.most_common()) or "none") + ".", ""]
    if "mjcf" in formats:
        mj = [r for r in rows.values() if r.get("format") == "mjcf"]
        mj_causes = Counter(c for r in mj for c in _cause_keys(r["normalised"]))
        mj_reasons = Counter(x[:110] for r in mj for x in _refusals(r["normalised"]))
        lines += [MJCF_NOTES, "",
                  "Causes of the MJCF models' normalised disagreements (models): "
                  + (", ".join(f"`{k}` {v}" for k, v in mj_causes.most_common()) or "none") + ".", "",
                  "Why a party did not load an MJCF model (normalised; models): "
                  + ("; ".join(f"{k} ({v})" for k, v in mj_reasons.most_common()) or "none") + ".", ""]
    readings = {r["label"]: r["pybullet_mjcf"] for r in rows.values() if r.get("pybullet_mjcf")}
    if readings and not any(x.get("unavailable") for x in readings.values()):
        lines += ["## PyBullet's MJCF reader", "",
                  "PyBullet's `loadMJCF` (its own partial importer) on each MJCF model, against MuJoCo's compiler: "
                  "what it reads and drops. It is left out of every MJCF model's verdicts (`pybullet_mjcf`): it "
                  "drops free joints, splits the world body into several multibodies and applies its own compiler "
                  "defaults, and the adapter's one-tree comparison has no map validated against it.", "",
                  f"Of {len(readings)} models: {sum(1 for x in readings.values() if x.get('error'))} refused by "
                  f"PyBullet, {sum(1 for x in readings.values() if x.get('free_dropped'))} with a free joint "
                  f"dropped, {sum(1 for x in readings.values() if x.get('multibodies', 0) > 1)} split into several "
                  "multibodies.", "", "| model | left out: what loadMJCF reads and drops |", "|---|---|"]
        lines += [f"| {label} | {_cell([pybullet_mjcf_why(x)], 400)} |" for label, x in sorted(readings.items())]
        lines.append("")
    lines += ["| model | mode | normalised | causes | as loaded | causes |", "|---|---|---|---|---|---|"]
    for path, r in sorted(rows.items(), key=lambda kv: kv[1].get("label") or _short(kv[0])):
        mode = "floating" if r["options"].get("floating") or r["normalised"].get("floating") else "fixed"
        n, nc = _verdict(r["normalised"])
        a, ac = _verdict(r["as loaded"])
        cell = lambda xs: _cell(xs)  # noqa: E731
        lines.append(f"| {r.get('label') or _short(path)} | {mode} | {n} | {cell(nc)} | {a} | {cell(ac)} |")
    return "\n".join(lines) + "\n"


def _cell(items: list[str], limit: int = 300) -> str:
    """A causes cell: the unexplained quantities whole (they come first), the rest cut at
    ``limit`` characters; each made one Markdown cell (:func:`cbkit.model.markdown_cell`)."""
    from cbkit.model import markdown_cell

    clean = [markdown_cell(" ".join(x.split())) for x in items]
    keep = [x for x in clean if x.startswith("unexplained")]
    rest = "; ".join(x for x in clean if not x.startswith("unexplained"))
    room = max(limit - len("; ".join(keep)), 0)
    return "; ".join(keep + ([rest[:room]] if rest and room else []))


def _cost(path: str) -> int:
    """A model's size (its joints, from the text), to start the largest first: the pool's
    last minutes are then small models on both workers, not one large one on one."""
    try:
        return Path(path).read_text(errors="replace").count("<joint")
    except OSError:
        return 0


def zoo_rows(sources: dict, labels: dict, jobs: int, states: int) -> dict:
    """``{path: {"label", "format", "options", "normalised": row, "as loaded": row}}`` of
    the sources (:func:`zoo_sources`; ``labels``: ``{path: (label, format)}``, a URDF
    named by its path where absent): each model compared by its format's comparison
    (:data:`FORMATS`), normalised and as loaded, the largest first."""
    def named(p: str) -> dict:
        label, fmt = labels.get(p, (_short(p), "urdf"))
        return {"label": label, "format": fmt, "options": sources[p]}

    rows = {p: {**named(p), "normalised": {"error": o["error"]}, "as loaded": {"error": o["error"]}}
            for p, o in sources.items() if "error" in o}
    copies = duplicates([p for p, o in sources.items() if "error" not in o], labels)
    by_comparison: dict = {}  # formats compared by one function share one pool
    for p in sorted((p for p, o in sources.items() if "error" not in o and p not in copies), key=lambda p: -_cost(p)):
        by_comparison.setdefault(FORMATS[named(p)["format"]][1], []).append(p)
    for compare, paths in by_comparison.items():
        # both modes in one run of one pool (each worker starts, and compiles, once): a model's
        # normalised task is its path as a Path, its as-loaded task the same path as a str (two
        # sources as given, each with its own options)
        tasks = [m for p in paths for m in (Path(p), p)]
        options = {t: {**sources[str(t)], **({} if isinstance(t, Path) else {"as_loaded": True})} for t in tasks}
        with one_thread_per_worker(jobs):
            out = compare(tasks, jobs=jobs, options=options, states=states)
        for t, row in zip(tasks, out):
            rows.setdefault(str(t), named(str(t)))["normalised" if isinstance(t, Path) else "as loaded"] = row
    for p in rows:  # what PyBullet's loadMJCF reads of each MJCF model (it is no party to their comparison)
        if rows[p].get("format") == "mjcf" and p not in copies:
            rows[p]["pybullet_mjcf"] = pybullet_mjcf_reading(p)
    for p, original in copies.items():  # compared once: the copy's row is its original's, naming it
        import copy

        rows[p] = {**named(p), "same_as": rows[original]["label"],
                   **{m: copy.deepcopy(rows[original][m]) for m in ("normalised", "as loaded")}}
    return rows


def pybullet_mjcf_reading(path: str) -> dict:
    """:func:`~cbkit.validation.engines.pybullet_engine.mjcf_reading` in the engine worker
    process (a PyBullet crash ends that process, not the zoo); ``{"error": why}`` where
    PyBullet is not installed or ended its process."""
    from cbkit.errors import EngineError

    from .engines.isolated import WorkerUnavailable, run_isolated

    try:
        from .engines.pybullet_engine import mjcf_reading
    except ImportError as exc:
        return {"error": f"PyBullet is not installed ({exc})", "unavailable": True}
    try:
        return run_isolated(mjcf_reading, path, what="pybullet")
    except WorkerUnavailable:
        return mjcf_reading(path)
    except EngineError as exc:
        return {"error": exc.one_line()}


def pybullet_mjcf_why(reading: dict) -> str:
    """Why PyBullet's ``loadMJCF`` reading of a model is left out of its comparison, with
    what it drops (named causes, from :func:`pybullet_mjcf_reading`)."""
    if reading.get("error"):
        return f"PyBullet refuses it: {reading['error']}"
    n, joints, theirs = reading["multibodies"], reading["joints"], reading.get("mujoco_joints")
    read = f"{n} multibod{'y' if n == 1 else 'ies'}, {len(joints)} moving joints"
    if theirs is None:
        return f"reads {read} of a file MuJoCo's compiler refuses (no reference reading to hold it to)"
    parts = [f"reads {read} of MuJoCo's {len(theirs)} joints"]
    if reading["free_dropped"]:
        parts.append(f"drops the free joint{'s' if len(reading['free_dropped']) > 1 else ''} "
                     f"{', '.join(reading['free_dropped'])} (the body becomes a multibody's base)")
    other = [j for j in reading["dropped"] if j not in reading["free_dropped"]]
    if other:
        parts.append(f"drops {', '.join(other)}")
    if reading["extra"]:
        parts.append(f"has joints MuJoCo does not: {', '.join(reading['extra'])}")
    if n > 1:
        parts.append(f"splits <worldbody> into {n} multibodies (each top-level body, static geoms included)")
    if not reading["dropped"] and not reading["extra"] and n == 1:
        parts.append("every joint in one multibody, but with its own compiler defaults, which no test holds to "
                     "MuJoCo's yet")
    return "; ".join(parts)


def duplicates(paths, labels: dict | None = None) -> dict[str, str]:
    """``{path: the path it copies}`` of the files whose bytes are another's of the same
    format (a SHA-256 of the content), each copy pointing at the first by label: the zoo
    compares it once. An MJCF that includes other files is never a copy (its includes
    are found beside it, and may differ)."""
    import hashlib

    labels = labels or {}
    label = lambda p: labels.get(p, (_short(p), "urdf"))  # noqa: E731
    first: dict = {}
    out = {}
    for p in sorted(paths, key=lambda p: label(p)[0]):
        try:
            data = Path(p).read_bytes()
        except OSError:
            continue
        if label(p)[1] == "mjcf" and b"<include" in data:
            continue
        key = (label(p)[1], hashlib.sha256(data).hexdigest())
        if key in first:
            out[p] = first[key]
        else:
            first[key] = p
    return out


def _load_average() -> float | None:
    """The machine's 1-minute load average (None where the system does not say)."""
    import os

    try:
        return os.getloadavg()[0]
    except (OSError, AttributeError):
        return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="regenerate docs/zoo.md: every public model through C-B and the engines")
    ap.add_argument("--jobs", type=int, default=2, help="processes (default 2)")
    ap.add_argument("--states", type=int, default=20, help="seeded states per model (default 20)")
    ap.add_argument("--output", default="docs/zoo.md", help="the page to write (default docs/zoo.md)")
    ap.add_argument("--limit", type=int, default=0, help="only the first N models (a quick look)")
    ap.add_argument("--match", default="", help="only the models whose label contains one of these comma-separated "
                                                "texts (a quick look at a few)")
    ap.add_argument("--json", default="", help="also write every row (verdicts, pairs, errors) to this JSON file")
    args = ap.parse_args(argv)
    from cbkit.files import write_text_atomic

    start = time.perf_counter()
    load0 = _load_average()
    models = list(zoo_models())
    if args.match:
        wanted = [w.strip() for w in args.match.split(",") if w.strip()]
        models = [m for m in models if any(w in m[0] for w in wanted)]
    if args.limit:
        models = models[:args.limit]
    labels = {str(path): (label, fmt) for label, path, fmt in models}
    sources = zoo_sources(models) if (args.match or args.limit) else zoo_sources()
    # no warm-up of the kernels here before the pool forks: running a parallel kernel starts GNU OpenMP, and a
    # process forked after that terminates ("fork() called from a process already using GNU OpenMP": Tiago's rows)
    rows = zoo_rows(sources, labels, args.jobs, args.states)
    seconds = time.perf_counter() - start
    import resource

    cpu = sum(getattr(resource.getrusage(who), f) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)
              for f in ("ru_utime", "ru_stime"))
    load = (load0, _load_average()) if load0 is not None else None
    write_text_atomic(Path(args.output), zoo_markdown(rows, seconds, args.jobs, args.states, cpu, load))
    if args.json:
        import json

        write_text_atomic(Path(args.json), json.dumps({"seconds": seconds, "cpu_seconds": cpu, "load": load,
                                                       "jobs": args.jobs, "states": args.states,
                                                       "rows": rows}, indent=1, default=str))
    print(f"wrote {args.output}: {len(rows)} models in {seconds:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
