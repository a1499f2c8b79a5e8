"""The verdict (cbkit.validation.compare's AGREE / DISAGREE / NOT COMPARED, and
tolerances.within) on every path that forms one: a file cbkit refuses is never "agree" /
exit 0, however well the engines agree among themselves; a non-finite error is a
disagreement everywhere (compare, validate, the app's live check, the pytest plugin); the
zoo names every unexplained quantity; an engine's known repair explains only the
disagreements of the party it moves; a tolerance holds at its boundary; identical findings
are one line."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

from cbkit.validation.compare import (AGREE, DISAGREE, NOT_COMPARED, Finding, comparison_markdown, compare_urdf,
                                      grouped_findings, many_exit_code, row_verdict, verdict_line)
from cbkit.validation.tolerances import forward_dynamics_tolerance, tolerance, within

from tests.helpers import cli, ARM

pytest_plugins = ["pytester"]

#: two engines that load in-process and fast; cbkit is the third party
ENGINES = "pinocchio,mujoco"


def _link(name: str, mass: str = "1", inertia: str = "0.01") -> str:
    return (f'<link name="{name}"><inertial><origin xyz="0.1 0 0"/><mass value="{mass}"/><inertia ixx="{inertia}" '
            f'iyy="{inertia}" izz="{inertia}" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def _joint(name: str, parent: str, child: str, lower: str = "-1", upper: str = "1", extra: str = "") -> str:
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0 0 0.2"/><axis xyz="0 1 0"/><limit lower="{lower}" upper="{upper}" effort="1" '
            f'velocity="1"/>{extra}</joint>')


def _robot(*parts: str, base: str = '<link name="base"/>') -> str:
    return '<robot name="hostile">' + base + "".join(parts) + "</robot>"


#: files the engines read alike and cbkit refuses, each for its own reason (issue 31, item 1)
REFUSED = {
    "mimic_of_mimic": _robot(_link("l1"), _joint("j1", "base", "l1"), _link("l2"),
                             _joint("j2", "l1", "l2", extra='<mimic joint="j1" multiplier="2"/>'), _link("l3"),
                             _joint("j3", "l2", "l3", extra='<mimic joint="j2" multiplier="2"/>')),
    "mimic_offset_1e300": _robot(_link("l1"), _joint("j1", "base", "l1"), _link("l2"),
                                 _joint("j2", "l1", "l2", extra='<mimic joint="j1" multiplier="1" offset="1e300"/>')),
    "name_whitespace_only": _robot(_link("l1"), _joint("   ", "base", "l1"), _link("l2"), _joint("j2", "l1", "l2")),
    "inertia_huge_1e300": _robot(_link("l1", inertia="1e300"), _joint("j1", "base", "l1"), _link("l2"),
                                 _joint("j2", "l1", "l2")),
}

#: a file cbkit reads and every engine loads, which all compute alike, fixed or floating (its root has mass)
GOOD = _robot(_link("l1"), _joint("j1", "base", "l1"), _link("l2"), _joint("j2", "l1", "l2"), base=_link("base", "3"))


def _write(tmp_path, name: str, text: str):
    path = tmp_path / f"{name}.urdf"
    path.write_text(text)
    return path


def _no_agree(text: str) -> None:
    """No verdict of agreement anywhere in a report (the word in a table cell or a title)."""
    assert "# cbkit compare: 0 of" in text or "agree" not in text.split("\n")[0].replace("agree among", ""), text[:500]
    assert "| agree |" not in text, text[:2000]


# ----------------------------------------------------------------------------- item 1: cbkit is a party


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_a_file_cbkit_refuses_is_not_compared_however_the_engines_agree(tmp_path, name):
    path = _write(tmp_path, name, REFUSED[name])
    c = compare_urdf(path, engines=ENGINES.split(","), states=3, whole=True)
    assert "cbkit" in c.refused and "cbkit" not in c.parties and "<string>" not in c.refused["cbkit"]
    assert c.engines_agree, c.disagreements  # the engines do agree among themselves ...
    assert not c.agree and c.verdict == NOT_COMPARED and c.exit_code == 2  # ... which is no verdict on cbkit
    title = comparison_markdown(c).splitlines()[0]
    assert title == f"# {path}: {verdict_line(c)}", title
    assert verdict_line(c).startswith("NOT COMPARED by cbkit (cbkit could not load it; the 2 engines"), title
    r = cli(["compare", path, "--engines", ENGINES, "--states", "3"])
    assert r.returncode == 2, (r.stdout[:800], r.stderr)
    assert r.stdout.splitlines()[0] == title
    assert "cbkit could not load it" in r.stdout


def test_a_refused_file_is_not_compared_in_a_many_file_table_a_folder_and_with_jobs(tmp_path):
    """Many files, a folder, --jobs 2: the refused files' rows say NOT COMPARED with cbkit's
    pair columns 'not loaded' (never blank beside a verdict of agree), the good file's row
    agrees, and the run exits 2 (no file disagrees, some were not compared)."""
    folder = tmp_path / "models"
    folder.mkdir()
    refused = [_write(folder, name, REFUSED[name]) for name in ("name_whitespace_only", "mimic_of_mimic")]
    good = _write(tmp_path, "good", GOOD)
    for args in ([*refused, good], [folder, good], [folder, good, "--jobs", "2"]):
        r = cli(["compare", *args, "--engines", ENGINES, "--states", "3", "--no-progress",
                 "--report", tmp_path / "out"])
        assert r.returncode == 2, (args, r.stdout, r.stderr)
        assert r.stdout.startswith("# cbkit compare: 1 of 3 files agree"), r.stdout
        rows = [line for line in r.stdout.splitlines() if line.startswith("| ") and ".urdf" in line]
        assert len(rows) == 3
        for line in rows:
            cells = [x.strip() for x in line.strip("|").split("|")]
            if "good.urdf" in cells[0]:
                assert cells[1] == "agree" and all(x == "agree" for x in cells[2:-1]), line
            else:
                assert cells[1] == "NOT COMPARED" and "cbkit:" in cells[-1], line
                assert "agree" not in cells[1:-1] or cells[2:-1].count("agree") == 1, line  # pinocchio vs mujoco only
                assert cells[2:-1].count("not loaded") == 2, line  # cbkit vs pinocchio, cbkit vs mujoco
        data = json.loads((tmp_path / "out" / "summary.json").read_text())
        assert sorted(d["verdict"] for d in data) == [AGREE, NOT_COMPARED, NOT_COMPARED]
        assert "<td class='bad'>not compared</td>" in (tmp_path / "out" / "summary.html").read_text()


def test_a_refused_file_on_a_local_dask_cluster_is_not_compared(tmp_path):
    distributed = pytest.importorskip("distributed", reason="the 'cluster' extra (dask.distributed) is not installed")
    from cbkit.validation.compare import compare_many

    files = [_write(tmp_path, "mimic_of_mimic", REFUSED["mimic_of_mimic"]), _write(tmp_path, "good", GOOD)]
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None,
                                  protocol="tcp://", host="127.0.0.1") as cluster:
        rows = compare_many(files, progress=False, scheduler=cluster.scheduler_address, engines=ENGINES.split(","),
                            states=3, whole=True)
    assert [row_verdict(r) for r in rows] == [NOT_COMPARED, AGREE]
    assert not rows[0]["agree"] and many_exit_code(rows) == 2


def test_the_many_files_exit_status_and_row_verdicts():
    """1 when any file disagrees, else 2 when any was not compared, else 0; a row that says
    agree while a party refused it (a row from an older run) is not compared."""
    agree = {"urdf": "a", "agree": True, "verdict": AGREE, "pairs": {"cbkit vs pinocchio": "agree"}, "refused": {}}
    refused = {"urdf": "b", "agree": False, "verdict": NOT_COMPARED, "pairs": {"pinocchio vs mujoco": "agree"},
               "refused": {"cbkit": "no"}}
    disagree = {"urdf": "c", "agree": False, "verdict": DISAGREE, "pairs": {"cbkit vs pinocchio": "disagree: x"},
                "refused": {}}
    error = {"urdf": "d", "agree": False, "pairs": {}, "refused": {}, "error": "d: cannot read"}
    old = {"urdf": "e", "agree": True, "pairs": {"pinocchio vs mujoco": "agree"}, "refused": {"cbkit": "no"}}
    stale = {**old, "verdict": AGREE}  # a row edited or written by an older cbkit: its refusal decides
    assert [row_verdict(r) for r in (agree, refused, disagree, error, old, stale)] == [
        AGREE, NOT_COMPARED, DISAGREE, NOT_COMPARED, NOT_COMPARED, NOT_COMPARED]
    assert many_exit_code([agree]) == 0
    assert many_exit_code([agree, refused]) == many_exit_code([agree, error]) == many_exit_code([error]) == 2
    assert many_exit_code([agree, refused, disagree]) == 1
    assert many_exit_code([]) == 2


def test_validate_and_check_of_a_refused_file_exit_2(tmp_path):
    path = _write(tmp_path, "mimic_of_mimic", REFUSED["mimic_of_mimic"])
    r = cli(["validate", "--urdf", path, "--states", "3", "--engines", ENGINES, "--no-progress",
             "--report", tmp_path / "report"])
    assert r.returncode == 2 and "j2" in r.stderr and "agree" not in r.stdout, (r.stdout[-800:], r.stderr)
    good = _write(tmp_path, "arm", GOOD)
    assert cli(["baseline", good, "-o", tmp_path / "b.json", "--states", "3"]).returncode == 0
    r = cli(["check", tmp_path / "b.json", path])
    assert r.returncode == 2 and "unchanged" not in r.stdout and "j3" in r.stderr, (r.stdout, r.stderr)


# ----------------------------------------------------------------------------- item 2: non-finite errors


def test_within_is_finite_and_inclusive_at_the_boundary():
    """The one comparison of an error with its tolerance: at the tolerance passes (a `<`
    would fail it), just past fails, NaN and infinities fail even an infinite tolerance."""
    tol = tolerance("tau")
    assert within(tol, tol) and within(0.0, tol) and not within(np.nextafter(tol, 1.0), tol)
    assert not within(np.inf, np.inf) and not within(np.nan, np.inf) and not within(-np.inf, tol)
    assert within(1e300, np.inf)
    np.testing.assert_array_equal(within(np.array([0.0, tol, 2 * tol, np.nan, np.inf]), tol),
                                  [True, True, False, False, False])
    fd = forward_dynamics_tolerance(np.array([1.0, np.inf]), 3)  # a singular M: an infinite FD tolerance
    np.testing.assert_array_equal(within(np.array([np.inf, np.inf]), fd), [False, False])


def test_a_check_exactly_at_its_tolerance_passes_and_a_nan_fails():
    """validate's check: an error of exactly 1e-9 against tau's 1e-9 passes (1 N m over a
    reference of 1e9 N m: the division is exact to the last bit), 1e-9 * (1 + 2 eps) fails,
    a NaN or an infinity fails."""
    import cbkit
    from cbkit.validation.suite import Scenario, check_result

    robot = cbkit.load_robot("cincinnati_t3")
    scen = Scenario("s", np.zeros((1, robot.nq)), np.zeros((1, robot.nv)), np.zeros((1, robot.nv)))
    ref = np.array([[1e9]])
    assert 1.0 / 1e9 == tolerance("tau")
    assert check_result(robot, "c", scen, ref + 1.0, ref, "tau").passed
    assert not check_result(robot, "c", scen, ref + 1.0000005, ref, "tau").passed
    for bad in (np.nan, np.inf, -np.inf):
        r = check_result(robot, "c", scen, np.array([[bad]]), ref, "tau")
        assert not r.passed and r.max_rel == np.inf


def test_an_infinite_error_disagrees_in_compare_and_its_table(tmp_path):
    """The 1e300 inertia on a free root: forward dynamics non-finite in the engines, cond(M)
    infinite, so the conditioning's FD tolerance is infinite too; once that made inf <= inf
    and 'agree', exit 0. The error is a disagreement, the table marks it, exit 1."""
    path = _write(tmp_path, "inertia_huge_1e300", REFUSED["inertia_huge_1e300"])
    c = compare_urdf(path, engines=ENGINES.split(","), states=3, floating=True)
    fd = [d for d in c.disagreements if d.quantity == "FD"]
    assert fd and fd[0].error == np.inf and c.verdict == DISAGREE and not c.agree and not c.engines_agree
    r = cli(["compare", path, "--engines", ENGINES, "--states", "3", "--floating"])
    assert r.returncode == 1 and r.stdout.startswith(f"# {path}: DISAGREE"), r.stdout[:500]
    assert "| inf **!** |" in r.stdout
    r = cli(["compare", path, _write(tmp_path, "good", GOOD), "--engines", ENGINES, "--states", "3", "--floating",
             "--no-progress", "--jobs", "2"])
    assert r.returncode == 1 and "| DISAGREE |" in r.stdout, r.stdout


def test_the_app_s_live_check_disagrees_on_a_non_finite_engine(monkeypatch, tmp_path):
    """The app's badge (its verdict is cbkit's metric and tolerances, ``within``): an engine
    whose tau is NaN does not agree; a file cbkit refuses is refused when loaded, so no
    badge ever speaks for it (the robot shown stays the one loaded before)."""
    pytest.importorskip("pinocchio")
    from cbkit.app.model import AppModel
    from cbkit.errors import CBKitError
    from cbkit.validation.engines.pinocchio_engine import PinocchioEngine

    app = AppModel("cincinnati_t3")
    with pytest.raises(CBKitError, match="j3"):
        app.load(_write(tmp_path, "mimic_of_mimic", REFUSED["mimic_of_mimic"]))
    assert app.robot.name == "Cincinnati Milacron T3"
    assert app.cross_check(engines=("pinocchio",)).agree
    original = PinocchioEngine.inverse_dynamics
    monkeypatch.setattr(PinocchioEngine, "inverse_dynamics", lambda self, q, qd, qdd: original(self, q, qd, qdd) * np.nan)
    app._engines = None
    check = app.cross_check(engines=("pinocchio",))
    assert not check.agree and not check.badge.startswith("agree"), check.badge


# ----------------------------------------------------------------------------- item 3: the zoo names every unexplained quantity


def test_the_zoo_names_every_unexplained_quantity_beside_a_named_cause(monkeypatch):
    """A model with an FD disagreement nobody explains between two pairs and a tau one
    explained by MuJoCo's repair: the zoo's line names the unexplained FD with both pairs
    and their errors, not only the named cause; and a model cbkit refused while the
    engines agree is 'not compared', cbkit's reason shown."""
    from cbkit.validation.compare import Comparison, Disagreement, comparison_summary
    from cbkit.validation.zoo import zoo_markdown

    repair = Finding("mujoco_repair", "l1", "repaired", frozenset({"tau", "FD"}), frozenset({"mujoco"}))
    ds = (Disagreement("cbkit", "mujoco", "tau", 1e-3, 1e-9, 0, (repair,)),
          Disagreement("cbkit", "mujoco", "J", 2e-3, 1e-10, 1, ()),  # the same pair: a cause of its own
          Disagreement("cbkit", "pinocchio", "FD", 1.8e285, 1e-9, 2, ()),
          Disagreement("pinocchio", "mujoco", "FD", 3e-4, 1e-9, 1, ()))
    errors = {("cbkit", "pinocchio"): {}, ("cbkit", "mujoco"): {}, ("pinocchio", "mujoco"): {}}
    c = Comparison("cube.urdf", None, ("cbkit", "pinocchio", "mujoco"), (), {}, errors, (repair,), ds, 3)
    row = comparison_summary(c)
    assert row["pairs"]["cbkit vs pinocchio"] == "disagree: unexplained FD"
    assert row["pairs"]["cbkit vs mujoco"] == "disagree: mujoco_repair, unexplained J"
    refused = {"agree": False, "verdict": NOT_COMPARED, "pairs": {"pinocchio vs mujoco": "agree"},
               "refused": {"cbkit": "cbkit: /x/iris.urdf: joint 'j': limit 1e16 rad"}, "unexplained": []}
    md = zoo_markdown({"/r/example-robot-data/robots/cube.urdf": {"options": {}, "normalised": row, "as loaded": row},
                       "/r/example-robot-data/robots/iris.urdf": {"options": {}, "normalised": refused,
                                                                 "as loaded": refused}}, 60.0, 2, 20)
    line = next(x for x in md.splitlines() if x.startswith("| erd: cube.urdf"))
    assert "unexplained FD (cbkit vs pinocchio 1.8e+285, pinocchio vs mujoco 3.0e-04)" in line and "mujoco_repair" in line
    assert "unexplained J (cbkit vs mujoco 2.0e-03)" in line
    assert line.index("unexplained") < line.index("mujoco_repair")  # first: a long cell is cut after them
    iris = next(x for x in md.splitlines() if x.startswith("| erd: iris.urdf"))
    assert "| not compared | not loaded by cbkit: joint 'j': limit 1e16 rad |" in iris and "agree" not in iris
    assert "| normalised | 0 | 1 | 1 |" in md


