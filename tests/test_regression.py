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
from cbkit.validation.regression import baseline_record, model_hash, read_baseline_file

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
    assert d.renamed == 0  # the export keeps the URDF joint names (the variable names of an import)
    assert d.ee_change < 1e-12 and d.tau_change.max() < 1e-9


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
