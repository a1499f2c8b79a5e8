"""``cbkit table`` and :func:`cbkit.tables.parameter_table` against the robot files
themselves (read here with tomllib, not through cbkit's loader)."""

from __future__ import annotations

import re
import tomllib
from dataclasses import replace
from importlib import resources

import pytest

import cbkit
from cbkit.cli import main
from cbkit.tables import parameter_table
from tests.helpers import BUNDLED


def _limits(cell: str) -> str:
    """A limits cell without its footnote mark."""
    return re.sub(r" \[\d+\]$", "", cell)


def _rows(text: str) -> list[list[str]]:
    lines = [l for l in text.splitlines() if l.startswith("| ") and not l.startswith("| #")]
    return [[c.strip() for c in l.strip("|").split("|")] for l in lines]


@pytest.mark.parametrize("name", BUNDLED)
def test_table_shows_the_file_numbers(name, capsys):
    assert main(["table", name]) == 0
    out = capsys.readouterr().out
    assert out == parameter_table(cbkit.load_robot(name)) + "\n"
    data = tomllib.loads(resources.files("cbkit.robots").joinpath(f"{name}.toml").read_text())
    rows = _rows(out)
    assert len(rows) == len(data["joints"])
    for row, joint in zip(rows, data["joints"]):
        _, jtype, _, theta, h, r, alpha, beta, limits, mass = row
        assert jtype == joint["type"]
        assert float(theta.rstrip("*")) == pytest.approx(joint.get("theta", 0.0), abs=1e-9)
        assert theta.endswith("*") == (joint["type"] in "RS")  # the variable at its reference value
        if joint["type"] == "S":
            assert h == f"a = {joint['a']:.6g}"
        else:
            assert float(h.rstrip("*")) == pytest.approx(joint.get("h", 0.0), abs=1e-9)
        assert float(r) == pytest.approx(joint.get("r", 0.0), abs=1e-9)
        assert float(alpha) == pytest.approx(joint.get("alpha", 0.0), abs=1e-9)
        assert float(beta) == pytest.approx(joint.get("beta", 0.0), abs=1e-9)
        limits = _limits(limits)
        low, high = (float(v) for v in limits.split()[0:3:2])
        assert (low, high) == pytest.approx(tuple(joint["limits"]), abs=1e-9)
        assert limits.endswith(" m" if joint["type"] == "P" else " deg")
        assert float(mass) == pytest.approx(joint.get("mass", 0.0), abs=1e-9)


def test_table_of_a_fixed_link_and_tiny_values():
    robot = cbkit.Robot("t", (cbkit.Joint(cbkit.JointType.R, r=1e-14), cbkit.Joint(cbkit.JointType.F, h=0.5)),
                        (cbkit.Link(mass=2.0), cbkit.Link()))
    rows = _rows(parameter_table(robot))
    assert rows[0][5] == "0"  # a rounding-sized length prints as 0
    assert rows[1][8] == "fixed" and rows[1][4] == "0.5"


def test_table_of_a_missing_robot_is_one_line(capsys, tmp_path):
    assert main(["table", str(tmp_path / "nope.toml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cbkit: ") and len(err.strip().splitlines()) == 1


def test_the_rms_limits_swapped_from_table_a5a_are_marked(capsys):
    """Table A.5a prints -2/145 deg on row 1 and -180/180 on row 2; cbkit stores them the
    other way round (table 2.6 and the figures): the table marks both cells and says why
    in a footnote; no other robot is marked."""
    printed_a5a = {1: "-2 / 145 deg", 2: "-180 / 180 deg"}  # the thesis' table A.5a, rows 1 and 2
    assert main(["table", "space_shuttle_rms"]) == 0
    out = capsys.readouterr().out
    rows = _rows(out)
    assert [r[8] for r in rows[:3]] == [printed_a5a[2] + " [1]", printed_a5a[1] + " [1]", "-160 / 2 deg"]
    (note,) = [l for l in out.splitlines() if l.startswith("[1] ")]
    assert "joints 1 and 2 swapped from table A.5a" in note and "2.6" in note
    for name in BUNDLED:
        if name != "space_shuttle_rms":
            assert "[1]" not in parameter_table(cbkit.load_robot(name))
    # a copy whose limits no longer are the stored ones is not marked
    rms = cbkit.load_robot("space_shuttle_rms")
    joints = (replace(rms.joints[0], limits=(-3.0, 3.0)),) + rms.joints[1:]
    assert "[1]" not in parameter_table(replace(rms, joints=joints))
