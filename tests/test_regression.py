"""Regression testing of a user's own robots: baselines for any model, `cbkit check`,
`cbkit diff`, `cbkit.validation.testing` and the pytest plugin, on real arms."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
import textwrap
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

import cbkit
from cbkit.validation.engines import ENGINE_NAMES
from cbkit.cli import main
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.converters.urdf import frame_link_name, from_urdf, to_urdf
from cbkit.validation.testing import assert_dynamics_unchanged, baseline_command
from cbkit.validation.baselines import default_baseline_dir
from cbkit.validation.diff import diff_robots
from cbkit.validation.regression import (BaselineError, baseline_record, baseline_text, check_baseline_file, model_hash,
                                         moved_table, read_baseline_file, write_baseline_file)
from cbkit.notation import com_in_body
from tests.helpers import cli, refused_in_one_line, FLOATING

ROOT = Path(__file__).resolve().parents[1]
ARMS = {"ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0"), "panda": ("panda_description/urdf/panda.urdf", "panda_link8")}


def _xml(name):
    return etree.parse(str(example_robot_urdf(ARMS[name][0])))


def _inertia_edit(tree, name):
    """Link 3 of the chain (UR5 upper_arm_link, Panda panda_link3): ixx * 1.01."""
    link = {"ur5": "upper_arm_link", "panda": "panda_link3"}[name]
    el = tree.find(f"link[@name='{link}']/inertial/inertia")
    el.set("ixx", repr(float(el.get("ixx")) * 1.01))
    return link


def _origin_edit(tree, name):
    """Joint 2's origin moved by 1 mm along its x."""
    joint = {"ur5": "shoulder_lift_joint", "panda": "panda_joint2"}[name]
    el = tree.find(f"joint[@name='{joint}']/origin")
    xyz = [float(v) for v in el.get("xyz").split()]
    xyz[0] += 1e-3
    el.set("xyz", " ".join(repr(v) for v in xyz))
    return joint


def _axis_edit(tree, name):
    """Joint 4's axis reversed."""
    joint = {"ur5": "wrist_1_joint", "panda": "panda_joint4"}[name]
    el = tree.find(f"joint[@name='{joint}']/axis")
    el.set("xyz", " ".join(repr(-float(v)) for v in el.get("xyz").split()))
    return joint


def _reformatted(tree):
    """The same robot, written differently: joints before links, reversed, no indentation."""
    root = tree.getroot()
    links, joints = root.findall("link"), root.findall("joint")
    for el in links + joints:
        root.remove(el)
    for el in reversed(joints):
        root.append(el)
    for el in reversed(links):
        root.append(el)
    return etree.tostring(root).decode()


@pytest.fixture(params=list(ARMS))
def arm(request, tmp_path):
    name = request.param
    original = tmp_path / f"{name}.urdf"
    original.write_bytes(etree.tostring(_xml(name)))
    baseline = tmp_path / f"{name}.json"
    assert main(["baseline", str(original), "--tip", ARMS[name][1], "-o", str(baseline)]) == 0
    return name, original, baseline, ARMS[name][1]


@pytest.mark.parametrize("edit, quantity, where", [
    (_inertia_edit, "mass_matrix", None), (_origin_edit, "frames", None), (_axis_edit, "frames", None)])
def test_check_names_what_moved(arm, tmp_path, capsys, edit, quantity, where):
    name, original, baseline, tip = arm
    tree = _xml(name)
    culprit = edit(tree, name)
    changed = tmp_path / f"{name}_changed.urdf"
    changed.write_bytes(etree.tostring(tree))
    capsys.readouterr()
    assert main(["check", str(baseline), str(changed), "--tip", tip]) == 1
    out = capsys.readouterr().out
    assert "quantities moved" in out and f"| {quantity} |" in out
    assert "the model differs" in out
    with pytest.raises(AssertionError) as err:
        assert_dynamics_unchanged(changed, baseline, tip_link=tip)
    assert f"| {quantity} |" in str(err.value)
    # the diff marks the changed cell, on the C-B link of the culprit, and measures the effect
    d = diff_robots(from_urdf(original, tip_link=tip), from_urdf(changed, tip_link=tip))
    assert not d.identical and d.changed >= 1
    assert d.tau_change.max() > 1e-6
    marked = [(row[0], cell) for row in d.rows for cell in row[1:] if cell[1]]
    assert marked and all("->" in text for _, (text, _) in marked)
    if edit is not _origin_edit:  # an origin move lands on the fixed C-B link before the joint
        rows_of_culprit = [row for row in d.rows if any(culprit == t for t, _ in row[1:])]
        assert rows_of_culprit or edit is _inertia_edit
    capsys.readouterr()
    assert main(["diff", str(original), str(changed), "--tip", tip, "--report", str(tmp_path / "d")]) == 1
    out = capsys.readouterr().out
    assert "parameter(s) differ" in out and "**" in out and "max change" in out
    assert "<img" in (tmp_path / "d" / "diff.html").read_text()