def test_the_zoo_rows_of_a_refused_file_are_not_compared(tmp_path, monkeypatch):
    """The zoo's own run (compare_many over its sources) on a file cbkit refuses."""
    import cbkit.validation.zoo as zoo

    path = _write(tmp_path, "name_whitespace_only", REFUSED["name_whitespace_only"])
    monkeypatch.setattr(zoo, "zoo_sources", lambda: {str(path): {"whole": True, "floating": False}})
    real = zoo.compare_many
    monkeypatch.setattr(zoo, "compare_many", lambda *a, **k: real(*a, **{**k, "engines": ENGINES.split(",")}))
    out = tmp_path / "zoo.md"
    assert zoo.main(["--jobs", "1", "--states", "3", "--output", str(out)]) == 0
    md = out.read_text()
    assert "| normalised | 0 | 0 | 1 |" in md and "| as loaded | 0 | 0 | 1 |" in md
    assert "| fixed | not compared | not loaded by cbkit:" in md


# ----------------------------------------------------------------------------- the explanation of a disagreement


def test_a_repair_explains_only_disagreements_of_the_party_it_moves():
    repair = Finding("mujoco_repair", "l1", "repaired", frozenset({"tau", "FD"}), frozenset({"mujoco"}))
    assert repair.explains("cbkit", "mujoco", "FD") and repair.explains("mujoco", "pinocchio", "tau")
    for a, b in (("cbkit", "pinocchio"), ("pinocchio", "drake"), ("drake", "pybullet")):
        assert not repair.explains(a, b, "FD") and not repair.explains(b, a, "tau")
    assert not repair.explains("cbkit", "mujoco", "M")  # a quantity it does not move


