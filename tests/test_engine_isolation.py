"""Engines that can take the process down: what cbkit refuses before an engine sees it
(the files Drake's parser aborts on), the isolated worker's crash reports, its log and its
end when the caller is killed, and an engine that crashes or fails mid-run costing its row,
not the run; an engine that cannot give a quantity is one line."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from cbkit.errors import EngineError
from tests.helpers import ARM, cli, gone, refused_in_one_line, wait_gone


def test_pybullet_ends_the_process_on_a_joint_without_a_name_and_the_adapter_refuses_it(tmp_path):
    pybullet = pytest.importorskip("pybullet", reason="the 'engines' extra (pybullet) is not installed")
    from cbkit.validation.engines import load_engine, read_urdf

    path = tmp_path / "empty_joint_name.urdf"
    path.write_text(ARM.replace('name="j2"', 'name=""'))
    # the fact the refusal rests on: PyBullet itself, in a process of its own, dies on it
    code = (f"import pybullet; c = pybullet.connect(pybullet.DIRECT); "
            f"pybullet.loadURDF({str(path)!r}, useFixedBase=True, flags=pybullet.URDF_USE_INERTIA_FROM_FILE)")
    raw = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=120)
    assert raw.returncode == -signal.SIGSEGV, (raw.returncode, pybullet.__file__)
    with pytest.raises(EngineError) as err:
        load_engine("pybullet", read_urdf(path), 9.81)
    line = err.value.one_line()
    assert line.startswith("pybullet: refused (a joint without a name): ") and "empty_joint_name.urdf" in line
    assert "'l1' to 'l2'" in line and "\n" not in line
    # a named joint still loads: the check is on the name, not on the file
    assert load_engine("pybullet", read_urdf(ARM), 9.81).tree_joints == ("j1", "j2")


@pytest.mark.parametrize("key", ["multiplier", "offset"])
@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_a_non_finite_mimic_is_refused_naming_the_file_and_the_joint(tmp_path, key, value):
    from cbkit.validation.compare import compare_urdf
    from cbkit.validation.engines import read_urdf

    attrs = {"multiplier": "1", "offset": "0", key: value}
    text = ARM.replace("</robot>", f"""<link name="l3"><inertial><mass value="0.5"/>
      <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
    <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><axis xyz="0 1 0"/>
      <limit lower="-2" upper="2" effort="1" velocity="1"/>
      <mimic joint="j2" multiplier="{attrs['multiplier']}" offset="{attrs['offset']}"/></joint></robot>""")
    path = tmp_path / f"mimic_{key}_{value}.urdf"
    path.write_text(text)
    for call in (lambda: read_urdf(path), lambda: compare_urdf(path, engines=["drake"], states=2)):
        with pytest.raises(EngineError) as err:
            call()
        line = err.value.one_line()
        assert path.name in line and "joint 'j3'" in line and f'<mimic {key}="{float(value)}">' in line
        assert "not a finite number" in line
    # a finite coupling reads, with the numbers as written
    fine = read_urdf(text.replace(f'{key}="{value}"', f'{key}="2.5"'))
    assert fine.joints["j3"].mimic[1 if key == "multiplier" else 2] == 2.5


def _chain(joints: int) -> str:
    """Two revolute joints, then fixed ones up to ``joints`` in all."""
    parts = ['<robot name="long">', '<link name="l0"/>']
    for i in range(1, joints + 1):
        parts.append(f'<link name="l{i}"><inertial><origin xyz="0 0 0.02"/><mass value="1"/>'
                     f'<inertia ixx="0.01" iyy="0.02" izz="0.03" ixy="0" ixz="0" iyz="0"/></inertial></link>')
        kind = "revolute" if i <= 2 else "fixed"
        parts.append(f'<joint name="j{i}" type="{kind}"><parent link="l{i - 1}"/><child link="l{i}"/>'
                     f'<origin xyz="0.01 0 0.1" rpy="0.1 0 0"/><axis xyz="0 1 0"/>'
                     f'<limit lower="-2" upper="2" effort="1" velocity="1"/></joint>')
    return "\n".join(parts + ["</robot>"])


def test_pybullet_frames_of_a_body_of_128_joints_are_one_engine_error_127_are_pinocchio_s():
    pytest.importorskip("pybullet", reason="the 'engines' extra (pybullet) is not installed")
    from cbkit.validation.engines import load_engine, read_urdf
    from cbkit.validation.engines.pybullet_engine import PYBULLET_MAX_JOINTS

    q = np.random.default_rng(3).uniform(-2, 2, (3, 2))
    below = read_urdf(_chain(PYBULLET_MAX_JOINTS - 1))
    links = [below.tip, "l2", "l60"]
    pb = load_engine("pybullet", below, 9.81).frames(q, links)
    pin = load_engine("pinocchio", below, 9.81).frames(q, links)
    assert np.abs(pb - pin).max() < 1e-9
    at = read_urdf(_chain(PYBULLET_MAX_JOINTS))
    engine = load_engine("pybullet", at, 9.81)
    with pytest.raises(EngineError) as err:
        engine.frames(q, [at.tip])
    line = err.value.one_line()
    assert line.startswith("pybullet: cannot give link frames of ") and f"{PYBULLET_MAX_JOINTS} joints" in line


def test_an_engine_s_own_exception_in_a_query_is_an_engine_error_naming_engine_file_and_query(monkeypatch):
    from cbkit.validation.engines import load_engine, read_urdf

    engine = load_engine("pinocchio", read_urdf(ARM), 9.81)

    def broken(link):
        raise RuntimeError("getLinkState  failed.\n(engine text)")

    monkeypatch.setattr(engine, "_frame", broken)
    with pytest.raises(EngineError) as err:
        engine.frames(np.zeros((1, 2)), ["l2"])
    assert err.value.one_line() == "pinocchio: frames failed on <string>: RuntimeError: getLinkState failed. (engine text)"
    # an interrupt is not an engine's failure
    monkeypatch.setattr(engine, "_frame", lambda link: (_ for _ in ()).throw(KeyboardInterrupt()))
    with pytest.raises(KeyboardInterrupt):
        engine.frames(np.zeros((1, 2)), ["l2"])


def _say_and_abort():
    print("the engine's last words", file=sys.stderr, flush=True)
    os.abort()


def test_the_worker_s_log_has_no_name_in_the_temporary_folder_and_still_gives_the_crash_line():
    from cbkit.validation.engines import isolated

    pid = isolated.run_isolated(os.getpid)
    target = os.readlink(f"/proc/self/fd/{isolated._worker.fd}")
    assert target.endswith("(deleted)") and "cbkit-engine-worker-" in target
    assert not os.path.exists(target.removesuffix(" (deleted)"))
    with pytest.raises(EngineError) as err:
        isolated.run_isolated(_say_and_abort, what="drake: x.urdf")
    assert err.value.one_line() == "drake: x.urdf: engine crashed: SIGABRT (signal 6): the engine's last words"
    assert wait_gone([pid], 30) == []


_PARENT = """
import sys, time
from cbkit.validation.engines.isolated import run_isolated, worker_pid
run_isolated(int, 0)
print(worker_pid(), flush=True)
run_isolated(time.sleep, 600)  # the worker busy when its parent is killed
"""


def test_a_worker_whose_caller_is_killed_ends_even_in_the_middle_of_a_call():
    parent = subprocess.Popen([sys.executable, "-c", _PARENT], stdout=subprocess.PIPE, text=True, cwd=os.getcwd())
    try:
        worker = int(parent.stdout.readline())
        time.sleep(1.0)  # the worker inside time.sleep(600)
        assert not gone(worker)
        parent.send_signal(signal.SIGKILL)
        parent.wait(30)
        assert wait_gone([worker], 30) == [], "the worker outlived its killed caller"
    finally:
        parent.kill()
        parent.wait()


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
        refused_in_one_line(r, path)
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