def test_unchanged_copy_passes_and_diffs_identical(arm, tmp_path, capsys):
    name, original, baseline, tip = arm
    copy = tmp_path / f"{name}_reformatted.urdf"
    copy.write_text(_reformatted(_xml(name)))
    assert copy.read_text() != original.read_text()
    assert main(["check", str(baseline), str(copy), "--tip", tip]) == 0
    assert "the model is the one the baseline was written from" in capsys.readouterr().out
    assert_dynamics_unchanged(copy, baseline, tip_link=tip)
    assert main(["diff", str(original), str(copy), "--tip", tip]) == 0
    assert ": identical" in capsys.readouterr().out


def test_round_trip_through_a_robot_file_and_urdf_diffs_identical(arm, tmp_path):
    name, original, _, tip = arm
    robot = from_urdf(original, tip_link=tip)
    cbkit.write_robot(robot, tmp_path / "arm.toml")
    again = cbkit.load_robot(tmp_path / "arm.toml")
    back = from_urdf(to_urdf(again), tip_link=frame_link_name(again.n + 1))
    d = diff_robots(robot, back)
    assert d.identical, d.rows
    assert d.ee_change < 1e-12 and d.tau_change.max() < 1e-9
    variables = [j.name for j in robot.joints if j.type.nvars]
    assert [j.name for j in back.joints if j.type.nvars] == variables  # the export keeps the URDF joint names


def test_round_trip_through_a_robot_file_and_urdf_keeps_every_link_name(arm, tmp_path):
    name, original, _, tip = arm
    robot = from_urdf(original, tip_link=tip)
    back = from_urdf(to_urdf(robot), tip_link=frame_link_name(robot.n + 1))
    assert diff_robots(robot, back).renamed == 0


def test_baseline_file_is_plain_diffable_json(arm):
    name, original, baseline, tip = arm
    text = baseline.read_text()
    data = json.loads(text)
    assert list(data) == sorted(data)
    assert data["model"]["sha256"] == model_hash(from_urdf(original, tip_link=tip))
    assert data["states"] == {"kind": "random", "count": 20, "seed": 0}
    assert set(data["engines"]) == set(ENGINE_NAMES)
    # one state's row per line: the frames of a state are 3x4 blocks, each row on one line
    assert max(len(line) for line in text.splitlines()) < 400
    assert baseline.stat().st_size < 150_000  # 20 states of a 7-DOF arm: about 117 KiB


