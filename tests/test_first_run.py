"""The first run: cbkit.cli.first_run reads numba's cache index, announces a compile and
compiles only what a command uses; importing cbkit compiles nothing."""

from __future__ import annotations

import importlib
import io
import subprocess
import sys

import pytest

from cbkit.cli import first_run

TOY = '''
import numba as nb

@nb.njit(cache=True)
def f(x):
    return x + 1.0
'''


@pytest.fixture
def toy(tmp_path, monkeypatch):
    """A kernel module of its own in a fresh folder (numba caches next to it): never compiled."""
    name = f"cbkit_toy_{tmp_path.name.replace('-', '_')}"
    (tmp_path / f"{name}.py").write_text(TOY)
    monkeypatch.syspath_prepend(str(tmp_path))
    return name, importlib.import_module(name)


def test_cached_reads_numbas_index(toy):
    _, mod = toy
    assert not first_run.cached(mod.f.py_func)
    assert mod.f(1.0) == 2.0
    assert first_run.cached(mod.f.py_func)


def test_prepare_announces_compiles_once_and_only_the_commands_groups(toy, monkeypatch):
    name, mod = toy
    calls = []
    groups = {"toy": ("a toy kernel", (f"{name}:f",), lambda: calls.append(mod.f(1.0)), 2.0),
              "never": ("another", (f"{name}:f",), lambda: calls.append("never"), 5.0)}
    monkeypatch.setattr(first_run, "GROUPS", groups)
    monkeypatch.setattr(first_run, "COMMANDS", {"toycmd": ("toy",), "other": ("never",)})
    monkeypatch.setattr(first_run, "_slowdown", lambda workers=1: 1.0)
    err = io.StringIO()
    assert first_run.missing("toycmd") == ["toy"]
    spent = first_run.prepare("toycmd", stream=err, progress=False)
    assert spent > 0 and calls == [2.0]
    text = err.getvalue()
    assert text.startswith("cbkit: compiling cbkit's kernels for this machine, once: about 2 s (a toy kernel;")
    assert "kernels compiled in" in text
    again = io.StringIO()
    assert first_run.prepare("toycmd", stream=again) == 0.0 and again.getvalue() == ""
    assert first_run.missing("other") == []  # the same kernel, now cached: the other group needs nothing
    assert first_run.prepare("robots", stream=again) == 0.0 and calls == [2.0]


def test_commands_name_known_groups_and_kernels():
    for command, groups in first_run.COMMANDS.items():
        assert groups and set(groups) <= set(first_run.GROUPS), command
    for _, kernels, _, seconds in first_run.GROUPS.values():
        assert seconds > 0
        for function in first_run._kernel_functions(kernels):
            assert callable(function) and function.__module__.startswith("cbkit._")


