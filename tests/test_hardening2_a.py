"""Hardening II (issue 23), the validation side: no NaN that agrees (item 1), no baseline
that lies (item 2), diff judged against the robot's own magnitudes (item 6), an engine
that aborts costs one row, not the run (item 8), every report file through the atomic
writer (item 10). The reproducers of the issue, called in-process."""

from __future__ import annotations

import json

import numpy as np
import pytest

import cbkit
from cbkit.validation.suite import check_result, scaled_error, scenarios

from tests.helpers import ARM, cli


#: the issue's URDFs of item 1: a prismatic limit of 1e300, an origin of 1e300
HUGE = {
    "prismatic_limit": ARM.replace('type="revolute"><parent link="l1"', 'type="prismatic"><parent link="l1"')
                          .replace('lower="-2" upper="2"', 'lower="-1e300" upper="1e300"'),
    "origin": ARM.replace('origin xyz="0 0 0.4"', 'origin xyz="0 0 1e300"'),
}


def _one_line_error(r, *words):
    assert r.returncode == 2, (r.returncode, r.stdout[-500:], r.stderr)
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr
    for w in words:
        assert w in r.stderr, (w, r.stderr)


# ----------------------------------------------------------------------------- item 1


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_the_error_metric_makes_a_non_finite_state_infinitely_wrong(bad):
    """scaled_error, the one metric: a state with NaN or an infinity on either side (or
    both alike, where |a - b| is NaN) has an infinite error; the finite states keep
    theirs (measured against a hand calculation)."""
    ref = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    val = ref + np.array([[1e-12, 0.0], [0.0, 0.0], [0.0, 0.0]])
    val[1, 0] = bad
    both = ref.copy()
    both[2, 1] = bad
    for a, b in ((val, ref), (ref, val), (both, both)):
        abs_err, rel = scaled_error(a, b)
        bad_state = 1 if a is val or b is val else 2
        assert np.isinf(rel[bad_state]) and np.isinf(abs_err[bad_state])
        assert not np.isnan(rel).any()
    _, rel = scaled_error(val, ref)
    assert rel[0] == pytest.approx(1e-12 / 2.0, rel=1e-3) and rel[2] == 0.0


def test_an_overflowing_difference_is_infinitely_wrong_not_nan():
    big = np.array([[1e308, -1e308]])
    abs_err, rel = scaled_error(big, -big)
    assert np.isinf(rel).all() and np.isinf(abs_err).all()


def test_a_check_of_nan_against_nan_fails_validate():
    """The validation suite's check (what ``validate`` reports): NaN against NaN fails."""
    robot = cbkit.load_robot("unimate_2000")
    scen = scenarios(robot, 3, 0)[1]
    nan = np.full((3, robot.nv), np.nan)
    r = check_result(robot, "tau [test]", scen, nan, nan, "tau")
    assert not r.passed and np.isinf(r.max_rel)
    good = check_result(robot, "tau [test]", scen, np.ones((3, robot.nv)), np.ones((3, robot.nv)), "tau")
    assert good.passed and good.max_rel == 0.0


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
@pytest.mark.parametrize("command", ["compare", "baseline"])
def test_non_finite_gravity_is_refused_naming_the_option(tmp_path, command, value):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(ARM)
    args = [command, urdf, f"--gravity={value}"] + (["-o", tmp_path / "b.json"] if command == "baseline" else [])
    _one_line_error(cli(args), "--gravity", value.lstrip("-"))
    assert not (tmp_path / "b.json").exists()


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


# ----------------------------------------------------------------------------- item 2


@pytest.fixture(scope="module")
def t3_baseline(tmp_path_factory) -> tuple:
    """A baseline of the T3 at 3 seeded states: (its path, its parsed record)."""
    path = tmp_path_factory.mktemp("baseline") / "t3.json"
    r = cli(["baseline", "cincinnati_t3", "-o", path, "--states", "3"])
    assert r.returncode == 0, r.stderr
    return path, json.loads(path.read_text())


def _nan_tau(d):
    d["results"]["tau"] = [[float("nan")] * len(row) for row in d["results"]["tau"]]