def test_check_reports_corrupt_and_missing_baselines(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "cbkit-baseline/1", "q": [[0')
    assert main(["check", str(bad), "cincinnati_t3"]) == 2
    assert "corrupt baseline" in capsys.readouterr().err
    assert main(["check", str(tmp_path / "none.json"), "cincinnati_t3"]) == 2
    assert "no such baseline" in capsys.readouterr().err


def test_check_of_a_bundled_robot_and_a_robot_file(tmp_path, capsys):
    path = tmp_path / "t3.json"
    assert main(["baseline", "cincinnati_t3", "-o", str(path), "--states", "5"]) == 0
    assert main(["check", str(path)]) == 0  # the model named in the baseline
    robot = cbkit.load_robot("cincinnati_t3")
    heavier = cbkit.Robot(robot.name, robot.joints, robot.links, robot.source, robot.gravity, robot.payload + 1.0,
                          robot.settings)
    cbkit.write_robot(heavier, tmp_path / "t3_heavier.toml")
    capsys.readouterr()
    assert main(["check", str(path), str(tmp_path / "t3_heavier.toml")]) == 1
    out = capsys.readouterr().out
    assert "| tau |" in out and "frames" not in out.split("| quantity |")[1]


@pytest.mark.slow
def test_plugin_in_a_project_outside_the_repository(tmp_path):
    project = tmp_path / "my_robot_repo"
    project.mkdir()
    (project / "arm.urdf").write_bytes(etree.tostring(_xml("ur5")))
    (project / "test_arm.py").write_text(textwrap.dedent('''
        def test_dynamics(cbkit_regression):
            cbkit_regression.assert_dynamics_unchanged("arm.urdf", "baselines/arm.json", tip_link="tool0")

        def test_engines(cbkit_regression):
            cbkit_regression.assert_engines_agree("arm.urdf", tip_link="tool0", states=10)
    '''))
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST")}

    def pytest_run(*args):
        return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args], cwd=project,
                              capture_output=True, text=True, env=env, timeout=300)

    first = pytest_run()
    assert first.returncode == 1 and "no such baseline" in first.stdout and "--cbkit-update-baselines" in first.stdout
    assert pytest_run("--cbkit-update-baselines").returncode == 0
    assert (project / "baselines" / "arm.json").is_file()
    ok = pytest_run("--junitxml", "junit.xml")
    assert ok.returncode == 0, ok.stdout
    assert 'tests="2"' in (project / "junit.xml").read_text()
    tree = _xml("ur5")
    _inertia_edit(tree, "ur5")
    (project / "arm.urdf").write_bytes(etree.tostring(tree))
    failed = pytest_run()
    assert failed.returncode == 1
    assert "1 failed, 1 passed" in failed.stdout
    assert "| mass_matrix |" in failed.stdout and "quantities moved" in failed.stdout


def test_record_of_the_sweep_is_the_bundled_format():
    robot = cbkit.load_robot("ibm_7576_scara")
    record = baseline_record(robot, "sweep")
    stored = read_baseline_file(default_baseline_dir() / "ibm_7576_scara.json")
    assert stored["model"]["sha256"] == model_hash(robot)
    assert record["states"]["kind"] == stored["states"]["kind"] == "sweep"
    np.testing.assert_allclose(np.asarray(record["q"]), np.asarray(stored["q"]), atol=1e-11)


def test_the_no_baseline_hint_is_a_command_that_writes_the_right_baseline(tmp_path, monkeypatch):
    """The hint of a missing baseline carries --tip (and --gravity, --floating, --base,
    --states when given): run as printed, it writes the baseline the assertion then passes."""
    (tmp_path / "arm.urdf").write_bytes(etree.tostring(_xml("ur5")))
    monkeypatch.chdir(tmp_path)
    options = dict(tip_link="tool0", gravity=0.0, states=4)
    with pytest.raises(AssertionError) as info:
        assert_dynamics_unchanged("arm.urdf", "baselines/arm.json", **options)
    message = str(info.value)
    assert "no such baseline" in message and "--cbkit-update-baselines" in message
    command = message.rsplit(" or ", 1)[1].rstrip(")")
    assert command == "cbkit baseline arm.urdf -o baselines/arm.json --tip tool0 --gravity 0 --states 4"
    argv = shlex.split(command)
    assert argv[0] == "cbkit" and main(argv[1:]) == 0
    assert_dynamics_unchanged("arm.urdf", "baselines/arm.json", **options)  # the baseline the hint wrote holds
    # without --tip (the hint before) the command writes a baseline of the whole tree, which fails
    assert main(argv[1:argv.index("--tip")] + argv[argv.index("--tip") + 2:]) == 0
    with pytest.raises(AssertionError, match="quantities moved"):
        assert_dynamics_unchanged("arm.urdf", "baselines/arm.json", **options)
    assert "--floating" in baseline_command("arm.urdf", "b.json", floating=True)
    assert "--base base_link" in baseline_command("arm.urdf", "b.json", base_link="base_link")


@pytest.mark.slow
def test_plugin_resolves_paths_from_the_rootdir_and_hides_its_frames(tmp_path):
    """A project with pyproject.toml at its root, the model and baselines there, the test
    in tests/: pytest run from tests/ finds them (relative to the rootdir, not the working
    folder), and a failure shows the user's line and the table, not cbkit's source."""
    project = tmp_path / "proj"
    (project / "tests").mkdir(parents=True)
    (project / "pyproject.toml").write_text("[tool.pytest.ini_options]\n")
    robot = cbkit.load_robot("cincinnati_t3")
    cbkit.write_robot(robot, project / "arm.toml")
    (project / "tests" / "test_arm.py").write_text(textwrap.dedent('''
        def test_dynamics(cbkit_regression):
            cbkit_regression.assert_dynamics_unchanged("arm.toml", "baselines/arm.json", states=3)
    '''))
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST")}

    def pytest_from_tests(*args):
        return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args],
                              cwd=project / "tests", capture_output=True, text=True, env=env, timeout=300)

    assert pytest_from_tests("--cbkit-update-baselines").returncode == 0
    assert (project / "baselines" / "arm.json").is_file() and not (project / "tests" / "baselines").exists()
    ok = pytest_from_tests()
    assert ok.returncode == 0, ok.stdout
    cbkit.write_robot(replace(robot, payload=robot.payload + 1.0), project / "arm.toml")
    failed = pytest_from_tests()
    assert failed.returncode == 1 and "1 failed" in failed.stdout
    assert "| tau |" in failed.stdout and "quantities moved" in failed.stdout  # the table
    assert 'assert_dynamics_unchanged("arm.toml"' in failed.stdout  # the user's line
    assert "validation/testing.py" not in failed.stdout and "pytest_plugin.py" not in failed.stdout
    assert "raise AssertionError" not in failed.stdout


