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

from cbkit.dynamics import inverse_dynamics
from cbkit.errors import CBKitError, CBKitWarning

from .engines import ENGINE_NAMES, EngineInfo, UrdfModel, load_engine, read_urdf
from .suite import KIND, ENGINE_QUANTITIES, cbkit_values, engine_values, metric_floors, robot_floors, scaled_error
from .tolerances import tolerance

__all__ = ["Finding", "Disagreement", "Comparison", "compare_urdf", "diagnose", "comparison_markdown", "compare_states"]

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
        ``continuous``, ``axis``, ``floating_root``, ``cbkit_import``.
    where : str
        The joint or link at fault.
    detail : str
        What it is and how each engine reads it.
    affects : frozenset of str
        The quantities it can move (labels of ``ENGINE_QUANTITIES``).
    parties : frozenset of str
        The engines (or ``cbkit``) whose answer it moves under the settings used.
    """

    element: str
    where: str
    detail: str
    affects: frozenset = frozenset()
    parties: frozenset = frozenset()

    def explains(self, a: str, b: str, quantity: str) -> bool:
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

    @property
    def agree(self) -> bool:
        """No pair beyond tolerance, no engine that refused the file, two parties at least
        (C-B refusing a URDF it cannot express, such as a mimic joint, is not a disagreement)."""
        engines_refused = [n for n in self.refused if n != "cbkit"]
        return not self.disagreements and not engines_refused and len(self.parties) >= 2


def _principal(inertia: np.ndarray) -> np.ndarray:
    return np.linalg.eigvalsh(0.5 * (inertia + inertia.T))


def compare_states(model: UrdfModel, states: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The compared states, each array of shape (states + 1 + 2 dof, dof) [rad or m, /s,
    /s^2]: seeded random states within the limits (continuous or unlimited joints:
    [-pi, pi], or [-1, 1] m), then the zero pose at rest, then every coordinate alone at
    its lower and at its upper limit (the others at zero, clipped into their limits)."""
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
    return q, qd, qdd


def diagnose(model: UrdfModel, q: np.ndarray, keep_joint_dynamics: bool = False) -> list[Finding]:
    """Every element of the URDF that engines read differently, with how each reads it.

    Parameters
    ----------
    model : UrdfModel
    q : ndarray, shape (N, dof)
        The compared states (to find those at or past a limit).
    keep_joint_dynamics : bool
        Whether the engines were told to keep damping, friction, limits and rotor
        inertia (then the findings on them move the engines that read them).
    """
    out: list[Finding] = []
    kept = keep_joint_dynamics
    on = lambda *engines: frozenset(engines) if kept else frozenset()  # noqa: E731
    how = "kept" if kept else "normalised away"
    movable = [model.joints[n] for n in model.movable]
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
                    + f": MuJoCo's mj_inverse adds joint-limit constraint forces there; Pinocchio and Drake ignore limits ({how})")
            out.append(Finding("limits", name, text, frozenset({"tau", "FD"}), on("mujoco")))
    moving_links = {j.child for j in movable}
    for name, link in model.links.items():
        if name not in moving_links:
            continue
        moments = _principal(link.inertia)
        if link.mass <= 0.0:
            out.append(Finding("massless_link", name, (
                "a link moved by a joint with no mass: MuJoCo refuses it, so its adapter gives it 1e-12 kg and "
                "1e-12 kg m^2 (below every tolerance); Pinocchio and Drake accept it"), frozenset(), frozenset()))
        elif moments.min() < 1e-15:
            out.append(Finding("inertia_less_link", name, (
                f"a link moved by a joint with mass {link.mass:g} kg and no rotational inertia about some axis: MuJoCo "
                "refuses it, so its adapter adds 1e-12 kg m^2; Pinocchio and Drake accept it"), frozenset(), frozenset()))
        if moments.min() < -1e-12 * max(1.0, abs(moments).max()):
            out.append(Finding("not_positive_definite", name, (
                f"inertia with a negative principal moment ({moments.min():.3g} kg m^2): not a physical body; MuJoCo "
                "refuses it, Drake warns and replaces it, Pinocchio uses it as written"),
                frozenset({"tau", "M", "bias", "FD"}), frozenset({"mujoco", "drake"})))
        elif moments.sum() > 0 and 2 * moments.max() > moments.sum() * (1 + _TRIANGLE_SLACK):
            a, b, c = moments
            out.append(Finding("triangle_inequality", name, (
                f"principal moments {a:.4g}, {b:.4g}, {c:.4g} kg m^2 violate the triangle inequality ({a:.4g} + {b:.4g} < "
                f"{c:.4g}): MuJoCo refuses it (its adapter retries with balanceinertia, which changes it), Drake warns and "
                "replaces it, Pinocchio uses it as written"), frozenset({"tau", "M", "bias", "FD"}), frozenset({"mujoco", "drake"})))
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
    mimic = [j for j in model.joints.values() if j.mimic is not None]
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
    out.append(Finding("floating_root", model.root, (
        "URDF does not say whether the root is fixed: Drake floats an unwelded root (its adapter welds it), "
        "Pinocchio and MuJoCo fix it"), frozenset(), frozenset()))
    return out


def _joint_axis(model: UrdfModel, name: str) -> np.ndarray | None:
    from lxml import etree

    root = etree.fromstring(model.text.encode())
    for joint in root.iter("joint"):
        if joint.get("name") == name:
            axis = joint.find("axis")
            return np.array([1.0, 0.0, 0.0]) if axis is None else np.array([float(x) for x in axis.get("xyz", "1 0 0").split()])
    return None


