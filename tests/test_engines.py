"""The three reference engines: agreement with cbkit and with each other, the mimic
coupling, the normalisation, the probes, and `cbkit compare`'s diagnosis."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import cbkit
from cbkit.cli import main
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.converters.urdf import MINIMAL_INERTIA, MINIMAL_MASS, frame_link_name, to_urdf
from cbkit.errors import EngineError
from cbkit.validation.compare import compare_urdf
from cbkit.validation.engines import ENGINE_NAMES, load_engine, parse_engines, read_urdf
from cbkit.validation.engines.mujoco_engine import MujocoEngine
from cbkit.validation.probes import PROBES, run_probes, watch_pinocchio_mimic
from cbkit.validation.suite import Scenario, agreement_checks, cbkit_values, engine_values, robot_engines

from tests.helpers import RANDOM_SEEDS, random_states


def _agreement(robot: cbkit.Robot, states: int, seed: int):
    q, qd, qdd = random_states(robot, states, seed)
    links = [frame_link_name(k) for k in range(1, robot.n + 2)]
    tau = cbkit.inverse_dynamics(robot, q, qd, qdd).tau
    values = {"cbkit": cbkit_values(robot, q, qd, qdd, tau)}
    values.update({n: engine_values(e, links, q, qd, qdd, tau) for n, e in robot_engines(robot, ENGINE_NAMES).items()})
    return list(agreement_checks(robot, values, Scenario("random", q, qd, qdd)))


def test_thesis_robots_agree_pairwise_with_every_engine(bundled):
    results = _agreement(bundled, 200, seed=11)
    # cbkit vs 4 engines and 6 engine pairs, 8 quantities each (FK, tau, M, g, bias, J, Jdot qd, FD)
    assert len(results) == 10 * 8
    bad = [(r.check, r.max_rel) for r in results if r.max_rel > 1e-9]
    assert not bad, bad
    assert {r.engine for r in results} == {"pinocchio", "mujoco", "drake", "pybullet", "pinocchio vs mujoco",
                                           "pinocchio vs drake", "pinocchio vs pybullet", "mujoco vs drake",
                                           "mujoco vs pybullet", "drake vs pybullet"}


@pytest.mark.parametrize("seed", RANDOM_SEEDS, ids=lambda s: f"seed{s}")
def test_random_chains_agree_pairwise_with_every_engine(seed):
    robot = cbkit.random_robot(seed, types="RPSF")
    results = _agreement(robot, 200, seed=seed)
    bad = [(r.check, r.max_rel) for r in results if r.max_rel > 1e-9]
    assert not bad, bad


def test_mimic_coupling_of_the_s_joint():
    robot = cbkit.load_robot("unimate_2000")
    model = read_urdf(to_urdf(robot), tip_link=frame_link_name(robot.n + 1))
    assert model.coordinates == robot.variable_names
    G, c = model.coupling(["phi1_mimic", "theta1", "phi1", "h2"])
    expected = np.zeros((4, robot.dof))
    expected[0, 1], expected[1, 0], expected[2, 1], expected[3, 2] = -1.0, 1.0, 1.0, 1.0
    np.testing.assert_array_equal(G, expected)
    np.testing.assert_array_equal(c, 0.0)


def test_mimic_offset_and_multiplier_from_the_file():
    model = read_urdf(example_probe("mimic"))
    assert model.coordinates == ("j1", "j2", "j4")
    G, c = model.coupling(["j3"])
    np.testing.assert_array_equal(G, [[0.0, -0.5, 0.0]])
    np.testing.assert_array_equal(c, [0.1])


def example_probe(name: str):
    from cbkit.validation.probes import probe_path

    return probe_path(name)


def test_connecting_links_of_the_s_mechanism_change_nothing_measurable():
    """The export gives the S mechanism's two connecting links MINIMAL_MASS so that MuJoCo
    loads them. Pinocchio on the file with and without them: tau differs by < 1e-10 N m."""
    robot = cbkit.load_robot("unimate_2000")
    text = to_urdf(robot)
    stripped = text.replace(f'<mass value="{MINIMAL_MASS!r}"/>', '<mass value="0.0"/>').replace(repr(MINIMAL_INERTIA), "0.0")
    assert stripped != text
    q, qd, qdd = random_states(robot, 50, seed=3)
    tip = frame_link_name(robot.n + 1)
    with_mass = load_engine("pinocchio", read_urdf(text, tip_link=tip), robot.gravity).inverse_dynamics(q, qd, qdd)
    without = load_engine("pinocchio", read_urdf(stripped, tip_link=tip), robot.gravity).inverse_dynamics(q, qd, qdd)
    assert 0 < np.abs(with_mass - without).max() < 1e-10
    np.testing.assert_allclose(without, cbkit.inverse_dynamics(robot, q, qd, qdd).tau, rtol=0, atol=1e-10)
    import mujoco

    # and MuJoCo refuses the file without them (any wording: mujoco is not pinned)
    with pytest.raises(ValueError):
        mujoco.MjModel.from_xml_string(stripped)
    mujoco.MjModel.from_xml_string(text)  # as exported, it loads


def test_describe_reports_every_normalisation():
    robot = cbkit.load_robot("unimate_2000")
    engines = robot_engines(robot, ENGINE_NAMES)
    info = {n: " ".join(e.describe().settings) for n, e in engines.items()}
    assert "constraints off" in info["mujoco"] and "fusestatic=false" in info["mujoco"]
    assert "welded" in info["drake"]
    assert "phi1_mimic" in info["pinocchio"] and "phi1_mimic" in info["mujoco"] and "phi1_mimic" in info["drake"]
    assert all(e.describe().version for e in engines.values())


def test_probes_agree_and_are_diagnosed():
    results = run_probes(ENGINE_NAMES, states=20, seed=2)
    assert [p.probe.name for p in results] == [p.name for p in PROBES]
    for p in results:
        assert p.passed, (p.probe.name, p.comparison.disagreements, p.comparison.refused, p.missing)
    mimic = next(p for p in results if p.probe.name == "mimic")
    assert "cbkit" not in mimic.comparison.parties and "cbkit" in mimic.comparison.refused


def test_pinocchio_mimic_crba_watch_reports_without_failing():
    """A watch, not an assertion: whether the known Pinocchio bug (crba with mimic=True on
    the S-joint mechanism) still reproduces is reported as a warning either way, and the
    test fails only if the watch cannot measure (no finite number, no version named)."""
    import pinocchio as pin

    w = watch_pinocchio_mimic(states=3)
    assert np.isfinite(w.error) and w.error >= 0.0
    assert pin.__version__ in w.what
    if w.reproduces:
        warnings.warn(f"watch: {w.name}: still off by {w.error:.3g} (relative); the mimic=False workaround stays",
                      UserWarning)
    else:
        warnings.warn(f"watch: {w.name}: now agrees ({w.error:.3g}); the mimic=False workaround may go", UserWarning)


def test_pybullet_line_cut_watch_reports_without_failing():
    """The PyBullet line cut, watched the same way: the watch must measure (a finite error,
    the version named, the cut placed inside the value: a PyBullet that reads the file
    whole reads it exactly, one that cuts reads 0.0123); whether it reproduces is a warning."""
    from importlib import metadata

    from cbkit.validation.probes import watch_pybullet_long_lines

    w = watch_pybullet_long_lines()
    assert np.isfinite(w.error) and metadata.version("pybullet") in w.what
    assert w.error == 0.0 or "read as 0.0123 " in w.what  # cut exactly where the watch puts it, or not at all
    if w.reproduces:
        warnings.warn(f"watch: {w.name}: still reproduces ({w.error:.3g}); the adapter's short lines stay", UserWarning)
    else:
        warnings.warn(f"watch: {w.name}: PyBullet reads long lines whole now", UserWarning)


TRIANGLE = """<robot name="tri"><link name="base"/>
<link name="l1"><inertial><origin xyz="0.1 0 0.2"/><mass value="2"/>
<inertia ixx="0.01" iyy="0.01" izz="0.5" ixy="0" ixz="0" iyz="0"/></inertial></link>
<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 1 0"/>
<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""