@pytest.mark.slow
def test_the_ci_recipe_installs_cbkit(tmp_path):
    """docs/regression.md's CI recipe installs cbkit from where it is (no index has it):
    its path form, pointed at this checkout, resolves to this cbkit (pip's dry run)."""
    doc = (ROOT / "docs" / "regression.md").read_text(encoding="utf-8")
    recipe = doc.split("## A worked CI recipe", 1)[1].split("```bash", 1)[1].split("```", 1)[0]
    installs = [line for line in recipe.splitlines() if "pip install" in line]
    assert installs and not any(re.search(r"pip install (-\S+ )*cbkit\b(?![\[@])", line) for line in installs)
    path_form = [line for line in installs if "../cbkit" in line]
    assert path_form and any("git+" in line for line in installs)
    words = shlex.split(path_form[0].split("#")[0])
    requirement = next(w for w in words if "../cbkit" in w).replace("../cbkit", str(ROOT))
    report = tmp_path / "report.json"
    pip = [sys.executable, "-m", "pip", "install", "--dry-run", "--no-deps", "--quiet", "--report", str(report), requirement]
    proc = subprocess.run(pip, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    (item,) = json.loads(report.read_text())["install"]
    assert item["metadata"]["name"] == "cbkit" and item["metadata"]["version"] == cbkit.__version__.split("+")[0]


# -- check sees names, couplings and the folder it runs from (issue 31 items 4, 5, 12; issue 32) --

def _tree_urdf(names=None, multiplier=2.0, mass_l2=1.0) -> str:
    """A small tree: j1 (revolute) -> l1; j2 (revolute) -> l2 and a fixed l2_tool on it;
    j3 mimics j1 (``multiplier``, offset 0.1) -> l3."""
    n = {"j1": "j1", "j2": "j2", "j3": "j3", "l1": "l1", "l2": "l2", **(names or {})}

    def link(name, mass):
        return (f'<link name="{name}"><inertial><origin xyz="0.05 0.01 0.1"/><mass value="{mass}"/>'
                f'<inertia ixx="0.02" iyy="0.03" izz="0.04" ixy="0.001" iyz="0" ixz="0"/></inertial></link>')

    def joint(name, parent, child, xyz, axis="0 0 1", extra=""):
        return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
                f'<origin xyz="{xyz}"/><axis xyz="{axis}"/><limit lower="-2" upper="2" effort="1" velocity="1"/>'
                f'{extra}</joint>')

    return (f'<robot name="tree"><link name="base"/>{link(n["l1"], 2.0)}{link(n["l2"], mass_l2)}{link("l2_tool", 0.5)}'
            f'{link("l3", 0.7)}'
            + joint(n["j1"], "base", n["l1"], "0 0 0.2")
            + joint(n["j2"], n["l1"], n["l2"], "0.3 0 0", "0 1 0")
            + f'<joint name="tool" type="fixed"><parent link="{n["l2"]}"/><child link="l2_tool"/>'
              '<origin xyz="0.2 0 0"/></joint>'
            + joint(n["j3"], n["l1"], "l3", "0 0.3 0", "1 0 0",
                    f'<mimic joint="{n["j1"]}" multiplier="{multiplier}" offset="0.1"/>')
            + "</robot>")


@pytest.fixture
def tree_baseline(tmp_path):
    model = tmp_path / "tree.urdf"
    model.write_text(_tree_urdf())
    baseline = tmp_path / "tree.json"
    result = cli(["baseline", model, "-o", baseline, "--states", "4"])
    assert result.returncode == 0, result.stderr
    assert cli(["check", baseline]).returncode == 0
    return model, baseline


@pytest.mark.parametrize("names, said", [
    ({"j2": "j2_new"}, ["joint j2 is now j2_new"]),
    ({"l2": "l2_new"}, ["link l2 is now l2_new"]),
    ({"j1": "j1_new"}, ["joint j1 is now j1_new", "joint j3 follows j1_new x 2"]),  # the mimic's leader follows
])
def test_check_reports_a_rename_as_a_rename(tree_baseline, tmp_path, names, said):
    """Names move no number: the check fails on them all the same, each said as a rename."""
    _, baseline = tree_baseline
    renamed = tmp_path / "renamed.urdf"
    renamed.write_text(_tree_urdf(names))
    result = cli(["check", baseline, renamed])
    assert result.returncode == 1, result.stdout
    assert "quantities moved" not in result.stdout  # no number moved: the names are the finding
    assert "the model differs from the one the baseline was written from (content hash)" in result.stdout
    for text in said[:1]:
        assert f"- {text}" in result.stdout
    if len(said) > 1:  # the leader is renamed, not the coupling changed
        assert "follows" not in result.stdout


def test_check_reports_a_changed_mimic_multiplier(tree_baseline, tmp_path):
    _, baseline = tree_baseline
    changed = tmp_path / "mult3.urdf"
    changed.write_text(_tree_urdf(multiplier=3.0))
    result = cli(["check", baseline, changed])
    assert result.returncode == 1
    assert "the model is the one" not in result.stdout
    assert "- joint j3 follows j1 x 3 + 0.1 (was j1 x 2 + 0.1)" in result.stdout
    # and the numbers of the follower moved: the frames of l3's joint
    assert "quantities moved" in result.stdout and "| frames |" in result.stdout


def _edit(baseline, edit):
    data = json.loads(baseline.read_text())
    edit(data)
    baseline.write_text(json.dumps(data))


