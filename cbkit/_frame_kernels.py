"""The lean single state of a named frame (numba): its pose and Jacobian in one compiled
call of five arguments.

The pose and the columns are ``cbkit._ik_kernels``' own (``_pose`` over the frame's path
from the base, ``_jacobian``; :func:`cbkit._ik_kernels.frames` runs the same two for a
batch). What differs is the call: ``frame_one`` there takes nine arrays, and numba unboxes
each argument of a call (~0.15 us an array), which on a robot as small as Solo12 is as
much as the kernel's work. Here everything constant about a robot and a frame is packed
once (:func:`frame_arrays`) into one int array and one float array, unpacked in the
kernel as views.

Caching: numba keys a cached kernel by its own file only, so the kernel closes over a
hash of ``cbkit/_kernels.py`` and ``cbkit/_ik_kernels.py`` (whose functions it compiles
in), which numba does put in the key.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numba as nb
import numpy as np

from ._ik_kernels import _jacobian, _pose
from ._kernels import WORK_ROWS, _chain, _lean_q

__all__ = ["frame_arrays", "frame_one"]

#: entries of the int array before the chain's 4 n: n, nq, Jacobian (0/1), coupled (0/1),
#: the C-B frame (-1: none), the link, G's rows, the path's length
HEADER = 8

_DEPENDS = hashlib.sha256(b"".join(Path(f.py_func.__code__.co_filename).read_bytes() for f in (_chain, _jacobian))
                          ).hexdigest()


def _make_kernel(depends: str):
    def frame_one(I, F, q, H, J):
        """Pose into H (4, 4) and, when I asks for it, the Jacobian into J (6, nv) of q
        (nq,), checked here (its length, every entry finite, a free root's quaternion
        within the lean rule of ``cbkit._kernels._lean_q``); False, nothing written, for a
        state the checked path must name. I, F: :func:`frame_arrays`."""
        _ = len(depends)  # noqa: F841
        n, nq, jac, coupled, fcb, flink, nx, plen = I[0], I[1], I[2], I[3] != 0, I[4], I[5], I[6], I[7]
        ints = I[HEADER:HEADER + 4 * n]
        if not _lean_q(ints, q, nq):
            return False
        path = I[HEADER + 4 * n:HEADER + 4 * n + plen]
        a = n * 36
        L = F[:a].reshape((n, 12, 3))
        fpose = F[a:a + 16].reshape((4, 4))
        gc = nq if coupled else 0
        G = F[a + 16:a + 16 + nx * gc].reshape((nx, gc))
        b = F[a + 16 + nx * gc:a + 16 + nx * gc + nx]
        W = np.empty((n + 1, WORK_ROWS, 3))
        x, Jx = np.empty(nx), np.empty((6, nx))
        _pose(ints, L, G, b, coupled, fcb, flink, fpose, q, x, W, H, path)
        H[3, 0], H[3, 1], H[3, 2], H[3, 3] = 0.0, 0.0, 0.0, 1.0
        if jac:
            _jacobian(ints, G, coupled, fcb, flink, W, H, Jx, J)
        return True

    return frame_one


#: the lean kernel's Python function, as numba's cache knows it (cbkit.cli.first_run asks
#: whether it is compiled without compiling it)
frame_one_py = _make_kernel(_DEPENDS)

_RO_INTS = nb.types.Array(nb.int64, 1, "C", readonly=True)
_RO_FLOATS = nb.types.Array(nb.float64, 1, "C", readonly=True)
_OUT = nb.types.Array(nb.float64, 2, "C")
_SIGNATURES = [nb.boolean(_RO_INTS, _RO_FLOATS, Q, _OUT, _OUT)
               for Q in (nb.types.Array(nb.float64, 1, "C"), nb.types.Array(nb.float64, 1, "C", readonly=True))]
_ONE: list = []


def frame_one():
    """The dispatcher of the lean single state for cbkit's own arrays and a float64 C vector
    q (writable or not; anything else is a TypeError at the call, and the caller takes its
    checked path), compiled (or loaded from the cache) on first use, not at import."""
    if not _ONE:
        _ONE.append(nb.njit(_SIGNATURES, cache=True)(_make_kernel(_DEPENDS)))
    return _ONE[0]


def frame_arrays(chain, nq: int, cb, link: int, pose, path, jacobian: bool, coupling=None):
    """``(I, F)`` of a frame of a robot (its tree's chain; ``coupling``: a fixed-base robot's
    mimic joints' (G, b), or None), read-only: I the :data:`HEADER`, the chain's ints and
    the frame's path from the base (:func:`cbkit._ik_kernels.frame_path`); F the chain's
    link rows, the frame's pose (4, 4) in its link, G and b."""
    n = chain.n
    G, b = (np.zeros((0, 0)), np.zeros(0)) if coupling is None else (np.asarray(a, dtype=float) for a in coupling)
    nx = chain.dof if coupling is not None else 0
    path = np.asarray(path, dtype=np.int64)
    I = np.concatenate([[n, nq, int(jacobian), int(coupling is not None), -1 if cb is None else int(cb), int(link), nx,
                         len(path)], chain.ints, path]).astype(np.int64)
    F = np.concatenate([chain.links.reshape(-1), np.asarray(pose, dtype=float).reshape(-1), G.reshape(-1), b.reshape(-1)])
    for a in (I, F):
        a.setflags(write=False)
    return I, F
