"""The zoo (``python -m cbkit.validation.zoo``, ``docs/zoo.md``): its model lists (one
function per format, each yielding ``(label, path, format)``), its verdicts (a model a
party refused is "not loaded by" that party, never "agree"; every unexplained quantity
on the row), its counts held to a fresh run on a few models, and the committed page held
to its own rows and to the models on this machine."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import cbkit.validation.zoo as zoo
from cbkit.validation.compare import AGREE, DISAGREE, NOT_COMPARED, row_verdict

ROOT = Path(__file__).resolve().parent.parent

#: two engines that load in-process and fast; cbkit is the third party
ENGINES = ["pinocchio", "mujoco"]

#: pybullet_data's SDFormat files in the small zoo: one both readers read, one Drake's parser refuses
SDF_FILES = ("kuka_iiwa/model.sdf", "gripper/wsg50_one_motor_gripper.sdf")

_LINK = ('<link name="{0}"><inertial><origin xyz="0.1 0 0"/><mass value="1"/><inertia ixx="0.01" iyy="0.01" '
         'izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>')
_JOINT = ('<joint name="{0}" type="revolute"><parent link="{1}"/><child link="{2}"/><origin xyz="0 0 0.2"/>'
          '<axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/>{3}</joint>')


def _urdf(*joints) -> str:
    """A chain base -> l1 -> l2 ...; ``joints``: the extra element of each joint."""
    parts = ['<robot name="zoo"><link name="base"/>']
    parent = "base"
    for k, extra in enumerate(joints, start=1):
        parts += [_LINK.format(f"l{k}"), _JOINT.format(f"j{k}", parent, f"l{k}", extra)]
        parent = f"l{k}"
    return "".join(parts) + "</robot>"


def _counts(md: str) -> dict:
    """The page's count table: ``{mode: (agree, disagree, not compared)}``."""
    out = {}
    for mode in ("normalised", "as loaded"):
        m = re.search(rf"^\| {mode} \| (\d+) \| (\d+) \| (\d+) \|$", md, re.M)
        assert m, (mode, md[:1500])
        out[mode] = tuple(int(v) for v in m.groups())
    return out


def _model_lines(md: str) -> dict:
    """The page's model table: ``{label: (normalised, its causes, as loaded, its causes)}``."""
    table = md.split("| model | mode | normalised | causes | as loaded | causes |", 1)[1]
    out = {}
    for line in table.splitlines()[2:]:
        if not line.startswith("| "):
            break
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
        assert len(cells) == 6, line
        assert cells[0] not in out, f"{cells[0]} listed twice"
        out[cells[0]] = (cells[2], cells[3], cells[4], cells[5])
    return out