@pytest.mark.parametrize("edit, status, said", [
    (lambda d: d["variables"].reverse(), 1, "the variables are in another order: the baseline's j2, j1; the model's j1, j2"),
    (lambda d: d["variables"].__setitem__(0, "j9"), 1, "- variable j9 is now j1"),
    (lambda d: d.__setitem__("variables", 2), 2, "'variables' must be a list of names, got 2"),
    (lambda d: d["joints"].__setitem__(3, "jx"), 1, "- joint jx is now j2"),
    (lambda d: d["structure"][5]["mimic"].__setitem__("multiplier", 2.5), 1, "- joint j3 follows j1 x 2 + 0.1 "
                                                                               "(was j1 x 2.5 + 0.1)"),
    (lambda d: d["structure"][3].__setitem__("parent", "l9"), 1, "- joint j2 now hangs from j2.origin (was l9)"),
    (lambda d: d["structure"][0].__setitem__("mimic", "j2"), 2, "'structure[0].mimic' must be a table"),
    (lambda d: d["links"][1].__setitem__("name", "lx"), 1, "- link lx is now l1"),
    (lambda d: d["structure"][1].__setitem__("link", "ly"), 1, "- link ly is now l1"),
])
def test_check_refuses_or_reports_a_baseline_with_tampered_names(tree_baseline, edit, status, said):
    """The stored names are compared: edited, they are never 'unchanged'; the model hash
    covers them, so an edit of the file alone is said to be one."""
    model, baseline = tree_baseline
    _edit(baseline, edit)
    result = cli(["check", baseline, model])
    assert result.returncode == status, (result.stdout, result.stderr)
    assert said in (result.stdout if status == 1 else result.stderr)
    if status == 1:
        assert "the baseline file was edited after it was written" in result.stdout
        assert "unchanged" not in result.stdout


def test_the_model_hash_covers_names_couplings_and_the_floating_root(tmp_path):
    base = from_urdf(_tree_urdf())
    hashes = {model_hash(base)}
    variants = [from_urdf(_tree_urdf({"j2": "j2b"})), from_urdf(_tree_urdf({"l2": "l2b"})),
                from_urdf(_tree_urdf(multiplier=2.0 + 1e-6)), from_urdf(_tree_urdf(), floating=True),
                from_urdf(_tree_urdf(mass_l2=1.0 + 1e-6))]
    joints = list(base.joints)
    joints[-1] = replace(joints[-1], mimic=replace(joints[-1].mimic, offset=0.1 + 1e-6))
    variants.append(replace(base, joints=tuple(joints)))
    for robot in variants:
        hashes.add(model_hash(robot))
    assert len(hashes) == len(variants) + 1  # each fact changes the hash


def _noisy(robot: cbkit.Robot, rng) -> cbkit.Robot:
    """The robot with every exact zero of its lengths, angles and centres of mass made a
    computation's noise (+-1e-20 .. 1e-17) and every other number moved by an ulp."""
    def jiggle(v):
        return float(rng.choice([-1, 1]) * rng.uniform(1e-20, 1e-17)) if v == 0.0 else float(
            np.nextafter(v, np.inf if rng.random() < 0.5 else -np.inf))

    joints = [replace(j, theta=jiggle(j.theta), h=jiggle(j.h) if j.type is not cbkit.JointType.S else j.h,
                      r=jiggle(j.r) if j.type is not cbkit.JointType.S else j.r, alpha=jiggle(j.alpha),
                      beta=jiggle(j.beta)) for j in robot.joints]
    com = com_in_body(robot)
    links = [replace(l, mu=None, com=tuple(jiggle(float(c)) for c in com[i]),
                     inertia=tuple(jiggle(v) for v in l.inertia)) for i, l in enumerate(robot.links)]
    return replace(robot, joints=tuple(joints), links=tuple(links))


@pytest.mark.parametrize("name", ["ibm_7576_scara", "cincinnati_t3", "unimate_2000", "bendix_aa_cnc", "space_shuttle_rms"])
def test_the_model_hash_does_not_see_a_computation_s_noise(name):
    """Issue 31 item 5: the SCARA's link-1 centre of mass is y = 4.84e-20 from OpenBLAS's
    SkylakeX kernel and 0.0 from its Haswell one; the hash rounded it to 10 significant
    digits and so depended on the CPU. Noise at zero and an ulp elsewhere hash alike."""
    robot = cbkit.load_robot(name)
    rng = np.random.default_rng(7)
    assert model_hash(_noisy(robot, rng)) == model_hash(robot)
    heavier = replace(robot, links=(replace(robot.links[0], mass=robot.links[0].mass * (1 + 1e-8)),) + robot.links[1:])
    assert model_hash(heavier) != model_hash(robot)  # a change of the physics still shows at 1e-8


