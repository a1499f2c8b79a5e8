"""The diagnosis of `cbkit compare` (issue 20, section 4), PyBullet's readings, --as-loaded,
and engines as extras."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from cbkit.converters.example_robots import example_robot_urdf
from cbkit.errors import EngineError
from cbkit.validation.compare import compare_urdf, comparison_markdown
from cbkit.validation.engines import ENGINE_NAMES, INSTALL_HINT, load_engine, parse_engines, read_urdf

from tests.helpers import cli

#: two links, mass 0 and a rotational inertia: no physical body (issue 20: 1e+250 from Drake)
ZERO_MASS = """<robot name="zm"><link name="base"/>
<link name="l1"><inertial><origin xyz="0.1 0 0"/><mass value="0"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>
<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
<link name="l2"><inertial><origin xyz="0.1 0 0"/><mass value="0"/><inertia ixx="0.05" iyy="0.05" izz="0.05" ixy="0" ixz="0" iyz="0"/></inertial></link>
<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
<limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>"""


def _causes(c, quantity):
    return {f.element for d in c.disagreements if d.quantity == quantity for f in d.causes}


@pytest.mark.parametrize("relative, base, tip", [
    ("so_arm_description/urdf/so101.urdf", None, "gripper_frame_link"),
    ("talos_data/robots/talos_left_arm.urdf", None, "arm_left_7_link"),
    ("romeo_description/urdf/romeo.urdf", "body", "l_wrist"),
])
def test_small_and_ill_conditioned_arms_agree_or_the_cause_is_named(relative, base, tip):
    """SO-101 (a 1e-9 kg fixed point mass MuJoCo accepts as it is), the Talos arm and the
    Romeo arm: once 'unexplained' FD disagreements; now agreement, or the repair that moves
    MuJoCo named."""
    c = compare_urdf(example_robot_urdf(relative), base_link=base, tip_link=tip, states=30)
    assert set(c.parties) == {"cbkit", *ENGINE_NAMES}, c.refused
    for d in c.disagreements:
        assert d.causes, d
        assert "mujoco" in (d.a, d.b) and {f.element for f in d.causes} == {"mujoco_repair"}, d
    assert "limits" not in {f.element for d in c.disagreements for f in d.causes}
    if "so101" in relative or "talos" in relative:
        assert c.agree, c.disagreements
        assert "mujoco_repair" not in {f.element for f in c.findings}


def test_fd_is_judged_by_the_conditioning():
    from cbkit.validation.tolerances import forward_dynamics_tolerance, tolerance

    tol = forward_dynamics_tolerance(np.array([1.0, 1e4, 1e8]), 6)
    assert tol[0] == tol[1] == tolerance("forward_dynamics")
    assert tol[2] == pytest.approx(10 * 6 * 1e8 * 2.220446049250313e-16)


def test_zero_mass_with_inertia_is_named_per_link_and_engine_failures_are_named():
    c = compare_urdf(ZERO_MASS, states=10)
    impossible = [f for f in c.findings if f.element == "massless_with_inertia"]
    assert [f.where for f in impossible] == ["l1", "l2"]
    md = comparison_markdown(c)
    assert sum(line.startswith("- `massless_with_inertia` at") for line in md.splitlines()) == 2
    assert not c.agree
    for d in c.disagreements:  # every disagreement has a cause, none "unexplained"
        assert d.causes, d
    assert "unexplained" not in md


def test_limits_are_a_cause_only_at_the_states_at_a_limit():
    text = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    c = compare_urdf(text, tip_link="tool0", states=10, keep_joint_dynamics=True)
    limits = [f for f in c.findings if f.element == "limits"]
    assert limits and all(f.states and min(f.states) >= 10 for f in limits)  # the limit states follow the random ones
    f = limits[0]
    assert f.explains("cbkit", "mujoco", "tau", min(f.states))
    assert not f.explains("cbkit", "mujoco", "tau", 0)  # a random state, inside the limits
    assert not f.explains("cbkit", "mujoco", "M", min(f.states))  # a limit force does not move M


def test_nothing_off_the_compared_chain_is_named():
    """The Panda's fingers (a mimic joint) are off the chain to panda_link8."""
    c = compare_urdf(example_robot_urdf("panda_description/urdf/panda.urdf"), tip_link="panda_link8", states=5)
    assert not [f for f in c.findings if "finger" in f.where], [f.where for f in c.findings]