@pytest.fixture(scope="module")
def small_zoo(tmp_path_factory):
    """A fresh zoo run over four URDFs cbkit reads (one of them a file a strict reader
    refused), two that cbkit refuses (a mimic of a mimic; an origin that is no number),
    a byte-for-byte copy of one of them, two SDFormat files of pybullet_data (the KUKA
    whose base floats, which cbkit and Drake both read, and a gripper whose link named
    ``world`` Drake's parser refuses), and a model of a format without a comparison: the
    page and its JSON rows."""
    from cbkit.converters.example_robots import example_robot_urdf

    tmp_path = tmp_path_factory.mktemp("zoo")
    files = {"good": _urdf("", ""),
             "mimic_of_mimic": _urdf("", '<mimic joint="j1" multiplier="2"/>', '<mimic joint="j2" multiplier="2"/>'),
             "no_number": _urdf("", "").replace('xyz="0 0 0.2"', 'xyz="0 0 0.2m"', 1),
             "declaration_late": "<!-- made by hand -->\n" + '<?xml version="0.0" ?>\n' + _urdf("", "")}
    models = []
    for name, text in files.items():
        (tmp_path / f"{name}.urdf").write_text(text)
        models.append((f"tmp: {name}.urdf", tmp_path / f"{name}.urdf", "urdf"))
    (tmp_path / "good_copy.urdf").write_text(files["good"])
    models.append(("tmp: good_copy.urdf", tmp_path / "good_copy.urdf", "urdf"))
    data = Path(pytest.importorskip("pybullet_data").getDataPath())
    for rel in SDF_FILES:
        models.append((f"pybullet_data: {rel}", data / rel, "sdf"))
    models.append(("erd: ur_description/urdf/ur5_robot.urdf", example_robot_urdf("ur_description/urdf/ur5_robot.urdf"),
                   "urdf"))
    (tmp_path / "model.xyz").write_text("<xyz/>")
    other = [("tmp: model.xyz", tmp_path / "model.xyz", "xyz")]
    real = zoo.compare_many
    out, rows = tmp_path / "zoo.md", tmp_path / "zoo.json"
    with pytest.MonkeyPatch.context() as patch:  # one run for the module's tests
        patch.setattr(zoo, "MODEL_LISTS", [lambda: iter(models), lambda: iter(other)])
        patch.setattr(zoo, "compare_many", lambda *a, **k: real(*a, **{**k, "engines": ENGINES, "progress": False}))
        assert zoo.main(["--jobs", "1", "--states", "3", "--match", "tmp:,ur5_robot,.sdf", "--output", str(out),
                         "--json", str(rows)]) == 0
    return out.read_text(), json.loads(rows.read_text())["rows"]


def test_the_zoo_lists_models_as_label_path_format_and_a_format_can_join(small_zoo):
    """Every model of every list is a row, named by its label; a model of a format the
    zoo cannot compare is "not compared", saying so, not dropped; the URDF list is the
    collections' robot files, labelled by collection."""
    md, rows = small_zoo
    lines = _model_lines(md)
    assert set(lines) == {"tmp: good.urdf", "tmp: mimic_of_mimic.urdf", "tmp: no_number.urdf",
                          "tmp: declaration_late.urdf", "erd: ur_description/urdf/ur5_robot.urdf", "tmp: model.xyz",
                          "tmp: good_copy.urdf", *(f"pybullet_data: {f}" for f in SDF_FILES)}
    assert lines["tmp: model.xyz"][0] == "not compared" and "no comparison of xyz models" in lines["tmp: model.xyz"][1]
    assert {r["format"] for r in rows.values()} == {"urdf", "xyz", "sdf"}
    labels = [label for label, _, fmt in zoo.urdf_models() if fmt == "urdf"]
    assert "erd: ur_description/urdf/ur5_robot.urdf" in labels and len(labels) == len(set(labels))
    assert all(label.startswith(("erd: ", "pybullet_data: ")) for label in labels)


def test_no_model_a_party_refused_is_counted_as_agreeing(small_zoo):
    """A fresh run: the files cbkit refuses are "not compared" with "not loaded by cbkit:"
    and the reason (the file's line and element where the URDF says it), never "agree";
    a file a strict reader refused but urdfdom reads (a late ``<?xml version="0.0" ?>``)
    agrees; no row whose parties include a refusal is in the agree column."""
    md, rows = small_zoo
    lines = _model_lines(md)
    for name in ("mimic_of_mimic", "no_number"):
        n, nc, a, ac = lines[f"tmp: {name}.urdf"]
        assert n == "not compared" and a in ("not compared", "disagree"), (name, n, a)  # as loaded, engines may differ
        assert nc.startswith("not loaded by cbkit: ") and "not loaded by cbkit: " in ac, (name, nc, ac)
    assert "line 1: <origin> of joint 'j1': attribute xyz='0 0 0.2m' is not a number" in lines["tmp: no_number.urdf"][1]
    assert "mimics 'j2'" in lines["tmp: mimic_of_mimic.urdf"][1] or "mimic" in lines["tmp: mimic_of_mimic.urdf"][1]
    assert lines["tmp: declaration_late.urdf"][0] == "agree" and lines["tmp: good.urdf"][0] == "agree"
    for path, r in rows.items():
        for mode in ("normalised", "as loaded"):
            row = r[mode]
            shown = lines[r["label"]][0 if mode == "normalised" else 2]
            if "error" in row or row.get("refused"):
                assert shown != "agree", (r["label"], mode, row)