def test_the_bundled_baselines_hash_alike_under_every_openblas_kernel():
    """The fresh-clone failure itself: each OpenBLAS kernel (the env variable picks it; a
    build without DYNAMIC_ARCH ignores it and computes as the default) gives the stored
    hash of every bundled robot."""
    code = ("import json, cbkit; from cbkit.validation.regression import model_hash; "
            "from cbkit.validation.baselines import default_baseline_dir as d; "
            "print(json.dumps({n: [model_hash(cbkit.load_robot(n)), json.loads((d() / (n + '.json')).read_text())"
            "['model']['sha256']] for n in cbkit.bundled_robots()}))")
    for core in ("Prescott", "Haswell", "SkylakeX", "Zen"):
        env = {**os.environ, "OPENBLAS_CORETYPE": core}
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
        assert proc.returncode == 0, proc.stderr
        pairs = json.loads(proc.stdout.strip().splitlines()[-1])
        assert len(pairs) == 5 and all(now == stored for now, stored in pairs.values()), (core, pairs)


def test_check_from_another_folder_finds_the_model_beside_the_baseline(tmp_path, monkeypatch):
    """Issue 32: `cbkit check /abs/path/b.json` from elsewhere said only `solo12.urdf:
    cannot read`. The stored model is relative to the baseline; a missing one names the
    paths tried."""
    project = tmp_path / "project"
    (project / "baselines").mkdir(parents=True)
    (project / "tree.urdf").write_text(_tree_urdf())
    monkeypatch.chdir(project)
    assert cli(["baseline", "tree.urdf", "-o", "baselines/tree.json", "--states", "3"]).returncode == 0
    assert json.loads((project / "baselines" / "tree.json").read_text())["model"]["spec"] == "../tree.urdf"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    result = cli(["check", project / "baselines" / "tree.json"])
    assert result.returncode == 0, result.stderr
    (project / "tree.urdf").rename(project / "moved.urdf")
    result = cli(["check", project / "baselines" / "tree.json"])
    assert result.returncode == 2
    line = result.stderr.strip().splitlines()[-1]  # one line (a cold cache's compile notice may come before it)
    assert line.startswith(f"cbkit: error: {project / 'baselines' / 'tree.json'}: names the model '../tree.urdf', which is "
                           f"neither {project / 'baselines' / '../tree.urdf'} (relative to the baseline) nor "
                           f"{elsewhere / '../tree.urdf'} (relative to the working folder); give MODEL")


def test_a_baseline_that_is_a_fifo_is_refused_at_once(tmp_path, monkeypatch):
    """Issue 31 item 12: `cbkit check fifo.json` and the plugin hung on a FIFO (read_text
    waits for a writer); the one regular-file reader refuses it, naming it."""
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    proc = subprocess.run([str(Path(sys.executable).parent / "cbkit"), "check", str(fifo), "cincinnati_t3"], capture_output=True,
                          text=True, timeout=120)  # a guard against the hang, not a timing
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"cbkit: error: {fifo}: a pipe (FIFO), not a regular file; cbkit reads a baseline from a " \
                                  "regular file only"
    with pytest.raises(AssertionError, match="a pipe \\(FIFO\\), not a regular file"):
        assert_dynamics_unchanged("cincinnati_t3", fifo)
    big = tmp_path / "big.json"
    with open(big, "wb") as f:
        f.truncate(300 * 2**20)  # sparse: nothing is read
    with pytest.raises(BaselineError, match="a baseline is at most"):
        read_baseline_file(big)


def test_check_of_a_fused_link_names_the_urdf_links_and_the_change(tree_baseline, tmp_path):
    """Issue 32: a C-B link sums the URDF links fixed to it; the note says which, and the
    change the user made (+0.25 kg), not only the total."""
    _, baseline = tree_baseline
    heavier = tmp_path / "heavier.urdf"
    heavier.write_text(_tree_urdf(mass_l2=1.25))
    result = cli(["check", baseline, heavier])
    assert result.returncode == 1
    (note,) = [line for line in result.stdout.splitlines() if line.startswith("note: link ")]
    assert note.startswith("note: link l2 (the C-B link summing URDF links l2, l2_tool: the numbers are their total): "
                           "mass 1.5 -> 1.75 (+0.25 kg)")


def _record(robot, states=2):
    return json.loads(baseline_text(baseline_record(robot, states, seed=3)))  # as the file holds it


@pytest.mark.parametrize("key", ["mass", "com", "inertia"])
@pytest.mark.parametrize("bad", ["missing", "text", "short", "nan", "nested"])
def test_the_reader_checks_every_key_of_every_link_s_mass_properties(tmp_path, key, bad):
    """A corrupt link record is refused, naming the link's entry and key: no key of the
    mass properties is skipped (a corrupt ``com`` read without error would let the
    check's notes compare against nothing)."""
    robot = cbkit.load_robot("cincinnati_t3")
    for k in range(robot.n):
        data = _record(robot)
        link = data["links"][k]
        if bad == "missing":
            del link[key]
        else:
            link[key] = {"text": "0.1", "short": [0.1] if key != "mass" else [], "nan": float("nan"),
                         "nested": [[0.1, 0.2, 0.3]]}[bad]
        path = tmp_path / f"{key}{k}.json"
        path.write_text(json.dumps(data))
        with pytest.raises(BaselineError, match=re.escape(f"'links[{k}].{key}'")) as err:
            read_baseline_file(path)
        assert "corrupt baseline" in str(err.value)