def test_a_tip_or_base_that_does_not_exist_gets_the_closest_names():
    path = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    with pytest.raises(EngineError, match="closest: tool0"):
        read_urdf(path, tip_link="tool_0")
    r = cli(["compare", path, "--tip", "wrist3_link", "--states", "2"])
    assert r.returncode == 2 and "wrist_3_link" in r.stderr and r.stderr.count("\n") == 1


def test_an_engine_that_cannot_load_gets_the_engines_to_go_on():
    """PyBullet cannot float ANYmal C (its root has no mass, and PyBullet makes a base of
    mass 0 a fixed base): refused with that reason and the --engines without it."""
    c = compare_urdf(example_robot_urdf("anymal_c_simple_description/urdf/anymal.urdf"), floating=True, states=5)
    assert "pybullet" in c.refused and "mass 0 a fixed base" in c.refused["pybullet"]
    assert c.go_on() == "--engines pinocchio,mujoco,drake"
    assert "To go on without it: `--engines pinocchio,mujoco,drake`" in comparison_markdown(c)
    assert not c.agree and all(d.causes for d in c.disagreements)  # the hatch's rank-one inertia, named


def test_pybullet_reads_a_link_without_inertial_as_one_kilogram_unless_told():
    """A tool frame without <inertial> 0.3 m from the joint: URDF means no mass, PyBullet
    (as loaded) 1 kg, whose weight the joint then holds."""
    text = """<robot name="r"><link name="base"/>
    <link name="arm"><inertial><origin xyz="0.2 0 0"/><mass value="1.5"/><inertia ixx="0.01" iyy="0.02" izz="0.03" ixy="0.001" ixz="0" iyz="0"/></inertial></link>
    <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
    <link name="tool"/>
    <joint name="tool_joint" type="fixed"><parent link="arm"/><child link="tool"/><origin xyz="0.3 0 0"/></joint></robot>"""
    model = read_urdf(text)
    q = np.array([[0.3]])
    ref = load_engine("pinocchio", model, 9.81).gravity(q)
    normalised = load_engine("pybullet", model, 9.81)
    assert np.abs(normalised.gravity(q) - ref).max() < 1e-12
    assert any("explicit zero" in s and "tool" in s for s in normalised.describe().settings)
    as_loaded = load_engine("pybullet", model, 9.81, as_loaded=True).gravity(q)
    assert abs(as_loaded[0, 0] - ref[0, 0]) == pytest.approx(1.0 * 9.81 * 0.3 * np.cos(0.3), rel=1e-9)


def test_ur5_under_pybullets_default_flags_is_diagnosed_as_inertia_from_collision_shapes():
    c = compare_urdf(example_robot_urdf("ur_description/urdf/ur5_robot.urdf"), tip_link="tool0", states=20,
                     as_loaded=True)
    for quantity in ("tau", "M"):
        pairs = [d for d in c.disagreements if d.quantity == quantity and "pybullet" in (d.a, d.b)]
        assert pairs and all("pybullet_inertia_from_shapes" in {f.element for f in d.causes} for d in pairs)
        assert max(d.error for d in pairs) > 1e-3  # not rounding: the inertia is another
    assert not [d for d in c.disagreements if "pybullet" not in (d.a, d.b)]  # the others agree as loaded
    md = comparison_markdown(c)
    assert "## As loaded" in md and "| pybullet | `pybullet_inertia_from_shapes`" in md
    # normalised, PyBullet agrees
    assert compare_urdf(example_robot_urdf("ur_description/urdf/ur5_robot.urdf"), tip_link="tool0", states=20).agree


