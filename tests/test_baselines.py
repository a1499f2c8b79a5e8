"""Regression baselines (cbkit.validation.regression): the stored ones hold, a perturbed one
is caught, a corrupt or non-finite one is refused in one line and never written, and two
robot files of one name keep their own."""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pytest

import cbkit
from cbkit.cli import main
from cbkit.validation.baselines import check_baseline, default_baseline_dir
from cbkit.validation.regression import QUANTITIES
from tests.helpers import BUNDLED, t3_text, cli, refused_in_one_line


@pytest.mark.parametrize("name", BUNDLED)
def test_stored_baseline_holds(name):
    results = check_baseline(name, cbkit.load_robot(name))
    assert [r.check for r in results] == [f"baseline: {q}" for q in QUANTITIES]
    assert all(r.passed for r in results), [(r.check, r.max_rel) for r in results if not r.passed]


def test_perturbed_baseline_is_caught(tmp_path, capsys):
    shutil.copy(default_baseline_dir() / "cincinnati_t3.json", tmp_path / "cincinnati_t3.json")
    data = json.loads((tmp_path / "cincinnati_t3.json").read_text())
    data["results"]["tau"][10][2] *= 1.0 + 1e-6
    (tmp_path / "cincinnati_t3.json").write_text(json.dumps(data))
    status = main(["validate", "cincinnati_t3", "--states", "10", "--check-baseline", "--baseline-dir", str(tmp_path),
                   "--report", str(tmp_path / "r"), "--no-progress"])
    assert status == 1
    out = capsys.readouterr().out
    assert "FAILED: Cincinnati Milacron T3 / baseline: tau / sweep (baseline cincinnati_t3.json)" in out
    assert "worst state #10" in out
    assert "baseline: forces" not in [line.split(" / ")[1] for line in out.splitlines() if line.startswith("FAILED")]


def test_missing_baseline_fails(tmp_path):
    results = check_baseline("cincinnati_t3", cbkit.load_robot("cincinnati_t3"), tmp_path)
    assert len(results) == 1 and not results[0].passed and results[0].check == "baseline: no such baseline"


