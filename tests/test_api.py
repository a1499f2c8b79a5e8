"""The public API as the conventions write it (shared/design/conventions.md)."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

import cbkit


def test_conventions_api_snippet():
    robot = cbkit.load_robot("cincinnati_t3")
    assert isinstance(robot.dof, int) and robot.home.shape == (robot.dof,)
    rng = np.random.default_rng(61)
    for q in (robot.home, rng.uniform(-1, 1, (4, robot.dof))):
        qd, qdd = np.ones_like(q), np.full_like(q, 0.5)
        k = cbkit.forward_kinematics(robot, q, qd=None, qdd=None)
        lead = q.shape[:-1]
        assert k.frames.shape == lead + (robot.n + 1, 4, 4)
        assert k.positions.shape == k.velocities.shape == k.accelerations.shape == lead + (robot.n + 1, 3)
        assert not k.velocities.any() and not k.accelerations.any()
        d = cbkit.inverse_dynamics(robot, q, qd, qdd, method="recursive", formulation="exact")
        assert d.tau.shape == lead + (robot.dof,)
        assert d.forces.shape == d.moments.shape == lead + (robot.n, 3)
        m = cbkit.inverse_dynamics(robot, q, qd, qdd, method="matrix", formulation="exact")
        np.testing.assert_allclose(m.tau, d.tau, atol=1e-10)
    from cbkit.converters import urdf

    assert urdf.to_urdf(robot).lstrip().startswith("<?xml")
    assert set(cbkit.__all__) <= set(dir(cbkit))


def test_every_doc_the_code_cites_exists():
    """Docstrings point users at docs/*.md (and at sections of docs/conventions.md): each
    cited page is in the repository, and each cited section of the conventions exists."""
    import re
    from pathlib import Path

    root = Path(__file__).parent.parent
    code = [p for d in ("cbkit", "converters", "validation") for p in (root / d).rglob("*.py")]
    cited = {}
    for path in code:
        for m in re.finditer(r"docs/([a-z-]+\.md)`*(?:, \"([^\"]+)\")?", path.read_text()):
            cited.setdefault(m.group(1), set()).add(m.group(2))
    assert "conventions.md" in cited and len(cited) >= 5
    for page, sections in cited.items():
        text = (root / "docs" / page).read_text()
        for section in sections - {None}:
            assert f"## {section}" in text, (page, section)


def _type_checking_names() -> dict[str, str]:
    """name -> module of the ``if TYPE_CHECKING:`` imports of cbkit/__init__.py (the
    package's own, relative: typing's ``Any`` for the annotations is not a public name)."""
    import ast
    from pathlib import Path

    tree = ast.parse((Path(cbkit.__file__)).read_text(encoding="utf-8"))
    (block,) = [n for n in tree.body if isinstance(n, ast.If) and getattr(n.test, "id", "") == "TYPE_CHECKING"]
    return {a.asname or a.name: node.module for node in block.body if isinstance(node, ast.ImportFrom) and node.level
            for a in node.names}


def test_the_names_a_type_checker_sees_are_the_public_ones():
    """The lazy names (PEP 562 __getattr__) are imported for type checkers under
    TYPE_CHECKING: the same names from the same modules as cbkit._TIERS, and all of them."""
    seen = _type_checking_names()
    assert seen == {name: module for name, module in cbkit._PUBLIC.items()}
    assert set(seen) | {"__version__"} == set(cbkit.__all__)


def test_result_arrays_are_read_only_and_the_inputs_left_alone():
    """A result stores read-only views: writing into a sweep's states raises, the array
    given to the constructor keeps its flag; Dynamics and Kinematics stay writable (the
    one-state hot path, documented)."""
    from cbkit.spaces import Curve

    robot = cbkit.load_robot("cincinnati_t3")
    sweep = cbkit.dynamic_sweep(robot, steps=4)
    for array in (sweep.q, sweep.qd, sweep.qdd):
        assert not array.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        sweep.q[0, 0] = 1.0
    mine = np.zeros(3)
    curve = Curve(1, "theta2", mine, np.zeros((3, 6)), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)))
    assert mine.flags.writeable and not curve.values.flags.writeable and np.shares_memory(mine, curve.values)
    sim = cbkit.simulate(robot, robot.home, duration=0.01, dt=0.005)
    assert not any(getattr(sim, f).flags.writeable for f in ("t", "q", "qd", "kinetic", "potential"))
    d = cbkit.inverse_dynamics(robot, robot.home, np.ones(6), np.ones(6))
    assert d.tau.flags.writeable and sweep.dynamics.tau.flags.writeable
    assert cbkit.forward_kinematics(robot, robot.home).frames.flags.writeable


def _installed_layout(tmp_path):
    """cbkit's packages laid out as a wheel installs them (pyproject's package-dir:
    converters/ as cbkit/converters, ...), by symbolic links: what a type checker of a
    user's code finds (the editable install hides them behind an import hook); an
    installed wheel's own folder where the tests run against one (CI)."""
    import tomllib
    from pathlib import Path

    root = Path(cbkit.__file__).resolve().parents[1]
    if not (root / "pyproject.toml").is_file():  # cbkit installed from a wheel: its site-packages is the layout
        return root
    dirs = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    site = tmp_path / "site"
    (site / "cbkit").mkdir(parents=True)
    for item in (root / "cbkit").iterdir():
        if item.name != "__pycache__":
            (site / "cbkit" / item.name).symlink_to(item)
    for package, folder in dirs.items():
        if package != "cbkit":
            (site / package.replace(".", "/")).symlink_to(root / folder, target_is_directory=True)
    return site


@pytest.mark.slow
def test_mypy_sees_the_types_of_the_lazy_names_and_the_results(tmp_path, monkeypatch):
    """mypy on a user's script: the facade's names have their real types (not Any), a
    result's fields their declared types, a result's constructor its parameters; wrong
    calls are caught."""
    import subprocess
    import sys

    pytest.importorskip("mypy", reason="mypy is in the test extra; install '.[test]'")
    layout = _installed_layout(tmp_path)
    if "site-packages" not in layout.parts:  # a wheel's own install is found by mypy as it is (and refused in MYPYPATH)
        monkeypatch.setenv("MYPYPATH", str(layout))
    script = tmp_path / "user.py"
    script.write_text(textwrap.dedent('''
        import numpy as np
        import cbkit
        from cbkit.sweep import Sweep

        robot = cbkit.load_robot("cincinnati_t3")
        reveal_type(robot)
        sweep = cbkit.dynamic_sweep(robot, steps=5)
        reveal_type(sweep)
        reveal_type(sweep.q)
        reveal_type(sweep.robot)
        reveal_type(cbkit.inverse_dynamics(robot, robot.home, robot.home, robot.home).tau)
        reveal_type(robot.settings.sweep)
        reveal_type(cbkit.__version__)
        cbkit.load_robot(3)
        Sweep(robot, "theta3")
        sweep.q = np.zeros(3)
    '''))
    # in its own process: mypy raises the interpreter's recursion limit, which would change later tests
    out = subprocess.run([sys.executable, "-m", "mypy", "--follow-imports=silent", "--cache-dir", str(tmp_path / "cache"),
                          "--no-error-summary", str(script)], capture_output=True, text=True, timeout=600).stdout
    lines = out.splitlines()
    revealed = [l.split('Revealed type is "', 1)[1].rstrip('"') for l in lines if "Revealed type" in l]
    expected = ["cbkit.model.Robot", "cbkit.sweep.Sweep", "numpy.ndarray[", "cbkit.model.Robot", "numpy.ndarray[",
                "cbkit.settings.SweepSettings | None", "str"]  # an ndarray's shape type varies with numpy
    assert len(revealed) == len(expected) and all(r.removeprefix("builtins.").startswith(e) and "Any" != r
                                                  for r, e in zip(revealed, expected)), out
    errors = [l for l in lines if ": error:" in l]
    assert any(":15: error:" in l and "load_robot" in l for l in errors), out
    assert any(":16: error:" in l and "Missing positional arguments" in l for l in errors), out
    assert any(":17: error:" in l and ("read-only" in l or "frozen" in l or "Property" in l) for l in errors), out
    assert len(errors) == 3, out


def test_a_public_function_is_not_replaced_by_its_module():
    """``cbkit.simulate`` is the function even after its module ``cbkit.simulate`` was
    imported by name (the import system sets the package attribute to the module)."""
    import importlib
    import sys

    import cbkit.simulate  # noqa: F401  (the import that used to shadow the function)
    from cbkit.simulate import Simulation

    assert Simulation is cbkit.Simulation and callable(cbkit.simulate) and cbkit.simulate.__module__ == "cbkit.simulate"
    assert sys.modules["cbkit.simulate"].Simulation is cbkit.Simulation
    importlib.reload(sys.modules["cbkit.simulate"])
    assert callable(cbkit.simulate)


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