@pytest.mark.parametrize("relative, tip, expected", [
    ("panda_description/urdf/panda.urdf", "panda_link8", {"pybullet_inertia_from_shapes"}),
    ("solo_description/robots/solo12.urdf", "FL_FOOT", {"pybullet_inertia_from_shapes", "drake_floating_root"}),
])
def test_as_loaded_names_each_engines_default_with_its_effect(relative, tip, expected):
    c = compare_urdf(example_robot_urdf(relative), tip_link=tip, states=10, as_loaded=True)
    causes = {f.element for d in c.disagreements for f in d.causes}
    assert expected <= causes, causes
    assert all(d.causes for d in c.disagreements), [d for d in c.disagreements if not d.causes]
    for d in c.disagreements:  # a floating root moves Drake's qdd only
        assert d.quantity == "FD" or "drake_floating_root" not in {f.element for f in d.causes}


def test_a_missing_engine_is_skipped_with_one_line_and_naming_it_is_exit_2(monkeypatch, tmp_path):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "pybullet" else real(name, *a))
    assert parse_engines(None) == ("pinocchio", "mujoco", "drake")
    with pytest.raises(EngineError, match=re.escape(f"pybullet not installed; {INSTALL_HINT}")):
        parse_engines("pinocchio,pybullet")
    probe = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    r = cli(["compare", probe, "--tip", "tool0", "--states", "3", "--report", tmp_path])
    assert r.returncode == 0, r.stdout
    hint = [line for line in r.stdout.splitlines() if "skipped pybullet" in line]
    assert len(hint) == 1 and INSTALL_HINT in hint[0] and "pip install '.[engines]'" in INSTALL_HINT
    assert json.loads((tmp_path / "compare.json").read_text())["skipped"] == ["pybullet"]
    r = cli(["compare", probe, "--engines", "pybullet"])
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and INSTALL_HINT in r.stderr


def test_mujoco_leaves_no_log_file_in_the_working_folder(tmp_path, monkeypatch):
    """A joint with equal limits makes MuJoCo's compiler warn, which its default handler
    prints and appends to MUJOCO_LOG.TXT in the working folder (the file once committed
    here); the adapter collects the warning into describe() instead."""
    monkeypatch.chdir(tmp_path)
    text = """<robot name="eq"><link name="base"/>
    <link name="l1"><inertial><origin xyz="0.1 0 0"/><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
    <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 1 0"/>
    <limit lower="0.5" upper="0.5" effort="1" velocity="1"/></joint></robot>"""
    e = load_engine("mujoco", read_urdf(text), 9.81)
    assert any("equal lower and upper limits" in s for s in e.describe().settings), e.describe().settings
    e.forward_dynamics(np.zeros((1, 1)), np.zeros((1, 1)), np.ones((1, 1)))
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_the_pybullet_probe_agrees_normalised_and_names_each_reading_as_loaded():
    from cbkit.validation.probes import probe_path

    assert compare_urdf(probe_path("no_inertial"), states=30).agree
    c = compare_urdf(probe_path("no_inertial"), states=30, as_loaded=True)
    assert all(d.causes for d in c.disagreements), [d for d in c.disagreements if not d.causes]
    assert _causes(c, "J") == {"pybullet_rotated_base_inertial"}
    assert {"pybullet_default_inertial", "pybullet_inertia_from_shapes"} <= _causes(c, "M")


def test_compare_many_files_in_a_process_pool(tmp_path):
    """A folder and a file, two at a time: one row per model, one column per pair, the
    verdicts those of compare_urdf one by one; --report writes the table as md, html, json."""
    import shutil

    from cbkit.validation.compare import compare_many, compare_urdf, urdf_sources
    from cbkit.validation.probes import probe_path

    folder = tmp_path / "models"
    folder.mkdir()
    for name in ("axes", "fixed_chain", "damping_armature"):
        shutil.copy(probe_path(name), folder / f"{name}.urdf")
    (tmp_path / "tri.urdf").write_text(TRIANGLE_TEXT)
    sources = urdf_sources([folder, tmp_path / "tri.urdf"])
    assert [s.name for s in sources] == ["axes.urdf", "damping_armature.urdf", "fixed_chain.urdf", "tri.urdf"]
    rows = compare_many(sources, jobs=2, progress=False, states=5)
    one_by_one = [compare_urdf(s, states=5) for s in sources]
    assert [r["agree"] for r in rows] == [c.agree for c in one_by_one] == [True, True, True, False], (
        [(r["pairs"], r["refused"]) for r in rows], [c.refused for c in one_by_one])
    tri = rows[3]["pairs"]
    assert tri["pinocchio vs mujoco"].startswith("disagree: ") and "triangle_inequality" in tri["pinocchio vs mujoco"]
    assert tri["cbkit vs pinocchio"] == "agree"
    r = cli(["compare", folder, tmp_path / "tri.urdf", "--jobs", "2", "--states", "5", "--no-progress",
             "--report", tmp_path / "out"])
    assert r.returncode == 1 and "3 of 4 files agree" in r.stdout
    data = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert [d["agree"] for d in data] == [True, True, True, False]
    assert "<td class='bad'>" in (tmp_path / "out" / "summary.html").read_text()
    assert cli(["compare", tmp_path / "nothing_here", "x.urdf"]).returncode == 2


