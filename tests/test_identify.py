"""``cbkit identify ROBOT LOG`` (issue 36): the base parameters recovered from simulated
noisy logs within their standard errors, a 5 % mass change on one link named, exit codes
0 / 1 / 2, and hostile logs refused in one line naming the file and the key."""

from __future__ import annotations

import csv
import dataclasses
import json
import warnings

import numpy as np
import pytest

import cbkit
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.randomize import random_states
from cbkit.regressor import identify, inertial_parameters

from tests.helpers import cli

UR5 = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")


def _ur5():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cbkit.errors.CBKitWarning)
        return cbkit.load_robot(str(UR5))


def _heavier(robot, link: str, factor: float = 1.05):
    """The robot with one link's mass scaled (its centre of mass and inertia about it kept)."""
    i = robot.link_names.index(link)
    links = list(robot.links)
    links[i] = dataclasses.replace(links[i], mass=links[i].mass * factor)
    return dataclasses.replace(robot, links=tuple(links))


def _log(true, n=1500, seed=0, noise=0.01):
    """Seeded states (joints within their limits, rates and accelerations in [-2, 2]) and
    the true robot's torques plus Gaussian noise of ``noise`` times each joint's spread."""
    q, qd, qdd = random_states(true, n, seed)
    tau = cbkit.rnea(true, q, qd, qdd)
    rng = np.random.default_rng(seed + 100)
    return q, qd, qdd, tau + rng.normal(size=tau.shape) * noise * tau.std(axis=0)


def _write_npz(path, q, qd, qdd, tau, **extra):
    np.savez(path, q=q, qd=qd, qdd=qdd, tau=tau, **extra)
    return path


def _write_csv(path, robot, q, qd, qdd, tau, header=None):
    header = header or ([f"q_{n}" for n in robot.variable_names]
                        + [f"{k}_{n}" for k in ("qd", "qdd", "tau") for n in robot.velocity_names])
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for s in range(len(q)):
            w.writerow([repr(float(v)) for v in np.r_[q[s], qd[s], qdd[s], tau[s]]])
    return path


@pytest.fixture(scope="module")
def t3():
    return cbkit.load_robot("cincinnati_t3")


def test_t3_log_of_the_model_recovers_the_base_parameters_within_their_errors(t3):
    q, qd, qdd, tau = _log(t3)
    result = identify(t3, q, qd, qdd, tau)
    beta_true = result.base.K @ inertial_parameters(t3)
    z = (result.estimate - beta_true) / result.standard_error
    assert np.abs(z).max() < 4.5, np.abs(z).max()  # 38 parameters: a 4.5-sigma miss has odds ~ 1e-4
    assert np.sqrt(np.mean(z**2)) < 1.5  # the standard errors are the estimate's real spread, not inflated
    assert not result.differs and result.links == ()
    # the noise estimate is the noise put in
    np.testing.assert_allclose(result.sigma, 0.01 * cbkit.rnea(t3, q, qd, qdd).std(axis=0), rtol=0.1)


def test_t3_a_heavier_link3_is_named(t3, tmp_path):
    true = _heavier(t3, "link3")
    log = _write_npz(tmp_path / "t3.npz", *_log(true, seed=1))
    r = cli(["identify", "cincinnati_t3", log])
    assert r.returncode == 1, r.stderr
    assert "DIFFERS" in r.stdout and "links whose parameters differ: link3" in r.stdout, r.stdout[-500:]
    verdict = next(line for line in r.stdout.splitlines() if line.startswith("DIFFERS"))
    assert "link3" in verdict and "link2" not in verdict
    # the named link's mass estimate is the heavier robot's, not the model's
    j = json.loads(cli(["identify", "cincinnati_t3", log, "--json"]).stdout)
    mass = j["link_estimates"]["link3"]["estimate"]["m"]
    assert abs(mass - 1.05 * t3.links[2].mass) < 0.2 * abs(mass - t3.links[2].mass), mass
    assert j["link_estimates"]["link3"]["model"]["m"] == pytest.approx(t3.links[2].mass)


