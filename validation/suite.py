"""The validation suite: named checks of cbkit against Pinocchio over scenarios.

A *scenario* is a batch of states ``(q, qd, qdd)``: the robot's thesis sweep, seeded
random states within the limits, and edge states. A *check* compares one quantity
(frames, velocities, accelerations, tau, joint forces and moments, matrix vs recursive)
over a scenario and yields a :class:`CheckResult`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from itertools import combinations
from dataclasses import dataclass, field, fields

import numpy as np

from cbkit.backend import compiled_available
from cbkit.converters.urdf import frame_link_name, from_urdf, to_urdf
from cbkit.dynamics import inverse_dynamics, rnea
from cbkit.errors import CBKitError, EngineError
from cbkit.kinematics import derivative_sums, forward_kinematics, frame_pose
from cbkit.model import JointType, Robot
from cbkit.notation import com_in_body
from cbkit.randomize import random_states
from cbkit.rigid_body import all_terms, mass_matrix
from cbkit.sweep import sweep_states

from .engines import ENGINE_NAMES

from .pinocchio_ref import PinocchioReference, reference_dynamics
from .tolerances import tolerance, within

__all__ = ["CheckResult", "Scenario", "scenarios", "run_checks", "scaled_error", "check_result", "urdf_checks", "round_trip_checks",
           "ENGINE_QUANTITIES", "agreement_checks", "metric_floors", "robot_floors", "cbkit_values", "engine_values", "robot_engines"]


@dataclass(frozen=True, eq=False)
class Scenario:
    """A named batch of states, each array of shape (N, dof), SI units."""

    name: str
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


@dataclass(frozen=True, eq=False)
class CheckResult:
    """Outcome of one check on one scenario of one robot."""

    robot: str
    check: str
    scenario: str
    states: int
    max_abs: float
    max_rel: float
    tolerance: float
    passed: bool
    worst_state: int
    engine: str = ""  # the reference engine ("pinocchio"), a pair ("mujoco vs drake"), or "" for cbkit alone
    quantity: str = ""  # FK, tau, M, g, bias for the engine checks
    rel_errors: np.ndarray = field(default_factory=lambda: np.zeros(0), compare=False, repr=False)

    def as_dict(self) -> dict:
        """The result as JSON-ready data (without the per-state errors)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "rel_errors"}


