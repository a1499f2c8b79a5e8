"""The command line: outputs, units, and one-line errors with exit status 2."""

from __future__ import annotations

import csv
import json

import numpy as np
import pinocchio as pin
import pytest

import cbkit
from cbkit.cli import main
from conftest import cli


def run(*args):
    return cli(args)


def test_robots_lists_the_five(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    for name in cbkit.bundled_robots():
        assert name in out
    assert "SPRRR" in out and "RRPR" in out


def test_fk_json_in_degrees_matches_api(capsys):
    robot = cbkit.load_robot("bendix_aa_cnc")
    args = ["fk", "bendix_aa_cnc", "10", "20", "0.3", "40", "50", "60", "--rates", "5", "5", "0.1", "5", "5", "5", "--json"]
    assert main(args) == 0
    data = json.loads(capsys.readouterr().out)
    q = np.array([10, 20, 0.3, 40, 50, 60.0])
    qd = np.array([5, 5, 0.1, 5, 5, 5.0])
    rev = robot.is_revolute_variable
    q = np.where(rev, np.deg2rad(q), q)
    qd = np.where(rev, np.deg2rad(qd), qd)
    k = cbkit.forward_kinematics(robot, q, qd)
    np.testing.assert_allclose([f["position"] for f in data["frames"]], k.positions, atol=1e-14)
    np.testing.assert_allclose([f["velocity"] for f in data["frames"]], k.velocities, atol=1e-14)


def test_fk_table_and_radians(capsys):
    assert main(["fk", "ibm_7576_scara", "0", "0", "0", "0", "--radians"]) == 0
    out = capsys.readouterr().out
    assert "J5 (ee)" in out and "0.8" in out  # r1 + r2 = 0.8 m along x


def test_export_urdf_loads(tmp_path):
    path = tmp_path / "t3.urdf"
    proc = run("export-urdf", "cincinnati_t3", "-o", str(path))
    assert proc.returncode == 0, proc.stderr
    assert pin.buildModelFromUrdf(str(path), mimic=True).nq == 6


def test_dynamics_json(capsys):
    assert main(["dynamics", "ibm_7576_scara", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(data["forces"][0], [0, 0, 68 * 9.81], atol=1e-10)


def test_sweep_writes_table_and_figures(tmp_path):
    assert main(["sweep", "cincinnati_t3", "--steps", "7", "--out", str(tmp_path)]) == 0
    robot = cbkit.load_robot("cincinnati_t3")
    q = robot.home.copy()
    q[2] = np.deg2rad(-150.0)
    from cbkit.dynamics import inverse_dynamics

    for formulation in ("thesis", "exact"):
        rows = list(csv.reader(open(tmp_path / f"cincinnati_t3_sweep_theta3_{formulation}.csv")))
        assert rows[0][0] == "theta3 [deg]" and len(rows) == 8
        assert float(rows[1][0]) == -150.0 and float(rows[-1][0]) == 0.0
        d = inverse_dynamics(robot, q, np.ones(6), np.ones(6), formulation=formulation)
        np.testing.assert_allclose([float(v) for v in rows[1][1:4]], d.forces[0], rtol=1e-15)
    # the thesis' figure numbers and panels (figs. 3.4a-d forces, 3.5a-d moments)
    for number, kind in (("3_4", "force"), ("3_5", "moment")):
        for panel, comp in zip("abcd", ("x", "y", "z", "res")):
            assert (tmp_path / f"fig{number}{panel}_{kind}_{comp}.png").stat().st_size > 1000
            assert (tmp_path / f"fig{number}{panel}_{kind}_{comp}.svg").exists()


def test_sweep_with_other_rates_and_one_formulation(tmp_path, capsys):
    assert main(["sweep", "ibm_7576_scara", "--steps", "3", "--out", str(tmp_path), "--formulation", "exact",
                 "--rates", "0", "0", "0", "0", "--accelerations", "0", "0", "0", "0"]) == 0
    rows = list(csv.reader(open(tmp_path / "ibm_7576_scara_sweep_theta2_exact.csv")))
    robot = cbkit.load_robot("ibm_7576_scara")
    header = rows[0]
    tau = [float(v) for v in rows[1][header.index("tau_theta1 [N m]"):]]
    from cbkit.rigid_body import gravity_torques

    q = robot.home.copy()
    q[1] = robot.limits[1, 0]
    np.testing.assert_allclose(tau, gravity_torques(robot, q), rtol=1e-14, atol=1e-12)  # at rest: the weights
    assert not (tmp_path / "ibm_7576_scara_sweep_theta2_thesis.csv").exists()
    assert main(["sweep", "ibm_7576_scara", "--rates", "1", "2"]) == 2
    assert "--rates" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, message",
    [
        (["fk", "nonexistent_robot"], "neither a robot file nor a bundled robot"),
        (["fk", "cincinnati_t3", "1", "2"], "needs 6 values"),
        (["fk", "missing/file.toml"], "no such robot file"),
        (["fk", "cincinnati_t3", "x"], "invalid float value"),
        (["sweep", "cincinnati_t3", "--joint", "h9"], "no joint variable"),
        (["dynamics", "cincinnati_t3", "--method", "lagrange"], "invalid choice"),
        (["export-urdf", "cincinnati_t3", "-o", "/nonexistent/dir/x.urdf"], "No such file"),
    ],
)
def test_bad_arguments_one_line_exit_2(args, message):
    proc = run(*args)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert message in proc.stderr
