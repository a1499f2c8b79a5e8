"""The public API as the conventions write it (shared/design/conventions.md)."""

from __future__ import annotations

import numpy as np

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
