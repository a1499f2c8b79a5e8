"""What the tests share that is not a fixture: the bundled robots, seeded states, the
in-process ``cbkit`` command, the validation's error metric, a figure check. Imported as
``from tests.helpers import cli`` (the tests are a package); the fixtures are in
``tests/conftest.py``."""

from __future__ import annotations

import contextlib
import io
import time
from dataclasses import dataclass

import numpy as np

import cbkit
from cbkit.validation.suite import scaled_error

__all__ = ["ARM", "BUNDLED", "RANDOM_SEEDS", "random_states", "tree_states", "CLIResult", "cli", "scaled", "png_has_content",
           "T3", "t3_text", "one_line_error", "refused_in_one_line", "FLOATING", "quiet_import", "PinocchioTwin", "pinocchio_q",
           "gone", "wait_gone"]

BUNDLED = cbkit.bundled_robots()
#: the bundled robot the command-line tests run on
T3 = "cincinnati_t3"
#: seeds of the random C-B chains used across the tests (mixed R, P, S)
RANDOM_SEEDS = tuple(range(50))


def random_states(robot: cbkit.Robot, n: int, seed: int, spread: float = 2.0):
    """Seeded states within the limits, rates and accelerations in [-spread, spread]."""
    rng = np.random.default_rng(seed)
    lim = robot.limits
    return (
        rng.uniform(lim[:, 0], lim[:, 1], (n, robot.dof)),
        rng.uniform(-spread, spread, (n, robot.dof)),
        rng.uniform(-spread, spread, (n, robot.dof)),
    )


