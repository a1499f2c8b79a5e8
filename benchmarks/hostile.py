"""Hostile inputs through ``cbkit compare``: does any verdict lie, crash or hang? (Not CI.)

Writes a set of odd URDF trees (names, mimic couplings, mass properties, limits, numbers,
XML, sizes that a careless or malicious file has), runs ``cbkit compare FILE`` on each (and
with ``--floating``, when asked) with a time limit, then the whole folder with ``--jobs 2``, and counts:

- ``lie``: exit 0 (or a row ``agree``) although cbkit or an engine refused the file, or a
  printed error is not finite;
- ``crash``: an exit status other than 0, 1, 2, or a traceback / ``internal error`` /
  ``Fatal Python error`` on stderr, or more than one line on stderr with exit 2;
- ``hang``: still running after ``--timeout`` seconds (killed);
- ``ok``: everything else (agree, a disagreement with its cause, a one-line refusal).

Run it from the repository root with the interpreter the tests use::

    python benchmarks/hostile.py                       # this checkout
    python benchmarks/hostile.py --tree /tmp/old       # another checkout (git worktree) laid out as installed

Exit status 0 when no file lies, crashes or hangs.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LAYOUT = {"cbkit": "cbkit", "converters": "cbkit/converters", "validation": "cbkit/validation", "robots": "cbkit/robots"}


def _link(name, mass="1", inertia="0.01 0.01 0.01", com="0 0 0.1", extra=""):
    ixx, iyy, izz = inertia.split()
    return (f'<link name="{name}"><inertial><origin xyz="{com}"/><mass value="{mass}"/>'
            f'<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/></inertial>{extra}</link>')


def _joint(name, parent, child, kind="revolute", lower="-1", upper="1", axis="0 0 1", xyz="0 0 0.2", rpy="0 0 0",
           extra=""):
    limit = f'<limit lower="{lower}" upper="{upper}" effort="10" velocity="1"/>' if kind in ("revolute", "prismatic") else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{limit}{extra}</joint>')


def tree(**over) -> str:
    """A small tree (base, a two-joint arm, a branch with a mimic finger); ``over`` replaces
    one part by name."""
    parts = {
        "base": '<link name="base"/>',
        "l1": _link("l1"), "l2": _link("l2"), "b1": _link("b1"), "f1": _link("f1", "0.1", "0.001 0.001 0.001"),
        "j1": _joint("j1", "base", "l1"), "j2": _joint("j2", "l1", "l2", axis="0 1 0"),
        "jb": _joint("jb", "l1", "b1", xyz="0.1 0 0.1"),
        "jf": _joint("jf", "b1", "f1", kind="prismatic", lower="0", upper="0.05", axis="1 0 0",
                     extra='<mimic joint="jb" multiplier="0.5" offset="0"/>'),
    }
    parts.update(over)
    return '<?xml version="1.0"?>\n<robot name="hostile">\n' + "\n".join(p for p in parts.values() if p) + "\n</robot>\n"


def cases() -> dict[str, str]:
    c = {
        "plain": tree(),
        "empty_joint_name": tree(j2=_joint("", "l1", "l2")),
        "whitespace_joint_name": tree(j2=_joint("  ", "l1", "l2")),
        "c1_control_in_name": tree(j2=_joint("j&#x9b;2", "l1", "l2")),
        "del_in_link_name": tree(l2=_link("l&#x7f;2"), j2=_joint("j2", "l1", "l&#x7f;2")),
        "newline_pipe_in_name": tree(j2=_joint("j|2&#10;x", "l1", "l2")),
        "mimic_of_mimic": tree(f2=_link("f2", "0.1", "0.001 0.001 0.001"), jf2=_joint(
            "jf2", "f1", "f2", kind="prismatic", lower="0", upper="0.05", axis="1 0 0",
            extra='<mimic joint="jf" multiplier="1" offset="0"/>')),
        "mimic_of_fixed": tree(jb=_joint("jb", "l1", "b1", kind="fixed")),
        "mimic_of_missing": tree(jf=_joint("jf", "b1", "f1", kind="prismatic", lower="0", upper="0.05",
                                           extra='<mimic joint="nope"/>')),
    }
    for v in ("nan", "inf", "-inf", "1e300"):
        for key in ("multiplier", "offset"):
            other = "offset" if key == "multiplier" else "multiplier"
            c[f"mimic_{key}_{v}"] = tree(jf=_joint("jf", "b1", "f1", kind="prismatic", lower="0", upper="0.05",
                                                   extra=f'<mimic joint="jb" {key}="{v}" {other}="{0 if other == "offset" else 1}"/>'))
    for v in ("0", "-1", "nan", "1e300", "1e-300"):
        c[f"mass_{v}"] = tree(l2=_link("l2", mass=v))
    c["inertia_1e300"] = tree(l2=_link("l2", inertia="1e300 1e300 1e300"))
    c["inertia_negative"] = tree(l2=_link("l2", inertia="-0.01 0.01 0.01"))
    c["inertia_triangle"] = tree(l2=_link("l2", inertia="0.01 0.01 0.1"))
    c["com_nan"] = tree(l2=_link("l2", com="nan 0 0"))
    c["com_1e300"] = tree(l2=_link("l2", com="1e300 0 0"))
    c["limits_reversed"] = tree(j1=_joint("j1", "base", "l1", lower="1", upper="-1"))
    c["limits_1e16"] = tree(j1=_joint("j1", "base", "l1", lower="-1e16", upper="1e16"))
    c["limits_nan"] = tree(j1=_joint("j1", "base", "l1", lower="nan", upper="1"))
    c["axis_zero"] = tree(j2=_joint("j2", "l1", "l2", axis="0 0 0"))
    c["axis_nan"] = tree(j2=_joint("j2", "l1", "l2", axis="nan 0 1"))
    c["origin_nan"] = tree(j2=_joint("j2", "l1", "l2", xyz="nan 0 0"))
    c["origin_1e300"] = tree(j2=_joint("j2", "l1", "l2", xyz="1e300 0 0"))
    c["rpy_1e300"] = tree(j2=_joint("j2", "l1", "l2", rpy="1e300 0 0"))
    c["rpy_gimbal"] = tree(j2=_joint("j2", "l1", "l2", rpy="2.356 -1.5707963267948966 2.356"))
    c["duplicate_joint"] = tree(j2=_joint("j1", "l1", "l2"))
    c["duplicate_link"] = tree(b1=_link("l2"), jb=_joint("jb", "l1", "l2"))
    c["cycle"] = tree(j1=_joint("j1", "l2", "l1"))
    c["missing_child"] = tree(j2=_joint("j2", "l1", "nowhere"))
    c["unknown_type"] = tree(j2=_joint("j2", "l1", "l2", kind="helical"))
    c["floating_joint"] = tree(j2=_joint("j2", "l1", "l2", kind="floating"))
    c["planar_joint"] = tree(j2=_joint("j2", "l1", "l2", kind="planar"))
    c["continuous"] = tree(j2=_joint("j2", "l1", "l2", kind="continuous"))
    c["missing_mesh"] = tree(l2=_link("l2", extra='<visual><geometry><mesh filename="package://nope/m.stl"/>'
                                                  '</geometry></visual>'))
    plain = tree()
    c["xml_version_0"] = plain.replace('<?xml version="1.0"?>', '<?xml version="0.0" ?>')
    c["comment_before_decl"] = "<!-- c -->\n" + plain
    c["bom"] = "\ufeff" + plain
    c["truncated"] = plain[: len(plain) // 2]
    c["trailing_garbage"] = plain + "garbage"
    c["empty_file"] = ""
    c["empty_robot"] = '<robot name="r"/>'
    c["billion_laughs"] = ('<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaaaaaaaa">'
                           + "".join(f'<!ENTITY {chr(98 + i)} "{("&" + chr(97 + i) + ";") * 10}">' for i in range(8))
                           + ']><robot name="&i;"><link name="base"/></robot>')
    c["external_entity"] = ('<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
                            '<robot name="&x;"><link name="base"/></robot>')
    chain = ['<link name="c0"/>'] + [_link(f"c{i}") + _joint(f"k{i}", f"c{i - 1}", f"c{i}") for i in range(1, 201)]
    c["chain_200"] = '<robot name="chain">' + "".join(chain) + "</robot>"
    deep = ['<link name="c0"/>'] + [_link(f"c{i}") + _joint(f"k{i}", f"c{i - 1}", f"c{i}") for i in range(1, 2001)]
    c["deep_2000"] = '<robot name="deep">' + "".join(deep) + "</robot>"
    return c


VERDICT = re.compile(r"^#.*:\s*(agree|DISAGREE|NOT COMPARED.*|ERROR)\b", re.M)
BAD_ERR = ("Traceback", "internal error", "Fatal Python error", "Segmentation fault")
NONFINITE = re.compile(r"(?<![\w.])(nan|inf)(?![\w])", re.I)


def classify(code: int | None, out: str, err: str) -> tuple[str, str]:
    if code is None:
        return "hang", "killed at the time limit"
    if code not in (0, 1, 2) or any(b in err for b in BAD_ERR):
        return "crash", f"exit {code}: " + (err.strip().splitlines() or [""])[-1][:160]
    refused = re.search(r"could not load|refused|not loaded|NOT COMPARED", out + err)
    if code == 0 and (refused or NONFINITE.search(out)):
        return "lie", "exit 0 with " + ("a refusal" if refused else "a non-finite number")
    if code == 2 and len(err.strip().splitlines()) > 1 and not out.strip():
        return "crash", f"exit 2 with {len(err.strip().splitlines())} lines on stderr"
    return "ok", f"exit {code}"


def run(cmd, env, timeout) -> tuple[int | None, str, str, float]:
    t = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, start_new_session=True)
    try:
        out, err = p.communicate(timeout=timeout)
        code = p.returncode
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, 9)
        out, err = p.communicate()
        code = None
    return code, out.decode(errors="replace"), err.decode(errors="replace"), time.perf_counter() - t


def lay_out(tree_root: Path, into: Path) -> Path:
    for src, dst in LAYOUT.items():
        shutil.copytree(tree_root / src, into / dst, ignore=shutil.ignore_patterns("__pycache__"), dirs_exist_ok=True)
    return into


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tree", type=Path, help="a checkout to run instead of the installed cbkit (laid out as installed)")
    ap.add_argument("--timeout", type=float, default=120.0)
    ap.add_argument("-k", action="append", default=[], help="only cases whose name contains a word")
    ap.add_argument("--no-folder", action="store_true", help="skip the folder run")
    ap.add_argument("--floating", action="store_true", help="each file with --floating too")
    a = ap.parse_args(argv)
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop("CBKIT_DEBUG", None)
    work = Path(tempfile.mkdtemp(prefix="cbkit-hostile-"))
    if a.tree:
        env["PYTHONPATH"] = str(lay_out(a.tree.resolve(), work / "site"))
    folder = work / "urdf"
    folder.mkdir()
    all_cases = {k: v for k, v in cases().items() if not a.k or any(w in k for w in a.k)}
    for name, text in all_cases.items():
        (folder / f"{name}.urdf").write_text(text, encoding="utf-8")
    cbkit = [sys.executable, "-m", "cbkit.cli"]
    rows, counts = [], {}
    for name in all_cases:
        for extra in ([], ["--floating"]) if a.floating else ([],):
            code, out, err, dt = run(cbkit + ["compare", str(folder / f"{name}.urdf"), "--states", "3", *extra], env,
                                     a.timeout)
            kind, why = classify(code, out, err)
            counts[kind] = counts.get(kind, 0) + 1
            label = name + (" --floating" if extra else "")
            rows.append((label, kind, why, dt))
            print(f"{label:36s} {kind:6s} {dt:6.1f} s  {why}", flush=True)
    if not a.no_folder:
        code, out, err, dt = run(cbkit + ["compare", str(folder), "--states", "3", "--jobs", "2"], env,
                                 a.timeout * 4)
        listed = sum(1 for n in all_cases if f"{n}.urdf" in out)
        kind, why = classify(code, out, err)
        if kind == "ok" and listed < len(all_cases):
            kind, why = "crash", f"{len(all_cases) - listed} files have no row"
        if kind == "ok" and code == 0:
            kind, why = "lie", "the folder of hostile files exits 0"
        counts[kind] = counts.get(kind, 0) + 1
        print(f"{'folder --jobs 2':36s} {kind:6s} {dt:6.1f} s  {why}; {listed} of {len(all_cases)} files listed")
    print("\n" + ", ".join(f"{k}: {v}" for k, v in sorted(counts.items())) + f" ({sum(counts.values())} runs)")
    shutil.rmtree(work, ignore_errors=True)
    return 0 if set(counts) <= {"ok"} else 1


if __name__ == "__main__":
    sys.exit(main())