TRIANGLE_TEXT = """<robot name="tri"><link name="base"/>
<link name="l1"><inertial><origin xyz="0.1 0 0"/><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.5" ixy="0" ixz="0" iyz="0"/></inertial></link>
<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>
<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""


def test_pybullets_prints_go_into_describe_not_to_stdout(capfd):
    """PyBullet's C code prints its warnings on the process's stdout; a comparison's
    output must stay the report alone."""
    e = load_engine("pybullet", read_urdf(TRIANGLE_TEXT), 9.81)
    out = capfd.readouterr().out
    assert "b3Warning" not in out and "Bad inertia" not in out
    assert any("PyBullet warned: Bad inertia tensor properties" in s and "l1" in s for s in e.describe().settings)


def test_the_zoo_finds_the_public_models_and_writes_its_table():
    from cbkit.validation.zoo import _reason, zoo_markdown, zoo_sources

    sources = zoo_sources()
    solo = [o for p, o in sources.items() if p.endswith("solo_description/robots/solo12.urdf")]
    ur5 = [o for p, o in sources.items() if p.endswith("ur_description/urdf/ur5_robot.urdf")]
    assert solo == [{"whole": True, "floating": True}] and ur5 == [{"whole": True, "floating": False}]
    assert _reason("pybullet: /x/y/a1.urdf: cannot float the root link 'base'") == "cannot float the root link 'base'"
    rows = {"/r/example-robot-data/robots/a/a.urdf": {
        "options": {"floating": True},
        "normalised": {"agree": True, "pairs": {"pinocchio vs mujoco": "agree"}, "refused": {}},
        "as loaded": {"agree": False, "pairs": {"pinocchio vs pybullet": "disagree: pybullet_inertia_from_shapes"},
                      "refused": {}}}}
    md = zoo_markdown(rows, 60.0, 2, 20)
    assert "| normalised | 1 | 0 | 0 |" in md and "| as loaded | 0 | 1 | 0 |" in md and "## What was investigated" in md
    assert "| erd: a/a.urdf | floating | agree |  | disagree | pybullet_inertia_from_shapes |" in md


def test_many_files_on_a_dask_cluster_give_the_pool_s_rows(tmp_path):
    """`compare FILE... --scheduler ADDRESS` on a local Dask cluster (one worker, in-process):
    the same verdicts and pairwise errors as the local run, each row named by its file."""
    distributed = pytest.importorskip("distributed", reason="the 'cluster' extra (dask.distributed) is not installed")
    from cbkit.converters.example_robots import example_robot_urdf
    from cbkit.validation.compare import compare_many

    files = [example_robot_urdf("ur_description/urdf/ur5_robot.urdf"), tmp_path / "missing.urdf"]
    local = compare_many(files, jobs=1, progress=False, engines=["pinocchio", "mujoco"], states=5, whole=True)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None,
                                  protocol="tcp://", host="127.0.0.1") as cluster:
        remote = compare_many(files, progress=False, scheduler=cluster.scheduler_address, engines=["pinocchio", "mujoco"],
                              states=5, whole=True)
    assert [r["urdf"] for r in remote] == [str(f) for f in files]
    assert remote[0]["agree"] and remote[0]["agree"] == local[0]["agree"]
    assert remote[0]["pairs"] == local[0]["pairs"]
    assert "cannot read" in remote[1]["error"] and not remote[1]["agree"]