def _inf_M(d):
    d["results"]["mass_matrix"][1][2][3] = float("inf")


def _short_tau(d):
    d["results"]["tau"] = [row[:-1] for row in d["results"]["tau"]]


def _short_M(d):
    d["results"]["mass_matrix"] = d["results"]["mass_matrix"][:-1]


def _set(key, value):
    def edit(d):
        d[key] = value
    return edit


#: the issue's reproducers: (edit of the record, or text edit, words the one line must hold)
CORRUPT = {
    "tau all NaN": (_nan_tau, ("results.tau", "[0, 0]", "nan")),
    "M holds Infinity": (_inf_M, ("results.mass_matrix", "[1, 2, 3]", "inf")),
    "tau of the wrong shape": (_short_tau, ("results.tau", "shape")),
    "M of too few states": (_short_M, ("results.mass_matrix", "shape")),
    "model is a string": (_set("model", "x"), ("'model'", "'x'")),
    "results is a number": (_set("results", 5), ("'results'", "5")),
    "engines is a list": (_set("engines", [1]), ("'engines'", "[1]")),
}


def _deep(text: str) -> str:
    return text.rstrip()[:-1] + ', "deep": ' + "[" * 100_000 + "]" * 100_000 + "}\n"


CORRUPT["deeply nested"] = (_deep, ("nested",))


def _tau_1e400(text: str) -> str:
    head, tail = text.split('"tau": [', 1)
    row_start = tail.index("[") + 1
    first_end = tail.index(",", row_start)
    return head + '"tau": [' + tail[:row_start] + "1e400" + tail[first_end:]


CORRUPT["tau holds 1e400"] = (_tau_1e400, ("results.tau", "[0, 0]", "inf"))


@pytest.mark.parametrize("case", sorted(CORRUPT))
def test_a_corrupt_baseline_is_one_line_exit_2(t3_baseline, tmp_path, case):
    """Before: the NaN, Infinity and 1e400 baselines said "unchanged", exit 0; the wrong
    shapes "moved" (the chain changed), exit 1; model/results/engines and the deep
    nesting an internal error."""
    path, record = t3_baseline
    edit, words = CORRUPT[case]
    bad = tmp_path / "bad.json"
    if edit in (_tau_1e400, _deep):
        bad.write_text(edit(path.read_text()))
    else:
        d = json.loads(json.dumps(record))
        edit(d)
        bad.write_text(json.dumps(d))
    r = cli(["check", bad])
    _one_line_error(r, str(bad), *words)
    assert "unchanged" not in r.stdout


def test_the_unedited_baseline_is_unchanged(t3_baseline):
    """The control: the fixture's own file passes (so the corrupt ones fail for their edit)."""
    path, _ = t3_baseline
    r = cli(["check", path])
    assert r.returncode == 0 and "unchanged" in r.stdout, (r.stdout, r.stderr)


def test_the_pytest_assertion_refuses_a_corrupt_baseline(t3_baseline, tmp_path):
    from cbkit.validation.testing import assert_dynamics_unchanged

    path, record = t3_baseline
    d = json.loads(json.dumps(record))
    _nan_tau(d)
    bad = tmp_path / "nan.json"
    bad.write_text(json.dumps(d))
    with pytest.raises(AssertionError, match="corrupt baseline: 'results.tau'"):
        assert_dynamics_unchanged("cincinnati_t3", bad)
    assert_dynamics_unchanged("cincinnati_t3", path)  # the control passes