def test_every_unexplained_quantity_is_on_its_row(small_zoo):
    """Each unexplained disagreement of a fresh run (pair, quantity, error) is on the
    model's line, whatever named causes stand beside it, and before them."""
    md, rows = small_zoo
    lines = _model_lines(md)
    seen = 0
    for r in rows.values():
        for mode, cell in (("normalised", 1), ("as loaded", 3)):
            text = lines[r["label"]][cell]
            for u in r[mode].get("unexplained", []):
                seen += 1
                assert f"unexplained {u['quantity']} (" in text and f"{u['pair']} {u['error']:.1e}" in text, (r, text)
                named = [k for k in zoo._cause_keys(r[mode]) if not k.startswith("unexplained")]
                for k in named:
                    assert text.index("unexplained") < text.index(k), text
    # the synthetic row of the issue: three unexplained FD disagreements beside two named causes
    row = {"verdict": DISAGREE, "agree": False, "refused": {},
           "pairs": {"pinocchio vs drake": "disagree: engine_failure, unexplained FD",
                     "mujoco vs drake": "disagree: mujoco_repair", "drake vs pybullet": "disagree: unexplained FD",
                     "pinocchio vs pybullet": "disagree: unexplained FD"},
           "unexplained": [{"pair": "pinocchio vs drake", "quantity": "FD", "error": 1.8e285},
                           {"pair": "pinocchio vs pybullet", "quantity": "FD", "error": 0.23},
                           {"pair": "drake vs pybullet", "quantity": "FD", "error": 1.0}]}
    verdict, causes = zoo._verdict(row)
    cell = zoo._cell(causes)
    assert verdict == "disagree"
    assert cell.startswith("unexplained FD (pinocchio vs drake 1.8e+285, pinocchio vs pybullet 2.3e-01, "
                           "drake vs pybullet 1.0e+00)"), cell
    assert "engine_failure" in cell and "mujoco_repair" in cell


def test_the_page_counts_are_those_of_a_fresh_run(small_zoo):
    """The count table of a fresh run is its rows' verdicts counted by
    :func:`row_verdict` (the rule of ``cbkit compare``), mode by mode; the models' lines
    say the same verdicts; the header counts the models and says the run's time."""
    md, rows = small_zoo
    lines = _model_lines(md)
    word = {AGREE: "agree", DISAGREE: "disagree", NOT_COMPARED: "not compared"}
    for k, mode in enumerate(("normalised", "as loaded")):
        verdicts = [word[row_verdict(r[mode])] for r in rows.values()]
        assert _counts(md)[mode] == tuple(verdicts.count(w) for w in ("agree", "disagree", "not compared")), mode
        assert sorted(verdicts) == sorted(v[2 * k] for v in lines.values()), mode
    assert f": {len(rows)} models," in md and re.search(r"\(\d+\.\d min, \d+ CPU s with --jobs 1 on a shared 2-core "
                                                       r"machine, load average \d+\.\d at the start and \d+\.\d at the end\)", md)


def test_the_committed_page_agrees_with_itself_and_with_the_models_here():
    """docs/zoo.md: its count table is its model lines counted; no line says "agree" with a
    "not loaded by" beside it or an unexplained quantity; and its models are those the
    generator lists on this machine (when both collections are installed)."""
    md = (ROOT / "docs" / "zoo.md").read_text()
    lines = _model_lines(md)
    for k, mode in enumerate(("normalised", "as loaded")):
        verdicts = [v[2 * k] for v in lines.values()]
        assert _counts(md)[mode] == tuple(verdicts.count(w) for w in ("agree", "disagree", "not compared")), mode
    for label, (n, nc, a, ac) in lines.items():
        for verdict, causes in ((n, nc), (a, ac)):
            if verdict == "agree":
                assert causes == "", (label, causes)
            if "not loaded by" in causes or "unexplained" in causes:
                assert verdict != "agree", label
    m = re.search(r"with a movable joint: (\d+) models", md)
    assert m and int(m.group(1)) == len(lines)
    here = [label for label, _, _ in zoo.zoo_models()]
    if {label.split(":")[0] for label in here} >= {"erd", "pybullet_data"}:
        assert sorted(here) == sorted(lines), sorted(set(here) ^ set(lines))


