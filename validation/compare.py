"""``cbkit compare``: a user's URDF in every engine and in C-B, and why they disagree.

The URDF is read once (:func:`~cbkit.validation.engines.read_urdf`), loaded in each
selected engine with the normalisation of :mod:`cbkit.validation.engines`, and imported
into C-B (:func:`cbkit.converters.urdf.from_urdf`) when C-B can express it. Over seeded
states (uniform within the limits, rates and accelerations in [-2, 2], plus the
zero pose and every coordinate at its lower and upper limit) each pair of parties is
compared on the tip frame, tau, M, g, the bias, the tip's Jacobian and d/dt(J) qd, and
forward dynamics, with the validation suite's error metric and tolerances.

The **diagnosis** reads the URDF for every element that engines are known to read
differently (:func:`diagnose`); each finding names the element, the joint or link, how
each engine reads it, and which quantities it moves. A disagreement beyond tolerance
is explained by the findings that move that quantity in one of the two parties; one
that nothing explains is reported as unexplained. User guide: ``docs/engines.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import combinations

import numpy as np

import warnings

from cbkit.rigid_body import all_terms
from cbkit.errors import CBKitError, CBKitWarning, EngineError

from .engines import ENGINE_NAMES, EngineInfo, UrdfModel, available_engines, is_mjcf_model, load_engine, read_model
from .suite import KIND, ENGINE_QUANTITIES, cbkit_values, engine_values, metric_floors, robot_floors, scaled_error
from .tolerances import ABSURD, forward_dynamics_tolerance, tolerance, within

__all__ = ["Finding", "Disagreement", "Comparison", "compare_urdf", "diagnose", "comparison_markdown", "compare_states",
           "AGREE", "DISAGREE", "NOT_COMPARED", "VERDICT_EXIT", "row_verdict", "many_exit_code", "grouped_findings",
           "MechanismComparison", "compare_mechanism", "mechanism_markdown", "write_mechanism_comparison",
           "SOFTNESS_CAUSE", "compare_many", "one_thread_per_worker", "THREAD_VARIABLES"]

#: the three verdicts of a comparison, and the exit status of each (``cbkit compare``, the
#: zoo's rows, the plugin): 0 agree, 1 disagree, 2 not compared (a party could not load the
#: file, or fewer than two parties computed)
AGREE, DISAGREE, NOT_COMPARED = "agree", "disagree", "not compared"
VERDICT_EXIT = {AGREE: 0, DISAGREE: 1, NOT_COMPARED: 2}

#: the principal moments may break the triangle inequality by this much (relative to
#: their sum) before a finding is raised: rounding of a printed URDF
_TRIANGLE_SLACK = 1e-9


@dataclass(frozen=True)
class Finding:
    """An element of the URDF that engines read differently.

    Attributes
    ----------
    element : str
        A short key: ``damping``, ``friction``, ``rotor_inertia``, ``limits``,
        ``massless_link``, ``inertia_less_link``, ``triangle_inequality``,
        ``not_positive_definite``, ``rotated_inertial``, ``fixed_links``, ``mimic``,
        ``continuous``, ``axis``, ``floating_root``, ``cbkit_import``, ``no_inertial``,
        ``massless_with_inertia``, ``mujoco_repair``, ``engine_failure``, and as loaded
        ``pybullet_inertia_from_shapes``, ``pybullet_default_inertial``,
        ``drake_floating_root``, ``mujoco_fusestatic``.
    where : str
        The joint or link at fault.
    detail : str
        What it is and how each engine reads it.
    affects : frozenset of str
        The quantities it can move (labels of ``ENGINE_QUANTITIES``).
    parties : frozenset of str
        The engines (or ``cbkit``) whose answer it moves under the settings used.
    states : frozenset of int
        Where it acts only at some compared states (``limits``: the states at or past
        that joint's limits), those states; empty: everywhere.
    """

    element: str
    where: str
    detail: str
    affects: frozenset = frozenset()
    parties: frozenset = frozenset()
    states: frozenset = frozenset()

    def explains(self, a: str, b: str, quantity: str, state: int | None = None) -> bool:
        """Whether it moves ``quantity`` in ``a`` or ``b`` (at ``state``, the worst one)."""
        if self.states and state is not None and state not in self.states:
            return False
        return quantity in self.affects and bool({a, b} & self.parties)


@dataclass(frozen=True)
class Disagreement:
    """Two parties that differ on a quantity by more than its tolerance."""

    a: str
    b: str
    quantity: str
    error: float
    tolerance: float
    worst_state: int
    causes: tuple[Finding, ...]


@dataclass(frozen=True)
class Comparison:
    """Everything ``cbkit compare`` found on one URDF.

    Attributes
    ----------
    label : str
    model : UrdfModel
    parties : tuple of str
        ``cbkit`` (when the import succeeded) and the engines that loaded.
    engines : tuple of EngineInfo
    refused : dict of str to str
        Parties that could not load the file, with the reason.
    errors : dict
        ``{(a, b): {quantity: (max rel error, worst state)}}``.
    findings : tuple of Finding
    disagreements : tuple of Disagreement
    states : int
    skipped : tuple of str
        Engines left out because they are not installed.
    as_loaded : bool
        Each engine had its own defaults (``--as-loaded``).
    floating : bool
        The root was free (cbkit's free-flyer layout).
    """

    label: str
    model: UrdfModel = field(repr=False)
    parties: tuple
    engines: tuple
    refused: dict
    errors: dict
    findings: tuple
    disagreements: tuple
    states: int
    skipped: tuple = ()
    floating: bool = False
    as_loaded: bool = False
    frame: str = ""

    def go_on(self) -> str:
        """The ``--engines`` that leaves out the engines that could not load the file."""
        loaded = [p for p in self.parties if p != "cbkit"]
        return f"--engines {','.join(loaded)}" if loaded else ""

    @property
    def verdict(self) -> str:
        """:data:`DISAGREE` when any pair differs beyond tolerance (a non-finite error
        included); else :data:`NOT_COMPARED` when any party could not load the file, C-B
        among them (cbkit is a party: a file it refuses is never reported as agreeing,
        however well the engines agree among themselves), or fewer than two parties
        computed; else :data:`AGREE`."""
        if self.disagreements:
            return DISAGREE
        if self.refused or len(self.parties) < 2 or "cbkit" not in self.parties:
            return NOT_COMPARED
        return AGREE

    @property
    def exit_code(self) -> int:
        """The verdict's exit status: 0 agree, 1 disagree, 2 not compared."""
        return VERDICT_EXIT[self.verdict]

    @property
    def agree(self) -> bool:
        """The verdict is :data:`AGREE`: every party, C-B included, loaded the file, and no
        pair is beyond tolerance."""
        return self.verdict == AGREE

    @property
    def engines_agree(self) -> bool:
        """The engines agree *among themselves*, cbkit not a party: no engine refused the
        file, two engines at least, and no pair of engines beyond tolerance. Not a verdict
        on cbkit: only for a caller that says so (a probe that expects C-B to refuse a
        file it cannot express)."""
        engines = [p for p in self.parties if p != "cbkit"]
        return (len(engines) >= 2 and not [n for n in self.refused if n != "cbkit"]
                and not [d for d in self.disagreements if "cbkit" not in (d.a, d.b)])


def _principal(inertia: np.ndarray) -> np.ndarray:
    return np.linalg.eigvalsh(0.5 * (inertia + inertia.T))


def compare_states(model: UrdfModel, states: int, seed: int, floating: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The compared states, each array of shape (states + 1 + 2 dof, dof) [rad or m, /s,
    /s^2]: seeded random states within the limits (continuous or unlimited joints:
    [-pi, pi], or [-1, 1] m), then the zero pose at rest, then every coordinate alone at
    its lower and at its upper limit (the others at zero, clipped into their limits).
    ``floating``: the root's 7 positions and 6 rates first (cbkit's free-flyer layout:
    a seeded position in [-1, 1] m and a uniformly random unit quaternion; the identity
    at the zero pose and the limit states)."""
    lo, hi = [], []
    for name in model.coordinates:
        j = model.joints[name]
        unlimited = j.type == "continuous" or j.lower is None or j.upper is None or j.lower > j.upper
        span = np.pi if j.type != "prismatic" else 1.0
        lo.append(-span if unlimited else j.lower)
        hi.append(span if unlimited else j.upper)
    lo, hi = np.array(lo), np.array(hi)
    rng = np.random.default_rng(seed)
    dof = model.dof
    q = [rng.uniform(lo, hi, (states, dof)), np.zeros((1, dof))]
    for k in range(dof):
        for bound in (lo, hi):
            x = np.clip(np.zeros(dof), lo, hi)
            x[k] = bound[k]
            q.append(x[None])
    q = np.concatenate(q)
    qd = rng.uniform(-2, 2, q.shape)
    qdd = rng.uniform(-2, 2, q.shape)
    qd[states] = qdd[states] = 0.0
    if floating:
        base = np.zeros((len(q), 7))
        base[:, 6] = 1.0
        base[:states, :3] = rng.uniform(-1, 1, (states, 3))
        quat = rng.normal(size=(states, 4))
        base[:states, 3:] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
        rates = rng.uniform(-2, 2, (2, len(q), 6))
        rates[:, states] = 0.0
        q, qd, qdd = np.hstack([base, q]), np.hstack([rates[0], qd]), np.hstack([rates[1], qdd])
    return q, qd, qdd


#: the quantities an element of the inertia moves
_DYNAMIC = frozenset({"tau", "M", "g", "bias", "FD"})


def diagnose(model: UrdfModel, q: np.ndarray, keep_joint_dynamics: bool = False, floating: bool = False,
             parties=("cbkit",) + ENGINE_NAMES) -> list[Finding]:
    """Every element of the compared chain or tree that engines read differently, with
    how each reads it. Joints off the compared chain, and links no coordinate moves, are
    never named (they move nothing compared).

    Parameters
    ----------
    model : UrdfModel
    q : ndarray, shape (N, nq)
        The compared states (to find those at or past a limit).
    keep_joint_dynamics : bool
        Whether the engines were told to keep damping, friction, limits and rotor
        inertia (then the findings on them move the engines that read them).
    floating : bool
        The root is free (its first 7 entries of ``q`` are the root's pose).
    parties : sequence of str
        Who computes (a physically impossible element moves every one of them).
    """
    out: list[Finding] = []
    kept = keep_joint_dynamics
    on = lambda *engines: frozenset(engines) if kept else frozenset()  # noqa: E731
    how = "kept" if kept else "normalised away"
    q = q[:, 7:] if floating else q
    on_tree = set(model.chain)
    movable = [model.joints[n] for n in model.movable if n in on_tree]
    for j in movable:
        if j.damping:
            out.append(Finding("damping", j.name, (
                f"<dynamics damping=\"{j.damping:g}\">: MuJoCo subtracts -damping*qd inside mj_inverse and Drake applies it as a "
                f"force element; Pinocchio's rnea never does ({how})"), frozenset({"tau", "FD"}), on("mujoco", "drake")))
        if j.friction:
            out.append(Finding("friction", j.name, (
                f"<dynamics friction=\"{j.friction:g}\">: MuJoCo makes it a friction-loss constraint; Drake and Pinocchio "
                f"ignore it ({how})"), frozenset({"tau", "FD"}), on("mujoco")))
        if j.rotor_inertia:
            reflected = j.rotor_inertia * j.gear_ratio ** 2
            out.append(Finding("rotor_inertia", j.name, (
                f"<drake:rotor_inertia> {j.rotor_inertia:g} kg m^2, gear ratio {j.gear_ratio:g}: Drake adds the reflected "
                f"{reflected:g} to M's diagonal; Pinocchio and MuJoCo do not read it from URDF ({how})"),
                frozenset({"tau", "M", "FD"}), on("drake")))
    coords = list(model.coordinates)
    for k, name in enumerate(coords):
        j = model.joints[name]
        if j.type == "continuous" or j.lower is None or j.upper is None:
            continue
        past = np.flatnonzero((q[:, k] <= j.lower) | (q[:, k] >= j.upper))
        outside = np.flatnonzero((q[:, k] < j.lower) | (q[:, k] > j.upper))
        if len(past):
            text = (f"{len(past)} compared states at or past its limits [{j.lower:g}, {j.upper:g}]"
                    + (f", {len(outside)} outside them (first: state #{outside[0]}, q = {q[outside[0], k]:g})" if len(outside) else "")
                    + f": MuJoCo's mj_inverse adds joint-limit constraint forces there; Pinocchio, Drake and PyBullet's "
                    f"inverse dynamics ignore limits ({how}); a cause only at those states")
            out.append(Finding("limits", name, text, frozenset({"tau", "FD"}), on("mujoco"), frozenset(int(s) for s in past)))
    carried = model.carried_links() | (frozenset(model.links) if floating else frozenset())
    moving_links = {j.child for j in movable} | ({model.root} if floating else set())
    for name, link in model.links.items():
        if name not in carried:
            continue
        moments = _principal(link.inertia)
        if link.mass <= 0.0 and moments.max() > 0.0:
            out.append(Finding("massless_with_inertia", name, (
                f"mass 0 with rotational inertia (principal moments {', '.join(f'{m:.3g}' for m in moments)} kg m^2): no "
                "physical body has it; engines divide by the mass differently (Drake's unit inertia is I/m), so their "
                "answers are not comparable"), _DYNAMIC, frozenset(parties)))
        elif link.mass <= 0.0 and name in moving_links:
            out.append(Finding("massless_link", name, (
                "a link moved by a joint with no mass: MuJoCo refuses it (its adapter's repair, if needed, is listed as "
                "mujoco_repair); Pinocchio, Drake and PyBullet accept it"), frozenset(), frozenset()))
        elif link.mass > 0.0 and moments.min() < 1e-15 and name in moving_links:
            out.append(Finding("inertia_less_link", name, (
                f"a link moved by a joint with mass {link.mass:g} kg and no rotational inertia about some axis: MuJoCo "
                "refuses it (its adapter's repair is listed as mujoco_repair); the others accept it"), frozenset(), frozenset()))
        if moments.min() < -1e-12 * max(1.0, abs(moments).max()):
            out.append(Finding("not_positive_definite", name, (
                f"inertia with a negative principal moment ({moments.min():.3g} kg m^2): not a physical body; MuJoCo "
                "refuses it, Drake warns and replaces it, PyBullet sets it to zero, Pinocchio uses it as written"),
                frozenset({"tau", "M", "bias", "FD"}), frozenset({"mujoco", "drake", "pybullet"})))
        elif moments.sum() > 0 and 2 * moments.max() > moments.sum() * (1 + _TRIANGLE_SLACK):
            a, b, c = moments
            out.append(Finding("triangle_inequality", name, (
                f"principal moments {a:.4g}, {b:.4g}, {c:.4g} kg m^2 violate the triangle inequality ({a:.4g} + {b:.4g} < "
                f"{c:.4g}): MuJoCo refuses it (its adapter retries with balanceinertia, which changes it), Drake warns and "
                "replaces it, PyBullet sets it to zero (\"Bad inertia tensor properties\"), Pinocchio uses it as written"),
                frozenset({"tau", "M", "bias", "FD"}), frozenset({"mujoco", "drake", "pybullet"})))
        if not link.has_inertial:
            out.append(Finding("no_inertial", name, (
                "no <inertial>: URDF means no mass; PyBullet reads it as 1 kg with unit inertia unless given one (its "
                "adapter writes an explicit zero inertial; as loaded, see pybullet_default_inertial)"),
                frozenset(), frozenset()))
        rpy = link.origin[:3, :3]
        if link.has_inertial and not np.allclose(rpy, np.eye(3), atol=1e-12):
            out.append(Finding("rotated_inertial", name, (
                "an <inertial> frame rotated from the link frame: every engine must rotate the inertia; a parser that "
                "ignores the rpy moves M and tau"), frozenset({"tau", "M", "bias", "FD"}), frozenset()))
    fixed = [n for n in model.chain if model.joints[n].type == "fixed"]
    if fixed:
        out.append(Finding("fixed_links", ", ".join(fixed), (
            "fixed joints on the chain: MuJoCo fuses such bodies by default (fusestatic), so its adapter turns fusion "
            "off; the frames of fused links would be gone"), frozenset(), frozenset()))
    mimic = [j for j in model.joints.values() if j.mimic is not None and j.name in on_tree]
    for j in mimic:
        lead, mult, off = j.mimic
        out.append(Finding("mimic", j.name, (
            f"mimics {lead!r} (x = {mult:g} * x_{lead} + {off:g}): Pinocchio couples it only with mimic=True (whose crba "
            "4.1 gets wrong), MuJoCo makes it an equality constraint, Drake couples it only in discrete SAP plants; every "
            "adapter computes on the unfolded tree and couples back with G; C-B cannot express it"),
            frozenset(), frozenset()))
    continuous = [n for n in model.coordinates if model.joints[n].type == "continuous"]
    if continuous:
        out.append(Finding("continuous", ", ".join(continuous), (
            "continuous joints: Pinocchio stores them as (cos, sin), so joints are mapped by name and angle, never by index"),
            frozenset(), frozenset()))
    for j in movable:
        axis = _joint_axis(model, j.name)
        if axis is not None and (abs(np.linalg.norm(axis) - 1.0) > 1e-9 or axis.min() < 0):
            out.append(Finding("axis", j.name, (
                f"axis {axis.tolist()} (negative or not of unit length): every engine must normalise it; "
                "a parser that does not scales tau and M"), frozenset({"FK", "tau", "M", "g", "bias", "J", "Jdot qd", "FD"}),
                frozenset()))
    if floating:
        out.append(Finding("floating_root", model.root, (
            "the root is free: each engine stores its state its own way (MuJoCo's quaternion w first and world-frame "
            "linear velocity; Drake's quaternion then position, velocities in the world; Pinocchio's free flyer is "
            "cbkit's layout); every adapter maps cbkit's layout explicitly (docs/engines.md)"), frozenset(), frozenset()))
    elif not is_mjcf_model(model):  # an MJCF says: a free joint, or bodies on the world
        out.append(Finding("floating_root", model.root, (
            "URDF does not say whether the root is fixed: Drake floats an unwelded root (its adapter welds it), "
            "Pinocchio, MuJoCo and PyBullet (useFixedBase) fix it"), frozenset(), frozenset()))
    return out


def engine_findings(model: UrdfModel, engines: dict) -> list[Finding]:
    """What the adapters had to change for their engines to load the file, where it moves
    a compared quantity: MuJoCo's minimal mass and inertia on the links it refused (on
    links a coordinate moves); and, for engines loaded as they load by default
    (``as_loaded``), what each default does."""
    out = []
    pb = engines.get("pybullet")
    if pb is not None and pb.as_loaded:
        with_inertial = [l for l, link in model.links.items() if link.has_inertial and l in model.carried_links()]
        without = [l for l, link in model.links.items() if not link.has_inertial and l in model.carried_links()]
        if with_inertial:
            out.append(Finding("pybullet_inertia_from_shapes", ", ".join(with_inertial), (
                "PyBullet's default flags (no URDF_USE_INERTIA_FROM_FILE) recompute every link's inertia tensor from its "
                "collision shapes (here none: from PyBullet's default shape), keeping mass and centre of mass: tau, M, bias "
                "and qdd move (30 % on the UR5); pass flags=URDF_USE_INERTIA_FROM_FILE"),
                frozenset({"tau", "M", "bias", "FD"}), frozenset({"pybullet"})))
        root = model.links[model.root]
        if not pb.floating and root.has_inertial and not np.allclose(root.origin[:3, :3], np.eye(3), atol=1e-12):
            out.append(Finding("pybullet_rotated_base_inertial", model.root, (
                "the root's <inertial> is rotated (rpy): PyBullet's inverse dynamics and Jacobians of a fixed base then "
                "compute in a world rotated by it (gravity and every world-frame column turn with it; measured on the "
                "Panda with a rotated base inertial: g off by 87 N m); its adapter writes that inertia unrotated"),
                frozenset({"tau", "g", "bias", "J", "Jdot qd", "FD"}), frozenset({"pybullet"})))
        if without:
            out.append(Finding("pybullet_default_inertial", ", ".join(without), (
                "a link without <inertial>: PyBullet reads it as 1 kg with unit inertia (URDF means no mass)"),
                _DYNAMIC, frozenset({"pybullet"})))
    dr = engines.get("drake")
    if dr is not None and dr.as_loaded and not dr.floating and model.root != "world":
        out.append(Finding("drake_floating_root", model.root, (
            "Drake floats a root link that is not welded to the world: under the same joint forces its base accelerates "
            "too, so its qdd is that of a free robot (tau, M and bias of the joints are the fixed robot's at rest); weld "
            "it with plant.WeldFrames(plant.world_frame(), root)"), frozenset({"FD"}), frozenset({"drake"})))
    mj0 = engines.get("mujoco")
    if mj0 is not None and mj0.as_loaded:
        fixed = [n for n in model.chain if model.joints[n].type == "fixed"]
        if fixed:
            out.append(Finding("mujoco_fusestatic", ", ".join(fixed), (
                "MuJoCo's URDF default fusestatic=true merges the links of fixed joints into their parents: their frames "
                "are no bodies of its model (composed here from the fixed joints); the dynamics do not change"),
                frozenset(), frozenset()))
    mj = engines.get("mujoco")
    if mj is not None and getattr(mj, "repaired", ()):
        from .engines.mujoco_engine import MUJOCO_MINIMAL

        carried = model.carried_links() | (frozenset(model.links) if mj.floating else frozenset())
        links = [l for l in mj.repaired if l in carried]
        if links:
            amounts = sorted({mj.repaired[l] for l in links})
            out.append(Finding("mujoco_repair", ", ".join(links), (
                f"MuJoCo refuses these links as written (a moving body needs mass and rotational inertia above its "
                f"mjMINVAL, an inertia positive eigenvalues): its adapter adds the least MuJoCo accepts "
                f"({', '.join(f'{a:g}' for a in amounts)} kg m^2, as much mass where massless; {MUJOCO_MINIMAL:g} is the "
                "floor); on a small arm, or through an ill-conditioned M, that moves MuJoCo's answers measurably"),
                _DYNAMIC, frozenset({"mujoco"})))
    return out


def mjcf_findings(model: UrdfModel, engines: dict, keep_joint_dynamics: bool = False) -> list[Finding]:
    """What the MJCF readers do differently (an MJCF model only): cbkit and the MuJoCo
    engine read the file with one compiler (``mjcf_reader``); the armature, which cbkit's
    reading leaves out and every engine's normalisation zeroes (``armature``); and each
    engine's total mass where it differs from MuJoCo's compiler's (``mjcf_mass``: a
    parser computing mass from geoms its own way), with both numbers."""
    if not is_mjcf_model(model):
        return []
    out = [Finding("mjcf_reader", model.label, (
        "cbkit reads MJCF with MuJoCo's compiler, the reader of the MuJoCo engine too: cbkit vs mujoco checks the "
        "computation on one reading, not the reading; Pinocchio's and Drake's MJCF parsers are the independent readers"))]
    if model.armature:
        names = list(model.armature)
        out.append(Finding("armature", ", ".join(names[:6]) + (", ..." if len(names) > 6 else ""), (
            f"armature on {len(names)} joints (up to {max(model.armature.values()):g}): MuJoCo and Pinocchio add it to M's "
            "diagonal, Drake on a joint with an actuator (as its rotor inertia); cbkit's robot has none (its reader ignores it) "
            + ("(kept: it moves tau, M and qdd of the engines)" if keep_joint_dynamics else "(normalised away in every engine)")),
            frozenset({"tau", "M", "FD"}) if keep_joint_dynamics else frozenset(),
            frozenset(engines) if keep_joint_dynamics else frozenset()))
    if "drake" in engines:  # measured on a body of two hinges at pos 0 0 1: Drake's child 0.48 m off MuJoCo's
        turned = [b for b, names in model.body_joints.items() if len(names) > 1
                  and any(model.joints[n].type != "prismatic" for n in names[:-1])
                  and not np.allclose(model.joints[names[0]].origin, np.eye(4), atol=1e-12)]
        if turned:
            out.append(Finding("drake_joint_order", ", ".join(turned), (
                "a body with several joints, an earlier one a hinge, placed away from its parent's frame: Drake's MJCF "
                "parser puts the body's pos and quat after its earlier joints (on the last joint's parent frame), so those "
                "turn about the parent's origin, not about the joint's anchor in the placed body as MuJoCo (and "
                "Pinocchio) turn them; slides and the last joint are unaffected"),
                frozenset({"FK", "tau", "M", "g", "bias", "J", "Jdot qd", "FD"}), frozenset({"drake"})))
    if "pinocchio" in engines:  # measured on pybullet_data's humanoid: torso at pos 0 0 1.4, every frame 1.4 m lower
        welded = [j.child for j in model.joints.values() if j.type == "fixed" and j.parent == model.root
                  and not model.floats and not np.allclose(j.origin, np.eye(4), atol=1e-12)]
        if welded:
            out.append(Finding("pinocchio_world_weld", ", ".join(welded), (
                "a body without joints on the world, placed away from its origin: Pinocchio's MJCF parser welds it at the "
                "world's origin (drops its pos and quat), so every frame below it is moved by that pose; the dynamics, "
                "which do not see where the robot stands, are unchanged"), frozenset({"FK"}), frozenset({"pinocchio"})))
    if "pybullet" not in engines:
        from .engines.mjcf_model import PYBULLET_MJCF

        out.append(Finding("pybullet_mjcf", "pybullet", f"PyBullet is no party to an MJCF comparison: {PYBULLET_MJCF}"))
    total = sum(l.mass for l in model.links.values())
    for name, engine in engines.items():
        mass = engine.total_mass() if hasattr(engine, "total_mass") else None
        if mass is not None and abs(mass - total) > 1e-9 * max(1.0, total):
            import re

            scaled = re.search(r'settotalmass\s*=\s*"([^"]*)"', model.text)
            why = (f"the file's <compiler settotalmass=\"{scaled.group(1)}\"> scales MuJoCo's masses and inertias to that "
                   f"total, which {name}'s parser ignores" if scaled else
                   "Pinocchio gives no mass to geoms with contype = conaffinity = 0 (it takes them as visual); MuJoCo "
                   "does" if name == "pinocchio" and mass < total and re.search(r'contype\s*=\s*"0"', model.text) else
                   "its parser computes no mass from the geoms where the file gives no <inertial> (MuJoCo does, from "
                   "their shapes and densities)" if mass == 0.0 else
                   "mass computed from the geoms by other rules (shapes, densities, fromto)")
            out.append(Finding("mjcf_mass", name, (
                f"{name}'s MJCF parser gives the robot {mass:.6g} kg, MuJoCo's compiler (cbkit's reading) {total:.6g} kg: "
                + why), _DYNAMIC, frozenset({name})))
    return out


def output_findings(values: dict, floors: dict, findings) -> list[Finding]:
    """Non-finite or absurd output, named as the failure of the party that returned it,
    with the element of the file that triggers it when the diagnosis knows one (an
    impossible inertia). Absurd: beyond :data:`~cbkit.validation.tolerances.ABSURD` times
    the quantity's scale, the larger of the model's floor and the smallest magnitude any
    party returned (so one party's 1e+250 stands out against the others' units)."""
    out = []
    triggers = [f for f in findings if f.element in ("massless_with_inertia", "not_positive_definite",
                                                      "triangle_inequality", "massless_link", "inertia_less_link")]
    with np.errstate(all="ignore"):
        magnitude = {(p, key): float(np.abs(np.asarray(v[key])).max(initial=0.0)) for p, v in values.items()
                     for key, _, _ in ENGINE_QUANTITIES}
    for party, vals in values.items():
        bad, labels = [], set()
        for key, label, tol_key in ENGINE_QUANTITIES:
            v = np.asarray(vals[key])
            finite = [magnitude[(p, key)] for p in values if np.isfinite(magnitude[(p, key)])]
            scale = max(floors[KIND.get(key, tol_key)], min(finite) if finite else 0.0, 1e-300)
            if not np.all(np.isfinite(v)):
                bad.append(f"{label} not finite")
            elif magnitude[(party, key)] > ABSURD * scale:
                bad.append(f"{label} up to {magnitude[(party, key)]:.1e} (the others' scale {scale:.1e})")
            else:
                continue
            labels.add(label)
        if bad:
            why = (" triggered by " + ", ".join(f"`{f.element}` at {f.where}" for f in triggers)) if triggers else ""
            out.append(Finding("engine_failure", party, (
                f"{party} returned {'; '.join(bad)}: not physics but {party} failing on this file{why}"),
                frozenset(labels), frozenset({party})))
    return out


def _joint_axis(model: UrdfModel, name: str) -> np.ndarray | None:
    from lxml import etree

    root = etree.fromstring(model.text.encode())
    for joint in root.findall("joint"):  # the robot's joints, not a <transmission>'s references
        if joint.get("name") == name:
            axis = joint.find("axis")
            return np.array([1.0, 0.0, 0.0]) if axis is None else np.array([float(x) for x in axis.get("xyz", "1 0 0").split()])
    return None


def jacobian_frames(model: UrdfModel, frames=None) -> tuple[tuple[str, ...], str]:
    """The links whose Jacobian and d/dt(J) qd a whole-tree comparison checks, and a note
    saying how they were chosen: the ``frames`` given (``--frame``, repeatable), else
    every leaf of the tree that a joint moves and whose body has mass (the leaf with the
    links fixed between it and its joint: a massless tool frame on a hand counts), else
    every moved leaf; a leaf
    rigid with the base (Tiago's ``rgbd_laser_link``: J is zero for every party) only
    when no leaf moves, and the note says so."""
    from .engines.urdf_model import MOVABLE

    links = list(model.chain_links)
    if frames:
        return tuple(dict.fromkeys(frames)), "the frames named"
    parent_of = {j.child: j for j in model.joints.values()}
    parents = {j.parent for j in model.joints.values()}

    def moved(link: str) -> bool:
        while link in parent_of and link != model.base:
            if parent_of[link].type in MOVABLE:
                return True
            link = parent_of[link].parent
        return False

    def body_mass(link: str) -> float:  # the leaf's and the links fixed between it and its joint
        mass = getattr(model.links.get(link), "mass", 0.0) or 0.0
        while link in parent_of and parent_of[link].type not in MOVABLE and link != model.base:
            link = parent_of[link].parent
            mass += getattr(model.links.get(link), "mass", 0.0) or 0.0
        return mass

    leaves = [l for l in links if l not in parents and l != model.base]
    moving = [l for l in leaves if moved(l)]
    massive = [l for l in moving if body_mass(l) > 0]
    if massive:
        return tuple(massive), "every leaf with mass"
    if moving:
        return tuple(moving), "every leaf (none has mass)"
    return tuple(leaves or links[-1:]), "every leaf; each is fixed to the base (on a fixed base: J = 0)"


def _cbkit_tree_values(robot, model: UrdfModel, links, q, qd, qdd, floating: bool,
                       jacobians=()) -> dict[str, np.ndarray]:
    """cbkit's answers on a whole tree, in the engines' coordinates: the model's order of
    the joints (``model.coordinates``, after the root's 7 and 6 when floating) mapped to
    C-B's by name; every link's frame by its URDF name; the Jacobians of the last link;
    forward dynamics under cbkit's own tau (the first party's, as every party is given)."""
    k0, v0 = (7, 6) if floating else (0, 0)
    order = [model.coordinates.index(name) for name in robot.variable_names[k0:]]  # C-B's i-th in the model's
    pq = list(range(k0)) + [k0 + i for i in order]
    pv = list(range(v0)) + [v0 + i for i in order]
    back = np.argsort(pv)  # C-B's velocity index of each of the model's
    Q, QD, QDD = q[:, pq], qd[:, pv], qdd[:, pv]
    mine = lambda x: x[..., back]  # noqa: E731  (a C-B velocity vector in the model's order)
    jacobians = tuple(jacobians) or (links[-1],)
    t = all_terms(robot, Q, QD, QDD, frames=links, frame=jacobians[-1])
    J, Jd = t.jacobian, t.jacobian_dot_qd
    if len(jacobians) > 1:  # every named frame's, stacked (the last is all_terms')
        from cbkit.kinematics import jacobian, jacobian_dot_qd

        J = np.concatenate([jacobian(robot, Q, frame=f) for f in jacobians[:-1]] + [J], axis=-2)
        Jd = np.concatenate([jacobian_dot_qd(robot, Q, QD, frame=f) for f in jacobians[:-1]] + [Jd], axis=-1)
    return {
        "frames": t.frames,
        "tau": mine(t.tau),
        "mass_matrix": t.mass_matrix[:, back][:, :, back],
        "gravity": mine(t.gravity),
        "bias": mine(t.bias),
        "jacobian": J[..., back],
        "jacobian_dot_qd": Jd,
        "forward_dynamics": mine(t.forward_dynamics),
    }


def compare_urdf(
    source,
    base_link: str | None = None,
    tip_link: str | None = None,
    engines=None,
    states: int = 200,
    seed: int = 0,
    gravity: float = 9.81,
    keep_joint_dynamics: bool = False,
    whole: bool = False,
    floating: bool = False,
    as_loaded: bool = False,
    frame: str | None = None,
) -> Comparison:
    """Load a URDF in every engine and in C-B, compare them pairwise, and diagnose.

    Parameters
    ----------
    source : str or Path
        URDF file or text.
    base_link, tip_link : str, optional
        The chain's ends (default: the root, and the leaf reached through the most joints).
    engines : sequence of str, optional
        Default: every installed engine (the others are listed in ``skipped``).
    states : int
        Seeded random states (the zero pose and the limit states are added).
    seed : int
    gravity : float
        [m/s^2] along -Z of the root link.
    keep_joint_dynamics : bool
        Keep the URDF's damping, friction, limits and rotor inertia in the engines that
        read them.
    whole : bool
        Compare the whole tree below the base (every link's frame; the Jacobians of the
        model's tip leaf) instead of one chain.
    floating : bool
        Free the root (cbkit's free-flyer layout, mapped into every engine's own). C-B
        takes part in whole-tree and floating comparisons only where its importer builds
        them; otherwise it is listed as refused with the reason.
    frame : str or sequence of str, optional
        Whole tree or floating: the links whose Jacobians and d/dt(J) qd are compared,
        stacked (default: :func:`jacobian_frames`: every leaf with mass a joint moves);
        every link's frame is compared anyway. A chain's is its tip. A quantity that is
        identically zero for every party is reported as vacuous (a ``vacuous`` finding).

    Raises
    ------
    EngineError
        The URDF cannot be read at all (the message names the file and the element).
    """
    from cbkit.converters.urdf import from_urdf

    skipped = ()
    default_engines = engines is None
    if engines is None:
        engines = available_engines()
        skipped = tuple(n for n in ENGINE_NAMES if n not in engines)
    model = read_model(source, base_link, tip_link, whole=whole or floating)
    if is_mjcf_model(model):  # an MJCF is compared whole, floating as its file says
        if default_engines:  # PyBullet's adapter reads no MJCF (pybullet_engine.PYBULLET_MJCF): asked for, it refuses
            engines = tuple(n for n in engines if n != "pybullet")
        if floating and not model.floats:
            raise EngineError(f"{model.label}: --floating: the file gives its root no free joint (it is fixed to the world)")
        whole, floating = True, model.floats
    check_compare_size(model, states, floating, 1 + len(engines))  # before the states and the answers are allocated
    q, qd, qdd = compare_states(model, states, seed, floating=floating)
    values: dict[str, dict] = {}
    refused: dict[str, str] = {}
    infos: list[EngineInfo] = []
    keep_joint_dynamics = keep_joint_dynamics or as_loaded
    findings = diagnose(model, q, keep_joint_dynamics, floating=floating, parties=("cbkit",) + tuple(engines))
    links = list(model.chain_links) if (whole or floating) else [model.tip]
    named = [frame] if isinstance(frame, str) else list(frame or ())
    if named and named != links[-1:] and not (whole or floating):
        raise EngineError(f"{model.label}: frame {named[0]!r}: a chain's Jacobian is its tip's ({model.tip!r}); "
                          "give the frame as the tip, or compare the whole tree")
    for f in named:
        if f not in links:
            raise EngineError(f"{model.label}: no link {f!r} below {model.base!r} for the frame (closest: "
                              f"{', '.join(model.closest_links(f))})")
    jacobians, chosen = jacobian_frames(model, named) if (whole or floating) else ((links[-1],), "the tip")
    links = [l for l in links if l not in jacobians] + list(jacobians)  # the Jacobians are the last links
    robot = None
    try:
        with warnings.catch_warnings():  # what the importer warns of, the diagnosis reports
            warnings.simplefilter("ignore", CBKitWarning)
            if is_mjcf_model(model):  # cbkit's MJCF reader (MuJoCo's compiler), at the compared gravity
                from dataclasses import replace

                from cbkit.converters.mjcf import from_mjcf

                robot = replace(from_mjcf(model.path), gravity=gravity)
            elif whole or floating:  # the whole tree in C-B, its joints by name
                robot = from_urdf(model.text, model.base, gravity=gravity, floating=floating)
            else:
                robot = from_urdf(model.text, model.base, model.tip, gravity=gravity)
    except CBKitError as exc:  # named by the file (the importer read the engines' copy of its text)
        why = exc.one_line().replace("<string>", model.label, 1) if model.label != "<string>" else exc.one_line()
        refused["cbkit"] = why
        findings.append(Finding("cbkit_import", model.label, f"C-B cannot import it: {why}"))
    loaded = {}
    for name in engines:
        try:
            loaded[name] = load_engine(name, model, gravity, keep_joint_dynamics, floating=floating, as_loaded=as_loaded)
        except CBKitError as exc:
            refused[name] = exc.one_line()
    findings += engine_findings(model, loaded) + mjcf_findings(model, loaded, keep_joint_dynamics)
    # forward dynamics of every party under one set of forces: the first party's tau
    tau = None
    if robot is not None and (whole or floating):
        values["cbkit"] = _in_blocks(lambda *s: _cbkit_tree_values(robot, model, links, *s, floating, jacobians),
                                     robot, q, qd, qdd)
        tau = values["cbkit"]["tau"]
    elif robot is not None:
        values["cbkit"] = _in_blocks(lambda *s: cbkit_values(robot, *s, None, frames=[-1]), robot, q, qd, qdd)  # FD: own tau
        tau = values["cbkit"]["tau"]
    for name, engine in loaded.items():
        infos.append(engine.describe())
        try:
            with np.errstate(all="ignore"):  # an engine's absurd output is reported as its failure, not a warning
                mine = engine.inverse_dynamics(q, qd, qdd) if tau is None else tau
                values[name] = engine_values(engine, links, q, qd, qdd, mine)
                if len(jacobians) > 1:  # every named frame's, stacked as cbkit's
                    values[name]["jacobian"] = engine.jacobian(q, jacobians)  # stacked, each state set once
                    values[name]["jacobian_dot_qd"] = engine.jacobian_dot_qd(q, qd, jacobians)
            tau = mine
        except CBKitError as exc:  # an engine failing on this file: its row, not the comparison
            refused[name] = exc.one_line()
    if robot is not None:
        floors = robot_floors(robot)
    else:  # the URDF's own scales: its joint offsets and its links' masses
        with np.errstate(all="ignore"):  # an origin of 1e300 overflows: inf, and the engines' output says why
            length = sum(float(np.linalg.norm(model.joints[j].origin[:3, 3])) for j in model.chain)
        floors = metric_floors(length, sum(l.mass for l in model.links.values()), gravity)
    findings += output_findings(values, floors, findings)
    for key, label, _ in ENGINE_QUANTITIES:  # a check no party's answer can fail: said, never a silent pass
        if values and all(np.all(v[key] == 0) for v in values.values()):
            jac = key.startswith("jacobian")
            what = f" of {', '.join(jacobians)} ({chosen})" if jac else ""
            findings.append(Finding("vacuous", label, f"{label}{what} is zero for every party at every state: "
                                    "the check cannot fail" + (" (name moving frames with --frame)" if jac else
                                                               " on these states")))
    cond = None
    if values:
        with np.errstate(all="ignore"):
            M = next(iter(values.values()))["mass_matrix"]
            cond = np.array([np.linalg.cond(m) if np.all(np.isfinite(m)) else np.inf for m in M])
    errors: dict = {}
    disagreements = []
    for a, b in combinations(values, 2):
        errors[(a, b)] = {}
        for key, label, tol_key in ENGINE_QUANTITIES:
            _, rel = scaled_error(values[a][key], values[b][key], floors[KIND.get(key, tol_key)])  # non-finite: inf
            tol = forward_dynamics_tolerance(cond, q.shape[1] - (1 if floating else 0)) if key == "forward_dynamics" \
                else np.full(len(rel), tolerance(tol_key))
            ok = within(rel, tol)  # the one rule: finite and <= (an infinite FD tolerance lets no inf through)
            with np.errstate(all="ignore"):  # the worst failing state (a non-finite error: infinitely bad)
                score = np.where(np.isfinite(rel), rel / tol, np.inf)
                worst = int(np.argmax(score if ok.all() else np.where(ok, -np.inf, score)))
            errors[(a, b)][label] = (float(rel[worst]), worst)
            if not ok[worst]:
                causes = tuple(f for f in findings if f.explains(a, b, label, worst))
                disagreements.append(Disagreement(a, b, label, float(rel[worst]), float(tol[worst]), worst, causes))
    return Comparison(model.label, model, tuple(values), tuple(infos), refused, errors, tuple(findings),
                      tuple(disagreements), len(q), skipped, floating, as_loaded, ", ".join(jacobians))


def verdict_line(c: Comparison) -> str:
    """The verdict as the report's title says it: ``agree``, ``DISAGREE``, or ``NOT
    COMPARED`` with who could not load the file (cbkit first: it is a party, and the
    engines agreeing among themselves does not make the file agree)."""
    if c.verdict == AGREE:
        return "agree"
    if c.verdict == DISAGREE:
        return "DISAGREE"
    who = sorted(c.refused, key=lambda n: (n != "cbkit", n))
    if not who:
        return f"NOT COMPARED ({len(c.parties)} {'party' if len(c.parties) == 1 else 'parties'}: nothing to compare with)"
    among = [p for p in c.parties if p != "cbkit"]
    rest = (f" (cbkit could not load it; the {len(among)} engines that did agree among themselves, which is no "
            "verdict on cbkit)" if "cbkit" in c.refused and len(among) >= 2 else
            f" (the {len(c.parties)} other parties agree)" if len(c.parties) >= 2 else
            " (could not load it)")
    return f"NOT COMPARED by {', '.join(who)}{rest}"


def grouped_findings(findings) -> list[tuple[str, list[str], str]]:
    """The findings with the same element and the same text, one entry for all the joints
    or links they name: ``(element, [where, ...], detail)`` in first-seen order (an
    agreeing solo12's twelve identical ``limits`` findings are one line)."""
    groups: dict = {}
    for f in findings:
        groups.setdefault((f.element, f.detail), []).append(f.where)
    return [(element, wheres, detail) for (element, detail), wheres in groups.items()]


#: the findings whose ``where`` is a joint (the others name links, or a file)
_JOINT_ELEMENTS = frozenset({"damping", "friction", "rotor_inertia", "limits", "mimic", "axis"})


def _at(element: str, wheres: list[str], shown: int = 12) -> str:
    """``at j1``; ``at 12 joints: FL_HAA, FL_HFE, ...`` (past ``shown``: how many more)."""
    if len(wheres) == 1:
        return f"at {wheres[0]}"
    names = ", ".join(wheres[:shown]) + (f", ... and {len(wheres) - shown} more" if len(wheres) > shown else "")
    return f"at {len(wheres)} {'joints' if element in _JOINT_ELEMENTS else 'links'}: {names}"


def comparison_markdown(c: Comparison) -> str:
    """The comparison as Markdown: verdict, the pairwise table, disagreements with their
    causes, the findings, and how each engine was set up."""
    m = c.model
    verdict = verdict_line(c)
    what = (f"Whole tree below {m.base}" + (" on a free root" if c.floating else "") if m.whole
            else f"Chain {m.base} -> {m.tip}")
    lines = [f"# {c.label}: {verdict}", "",
             f"{what}, {m.dof} coordinates ({', '.join(m.coordinates)}); {c.states} states "
             "(seeded random, the zero pose, each coordinate at its limits).", ""]
    labels = [label for _, label, _ in ENGINE_QUANTITIES]
    tol = {label: tolerance(t) for _, label, t in ENGINE_QUANTITIES}
    lines += ["| pair | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for (a, b), row in c.errors.items():
        cells = [f"{row[l][0]:.1e}" + (" **!**" if row[l][0] > tol[l] else "") for l in labels]
        lines.append(f"| {a} vs {b} | " + " | ".join(cells) + " |")
    lines += ["", "Largest error over the states, relative to the quantity's magnitude or the model's own scale (FK: "
              + ("every link's frame" if m.whole else "the tip frame")
              + (f"; J and Jdot qd: {c.frame}'s" if c.frame else "") + "); tolerances "
              + ", ".join(f"{l} {tol[l]:.0e}" for l in labels)
              + " (FD: or cond(M) x 10 n x eps at the state, what its conditioning allows, whichever is larger).", ""]
    go_on = c.go_on()
    for name, why in c.refused.items():
        more = f" To go on without it: `{go_on}`." if name != "cbkit" and go_on else ""
        lines.append(f"- **{name} could not load it**: {why}.{more}")
    if c.skipped:
        from .engines import missing_engine_hint

        lines.append(f"- {missing_engine_hint(c.skipped)}")
    if c.refused or c.skipped:
        lines.append("")
    if c.disagreements:
        lines += ["## Disagreements", ""]
        for d in c.disagreements:
            cause = ", ".join(f"`{f.element}` at {f.where}" for f in d.causes) or (
                "**unexplained**: no element of the URDF that cbkit knows moves this quantity in either party "
                "(a reading cbkit does not know, or an engine bug)")
            lines.append(f"- **{d.a} vs {d.b}, {d.quantity}**: {d.error:.2e} > {d.tolerance:.0e} "
                         f"(worst state #{d.worst_state}); cause: {cause}")
        lines += ["", "The causes are described below.", ""]
    if c.as_loaded:
        lines += ["## As loaded: what each engine's defaults do to this file", "",
                  "| engine | default | quantities it moves | largest error against the normalised reference |",
                  "|---|---|---|---|"]
        ref = next((p for p in c.parties if p not in ("mujoco", "drake", "pybullet")), None)
        for f in c.findings:
            for party in sorted(f.parties & set(ENGINE_NAMES)):
                if not f.affects or f.element in ("triangle_inequality", "not_positive_definite", "massless_with_inertia"):
                    continue
                worst = [c.errors.get((ref, party), c.errors.get((party, ref), {})).get(qty, (float("nan"), 0))[0]
                         for qty in sorted(f.affects)] if ref else []
                size = max(worst) if worst else float("nan")
                lines.append(f"| {party} | `{f.element}` at {f.where} | {', '.join(sorted(f.affects))} | "
                             + (f"{size:.1e} vs {ref}" if ref else "n/a") + " |")
        lines.append("")
    lines += ["## What the diagnosis read in the URDF", ""]
    lines += [f"- `{element}` {_at(element, wheres)}: {detail}" for element, wheres, detail in grouped_findings(c.findings)] \
        or ["- nothing engines read differently"]
    lines += ["", "## How each engine was set up", ""]
    lines += [f"- **{e.name} {e.version}**: " + "; ".join(e.settings) for e in c.engines]
    return "\n".join(lines) + "\n"


def comparison_data(c: Comparison) -> dict:
    """The comparison as JSON-ready data."""
    return {
        "urdf": c.label,
        "agree": c.agree,
        "verdict": c.verdict,
        "frame": c.frame,
        "base": c.model.base,
        "tip": c.model.tip,
        "coordinates": list(c.model.coordinates),
        "states": c.states,
        "parties": list(c.parties),
        "refused": dict(c.refused),
        "skipped": list(c.skipped),
        "floating": c.floating,
        "whole": c.model.whole,
        "as_loaded": c.as_loaded,
        "errors": {f"{a} vs {b}": {q: {"error": e, "worst_state": w} for q, (e, w) in row.items()}
                   for (a, b), row in c.errors.items()},
        "disagreements": [{"a": d.a, "b": d.b, "quantity": d.quantity, "error": d.error, "tolerance": d.tolerance,
                           "worst_state": d.worst_state, "causes": [f.element for f in d.causes]} for d in c.disagreements],
        "findings": [{"element": f.element, "where": f.where, "detail": f.detail} for f in c.findings],
        "engines": [{"name": e.name, "version": e.version, "settings": list(e.settings)} for e in c.engines],
    }


def write_comparison(c: Comparison, out) -> list:
    """Write ``compare.md`` and ``compare.json`` into the folder ``out``."""
    import json
    from pathlib import Path

    from cbkit.files import write_text_atomic

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "compare.md", out / "compare.json"]
    write_text_atomic(paths[0], comparison_markdown(c))
    write_text_atomic(paths[1], json.dumps(comparison_data(c), indent=2, sort_keys=True))
    return paths


def values_per_state(nv: int, frames: int) -> int:
    """Float64 values one party's answers hold for one compared state: ``frames`` 4x4
    frames, the mass matrix, the Jacobian and its d/dt, the vectors (tau, g, bias, qdd)."""
    return 16 * max(1, frames) + nv * nv + 6 * nv + 6 + 4 * nv


def _work_per_state(nv: int, frames: int) -> int:
    """Float64 values the largest array of cbkit's answers holds for one state while it
    computes them: its Jacobians run its kinematics once per velocity (``nv`` unit
    rates), each with every C-B frame's 4x4 matrix (``frames``)."""
    return 16 * max(1, nv) * max(1, frames)


def check_compare_size(model: UrdfModel, states: int, floating: bool = False, parties: int = 1 + len(ENGINE_NAMES)) -> None:
    """Refuse, before anything is allocated, a comparison whose answers would pass
    :data:`cbkit.state.MAX_BATCH_VALUES` (``--states 10000000``: 12 GiB ended in a
    MemoryError): the message gives the size and the most ``--states`` that fits (the
    zero pose and the 2 x dof limit states come on top of them). cbkit's own work is
    done in blocks of states (:func:`_in_blocks`), so only the answers count.

    Raises
    ------
    InputError
    """
    from cbkit.errors import InputError
    from cbkit.state import MAX_BATCH_VALUES

    extra = 1 + 2 * model.dof
    total = int(states) + extra
    frames = len(model.links) if (model.whole or floating) else 1
    per = max(1, parties) * values_per_state(model.dof + (6 if floating else 0), frames)
    if total * per <= MAX_BATCH_VALUES:
        return
    fits = MAX_BATCH_VALUES // per - extra
    advice = (f"give --states {fits:,} or fewer" if fits >= 1 else
              "too large to compare at once even with --states 1 (compare a chain of it: --tip LINK)")
    raise InputError(f"{model.label}: --states {states:,} and the zero pose and {2 * model.dof} limit states make "
                     f"{total:,} states; {max(1, parties)} parties' answers hold {per:,} values a state ({model.dof} "
                     f"coordinates, {frames} frames): {total * per * 8 / 2**30:.2f} GiB, above the "
                     f"{MAX_BATCH_VALUES * 8 / 2**30:g} GiB a command may allocate (MAX_BATCH_VALUES); {advice}")


def _in_blocks(fn, robot, q, qd, qdd) -> dict:
    """``fn(q, qd, qdd)`` (a dict of arrays, one row a state) over blocks of states, so
    that cbkit's work arrays stay below an eighth of :data:`cbkit.state.MAX_BATCH_VALUES`
    (chain_200's whole tree over 421 states asked 2 GiB at once); the rows joined."""
    from cbkit.state import MAX_BATCH_VALUES

    rows = max(1, MAX_BATCH_VALUES // 8 // _work_per_state(robot.nv, robot.n + 2))
    if len(q) <= rows:
        return fn(q, qd, qdd)
    parts = [fn(q[s:s + rows], qd[s:s + rows], qdd[s:s + rows]) for s in range(0, len(q), rows)]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def urdf_sources(paths) -> list:
    """The URDF files of ``paths``: files as given, folders searched recursively for
    ``*.urdf`` (sorted). Raises :class:`~cbkit.errors.InputError` naming a path that is
    neither, or a folder without URDF files."""
    from pathlib import Path

    from cbkit.errors import InputError

    out = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(p.rglob("*.urdf"))
            if not found:
                raise InputError(f"{p}: a folder without .urdf files")
            out += found
        elif p.is_file():
            out.append(p)
        else:
            raise InputError(f"{p}: no such file or folder")
    return out


def comparison_summary(c: Comparison) -> dict:
    """One comparison as a row of the many-files table: its ``verdict`` (and ``agree``),
    per pair of parties ``agree`` or ``disagree: <causes>``, where a quantity that nothing
    explains is a cause of its own, ``unexplained <quantity>`` (never hidden by another
    quantity's named cause); ``unexplained``: each such disagreement with its error; and
    the parties that could not load the file with their reasons."""
    pairs = {}
    for (a, b) in c.errors:
        ds = [d for d in c.disagreements if (d.a, d.b) == (a, b)]
        if not ds:
            pairs[f"{a} vs {b}"] = "agree"
        else:
            causes = sorted({f.element for d in ds for f in d.causes}) + [f"unexplained {d.quantity}" for d in ds
                                                                          if not d.causes]
            pairs[f"{a} vs {b}"] = "disagree: " + ", ".join(causes)
    unexplained = [{"pair": f"{d.a} vs {d.b}", "quantity": d.quantity, "error": d.error} for d in c.disagreements
                   if not d.causes]
    return {"urdf": c.label, "agree": c.agree, "verdict": c.verdict, "pairs": pairs, "refused": dict(c.refused),
            "unexplained": unexplained, "skipped": list(c.skipped), "go_on": c.go_on() if c.refused else ""}


def row_verdict(row: dict) -> str:
    """The verdict of a many-files row (:func:`comparison_summary`, or a row with the
    ``error`` of a file that could not be compared): :data:`AGREE` only where the
    comparison said so and no party refused the file, cbkit included."""
    if "error" in row:
        return NOT_COMPARED
    verdict = row.get("verdict")
    if verdict not in VERDICT_EXIT:  # a row from elsewhere: its pairs and refusals decide
        verdict = (DISAGREE if any(v != "agree" for v in row.get("pairs", {}).values()) else
                   NOT_COMPARED if row.get("refused") or len(row.get("pairs", {})) < 1 else AGREE)
    if verdict == AGREE and (row.get("refused") or not row.get("agree", False)):
        return NOT_COMPARED
    return verdict


def many_exit_code(rows) -> int:
    """The exit status of many files: 1 when any file disagrees, else 2 when any could not
    be compared (a party refused it, or it could not be read), else 0 (every file agrees)."""
    verdicts = {row_verdict(r) for r in rows}
    if DISAGREE in verdicts:
        return VERDICT_EXIT[DISAGREE]
    return VERDICT_EXIT[NOT_COMPARED] if NOT_COMPARED in verdicts or not rows else VERDICT_EXIT[AGREE]


def printable(value):
    """``value`` with every string printable: a file name that is not UTF-8 (a byte
    ``\\xff`` Python keeps as a lone surrogate) written as its escape ``\\xff``, so the
    row prints and saves instead of ending the run in a UnicodeEncodeError."""
    if isinstance(value, str):
        return value.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")
    if isinstance(value, dict):
        return {printable(k): printable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(printable(v) for v in value)
    return value


def _error_row(source, why: str) -> dict:
    return {"urdf": str(source), "agree": False, "pairs": {}, "refused": {}, "skipped": [], "go_on": "", "error": why}


def _compare_task(args) -> dict:
    """A worker's comparison of one file (module level, so a process pool can send it)."""
    source, kwargs = args
    import time

    start = time.perf_counter()
    try:
        row = comparison_summary(compare_urdf(source, **kwargs))
        # each reason once: "pybullet: refused (...)", not "pybullet: pybullet: refused (...)"
        row["refused"] = {k: v.removeprefix(f"{k}: ") for k, v in row["refused"].items()}
    except CBKitError as exc:
        row = _error_row(source, exc.one_line())
    except MemoryError:
        row = _error_row(source, f"{source}: too large to compare in this machine's memory (give fewer --states)")
    except Exception as exc:  # an engine failing in a way cbkit does not know: a row, not the end of the run
        row = _error_row(source, f"{source}: unexpected {type(exc).__name__}: {' '.join(str(exc).split())}")
    row["seconds"] = time.perf_counter() - start
    return printable(row)


#: the most ``--jobs`` a many-file run takes; more is refused as a mistake (a pool of a
#: billion processes), and any value is capped at the files and the cores (:func:`pool_size`)
MAX_JOBS = 1024


def usable_cores() -> int:
    """The cores this process may run on (its affinity mask, else the machine's count)."""
    import os

    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def pool_size(jobs: int, files: int) -> int:
    """The worker processes of a many-file run asked for ``jobs`` at once: at most
    one per file and one per core (more only wait, each holding its engines' memory).

    Raises
    ------
    InputError
        ``jobs`` below 1 or above :data:`MAX_JOBS`.
    """
    from cbkit.errors import InputError

    if isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or jobs < 1:
        raise InputError(f"--jobs must be a whole number at least 1, got {jobs!r}")
    if jobs > MAX_JOBS:
        raise InputError(f"--jobs {jobs:,}: at most {MAX_JOBS} (a pool is capped at the files and the cores anyway: "
                         f"here {usable_cores()} cores)")
    return max(1, min(int(jobs), files, usable_cores()))


def _pool_worker_start(parent: int) -> None:
    """Each pool worker's start: Ctrl-C is the parent's to handle (a terminal sends it to
    the whole process group: no worker traceback), and the worker dies with its parent
    (Linux ``PR_SET_PDEATHSIG``, checked once against a parent already gone): a killed
    run leaves no worker behind."""
    import os
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: the parent's cleanup below still ends the pool
        pass
    if os.getppid() != parent:
        os._exit(1)


def _end_pool(pool) -> None:
    """Stop a process pool now: queued files cancelled, running workers killed (an
    interrupt or an error in the parent must not wait for every file, nor leave workers)."""
    processes = list(getattr(pool, "_processes", {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)  # gone from the pool once it is shut down
    for p in processes:
        try:
            p.kill()
        except (OSError, ValueError, AttributeError):
            pass
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        try:
            p.join(5)
        except (OSError, ValueError, AssertionError, AttributeError):
            pass
    if manager is not None:  # it closes its wake-up pipe as it ends: before the interpreter's exit hook
        manager.join(5)      # writes to that pipe (a race that printed "Bad file descriptor" at exit)


#: the thread pools a many-file worker limits to one thread (the pool has a process per core)
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")

_OPENBLAS_CALLS = (("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
                   ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
                   ("openblas_get_num_threads", "openblas_set_num_threads"))


def _loaded_openblas() -> list:
    """``(get, set)`` thread-count calls of every OpenBLAS this process has loaded (numpy's,
    scipy's), found in ``/proc/self/maps`` (Linux; elsewhere none)."""
    import ctypes

    try:
        with open("/proc/self/maps") as maps:
            paths = sorted({line.split()[-1] for line in maps if "openblas" in line.lower() and "/" in line})
    except OSError:
        return []
    out = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for get, put in _OPENBLAS_CALLS:
            if hasattr(lib, get) and hasattr(lib, put):
                out.append((getattr(lib, get), getattr(lib, put)))
                break
    return out


class one_thread_per_worker:
    """Meanwhile (a ``with`` block), each process a many-file run (:func:`compare_many`,
    the zoo) starts computes on one thread:
    the pool already has one worker per core, and a worker's BLAS (OpenBLAS) or OpenMP
    threads beside it only wait on each other on a loaded machine (measured: Tiago dual's
    comparison 41 s with numpy's two OpenBLAS threads, 15 s with one; a 110 x 110 solve
    and product 0.05 s alone, 0.4 to 2.4 s under other jobs' load). Sets
    :data:`THREAD_VARIABLES` where the user has not (the forked workers, and the engine
    worker each starts, read them; numba only where it is not imported yet) and the
    loaded OpenBLAS's own count (read once, at its load); both are given back at the
    end. ``jobs`` below 2: nothing is changed (the one process may use every core)."""

    def __init__(self, jobs: int):
        self.jobs = jobs
        self._env: dict = {}
        self._blas: list = []

    def __enter__(self):
        import os
        import sys

        if self.jobs < 2:
            return self
        for var in THREAD_VARIABLES:
            if var == "NUMBA_NUM_THREADS" and "numba" in sys.modules:
                continue  # numba read its count at its import: this process's is kept
            if var not in os.environ:
                self._env[var] = None
                os.environ[var] = "1"
        if "OPENBLAS_NUM_THREADS" in self._env:  # the user did not choose a count
            for get, put in _loaded_openblas():
                self._blas.append((put, int(get())))
                put(1)
        return self

    def __exit__(self, *exc):
        import os

        for var in self._env:
            os.environ.pop(var, None)
        for put, n in self._blas:
            put(n)
        self._env, self._blas = {}, []
        return False


def _pool(workers: int):
    import os
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=workers, initializer=_pool_worker_start, initargs=(os.getpid(),))


def compare_many(sources, jobs: int = 1, progress: bool = True, options: dict | None = None,
                 scheduler: str | None = None, **kwargs) -> list[dict]:
    """:func:`compare_urdf` on many files, ``jobs`` at a time in a process pool (each file
    is independent; capped by :func:`pool_size`), with a progress bar; the rows of
    :func:`comparison_summary` in the order of ``sources`` (a file that cannot be read:
    its ``error``; names that are not UTF-8 escaped). ``options`` maps a source (as
    given) to keyword arguments of its own, over ``kwargs``. ``scheduler``: the address
    of a running Dask cluster (``dask.distributed``, the ``cluster`` extra) that takes the
    same tasks instead of the local pool (each file's text travels with its task, so the
    workers need no shared folder). An interrupt kills the pool's workers before it
    propagates; a killed parent takes them with it (:func:`_pool_worker_start`)."""
    from tqdm import tqdm

    options = options or {}
    tasks = [(str(s), {**kwargs, **options.get(s, options.get(str(s), {}))}) for s in sources]
    workers = pool_size(jobs, len(tasks)) if scheduler is None else 1
    bar = tqdm(total=len(tasks), desc="compare", unit="file", disable=not progress, leave=False)
    try:
        if scheduler is not None:
            return [printable(r) for r in _compare_on_cluster(tasks, scheduler, bar)]
        if workers <= 1:
            rows = []
            for t in tasks:
                rows.append(_compare_task(t))
                bar.update()
            return rows
        with one_thread_per_worker(workers):  # the workers fork at their first task: one thread each
            return _pooled(tasks, workers, bar)
    finally:
        bar.close()


def _pooled(tasks: list, workers: int, bar) -> list:
    """:func:`compare_many`'s tasks in a pool of ``workers`` processes; a task whose
    process an engine killed is run again alone, so that only the culprit's row says so."""
    from concurrent.futures import as_completed
    from concurrent.futures.process import BrokenProcessPool

    rows: list = [None] * len(tasks)
    pool = _pool(workers)
    try:
        futures = {pool.submit(_compare_task, t): k for k, t in enumerate(tasks)}
        for future in as_completed(futures):
            try:
                rows[futures[future]] = future.result()
                bar.update()
            except BrokenProcessPool:  # an engine killed its process; the others are retried below
                pass
    except BaseException:
        _end_pool(pool)
        raise
    pool.shutdown(wait=True)
    for k, t in enumerate(tasks):  # one at a time in a process of its own: only the culprit crashes
        if rows[k] is None:
            alone = _pool(1)
            try:
                rows[k] = alone.submit(_compare_task, t).result()
            except BrokenProcessPool:
                rows[k] = printable(_error_row(t[0], f"{t[0]}: an engine ended the process (a C++ abort or a "
                                                  "segmentation fault); compare it with --engines to find which"))
            except BaseException:
                _end_pool(alone)
                raise
            alone.shutdown(wait=True)
            bar.update()
    return rows


#: seconds the scheduler has to answer (the TCP connection, then its first bytes)
SCHEDULER_TIMEOUT = 5.0


def scheduler_address(address: str) -> tuple[str, int] | None:
    """The host and port of a ``--scheduler`` address: ``tcp://host:port`` or
    ``host:port`` (Dask's default protocol); None for ``inproc://`` (a cluster in this
    process, as a Python caller may start one). Raises
    :class:`~cbkit.errors.InputError` for anything else: an empty address, another
    protocol (``tls://`` needs a security configuration cbkit does not take; ``ucx://``,
    ``ws://`` are not what a cluster of files needs), no port."""
    from cbkit.errors import InputError

    text = address.strip()
    if not text:
        raise InputError("--scheduler: an empty address; give the Dask scheduler's tcp://HOST:PORT")
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    if scheme.lower() == "inproc":
        return None
    if scheme.lower() != "tcp":
        raise InputError(f"--scheduler {address}: the {scheme}:// protocol is not supported; give tcp://HOST:PORT "
                         "(TLS needs a security configuration cbkit does not take)")
    host, colon, port = rest.rstrip("/").rpartition(":")
    host = host.strip("[]")
    if not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError(f"--scheduler {address}: not HOST:PORT (tcp://127.0.0.1:8786, say)")
    return host, int(port)


def probe_scheduler(address: str, timeout: float = SCHEDULER_TIMEOUT) -> None:
    """Check that a Dask scheduler answers at ``address`` before any client is made: the
    TCP connection within ``timeout`` seconds, and its first bytes (a Dask server speaks
    first: the 8-byte length of its handshake) within ``timeout`` more. An HTTP server
    listening there says nothing (Dask's client would wait, or read its reply as a frame
    length: "Unable to allocate 3.07 EiB").

    Raises
    ------
    CBKitError
        One line: the address and what did not answer.
    """
    import socket
    import struct

    where = scheduler_address(address)
    if where is None:  # in this process: nothing to probe
        return
    host, port = where
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except socket.timeout:
        raise CBKitError(f"--scheduler {address}: no answer within {timeout:g} s") from None
    except OSError as exc:
        raise CBKitError(f"--scheduler {address}: cannot connect: {exc.strerror or exc}") from None
    try:
        sock.settimeout(timeout)
        head = b""
        while len(head) < 8:
            chunk = sock.recv(8 - len(head))
            if not chunk:
                break
            head += chunk
    except socket.timeout:
        raise CBKitError(f"--scheduler {address}: something listens there but does not speak as a Dask scheduler "
                         f"(nothing within {timeout:g} s)") from None
    except OSError as exc:
        raise CBKitError(f"--scheduler {address}: the connection failed: {exc.strerror or exc}") from None
    finally:
        sock.close()
    if len(head) < 8 or not 0 < struct.unpack("<Q", head)[0] < 2**20:
        raise CBKitError(f"--scheduler {address}: something listens there but it is not a Dask scheduler "
                         f"(its first bytes: {head[:8]!r})")


def _compare_on_cluster(tasks, scheduler: str, bar) -> list[dict]:
    """The tasks on a Dask cluster: each file read here and sent as text (named as the file)."""
    from pathlib import Path

    scheduler_address(scheduler)  # the address's form, before anything is imported
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise CBKitError("--scheduler needs dask.distributed: pip install '.[cluster]' in a checkout of cbkit") from None
    probe_scheduler(scheduler)
    try:
        client = Client(scheduler, timeout=3 * SCHEDULER_TIMEOUT)
    except (OSError, TimeoutError, ValueError, TypeError, MemoryError) as exc:
        raise CBKitError(f"--scheduler {scheduler}: cannot reach the Dask scheduler: "
                         f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}") from None
    try:
        shipped = []
        for path, kw in tasks:
            try:
                text = Path(path).read_text(encoding="utf-8")
            except (OSError, UnicodeDecodeError) as exc:
                text = None
                kw = {**kw, "_unreadable": f"{path}: cannot read: {exc}"}
            shipped.append((path, text, kw))
        futures = {client.submit(_compare_shipped, t, pure=False): k for k, t in enumerate(shipped)}
        rows: list = [None] * len(tasks)
        for future in as_completed(futures):
            rows[futures[future]] = future.result()
            bar.update()
        return rows
    finally:
        client.close()


def _compare_shipped(task) -> dict:
    """A cluster worker's task: the URDF's text as the file (its name kept for the report)."""
    path, text, kw = task
    if text is None:
        return _error_row(path, kw["_unreadable"])
    row = _compare_task((text, kw))
    row["urdf"] = path
    return row


def many_markdown(rows: list[dict]) -> str:
    """The many-files table: one row per model, one column per pair of parties."""
    pairs = list(dict.fromkeys(p for r in rows for p in r["pairs"]))
    agreeing = sum(row_verdict(r) == AGREE for r in rows)
    lines = [f"# cbkit compare: {agreeing} of {len(rows)} files agree", "",
             "| model | verdict | " + " | ".join(pairs) + " | not loaded |", "|---|---|" + "---|" * (len(pairs) + 1)]
    for r in rows:
        verdict = "ERROR" if "error" in r else {AGREE: "agree", DISAGREE: "DISAGREE"}.get(row_verdict(r), "NOT COMPARED")
        refused = "; ".join(f"{k}: {v}" for k, v in r["refused"].items()) or r.get("error", "")
        from cbkit.model import markdown_cell  # a file name with | or a newline stays one cell of one row

        lines.append(f"| {markdown_cell(r['urdf'])} | {verdict} | " + " | ".join(_pair_cell(r, p) for p in pairs)
                     + f" | {markdown_cell(refused)} |")
    return "\n".join(lines) + "\n"


def _pair_cell(row: dict, pair: str) -> str:
    """A pair's cell of a row: its result, or ``not loaded`` where one of its parties
    could not load the file (never blank where the row's verdict depends on it)."""
    if pair in row.get("pairs", {}):
        return row["pairs"][pair]
    return "not loaded" if set(pair.split(" vs ")) & set(row.get("refused", {})) else ""


def write_many(rows: list[dict], out) -> list:
    """Write ``summary.md``, ``summary.html`` and ``summary.json`` into the folder ``out``."""
    import html
    import json
    from pathlib import Path

    from cbkit.files import write_text_atomic

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    pairs = list(dict.fromkeys(p for r in rows for p in r["pairs"]))
    cell = lambda v: f"<td class='{'ok' if v == 'agree' else 'bad'}'>{html.escape(v)}</td>"  # noqa: E731
    body = "".join(
        f"<tr><td>{html.escape(r['urdf'])}</td>" + cell(row_verdict(r)) + "".join(cell(_pair_cell(r, p)) for p in pairs)
        + f"<td>{html.escape('; '.join(f'{k}: {v}' for k, v in r['refused'].items()) or r.get('error', ''))}</td></tr>"
        for r in rows)
    page = ("<!doctype html><meta charset='utf-8'><title>cbkit compare</title><style>td{padding:2px 6px}"
            ".ok{background:#dfd}.bad{background:#fdd}</style><table><tr><th>model</th><th>verdict</th>"
            + "".join(f"<th>{html.escape(p)}</th>" for p in pairs) + "<th>not loaded</th></tr>" + body + "</table>")
    paths = [out / "summary.md", out / "summary.html", out / "summary.json"]
    write_text_atomic(paths[0], many_markdown(rows))
    write_text_atomic(paths[1], page)
    write_text_atomic(paths[2], json.dumps(rows, indent=2, sort_keys=True))
    return paths


# -- a closed-chain mechanism: its closures against the engines ------------------------------

#: what separates a soft engine's constrained dynamics from cbkit's rigid one: the cause a
#: mechanism comparison names for a difference within the stated softness
SOFTNESS_CAUSE = {
    "mujoco": "MuJoCo's soft equality constraints: each row regularised by (1-d)/d A_ii at solimp d = 0.9999 "
              "(docs/closed-chains.md)",
    "drake": "Drake SAP's near-rigid constraints: each row regularised by beta^2/(4 pi^2) W_ii, beta = 0.1 "
             "(Drake's kBeta; docs/closed-chains.md)",
}


@dataclass(frozen=True)
class MechanismComparison:
    """``cbkit compare`` of a robot with loops: its constrained dynamics (assembled states
    from seeded actuated values) against each engine, :func:`cbkit.validation.loops_check.
    closure_checks`' rows, with a verdict (:data:`AGREE`, :data:`DISAGREE`, :data:`NOT_COMPARED`)."""

    robot: str
    rows: tuple
    states: int
    seed: int

    @property
    def verdict(self) -> str:
        run = [r for r in self.rows if r.status != "skipped"]
        if any(r.status == "FAIL" for r in run):
            return DISAGREE
        if not run or any(r.status == "not compared" for r in run):
            return NOT_COMPARED
        return AGREE

    @property
    def exit_code(self) -> int:
        return VERDICT_EXIT[self.verdict]

    def findings(self) -> list[str]:
        """One line per engine: agreement (rigid: exact; soft: within the softness, whose
        cause is named), a difference beyond it, a refusal, or a skip."""
        out = []
        for engine in dict.fromkeys(r.engine for r in self.rows):
            rows = [r for r in self.rows if r.engine == engine]
            if rows[0].status in ("skipped", "not compared"):
                out.append(f"{engine}: {rows[0].status}: {rows[0].why}")
                continue
            worst = ", ".join(f"{r.quantity} {r.error:.1e}" + (f" (bound {r.bound:.1e})" if r.basis == "closure_soft" else "")
                              for r in rows)
            bad = [r for r in rows if r.status == "FAIL"]
            if engine not in SOFTNESS_CAUSE:
                out.append(f"{engine}: {'disagree' if bad else 'agree'}, rigid, to the tolerance "
                           f"{rows[0].bound:.0e}: {worst}")
            elif bad:
                out.append(f"{engine}: disagree: beyond the softness of {SOFTNESS_CAUSE[engine]}: {worst}")
            else:
                out.append(f"{engine}: agree within its softness, the cause of the difference: "
                           f"{SOFTNESS_CAUSE[engine]}: {worst}")
        return out


def compare_mechanism(robot, engines=None, states: int = 200, seed: int = 0) -> MechanismComparison:
    """Compare a robot with loops against the engines by its closures (``cbkit compare
    MECHANISM``): Pinocchio's rigid ``constraintDynamics`` at ``states`` seeded closed
    states, MuJoCo (50 at most) and Drake (20 at most) within their stated softness."""
    from cbkit.errors import InputError

    from .loops_check import closure_checks

    if not robot.loops:
        raise InputError(f"{robot.name}: has no loops: compare its URDF export, or two descriptions A B")
    from cbkit.loops import mechanism_problems

    problems = mechanism_problems(robot)  # a home pose that does not assemble, no degree of freedom left
    if problems:
        raise InputError("; ".join(problems))  # each names the robot and the loop
    engines = available_engines() if engines is None else tuple(engines)
    return MechanismComparison(robot.name, tuple(closure_checks(robot, engines, seed, states)), states, seed)


def mechanism_markdown(c: MechanismComparison) -> str:
    """The mechanism comparison as Markdown: the verdict, one line per engine, the table."""
    lines = [f"# {c.robot}: {c.verdict}", "",
             f"The closed mechanism's constrained dynamics (assembled from seeded actuated values near home, seed "
             f"{c.seed}; closed rates; random forces) against each engine (validation/loops_check.py).", ""]
    lines += [f"- {f}" for f in c.findings()] + [""]
    lines += ["| engine | quantity | states | error | bound | result |", "|---|---|---|---|---|---|"]
    lines += [f"| {r.engine} | {r.quantity} | {r.states} | {r.error:.2e} | {r.bound:.2e} | {r.status} |"
              for r in c.rows if r.status not in ("skipped", "not compared")]
    return "\n".join(lines) + "\n"


def write_mechanism_comparison(c: MechanismComparison, out) -> list:
    """Write ``compare.md`` and ``compare.json`` of a mechanism comparison into ``out``."""
    import json
    from pathlib import Path

    from cbkit.files import write_text_atomic

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "compare.md", out / "compare.json"]
    write_text_atomic(paths[0], mechanism_markdown(c))
    data = {"robot": c.robot, "verdict": c.verdict, "exit_code": c.exit_code, "states": c.states, "seed": c.seed,
            "findings": c.findings(), "checks": [r.as_dict() for r in c.rows]}
    write_text_atomic(paths[1], json.dumps(data, indent=2, sort_keys=True))
    return paths
