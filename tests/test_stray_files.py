"""No command leaves a file it did not name (issue 24): each runs in an empty folder, and
afterwards the folder holds exactly the outputs the command was asked for (MuJoCo, for
one, writes MUJOCO_LOG.TXT into the working folder when it warns, unless told not to)."""

from __future__ import annotations

from pathlib import Path

import pytest

from cbkit.converters.example_robots import example_robot_urdf

from tests.helpers import cli

UR5 = str(example_robot_urdf("ur_description/urdf/ur5_robot.urdf"))
ROMEO = str(example_robot_urdf("romeo_description/urdf/romeo_small.urdf"))  # MuJoCo repairs and warns about it
#: an MJCF model MuJoCo's compiler warns about as cbkit reads it (settotalmass is deprecated)
CHEETAH = str(Path(__import__("gymnasium").__file__).parent / "envs" / "mujoco" / "assets" / "half_cheetah.xml")

COMMANDS = {
    "fk": (["fk", "cincinnati_t3"], set()),
    "fk-mjcf": (["fk", CHEETAH], set()),
    "dynamics": (["dynamics", UR5, "--json"], set()),
    "table": (["table", UR5], set()),
    "draw": (["draw", UR5, "-o", "ur5.png"], {"ur5.png"}),
    "export-urdf": (["export-urdf", "ibm_7576_scara", "-o", "scara.urdf"], {"scara.urdf"}),
    "compare": (["compare", UR5, "--states", "3"], set()),
    "compare-warning": (["compare", ROMEO, "--states", "2", "--engines", "pinocchio,mujoco"], set()),
    "simulate": (["simulate", "ibm_7576_scara", "--duration", "0.02", "--dt", "0.01", "--out", "sim"], {"sim"}),
    "baseline": (["baseline", "ibm_7576_scara", "-o", "b.json", "--states", "2"], {"b.json"}),
}


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_a_command_leaves_only_what_it_was_asked_for(name, tmp_path, monkeypatch):
    args, outputs = COMMANDS[name]
    monkeypatch.chdir(tmp_path)
    result = cli(args)
    assert result.returncode in (0, 1), result.stderr  # 1: a comparison that disagrees
    left = {p.name for p in Path(tmp_path).iterdir()}
    assert left == outputs, f"{name} left {sorted(left - outputs)} and did not write {sorted(outputs - left)}"