OUTSIDE_LIMITS = """<robot name="lim"><link name="base"/>
<link name="l1"><inertial><origin xyz="0.1 0 0.2"/><mass value="2"/>
<inertia ixx="0.02" iyy="0.02" izz="0.03" ixy="0" ixz="0" iyz="0"/></inertial></link>
<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 1 0"/>
<limit lower="0.5" upper="1.5" effort="1" velocity="1"/></joint></robot>"""


def _causes(c, quantity):
    return {f.element for d in c.disagreements if d.quantity == quantity for f in d.causes}


def test_compare_names_damping_when_it_is_kept():
    c = compare_urdf(example_probe("damping_armature"), states=20, keep_joint_dynamics=True)
    assert not c.agree
    assert "damping" in _causes(c, "tau")
    mujoco_tau = [d for d in c.disagreements if "mujoco" in (d.a, d.b) and d.quantity == "tau"]
    assert mujoco_tau and all("damping" in {f.element for f in d.causes} for d in mujoco_tau)


def test_compare_names_rotor_inertia_when_it_is_kept():
    c = compare_urdf(example_probe("damping_armature"), states=20, keep_joint_dynamics=True)
    drake_M = [d for d in c.disagreements if "drake" in (d.a, d.b) and d.quantity == "M"]
    assert drake_M and all("rotor_inertia" in {f.element for f in d.causes} for d in drake_M)
    # the reflected inertia is rotor_inertia * gear_ratio^2 on j2's diagonal: 0.0002 * 50^2
    q = np.zeros((1, 2))
    model = read_urdf(example_probe("damping_armature"))
    dM = load_engine("drake", model, 9.81, True).mass_matrix(q) - load_engine("pinocchio", model, 9.81).mass_matrix(q)
    np.testing.assert_allclose(dM[0], [[0.0, 0.0], [0.0, 0.0002 * 50**2]], atol=1e-12)


