"""Small frictions of a first hour with cbkit (issue 24): what a user types that used to
surprise, each with its behaviour now."""

from __future__ import annotations

import numpy as np
import pytest

import cbkit


def test_gravity_as_a_vector_is_refused_with_the_reason():
    robot = cbkit.load_robot("cincinnati_t3")
    for call in (lambda: cbkit.gravity_torques(robot, robot.home, gravity=[0, 0, -9.81]),
                 lambda: cbkit.rnea(robot, robot.home, np.zeros(6), np.zeros(6), gravity=np.array([0.0, 9.81, 0.0]))):
        with pytest.raises(cbkit.InputError, match=r"gravity must be one number, a magnitude along -Z .* got \(3,\)"):
            call()
    # a number still works, and 0 is 0
    assert np.abs(cbkit.gravity_torques(robot, robot.home, gravity=0.0)).max() == 0.0


def test_reprs_are_one_readable_line():
    robot = cbkit.load_robot("cincinnati_t3")
    text = repr(robot)
    assert "\n" not in text and len(text) < 120 and "chain of 6 joints (RRRRRR)" in text and "dof 6" in text
    target = cbkit.forward_kinematics(robot, robot.home).frames[-1]
    ik = cbkit.inverse_kinematics(robot, np.stack([target, target]))
    line = repr(ik)
    assert "\n" not in line and line.startswith("IKResult(2/2 converged, largest residual ")
    worst = float(line.split("largest residual ")[1].split(" ")[0])
    assert worst == pytest.approx(float(ik.residual.max()), rel=1e-3, abs=1e-300)


def test_a_joint_given_lists_is_hashable_and_equal_to_tuples():
    a = cbkit.Joint(cbkit.JointType.R, limits=[-1.0, 1.0])
    b = cbkit.Joint(cbkit.JointType.R, limits=(-1.0, 1.0))
    assert a == b and hash(a) == hash(b) and isinstance(a.limits, tuple)
    link = cbkit.Link(mass=1.0, inertia=[1, 1, 1, 0, 0, 0])
    assert hash(link) == hash(cbkit.Link(mass=1.0, inertia=(1, 1, 1, 0, 0, 0)))


def test_the_package_declares_its_types():
    from importlib import resources

    assert resources.files("cbkit").joinpath("py.typed").is_file()


def test_the_docs_have_an_index_of_every_page_linked_from_the_readme():
    """docs/index.md lists every page of docs/ once, on one line each with what it holds,
    every link resolves, and the README links the index."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    index = (root / "docs" / "index.md").read_text(encoding="utf-8")
    rows = [line for line in index.splitlines() if line.startswith("| [")]
    linked = [re.match(r"\| \[([\w.-]+)\]\(([\w.-]+)\) \| (.+) \|$", row) for row in rows]
    assert all(linked), rows
    assert all(m.group(1) == m.group(2) and len(m.group(3)) > 20 for m in linked)
    pages = sorted(p.name for p in (root / "docs").glob("*.md") if p.name != "index.md")
    assert sorted(m.group(2) for m in linked) == pages  # each page once, none missing, none extra
    assert "(docs/index.md)" in (root / "README.md").read_text(encoding="utf-8")