def test_a_real_cbkit_vs_pinocchio_disagreement_stays_unexplained_beside_mujoco_s_repair(monkeypatch):
    """A massless moving link (MuJoCo's adapter repairs it) and Pinocchio's forward dynamics
    made 1 % wrong: the cbkit vs Pinocchio FD disagreement is unexplained (the repair does
    not involve either), and every named cause of every disagreement moves one of its two
    parties."""
    import cbkit.validation.compare as compare
    from cbkit.validation.engines.pinocchio_engine import PinocchioEngine

    text = _robot(_link("l1"), _joint("j1", "base", "l1"), _link("l2", mass="0", inertia="0"),
                  _joint("j2", "l1", "l2"), _link("l3"), _joint("j3", "l2", "l3"))
    original = PinocchioEngine.forward_dynamics
    monkeypatch.setattr(PinocchioEngine, "forward_dynamics",
                        lambda self, q, qd, tau: original(self, q, qd, tau) * 1.01)
    c = compare.compare_urdf(text, engines=["pinocchio", "mujoco"], states=5, whole=True)
    assert "mujoco_repair" in {f.element for f in c.findings}
    bad = [d for d in c.disagreements if {d.a, d.b} == {"cbkit", "pinocchio"} and d.quantity == "FD"]
    assert bad and not bad[0].causes, bad
    for d in c.disagreements:
        for f in d.causes:
            assert f.parties & {d.a, d.b}, (d, f)
    assert "unexplained FD" in compare.comparison_summary(c)["pairs"]["cbkit vs pinocchio"]


