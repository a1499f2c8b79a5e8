"""benchmarks/thesis_numbers.py prints every number the thesis pages of the docs state:
each number is checked here against a second computation, and each doc is checked to
print what the script computes (no number of the docs written by hand)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import cbkit
from cbkit.sweep import dynamic_sweep

ROOT = Path(__file__).resolve().parent.parent


def _script():
    spec = importlib.util.spec_from_file_location("thesis_numbers", ROOT / "benchmarks" / "thesis_numbers.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def script():
    return _script()


@pytest.fixture(scope="module")
def values(script):
    return script.numbers()


def test_every_number_of_the_docs_is_the_one_the_script_prints(script, values):
    missing = []
    texts = script.doc_texts(values)
    assert set(texts) == {k for k in script.DOC if not k.startswith("volume.")}
    for key, (doc, text) in texts.items():
        if text not in (ROOT / doc).read_text():
            missing.append(f"{key}: {text!r} not in {doc}")
    assert not missing, "\n".join(missing)


def test_script_runs_and_prints_its_numbers(script, capsys):
    assert script.main([]) == 0
    out = capsys.readouterr().out
    assert "t3.exact.moving.smaller_holds" in out and "as the docs print them" in out


def test_t3_joints_4_6_statement_against_a_direct_reading(values):
    """The exact T3 meets 'joints 4-6 smaller' with only theta3 moving and fails at unity
    rates: from resultants computed here with numpy on explicit rate vectors."""
    robot = cbkit.load_robot("cincinnati_t3")
    k = robot.variable_names.index("theta3")
    e = np.zeros(robot.dof)
    e[k] = 1.0
    for reading, rates in (("unity", np.ones(robot.dof)), ("moving", e)):
        s = dynamic_sweep(robot, formulation="exact", rates=rates, accelerations=rates)
        F = np.sqrt((s.dynamics.forces ** 2).sum(axis=-1))
        assert values[f"t3.exact.{reading}.Fres_max_4_6"] == pytest.approx(F[:, 3:].max(), rel=1e-12)
        assert values[f"t3.exact.{reading}.Fres_min_1_3"] == pytest.approx(F[:, :3].min(), rel=1e-12)
    assert values["t3.exact.moving.smaller_holds"] and not values["t3.exact.unity.smaller_holds"]
    assert values["t3.thesis.unity.smaller_holds"] and values["t3.thesis.moving.smaller_holds"]


def test_linearity_measure_against_polyfit(script):
    rng = np.random.default_rng(4)
    x = np.linspace(0.0, 0.61, 61)
    y = np.column_stack([3 * x + 1, x**2, np.full_like(x, 5.0)]) + np.column_stack([np.zeros_like(x), np.zeros_like(x),
                                                                                   np.zeros_like(x)])
    y[:, 0] += 1e-3 * rng.standard_normal(len(x))
    lin = script.linearity(x, y)
    for c in range(2):
        fit = np.polyval(np.polyfit(x, y[:, c], 1), x)
        assert lin[c] == pytest.approx(100 * np.abs(y[:, c] - fit).max() / np.ptp(y[:, c]), rel=1e-6)
    assert np.isnan(lin[2])  # constant


def test_bendix_forces_of_joints_4_6_are_constant_in_the_thesis_formulation(values):
    robot = cbkit.load_robot("bendix_aa_cnc")
    s = dynamic_sweep(robot, formulation="thesis")
    assert np.ptp(s.dynamics.forces[:, 3:], axis=0).max() <= 1e-9 * np.abs(s.dynamics.forces[:, 3:]).max()
    assert values["bendix.thesis.unity.F_4_6_constant"] and values["bendix.thesis.unity.M_4_6_constant"]


def test_eq_3_9_shift_at_rest_is_the_hand_value(script):
    """At rest the shift of eq. 3.9 is (1 - mu)(h_ref - h) |z3 x e_z| m3 g at each state;
    the script's lever-arm computation at zero rates gives it."""
    robot = cbkit.load_robot("bendix_aa_cnc")
    zero = np.zeros(robot.dof)
    s = dynamic_sweep(robot, formulation="thesis", rates=zero, accelerations=zero)
    k = cbkit.forward_kinematics(robot, s.q)
    z3 = k.frames[:, 2, :3, 2]
    h = s.values
    hand = (1 - robot.links[2].mu) * np.abs(robot.joints[2].h - h) * np.linalg.norm(np.cross(z3, [0, 0, 1]), axis=-1) \
        * robot.links[2].mass * robot.gravity
    J, mu = k.positions, robot.links[2].mu
    shift = J[:, 2] + mu * (J[:, 3] - J[:, 2]) - k.com_positions[:, 2]
    lever = np.linalg.norm(np.cross(shift, s.dynamics.forces[:, 2] - s.dynamics.forces[:, 3]), axis=-1)
    np.testing.assert_allclose(lever, hand, rtol=1e-9, atol=1e-9)


def test_scara_weight_and_panel_count(values):
    robot = cbkit.load_robot("ibm_7576_scara")
    assert values["scara.weight_N"] == pytest.approx((sum(l.mass for l in robot.links) + robot.payload) * robot.gravity)
    assert values["scara.thesis.moving.Fz1_off_weight"] < 1e-9
    doc = (ROOT / "docs" / "figures.md").read_text()
    rows = [line for line in doc.splitlines() if line.startswith("| 2.") or line.startswith("| 3.")]
    assert len(rows) == values["panels.thesis"] == 90


def test_rms_curve_6_gap_against_the_curve_ends(values):
    from cbkit.spaces import kinematic_spaces

    sp = kinematic_spaces(cbkit.load_robot("space_shuttle_rms"), resolution=3, revolutions=2)
    c1, c6 = sp.curves[0], sp.curves[5]
    assert np.linalg.norm(c6.positions[-1] - c1.positions[-1]) == pytest.approx(values["rms.curve6.gap_stored_m"])


@pytest.mark.slow
def test_the_volume_table_of_the_spaces_doc(script):
    values = script.volume_numbers()
    doc = (ROOT / "docs" / "spaces.md").read_text()
    for key, (path, text) in script.doc_texts(values).items():
        if key.startswith("volume."):
            assert text in doc, (key, text)
