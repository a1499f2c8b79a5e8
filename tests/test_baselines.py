"""Regression baselines: the stored ones hold, a perturbed one is caught."""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pytest

import cbkit
from cbkit.cli import main
from cbkit.validation.baselines import check_baseline, default_baseline_dir
from cbkit.validation.regression import QUANTITIES
from tests.helpers import BUNDLED, t3_text


@pytest.mark.parametrize("name", BUNDLED)
def test_stored_baseline_holds(name):
    results = check_baseline(name, cbkit.load_robot(name))
    assert [r.check for r in results] == [f"baseline: {q}" for q in QUANTITIES]
    assert all(r.passed for r in results), [(r.check, r.max_rel) for r in results if not r.passed]


def test_perturbed_baseline_is_caught(tmp_path, capsys):
    shutil.copy(default_baseline_dir() / "cincinnati_t3.json", tmp_path / "cincinnati_t3.json")
    data = json.loads((tmp_path / "cincinnati_t3.json").read_text())
    data["results"]["tau"][10][2] *= 1.0 + 1e-6
    (tmp_path / "cincinnati_t3.json").write_text(json.dumps(data))
    status = main(["validate", "cincinnati_t3", "--states", "10", "--check-baseline", "--baseline-dir", str(tmp_path),
                   "--report", str(tmp_path / "r"), "--no-progress"])
    assert status == 1
    out = capsys.readouterr().out
    assert "FAILED: Cincinnati Milacron T3 / baseline: tau / sweep (baseline cincinnati_t3.json)" in out
    assert "worst state #10" in out
    assert "baseline: forces" not in [line.split(" / ")[1] for line in out.splitlines() if line.startswith("FAILED")]


def test_missing_baseline_fails(tmp_path):
    results = check_baseline("cincinnati_t3", cbkit.load_robot("cincinnati_t3"), tmp_path)
    assert len(results) == 1 and not results[0].passed and results[0].check == "baseline: no such baseline"


def test_truncated_baseline_is_reported_as_corrupt(tmp_path):
    text = (default_baseline_dir() / "cincinnati_t3.json").read_text()
    (tmp_path / "cincinnati_t3.json").write_text(text[: len(text) // 2])
    results = check_baseline("cincinnati_t3", cbkit.load_robot("cincinnati_t3"), tmp_path)
    assert len(results) == 1 and not results[0].passed and results[0].check.startswith("baseline: corrupt baseline")


def test_update_never_writes_into_the_package(tmp_path, monkeypatch, capsys):
    before = {p.name: p.stat().st_mtime_ns for p in default_baseline_dir().iterdir()}
    monkeypatch.chdir(tmp_path)
    assert main(["validate", "ibm_7576_scara", "--states", "3", "--update-baseline", "--report", "r", "--no-progress"]) == 0
    assert (tmp_path / "cbkit-baselines" / "ibm_7576_scara.json").is_file()
    assert {p.name: p.stat().st_mtime_ns for p in default_baseline_dir().iterdir()} == before
    assert main(["validate", "ibm_7576_scara", "--check-baseline", "--update-baseline", "--no-progress"]) == 2
    assert "choose one" in capsys.readouterr().err


def test_update_baseline_writes_and_then_holds(tmp_path, capsys):
    assert main(["validate", "ibm_7576_scara", "--states", "5", "--update-baseline", "--baseline-dir", str(tmp_path),
                 "--report", str(tmp_path / "r"), "--no-progress"]) == 0
    data = json.loads((tmp_path / "ibm_7576_scara.json").read_text())
    assert data["cbkit"] == cbkit.__version__ and data["states"]["kind"] == "sweep" and data["format"] == "cbkit-baseline/1"
    assert all(r.passed for r in check_baseline("ibm_7576_scara", cbkit.load_robot("ibm_7576_scara"), tmp_path))


def test_a_renamed_variable_of_a_bundled_robot_fails_its_baseline(tmp_path):
    """No stored number moves when a variable is renamed; the names are compared all the same."""
    robot = cbkit.load_robot("ibm_7576_scara")
    shutil.copy(default_baseline_dir() / "ibm_7576_scara.json", tmp_path / "ibm_7576_scara.json")
    data = json.loads((tmp_path / "ibm_7576_scara.json").read_text())
    data["variables"][1] = "shoulder"
    data["structure"][2]["limits"][0][1] = 0.3
    (tmp_path / "ibm_7576_scara.json").write_text(json.dumps(data))
    results = check_baseline("ibm_7576_scara", robot, tmp_path)
    failed = [r.check for r in results if not r.passed]
    assert failed == ["baseline: the model is not the baseline's: joint joint3: limits [[0.0, 0.3]] -> [[0.0, 0.25]]; "
                      "variable shoulder is now theta2"], failed
    assert all(r.passed for r in results if r.check.startswith("baseline: ") and r.check[10:] in QUANTITIES)


def test_check_baseline_file_names_what_moved(tmp_path):
    from cbkit.validation.regression import baseline_record, check_baseline_file, write_baseline_file

    robot = cbkit.load_robot("ibm_7576_scara")
    path = write_baseline_file(tmp_path / "scara.json", baseline_record(robot, states=3, seed=1))
    same = check_baseline_file(path, robot)
    assert not same.moved and same.same_model and max(same.errors.values()) < 1e-12
    assert same.path == str(path)
    heavier = dataclasses.replace(robot, links=robot.links[:3] + (dataclasses.replace(robot.links[3], mass=3.0),))
    moved = check_baseline_file(path, heavier)
    assert not moved.same_model and any("differs" in n for n in moved.notes)
    names = {m.quantity for m in moved.moved}
    assert "tau" in names and not any(n.startswith(("frames", "positions")) for n in names)  # kinematics unchanged
    tau = next(m for m in moved.moved if m.quantity == "tau")
    assert tau.error > 1e-3 and tau.old != tau.new and np.isfinite([tau.old, tau.new]).all()


def test_two_robot_files_of_one_name_keep_their_own_baselines_and_figures(tmp_path, capsys):
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
    text = t3_text()
    (tmp_path / "a" / "arm.toml").write_text(text)
    (tmp_path / "b" / "arm.toml").write_text(text.replace("payload = 25.0", "payload = 5.0"))
    files = [str(tmp_path / f / "arm.toml") for f in ("a", "b")]
    base = tmp_path / "baselines"
    assert main(["validate", *files, "--update-baseline", "--baseline-dir", str(base), "--states", "2",
                 "--engines", "pinocchio", "--no-progress", "--report", str(tmp_path / "r")]) == 0
    assert len(list(base.glob("arm-*.json"))) == 2
    assert (tmp_path / "r" / "tau_sweep_arm.png").is_file() and (tmp_path / "r" / "tau_sweep_arm-2.png").is_file()
    assert main(["validate", *files, "--check-baseline", "--baseline-dir", str(base), "--states", "2",
                 "--engines", "pinocchio", "--no-progress", "--report", str(tmp_path / "r")]) == 0