# ----------------------------------------------------------------------------- grouped findings


def test_identical_findings_are_one_line_with_their_joints():
    same = [Finding("limits", f"j{k}", "2 compared states at or past its limits [-1, 1]: ...") for k in range(14)]
    other = Finding("limits", "jx", "3 compared states at or past its limits [-2, 2]: ...")
    groups = grouped_findings(same + [other])
    assert groups == [("limits", [f"j{k}" for k in range(14)], same[0].detail), ("limits", ["jx"], other.detail)]
    c = compare_urdf(GOOD, engines=["pinocchio"], states=3, whole=True)
    md = comparison_markdown(c)
    assert sum(line.startswith("- `limits`") for line in md.splitlines()) == 1
    assert "- `limits` at 2 joints: j1, j2: " in md


def test_an_agreeing_solo12_prints_one_limits_line():
    """solo12's 12 identical `limits` findings are one bullet (14 findings, 3 bullets);
    Tiago's 104 findings are 22 bullets (measured; its joints' limits differ)."""
    from cbkit.converters.example_robots import example_robot_urdf

    c = compare_urdf(example_robot_urdf("solo_description/robots/solo12.urdf"), engines=["pinocchio"], states=2,
                     floating=True)
    assert c.agree, (c.refused, c.disagreements)
    lines = comparison_markdown(c).split("## What the diagnosis read in the URDF")[1].split("##")[0].splitlines()
    bullets = [x for x in lines if x.startswith("- ")]
    assert len(bullets) == len({(f.element, f.detail) for f in c.findings}) < len(c.findings)
    assert sum(x.startswith("- `limits`") for x in bullets) <= 2, bullets


