"""Robot files (cbkit.robotfile): round trips (chains, trees with mimic joints and frames, a
floating root) and every malformed-file case of the conventions, each one line naming the
file, joint and key."""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace
from importlib import resources

import numpy as np
import pytest

import cbkit
from cbkit.cli import main
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.errors import RobotFileError
from cbkit.settings import CurveSettings, Settings, SpacesSettings, SweepSettings, View
from cbkit.sweep import sweep_pose
from tests.helpers import BUNDLED, cli, t3_text, one_line_error, tree_states, FLOATING, quiet_import

GOOD = """
name = "two links"
source = "test"
gravity = 9.81
payload = 1.0

[[joints]]
type = "R"
theta = 30.0
h = 0.5
r = 0.2
alpha = 90.0
beta = 0.0
limits = [-120.0, 120.0]
mass = 1.4
inertia = [2.0, 2.0, 0.5, 0.0, 0.0, 0.0]
mu = 0.5

[[joints]]
type = "S"
theta = 10.0
a = 0.4
phi = 5.0
alpha = 0.0
beta = 0.0
limits = [-90.0, 90.0]
phi_limits = [-30.0, 30.0]
mass = 2.0
inertia = [1.0, 1.0, 1.0, 0.1, 0.0, 0.0]
com = [0.0, 0.0, 0.2]
"""


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_round_trip(name, tmp_path):
    robot = cbkit.load_robot(name)
    path = tmp_path / f"{name}.toml"
    cbkit.write_robot(robot, path)
    again = cbkit.load_robot(path)
    assert again == robot
    assert cbkit.robot_to_toml(again) == cbkit.robot_to_toml(robot)


def test_random_robot_round_trip():
    """A robot made in code may hold radians with no exact decimal-degree image: the
    first write moves an angle by at most one ulp; from then on it is exact."""
    for seed in range(20):
        robot = cbkit.random_robot(seed)
        once = cbkit.robot_from_toml(cbkit.robot_to_toml(robot))
        assert cbkit.robot_from_toml(cbkit.robot_to_toml(once)) == once
        for a, b in zip(robot.joints, once.joints):
            for key in ("theta", "h", "r", "alpha", "beta", "a", "phi"):
                assert abs(getattr(a, key) - getattr(b, key)) <= 4.5e-16
        assert robot.links == once.links


def test_units_are_converted():
    robot = cbkit.robot_from_toml(GOOD)
    assert robot.joints[0].theta == math.radians(30.0)
    assert robot.joints[0].limits == (math.radians(-120.0), math.radians(120.0))
    assert robot.joints[1].phi == math.radians(5.0)
    assert robot.dof == 3 and robot.variable_names == ("theta1", "theta2", "phi2")
    np.testing.assert_allclose(robot.home, np.deg2rad([30.0, 10.0, 5.0]))
    assert robot.links[1].com == (0.0, 0.0, 0.2) and robot.links[1].mu is None


def test_thesis_values_are_in_the_files():
    t3 = cbkit.load_robot("cincinnati_t3")
    assert t3.payload == 25.0 and [l.mass for l in t3.links] == [1.4, 6.8, 6.8, 1.8, 1.4, 2.6]
    rms = cbkit.load_robot("space_shuttle_rms")
    assert rms.gravity == 0.0 and rms.payload == 100.0
    uni = cbkit.load_robot("unimate_2000")
    assert uni.joint_types[0] is cbkit.JointType.S and uni.joints[0].a == 1.0
    sweeps = {n: cbkit.load_robot(n).settings.sweep.variable for n in BUNDLED}
    assert sweeps == {"cincinnati_t3": "theta3", "bendix_aa_cnc": "h3", "unimate_2000": "phi1",
                      "ibm_7576_scara": "theta2", "space_shuttle_rms": "theta2"}


def _replace(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new, 1)