def test_the_check_names_the_culprit_not_its_neighbour(tmp_path):
    """Each link's mass changed in turn is named as that link (and no other); a stored
    entry of tau, the forces and the frames tampered at joint k is located at joint k."""
    robot = cbkit.load_robot("cincinnati_t3")
    path = tmp_path / "t3.json"
    write_baseline_file(path, baseline_record(robot, 3, seed=1))
    for k in range(robot.n):
        links = list(robot.links)
        links[k] = replace(links[k], mass=links[k].mass * 1.5 + 1.0)
        report = check_baseline_file(path, replace(robot, links=tuple(links)))
        named = [n for n in report.notes if n.startswith("link ")]
        assert named and all(n.startswith(f"link {robot.link_names[k]}: mass") for n in named), (k, named)
    joints, links, variables = robot.joint_names, robot.link_names, robot.variable_names
    for k in range(robot.n):
        for quantity, index, where in (
                ("tau", (1, k), f"{variables[k]} (joint {joints[k]})"),
                ("forces", (2, k, 1), f"joint {joints[k]} (link {links[k]}), y"),
                ("moments", (0, k, 2), f"joint {joints[k]} (link {links[k]}), z"),
                ("frames", (1, k + 1, 0, 3), f"C-B frame {k + 2} (" + ("tip" if k + 1 == robot.n else f"joint {joints[k + 1]}")
                 + "), origin")):
            data = json.loads(path.read_text())
            entry = data["results"][quantity]
            for i in index[:-1]:
                entry = entry[i]
            entry[index[-1]] += 0.5
            tampered = tmp_path / f"{quantity}{k}.json"
            tampered.write_text(json.dumps(data))
            (moved,) = check_baseline_file(tampered, robot).moved
            assert (moved.quantity, moved.where, moved.state) == (quantity, where, index[0])


def test_a_name_with_a_bar_keeps_the_moved_table_one_row_a_quantity(tmp_path):
    robot = cbkit.load_robot("cincinnati_t3")
    named = replace(robot, links=tuple(replace(l, name=f"l|{i}") for i, l in enumerate(robot.links)))
    path = tmp_path / "bar.json"
    write_baseline_file(path, baseline_record(named, 2, seed=1))
    heavier = replace(named, payload=named.payload + 1.0)
    table = moved_table(check_baseline_file(path, heavier))
    rows = table.splitlines()
    assert len(rows) > 2 and "l\\|" in table
    assert all(len(re.findall(r"(?<!\\)\|", row)) == 7 for row in rows), table  # 6 columns: 7 unescaped bars


def test_a_baseline_of_an_older_cbkit_is_compared_by_its_stored_names(tree_baseline, tmp_path):
    """A baseline written before the hash covered names (no ``model.hash``, no
    ``structure``, another sha256) still holds for its model, with a note; its stored
    joint and variable names are compared all the same."""
    model, baseline = tree_baseline

    def old_format(d):
        del d["structure"], d["model"]["hash"]
        d["model"]["sha256"] = "fddffadf" + "0" * 56

    _edit(baseline, old_format)
    result = cli(["check", baseline, model])
    assert result.returncode == 0, result.stdout
    assert "whose model hash (version 1) covered no names: its names and mass properties are compared" in result.stdout
    renamed = tmp_path / "renamed.urdf"
    renamed.write_text(_tree_urdf({"j2": "j2_new"}))
    result = cli(["check", baseline, renamed])
    assert result.returncode == 1 and "- joint j2 is now j2_new" in result.stdout


def _scaled(robot: cbkit.Robot, s: float, heavier: int | None = None, longer: int | None = None) -> cbkit.Robot:
    """The robot scaled by ``s`` in length (masses by s^3, inertias by s^5: the same
    density), link ``heavier`` of twice its mass, joint ``longer``'s h 1e-6 longer
    (relative)."""
    import dataclasses

    from cbkit.model import JointType

    joints = []
    for i, j in enumerate(robot.joints):
        kw = dict(h=j.h * s * (1 + 1e-6 if i == longer else 1), r=j.r * s, a=j.a * s)
        if j.type is JointType.P and j.limits is not None:
            kw["limits"] = tuple(v * s for v in j.limits)
        joints.append(dataclasses.replace(j, **kw))
    links = [dataclasses.replace(l, mass=l.mass * s**3 * (2 if i == heavier else 1), inertia=tuple(v * s**5 for v in l.inertia),
                                 com=None if l.com is None else tuple(c * s for c in l.com))
             for i, l in enumerate(robot.links)]
    return dataclasses.replace(robot, joints=tuple(joints), links=tuple(links), payload=robot.payload * s**3)