# ----------------------------------------------------------------------------- the pytest plugin


def test_assert_engines_agree_takes_trees_floating_and_frames():
    from cbkit.converters.example_robots import example_robot_urdf
    from cbkit.validation.testing import assert_engines_agree

    solo = example_robot_urdf("solo_description/robots/solo12.urdf")
    assert_engines_agree(solo, engines=("pinocchio",), states=2, floating=True, frames=["FL_FOOT", "HR_FOOT"])
    assert_engines_agree(GOOD, engines=("pinocchio",), states=2)  # no tip: the whole tree
    with pytest.raises(AssertionError, match="no link 'FL_TOE'.*closest"):
        assert_engines_agree(solo, engines=("pinocchio",), states=2, floating=True, frames=["FL_TOE"])
    with pytest.raises(AssertionError, match="NOT COMPARED by cbkit"):
        assert_engines_agree(REFUSED["mimic_of_mimic"], engines=("pinocchio", "mujoco"), states=2)


def test_the_plugin_fails_a_refused_and_a_non_finite_file_without_cbkit_frames(pytester):
    """In a user's pytest: a file cbkit refuses, the infinite FD error, a tree and a floating
    robot with frames; the failures show the test's line and cbkit's verdict, no frame of
    cbkit's own code."""
    pytester.makefile(".urdf", refused=REFUSED["mimic_of_mimic"], huge=REFUSED["inertia_huge_1e300"], good=GOOD)
    pytester.makepyfile(test_user=textwrap.dedent(f'''
        def test_refused(cbkit_regression):
            cbkit_regression.assert_engines_agree("refused.urdf", engines=("pinocchio", "mujoco"), states=2)

        def test_infinite(cbkit_regression):
            cbkit_regression.assert_engines_agree("huge.urdf", engines=("pinocchio", "mujoco"), states=2,
                                                  floating=True)

        def test_good_tree(cbkit_regression):
            cbkit_regression.assert_engines_agree("good.urdf", engines=("pinocchio", "mujoco"), states=2,
                                                  floating=True, frames=["l1", "l2"])

        def test_unchanged_refused(cbkit_regression):
            cbkit_regression.assert_dynamics_unchanged("refused.urdf", "b.json")
    '''))
    result = pytester.runpytest_inprocess("-p", "no:cacheprovider")
    result.assert_outcomes(passed=1, failed=3)
    out = result.stdout.str()
    assert "NOT COMPARED by cbkit (cbkit could not load it" in out and "DISAGREE" in out and "not checked" in out
    for internal in ("validation/testing.py", "validation/compare.py", "validation/pytest_plugin.py",
                     "converters/urdf", "def assert_engines_agree", "def compare_urdf"):
        assert internal not in out, (internal, out[-3000:])
    assert "test_user.py:3" in out or "test_user.py:2" in out