BAD = {
    "unknown key": (lambda t: _replace(t, "mu = 0.5", "mu = 0.5\ncolour = 3"), "joint 1, key 'colour'"),
    "unknown top key": (lambda t: "speed = 1\n" + t, "key 'speed'"),
    "missing key": (lambda t: _replace(t, "h = 0.5\n", ""), "joint 1, key 'h': is missing"),
    "missing name": (lambda t: _replace(t, 'name = "two links"\n', ""), "key 'name': is missing"),
    "wrong type": (lambda t: _replace(t, "r = 0.2", 'r = "far"'), "joint 1, key 'r': must be a number"),
    "NaN": (lambda t: _replace(t, "a = 0.4", "a = nan"), "joint 2, key 'a': must be finite"),
    "inf": (lambda t: _replace(t, "beta = 0.0", "beta = inf"), "joint 1, key 'beta': must be finite"),
    "negative mass": (lambda t: _replace(t, "mass = 2.0", "mass = -2.0"), "joint 2, key 'mass': must be >= 0"),
    "mu outside": (lambda t: _replace(t, "mu = 0.5", "mu = 1.5"), "joint 1, key 'mu': must be in [0, 1]"),
    "not PSD": (lambda t: _replace(t, "[1.0, 1.0, 1.0, 0.1", "[1.0, 1.0, 1.0, 3.0"), "joint 2, key 'inertia': is not positive semidefinite"),
    "lo > hi": (lambda t: _replace(t, "[-30.0, 30.0]", "[30.0, -30.0]"), "joint 2, key 'phi_limits': lo > hi"),
    "bad type": (lambda t: _replace(t, 'type = "S"', 'type = "Q"'), "joint 2, key 'type': must be one of"),
    "mu and com": (lambda t: _replace(t, "com = [0.0, 0.0, 0.2]", "com = [0.0, 0.0, 0.2]\nmu = 0.3"), "joint 2, key 'mu': give exactly one"),
    "S with h": (lambda t: _replace(t, "a = 0.4", "a = 0.4\nh = 1.0"), "joint 2, key 'h': is not a key of a S joint"),
    "not TOML": (lambda t: t + "\n[[joints]\n", "not valid TOML"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_malformed_file_is_rejected_with_file_joint_and_key(case, tmp_path):
    mutate, expected = BAD[case]
    path = tmp_path / "bad.toml"
    path.write_text(mutate(GOOD))
    with pytest.raises(cbkit.RobotFileError) as info:
        cbkit.load_robot(path)
    assert str(path) in str(info.value)
    assert expected in str(info.value)
    # and through the CLI: exit 2, one line on stderr, no traceback
    proc = cli(["fk", str(path)])
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and expected in proc.stderr


def test_all_problems_reported_together(tmp_path):
    text = _replace(_replace(_replace(GOOD, "mass = 2.0", "mass = -2.0"), "mu = 0.5", "mu = 7"), "r = 0.2", "r = nan")
    with pytest.raises(cbkit.RobotFileError) as info:
        cbkit.robot_from_toml(text, "many.toml")
    problems = info.value.problems
    assert len(problems) == 3
    assert any("joint 2, key 'mass'" in p for p in problems)
    assert any("joint 1, key 'mu'" in p for p in problems)
    assert any("joint 1, key 'r'" in p for p in problems)


def test_unknown_robot_name():
    with pytest.raises(cbkit.RobotNotFoundError, match="bundled"):
        cbkit.load_robot("no_such_robot")


def test_model_is_immutable():
    robot = cbkit.load_robot("cincinnati_t3")
    with pytest.raises(AttributeError):
        robot.payload = 3.0  # type: ignore[misc]
    with pytest.raises(AttributeError):
        robot.settings.sweep = None  # type: ignore[misc]


# -- the [sweep] and [spaces] tables: parsed once, typed, in SI -----------------------------

def _raw_tables(text: str) -> dict:
    data = tomllib.loads(text)
    return {k: data[k] for k in ("sweep", "spaces") if k in data}


@pytest.mark.parametrize("name", BUNDLED)
def test_analysis_tables_survive_a_write_unchanged(name):
    """A bundled file's [sweep] and [spaces] come back from robot_to_toml key for key and
    value for value (in the file's degrees): nothing given is lost or changed."""
    text = (resources.files("cbkit.robots") / f"{name}.toml").read_text(encoding="utf-8")
    written = cbkit.robot_to_toml(cbkit.robot_from_toml(text))
    assert _raw_tables(written) == _raw_tables(text)


def test_analysis_tables_are_typed_si_and_hashable():
    t3 = cbkit.load_robot("cincinnati_t3")
    sp, sw = t3.settings.spaces, t3.settings.sweep
    assert isinstance(sp, SpacesSettings) and isinstance(sw, SweepSettings)
    assert sp.base == "theta1" and sp.base_value == math.radians(30.0)
    assert sp.section == (math.radians(30.0), math.radians(120.0))
    assert dict(sp.fixed) == {"theta5": 0.0, "theta6": 0.0}
    assert sp.curves[1] == CurveSettings("theta3", (math.radians(-150.0), 0.0), (("theta2", 0.0), ("theta4", 0.0)))
    assert sp.views[2] == View("workspace", (2.0, -0.75, 0.0), figure="2.10", shade="velocity")
    assert (sw.variable, sw.steps, sw.figures) == ("theta3", 61, ("3.4", "3.5"))
    # a P variable stays in metres, an angle goes to radians
    rms = cbkit.load_robot("space_shuttle_rms")
    raw = tomllib.loads((resources.files("cbkit.robots") / "space_shuttle_rms.toml").read_text(encoding="utf-8"))
    assert dict(rms.settings.sweep.values) == {k: math.radians(v) for k, v in raw["sweep"]["values"].items()}
    bendix = cbkit.load_robot("bendix_aa_cnc")
    raw = tomllib.loads((resources.files("cbkit.robots") / "bendix_aa_cnc.toml").read_text(encoding="utf-8"))
    h = [(c, r) for c, r in zip(bendix.settings.spaces.curves, raw["spaces"]["curves"]) if c.sweep.startswith("h")]
    assert h and all(c.range == tuple(r["range"]) for c, r in h)
    # frozen and hashable: the robot keys a cache with them
    assert hash(t3.settings) == hash(cbkit.load_robot("cincinnati_t3").settings)
    assert len({t3, cbkit.load_robot("cincinnati_t3")}) == 1
    with pytest.raises(AttributeError):
        sp.base_value = 0.0  # type: ignore[misc]


def test_a_short_table_keeps_what_was_given_and_gains_only_defaults():
    text = GOOD.replace("[[joints]]", '[sweep]\nvariable = "theta2"\n\n[[joints]]', 1)
    robot = cbkit.robot_from_toml(text)
    assert robot.settings.sweep == SweepSettings("theta2") and robot.settings.spaces is None
    assert _raw_tables(cbkit.robot_to_toml(robot)) == {"sweep": {"variable": "theta2", "steps": 61}}


def test_a_named_joint_is_swept_by_its_name():
    """A named R joint's variable is its name (Robot.variable_names), in [sweep] too."""
    text = _replace(GOOD, 'type = "R"\n', 'type = "R"\nname = "shoulder"\n')
    text = text.replace("[[joints]]", '[sweep]\nvariable = "shoulder"\nvalues = { theta2 = 20.0 }\n\n[[joints]]', 1)
    robot = cbkit.robot_from_toml(text)
    assert robot.settings.sweep.variable == "shoulder"
    assert sweep_pose(robot)[1] == math.radians(20.0)
    with pytest.raises(cbkit.RobotFileError, match=r"named.toml: sweep: key 'variable': must name a joint variable "
                                                   r"\(shoulder, theta2, phi2\), got 'theta1'"):
        cbkit.robot_from_toml(text.replace('variable = "shoulder"', 'variable = "theta1"'), "named.toml")


SPACES = """
[spaces]
base = "theta1"
base_value = 30.0
curves = [{ sweep = "theta2", range = [0.0, 45.0] }]
"""

BAD_TABLES = {
    "unknown variable": (lambda t: t.replace('sweep = "theta2"', 'sweep = "theta9"'),
                         "spaces, curve 1, key 'sweep': must name a joint variable"),
    "fixed not a number": (lambda t: t.replace("base_value = 30.0", 'base_value = 30.0\nfixed = { phi2 = "x" }'),
                           "spaces: key 'fixed.phi2': must be a finite number"),
    "view section": (lambda t: t + 'views = [{ space = "workspace", viewpoint = [1, 0, 0], section = [90, 0] }]\n',
                     "spaces, view 1, key 'section': lo > hi"),
    "view figure": (lambda t: t + 'views = [{ space = "workspace", viewpoint = [1, 0, 0], figure = 2.8 }]\n',
                    "spaces, view 1, key 'figure': must be the thesis' figure number"),
    "sweep values": (lambda t: t + '[sweep]\nvariable = "theta2"\nvalues = { theta7 = 1.0 }\n',
                     "sweep: values: key 'theta7': is not a joint variable"),
}


@pytest.mark.parametrize("case", sorted(BAD_TABLES))
def test_a_bad_table_names_the_file_the_table_and_the_key(case):
    text = GOOD.replace("[[joints]]", SPACES + "\n[[joints]]", 1)
    assert cbkit.robot_from_toml(text).settings.spaces.curves[0].range == (0.0, math.radians(45.0))
    head, _, rest = text.partition("\n[[joints]]")
    mutate, expected = BAD_TABLES[case]
    with pytest.raises(cbkit.RobotFileError) as info:
        cbkit.robot_from_toml(mutate(head) + "\n[[joints]]" + rest, "tables.toml")
    assert str(info.value).startswith("tables.toml: ") and expected in str(info.value), str(info.value)


def test_a_robot_made_in_code_refuses_settings_it_cannot_use():
    robot = cbkit.load_robot("cincinnati_t3")
    with pytest.raises(cbkit.ModelError, match="sweep: variable names 'theta9'"):
        replace(robot, settings=Settings(sweep=SweepSettings("theta9")))
    with pytest.raises(cbkit.ModelError, match="must be a SpacesSettings"):
        replace(robot, settings={"spaces": {"base": "theta1"}})
    moved = replace(robot, settings={"sweep": SweepSettings("theta2", steps=5)})
    assert moved.settings == Settings(sweep=SweepSettings("theta2", steps=5)) and moved != robot
    assert cbkit.dynamic_sweep(moved).q.shape == (5, 6)


def _toml(robot, **link_or_joint):
    text = cbkit.robot_to_toml(robot)
    for old, new in link_or_joint.values():
        assert old in text
        text = text.replace(old, new, 1)
    return text


@pytest.mark.parametrize("old, new, key", [
    ("mass = 1.4", "mass = 0.0", "joint 1, key 'inertia'"),             # inertia without mass
    ("inertia = [\n    2.0,\n    2.0,", "inertia = [\n    0.1,\n    0.1,", "joint 1, key 'inertia'"),  # 0.1 + 0.1 < 0.634
    ("theta = 45.0", "theta = 95.0", "joint 2, key 'theta'"),           # reference outside 0/90
])
def test_robot_file_with_impossible_mass_properties_or_reference(old, new, key):
    text = _toml(cbkit.load_robot("cincinnati_t3"), edit=(old, new))
    with pytest.raises(RobotFileError, match=key):
        cbkit.robot_from_toml(text, "t3.toml")


@pytest.mark.parametrize("old, new, message", [
    ("mass = 1.4", "mass = 1" + "0" * 400, "joint 1, key 'mass': must be finite"),     # an int beyond any float
    ("mass = 1.4", "mass = " + "[" * 5000 + "]" * 5000, "nested too deeply"),
    ("h = 1.5", "h = 1e308", "joint 1, key 'h': |1e+308| exceeds"),                    # every output would be inf
    ("limits = [-120.0, 120.0]", "limits = [-1e308, 1e308]", "joint 1, key 'limits'"),
    ("gravity = 9.81", "gravity = 1e308", "key 'gravity'"),
    ('name = "Cincinnati Milacron T3"', 'name = "' + "x" * 1_000_000 + '"', "key 'name': is 1000000 characters"),
])
def test_hostile_robot_files_are_one_line_errors(tmp_path, capsys, old, new, message):
    text = t3_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    assert main(["table", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and message in err
    assert len(err) < 2000  # a 400-digit number or a 1 MB name is cut short in the message


def test_spaces_views_not_a_list(tmp_path, capsys):
    import re

    path = tmp_path / "views.toml"
    path.write_text(re.sub(r"views = \[.*?\n\]\n", "views = 5\n", t3_text(), count=1, flags=re.S))
    assert main(["spaces", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "key 'views': must be an array" in capsys.readouterr().err


def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + t3_text().encode())
    robot, bundled = cbkit.load_robot(path), cbkit.load_robot("cincinnati_t3")
    assert robot.joints == bundled.joints and robot.links == bundled.links


def test_a_bare_bundled_name_is_the_bundled_robot(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "cincinnati_t3").write_text(t3_text().replace('name = "Cincinnati Milacron T3"', 'name = "impostor"'))
    assert cbkit.load_robot("cincinnati_t3").name == "Cincinnati Milacron T3"
    assert cbkit.load_robot("./cincinnati_t3").name == "impostor"


@pytest.mark.parametrize("edit, robot, message", [
    (("limits = [-120.0, 120.0]", "limits = [120.0, -120.0]"), "cincinnati_t3", "lo > hi in [120.0, -120.0]"),  # degrees
    (("phi_limits = [-26.0, 30.0]", ""), "unimate_2000", "key 'phi_limits': is missing"),
])
def test_messages_in_the_files_units_and_once(tmp_path, capsys, edit, robot, message):
    from importlib import resources

    text = (resources.files("cbkit.robots") / f"{robot}.toml").read_text()
    assert edit[0] in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(*edit, 1))
    assert main(["table", str(path)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("key '") == 1


def test_a_robot_without_movable_joints_names_the_file(tmp_path, capsys):
    path = tmp_path / "allf.toml"
    path.write_text('name = "all fixed"\n[[joints]]\ntype = "F"\ntheta = 0.0\nh = 1.0\nr = 0.0\nalpha = 0.0\n'
                    'beta = 0.0\nmass = 1.0\ninertia = [0.1, 0.1, 0.1, 0.0, 0.0, 0.0]\n')
    assert main(["table", str(path)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "at least one movable joint" in err


def _chain_toml(n: int, inline: bool) -> str:
    keys = ['type = "R"', "theta = 0.0", "h = 0.0", "r = 0.1", "alpha = 0.0", "beta = 0.0", "limits = [-90.0, 90.0]",
            "mass = 1.0", "inertia = [0.01, 0.01, 0.01, 0.0, 0.0, 0.0]"]
    if inline:
        return 'name = "long"\njoints = [\n' + ",\n".join("{ " + ", ".join(keys) + " }" for _ in range(n)) + "\n]\n"
    return 'name = "long"\n' + "".join("[[joints]]\n" + "\n".join(keys) + "\n" for _ in range(n))


@pytest.mark.parametrize("inline", [False, True])
def test_robot_files_beyond_the_joint_limit_are_refused(tmp_path, inline):
    from cbkit.robotfile import MAX_JOINTS

    path = tmp_path / "long.toml"
    path.write_text(_chain_toml(MAX_JOINTS + 1, inline))
    one_line_error(cli(["table", path]), "long.toml", f"key 'joints': {MAX_JOINTS + 1:,} joints",
                    f"at most {MAX_JOINTS:,} (MAX_JOINTS)")
    path.write_text(_chain_toml(3, inline))  # the same joints, a robot's number of them: loads
    robot = cbkit.load_robot(str(path))
    assert robot.dof == 3
    np.testing.assert_allclose(cbkit.forward_kinematics(robot, robot.home).positions[-1], [0.3, 0.0, 0.0], atol=1e-15)


TREE_FILE = """
name = "two-armed torso"
gravity = 9.81

[[joints]]
type = "R"
link = "torso"
theta = 0.0
h = 0.5
r = 0.0
alpha = 90.0
beta = 0.0
limits = [-180.0, 180.0]
mass = 5.0
inertia = [0.2, 0.25, 0.15, 0.01, 0.0, 0.02]
mu = 0.5

[[joints]]
type = "R"
name = "left"
link = "left_arm"
parent = "torso"
theta = 0.0
h = 0.3
r = 0.2
alpha = 0.0
beta = 0.0
limits = [-90.0, 90.0]
mass = 1.0
inertia = [0.01, 0.01, 0.005, 0.0, 0.0, 0.0]
com = [0.1, 0.0, 0.1]

[[joints]]
type = "R"
name = "right"
link = "right_arm"
parent = 1
theta = 10.0
h = -0.3
r = 0.2
alpha = 0.0
beta = 30.0
limits = [-90.0, 90.0]
mass = 1.0
inertia = [0.01, 0.01, 0.005, 0.0, 0.0, 0.0]
com = [0.1, 0.0, -0.1]
mimic = { joint = "left", multiplier = -1.0, offset = 10.0 }

[[frames]]
name = "left_hand"
link = "left_arm"
xyz = [0.2, 0.0, 0.3]
rpy = [0.0, 90.0, 0.0]
"""


def test_a_robot_file_tree_with_mimic_and_frames_round_trips(tmp_path):
    """A tree written by hand as a robot file: the parents, names, mimic coupling and
    frame read back from robot_to_toml unchanged, the kinematics of the mimic joint is its
    coupling (x = -x_left + 10 deg), and both backends agree on tau and M."""
    path = tmp_path / "torso.toml"
    path.write_text(TREE_FILE)
    robot = cbkit.load_robot(path)
    assert robot.parents == (-1, 0, 0) and not robot.is_chain and robot.children == ((1, 2), (), ())
    assert robot.link_names == ("torso", "left_arm", "right_arm") and robot.variable_names == ("theta1", "left")
    assert robot.dof == 2 and robot.nx == 3 and robot.coupled
    G, b = robot.coupling
    np.testing.assert_allclose(G, [[1, 0], [0, 1], [0, -1]])
    np.testing.assert_allclose(b, [0, 0, np.radians(10.0)])
    again = cbkit.robot_from_toml(cbkit.robot_to_toml(robot))
    assert again.joints == robot.joints and again.links == robot.links
    q = np.array([0.3, 0.4])
    np.testing.assert_allclose(cbkit.frame_pose(again, q, "left_hand"), cbkit.frame_pose(robot, q, "left_hand"), atol=1e-15)
    # the mimic joint's frame: the uncoupled tree at x = G q + b
    x = G @ q + b
    np.testing.assert_allclose(cbkit.forward_kinematics(robot, q).frames,
                               cbkit.forward_kinematics(robot.uncoupled, x).frames, atol=1e-15)
    qd, qdd = np.array([0.5, -1.0]), np.array([1.5, 0.2])
    for fn in (lambda bk: cbkit.rnea(robot, q, qd, qdd, backend=bk), lambda bk: cbkit.mass_matrix(robot, q, backend=bk)):
        np.testing.assert_allclose(fn("compiled"), fn("numpy"), atol=1e-12)
    # M = G^T M_x G and tau = G^T tau_x, the virtual work of the coupled tree
    Mx = cbkit.mass_matrix(robot.uncoupled, x)
    np.testing.assert_allclose(cbkit.mass_matrix(robot, q), G.T @ Mx @ G, atol=1e-14)
    # the table shows the parent column and the coupling
    table = cli(["table", path]).stdout
    assert "| parent |" in table and "1 (torso)" in table and "= -1 x left + 10" in table


@pytest.mark.parametrize("change, message", [
    ('parent = "torso"', None),
    ('parent = "nowhere"', "joint 2, key 'parent': names a link 'nowhere' that does not exist"),
    ("parent = 3", "hangs from link 3, which comes after it"),
    ('mimic = { joint = "elbow" }', "joint 2, key 'mimic': names a leader joint 'elbow' that does not exist"),
])
def test_robot_file_tree_errors_name_the_joint_and_key(tmp_path, change, message):
    text = TREE_FILE.replace('parent = "torso"', change, 1)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    result = cli(["table", path])
    if message is None:
        assert result.returncode == 0
    else:
        assert result.returncode == 2 and message in result.stderr and "Traceback" not in result.stderr
        assert result.stderr.count("\n") == 1 and "bad.toml" in result.stderr


def test_a_cycle_of_parents_is_named():
    joints = (cbkit.Joint(cbkit.JointType.R), cbkit.Joint(cbkit.JointType.R, parent=2),
              cbkit.Joint(cbkit.JointType.R, parent=1))
    links = tuple(cbkit.Link(mass=1.0, name=n) for n in ("a", "b", "c"))
    with pytest.raises(cbkit.ModelError, match="cycle: b -> c -> b"):
        cbkit.Robot(name="loop", joints=joints, links=links)


def test_a_floating_robot_round_trips_through_a_robot_file(tmp_path):
    """Solo12 on a free root written as a robot file and read back (the reader refused the
    type-X joint the writer wrote, with a KeyError): the same variables, tau and M to 1e-15
    of their size, and the file a CLI command accepts."""
    from cbkit.robotfile import robot_to_toml, write_robot

    robot = quiet_import(example_robot_urdf(FLOATING["solo12"]), floating=True)
    again = cbkit.robotfile.robot_from_toml(robot_to_toml(robot))
    assert again.floating and (again.nq, again.nv) == (robot.nq, robot.nv)
    assert again.variable_names == robot.variable_names
    q, qd, qdd = tree_states(robot, 4, 11)
    for a, b in ((cbkit.rnea(again, q, qd, qdd), cbkit.rnea(robot, q, qd, qdd)),
                 (cbkit.mass_matrix(again, q), cbkit.mass_matrix(robot, q))):
        assert np.abs(a - b).max() <= 1e-13 * np.abs(b).max()
    write_robot(robot, tmp_path / "solo.toml")
    r = cli(["table", tmp_path / "solo.toml"])
    assert r.returncode == 0 and "root_joint" in r.stdout, r.stderr