def test_a_static_root_mujoco_fuses_as_loaded_is_a_named_normalisation_not_a_refusal():
    """As loaded, MuJoCo fuses a static root into the world body (Panda's panda_link0):
    MuJoCo takes part (it was "not loaded by mujoco: no body 'panda_link0'"), its
    settings name the normalisation ``fused_root``, and its frames agree with Pinocchio's
    (no frames disagreement)."""
    from cbkit.converters.example_robots import example_robot_urdf
    from cbkit.validation.compare import compare_urdf

    c = compare_urdf(example_robot_urdf("panda_description/urdf/panda.urdf"), states=3, whole=True, as_loaded=True,
                     engines=ENGINES)
    assert "mujoco" not in c.refused and "mujoco" in c.parties, c.refused
    assert any(s.startswith("fused_root: the static root 'panda_link0'") for e in c.engines for s in e.settings)
    assert not [d for d in c.disagreements if d.quantity == "frames"], c.disagreements


_MJCF_BODY = '<inertial pos="0 0 -0.5" mass="1" diaginertia="0.1 0.2 0.3"/>'


@pytest.fixture(scope="module")
def mjcf_zoo(tmp_path_factory):
    """A fresh zoo run over MJCF models: one every reader agrees on, one Drake reads
    otherwise (a body of two hinges placed away from its parent), one of two body trees
    (Pinocchio's parser reads the first), one MuJoCo's compiler refuses; with Pinocchio,
    MuJoCo and Drake, the readers of MJCF."""
    tmp_path = tmp_path_factory.mktemp("mjcf_zoo")
    bodies = {"chain": '<body name="a"><joint name="j" axis="0 1 0"/>' + _MJCF_BODY + '<body name="b" pos="0 0 -1">'
                       '<joint name="k" axis="1 0 0"/>' + _MJCF_BODY + "</body></body>",
              "two_hinges": '<body name="a" pos="0 0 1"><joint name="j1" axis="1 0 0"/><joint name="j2" axis="0 1 0"/>'
                            + _MJCF_BODY + '<body name="b" pos="0 0 -1">' + _MJCF_BODY + "</body></body>",
              "two_trees": '<body name="a"><joint name="j" axis="0 1 0"/>' + _MJCF_BODY + '</body><body name="t" '
                           'pos="1 0 0"><joint name="k" type="slide" axis="1 0 0"/>' + _MJCF_BODY + "</body>",
              "refused": '<body name="a"><joint name="j" type="bogus"/>' + _MJCF_BODY + "</body>"}
    models = []
    for name, body in bodies.items():
        path = tmp_path / f"{name}.xml"
        path.write_text(f'<mujoco model="{name}"><worldbody>{body}</worldbody></mujoco>')
        models.append((f"tmp: {name}.xml", path, "mjcf"))
    real = zoo.compare_many
    out, rows = tmp_path / "zoo.md", tmp_path / "zoo.json"
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(zoo, "MODEL_LISTS", [lambda: iter(models)])
        patch.setattr(zoo, "compare_many", lambda *a, **k: real(*a, **{**k, "engines": ["pinocchio", "mujoco", "drake"],
                                                                      "progress": False}))
        assert zoo.main(["--jobs", "1", "--states", "3", "--match", "tmp:", "--output", str(out), "--json",
                         str(rows)]) == 0
    return out.read_text(), json.loads(rows.read_text())["rows"]