#: the issue's URDFs of item 1: a prismatic limit of 1e300, an origin of 1e300
HUGE = {
    "prismatic_limit": ARM.replace('type="revolute"><parent link="l1"', 'type="prismatic"><parent link="l1"')
                          .replace('lower="-2" upper="2"', 'lower="-1e300" upper="1e300"'),
    "origin": ARM.replace('origin xyz="0 0 0.4"', 'origin xyz="0 0 1e300"'),
}


@pytest.mark.parametrize("kind", sorted(HUGE))
@pytest.mark.parametrize("tip", [None, "l2"])
def test_a_urdf_of_1e300_never_agrees(tmp_path, kind, tip):
    """The engines return infinities or NaN on these files: compare reports a
    disagreement (the engine's failure), never "agree"; no NaN cell."""
    urdf = tmp_path / f"{kind}.urdf"
    urdf.write_text(HUGE[kind])
    r = cli(["compare", urdf, "--states", "3", "--engines", "pinocchio,mujoco"] + (["--tip", tip] if tip else []))
    first = r.stdout.splitlines()[0] if r.stdout else ""
    assert r.returncode == 1 and "agree" not in first.replace("DISAGREE", ""), (r.returncode, first, r.stderr)
    table = [line for line in r.stdout.splitlines() if line.startswith("| pinocchio vs")]
    assert table and "nan" not in " ".join(table)
    assert "Warning" not in r.stderr