def _numbers_in(node, where=()):
    """Every (path, value) of a number in a JSON tree."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _numbers_in(v, where + (k,))
    elif isinstance(node, list):
        for k, v in enumerate(node):
            yield from _numbers_in(v, where + (k,))
    elif type(node) in (int, float):
        yield where, node


def _nodes_in(node, where=()):
    yield where, node
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _nodes_in(v, where + (k,))
    elif isinstance(node, list):
        for k, v in enumerate(node):
            yield from _nodes_in(v, where + (k,))


def _put(tree, where, value):
    node = tree
    for k in where[:-1]:
        node = node[k]
    node[where[-1]] = value


#: stored arrays: a number or a shape changed there must never check as unchanged
_ARRAYS = ("q", "qd", "qdd", "results")


def _fuzzed(record: dict, text: str, rng: np.random.Generator, kind: str) -> tuple[str, bool]:
    """One seeded mutation of a baseline: (its text, whether it must be refused)."""
    d = json.loads(json.dumps(record))
    if kind == "truncation":
        return text[: int(rng.integers(1, len(text) - 2))], True
    if kind == "non-finite":
        numbers = list(_numbers_in(d))
        where, _ = numbers[int(rng.integers(len(numbers)))]
        token = ["NaN", "Infinity", "-Infinity", "1e400", "-1e999"][int(rng.integers(5))]
        _put(d, where, "@@")
        return json.dumps(d).replace('"@@"', token), True  # anywhere: a stored number must be finite
    if kind == "type swap":
        nodes = [n for n in _nodes_in(d) if n[0]]
        where, old = nodes[int(rng.integers(len(nodes)))]
        swap = ["1.5", True, None, {"a": 1}, [], [1, 2], 7, "text"][int(rng.integers(8))]
        _put(d, where, swap)
        number_for_number = type(old) in (int, float) and type(swap) in (int, float)  # a changed value: may move
        return json.dumps(d), where[0] in _ARRAYS and not number_for_number
    # shape: a row or an entry of a stored array dropped or duplicated
    lists = [n for n in _nodes_in(d) if n[0] and n[0][0] in _ARRAYS and isinstance(n[1], list) and n[1]]
    where, node = lists[int(rng.integers(len(lists)))]
    k = int(rng.integers(len(node)))
    _put(d, where, node[:k] + node[k + 1:] if rng.random() < 0.5 else node + [node[k]])
    return json.dumps(d), True


@pytest.mark.parametrize("kind", ["truncation", "non-finite", "type swap", "shape"])
def test_fuzzed_baselines_never_pass_a_corrupt_value(t3_baseline, tmp_path, kind):
    """30 seeded mutations per kind: no traceback ever; a refusal is one line, exit 2,
    naming the file; a non-finite stored value, a truncation, a changed shape or a
    non-number in a stored array is always refused (never "unchanged", never "moved")."""
    path, record = t3_baseline
    text = path.read_text()
    rng = np.random.default_rng({"truncation": 1, "non-finite": 2, "type swap": 3, "shape": 4}[kind])
    refused = 0
    for trial in range(30):
        mutated, must_refuse = _fuzzed(record, text, rng, kind)
        bad = tmp_path / f"fuzz{trial}.json"
        bad.write_text(mutated)
        r = cli(["check", bad])
        assert "Traceback" not in r.stderr and "internal error" not in r.stderr, (trial, r.stderr)
        assert r.returncode in (0, 1, 2), (trial, r.returncode)
        if r.returncode == 2:
            refused += 1
            assert r.stderr.count("\n") == 1 and str(bad) in r.stderr, (trial, r.stderr)
        if must_refuse:
            assert r.returncode == 2 and "unchanged" not in r.stdout, (trial, mutated[:300], r.stdout[-300:], r.stderr)
    assert refused >= (30 if kind != "type swap" else 1)


# ----------------------------------------------------------------------------- item 6


def _scaled(robot: cbkit.Robot, s: float, heavier: int | None = None, longer: int | None = None) -> cbkit.Robot:
    """The robot scaled by ``s`` in length (masses by s^3, inertias by s^5: the same
    density), link ``heavier`` of twice its mass, joint ``longer``'s h 1e-6 longer
    (relative)."""
    import dataclasses

    from cbkit.model import JointType

    joints = []
    for i, j in enumerate(robot.joints):
        kw = dict(h=j.h * s * (1 + 1e-6 if i == longer else 1), r=j.r * s, a=j.a * s)
        if j.type is JointType.P and j.limits is not None:
            kw["limits"] = tuple(v * s for v in j.limits)
        joints.append(dataclasses.replace(j, **kw))
    links = [dataclasses.replace(l, mass=l.mass * s**3 * (2 if i == heavier else 1), inertia=tuple(v * s**5 for v in l.inertia),
                                 com=None if l.com is None else tuple(c * s for c in l.com))
             for i, l in enumerate(robot.links)]
    return dataclasses.replace(robot, joints=tuple(joints), links=tuple(links), payload=robot.payload * s**3)


@pytest.mark.parametrize("s", [1.0, 1e-4, 1e-6])
def test_diff_of_a_scaled_t3_sees_a_doubled_mass(tmp_path, s):
    """The issue's reproducer: a T3 scaled by 1e-4 or 1e-6 with link 3's mass doubled
    said "identical", exit 0 (thresholds absolute: 1e-9 kg, 1e-9 m). Now judged against
    the robot's own magnitudes: one parameter differs (link 3's mass), exit 1; tau
    moves by far more than the tolerance relative to the robot's floor."""
    from cbkit.robotfile import write_robot
    from cbkit.validation.diff import diff_robots

    t3 = cbkit.load_robot("cincinnati_t3")
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    write_robot(_scaled(t3, s), a)
    write_robot(_scaled(t3, s, heavier=2), b)
    r = cli(["diff", a, b, "--states", "20"])
    assert r.returncode == 1 and "1 parameter(s) differ" in r.stdout.splitlines()[0], r.stdout[:300]
    row3 = next(line for line in r.stdout.splitlines() if line.startswith("| 3 |"))
    assert f"**{6.8 * s**3:.6g} -> {13.6 * s**3:.6g}**" in row3
    same = cli(["diff", a, a, "--states", "20"])
    assert same.returncode == 0 and "identical" in same.stdout.splitlines()[0]
    d = diff_robots(_scaled(t3, s), _scaled(t3, s, heavier=2), states=20)
    assert d.tau_relative > 1e-3 and d.ee_relative == 0.0  # a mass moves tau, not the end effector