def test_the_mjcf_rows_of_a_fresh_run_name_every_disagreement_and_refusal(mjcf_zoo):
    """MJCF models join the page: the counts are a fresh run's verdicts; the model every
    reader agrees on agrees; Drake's reading of a two-hinge body is a disagreement named
    ``drake_joint_order`` and nothing unexplained; the two trees are not compared, "not
    loaded by pinocchio" with the joint it lacks; MuJoCo's compiler's refusal is cbkit's,
    with MuJoCo's message."""
    md, rows = mjcf_zoo
    lines = _model_lines(md)
    word = {AGREE: "agree", DISAGREE: "disagree", NOT_COMPARED: "not compared"}
    verdicts = [word[row_verdict(r["normalised"])] for r in rows.values()]
    assert _counts(md)["normalised"] == tuple(verdicts.count(w) for w in ("agree", "disagree", "not compared"))
    assert {r["format"] for r in rows.values()} == {"mjcf"}
    assert lines["tmp: chain.xml"][0] == "agree"
    assert lines["tmp: two_hinges.xml"][:2] == ("disagree", "drake_joint_order")
    n, nc = lines["tmp: two_trees.xml"][:2]
    assert n == "not compared" and nc.startswith("not loaded by pinocchio: its model has no joint 'k'"), nc
    n, nc = lines["tmp: refused.xml"][:2]
    assert n == "not compared" and "not loaded by cbkit: MuJoCo's compiler refused it" in nc and "bogus" in nc, nc
    assert "## The MJCF models" in md and "`drake_joint_order` 1" in md


def test_the_committed_page_has_the_mjcf_table_every_disagreement_named():
    """docs/zoo.md: its MJCF models (the ``.xml`` lines) are the generator's MJCF list here;
    the format table's MJCF counts are those lines counted; every normalised MJCF
    disagreement has a named cause and none is unexplained (the causes of the readers are
    measured in tests/test_engines_mjcf.py)."""
    md = (ROOT / "docs" / "zoo.md").read_text()
    lines = {k: v for k, v in _model_lines(md).items() if k.endswith(".xml")}
    assert lines and "## The MJCF models" in md
    here = [label for label, _, _ in zoo.mjcf_models()]
    if {label.split(":")[0] for label in here} >= {"gymnasium", "pybullet_data"}:
        assert sorted(here) == sorted(lines), sorted(set(here) ^ set(lines))
    for k, mode in enumerate(("normalised", "as loaded")):
        m = re.search(rf"^\| mjcf \| {mode} \| (\d+) \| (\d+) \| (\d+) \|$", md, re.M)
        verdicts = [v[2 * k] for v in lines.values()]
        assert m and tuple(map(int, m.groups())) == tuple(verdicts.count(w) for w in ("agree", "disagree", "not compared"))
    for label, (n, nc, _, _) in lines.items():
        assert "unexplained" not in nc, (label, nc)
        if n == "disagree":
            assert nc.strip(), label


def test_a_copy_of_a_file_is_compared_once_and_named(small_zoo, tmp_path):
    """A file with the bytes of another (SHA-256) is compared once: its row repeats its
    original's verdicts and says whose copy it is, on the page too; a file one byte apart
    is no copy; an MJCF that includes other files is never one (its includes are found
    beside it)."""
    md, rows = small_zoo
    copy = next(r for r in rows.values() if r["label"] == "tmp: good_copy.urdf")
    original = next(r for r in rows.values() if r["label"] == "tmp: good.urdf")
    assert copy["same_as"] == "tmp: good.urdf" and "same_as" not in original
    assert copy["normalised"]["pairs"] == original["normalised"]["pairs"] and copy["normalised"]["pairs"]
    assert "tmp: good_copy.urdf = tmp: good.urdf" in md
    lines = _model_lines(md)
    assert lines["tmp: good_copy.urdf"] == lines["tmp: good.urdf"]
    text = _urdf("", "")
    a, b, c = (tmp_path / f"{n}.urdf" for n in "abc")
    a.write_text(text)
    b.write_text(text)
    c.write_text(text + " ")
    m1, m2 = tmp_path / "m1.xml", tmp_path / "m2.xml"
    for m in (m1, m2):
        m.write_text('<mujoco><include file="parts.xml"/></mujoco>')
    labels = {str(m1): ("m1", "mjcf"), str(m2): ("m2", "mjcf")}
    assert zoo.duplicates([str(a), str(b), str(c), str(m1), str(m2)], labels) == {str(b): str(a)}