def test_compare_names_a_state_outside_the_limits():
    c = compare_urdf(OUTSIDE_LIMITS, states=10, keep_joint_dynamics=True)
    assert "limits" in _causes(c, "tau")
    limits = next(f for f in c.findings if f.element == "limits")
    assert "outside them" in limits.detail and "j1" == limits.where
    # normalised (the default), MuJoCo's limit forces are off and everybody agrees
    assert compare_urdf(OUTSIDE_LIMITS, states=10).agree


def test_compare_names_the_triangle_inequality():
    c = compare_urdf(TRIANGLE, states=10)
    assert not c.agree
    assert _causes(c, "M") == {"triangle_inequality"}
    assert {d.a for d in c.disagreements if d.quantity == "M"} | {d.b for d in c.disagreements if d.quantity == "M"} >= {"mujoco", "drake"}
    # Pinocchio and cbkit take the inertia as written and agree with each other
    assert c.errors[("cbkit", "pinocchio")]["M"][0] < 1e-12


@pytest.mark.parametrize("relative, tip", [("ur_description/urdf/ur5_robot.urdf", "tool0"),
                                           ("panda_description/urdf/panda.urdf", "panda_link8")])
def test_compare_agrees_on_real_arms(relative, tip):
    c = compare_urdf(example_robot_urdf(relative), tip_link=tip, states=30)
    assert c.parties == ("cbkit",) + ENGINE_NAMES
    assert c.agree, c.disagreements
    assert max(e for row in c.errors.values() for e, _ in row.values()) < 1e-12


def test_cli_compare_exit_statuses(tmp_path, capsys):
    good = example_probe("axes")
    assert main(["compare", str(good), "--states", "5", "--report", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    assert ": agree" in out
    data = json.loads((tmp_path / "r" / "compare.json").read_text())
    assert data["agree"] is True and data["parties"] == ["cbkit", *ENGINE_NAMES]
    bad = tmp_path / "tri.urdf"
    bad.write_text(TRIANGLE)
    assert main(["compare", str(bad), "--states", "5"]) == 1
    assert "triangle_inequality" in capsys.readouterr().out
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'/><joint name='j'")
    assert main(["compare", str(broken)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(broken) in err
    assert main(["compare", str(good), "--engines", "bullet"]) == 2
    assert "bullet" in capsys.readouterr().err


def test_parse_engines():
    assert parse_engines(None) == ENGINE_NAMES
    assert parse_engines("drake, mujoco,drake") == ("drake", "mujoco")
    with pytest.raises(EngineError, match="unknown engine"):
        parse_engines("pinocchio,ode")


def test_a_broken_engine_adapter_fails_validation(monkeypatch, tmp_path, capsys):
    real = MujocoEngine._gravity
    monkeypatch.setattr(MujocoEngine, "_gravity", lambda self: 1.001 * real(self))
    status = main(["validate", "cincinnati_t3", "--states", "10", "--report", str(tmp_path), "--no-progress"])
    assert status == 1
    out = capsys.readouterr().out
    assert "FAILED: Cincinnati Milacron T3 / g [mujoco] / random" in out
    assert "FAILED: Cincinnati Milacron T3 / g [pinocchio vs mujoco] / random" in out
    assert "g [pinocchio vs drake]" not in out.split("FAILED")[-1]
    html = (tmp_path / "report.html").read_text()
    assert "td class='bad'" in html


def test_validate_with_selected_engines(tmp_path, capsys):
    assert main(["validate", "ibm_7576_scara", "--states", "5", "--engines", "drake", "--report", str(tmp_path),
                 "--no-progress", "--junit", str(tmp_path / "j.xml")]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    engines = {c["engine"] for c in summary["robots"]["ibm_7576_scara"]["checks"]}
    assert engines == {"drake", ""}
    junit = (tmp_path / "j.xml").read_text()
    assert 'classname="ibm_7576_scara.drake"' in junit and 'name="probes"' in junit


def test_baselines_record_engine_versions(tmp_path):
    from cbkit.validation.baselines import baseline_notes, check_baseline, write_baseline
    from cbkit.validation.engines import engine_versions

    robot = cbkit.load_robot("ibm_7576_scara")
    path = write_baseline("ibm_7576_scara", robot, tmp_path)
    data = json.loads(path.read_text())
    assert data["engines"] == engine_versions()
    assert baseline_notes("ibm_7576_scara", tmp_path) == []
    data["engines"]["mujoco"] = "0.0.1"
    path.write_text(json.dumps(data))
    notes = baseline_notes("ibm_7576_scara", tmp_path)
    assert len(notes) == 1 and "mujoco 0.0.1" in notes[0] and engine_versions()["mujoco"] in notes[0]
    assert all(r.passed for r in check_baseline("ibm_7576_scara", robot, tmp_path))  # the numbers are cbkit's