@pytest.mark.parametrize("s", [1e-4, 1e-6])
def test_diff_sees_a_relative_length_change_of_a_small_robot(s):
    """h of joint 1 longer by 1e-6 of itself: 1.5e-10 m at s = 1e-4, below the old
    absolute 1e-9 m, yet 1e-6 of the robot's own length."""
    from cbkit.validation.diff import diff_robots

    t3 = cbkit.load_robot("cincinnati_t3")
    d = diff_robots(_scaled(t3, s), _scaled(t3, s, longer=0), states=10)
    assert not d.identical and d.changed == 2  # h, and link 1's centre of mass (mu h) with it
    assert d.rows[0][6][1] and not d.rows[1][6][1]  # the h cell of joint 1 is the one marked
    assert d.ee_relative > 1e-8


def test_a_diff_that_moves_tau_is_not_identical_even_without_a_changed_cell():
    from cbkit.validation.diff import RobotDiff

    base = dict(header=(), rows=(), changed=0, ee_change=0.0, tau_change=np.zeros(1), variables=("x",), states=1,
                note="", ee_relative=0.0)
    assert RobotDiff(**base, tau_relative=0.0).identical
    assert not RobotDiff(**base, tau_relative=1e-6).identical
    assert not RobotDiff(**base, tau_relative=float("nan")).identical


@pytest.mark.parametrize("argv, option", [(["--states", "0"], "--states"), (["--states", "-3"], "--states"),
                                          (["--seed", "-1"], "--seed")])
def test_diff_refuses_a_bad_number_in_one_line(argv, option):
    _one_line_error(cli(["diff", "cincinnati_t3", "cincinnati_t3"] + argv), option)


# ----------------------------------------------------------------------------- item 10