def tree_states(robot: cbkit.Robot, n: int, seed: int):
    """Seeded states of a tree, fixed or floating: joints in [-1, 1] (rad or m), a floating
    root at a random position with a random unit quaternion; rates and accelerations
    standard normal. Returns ``(q, qd, qdd)`` of shapes (n, nq), (n, nv), (n, nv)."""
    rng = np.random.default_rng(seed)
    q = np.tile(robot.home, (n, 1))
    k0 = 7 if robot.floating else 0
    q[:, k0:] = rng.uniform(-1, 1, (n, robot.nq - k0))
    if robot.floating:
        q[:, :3] = rng.normal(size=(n, 3))
        quat = rng.normal(size=(n, 4))
        q[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    return q, rng.normal(size=(n, robot.nv)), rng.normal(size=(n, robot.nv))


@dataclass(frozen=True)
class CLIResult:
    """What a ``cbkit`` command returned and printed."""

    returncode: int
    stdout: str
    stderr: str


def cli(args) -> CLIResult:
    """Run the ``cbkit`` command in this process (no interpreter start-up, the kernels
    compiled once): its exit status and what it printed."""
    from cbkit.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return CLIResult(code, out.getvalue(), err.getvalue())


def scaled(value, reference) -> float:
    """Largest per-state error relative to max(1, |reference|): the validation suite's
    own metric (:func:`cbkit.validation.suite.scaled_error`), not a copy of it."""
    return float(scaled_error(np.asarray(value, dtype=float), np.asarray(reference, dtype=float))[1].max())


def png_has_content(path, shape=None):
    """A decodable PNG (of the figure's pixel size (rows, columns), when given) with more
    than a background."""
    from matplotlib.image import imread

    img = imread(path)
    assert shape is None or img.shape[:2] == shape, img.shape
    rgb = img[..., :3]
    drawn = np.any(rgb != rgb[0, 0], axis=-1).mean()  # pixels off the corner's background colour
    assert 0.005 < drawn < 0.9 and rgb.std() > 0.02, (path, drawn)  # lines and text, not a blank canvas


#: a two-joint URDF arm written by hand (not by cbkit), for the commands that take a URDF
ARM = """<robot name="arm">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0 0 0.2"/><mass value="2"/>
    <inertia ixx="0.03" iyy="0.03" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.2 0 0"/><mass value="1"/>
    <inertia ixx="0.002" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.4"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
</robot>"""


def t3_text() -> str:
    """The bundled Cincinnati Milacron T3's robot file as text (the source tree's or a wheel's)."""
    from importlib import resources

    return (resources.files("cbkit.robots") / "cincinnati_t3.toml").read_text()


def refused_in_one_line(r, *words):
    """Exit 2 with exactly one line on stderr, no traceback nor internal error, holding each of ``words``
    (any prefix: :func:`one_line_error` also wants it to be cbkit's own ``cbkit: error:`` line)."""
    assert r.returncode == 2, (r.returncode, r.stdout[-500:], r.stderr)
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr
    for w in words:
        assert w in r.stderr, (w, r.stderr)


def one_line_error(result, *words):
    """Exit 2, one line on stderr starting 'cbkit: error:', no traceback, naming ``words``."""
    err = result.stderr.strip()
    assert result.returncode == 2, (result.returncode, err[-400:])
    assert "Traceback" not in err and "internal error" not in err, err[-400:]
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("cbkit: error:"), lines[-5:]
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


#: floating-base robots of example-robot-data (files cbkit did not write), by name
FLOATING = {
    "solo12": "solo_description/robots/solo12.urdf",
    "anymal_c": "anymal_c_simple_description/urdf/anymal.urdf",
    "talos_reduced": "talos_data/robots/talos_reduced.urdf",
}


def quiet_import(path, **kw):
    """``from_urdf`` of an example-robot-data file, without its massless-inertia warnings."""
    import warnings

    from cbkit.converters.urdf import from_urdf

    with warnings.catch_warnings():  # example-robot-data files carry massless inertias the importer warns about
        warnings.simplefilter("ignore", cbkit.errors.CBKitWarning)
        return from_urdf(path, **kw)


def pinocchio_q(model, robot: cbkit.Robot, q) -> np.ndarray:
    """cbkit's q (nq,) as Pinocchio's for ``model`` (joints by name; a free root's seven
    first; a continuous joint as (cos, sin))."""
    Q = np.zeros(model.nq)
    k0 = 7 if robot.floating else 0
    Q[:k0] = q[:k0]
    for name, x in zip(robot.variable_names[k0:], q[k0:]):
        j = model.joints[model.getJointId(name)]
        if j.nq == 2:
            Q[j.idx_q], Q[j.idx_q + 1] = np.cos(x), np.sin(x)
        else:
            Q[j.idx_q] = x
    return Q


class PinocchioTwin:
    """The same URDF in Pinocchio, and the map from cbkit's q, qd to Pinocchio's (by joint
    name; Pinocchio stores a continuous joint as (cos, sin))."""

    def __init__(self, path, robot: cbkit.Robot):
        import pinocchio as pin

        root = (pin.JointModelFreeFlyer(),) if robot.floating else ()
        self.model = pin.buildModelFromUrdf(str(path), *root, mimic=robot.coupled)
        self.data = self.model.createData()
        self.model.gravity.linear = np.array([0.0, 0.0, -robot.gravity])
        self.robot = robot
        self.k0, self.v0 = (7, 6) if robot.floating else (0, 0)
        self.joints = [self.model.joints[self.model.getJointId(n)] for n in robot.variable_names[self.k0:]]
        self.iv = list(range(self.v0)) + [j.idx_v for j in self.joints]

    def q(self, q):
        return pinocchio_q(self.model, self.robot, q)

    def v(self, v):
        V = np.zeros(self.model.nv)
        V[self.iv] = v
        return V


def gone(pid: int) -> bool:
    """The process has ended (or is a zombie no one waits for)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    except OSError:
        return True


def wait_gone(pids, seconds: float = 60.0) -> list[int]:
    """The pids still running after waiting up to ``seconds`` (not a speed check: a bound
    on a test that would otherwise wait for ever)."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        alive = [p for p in pids if not gone(p)]
        if not alive:
            return []
        time.sleep(0.2)
    return [p for p in pids if not gone(p)]


def central_differences(f, robot, q, x, which: int, h: float = 1e-5) -> np.ndarray:
    """Central differences of ``f(q, x)`` at one state, a column per tangent direction:
    along q (which = 0, on ``q (+) h e_j``, :func:`cbkit.derivatives.integrate`) or along
    x (which = 1, the second argument)."""
    from cbkit.derivatives import integrate

    cols = []
    for j in range(robot.nv):
        e = np.zeros(robot.nv)
        e[j] = h
        if which == 0:
            cols.append((f(integrate(robot, q, e), x) - f(integrate(robot, q, -e), x)) / (2 * h))
        else:
            cols.append((f(q, x + e) - f(q, x - e)) / (2 * h))
    return np.stack(cols, axis=-1)