def scaled_error(value: np.ndarray, reference: np.ndarray, floor: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Per-state absolute and magnitude-scaled errors: the one error metric of cbkit.

    Parameters
    ----------
    value, reference : ndarray, shape (N, ...)
    floor : float
        The quantity's characteristic magnitude for the robot (:func:`metric_floors`):
        below it an error counts against the floor, not against a near-zero reference.

    Returns
    -------
    abs_err, rel_err : ndarray, shape (N,)
        ``max |value - reference|`` and that divided by ``max(floor, max |reference|)``.
        A state where either side holds a non-finite entry (NaN, an infinity, or a
        difference that overflows) has both errors ``inf``: infinitely wrong, never
        within a tolerance (a NaN compares false with every bound, so it would pass a
        ``> tol`` test and be taken for agreement).
    """
    value, reference = np.asarray(value, dtype=float), np.asarray(reference, dtype=float)
    N = value.shape[0]
    with np.errstate(all="ignore"):
        diff = np.abs(value - reference).reshape(N, -1).max(axis=1, initial=0.0)
        scale = np.maximum(floor, np.abs(reference).reshape(N, -1).max(axis=1, initial=0.0))
        rel = diff / scale
    finite = (np.isfinite(value).reshape(N, -1).all(axis=1) & np.isfinite(reference).reshape(N, -1).all(axis=1)
              & np.isfinite(diff) & np.isfinite(rel))
    return np.where(finite, diff, np.inf), np.where(finite, rel, np.inf)


def metric_floors(length: float, mass: float, gravity: float) -> dict[str, float]:
    """The floor of :func:`scaled_error` per kind of quantity, from a robot's
    characteristic length L (the sum of its link lengths, m), mass M (links and payload,
    kg) and time T = 1 s (the rates of every scenario are of order 1/s):

    * frames, J: 1 and min(1, L) (rotation entries are of order 1);
    * velocities, accelerations, d/dt(J) qd: L (per second, per second squared);
    * forces: F = M (g + L / T^2); moments: F L; tau, g, bias (N m or N): min(F, F L);
    * mass matrix: min(M, M L^2); forward dynamics (rad/s^2, m/s^2): min(1, L).

    A robot of metres and tens of kilograms has floors near 1, where the metric was
    ``max(1, |reference|)``; a robot of micrometres and nanograms gets floors that small,
    so that its errors are judged relative to its own magnitudes, not in absolute SI units.
    """
    L = max(float(length), 1e-300)
    M = max(float(mass), 1e-300)
    F = M * (abs(float(gravity)) + L)
    return {
        "frames": 1.0, "derivative_sums": 1.0, "jacobian": min(1.0, L), "velocities": L, "accelerations": L,
        "forces": F, "moments": F * L, "tau": min(F, F * L), "gravity": min(F, F * L), "bias": min(F, F * L),
        "matrix_vs_recursive": min(F, F * L), "mass_matrix": min(M, M * L * L), "forward_dynamics": min(1.0, L),
    }


def robot_floors(robot: Robot) -> dict[str, float]:
    """:func:`metric_floors` of a C-B robot (L: the sum of |h| + |r| + |a| over its links and
    of each link's centre-of-mass distance from its joint centre: a link whose joint sits
    at the base origin still has the lever arm of its mass, and a floor of zero would judge
    1e-15 rad/s^2 against 1e-15)."""
    length = sum(abs(j.h) + abs(j.r) + abs(j.a) for j in robot.joints)
    length += sum(float(np.linalg.norm(c)) for c, link in zip(com_in_body(robot), robot.links) if link.mass > 0)
    return metric_floors(length, robot.total_mass, robot.gravity)


def scenarios(robot: Robot, states: int = 1000, seed: int = 0) -> list[Scenario]:
    """The standard scenarios of a robot.

    * ``sweep``: the thesis' dynamic example of the robot (:func:`cbkit.sweep.sweep_states`);
    * ``random``: ``states`` seeded states uniform within the limits, rates and
      accelerations uniform in [-2, 2];
    * ``edges``: every variable at its lower limit, at its upper limit, at zero
      (clipped into the limits: the chain stretched out as the parameters draw it),
      each with unit rates and accelerations, and the reference pose at rest.
    """
    lim = robot.limits
    variable, _, q, qd, qdd = sweep_states(robot)
    out = [Scenario(f"sweep {variable}", q, qd, qdd)]
    out.append(Scenario("random", *random_states(robot, states, seed)))
    edges_q = np.stack([lim[:, 0], lim[:, 1], np.clip(0.0, lim[:, 0], lim[:, 1]), robot.home])
    if robot.floating:  # the root where it stands at its reference, the joints at their edges
        edges_q[:, :7] = robot.home[:7]
    ones = np.ones((4, robot.nv))
    ones[3] = 0.0
    out.append(Scenario("edges", edges_q, ones, ones.copy()))
    return out


def check_result(robot: Robot, check: str, scen: Scenario, value, reference, quantity: str,
            engine: str = "", label: str = "", kind: str | None = None) -> CheckResult:
    """One check: the error metric with the robot's floor for ``kind`` (default the
    tolerance key ``quantity``) against the tolerance of ``quantity``."""
    floor = robot_floors(robot).get(kind or quantity, 1.0)
    abs_err, rel_err = scaled_error(np.asarray(value), np.asarray(reference), floor)
    worst = int(np.argmax(rel_err))
    tol = tolerance(quantity)
    return CheckResult(
        robot=robot.name,
        check=check,
        scenario=scen.name,
        states=len(scen.q),
        max_abs=float(abs_err.max()),
        max_rel=float(rel_err.max()),
        tolerance=tol,
        passed=within(rel_err.max(), tol),
        worst_state=worst,
        engine=engine,
        quantity=label,
        rel_errors=rel_err,
    )


#: longest chain the literal derivative sums (O(n^4)) are checked on
MAX_ORACLE_JOINTS = 24

#: the quantities every engine gives, as (key in the value dicts, label, tolerance key)
ENGINE_QUANTITIES = (
    ("frames", "FK", "frames"),
    ("tau", "tau", "tau"),
    ("mass_matrix", "M", "mass_matrix"),
    ("gravity", "g", "gravity"),
    ("bias", "bias", "bias"),
    ("jacobian", "J", "jacobian"),
    ("jacobian_dot_qd", "Jdot qd", "jacobian"),
    ("forward_dynamics", "FD", "forward_dynamics"),
)


#: the error metric's kind (its floor) of each engine quantity whose tolerance key says otherwise
KIND = {"jacobian_dot_qd": "accelerations"}


class LoadedEngines(dict):
    """Engines by name (a dict), and ``refused``: ``{engine: one-line reason}`` of those
    that could not load the robot (refused it, or crashed on it)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.refused: dict[str, str] = {}