@pytest.mark.parametrize("s", [1.0, 1e-4, 1e-6])
def test_diff_of_a_scaled_t3_sees_a_doubled_mass(tmp_path, s):
    """The issue's reproducer: a T3 scaled by 1e-4 or 1e-6 with link 3's mass doubled
    said "identical", exit 0 (thresholds absolute: 1e-9 kg, 1e-9 m). Now judged against
    the robot's own magnitudes: one parameter differs (link 3's mass), exit 1; tau
    moves by far more than the tolerance relative to the robot's floor."""
    from cbkit.robotfile import write_robot
    from cbkit.validation.diff import diff_robots

    t3 = cbkit.load_robot("cincinnati_t3")
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    write_robot(_scaled(t3, s), a)
    write_robot(_scaled(t3, s, heavier=2), b)
    r = cli(["diff", a, b, "--states", "20"])
    assert r.returncode == 1 and "1 parameter(s) differ" in r.stdout.splitlines()[0], r.stdout[:300]
    row3 = next(line for line in r.stdout.splitlines() if line.startswith("| 3 |"))
    assert f"**{6.8 * s**3:.6g} -> {13.6 * s**3:.6g}**" in row3
    same = cli(["diff", a, a, "--states", "20"])
    assert same.returncode == 0 and "identical" in same.stdout.splitlines()[0]
    d = diff_robots(_scaled(t3, s), _scaled(t3, s, heavier=2), states=20)
    assert d.tau_relative > 1e-3 and d.ee_relative == 0.0  # a mass moves tau, not the end effector


@pytest.mark.parametrize("s", [1e-4, 1e-6])
def test_diff_sees_a_relative_length_change_of_a_small_robot(s):
    """h of joint 1 longer by 1e-6 of itself: 1.5e-10 m at s = 1e-4, below the old
    absolute 1e-9 m, yet 1e-6 of the robot's own length."""
    from cbkit.validation.diff import diff_robots

    t3 = cbkit.load_robot("cincinnati_t3")
    d = diff_robots(_scaled(t3, s), _scaled(t3, s, longer=0), states=10)
    assert not d.identical and d.changed == 2  # h, and link 1's centre of mass (mu h) with it
    assert d.rows[0][6][1] and not d.rows[1][6][1]  # the h cell of joint 1 is the one marked
    assert d.ee_relative > 1e-8


def test_a_diff_that_moves_tau_is_not_identical_even_without_a_changed_cell():
    from cbkit.validation.diff import RobotDiff

    base = dict(header=(), rows=(), changed=0, ee_change=0.0, tau_change=np.zeros(1), variables=("x",), states=1,
                note="", ee_relative=0.0)
    assert RobotDiff(**base, tau_relative=0.0).identical
    assert not RobotDiff(**base, tau_relative=1e-6).identical
    assert not RobotDiff(**base, tau_relative=float("nan")).identical


@pytest.mark.parametrize("argv, option", [(["--states", "0"], "--states"), (["--states", "-3"], "--states"),
                                          (["--seed", "-1"], "--seed")])
def test_diff_refuses_a_bad_number_in_one_line(argv, option):
    refused_in_one_line(cli(["diff", "cincinnati_t3", "cincinnati_t3"] + argv), option)


def test_check_of_a_floating_quadruped_names_the_link_whose_mass_changed(tmp_path):
    """A baseline of Solo12 floating: an unchanged copy passes (the baseline's floating
    choice reused without options), a 1 % mass change on FR_LOWER_LEG exits 1 naming the
    link and its old and new mass."""
    import re

    original = example_robot_urdf(FLOATING["solo12"]).read_text()
    urdf = tmp_path / "solo.urdf"
    urdf.write_text(original)
    baseline = tmp_path / "solo.json"
    assert cli(["baseline", urdf, "--floating", "-o", baseline, "--states", "5"]).returncode == 0
    same = cli(["check", baseline])
    assert same.returncode == 0 and "unchanged" in same.stdout
    link = re.search(r'<link name="FR_LOWER_LEG">.*?<mass value="([^"]+)"', original, re.S)
    mass = float(link.group(1))
    changed = original[:link.start(1)] + repr(mass * 1.01) + original[link.end(1):]
    urdf.write_text(changed)
    moved = cli(["check", baseline])
    assert moved.returncode == 1
    line = next(l for l in moved.stdout.splitlines() if l.startswith("note: link "))
    assert line.startswith("note: link FR_LOWER_LEG") and ": mass " in line  # (a fused C-B link says which URDF links)
    old, new = (float(v) for v in re.search(r"mass ([0-9.e-]+) -> ([0-9.e-]+)", line).groups())
    assert abs(new / old - 1.0 - 0.01 * mass / old) < 1e-6  # the link's C-B body: FR_LOWER_LEG and its fixed foot