def test_validate_with_an_engine_returning_nan_fails(monkeypatch, tmp_path):
    """``validate`` where Pinocchio's inverse dynamics returns NaN: its tau checks fail,
    exit 1 (they passed as NaN <= tol is false only by luck of the comparison's sign)."""
    from cbkit.validation.engines.pinocchio_engine import PinocchioEngine

    original = PinocchioEngine.inverse_dynamics
    monkeypatch.setattr(PinocchioEngine, "inverse_dynamics", lambda self, q, qd, qdd: original(self, q, qd, qdd) * np.nan)
    r = cli(["validate", "unimate_2000", "--states", "3", "--engines", "pinocchio", "--no-progress",
             "--report", tmp_path / "report"])
    assert r.returncode == 1, (r.stdout[-2000:], r.stderr)
    summary = json.loads((tmp_path / "report" / "summary.json").read_text())
    text = json.dumps(summary)
    assert "tau [pinocchio]" in text


def test_assert_engines_agree_fails_on_a_non_finite_file(tmp_path):
    """The pytest plugin's assertion (cbkit.validation.testing) on the 1e300 origin."""
    from cbkit.validation.testing import assert_engines_agree

    urdf = tmp_path / "origin.urdf"
    urdf.write_text(HUGE["origin"])
    with pytest.raises(AssertionError, match="DISAGREE"):
        assert_engines_agree(str(urdf), engines=("pinocchio", "mujoco"), states=3)