def test_the_sdf_rows_are_read_or_refused_with_a_reason_and_compared_with_drake(small_zoo):
    """SDFormat rows of a fresh run: pybullet_data's KUKA (its base link free: Drake's
    ``Finalize`` floats it, cbkit's reader too) is read by cbkit and by Drake, and their tau,
    M and g agree to 1e-12 on the seeded states (the free root through Drake's layout); the
    gripper whose link is named ``world`` is "not loaded by" both, Drake's parser's message
    as the reason, never "agree"; the page has the SDF section with the files counted."""
    md, rows = small_zoo
    lines = _model_lines(md)
    kuka = next(r for r in rows.values() if r["label"] == "pybullet_data: kuka_iiwa/model.sdf")
    row = kuka["normalised"]
    assert row["floating"] and row["pairs"] == {"cbkit vs drake": "agree"} and not row["refused"]
    assert all(0 <= e < 1e-12 for e in row["errors"]["cbkit vs drake"].values()), row["errors"]
    assert lines["pybullet_data: kuka_iiwa/model.sdf"][:3] == ("agree", "", "agree")
    assert _model_lines(md)["pybullet_data: kuka_iiwa/model.sdf"] and "| pybullet_data: kuka_iiwa/model.sdf | floating |" in md
    n, nc, a, ac = lines["pybullet_data: gripper/wsg50_one_motor_gripper.sdf"]
    assert n == a == "not compared"
    for party in ("cbkit", "drake"):
        assert f"not loaded by {party}: " in nc and "The supplied link name [world] is reserved" in nc, nc
    assert "## The SDFormat models" in md and "The 2 SDFormat files: 1 agree, 0 disagree, 1 not compared." in md


def test_an_sdf_disagreement_is_found_not_hidden(monkeypatch):
    """The SDF comparison can fail: Drake's answers with the free root's layout left
    unmapped (the mistake the layout map exists for) disagree on the floating KUKA, each
    quantity beyond tolerance unexplained with its error, and the row is DISAGREE."""
    data = Path(pytest.importorskip("pybullet_data").getDataPath())
    from cbkit.validation.engines import layouts

    monkeypatch.setattr(layouts, "base_velocity_map", lambda engine, q7, com=None: np.eye(6))
    row = zoo.sdf_row(data / "kuka_iiwa" / "model.sdf", 5)
    assert row["verdict"] == DISAGREE and row_verdict(row) == DISAGREE, row
    bad = {u["quantity"]: u["error"] for u in row["unexplained"]}
    assert {"M", "tau"} <= set(bad) and all(e > 1e-6 for e in bad.values()), bad


def test_each_worker_computes_on_one_thread_and_the_settings_come_back():
    """Inside :class:`zoo.one_thread_per_worker` (two jobs) a forked worker's OpenBLAS
    starts no thread beside it for a large product (counted in /proc: the independent
    reference), where outside it starts at least one; the thread variables are set where
    the user had not set them, and given back after; one job changes nothing."""
    import multiprocessing
    import os

    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("one usable core: OpenBLAS starts no thread beside the caller anyway")
    ctx = multiprocessing.get_context("fork")
    before = {v: os.environ.get(v) for v in zoo.THREAD_VARIABLES}
    with ctx.Pool(1) as pool:
        outside = pool.apply(_threads_after_a_product)
    with zoo.one_thread_per_worker(2):
        for v in zoo.THREAD_VARIABLES:
            assert os.environ.get(v) == (before[v] if before[v] is not None else "1") or v == "NUMBA_NUM_THREADS"
        with ctx.Pool(1) as pool:
            inside = pool.apply(_threads_after_a_product)
    assert {v: os.environ.get(v) for v in zoo.THREAD_VARIABLES} == before
    if before["OPENBLAS_NUM_THREADS"] is None:
        assert inside == 1 and outside >= 2, (inside, outside)
    with zoo.one_thread_per_worker(1):
        assert {v: os.environ.get(v) for v in zoo.THREAD_VARIABLES} == before