def test_report_files_replace_a_symlink_never_write_through_it(tmp_path):
    """Symbolic links placed where validate writes its figures and JUnit file, and where
    compare and diff write their reports, each to a file of the user's: every link is
    replaced by the new file, every user file keeps its bytes (the figures were written
    with a plain savefig, the JUnit file with ElementTree.write: through the link)."""
    report = tmp_path / "report"
    report.mkdir()
    names = ["tau_sweep_unimate_2000.png", "errors_unimate_2000.png", "pose_unimate_2000.png", "summary.json",
             "report.md", "report.html"]
    victims = {}
    for name in names + ["junit.xml"]:
        victim = tmp_path / f"precious_{name}"
        victim.write_bytes(b"the user's own bytes\n")
        link = (report / name) if name != "junit.xml" else (tmp_path / name)
        link.symlink_to(victim)
        victims[link] = victim
    r = cli(["validate", "unimate_2000", "--states", "2", "--engines", "pinocchio", "--no-progress",
             "--report", report, "--junit", tmp_path / "junit.xml"])
    assert r.returncode == 0, (r.stdout[-1500:], r.stderr)
    for link, victim in victims.items():
        assert victim.read_bytes() == b"the user's own bytes\n", link
        assert link.is_file() and not link.is_symlink(), link
    assert (report / names[0]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "junit.xml").read_text().startswith("<?xml") and "<testsuites" in (tmp_path / "junit.xml").read_text()


def test_compare_and_diff_reports_replace_a_symlink(tmp_path):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(ARM)
    out = tmp_path / "out"
    out.mkdir()
    victims = []
    for name in ("compare.md", "compare.json", "diff.md", "diff.html"):
        victim = tmp_path / f"precious_{name}"
        victim.write_text("mine\n")
        (out / name).symlink_to(victim)
        victims.append(victim)
    assert cli(["compare", urdf, "--states", "2", "--engines", "pinocchio", "--report", out]).returncode == 0
    assert cli(["diff", "cincinnati_t3", "cincinnati_t3", "--states", "2", "--report", out]).returncode == 0
    assert all(v.read_text() == "mine\n" for v in victims)
    assert all((out / n).is_file() and not (out / n).is_symlink() for n in ("compare.md", "diff.html"))


# ----------------------------------------------------------------------------- item 8


def _robot_file(tmp_path, name_line: str) -> str:
    from importlib import resources

    text = (resources.files("cbkit.robots") / "unimate_2000.toml").read_text()  # the source tree's or a wheel's
    lines = [name_line if line.startswith("name = ") else line for line in text.splitlines()]
    path = tmp_path / "robot.toml"
    path.write_text("\n".join(lines) + "\n")
    return str(path)


#: URDFs that ended the process inside Drake (C++ abort, exit 1, no report), and what the
#: adapter now says it changed for Drake
DRAKE_ABORTS = {
    "robot named ''": (ARM.replace('<robot name="arm">', '<robot name="">'), "given the name 'unnamed_robot'"),
    "negative velocity limit": (ARM.replace('velocity="1"', 'velocity="-1"', 1), "negative velocity limits removed"),
    "reversed limits": (ARM.replace('lower="-3" upper="3"', 'lower="3" upper="-3"'), "lower > upper removed"),
    "reversed prismatic limits": (ARM.replace('type="revolute"><parent link="l1"', 'type="prismatic"><parent link="l1"')
                                  .replace('lower="-2" upper="2"', 'lower="2" upper="-2"'), "lower > upper removed"),
}