def robot_engines(robot: Robot, names) -> LoadedEngines:
    """Each named engine's model of the robot's exported URDF: a chain to its last C-B
    frame, or the whole tree (floating where the robot floats). An engine that cannot
    load it is left out and named, with the reason, in the result's ``refused`` (a row
    of the report, :func:`engine_failure`, not the end of the run)."""
    from .engines import load_engine, read_urdf

    whole = not robot.is_chain or robot.floating
    model = read_urdf(to_urdf(robot), tip_link=None if whole else frame_link_name(robot.n + 1), whole=whole)
    if whole and tuple(model.coordinates) != robot.variable_names[7 if robot.floating else 0:]:
        raise EngineError(f"{robot.name}: the exported URDF's joints come in another order than C-B's")
    out = LoadedEngines()
    for name in names:
        try:
            out[name] = load_engine(name, model, robot.gravity, floating=robot.floating)
        except CBKitError as exc:
            out.refused[name] = exc.one_line()
    return out


def engine_failure(robot: Robot, engine: str, why: str, scenario: str = "load") -> CheckResult:
    """A failed check that says an engine could not load or compute the robot (a row of
    the report, instead of the end of the run)."""
    scen = Scenario(scenario, np.zeros((1, robot.nq)), np.zeros((1, robot.nv)), np.zeros((1, robot.nv)))
    return check_result(robot, f"{engine} failed: {why}", scen, np.full((1, 1), np.inf), np.zeros((1, 1)), "tau",
                        engine=engine)


def pinocchio_reference(robot: Robot, engines) -> PinocchioReference | None:
    """Pinocchio on the export as the reference of velocities, accelerations and joint
    wrenches, where its C-B mapping applies (a fixed base without mimic joints); None
    otherwise, or without Pinocchio (the engines' agreement checks still run)."""
    if "pinocchio" not in engines or robot.floating or robot.coupled:
        return None
    return PinocchioReference(robot)


def cbkit_values(robot: Robot, q, qd, qdd, tau, frames=slice(None)) -> dict[str, np.ndarray]:
    """cbkit's answers for :data:`ENGINE_QUANTITIES`, from one pass (:func:`cbkit.rigid_body.all_terms`).

    ``frames`` selects C-B frames (0-based indices into 1..n+1; all by default); the
    Jacobians are the end effector's (frame n+1); forward dynamics is under ``tau`` (None:
    the inverse dynamics' own tau).
    """
    return terms_values(all_terms(robot, q, qd, qdd, tau, frames=np.arange(1, robot.n + 2)[frames].tolist()))


def terms_values(t) -> dict[str, np.ndarray]:
    """A :class:`cbkit.rigid_body.Terms` as the values of :data:`ENGINE_QUANTITIES`."""
    return {"frames": t.frames, "tau": t.tau, "mass_matrix": t.mass_matrix, "gravity": t.gravity, "bias": t.bias,
            "jacobian": t.jacobian, "jacobian_dot_qd": t.jacobian_dot_qd, "forward_dynamics": t.forward_dynamics}


