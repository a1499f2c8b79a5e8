"""cbkit.backend: the compile notice is best effort, never a failure of the computation."""

from __future__ import annotations

import types

import pytest

from cbkit import backend


def test_a_compile_notice_that_cannot_be_printed_does_not_fail_the_compile(monkeypatch):
    """CI saw a kernel's first compile fail with 'I/O operation on closed file': the pytest
    plugin's notice wrote to a terminal stream already closed. The notice is dropped instead."""
    pytest.importorskip("numba", reason="the notice listens to numba's compile events")
    from numba.core import event

    registered = []
    monkeypatch.setattr(backend, "_ANNOUNCED", [])
    monkeypatch.setattr(event, "register", lambda kind, listener: registered.append(listener))

    def closed(line):
        raise ValueError("I/O operation on closed file.")

    assert backend.announce_compiles(closed)
    listener = registered[0]
    kernel = types.SimpleNamespace(py_func=types.SimpleNamespace(__module__="cbkit._kernels"))
    listener.on_start(types.SimpleNamespace(data={"dispatcher": kernel}))  # raises nothing
    assert listener.said