def test_t3_same_log_through_the_command_exits_0_from_csv_and_npz(t3, tmp_path):
    q, qd, qdd, tau = _log(t3, n=800, seed=2)
    for path in (_write_csv(tmp_path / "t3.csv", t3, q, qd, qdd, tau), _write_npz(tmp_path / "t3.npz", q, qd, qdd, tau)):
        r = cli(["identify", "cincinnati_t3", path])
        assert r.returncode == 0, (path, r.stdout[-400:], r.stderr)
        assert "SAME" in r.stdout


def test_csv_columns_by_index_read_as_by_name(t3, tmp_path):
    q, qd, qdd, tau = _log(t3, n=300, seed=3)
    header = [f"q{k}" for k in range(6)] + [f"{key}{k}" for key in ("qd", "qdd", "tau") for k in range(6)]
    a = cli(["identify", "cincinnati_t3", _write_csv(tmp_path / "i.csv", t3, q, qd, qdd, tau, header), "--json"])
    b = cli(["identify", "cincinnati_t3", _write_npz(tmp_path / "n.npz", q, qd, qdd, tau), "--json"])
    assert a.returncode == b.returncode == 0
    import json

    ja, jb = json.loads(a.stdout), json.loads(b.stdout)
    for x, y in zip(ja["base_parameters"], jb["base_parameters"]):
        assert x["estimate"] == pytest.approx(y["estimate"], rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("link", ["forearm_link", "upper_arm_link"])
def test_ur5_a_heavier_link_is_named(link, tmp_path):
    ur5 = _ur5()
    log = _write_npz(tmp_path / "ur5.npz", *_log(_heavier(ur5, link), seed=4))
    r = cli(["identify", UR5, log, "--json"])
    assert r.returncode == 1, r.stderr
    import json

    out = json.loads(r.stdout)
    assert out["differs"] and out["links"] == [link], out["links"]


def test_ur5_log_of_the_model_agrees(tmp_path):
    ur5 = _ur5()
    log = _write_npz(tmp_path / "ur5.npz", *_log(ur5, seed=5))
    r = cli(["identify", UR5, log])
    assert r.returncode == 0, (r.stdout[-400:], r.stderr)


# -- hostile logs: one line, exit 2, naming the file and the key ---------------------------------


def _good(t3, n=100):
    return _log(t3, n=n, seed=6)


def _hostile_cases(t3, tmp_path):
    q, qd, qdd, tau = _good(t3)
    bad_nan = tau.copy()
    bad_nan[7, 2] = np.nan
    np.savez(tmp_path / "missing.npz", q=q, qd=qd, tau=tau)
    yield "missing key", tmp_path / "missing.npz", "key 'qdd' is missing"
    yield "nan", _write_npz(tmp_path / "nan.npz", q, qd, qdd, bad_nan), "key 'tau': a non-finite value"
    yield "shape", _write_npz(tmp_path / "shape.npz", q[:, :5], qd, qdd, tau), "key 'q' has shape (100, 5)"
    yield "samples", _write_npz(tmp_path / "rows.npz", q, qd[:50], qdd, tau), "key 'qd' has 50 samples"
    np.savez(tmp_path / "obj.npz", q=np.array([{"a": 1}], dtype=object), qd=qd, qdd=qdd, tau=tau)
    yield "objects", tmp_path / "obj.npz", "not a readable NPZ log"
    np.savez(tmp_path / "text.npz", q=np.array(["a"] * 6), qd=qd, qdd=qdd, tau=tau)
    yield "strings", tmp_path / "text.npz", "key 'q' holds"
    (tmp_path / "junk.npz").write_bytes(b"not a zip at all")
    yield "junk", tmp_path / "junk.npz", "not a readable NPZ log"
    (tmp_path / "log.txt").write_text("q\n1\n")
    yield "extension", tmp_path / "log.txt", "a log is a .csv or .npz file"
    yield "absent", tmp_path / "absent.csv", "no such file"
    path = _write_csv(tmp_path / "col.csv", t3, q, qd, qdd, tau)
    text = path.read_text().replace("qdd_theta4", "qdd_theta_4", 1)
    path.write_text(text)
    yield "missing column", path, "column 'qdd_theta4' is missing (key 'qdd'"
    path = _write_csv(tmp_path / "cell.csv", t3, q, qd, qdd, tau)
    lines = path.read_text().splitlines()
    lines[3] = "abc" + lines[3][lines[3].index(","):]
    path.write_text("\n".join(lines) + "\n")
    yield "cell", path, "row 4, column 'q_theta1' (key 'q'): 'abc' is not a number"
    path = _write_csv(tmp_path / "nan.csv", t3, q, qd, qdd, bad_nan)
    yield "csv nan", path, "key 'tau': a non-finite value (nan) at sample 7, column 2"
    (tmp_path / "empty.csv").write_text("")
    yield "empty", tmp_path / "empty.csv", "empty"
    yield "few", _write_npz(tmp_path / "few.npz", q[:3], qd[:3], qdd[:3], tau[:3]), "3 samples give 18 equations"
    yield "huge values", _write_npz(tmp_path / "huge.npz", q, qd * 1e120, qdd, tau), "qd: |"
    still = np.tile(q[:1], (100, 1))
    yield "no excitation", _write_npz(tmp_path / "still.npz", still, 0 * qd, 0 * qdd, tau), "does not excite"


def test_hostile_logs_are_one_line_exit_2(t3, tmp_path):
    seen = 0
    for what, path, expected in _hostile_cases(t3, tmp_path):
        r = cli(["identify", "cincinnati_t3", path])
        assert r.returncode == 2, (what, r.stdout[-300:], r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in r.stderr, (what, r.stderr)
        assert str(path) in lines[0] and expected in lines[0], (what, lines[0])
        seen += 1
    assert seen == 16


def test_a_log_larger_than_the_limit_is_refused_before_it_is_read(t3, tmp_path, monkeypatch):
    import cbkit.cli.identify as ident

    path = _write_npz(tmp_path / "big.npz", *_good(t3))
    monkeypatch.setattr(ident, "MAX_LOG_BYTES", 1000)
    r = cli(["identify", "cincinnati_t3", path])
    assert r.returncode == 2 and "MAX_LOG_BYTES" in r.stderr and str(path) in r.stderr


def test_bad_alpha_is_refused(t3, tmp_path):
    path = _write_npz(tmp_path / "ok.npz", *_good(t3, 300))
    r = cli(["identify", "cincinnati_t3", path, "--alpha", "2"])
    assert r.returncode == 2 and "alpha" in r.stderr


def test_a_floating_quadruped_heavier_lower_leg_is_named():
    """A floating base (solo12, example-robot-data): the log's q holds the root's position
    and quaternion, tau its wrench; a 5 % heavier FL_LOWER_LEG is named alone, the
    model's own log is not rejected."""
    from cbkit.converters.urdf import from_urdf

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cbkit.errors.CBKitWarning)
        solo = from_urdf(example_robot_urdf("solo_description/robots/solo12.urdf"), floating=True)
    same = identify(solo, *_log(solo, n=800, seed=3))
    assert not same.differs, same.p_value
    changed = identify(solo, *_log(_heavier(solo, "FL_LOWER_LEG"), n=800, seed=3), base=same.base)
    assert changed.differs and changed.links == ("FL_LOWER_LEG",)


def test_a_log_with_more_samples_than_the_limit_is_refused_before_it_is_decompressed(t3, tmp_path, monkeypatch):
    """An NPZ whose few compressed bytes announce a huge array, and a long CSV: refused by
    their announced shape or their row count, naming the file, the key and the limit."""
    import cbkit.cli.identify as ident

    limit = ident.max_samples(t3)
    zeros = np.zeros((limit + 1, t3.nv))
    path = tmp_path / "bomb.npz"
    np.savez_compressed(path, q=zeros, qd=zeros, qdd=zeros, tau=zeros)
    assert path.stat().st_size < 10 * 2**20  # compressed: small on disk
    r = cli(["identify", "cincinnati_t3", path])
    assert r.returncode == 2 and "key 'q' has shape" in r.stderr and f"{limit:,} samples" in r.stderr, r.stderr
    monkeypatch.setattr(ident, "max_samples", lambda robot: 50)
    csv_path = _write_csv(tmp_path / "long.csv", t3, *_good(t3, 60))
    r = cli(["identify", "cincinnati_t3", csv_path])
    assert r.returncode == 2 and "more than 50 samples" in r.stderr and str(csv_path) in r.stderr, r.stderr


# -- the estimate constrained to physical consistency (log-Cholesky) -------------------------------


def test_log_cholesky_is_a_rigid_body_and_round_trips():
    """Every theta is a physically consistent body; a consistent body's theta gives it
    back; the Jacobian equals central differences; an inconsistent body has no theta."""
    from cbkit.regressor import log_cholesky_parameters, parameters_from_log_cholesky, physical_problems

    rng = np.random.default_rng(7)
    for _ in range(50):
        theta = rng.normal(size=10) * 1.5
        pi, dpi = parameters_from_log_cholesky(theta)
        assert physical_problems(pi) == [], pi
        np.testing.assert_allclose(log_cholesky_parameters(pi), theta, rtol=0, atol=1e-9)
        h = 1e-6
        fd = np.array([(parameters_from_log_cholesky(theta + h * e)[0] - parameters_from_log_cholesky(theta - h * e)[0])
                       / (2 * h) for e in np.eye(10)]).T
        np.testing.assert_allclose(dpi, fd, rtol=0, atol=1e-6 * max(1.0, np.abs(fd).max()))
    t3 = cbkit.load_robot("cincinnati_t3")
    pi = inertial_parameters(t3)[:10].copy()
    assert log_cholesky_parameters(pi) is not None
    pi[0] = -1.0  # a negative mass
    assert log_cholesky_parameters(pi) is None
    pi = inertial_parameters(t3)[:10].copy()
    pi[9] = 10 * (pi[4] + pi[6])  # Izz past Ixx + Iyy: the triangle inequality broken
    assert physical_problems(pi) and log_cholesky_parameters(pi) is None


@pytest.mark.parametrize("which", ["t3", "ur5"])
def test_well_excited_log_both_estimates_agree_within_their_errors(which, t3):
    robot = t3 if which == "t3" else _ur5()
    result = identify(robot, *_log(robot, seed=0))
    fit = result.consistent
    assert fit.physical and len(fit.fitted) == sum(l.mass > 0 for l in robot.links)
    for i in fit.fitted_indices:  # each fitted link a rigid body, checked on its own
        from cbkit.regressor import physical_problems

        assert physical_problems(fit.parameters[10 * i:10 * i + 10]) == []
    assert fit.max_z < 1.0, fit.max_z  # the constrained estimate within one standard error of the least squares
    np.testing.assert_allclose(fit.estimate, result.base.K @ fit.parameters)
    # and it recovers the true base parameters as the least squares does
    z = (fit.estimate - result.base.K @ inertial_parameters(robot)) / result.standard_error
    assert np.abs(z).max() < 4.5


def test_ill_posed_log_the_least_squares_is_not_physical_the_constrained_estimate_is(t3):
    """30 samples at 30 % noise: the least-squares base parameters are no rigid bodies'
    (the closest physical estimate raises chi2 by more than 1), the constrained one is."""
    result = identify(t3, *_log(t3, n=30, seed=1, noise=0.3))
    fit = result.consistent
    assert not fit.least_squares_physical and fit.chi2_increase > 1.0, fit.chi2_increase
    assert fit.physical
    # without the constraint the least squares fits the log better: it is the unconstrained optimum
    assert fit.max_z > 0.1


def test_the_command_reports_both_estimates(t3, tmp_path):
    good = _write_npz(tmp_path / "good.npz", *_log(t3, n=800, seed=2))
    bad = _write_npz(tmp_path / "bad.npz", *_log(t3, n=30, seed=1, noise=0.3))
    r = cli(["identify", "cincinnati_t3", good])
    assert r.returncode == 0 and "physically consistent estimate (log-Cholesky" in r.stdout, r.stdout[-600:]
    j = json.loads(cli(["identify", "cincinnati_t3", bad, "--json"]).stdout)
    p = j["physical_estimate"]
    assert p["physical"] and not p["least_squares_physical"] and p["chi2_increase"] > 1.0
    assert set(p["links"]) == set(t3.link_names) and len(p["base_parameters"]) == j["rank"]
    text = cli(["identify", "cincinnati_t3", bad]).stdout
    assert "NOT physically consistent" in text