def engine_values(engine, links, q, qd, qdd, tau) -> dict[str, np.ndarray]:
    """An engine's answers for :data:`ENGINE_QUANTITIES`: frames of ``links``, Jacobians
    of the last of them, forward dynamics under ``tau``."""
    return {
        "frames": engine.frames(q, links),
        "tau": engine.inverse_dynamics(q, qd, qdd),
        "mass_matrix": engine.mass_matrix(q),
        "gravity": engine.gravity(q),
        "bias": engine.bias(q, qd),
        "jacobian": engine.jacobian(q, links[-1]),
        "jacobian_dot_qd": engine.jacobian_dot_qd(q, qd, links[-1]),
        "forward_dynamics": engine.forward_dynamics(q, qd, tau),
    }


def _fd_input(robot: Robot, scen: Scenario) -> np.ndarray:
    """The generalized forces forward dynamics is checked under: the scenario's exact
    inverse dynamics, so that every party should return the scenario's qdd."""
    return inverse_dynamics(robot, scen.q, scen.qd, scen.qdd).tau


def agreement_checks(robot: Robot, values: dict[str, dict], scen: Scenario, reference: str = "cbkit") -> Iterator[CheckResult]:
    """cbkit against every engine, then every pair of engines, on every quantity.

    Parameters
    ----------
    values : dict
        ``{"cbkit": {...}, "pinocchio": {...}, ...}`` as from :func:`cbkit_values` and
        :func:`engine_values`; the entry named ``reference`` is compared with each other
        one, and the others pairwise.
    """
    others = [n for n in values if n != reference]
    pairs = [(n, reference) for n in others if reference in values] + list(combinations(others, 2))
    for a, b in pairs:
        engine = a if b == reference else f"{a} vs {b}"
        for key, label, tol in ENGINE_QUANTITIES:
            yield check_result(robot, f"{label} [{engine}]", scen, values[a][key], values[b][key], tol, engine=engine, label=label,
                          kind=KIND.get(key, tol))


def _checks(robot: Robot, ref: PinocchioReference | None, scen: Scenario, engines: dict) -> Iterator[CheckResult]:
    """Every check on one scenario. Both computational paths are checked: the compiled
    kernels (when numba is installed) and the numpy reference; then every engine's FK,
    tau, M, g, bias, end-effector Jacobian, its d/dt(J) qd and forward dynamics against
    cbkit and against each other."""
    if engines:
        first = 2 if robot.floating else 1  # a floating robot's C-B frame 1 is the world, no URDF link
        links = [frame_link_name(k) for k in range(first, robot.n + 2)]
        tau = _fd_input(robot, scen)
        values = {"cbkit": cbkit_values(robot, scen.q, scen.qd, scen.qdd, tau, frames=slice(first - 1, None))}
        for n, e in list(engines.items()):
            try:
                values[n] = engine_values(e, links, scen.q, scen.qd, scen.qdd, tau)
            except CBKitError as exc:  # one failed row; the engine is left out of the scenarios after this one
                del engines[n]
                yield engine_failure(robot, n, exc.one_line(), scen.name)
        yield from agreement_checks(robot, values, scen)
    if ref is None:
        return
    q, qd, qdd = scen.q, scen.qd, scen.qdd
    backends = ("compiled", "numpy") if compiled_available() else ("numpy",)
    p = ref.kinematics(q, qd, qdd)
    for backend in backends:
        k = forward_kinematics(robot, q, qd, qdd, backend=backend)
        tag = "" if backend == backends[0] else f" ({backend})"
        yield check_result(robot, f"frames{tag}", scen, k.frames, p.frames, "frames", "pinocchio")
        yield check_result(robot, f"velocities{tag}", scen, k.velocities, p.velocities, "velocities", "pinocchio")
        yield check_result(robot, f"accelerations{tag}", scen, k.accelerations, p.accelerations, "accelerations", "pinocchio")
    pd = reference_dynamics(ref, q, qd, qdd)
    dyn = {f"recursive, {b}": inverse_dynamics(robot, q, qd, qdd, method="recursive", backend=b) for b in backends}
    dyn["matrix"] = inverse_dynamics(robot, q, qd, qdd, method="matrix")
    for m, d in dyn.items():
        yield check_result(robot, f"tau ({m})", scen, d.tau, pd.tau, "tau", "pinocchio")
        yield check_result(robot, f"forces ({m})", scen, d.forces[:, pd.joints], pd.forces, "forces", "pinocchio")
        yield check_result(robot, f"moments ({m})", scen, d.moments[:, pd.joints], pd.moments, "moments", "pinocchio")
    both = lambda d: np.concatenate([d.forces, d.moments], axis=-1)  # noqa: E731
    for b in backends:
        yield check_result(robot, f"matrix vs recursive ({b})", scen, both(dyn["matrix"]), both(dyn[f"recursive, {b}"]),
                      "matrix_vs_recursive")


