"""Probe models: small URDFs, one per known way engines part ways.

``cbkit validate`` runs every probe through :func:`cbkit.validation.compare.compare_urdf`
on the installed engine versions: a probe passes when every engine (and C-B, where it
can express the file) agrees within tolerance and the diagnosis names the element the
probe is about. An engine bug or a version that reads one of these elements
differently is then caught by the probe's name, not trusted from a version number.

A second kind of probe watches a *known* engine discrepancy (:func:`watch_pinocchio_mimic`,
:func:`watch_pybullet_long_lines`): it measures it on every run and says whether it still
reproduces, without failing the run.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

__all__ = ["Probe", "PROBES", "ProbeResult", "probe_path", "run_probes", "WatchResult", "watch_pinocchio_mimic",
           "watch_pybullet_long_lines"]


@dataclass(frozen=True)
class Probe:
    """A probe URDF and what the diagnosis must name in it."""

    name: str
    what: str
    expect: tuple[str, ...]  # Finding.element values the diagnosis must report


PROBES = (
    Probe("rotated_inertial", "inertial frames rotated from the link frame (rpy), full inertia tensors", ("rotated_inertial",)),
    Probe("fixed_chain", "fixed joints with massive links between movable joints, a fixed tool", ("fixed_links",)),
    Probe("axes", "negative, oblique and non-unit joint axes", ("axis",)),
    Probe("prismatic_continuous", "a prismatic and a continuous joint", ("continuous",)),
    Probe("mimic", "a mimic joint on the chain (x = -0.5 x_leader + 0.1)", ("mimic", "cbkit_import")),
    Probe("damping_armature", "joint damping, friction and Drake rotor inertia, normalised away",
          ("damping", "friction", "rotor_inertia")),
    Probe("massless_link", "a moving link without an inertial (a URDF gimbal)", ("massless_link",)),
    Probe("no_inertial", "PyBullet's readings: a tool without <inertial> (1 kg to PyBullet), a rotated root inertial, "
          "products of inertia", ("no_inertial", "rotated_inertial")),
)


def probe_path(name: str) -> Path:
    """The installed path of a probe URDF."""
    return Path(str(resources.files(__name__).joinpath(f"{name}.urdf")))


@dataclass(frozen=True)
class ProbeResult:
    """One probe's outcome: the comparison, and whether it passed."""

    probe: Probe
    comparison: object  # cbkit.validation.compare.Comparison
    missing: tuple[str, ...]  # expected findings the diagnosis did not report

    @property
    def skipped(self) -> bool:
        """Fewer than two parties could read the probe and no engine refused it (the mimic
        probe with one engine selected: C-B cannot express a mimic joint)."""
        c = self.comparison
        return len(c.parties) < 2 and not any(n != "cbkit" for n in c.refused)

    @property
    def passed(self) -> bool:
        """The comparison agrees (cbkit a party) and the diagnosis named the element; a
        probe that expects C-B to refuse the file (``cbkit_import``: a mimic joint on a
        chain) asks the engines to agree among themselves, cbkit explicitly not a party."""
        c = self.comparison
        verdict = c.engines_agree if "cbkit_import" in self.probe.expect else c.agree
        return self.skipped or (verdict and not self.missing)

    def worst(self, quantity: str) -> float:
        """Largest pairwise error of a quantity over every pair of parties."""
        return max((row[quantity][0] for row in self.comparison.errors.values()), default=float("nan"))


@dataclass(frozen=True)
class WatchResult:
    """A known engine discrepancy, measured on this run."""

    name: str
    what: str
    error: float
    reproduces: bool


