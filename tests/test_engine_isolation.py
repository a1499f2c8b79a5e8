"""Engines that can take the process down: what cbkit refuses before an engine sees it, the
isolated worker's crash reports, its log and its end when the caller is killed (issue 31,
items 8, 9, 18; issue 32: an engine that cannot give a quantity is one line)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from cbkit.errors import EngineError
from tests.helpers import ARM



def _gone(pid: int) -> bool:
    """The process has ended (or is a zombie no one waits for)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    except OSError:
        return True


def _wait_gone(pids, seconds: float = 60.0) -> list[int]:
    """The pids still running after waiting up to ``seconds`` (not a speed check: a bound
    on a test that would otherwise wait for ever)."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        alive = [p for p in pids if not _gone(p)]
        if not alive:
            return []
        time.sleep(0.2)
    return [p for p in pids if not _gone(p)]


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
    assert _wait_gone([pid], 30) == []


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
        assert not _gone(worker)
        parent.send_signal(signal.SIGKILL)
        parent.wait(30)
        assert _wait_gone([worker], 30) == [], "the worker outlived its killed caller"
    finally:
        parent.kill()
        parent.wait()
