"""Hostile input: regression tests for the wrong answers and runaway searches found by
trying cbkit as a hostile user would (damaged URDFs, impossible mass properties)."""

from __future__ import annotations

import os
import subprocess
import warnings

from pathlib import Path

import numpy as np
import pytest

import cbkit
from cbkit.cli import main
from cbkit.converters.example_robots import example_robot_urdf
from cbkit.converters.urdf import from_urdf, to_urdf, frame_link_name
from cbkit.errors import CBKitWarning, RobotFileError, URDFImportError
from cbkit.validation.suite import urdf_checks
from tests.helpers import ARM
from cbkit.validation.urdf_ref import UrdfReference



@pytest.mark.filterwarnings("ignore::cbkit.errors.CBKitWarning")
def test_massless_inertia_is_kept_not_dropped():
    """bolt.urdf (example-robot-data), tip FL_FOOT: the foot has mass 0 and an inertia.
    Dropping it failed validation against Pinocchio on the original file at 3e-6."""
    path = example_robot_urdf("bolt_description/robots/bolt.urdf")
    with pytest.warns(CBKitWarning, match="FL_FOOT.*mass 0 with a non-zero inertia") as record:
        ref = UrdfReference(str(path), None, "FL_FOOT")
    assert {str(w.message).split("'")[1] for w in record} <= {"FL_FOOT", "FR_FOOT"}
    results = urdf_checks(ref, states=30)
    assert all(r.passed for r in results), [(r.check, r.max_rel) for r in results if not r.passed]
    assert max(r.max_rel for r in results) < 1e-12