def _threads_after_a_product() -> int:
    """The threads of this process after a 400 x 400 product (OpenBLAS starts its own)."""
    import os

    import numpy as np

    a = np.random.default_rng(0).random((400, 400))
    (a @ a).sum()
    return len(os.listdir("/proc/self/task"))


def test_pybullets_mjcf_reader_is_left_out_per_model_naming_what_it_drops(mjcf_zoo):
    """PyBullet's ``loadMJCF`` on MJCF models: Gymnasium's ant (its torso on a free joint
    ``root``, as the file's text says) is read without that joint, the other eight moving
    joints kept, and the reason says so; a file of two body trees becomes two or more
    multibodies, the first tree's hinge to the world dropped; a file MuJoCo refuses is said to have no reference reading; the page of a
    fresh run has the section, one line per MJCF model, and no PyBullet verdict."""
    pytest.importorskip("pybullet")
    gym = pytest.importorskip("gymnasium", reason="Gymnasium ships the ant")
    from lxml import etree

    ant = Path(gym.__file__).parent / "envs" / "mujoco" / "assets" / "ant.xml"
    root = etree.parse(str(ant)).getroot()
    free = [j.get("name") for j in root.iter("joint") if j.get("type") == "free"]
    hinges = [j.get("name") for j in root.iter("joint") if j.get("name") and j.get("type") in (None, "hinge")]
    assert free == ["root"] and len(hinges) == 8
    r = zoo.pybullet_mjcf_reading(str(ant))
    assert r["free_dropped"] == free and sorted(r["joints"]) == sorted(hinges) and not r["extra"], r
    assert "drops the free joint root" in zoo.pybullet_mjcf_why(r)
    md, rows = mjcf_zoo
    assert "## PyBullet's MJCF reader" in md
    section = md.split("## PyBullet's MJCF reader", 1)[1].split("| model | mode |", 1)[0]
    for r in rows.values():
        assert f"| {r['label']} | " in section, r["label"]
    two = next(r for r in rows.values() if r["label"] == "tmp: two_trees.xml")["pybullet_mjcf"]
    # measured: the first tree's hinge to the world is lost (its body becomes a multibody's base)
    assert two["multibodies"] >= 2 and two["joints"] == ["k"] and two["dropped"] == ["j"], two
    assert "drops j" in zoo.pybullet_mjcf_why(two) and "splits <worldbody>" in zoo.pybullet_mjcf_why(two)
    refused = next(r for r in rows.values() if r["label"] == "tmp: refused.xml")["pybullet_mjcf"]
    assert refused.get("error") or refused["mujoco_joints"] is None, refused
    assert all("pybullet" not in r["normalised"].get("pairs", {}) for r in rows.values())


def test_the_generator_run_as_a_module_compares_an_sdf_in_its_worker(tmp_path):
    """``python -m cbkit.validation.zoo`` (the module is ``__main__`` there): the SDF rows are
    computed in the engine worker process, which must find the comparison by the module's
    importable name (it read "engine crashed: Can't get attribute 'sdf_row' on <module
    '__main__'>" on every SDF row, as cbkit's refusal)."""
    import subprocess
    import sys

    pytest.importorskip("pybullet_data")
    out = tmp_path / "zoo.md"
    r = subprocess.run([sys.executable, "-m", "cbkit.validation.zoo", "--jobs", "1", "--states", "3", "--match",
                        "kuka_iiwa/model.sdf", "--output", str(out)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    lines = _model_lines(out.read_text())
    assert lines == {"pybullet_data: kuka_iiwa/model.sdf": ("agree", "", "agree", "")}, lines
