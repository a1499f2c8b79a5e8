"""The import contract: layers point one way.

Every module of the three packages is given a layer, bottom to top: the model and the
notation; the packing and the kernels; kinematics; dynamics; the analyses, simulation and
figures; the converters; the validation; the command line and the app. A module may
import only modules of its own layer or below, anywhere in its text, inside a function
too ("not even lazily"). A new module must be placed here: an unplaced module fails.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {"cbkit": ROOT / "cbkit", "cbkit.converters": ROOT / "converters", "cbkit.validation": ROOT / "validation",
            "cbkit.robots": ROOT / "robots"}

#: module (or package prefix) -> layer; the longest matching prefix decides
LAYERS = {
    "cbkit.errors": 0, "cbkit.version": 0, "cbkit.files": 0, "cbkit.result": 0,
    "cbkit.model": 0, "cbkit.robots": 0, "cbkit.settings": 0,
    "cbkit._ik_kernels": 2,  # the compiled IK beside the other kernels
    "cbkit._body_kernels": 2,  # the whole-body post-passes (centre of mass, its Jacobian, A_G) beside them
    "cbkit._frame_kernels": 2,  # a named frame's lean single state, on the IK's pose and columns
    "cbkit._deriv_kernels": 2,  # the derivatives of the dynamics (issue 36), on the kernels' joint model
    "cbkit.notation": 1, "cbkit.state": 1, "cbkit.randomize": 1, "cbkit.robotfile": 1, "cbkit.tables": 1,
    # the packing and the kernels: the kernels may read the layout's constants from cbkit.chain;
    # cbkit.backend loads the kernels (by name) for the layers above
    "cbkit.chain": 2, "cbkit._kernels": 2, "cbkit.backend": 2,
    "cbkit.kinematics": 3,
    "cbkit.dynamics": 4, "cbkit.whole_body": 4, "cbkit.ik": 4,
    "cbkit.rigid_body": 5, "cbkit.loops": 5, "cbkit.simulate": 5, "cbkit.spaces": 5, "cbkit.workspace": 5, "cbkit.sweep": 5,
    "cbkit.derivatives": 5, "cbkit.regressor": 5,  # the derivatives of the dynamics, the regressor (issue 36)
    "cbkit.drawing": 5, "cbkit.figures": 5, "cbkit.space_figures": 5, "cbkit.gallery": 5, "cbkit.plots": 5,
    "cbkit.converters": 6, "cbkit.loading": 6,
    "cbkit.validation": 7,
    "cbkit.cli": 8, "cbkit.app": 8, "cbkit.validation.cli": 8,  # the validation's commands, on the one parser
    "cbkit": 8,  # the package's facade (its lazy names reach every layer): only the top may import it
}
NAMES = {0: "model", 1: "notation and files", 2: "packing", 3: "kinematics", 4: "dynamics", 5: "analyses",
         6: "converters", 7: "validation", 8: "command line and app"}


def _modules() -> dict[str, Path]:
    out = {}
    for package, root in PACKAGES.items():
        for path in root.rglob("*.py"):
            parts = [p for p in path.relative_to(root).with_suffix("").parts if p != "__init__"]
            out[".".join([package] + parts)] = path
    return out


def _layer(module: str) -> int | None:
    best = None
    for prefix, layer in LAYERS.items():
        if (module == prefix or module.startswith(prefix + ".")) and (best is None or len(prefix) > len(best[0])):
            best = (prefix, layer)
    return None if best is None else best[1]


def _imports(module: str, path: Path) -> set[str]:
    """Every cbkit module the file imports, at any depth of its text."""
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = (".".join(package[:len(package) - node.level + 1] + ([node.module] if node.module else []))
                    if node.level else node.module)
            found.add(base)
            found.update(f"{base}.{a.name}" for a in node.names)
    known = _modules()
    return {m for m in found if m in known and m != module}


MODULES = _modules()


def test_every_module_has_a_layer():
    assert [m for m in MODULES if _layer(m) is None] == []


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_imports_a_higher_layer(module):
    own = _layer(module)
    higher = sorted(m for m in _imports(module, MODULES[module]) if _layer(m) > own)
    assert not higher, f"{module} ({NAMES[own]}) imports {', '.join(f'{m} ({NAMES[_layer(m)]})' for m in higher)}"


def test_the_contract_catches_a_lazy_upward_import(tmp_path):
    """The check reads imports inside functions too: a kinematics module importing the
    validation lazily is caught."""
    path = tmp_path / "kinematics.py"
    path.write_text("def f():\n    from cbkit.validation import compare\n    return compare\n")
    imported = _imports("cbkit.kinematics", path)
    assert "cbkit.validation.compare" in imported and _layer("cbkit.validation.compare") > _layer("cbkit.kinematics")


def test_tests_share_helpers_by_module_not_through_conftest():
    """Shared test code is imported from the tests package (``tests.helpers`` and the
    like), never from ``conftest``, which pytest owns."""
    tests = Path(__file__).resolve().parent
    offenders = []
    for path in sorted(tests.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0 else [])
            if any(n == "conftest" or n.startswith("conftest.") for n in names):
                offenders.append(path.name)
    assert offenders == []