def test_importing_cbkit_and_the_kernels_compiles_nothing():
    """In a fresh interpreter: import cbkit and both kernel modules, touch the lean entry
    points; numba compiled no function (no dispatcher has an overload)."""
    code = ("import cbkit, cbkit._kernels as k, cbkit._ik_kernels as ik, numba\n"
            "from numba.core.registry import CPUDispatcher\n"
            "ds = [v for m in (k, ik) for v in vars(m).values() if isinstance(v, CPUDispatcher)]\n"
            "assert ds and all(not d.overloads for d in ds), [d.__name__ for d in ds if d.overloads]\n"
            "assert type(k.__dict__['rnea_one']).__name__ == '_Lean'\n"
            "print(len(ds))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert int(out.stdout) >= 10


def test_a_robot_that_does_not_load_is_refused_before_compiling(monkeypatch, capsys):
    """`cbkit fk nosuchrobot` on a fresh machine: the command line reads the ROBOT first and
    does not compile for a command that will refuse its input; a robot that loads is
    prepared."""
    from cbkit.cli import main

    seen = []
    monkeypatch.setattr(first_run, "missing", lambda command: ["fk"])  # a fresh machine
    monkeypatch.setattr(first_run, "prepare", lambda command, **kw: seen.append(command))
    assert main(["fk", "nosuchrobot"]) == 2
    assert seen == [] and "nosuchrobot" in capsys.readouterr().err
    assert main(["fk", "cincinnati_t3"]) == 0
    assert seen == ["fk"]
    # the app reads its ROBOT itself (no --base/--tip): refused before compiling too (it
    # used to compile three groups, then say the robot was not found)
    capsys.readouterr()
    assert main(["app", "nosuchrobot", "--no-browser"]) == 2
    err = capsys.readouterr().err
    assert seen == ["fk"] and err.count("\n") == 1 and "nosuchrobot" in err


TWO = '''
import numba as nb

@nb.njit(cache=True)
def f(x):
    return x + 1.0

@nb.njit(cache=True)
def g(x):
    return x * 2.0

def warm_f():
    f(1.0)

def warm_g():
    g(1.0)
'''


def test_groups_compile_in_parallel_processes_into_the_cache(tmp_path, monkeypatch):
    """Two groups on two workers: each compiled by its own interpreter into numba's cache
    (this process compiles neither: its dispatchers stay empty), the estimate the longest
    worker's share; CBKIT_COMPILE_WORKERS=1 keeps them in this process."""
    name = f"cbkit_two_{tmp_path.name.replace('-', '_')}"
    (tmp_path / f"{name}.py").write_text(TWO)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", str(tmp_path) + ":" + __import__("os").environ.get("PYTHONPATH", ""))
    mod = importlib.import_module(name)
    groups = {"a": ("group a", (f"{name}:f",), mod.warm_f, 3.0), "b": ("group b", (f"{name}:g",), mod.warm_g, 2.0)}
    monkeypatch.setattr(first_run, "GROUPS", groups)
    monkeypatch.setattr(first_run, "COMMANDS", {"two": ("a", "b")})
    monkeypatch.setattr(first_run, "_slowdown", lambda workers=1: 1.0)
    monkeypatch.setenv("CBKIT_COMPILE_WORKERS", "2")
    assert first_run.missing("two") == ["a", "b"]
    err = io.StringIO()
    first_run.prepare("two", stream=err, progress=False)
    assert "about 3 s" in err.getvalue()  # 3 and 2 s on two workers: the longer one
    assert first_run.missing("two") == []
    assert not mod.f.signatures and not mod.g.signatures  # compiled elsewhere, loaded on first call
    assert mod.f(1.0) == 2.0 and mod.g(2.0) == 4.0
    assert first_run._schedule([40.0, 26.0, 15.0, 8.0], 2) == 48.0 and first_run._schedule([5.0, 1.0], 1) == 6.0


def test_the_slowdown_is_the_workers_share_of_a_core_times_the_contention(monkeypatch):
    """On 2 cores at a load of 6 (this process one of them: 5 others), one worker gets a
    third of a core and two workers 2/7 each, and the compile needs 0.3 * 5 = 1.5 times its
    CPU seconds; an idle machine does not make them faster than 1x."""
    import os

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    monkeypatch.setattr(os, "getloadavg", lambda: (6.0, 6.0, 6.0))
    assert first_run._slowdown(1) == pytest.approx(3.0 * 1.5) and first_run._slowdown(2) == pytest.approx(3.5 * 1.5)
    monkeypatch.setattr(os, "getloadavg", lambda: (0.3, 0.3, 0.3))
    assert first_run._slowdown(2) == pytest.approx(1.0) and first_run._slowdown(1) == pytest.approx(1.0)
    monkeypatch.setattr(first_run, "_slowdown", lambda workers=1: 2.0)
    assert first_run.estimate(["fk", "id"], 1) == 2.0 * (first_run.GROUPS["fk"][3] + first_run.GROUPS["id"][3])


def test_the_compile_is_announced_by_the_command_not_to_a_captured_stderr(monkeypatch):
    """The ``cbkit`` command (or a terminal) hears about the compile; main() called from
    Python with stderr captured prints only the command's own lines, cold cache or warm
    (a test counting stderr lines passes on a fresh clone)."""
    import contextlib

    import cbkit.cli

    monkeypatch.setattr(cbkit.cli, "CONSOLE", False)
    with contextlib.redirect_stderr(io.StringIO()):
        assert first_run._announce() is False
    monkeypatch.setattr(cbkit.cli, "CONSOLE", True)
    with contextlib.redirect_stderr(io.StringIO()):
        assert first_run._announce() is True


def test_a_quiet_prepare_compiles_without_a_word(toy, monkeypatch):
    name, mod = toy
    calls = []
    monkeypatch.setattr(first_run, "GROUPS", {"toy": ("a toy kernel", (f"{name}:f",), lambda: calls.append(mod.f(1.0)),
                                                      2.0)})
    monkeypatch.setattr(first_run, "COMMANDS", {"toycmd": ("toy",)})
    monkeypatch.setenv("CBKIT_COMPILE_WORKERS", "1")
    err = io.StringIO()
    assert first_run.prepare("toycmd", stream=err, notice=False) > 0
    assert calls == [2.0] and err.getvalue() == "" and first_run.missing("toycmd") == []


def test_the_plugins_announcement_comes_once_at_cbkits_first_compile():
    """cbkit.backend.announce_compiles (the pytest plugin's call): one line when numba
    starts compiling a function of a cbkit module, none for another package's, registered
    once a process (run in its own interpreter: numba's listeners are for the process)."""
    import subprocess
    import sys

    code = """if True:
        import numba
        from cbkit.backend import announce_compiles
        lines = []
        assert announce_compiles(lines.append) and not announce_compiles(lines.append)
        def other(x):
            return x + 1
        def kernel(x):
            return x * 2
        kernel.__module__ = "cbkit.toy_kernels"
        numba.njit(other)(1)
        assert lines == [], lines
        k = numba.njit(kernel)
        k(1.0), k(2)  # two compiles of a cbkit function: one line
        print(lines)
    """
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-1500:]
    assert proc.stdout.strip() == str(["cbkit: compiling cbkit's kernels for this machine, once (a minute or more; "
                                       "later runs load them from numba's cache)"])