def test_truncated_baseline_is_reported_as_corrupt(tmp_path):
    text = (default_baseline_dir() / "cincinnati_t3.json").read_text()
    (tmp_path / "cincinnati_t3.json").write_text(text[: len(text) // 2])
    results = check_baseline("cincinnati_t3", cbkit.load_robot("cincinnati_t3"), tmp_path)
    assert len(results) == 1 and not results[0].passed and results[0].check.startswith("baseline: corrupt baseline")


def test_update_never_writes_into_the_package(tmp_path, monkeypatch, capsys):
    before = {p.name: p.stat().st_mtime_ns for p in default_baseline_dir().iterdir()}
    monkeypatch.chdir(tmp_path)
    assert main(["validate", "ibm_7576_scara", "--states", "3", "--update-baseline", "--report", "r", "--no-progress"]) == 0
    assert (tmp_path / "cbkit-baselines" / "ibm_7576_scara.json").is_file()
    assert {p.name: p.stat().st_mtime_ns for p in default_baseline_dir().iterdir()} == before
    assert main(["validate", "ibm_7576_scara", "--check-baseline", "--update-baseline", "--no-progress"]) == 2
    assert "choose one" in capsys.readouterr().err


def test_update_baseline_writes_and_then_holds(tmp_path, capsys):
    assert main(["validate", "ibm_7576_scara", "--states", "5", "--update-baseline", "--baseline-dir", str(tmp_path),
                 "--report", str(tmp_path / "r"), "--no-progress"]) == 0
    data = json.loads((tmp_path / "ibm_7576_scara.json").read_text())
    assert data["cbkit"] == cbkit.__version__ and data["states"]["kind"] == "sweep" and data["format"] == "cbkit-baseline/1"
    assert all(r.passed for r in check_baseline("ibm_7576_scara", cbkit.load_robot("ibm_7576_scara"), tmp_path))


def test_a_renamed_variable_of_a_bundled_robot_fails_its_baseline(tmp_path):
    """No stored number moves when a variable is renamed; the names are compared all the same."""
    robot = cbkit.load_robot("ibm_7576_scara")
    shutil.copy(default_baseline_dir() / "ibm_7576_scara.json", tmp_path / "ibm_7576_scara.json")
    data = json.loads((tmp_path / "ibm_7576_scara.json").read_text())
    data["variables"][1] = "shoulder"
    data["structure"][2]["limits"][0][1] = 0.3
    (tmp_path / "ibm_7576_scara.json").write_text(json.dumps(data))
    results = check_baseline("ibm_7576_scara", robot, tmp_path)
    failed = [r.check for r in results if not r.passed]
    assert failed == ["baseline: the model is not the baseline's: joint joint3: limits [[0.0, 0.3]] -> [[0.0, 0.25]]; "
                      "variable shoulder is now theta2"], failed
    assert all(r.passed for r in results if r.check.startswith("baseline: ") and r.check[10:] in QUANTITIES)


def test_check_baseline_file_names_what_moved(tmp_path):
    from cbkit.validation.regression import baseline_record, check_baseline_file, write_baseline_file

    robot = cbkit.load_robot("ibm_7576_scara")
    path = write_baseline_file(tmp_path / "scara.json", baseline_record(robot, states=3, seed=1))
    same = check_baseline_file(path, robot)
    assert not same.moved and same.same_model and max(same.errors.values()) < 1e-12
    assert same.path == str(path)
    heavier = dataclasses.replace(robot, links=robot.links[:3] + (dataclasses.replace(robot.links[3], mass=3.0),))
    moved = check_baseline_file(path, heavier)
    assert not moved.same_model and any("differs" in n for n in moved.notes)
    names = {m.quantity for m in moved.moved}
    assert "tau" in names and not any(n.startswith(("frames", "positions")) for n in names)  # kinematics unchanged
    tau = next(m for m in moved.moved if m.quantity == "tau")
    assert tau.error > 1e-3 and tau.old != tau.new and np.isfinite([tau.old, tau.new]).all()


def test_two_robot_files_of_one_name_keep_their_own_baselines_and_figures(tmp_path, capsys):
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
    text = t3_text()
    (tmp_path / "a" / "arm.toml").write_text(text)
    (tmp_path / "b" / "arm.toml").write_text(text.replace("payload = 25.0", "payload = 5.0"))
    files = [str(tmp_path / f / "arm.toml") for f in ("a", "b")]
    base = tmp_path / "baselines"
    assert main(["validate", *files, "--update-baseline", "--baseline-dir", str(base), "--states", "2",
                 "--engines", "pinocchio", "--no-progress", "--report", str(tmp_path / "r")]) == 0
    assert len(list(base.glob("arm-*.json"))) == 2
    assert (tmp_path / "r" / "tau_sweep_arm.png").is_file() and (tmp_path / "r" / "tau_sweep_arm-2.png").is_file()
    assert main(["validate", *files, "--check-baseline", "--baseline-dir", str(base), "--states", "2",
                 "--engines", "pinocchio", "--no-progress", "--report", str(tmp_path / "r")]) == 0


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
    refused_in_one_line(r, str(bad), *words)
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


def test_a_baseline_with_a_non_finite_value_is_never_written(t3_baseline, tmp_path):
    from cbkit.validation.regression import BaselineError, write_baseline_file

    _, record = t3_baseline
    d = json.loads(json.dumps(record))
    d["results"]["moments"][0][1][2] = float("nan")
    with pytest.raises(BaselineError, match=r"not written: 'results.moments\[0\]\[1\]\[2\]' is nan"):
        write_baseline_file(tmp_path / "nan.json", d)
    assert not (tmp_path / "nan.json").exists()
    assert json.loads(write_baseline_file(tmp_path / "ok.json", record).read_text()) == record