def test_raw_drake_still_aborts_on_an_unnamed_robot():
    """The reason for the adapter's pre-check (one subprocess, as it ends its process):
    Drake's own parser ends the process on a robot named "" (its C++ check fails; no
    Python exception). Should a Drake release fix it, this fails and the workaround can go."""
    import subprocess
    import sys

    code = ("import sys; from pydrake.multibody.parsing import Parser; from pydrake.multibody.plant import MultibodyPlant; "
            "plant = MultibodyPlant(0.0); Parser(plant).AddModelsFromString(sys.stdin.read(), 'urdf'); print('survived')")
    r = subprocess.run([sys.executable, "-c", code], input=DRAKE_ABORTS["robot named ''"][0], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode != 0 and "survived" not in r.stdout, (r.returncode, r.stdout)
    assert "Failure at" in r.stderr and "name.empty()" in r.stderr, r.stderr[-500:]


@pytest.mark.parametrize("case", sorted(DRAKE_ABORTS))
@pytest.mark.parametrize("options", [[], ["--tip", "l2"], ["--keep-joint-dynamics"], ["--as-loaded"]])
def test_compare_of_a_file_drake_aborted_on(tmp_path, case, options):
    text, setting = DRAKE_ABORTS[case]
    urdf = tmp_path / "file.urdf"
    urdf.write_text(text)
    r = cli(["compare", urdf, "--states", "3", "--engines", "drake,pinocchio"] + options)
    # a report, never a crash: 2 where cbkit (a party) refuses the file (a negative velocity limit)
    assert r.returncode in (0, 1, 2) and r.stdout.startswith("# "), (r.returncode, r.stderr)
    assert setting in r.stdout
    assert "cbkit vs drake" in r.stdout or "drake vs pinocchio" in r.stdout or "pinocchio could not load" in r.stdout


@pytest.mark.parametrize("name_line, drake_setting", [('name = ""', "given the name 'unnamed_robot'"),
                                                      ('name = "a &amp; b <c> &#0; &lt;"', None)])
def test_validate_of_a_robot_file_drake_aborted_on(tmp_path, name_line, drake_setting):
    """``validate`` of a robot file named "" (Drake aborted the process) or holding XML
    entities in its name: the run reports; or the file is refused in one line (an empty
    name may be refused when the robot file is read)."""
    path = _robot_file(tmp_path, name_line)
    r = cli(["validate", path, "--states", "2", "--engines", "drake", "--no-progress", "--report", tmp_path / "report"])
    if r.returncode == 2:
        _one_line_error(r, path)
        return
    assert r.returncode == 0, (r.stdout[-1500:], r.stderr)
    summary = json.loads((tmp_path / "report" / "summary.json").read_text())
    assert "drake" in json.dumps(summary)
    if drake_setting:
        assert drake_setting in (tmp_path / "report" / "report.md").read_text()


def test_a_crash_in_the_worker_is_an_error_and_the_next_call_gets_a_new_worker():
    import os

    from cbkit.errors import EngineError
    from cbkit.validation.engines.isolated import run_isolated, worker_pid

    first = run_isolated(os.getpid)
    assert first != os.getpid() and worker_pid() == first
    with pytest.raises(EngineError, match=r"drake: x.urdf: engine crashed: SIGABRT \(signal 6\)"):
        run_isolated(os.abort, what="drake: x.urdf")
    assert worker_pid() is None
    second = run_isolated(os.getpid)
    assert second not in (first, os.getpid())
    with pytest.raises(EngineError, match="ZeroDivisionError"):  # an exception is an error, the worker lives on
        run_isolated(divmod, 1, 0)
    assert worker_pid() == second


def _isolated_negations(k):
    """A forked pool worker's calls to the worker process: its answers and the worker's pid."""
    from operator import neg

    from cbkit.validation.engines.isolated import run_isolated, worker_pid

    return [run_isolated(neg, 100 * k + i) for i in range(40)], worker_pid()


def test_forked_processes_do_not_share_the_worker():
    """A process forked after the worker started (a ``compare --jobs`` pool's worker)
    starts a worker of its own: sharing the parent's socket crossed the replies (each
    process read answers meant for another; a CI run saw Drake "crash" with status 0)."""
    import multiprocessing
    import os

    from cbkit.validation.engines.isolated import run_isolated, worker_pid

    parent = run_isolated(os.getpid)
    with multiprocessing.get_context("fork").Pool(2) as pool:
        results = pool.map(_isolated_negations, range(4))
    for k, (answers, pid) in enumerate(results):
        assert answers == [-(100 * k + i) for i in range(40)], k
        assert pid not in (None, parent)
    assert worker_pid() == parent and run_isolated(os.getpid) == parent
@pytest.fixture
def drake_crashes(monkeypatch):
    """Every Drake pre-check aborts its worker for real (SIGABRT), as an unknown C++
    abort of Drake's would."""
    import os

    from cbkit.validation.engines import isolated

    real = isolated.run_isolated
    monkeypatch.setattr(isolated, "run_isolated", lambda fn, *args, what="engine": real(os.abort, what=what))


def test_compare_where_drake_crashes_costs_its_row(tmp_path, drake_crashes):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(ARM)
    r = cli(["compare", urdf, "--states", "3", "--engines", "pinocchio,drake,mujoco", "--tip", "l2"])
    assert r.returncode == 2, r.stderr  # not compared by drake: exit 2, never 0
    assert r.stdout.startswith(f"# {urdf}: NOT COMPARED by drake (the 3 other parties agree)")
    assert "drake could not load it**: drake: " in r.stdout and "engine crashed: SIGABRT" in r.stdout
    assert "| cbkit vs pinocchio |" in r.stdout and "| pinocchio vs mujoco |" in r.stdout


def test_validate_where_drake_crashes_costs_its_row(tmp_path, drake_crashes):
    r = cli(["validate", "unimate_2000", "--states", "2", "--engines", "pinocchio,drake", "--no-progress",
             "--report", tmp_path / "report"])
    assert r.returncode == 1, r.stderr
    failed = [line for line in r.stdout.splitlines() if line.startswith("FAILED: Unimate 2000")]
    assert len(failed) == 1 and "drake failed: drake: " in failed[0] and "engine crashed: SIGABRT" in failed[0], failed
    probes = [line for line in r.stdout.splitlines() if line.startswith("FAILED: probe")]
    assert probes and all("drake refused it" in line and "engine crashed" in line for line in probes)
    assert "Unimate 2000  pinocchio" in r.stdout and (tmp_path / "report" / "report.md").exists()  # its matrix row


def test_an_engine_failing_mid_run_costs_its_row(tmp_path, monkeypatch):
    """An engine query that raises (after loading) is one failed row of validate and one
    refused engine of compare; the other parties are still compared."""
    from cbkit.errors import EngineError
    from cbkit.validation.engines.mujoco_engine import MujocoEngine

    def broken(self, q):
        raise EngineError("mujoco: mass matrix failed")

    monkeypatch.setattr(MujocoEngine, "mass_matrix", broken)
    r = cli(["validate", "unimate_2000", "--states", "2", "--engines", "pinocchio,mujoco", "--no-progress",
             "--report", tmp_path / "report"])
    failed = [line for line in r.stdout.splitlines() if line.startswith("FAILED: Unimate 2000")]
    assert r.returncode == 1 and len(failed) == 1 and "mujoco failed: mujoco: mass matrix failed" in failed[0], failed
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(ARM)
    c = cli(["compare", urdf, "--states", "3", "--engines", "pinocchio,mujoco"])
    assert c.returncode == 2 and "mujoco could not load it**: mujoco: mass matrix failed" in c.stdout  # not compared
    assert "| cbkit vs pinocchio |" in c.stdout


def test_an_entity_declared_in_the_dtd_is_one_line_not_an_internal_error(tmp_path):
    """``<robot name="&e;">`` with ``<!ENTITY e "">``: the safe parser resolves no entity;
    the copy the engines read was re-parsed without its DTD (internal error). Now one line
    naming the file (the last line: yourdfpy's own prints before it are the converters')."""
    urdf = tmp_path / "entity.urdf"
    urdf.write_text('<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY e "">]>\n'
                    + ARM.replace('<robot name="arm">', '<robot name="&e;">'))
    r = cli(["compare", urdf, "--states", "2", "--engines", "pinocchio,drake"])
    last = r.stderr.strip().splitlines()[-1]
    assert r.returncode == 2 and "internal error" not in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert str(urdf) in last and "entity" in last


def test_a_baseline_with_a_non_finite_value_is_never_written(t3_baseline, tmp_path):
    from cbkit.validation.regression import BaselineError, write_baseline_file

    _, record = t3_baseline
    d = json.loads(json.dumps(record))
    d["results"]["moments"][0][1][2] = float("nan")
    with pytest.raises(BaselineError, match=r"not written: 'results.moments\[0\]\[1\]\[2\]' is nan"):
        write_baseline_file(tmp_path / "nan.json", d)
    assert not (tmp_path / "nan.json").exists()
    assert json.loads(write_baseline_file(tmp_path / "ok.json", record).read_text()) == record