def watch_pinocchio_mimic(states: int = 5, seed: int = 0) -> WatchResult:
    """Pinocchio's ``crba`` with ``mimic=True`` on the S-joint mechanism of the Unimate
    2000 against the mass matrix of the unfolded tree coupled with G (which cbkit, MuJoCo,
    Drake and Pinocchio itself without mimic agree on). In Pinocchio 4.1 it differs by
    tens of kg m^2 while ``rnea`` with ``mimic=True`` is right."""
    import pinocchio as pin

    from cbkit.converters.urdf import to_urdf
    from cbkit.rigid_body import mass_matrix
    from cbkit.robotfile import read_robot_file

    robot = read_robot_file("unimate_2000")
    model = pin.buildModelFromXML(to_urdf(robot), mimic=True)
    data = model.createData()
    index = np.array([model.joints[model.getJointId(n)].idx_v for n in robot.variable_names])
    rng = np.random.default_rng(seed)
    q = rng.uniform(robot.limits[:, 0], robot.limits[:, 1], (states, robot.dof))
    worst = 0.0
    for x, M_ref in zip(q, mass_matrix(robot, q)):
        Q = np.zeros(model.nq)
        Q[index] = x
        M = pin.crba(model, data, Q)
        M = np.triu(M) + np.triu(M, 1).T
        worst = max(worst, float(np.abs(M[np.ix_(index, index)] - M_ref).max() / max(1.0, np.abs(M_ref).max())))
    return WatchResult("pinocchio crba, mimic=True",
                       f"Pinocchio {pin.__version__} crba on the Unimate's S-joint mimic mechanism against G^T M_tree G",
                       worst, worst > 1e-9)


def watch_pybullet_long_lines() -> WatchResult:
    """PyBullet's URDF reader cuts a line at 8191 characters (``readLine`` into an 8192-byte
    buffer, the rest a new line): a one-link URDF on one line, padded so that the cut falls
    inside its ``ixx`` value, loaded as it is; the error is PyBullet's ixx against the
    file's, relative. (The adapter writes every file one element a line, so the comparisons
    never meet it; a user's minified URDF in PyBullet does.)"""
    import pybullet

    from importlib import metadata

    from cbkit.validation.engines.pybullet_engine import PYBULLET_LINE, _c_quiet, load_text

    head = ('<?xml version="1.0"?>\n<robot name="{}"><link name="base"><inertial><mass value="1"/><inertia ixx="1" '
            'ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link><joint name="j" type="revolute">')
    rest = ('<parent link="base"/><child link="arm"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" '
            'velocity="1"/></joint><link name="arm"><inertial><mass value="2.0"/><inertia ixx="0.0123456789012" '
            'ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.025"/></inertial></link></robot>\n')
    ixx = 0.0123456789012
    line_start = len(head.split("\n")[0]) + 1
    pad = PYBULLET_LINE - (len(head.format("")) - line_start + rest.index("0.0123456789012") + 6)
    text = head.format("r" * pad) + rest  # the cut after "0.0123"
    with _c_quiet():  # its build banner
        client = pybullet.connect(pybullet.DIRECT)
    try:
        with _c_quiet():
            body = load_text(text, client, True, pybullet.URDF_USE_INERTIA_FROM_FILE)
        read = pybullet.getDynamicsInfo(body, 0, physicsClientId=client)[2][0]
    finally:
        pybullet.disconnect(client)
    error = abs(read - ixx) / ixx
    return WatchResult("pybullet line cut",
                       f"PyBullet {metadata.version('pybullet')} reads a URDF line of over {PYBULLET_LINE} characters cut in "
                       f"two: an inertia value at the cut read as {read:g} (the file's {ixx:g})", error, error > 1e-12)


def run_probes(engines, states: int = 50, seed: int = 0) -> list[ProbeResult]:
    """Every probe through ``compare_urdf`` on the named engines."""
    from cbkit.validation.compare import compare_urdf

    out = []
    for probe in PROBES:
        c = compare_urdf(probe_path(probe.name), engines=engines, states=states, seed=seed)
        found = {f.element for f in c.findings}
        out.append(ProbeResult(probe, c, tuple(e for e in probe.expect if e not in found)))
    return out