@pytest.mark.parametrize("cut", [0.3, 0.5, 0.8, 0.95])
def test_a_cut_urdf_is_an_error_not_a_shorter_robot(tmp_path, capsys, cut):
    text = ARM[: int(len(ARM) * cut)]
    with pytest.raises(URDFImportError, match="not well-formed XML"):
        from_urdf(text)
    path = tmp_path / "cut.urdf"
    path.write_text(text)
    assert main(["import-urdf", str(path), "-o", str(tmp_path / "cut.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and not (tmp_path / "cut.toml").exists()


@pytest.mark.parametrize("text, match", [
    (ARM + "garbage", "not well-formed"),
    (ARM + ARM, "not well-formed"),
    (ARM.replace('name="arm"', 'name="&undefined;"'), "not well-formed"),
    (ARM.replace('<child link="l2"/>', '<child link="l1"/>'), "two parent joints"),
    (ARM.replace('<joint name="j2"', '<joint name="j1"'), "joint 'j1' is defined twice"),
    (ARM.replace('<link name="l2">', '<link name="l1">'), "link 'l1' is defined twice"),
    (ARM.replace('<child link="l2"/>', '<child link="nowhere"/>'), "does not exist"),
])
def test_damaged_or_non_tree_urdf_is_refused(text, match):
    with pytest.raises(URDFImportError, match=match):
        from_urdf(text)


def test_a_cycle_is_refused_at_once():
    """A joint that is its own parent, or a loop beside the tree, made the chain search
    grow without bound (MemoryError after ~55 s)."""
    loop = ARM.replace("</robot>", '''<link name="a"/><link name="b"/>
      <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
      <joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint></robot>''')
    with pytest.raises(URDFImportError, match="not connected to the root"):
        from_urdf(loop, tip_link="b")
    self_loop = ARM.replace("</robot>", '''<link name="c"/>
      <joint name="cc" type="fixed"><parent link="c"/><child link="c"/></joint></robot>''')
    with pytest.raises(URDFImportError, match="not connected to the root"):
        from_urdf(self_loop)


def test_urdf_inertia_breaking_the_triangle_inequality_imports_with_a_warning():
    text = ARM.replace('ixx="0.002" iyy="0.01" izz="0.01"', 'ixx="0.001" iyy="0.001" izz="0.05"')
    with pytest.warns(CBKitWarning, match="link 'l2'.*triangle inequality"):
        robot = from_urdf(text)
    moments = np.linalg.eigvalsh(robot.links[-1].inertia_matrix)  # kept as given (in the C-B body axes)
    np.testing.assert_allclose(moments, [0.001, 0.001, 0.05], atol=1e-15)


def _toml(robot, **link_or_joint):
    text = cbkit.robot_to_toml(robot)
    for old, new in link_or_joint.values():
        assert old in text
        text = text.replace(old, new, 1)
    return text


@pytest.mark.parametrize("old, new, key", [
    ("mass = 1.4", "mass = 0.0", "joint 1, key 'inertia'"),             # inertia without mass
    ("inertia = [\n    2.0,\n    2.0,", "inertia = [\n    0.1,\n    0.1,", "joint 1, key 'inertia'"),  # 0.1 + 0.1 < 0.634
    ("theta = 45.0", "theta = 95.0", "joint 2, key 'theta'"),           # reference outside 0/90
])
def test_robot_file_with_impossible_mass_properties_or_reference(old, new, key):
    text = _toml(cbkit.load_robot("cincinnati_t3"), edit=(old, new))
    with pytest.raises(RobotFileError, match=key):
        cbkit.robot_from_toml(text, "t3.toml")


def test_round_trip_of_a_massless_inertia_through_urdf():
    robot = cbkit.random_robot(3, types="RP")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CBKitWarning)
        link = robot.links[0]
        massless = cbkit.Robot(robot.name, robot.joints,
                               (cbkit.Link(mass=0.0, inertia=link.inertia, mu=None, com=(0.0, 0.0, 0.0)),) + robot.links[1:])
        again = from_urdf(to_urdf(massless), tip_link=frame_link_name(massless.n + 1), gravity=massless.gravity)
    rng = np.random.default_rng(0)
    q = rng.uniform(massless.limits[:, 0], massless.limits[:, 1], (20, massless.dof))
    qd, qdd = rng.normal(size=q.shape), rng.normal(size=q.shape)
    np.testing.assert_allclose(cbkit.inverse_dynamics(again, q, qd, qdd).tau,
                               cbkit.inverse_dynamics(massless, q, qd, qdd).tau, rtol=1e-10, atol=1e-10)


def _t3_text():
    from importlib import resources

    return (resources.files("cbkit.robots") / "cincinnati_t3.toml").read_text()


@pytest.mark.parametrize("old, new, message", [
    ("mass = 1.4", "mass = 1" + "0" * 400, "joint 1, key 'mass': must be finite"),     # an int beyond any float
    ("mass = 1.4", "mass = " + "[" * 5000 + "]" * 5000, "nested too deeply"),
    ("h = 1.5", "h = 1e308", "joint 1, key 'h': |1e+308| exceeds"),                    # every output would be inf
    ("limits = [-120.0, 120.0]", "limits = [-1e308, 1e308]", "joint 1, key 'limits'"),
    ("gravity = 9.81", "gravity = 1e308", "key 'gravity'"),
    ('name = "Cincinnati Milacron T3"', 'name = "' + "x" * 1_000_000 + '"', "key 'name': is 1000000 characters"),
])
def test_hostile_robot_files_are_one_line_errors(tmp_path, capsys, old, new, message):
    text = _t3_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    assert main(["table", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and message in err
    assert len(err) < 2000  # a 400-digit number or a 1 MB name is cut short in the message


def test_spaces_views_not_a_list(tmp_path, capsys):
    import re

    path = tmp_path / "views.toml"
    path.write_text(re.sub(r"views = \[.*?\n\]\n", "views = 5\n", _t3_text(), count=1, flags=re.S))
    assert main(["spaces", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "key 'views': must be an array" in capsys.readouterr().err


def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + _t3_text().encode())
    robot, bundled = cbkit.load_robot(path), cbkit.load_robot("cincinnati_t3")
    assert robot.joints == bundled.joints and robot.links == bundled.links


@pytest.mark.parametrize("argv, message", [
    (["validate", "--states", "0"], "--states must be at least 1"),
    (["validate", "--states", "-1"], "--states must be at least 1"),
    (["validate", "--seed", "-1"], "--seed must be >= 0"),
    (["validate", "--base", "foo"], "--base, --tip, --floating and --frame go with --urdf"),
    (["validate", "--check-baseline", "--update-baseline"], "choose one"),
    (["sweep", "cincinnati_t3", "--steps", "0"], "--steps: must be an integer >= 2, got 0"),
])
def test_cli_refuses_bad_arguments_before_any_work(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_validate_report_naming_a_file_fails_first(tmp_path, capsys):
    target = tmp_path / "report"
    target.write_text("not a folder")
    assert main(["validate", "ibm_7576_scara", "--states", "2", "--report", str(target), "--no-progress"]) == 2
    assert "is not a folder" in capsys.readouterr().err
    assert target.read_text() == "not a folder"


@pytest.mark.parametrize("edit, message", [
    (('<axis xyz="0 0 1"/>', '<axis xyz="0 1"/>'), "key 'axis' must be a non-zero finite 3-vector"),
    (('<origin xyz="0 0 0.4"/>', '<origin xyz="0 nan 0.4"/>'), "key 'origin' has a non-finite value"),
])
def test_bad_urdf_vectors_name_the_joint(tmp_path, capsys, edit, message):
    path = tmp_path / "bad.urdf"
    path.write_text(ARM.replace(*edit, 1))
    for argv in (["import-urdf", str(path), "-o", str(tmp_path / "x.toml")], ["compare", str(path)]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert message in err and str(path) in err and err.count("\n") == 1


def test_export_urdf_never_overwrites_a_foreign_file_nor_writes_through_a_link(tmp_path, capsys):
    own = tmp_path / "t3.urdf"
    assert main(["export-urdf", "cincinnati_t3", "-o", str(own)]) == 0
    assert main(["export-urdf", "cincinnati_t3", "-o", str(own)]) == 0  # its own file: replaced
    foreign = tmp_path / "mine.urdf"
    foreign.write_text("<robot name='mine'/>")
    assert main(["export-urdf", "cincinnati_t3", "-o", str(foreign)]) == 2
    assert foreign.read_text() == "<robot name='mine'/>" and "--force" in capsys.readouterr().err
    assert main(["export-urdf", "cincinnati_t3", "-o", str(foreign), "--force"]) == 0
    link = tmp_path / "link.urdf"
    link.symlink_to(own)
    before = own.read_text()
    assert main(["export-urdf", "cincinnati_t3", "-o", str(link), "--force"]) == 2
    assert own.read_text() == before and link.is_symlink()


def test_written_files_are_complete_or_absent(tmp_path, monkeypatch):
    """A write that fails half-way leaves the old file untouched and no temporary file."""
    from cbkit import files

    path = tmp_path / "robot.toml"
    cbkit.write_robot(cbkit.load_robot("cincinnati_t3"), path)
    before = path.read_text()

    def broken(fd, *args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(files.os, "fdopen", broken)
    with pytest.raises(OSError):
        cbkit.write_robot(cbkit.load_robot("ibm_7576_scara"), path)
    assert path.read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ["robot.toml"]


def test_dh_table_with_missing_columns_names_the_row():
    from cbkit.converters.dh import from_dh
    from cbkit.errors import DHTableError

    with pytest.raises(DHTableError, match="row 1: key 'a' is missing"):
        from_dh([{"type": "R"}], "modified")


def test_an_unexpected_error_is_one_line_not_a_traceback(monkeypatch, capsys):
    import cbkit.cli

    def boom(args):
        raise ZeroDivisionError("a bug")

    monkeypatch.delenv("CBKIT_DEBUG", raising=False)
    parser_func = cbkit.cli.build_parser
    monkeypatch.setattr(cbkit.cli, "build_parser", lambda: _with_func(parser_func(), "robots", boom))
    assert main(["robots"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cbkit: internal error: ZeroDivisionError: a bug") and err.count("\n") == 1


def _with_func(parser, command, func):
    for action in parser._subparsers._group_actions:
        action.choices[command].set_defaults(func=func)
    return parser


def test_validate_urdf_where_a_link_and_a_joint_share_a_name(tmp_path):
    """b1-z1.urdf (example-robot-data): buildReducedModel raised 'Several frames match the
    filter'; off-chain joints are now held at zero in the full model."""
    from cbkit.validation.run import run_validation

    path = example_robot_urdf("b1_description/urdf/b1-z1.urdf")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CBKitWarning)
        status = run_validation([], states=5, report_dir=None, progress=False, urdf=str(path), tip_link="gripperMover",
                                engines=("pinocchio",), probes=False)
    assert status == 0


def test_resource_bounds_refuse_before_allocating(tmp_path, capsys):
    text = _t3_text().replace("steps = 61", "steps = 1000000000", 1)
    path = tmp_path / "steps.toml"
    path.write_text(text)
    assert main(["table", str(path)]) == 2
    assert "key 'steps': must be an integer from 2 to 100000" in capsys.readouterr().err
    assert main(["spaces", "cincinnati_t3", "--resolution", "100000", "--revolutions", "1000", "--out", str(tmp_path)]) == 2
    assert "at most 2,000,000" in capsys.readouterr().err


def test_matrix_method_runs_in_chunks_and_equals_the_recursion(monkeypatch):
    import cbkit.dynamics

    monkeypatch.setattr(cbkit.dynamics, "_MATRIX_BYTES", 8 * (6 * 7) ** 2 * 3)  # three states a chunk
    robot = cbkit.random_robot(5, n=7)
    rng = np.random.default_rng(1)
    q = rng.uniform(robot.limits[:, 0], robot.limits[:, 1], (2, 5, robot.dof))
    qd, qdd = rng.normal(size=q.shape), rng.normal(size=q.shape)
    m = cbkit.inverse_dynamics(robot, q, qd, qdd, method="matrix")
    r = cbkit.inverse_dynamics(robot, q, qd, qdd)
    assert m.forces.shape == (2, 5, robot.n, 3)
    np.testing.assert_allclose(m.moments, r.moments, rtol=0, atol=1e-10 * max(1, np.abs(r.moments).max()))


def test_dh_table_problems_are_named(tmp_path):
    from cbkit.converters.dh import read_dh_csv
    from cbkit.errors import DHTableError

    good = "type,a,alpha,d,theta,lower,upper\nR,0.1,90,0.2,0,-90,90\n"
    cases = {
        "latin1.csv": (good.replace("R,0.1", "R,0.1").encode() + "# é\n".encode("latin-1"), "not UTF-8"),
        "dup.csv": (good.replace("type,a,", "type,type,a,").encode(), "column 'type' appears 2 times"),
        "extra.csv": (good.replace("-90,90\n", "-90,90,7\n").encode(), "row 1: 8 values for 7 columns"),
        "mass.csv": (good.replace("upper\n", "upper,mass\n").replace("90\n", "90,2\n").encode(), "without cx"),
        "huge.csv": (good.replace("R,0.1", "R," + "1" * 131072).encode(), "not a readable CSV"),
    }
    for name, (data, message) in cases.items():
        path = tmp_path / name
        path.write_bytes(data)
        with pytest.raises(DHTableError, match=message):
            read_dh_csv(path)
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + good.encode())
    assert read_dh_csv(bom)[0]["type"] == "R"


def test_urdf_limit_without_lower_and_upper_defaults_to_zero():
    text = ARM.replace('<limit lower="-2" upper="2" effort="1" velocity="1"/>', '<limit effort="1" velocity="1"/>')
    robot = from_urdf(text)
    np.testing.assert_array_equal(robot.limits[-1], [0.0, 0.0])


def test_a_bare_bundled_name_is_the_bundled_robot(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "cincinnati_t3").write_text(_t3_text().replace('name = "Cincinnati Milacron T3"', 'name = "impostor"'))
    assert cbkit.load_robot("cincinnati_t3").name == "Cincinnati Milacron T3"
    assert cbkit.load_robot("./cincinnati_t3").name == "impostor"


def _mutations(text: str, rng: np.random.Generator, count: int) -> list[str]:
    """Seeded damage: cut the text, duplicate or drop a line, swap two lines, replace a
    number by a hostile value."""
    lines = text.splitlines(keepends=True)
    hostile = ["nan", "inf", "-1", "1e308", "0", "-0.0", "1" + "0" * 40, '"x"', "[]", "true"]
    out = []
    for _ in range(count):
        kind = rng.integers(5)
        if kind == 0:
            out.append(text[: int(rng.integers(1, len(text)))])
            continue
        ls = list(lines)
        i, j = (int(v) for v in rng.integers(0, len(ls), 2))
        if kind == 1:
            ls.insert(i, ls[j])
        elif kind == 2:
            del ls[i]
        elif kind == 3:
            ls[i], ls[j] = ls[j], ls[i]
        else:
            import re

            nums = [m for m in re.finditer(r"-?\d+\.?\d*(e-?\d+)?", ls[i])]
            if nums:
                m = nums[int(rng.integers(len(nums)))]
                ls[i] = ls[i][: m.start()] + str(rng.choice(hostile)) + ls[i][m.end():]
        out.append("".join(ls))
    return out


@pytest.mark.parametrize("kind", ["toml", "urdf"])
def test_fuzzed_files_give_one_line_errors_or_robots_that_hold(kind, tmp_path, capsys):
    """Seeded mutations of a bundled robot file and of a URDF: `cbkit table` / `cbkit
    import-urdf` either refuse with one line and exit 2, or give a robot whose dynamics
    Pinocchio confirms (for URDF: on the mutated file itself); never a traceback, never a
    silently shorter robot."""
    rng = np.random.default_rng(20261213)
    source = _t3_text() if kind == "toml" else ARM
    ok = refused = 0
    for k, text in enumerate(_mutations(source, rng, 60)):
        path = tmp_path / f"m{k}.{kind}"
        path.write_text(text)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CBKitWarning)
            argv = ["table", str(path)] if kind == "toml" else ["import-urdf", str(path), "-o", str(tmp_path / f"m{k}.toml")]
            status = main(argv)
        out, err = capsys.readouterr()
        assert "Traceback" not in err and "internal error" not in err, (k, err)
        if status == 2:
            assert err.count("\n") == 1 and str(path) in err, (k, err)
            refused += 1
            continue
        assert status == 0, (k, status, err)
        ok += 1
        if kind == "urdf":
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", CBKitWarning)
                ref = UrdfReference(str(path))
            # every movable joint of the file is in the robot: not silently shorter, and each
            # where the file puts it: joint origins, axes and the tip frame against Pinocchio
            # on the mutated file, state by state
            assert ref.robot.dof == len(ref.chain.movable)
            checks = urdf_checks(ref, states=5)
            assert {"joint origins and tip", "joint axes", "tip frame"} <= {r.check.split(": ", 1)[1] for r in checks}
            assert all(r.passed and r.states > 0 for r in checks), [(r.check, r.max_rel) for r in checks if not r.passed]
    assert refused > 10 and ok > 3  # the seeds exercise both outcomes


#: the victim of test_interrupting_a_baseline_update...: `cbkit validate --update-baseline`
#: in a process of its own, a real SIGINT from a timer at seeded moments, each outcome
#: written as JSON on stdout (the test's own process never receives a signal)
_BASELINE_VICTIM = r"""
import json, os, signal, sys
import numpy as np
from cbkit.cli import main
from cbkit.validation.regression import read_baseline_file

folder, runs = sys.argv[1], int(sys.argv[2])
names = ["ibm_7576_scara", "cincinnati_t3"]
argv = ["validate", *names, "--update-baseline", "--baseline-dir", folder, "--states", "1",
        "--engines", "pinocchio", "--no-progress", "--report", os.path.join(folder, "r")]
assert main(argv) == 0  # the old baselines (and, on a cold cache, the kernels compiled)
print("--- the interrupted runs ---", file=sys.stderr, flush=True)
old = {n: open(os.path.join(folder, n + ".json")).read() for n in names}
rng = np.random.default_rng(7)
signal.signal(signal.SIGALRM, lambda *a: os.kill(os.getpid(), signal.SIGINT))
late = []  # a timer that fired after main() returned (before the cancel): the harness's, not the command's
signal.signal(signal.SIGINT, lambda *a: late.append(1))  # this script's own; main() installs its own
statuses, problems = [], []
for _ in range(runs):
    # the first moments fall inside the baseline writes, the later ones anywhere
    signal.setitimer(signal.ITIMER_REAL, float(rng.uniform(0.0005, 0.25)))
    try:
        statuses.append(main(argv))
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
    for n in names:
        path = os.path.join(folder, n + ".json")
        text = open(path).read()
        try:
            read_baseline_file(path)  # valid, never truncated
        except Exception as exc:
            problems.append(f"{n}: {exc}")
        if not (text == old[n] or '"format": "cbkit-baseline/1"' in text):
            problems.append(f"{n}: neither the old file nor a baseline")
    if [f for f in os.listdir(folder) if f.startswith(".") and f.endswith(".tmp")]:
        problems.append("a temporary file was left behind")
print(json.dumps({"statuses": statuses, "problems": problems}))
"""


@pytest.mark.slow
def test_interrupting_a_baseline_update_leaves_every_baseline_old_or_new(tmp_path):
    """Ctrl-C at 100 seeded moments of `cbkit validate --update-baseline` (a real SIGINT
    from a timer, in a subprocess so that no interrupt can reach the test run): every
    baseline is afterwards either the old file or the new one, and valid; the command
    exits 130 with one line; the process itself ends normally (no abort in LLVM)."""
    import json
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", _BASELINE_VICTIM, str(tmp_path), "100"], capture_output=True,
                          text=True, timeout=900)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-1500:])
    result = json.loads(proc.stdout.splitlines()[-1])
    statuses = result["statuses"]
    assert result["problems"] == []
    assert statuses.count(130) >= 50 and set(statuses) <= {0, 130}, statuses
    err = proc.stderr.split("--- the interrupted runs ---\n", 1)[1]
    other = [line for line in err.splitlines() if line and line != "cbkit: interrupted"]
    assert not other, "\n".join(other)[-3000:]


#: a package the CLI's SIGINT handler holds interrupts in (added to cbkit.cli._HELD_IN by
#: the test): a Ctrl-C during work() waits for it to end
_HELD_PACKAGE = """
import signal, time

def work(path):
    signal.raise_signal(signal.SIGINT)  # the handler runs at the loop's next turn: in this frame
    t = time.perf_counter()
    while time.perf_counter() - t < 0.3:
        pass
    open(path, "w").write("done")
"""


def _interrupted_command(body: str, *args: str) -> subprocess.CompletedProcess:
    """``cbkit robots`` in a fresh interpreter, its command replaced by ``body`` (Python
    code run with ``args`` in ``sys.argv[1:]``, in a function of ``args`` returning 0)."""
    import subprocess
    import sys
    import textwrap

    code = ("import sys\nfrom cbkit.cli import main, models\n"
            "def command(args):\n" + textwrap.indent(textwrap.dedent(body), "    ") + "\n    return 0\n"
            "models._cmd_robots = command\nsys.exit(main(['robots']))\n")
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300)


def test_a_ctrl_c_inside_a_held_package_waits_for_its_code_to_return(tmp_path):
    """The handler holds a KeyboardInterrupt while any frame runs code of the packages it
    protects (numba, llvmlite, the engines; here a stand-in): the work ends, then the
    command stops with one line and 130."""
    (tmp_path / "heldpkg").mkdir()
    (tmp_path / "heldpkg" / "__init__.py").write_text(_HELD_PACKAGE)
    done = tmp_path / "done"
    r = _interrupted_command(f"""
        sys.path.insert(0, {str(tmp_path)!r})
        import heldpkg
        import cbkit.cli
        cbkit.cli._HELD_IN += ("heldpkg",)
        heldpkg.work({str(done)!r})
        import time
        time.sleep(600)  # the held interrupt lands here, waking the sleep (the run's timeout is 300 s)
        print("not interrupted")
    """)
    assert done.read_text() == "done", r.stderr
    assert (r.returncode, r.stdout, r.stderr) == (130, "", "cbkit: interrupted\n")


def test_a_ctrl_c_during_a_numba_compile_lets_the_compile_finish(tmp_path):
    """A real SIGINT at the start of a numba compile (from numba's own compile event):
    LLVM finishes the function (an interrupt half-way can abort the interpreter in
    llvmlite's ffi.close), then the command stops: one line, 130."""
    pytest.importorskip("numba", reason="numba is a core dependency; this interpreter lacks it")
    r = _interrupted_command("""
        import signal
        import numba
        from numba.core import event

        class Interrupt(event.Listener):
            def on_start(self, ev):
                signal.raise_signal(signal.SIGINT)

            def on_end(self, ev):
                print("compiled", flush=True)

        event.register("numba:compile", Interrupt())

        @numba.njit(cache=False)
        def f(x):
            return x * 2.0 + 1.0

        print(f(1.0), flush=True)
        import time
        time.sleep(600)
        print("not interrupted")
    """)
    # the compile ended; the held interrupt landed once it had (printing 3.0 or not yet)
    assert r.stdout.startswith("compiled\n") and "not interrupted" not in r.stdout, r.stdout
    assert (r.returncode, r.stderr) == (130, "cbkit: interrupted\n")


def test_two_robot_files_of_one_name_keep_their_own_baselines_and_figures(tmp_path, capsys):
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
    text = _t3_text()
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


@pytest.mark.parametrize("edit, robot, message", [
    (("limits = [-120.0, 120.0]", "limits = [120.0, -120.0]"), "cincinnati_t3", "lo > hi in [120.0, -120.0]"),  # degrees
    (("phi_limits = [-26.0, 30.0]", ""), "unimate_2000", "key 'phi_limits': is missing"),
])
def test_messages_in_the_files_units_and_once(tmp_path, capsys, edit, robot, message):
    from importlib import resources

    text = (resources.files("cbkit.robots") / f"{robot}.toml").read_text()
    assert edit[0] in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(*edit, 1))
    assert main(["table", str(path)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("key '") == 1


def test_a_robot_without_movable_joints_names_the_file(tmp_path, capsys):
    path = tmp_path / "allf.toml"
    path.write_text('name = "all fixed"\n[[joints]]\ntype = "F"\ntheta = 0.0\nh = 1.0\nr = 0.0\nalpha = 0.0\n'
                    'beta = 0.0\nmass = 1.0\ninertia = [0.1, 0.1, 0.1, 0.0, 0.0, 0.0]\n')
    assert main(["table", str(path)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "at least one movable joint" in err


#: the module whose import, reported by ``python -X importtime`` on stderr as it ends,
#: marks each moment of `cbkit validate`
INTERRUPT_MARKERS = {
    "starting": "cbkit.__main__",                         # the entry module: the command line's modules import next
    "importing the kernels": "cbkit.model",               # main() holds Ctrl-C, then imports its modules
    "importing the engines": "cbkit.validation.engines",
    "computing": "numba",                                 # imported at the first compiled call of the checks
}


def _console_script() -> str:
    """The text of the script pip writes for the ``cbkit`` entry point of pyproject.toml."""
    import tomllib

    module, function = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()
                                      )["project"]["scripts"]["cbkit"].split(":")
    return f"import re\nimport sys\nfrom {module} import {function}\nsys.exit({function}())"


def _imported(line: str) -> str:
    """The module an ``-X importtime`` line names ("" for other lines)."""
    return line.rsplit("|", 1)[-1].strip() if line.startswith("import time:") else ""


@pytest.mark.parametrize("moment", sorted(INTERRUPT_MARKERS))
def test_ctrl_c_while_the_command_starts_or_runs_is_one_line_and_130(tmp_path, moment):
    """A subprocess smoke test: SIGINT once the command shows it has reached a moment
    (its stderr names the module it just imported, not a delay), whatever the machine's
    speed. The command is this installation's: the interpreter running the tests, running
    the console script's text (the script pip writes for the entry point in pyproject.toml,
    not whatever ``cbkit`` is first on PATH)."""
    import signal
    import subprocess
    import sys
    import threading

    marker = INTERRUPT_MARKERS[moment]
    p = subprocess.Popen([sys.executable, "-X", "importtime", "-c", _console_script(),
                          "validate", "ibm_7576_scara", "--states", "50", "--engines", "pinocchio",
                          "--no-progress", "--report", str(tmp_path / "r")],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    chunks: list[bytes] = []
    seen = threading.Event()

    def read():
        pending = b""
        while data := os.read(p.stderr.fileno(), 65536):
            chunks.append(data)
            *done, pending = (pending + data).split(b"\n")
            if any(_imported(line.decode(errors="replace")) == marker for line in done):
                seen.set()
        seen.set()  # the end of the stream: nothing more to wait for

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    assert seen.wait(120), "the command never reached the moment"
    p.send_signal(signal.SIGINT)
    p.stdout.read()
    p.wait(timeout=120)
    reader.join(timeout=10)
    err = b"".join(chunks).decode(errors="replace")
    imported = [_imported(line) for line in err.splitlines()]
    assert marker in imported, err[-500:]
    assert p.returncode == 130, (p.returncode, err[-500:])
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("import time:")]
    assert "Traceback" not in err and lines[-1] == "cbkit: interrupted", lines[-5:]


def test_messages_show_plain_numbers():
    with pytest.raises(cbkit.ModelError) as err:
        cbkit.Joint(cbkit.JointType.R, theta=np.float64("nan"), limits=(np.float64(1.0), np.float64(0.0)))
    assert "np.float64" not in str(err.value) and "lo > hi in [1.0, 0.0]" in str(err.value)


def test_never_writes_over_a_device(capsys):
    assert main(["export-urdf", "cincinnati_t3", "-o", "/dev/null", "--force"]) == 2
    err = capsys.readouterr().err
    assert "/dev/null: not a regular file" in err and err.count("\n") == 1
    assert Path("/dev/null").is_char_device()


def test_shape_parameters_near_the_bryant_gimbal_rebuild_the_transform():
    """Near beta = +-90 deg the entries alpha and gamma come from are of size cos(beta):
    gamma was taken from them too and inherited 1e-16 / cos(beta) of error (1.6e-5 rad on
    anymal_c's hip, beta 5e-12 from 90 deg). Now gamma comes from what Rx(alpha) Ry(beta)
    leave, and the product rebuilds the transform to rounding; at the gimbal itself
    (cos(beta) <= 1e-12) alpha = 0 is chosen, which costs at most that cos(beta)."""
    from cbkit.notation import shape_matrix, shape_parameters

    rng = np.random.default_rng(11)
    worst_regular = worst_gimbal = 0.0
    for k in range(3000):
        th, h, r, a, b, g = rng.uniform(-np.pi, np.pi, 6)
        b = np.sign(b) * np.pi / 2 + rng.normal() * 10.0 ** rng.uniform(-17, -3)
        T = shape_matrix(th, h, r, a, b) @ shape_matrix(g, 0, 0, 0, 0)
        params, gamma = shape_parameters(T)
        err = float(np.abs(shape_matrix(*params) @ shape_matrix(gamma, 0, 0, 0, 0) - T).max())
        if abs(np.cos(b)) > 1e-11:
            worst_regular = max(worst_regular, err)
        else:
            worst_gimbal = max(worst_gimbal, err)
    assert worst_regular < 1e-14 and worst_gimbal < 1e-11


@pytest.mark.filterwarnings("ignore::cbkit.errors.CBKitWarning")
@pytest.mark.parametrize("relative, tip", [("anymal_c_simple_description/urdf/anymal.urdf", "LF_FOOT"),
                                           ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector")])
def test_real_arms_import_as_the_engines_read_them(relative, tip):
    """anymal_c's leg (near a Bryant gimbal: was 1.6e-5 off) and the Kinova (a fixed joint
    with axis 0 0 0, which is valid URDF) agree with all four engines."""
    from cbkit.validation.compare import compare_urdf
    from cbkit.validation.engines import ENGINE_NAMES

    c = compare_urdf(example_robot_urdf(relative), tip_link=tip, states=20)
    assert c.agree, c.disagreements
    assert c.parties == ("cbkit",) + ENGINE_NAMES


_FINALIZER_VICTIM = r"""
import os, signal, sys, time
from cbkit.cli import _Interrupts

interrupts = _Interrupts()
signal.signal(signal.SIGINT, interrupts)
sys.unraisablehook = interrupts.unraisable

class Dies:
    def __del__(self):  # the Ctrl-C lands inside a finalizer, where Python can only drop it
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)

try:
    Dies()
    time.sleep(5)  # the interrupt, delivered again, lands here
    print("finished as if nothing happened")
except KeyboardInterrupt:
    print("interrupted")
finally:
    interrupts.close()
"""


def test_a_ctrl_c_inside_a_finalizer_is_delivered_again_not_printed_and_dropped():
    """A SIGINT that lands in a ``__del__`` (or a weakref callback) would be printed as
    'Exception ignored in ...' with a traceback and lost; the CLI's handler holds it and
    delivers it again outside: the command still stops, and nothing is printed."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", _FINALIZER_VICTIM], capture_output=True, text=True, timeout=120)
    assert (proc.returncode, proc.stdout.strip(), proc.stderr) == (0, "interrupted", ""), proc.stderr[-1500:]


_LEFT_BEHIND = """
import sys, threading, time
import cbkit.cli as cli

def noisy():  # a library's thread that prints as the interpreter joins it at exit
    time.sleep(0.3)
    print("a library's thread printed at exit", file=sys.stderr)

threading._register_atexit(lambda: threading.Thread(target=noisy).start())
cli.main = lambda argv=None: (print("cbkit: interrupted", file=sys.stderr), cli.EXIT_INTERRUPTED)[1]
cli.console()
"""


def test_an_interrupted_command_ends_without_the_interpreters_exit_hooks():
    """After its one line, an interrupted command ends at once: threads that libraries
    left (a process pool's manager and queue feeders, its workers just killed) are not
    joined, so nothing of theirs is printed (Ctrl-C into ``compare --jobs 2`` printed
    'Bad file descriptor' tracebacks 1 run in 10). A finished command exits as usual."""
    import sys

    proc = subprocess.run([sys.executable, "-c", _LEFT_BEHIND], capture_output=True, text=True, timeout=120)
    assert (proc.returncode, proc.stderr) == (130, "cbkit: interrupted\n"), proc.stderr[-1500:]
    finished = _LEFT_BEHIND.replace("cli.EXIT_INTERRUPTED)[1]", "cli.EXIT_OK)[1]")
    proc = subprocess.run([sys.executable, "-c", finished], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "printed at exit" in proc.stderr, proc.stderr[-1500:]


_IMPORT_VICTIM = """
import os, signal, sys, time
sys.path.insert(0, sys.argv[1])
from cbkit.cli import _Interrupts
interrupts = _Interrupts()
signal.signal(signal.SIGINT, interrupts)
try:
    import slow_extension  # its body sends SIGINT, then goes on for a while
    where = "after the import: none raised"
except KeyboardInterrupt:
    where = "finished" if "slow_extension" in sys.modules and sys.modules["slow_extension"].DONE else "half-way"
try:
    time.sleep(2)  # the held interrupt, delivered again once the import returned
except KeyboardInterrupt:
    where += ", then raised"
interrupts.close()
print(where)
"""


def test_a_ctrl_c_during_an_import_waits_for_the_import_to_finish(tmp_path):
    """A SIGINT that lands while a module imports is held until the import returns (a
    KeyboardInterrupt half-way through a C extension's initialisation aborted the app's
    start in nanobind, 'Critical nanobind error', 1 soak run in 10), then delivered."""
    import sys

    (tmp_path / "slow_extension.py").write_text(
        "import os, signal, time\nos.kill(os.getpid(), signal.SIGINT)\n"
        "for _ in range(20):\n    time.sleep(0.01)\nDONE = True\n")
    proc = subprocess.run([sys.executable, "-c", _IMPORT_VICTIM, str(tmp_path)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "after the import: none raised, then raised", (
        proc.stdout, proc.stderr[-1500:])