_URDF_QUANTITIES = (
    ("points", "joint origins and tip", "frames"),
    ("axes", "joint axes", "frames"),
    ("tip", "tip frame", "frames"),
    ("velocities", "velocities", "velocities"),
    ("accelerations", "accelerations", "accelerations"),
    ("tau", "tau", "tau"),
    ("forces", "forces", "forces"),
    ("moments", "moments", "moments"),
)


def urdf_checks(ref, states: int = 1000, seed: int = 0, prefix: str = "original URDF") -> list[CheckResult]:
    """cbkit on an imported arm against Pinocchio on its original URDF.

    Parameters
    ----------
    ref : cbkit.validation.urdf_ref.UrdfReference
    """
    out = []
    for scen in scenarios(ref.robot, states, seed)[1:]:  # random and edges (no thesis sweep)
        a, b = ref.cbkit(scen.q, scen.qd, scen.qdd), ref.reference(scen.q, scen.qd, scen.qdd)
        for field_name, label, quantity in _URDF_QUANTITIES:
            out.append(check_result(ref.robot, f"{prefix}: {label}", scen, getattr(a, field_name), getattr(b, field_name), quantity))
    return out


def _tree_round_trip_checks(robot: Robot, states: int, seed: int) -> list[CheckResult]:
    """A tree's round trip C-B -> URDF -> C-B (the whole tree, floating where it floats):
    the same variables in the same order, the same frames of its named links, tau and M."""
    again = from_urdf(to_urdf(robot), gravity=robot.gravity, floating=robot.floating)
    rand = scenarios(robot, states, seed)[1]
    scen = Scenario("random (round trip)", rand.q, rand.qd, rand.qdd)
    if again.variable_names[7 if robot.floating else 0:] != robot.variable_names[7 if robot.floating else 0:]:
        raise EngineError(f"{robot.name}: the URDF round trip orders the joints otherwise: {again.variable_names}")
    names = [n for i, n in enumerate(robot.link_names) if robot.links[i].name and n in again.link_names + tuple(
        f.name for f in again.frames)]
    pose = lambda r: np.stack([frame_pose(r, scen.q, n) for n in names], axis=1)  # noqa: E731
    out = [check_result(robot, "URDF round trip: tau", scen, rnea(robot, scen.q, scen.qd, scen.qdd),
                        rnea(again, scen.q, scen.qd, scen.qdd), "tau"),
           check_result(robot, "URDF round trip: M", scen, mass_matrix(robot, scen.q), mass_matrix(again, scen.q),
                        "mass_matrix")]
    if names:
        out.append(check_result(robot, "URDF round trip: link frames", scen, pose(robot), pose(again), "frames"))
    return out


