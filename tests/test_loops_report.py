"""The closed chains in ``cbkit validate``'s report (validation/loops_check.closure_checks,
validation/report.py's "Closed chains" section, the exit code of run_validation): each
mechanism against Pinocchio exactly and MuJoCo and Drake within their stated softness, an
engine not asked for skipped in one line, a refusal or an error beyond its bound failing."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

import cbkit
from cbkit.model import Loop
from cbkit.validation import loops_check as C
from cbkit.validation.report import closure_lines, write_junit, write_report
from cbkit.validation.tolerances import TOLERANCES

pytest.importorskip("pinocchio", reason="Pinocchio is the rigid reference of the closure checks")


def test_the_closure_checks_of_a_mechanism_hold_real_numbers_against_each_engine():
    pytest.importorskip("mujoco", reason="MuJoCo's soft equalities are a column of the section")
    pytest.importorskip("pydrake", reason="Drake's SAP constraints are a column of the section")
    rows = C.closure_checks(cbkit.load_robot("four_bar"), seed=5, states=40)
    by = {(r.engine, r.quantity): r for r in rows}
    assert set(by) == {("pinocchio", "qdd"), ("pinocchio", "constraint forces"), ("mujoco", "qdd"),
                       ("mujoco", "J_c^T f"), ("drake", "qdd (at rest)"), ("drake", "tree qdd (loops cut)")}
    assert all(r.status == "pass" for r in rows), rows
    pin = by["pinocchio", "qdd"]
    assert pin.states == 40 and 0 <= pin.error < 1e-12 and pin.bound == TOLERANCES["closure_rigid"][0]
    # the soft engines: a real error (never the rigid answer), under a bound that is not vacuous
    for key in (("mujoco", "qdd"), ("mujoco", "J_c^T f"), ("drake", "qdd (at rest)")):
        r = by[key]
        assert r.basis == "closure_soft" and r.bound / 100 < r.error <= r.bound < 0.05, r
    assert by["drake", "tree qdd (loops cut)"].error < 1e-12


def test_an_engine_not_asked_for_is_one_skipped_row_and_does_not_fail():
    rows = C.closure_checks(cbkit.load_robot("slider_crank"), engines=("pinocchio",), states=10)
    skipped = [r for r in rows if r.status == "skipped"]
    assert [r.engine for r in skipped] == ["mujoco", "drake"] and all(r.passed for r in rows)
    lines = closure_lines(rows)
    assert lines[0].startswith("closed chains: 1 mechanism, 2 closure checks, 0 failed, 0 not compared")
    assert "closed chains: mujoco skipped: not installed or not asked for (--engines)" in lines
    assert sum("drake skipped" in line for line in lines) == 1


def test_a_refusal_is_not_compared_and_fails_naming_the_loop():
    r = cbkit.load_robot("four_bar")
    hinge = replace(r, loops=(Loop("coupler", "hinge", ("coupler_tip", "rocker_tip")),))
    rows = C.closure_checks(hinge, engines=("pinocchio",), states=4)
    refused = [x for x in rows if x.status == "not compared"]
    assert len(refused) == 1 and not refused[0].passed
    assert "loop 'coupler': Pinocchio has no rigid hinge" in refused[0].why
    assert any(line.startswith("closed chains: not compared Planar four-bar / pinocchio: pinocchio:")
               for line in closure_lines(rows))


@pytest.mark.parametrize("error, bound, status", [(0.5e-3, 1e-3, "pass"), (1e-3, 1e-3, "pass"),
                                                  (1.01e-3, 1e-3, "FAIL"), (np.nan, 1e-3, "FAIL"),
                                                  (1e-6, 0.0, "FAIL"), (np.inf, np.inf, "FAIL")])
def test_a_soft_check_passes_only_within_its_bound(error, bound, status):
    assert C._judged("m", "mujoco", "qdd", 3, error, bound, "closure_soft").status == status


def test_a_rigid_check_is_judged_by_its_tolerance():
    assert C._judged("m", "pinocchio", "qdd", 3, 1e-9, 1e-9, "closure_rigid").status == "pass"
    assert C._judged("m", "pinocchio", "qdd", 3, 1.1e-9, 1e-9, "closure_rigid").status == "FAIL"


def _rows(fail: bool):
    ok = C.ClosureRow("Planar four-bar", "pinocchio", "qdd", 200, 3e-14, 1e-9, "closure_rigid", "pass")
    bad = C.ClosureRow("Planar four-bar", "mujoco", "qdd", 50, 2e-3, 1e-3, "closure_soft", "FAIL")
    skip = C.ClosureRow("Planar four-bar", "drake", "", 0, np.nan, np.nan, "", "skipped", "not installed (pydrake)")
    return [ok, bad, skip] if fail else [ok, skip]


@pytest.mark.parametrize("fail", [False, True])
def test_the_report_has_a_closed_chains_section_and_its_verdict(tmp_path, fail):
    rows = _rows(fail)
    write_report([], tmp_path, states=10, seed=0, closures=rows)
    md = (tmp_path / "report.md").read_text()
    page = (tmp_path / "report.html").read_text()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert "## Closed chains" in md and "<h2>Closed chains</h2>" in page
    assert "| Planar four-bar | pinocchio | qdd | 200 | 3.00e-14 | 1.00e-09 | closure_rigid | pass |" in md
    assert "closed chains: drake skipped: not installed (pydrake)" in md
    assert md.startswith(f"# cbkit validation report: {'FAIL' if fail else 'PASS'}")
    assert summary["passed"] is (not fail) and summary["closed_chains"]["passed"] is (not fail)
    assert len(summary["closed_chains"]["checks"]) == len(rows)
    assert ('<tr class="fail"><td>Planar four-bar</td><td>mujoco</td>' in page) is fail
    assert "closure_soft" in md and "kBeta" in md  # the tolerances, with their reasons
    write_junit([], tmp_path / "j.xml", closures=rows)
    xml = (tmp_path / "j.xml").read_text()
    assert f'name="closed chains" tests="{len(rows) - 1}" failures="{int(fail)}"' in xml


def test_validate_exits_1_when_a_closure_check_fails(tmp_path, monkeypatch, capsys):
    from cbkit.validation.run import run_validation

    assert run_validation([], states=5, report_dir=None, progress=False, probes=False, mechanisms=["four_bar"],
                          engines=("pinocchio",)) == 0
    out = capsys.readouterr().out
    assert "closed chains: 1 mechanism, 2 closure checks, 0 failed" in out
    monkeypatch.setattr(C, "closure_checks", lambda robot, engines, seed: _rows(True))
    assert run_validation([], states=5, report_dir=tmp_path, progress=False, probes=False, mechanisms=["four_bar"],
                          engines=("pinocchio",)) == 1
    assert "closed chains: FAIL Planar four-bar / mujoco / qdd: 2.000e-03 > 1.000e-03" in capsys.readouterr().out
    assert json.loads((tmp_path / "summary.json").read_text())["passed"] is False