def compare_urdf(
    source,
    base_link: str | None = None,
    tip_link: str | None = None,
    engines=ENGINE_NAMES,
    states: int = 200,
    seed: int = 0,
    gravity: float = 9.81,
    keep_joint_dynamics: bool = False,
) -> Comparison:
    """Load a URDF in every engine and in C-B, compare them pairwise, and diagnose.

    Parameters
    ----------
    source : str or Path
        URDF file or text.
    base_link, tip_link : str, optional
        The chain's ends (default: the root, and the leaf reached through the most joints).
    engines : sequence of str
    states : int
        Seeded random states (the zero pose and the limit states are added).
    seed : int
    gravity : float
        [m/s^2] along -Z of the root link.
    keep_joint_dynamics : bool
        Keep the URDF's damping, friction, limits and rotor inertia in the engines that
        read them.

    Raises
    ------
    EngineError
        The URDF cannot be read at all (the message names the file and the element).
    """
    from cbkit.converters.urdf import from_urdf

    model = read_urdf(source, base_link, tip_link)
    q, qd, qdd = compare_states(model, states, seed)
    values: dict[str, dict] = {}
    refused: dict[str, str] = {}
    infos: list[EngineInfo] = []
    findings = diagnose(model, q, keep_joint_dynamics)
    robot = None
    try:
        with warnings.catch_warnings():  # what the importer warns of, the diagnosis reports
            warnings.simplefilter("ignore", CBKitWarning)
            robot = from_urdf(model.text, model.base, model.tip, gravity=gravity)
    except CBKitError as exc:
        refused["cbkit"] = exc.one_line()
        findings.append(Finding("cbkit_import", model.label, f"C-B cannot import it: {exc.one_line()}"))
    loaded = {}
    for name in engines:
        try:
            loaded[name] = load_engine(name, model, gravity, keep_joint_dynamics)
        except CBKitError as exc:
            refused[name] = exc.one_line()
    # forward dynamics of every party under one set of forces: the first party's tau
    tau = None
    if robot is not None:
        tau = inverse_dynamics(robot, q, qd, qdd).tau
        values["cbkit"] = cbkit_values(robot, q, qd, qdd, tau, frames=[-1])
    for name, engine in loaded.items():
        infos.append(engine.describe())
        tau = engine.inverse_dynamics(q, qd, qdd) if tau is None else tau
        values[name] = engine_values(engine, [model.tip], q, qd, qdd, tau)
    if robot is not None:
        floors = robot_floors(robot)
    else:  # the URDF's own scales: its chain's joint offsets and its links' masses
        length = sum(float(np.linalg.norm(model.joints[j].origin[:3, 3])) for j in model.chain)
        floors = metric_floors(length, sum(l.mass for l in model.links.values()), gravity)
    errors: dict = {}
    disagreements = []
    for a, b in combinations(values, 2):
        errors[(a, b)] = {}
        for key, label, tol_key in ENGINE_QUANTITIES:
            _, rel = scaled_error(values[a][key], values[b][key], floors[KIND.get(key, tol_key)])
            worst, tol = int(np.argmax(rel)), tolerance(tol_key)
            errors[(a, b)][label] = (float(rel[worst]), worst)
            if rel[worst] > tol:
                causes = tuple(f for f in findings if f.explains(a, b, label))
                disagreements.append(Disagreement(a, b, label, float(rel[worst]), tol, worst, causes))
    return Comparison(model.label, model, tuple(values), tuple(infos), refused, errors, tuple(findings),
                      tuple(disagreements), len(q))


def comparison_markdown(c: Comparison) -> str:
    """The comparison as Markdown: verdict, the pairwise table, disagreements with their
    causes, the findings, and how each engine was set up."""
    m = c.model
    verdict = "agree" if c.agree else ("DISAGREE" if c.disagreements else "NOT COMPARED")
    lines = [f"# {c.label}: {verdict}", "",
             f"Chain {m.base} -> {m.tip}, {m.dof} coordinates ({', '.join(m.coordinates)}); {c.states} states "
             "(seeded random, the zero pose, each coordinate at its limits).", ""]
    labels = [label for _, label, _ in ENGINE_QUANTITIES]
    tol = {label: tolerance(t) for _, label, t in ENGINE_QUANTITIES}
    lines += ["| pair | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for (a, b), row in c.errors.items():
        cells = [f"{row[l][0]:.1e}" + (" **!**" if row[l][0] > tol[l] else "") for l in labels]
        lines.append(f"| {a} vs {b} | " + " | ".join(cells) + " |")
    lines += ["", "Largest error over the states, relative to max(1, |reference|) (FK: the tip frame); tolerances "
              + ", ".join(f"{l} {tol[l]:.0e}" for l in labels) + ".", ""]
    for name, why in c.refused.items():
        lines.append(f"- **{name} could not load it**: {why}")
    if c.refused:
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
    lines += ["## What the diagnosis read in the URDF", ""]
    lines += [f"- `{f.element}` at {f.where}: {f.detail}" for f in c.findings] or ["- nothing engines read differently"]
    lines += ["", "## How each engine was set up", ""]
    lines += [f"- **{e.name} {e.version}**: " + "; ".join(e.settings) for e in c.engines]
    return "\n".join(lines) + "\n"


def comparison_data(c: Comparison) -> dict:
    """The comparison as JSON-ready data."""
    return {
        "urdf": c.label,
        "agree": c.agree,
        "base": c.model.base,
        "tip": c.model.tip,
        "coordinates": list(c.model.coordinates),
        "states": c.states,
        "parties": list(c.parties),
        "refused": dict(c.refused),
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