def round_trip_checks(robot: Robot, states: int = 200, seed: int = 0) -> list[CheckResult]:
    """C-B -> URDF -> C-B: the re-imported robot moves and loads like the original.

    Robots with an S joint are not round-tripped: URDF holds an S joint only as a mimic
    mechanism, which the importer (rightly, for a general URDF) refuses.
    """
    if any(j.type is JointType.S for j in robot.joints):
        return []
    if not robot.is_chain or robot.floating:
        return _tree_round_trip_checks(robot, states, seed)
    again = from_urdf(to_urdf(robot), tip_link=frame_link_name(robot.n + 1), gravity=robot.gravity)
    rand = scenarios(robot, states, seed)[1]
    scen = Scenario("random (round trip)", rand.q, rand.qd, rand.qdd)
    mov_a = [i for i, j in enumerate(robot.joints) if j.type.nvars]
    mov_b = [i for i, j in enumerate(again.joints) if j.type.nvars]
    ka = forward_kinematics(robot, scen.q, scen.qd, scen.qdd)
    kb = forward_kinematics(again, scen.q, scen.qd, scen.qdd)
    da = inverse_dynamics(robot, scen.q, scen.qd, scen.qdd)
    db = inverse_dynamics(again, scen.q, scen.qd, scen.qdd)
    pa, pb = mov_a + [robot.n], mov_b + [again.n]
    return [
        check_result(robot, "URDF round trip: frames", scen, ka.frames[:, [robot.n]], kb.frames[:, [again.n]], "frames"),
        check_result(robot, "URDF round trip: joint origins", scen, ka.positions[:, pa], kb.positions[:, pb], "frames"),
        check_result(robot, "URDF round trip: accelerations", scen, ka.accelerations[:, pa], kb.accelerations[:, pb], "accelerations"),
        check_result(robot, "URDF round trip: tau", scen, da.tau, db.tau, "tau"),
        check_result(robot, "URDF round trip: forces", scen, da.forces[:, mov_a], db.forces[:, mov_b], "forces"),
        check_result(robot, "URDF round trip: moments", scen, da.moments[:, mov_a], db.moments[:, mov_b], "moments"),
    ]


def run_checks(
    robot: Robot, states: int = 1000, seed: int = 0, progress: Callable[[], None] | None = None,
    engines=ENGINE_NAMES,
) -> list[CheckResult]:
    """Every check on every standard scenario of one robot.

    Parameters
    ----------
    robot : Robot
    states : int
        Number of random states.
    seed : int
        Seed of the random scenario.
    progress : callable, optional
        Called once after each scenario.
    engines : tuple of str, or dict of str to Engine
        Reference engines by name (:data:`~cbkit.validation.engines.ENGINE_NAMES`), or
        as loaded by :func:`robot_engines`; Pinocchio also checks velocities,
        accelerations and joint wrenches.
    """
    results = []
    if isinstance(engines, dict):
        loaded = dict(engines)  # a copy: an engine failing drops out of it
    else:
        loaded = robot_engines(robot, engines)
        results += [engine_failure(robot, n, why) for n, why in loaded.refused.items()]
    ref = pinocchio_reference(robot, loaded)
    for scen in scenarios(robot, states, seed):
        results.extend(_checks(robot, ref, scen, loaded))
        if progress is not None:
            progress()
    # the derivative-matrix recursion against the literal sums of eq. 2.21 and 2.30: an
    # O(n^4) oracle, sampled on 20 states and skipped past 24 joints (150 joints: > 60 s)
    if robot.n <= MAX_ORACLE_JOINTS and not robot.floating:
        scen = scenarios(robot, min(states, 20), seed)[1]
        k = forward_kinematics(robot, scen.q, scen.qd, scen.qdd)
        H, Hd, Hdd = derivative_sums(robot, scen.q, scen.qd, scen.qdd)
        sums = Scenario("random (first 20)", scen.q, scen.qd, scen.qdd)
        results.append(
            check_result(robot, "derivative sums (eq. 2.21, 2.30)", sums,
                    np.concatenate([k.frames, k.frames_dot, k.frames_ddot], -1), np.concatenate([H, Hd, Hdd], -1),
                    "derivative_sums")
        )

    results.extend(round_trip_checks(robot, min(states, 200), seed))
    return results
