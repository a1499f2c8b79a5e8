"""Reference engines behind one protocol: Pinocchio, MuJoCo, Drake and PyBullet.

Each adapter loads a :class:`~cbkit.validation.engines.urdf_model.UrdfModel` and answers,
for batches of states in the model's generalized coordinates (joints mapped by *name*,
never by order):

* ``frames(q, links)``: 4x4 frames of named links in the base link's frame;
* ``inverse_dynamics(q, qd, qdd)``: tau [N m or N];
* ``mass_matrix(q)``: M(q);
* ``gravity(q)``: g(q), the torques that hold the arm still;
* ``bias(q, qd)``: C(q, qd) qd + g(q);
* ``jacobian(q, link)``, ``jacobian_dot_qd(q, qd, link)``: the geometric Jacobian of a
  link frame's origin and d/dt(J) qd, rows linear then angular, base-link frame
  (Pinocchio's ``LOCAL_WORLD_ALIGNED``);
* ``forward_dynamics(q, qd, tau)``: qdd, by the engine's own forward dynamics where its
  tree is the coordinates (Pinocchio ``aba``, MuJoCo ``mj_forward``), else from its M and
  bias;
* ``describe()``: the engine, its version and every setting the adapter normalised.

**Normalisation** (the same physics in every engine, and each step reported): the
robot's gravity along -Z of the root link; no limit, contact, equality or friction-loss
forces, no damping, springs or armature (rotor inertia) unless the user asks to keep
the URDF's joint dynamics; no fusion of fixed links and no inertia from geometry; the
root welded to the world unless the adapter is built with ``floating=True``. Mimic
joints are computed on the unfolded tree and coupled back with ``G``
(:meth:`UrdfModel.coupling`), on every engine alike.

**MJCF.** :func:`read_model` reads a ``.xml`` path as an
:class:`~.mjcf_model.MjcfModel` (cbkit's reading: MuJoCo's compiler), whose file each
adapter then reads with its own MJCF parser (MuJoCo, Pinocchio, Drake; PyBullet refuses,
saying why); the armature, absent from cbkit's reading, is zeroed in each.

**Floating base** (``floating=True``; the model's base must be its root): the root is
free and the state is cbkit's free-flyer layout (:mod:`.layouts`): ``q`` has
``7 + dof`` entries, ``qd``, ``qdd`` and ``tau`` ``6 + dof``, the root's first; every
adapter maps it into its engine's own layout explicitly. Frames and Jacobians are then
in the world frame (the root moves), Jacobians with ``6 + dof`` columns.

**Installed engines.** Pinocchio comes with cbkit; MuJoCo, Drake and PyBullet with the
``engines`` extra (``pip install '.[engines]'`` in a checkout). :func:`available_engines` lists
what is installed, :func:`missing_engine_hint` the one line on installing the rest.
"""

from __future__ import annotations

import contextlib
import functools
import importlib
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from cbkit.errors import CBKitError, EngineError

from .layouts import FLOATING_LAYOUTS
from .urdf_model import UrdfModel, read_urdf
from .mjcf_model import MjcfModel, is_mjcf_model, read_mjcf

__all__ = ["ENGINE_NAMES", "engine_versions", "Engine", "EngineInfo", "load_engine", "load_engines", "parse_engines",
           "read_urdf", "read_mjcf", "read_model", "UrdfModel", "MjcfModel", "is_mjcf_model", "available_engines", "missing_engine_hint", "skipped_engines", "INSTALL_HINT"]

def read_model(source, base_link: str | None = None, tip_link: str | None = None, whole: bool = False) -> UrdfModel:
    """The engines' model of a robot file: an MJCF (a path ending in ``.xml``) by
    :func:`read_mjcf` (whole, floating as the file says), a URDF (path or text) by
    :func:`read_urdf`."""
    from pathlib import Path

    if isinstance(source, Path) or (isinstance(source, str) and "<" not in source):
        if Path(str(source)).suffix.lower() == ".xml":
            return read_mjcf(source, base_link, tip_link)
    return read_urdf(source, base_link, tip_link, whole=whole)


#: the engines cbkit knows, in the order the report shows them
ENGINE_NAMES = ("pinocchio", "mujoco", "drake", "pybullet")

_MODULES = {"pinocchio": "pinocchio_engine", "mujoco": "mujoco_engine", "drake": "drake_engine",
            "pybullet": "pybullet_engine"}
_DISTRIBUTIONS = {"pinocchio": "pin", "mujoco": "mujoco", "drake": "drake", "pybullet": "pybullet"}
_IMPORTS = {"pinocchio": "pinocchio", "mujoco": "mujoco", "drake": "pydrake", "pybullet": "pybullet"}

#: how to install the engines that are not there
INSTALL_HINT = "pip install '.[engines]' in a checkout of cbkit"  # on no package index: what works is the checkout


def available_engines(names=ENGINE_NAMES) -> tuple[str, ...]:
    """The engines among ``names`` whose Python package is installed (found by
    ``importlib.util.find_spec``, without importing them)."""
    from importlib.util import find_spec

    return tuple(n for n in names if find_spec(_IMPORTS[n]) is not None)


def missing_engine_hint(missing) -> str:
    """One line on the engines ``missing`` and how to install them."""
    missing = list(missing)
    one = {"pinocchio": "pin", "mujoco": "mujoco", "drake": "drake", "pybullet": "pybullet"}
    return (f"skipped {', '.join(missing)}: not installed; {INSTALL_HINT} adds MuJoCo, Drake and PyBullet "
            f"(or pip install {' '.join(one[n] for n in missing)})")


def engine_versions() -> dict[str, str]:
    """The installed version of every engine (``"not installed"`` when absent), read from
    the package metadata without importing the engines."""
    from importlib import metadata

    out = {}
    for name, dist in _DISTRIBUTIONS.items():
        try:
            out[name] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


@dataclass(frozen=True)
class EngineInfo:
    """What an engine is and how it was told to read the URDF.

    Attributes
    ----------
    name, version : str
    settings : tuple of str
        Every normalisation applied, and what the engine could not be told.
    """

    name: str
    version: str
    settings: tuple[str, ...]


def _guarded(method):
    """Run a batched query inside the adapter's :meth:`Engine._guard`; an engine's own
    exception (``pybullet.error: getLinkState failed.``, a RuntimeError of Drake's) becomes
    an :class:`EngineError` naming the engine, the file and the query: that engine cannot
    give this quantity, one line, not the end of the run."""
    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        try:
            with self._guard():
                return method(self, *args, **kwargs)
        except (CBKitError, MemoryError):
            raise
        except Exception as exc:  # noqa: BLE001 - each engine raises its own types
            raise EngineError(f"{self.name}: {method.__name__} failed on {self.model.label}: {type(exc).__name__}: "
                              f"{' '.join(str(exc).split())[:300]}") from None
    return wrapper


class Engine(ABC):
    """One engine's model of a URDF, in the model's generalized coordinates.

    Subclasses load the text and implement the per-state primitives on the engine's
    tree (one value per one-variable joint, in ``self.tree_joints`` order); this class
    maps joints by name, couples mimic joints and batches.

    Parameters
    ----------
    model : UrdfModel
    gravity : float
        Magnitude along -Z of the root link [m/s^2].
    keep_joint_dynamics : bool
        Keep the URDF's damping, friction, limits and rotor inertia where the engine
        reads them (to see what they do); by default every engine is told to drop them.
    floating : bool
        Free the root link (the model's base must be its root): the state takes cbkit's
        free-flyer layout (:mod:`cbkit.validation.engines.layouts`), mapped into the
        engine's own.
    as_loaded : bool
        Load the file with the engine's own defaults instead of the normalisation (and
        keep the joint dynamics): what a user of that engine really computes. Each
        adapter says in ``describe()`` which defaults it left on (MuJoCo: fusion of fixed
        links, inertia from geometry where none is given, limit, damping and friction
        forces; PyBullet: inertia from collision shapes; Drake: a floating root).

    Attributes
    ----------
    nq, nv : int
        Lengths of ``q`` and of ``qd``, ``qdd``, ``tau``: ``dof`` fixed, ``7 + dof`` and
        ``6 + dof`` floating.
    """

    name = ""

    def __init__(self, model: UrdfModel, gravity: float, keep_joint_dynamics: bool = False, floating: bool = False,
                 as_loaded: bool = False):
        self.model = model
        self.gravity_magnitude = float(gravity)
        self.as_loaded = bool(as_loaded)
        self.keep = bool(keep_joint_dynamics) or self.as_loaded
        self.floating = bool(floating)
        if self.floating and model.base != model.root:
            raise EngineError(f"{self.name}: {model.label}: a floating base is the root link {model.root!r}, "
                              f"not {model.base!r}")
        self._nb_q, self._nb_v = (7, 6) if self.floating else (0, 0)
        self.settings: list[str] = [f"gravity {self.gravity_magnitude:g} m/s^2 along -Z of the "
                                    + ("world" if self.floating else "root link")]
        if self.floating:
            self.settings.append(f"root link {model.root!r} free (floating base), state mapped from cbkit's free-flyer "
                                 "layout: " + FLOATING_LAYOUTS[self.name]["q"] + "; " + FLOATING_LAYOUTS[self.name]["v"])
        try:
            self.tree_joints = tuple(self._load())
        except EngineError:
            raise
        except Exception as exc:  # each engine raises its own types on a file it refuses
            raise EngineError(f"{self.name}: cannot load {model.label}: {' '.join(str(exc).split())}") from None
        missing = [n for n in model.coordinates if n not in self.tree_joints]
        if missing:  # a coordinate the engine's model lacks would move nothing there: not comparable
            raise EngineError(f"{self.name}: {model.label}: its model has no joint {', '.join(map(repr, missing[:6]))}"
                              + (f" (and {len(missing) - 6} more)" if len(missing) > 6 else "")
                              + (f": {self.missing_why}" if getattr(self, "missing_why", "") else ""))
        self.G, self.c = model.coupling(self.tree_joints)
        self._Gv = self.G
        if self.floating:  # the root's six velocities pass through
            self._Gv = np.zeros((6 + self.G.shape[0], 6 + self.G.shape[1]))
            self._Gv[:6, :6] = np.eye(6)
            self._Gv[6:, 6:] = self.G
        coupled = [n for n in self.tree_joints if n not in model.coordinates and model.joints[n].mimic is not None]
        if coupled:
            self.settings.append(f"mimic joints {', '.join(coupled)} computed as own joints, coupled back by G")
        held = [n for n in self.tree_joints if n not in model.coordinates and model.joints[n].mimic is None]
        if held:
            self.settings.append(f"joints off the chain held at zero: {', '.join(held)}")

    # -- per state, engine tree, implemented by each adapter --------------------------
    @abstractmethod
    def _load(self) -> list[str]:
        """Build the engine's model; return its one-variable joints in its own order."""

    @abstractmethod
    def _set(self, x: np.ndarray, v: np.ndarray) -> None:
        """Set joint values and rates (tree order) and update what the queries read.

        Floating, ``x`` and ``v`` start with the root's 7 and 6 entries in cbkit's
        layout, which the adapter maps into its engine's; every tree vector below then
        starts with the root's 6 entries in cbkit's layout too."""

    @abstractmethod
    def _frame(self, link: str) -> np.ndarray:
        """4x4 frame of a link in the world, after :meth:`_set`."""

    @abstractmethod
    def _inverse_dynamics(self, a: np.ndarray) -> np.ndarray:
        """Tree tau for accelerations ``a`` at the state last set."""

    @abstractmethod
    def _mass_matrix(self) -> np.ndarray:
        """Tree M at the state last set."""

    @abstractmethod
    def _bias(self) -> np.ndarray:
        """Tree C v + g at the state last set."""

    @abstractmethod
    def _gravity(self) -> np.ndarray:
        """Tree g at the positions last set."""

    @abstractmethod
    def _jacobian(self, link: str) -> np.ndarray:
        """(6, n_tree) Jacobian of a link frame's origin, linear rows first, world."""

    @abstractmethod
    def _jacobian_dot_qd(self, link: str) -> np.ndarray:
        """(6,) d/dt(J) v of a link frame's origin at the state last set, world."""

    def _forward_dynamics(self, tau: np.ndarray) -> np.ndarray | None:
        """Tree accelerations under tree forces by the engine's own algorithm, or None."""
        return None

    @abstractmethod
    def version(self) -> str:
        """The engine's version string."""

    def _guard(self):
        """A context around every batched query (MuJoCo: its warnings collected instead
        of written to ``MUJOCO_LOG.TXT``)."""
        return contextlib.nullcontext()

    # -- public, batched, coordinates ------------------------------------------------
    def describe(self) -> EngineInfo:
        return EngineInfo(self.name, self.version(), tuple(self.settings))

    @property
    def nq(self) -> int:
        return self._nb_q + self.model.dof

    @property
    def nv(self) -> int:
        return self._nb_v + self.model.dof

    def _states(self, *arrays):
        """Flatten the batch; the first array is positions (``nq``), the others rates,
        accelerations or forces (``nv``)."""
        arrays = [np.asarray(a, float) for a in arrays]
        batch = arrays[0].shape[:-1]
        for k, a in enumerate(arrays):
            n = self.nq if k == 0 else self.nv
            if a.shape[-1:] != (n,):
                raise EngineError(f"{self.name}: expected (..., {n}) {'positions' if k == 0 else 'rates or forces'}, "
                                  f"got {a.shape}")
        out = [a.reshape(-1, self.nq if k == 0 else self.nv) for k, a in enumerate(arrays)]
        if self.floating:
            norms = np.linalg.norm(out[0][:, 3:7], axis=1)
            bad = np.flatnonzero(np.abs(norms - 1.0) > 1e-6)
            if len(bad):
                raise EngineError(f"{self.name}: {self.model.label}: state #{bad[0]}: the root quaternion q[3:7] has norm "
                                  f"{norms[bad[0]]:.6g}, not 1")
        return batch, out

    def _x(self, q):
        if self.floating:
            return np.concatenate([q[:3], q[3:7] / np.linalg.norm(q[3:7]), self.G @ q[7:] + self.c])
        return self.G @ q + self.c

    def _zero_v(self) -> np.ndarray:
        return np.zeros(self._Gv.shape[0])

    @_guarded
    def frames(self, q, links) -> np.ndarray:
        """Frames of ``links`` in the base link's frame (floating: in the world), shape
        (..., len(links), 4, 4)."""
        batch, (Q,) = self._states(q)
        out = np.empty((len(Q), len(links), 4, 4))
        zero = self._zero_v()
        fixed_base = self.model.base != self.model.root and not self.floating
        for s in range(len(Q)):
            self._set(self._x(Q[s]), zero)
            base_inv = np.linalg.inv(self._frame(self.model.base)) if fixed_base else None
            for k, link in enumerate(links):
                T = self._frame(link)
                out[s, k] = T if base_inv is None else base_inv @ T
        return out.reshape(batch + out.shape[1:])

    @_guarded
    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """Generalized forces tau, shape (..., nv) [N m or N; floating: the root's wrench
        first, force then moment in the root frame]."""
        batch, (Q, V, A) = self._states(q, qd, qdd)
        out = np.empty(V.shape)
        G = self._Gv
        for s in range(len(Q)):
            self._set(self._x(Q[s]), G @ V[s])
            out[s] = G.T @ self._inverse_dynamics(G @ A[s])
        return out.reshape(batch + (self.nv,))

    @_guarded
    def mass_matrix(self, q) -> np.ndarray:
        """M(q), shape (..., nv, nv)."""
        batch, (Q,) = self._states(q)
        out = np.empty((len(Q), self.nv, self.nv))
        zero, G = self._zero_v(), self._Gv
        for s in range(len(Q)):
            self._set(self._x(Q[s]), zero)
            out[s] = G.T @ self._mass_matrix() @ G
        return out.reshape(batch + out.shape[1:])

    @_guarded
    def gravity(self, q) -> np.ndarray:
        """g(q), shape (..., nv)."""
        batch, (Q,) = self._states(q)
        out = np.empty((len(Q), self.nv))
        zero, G = self._zero_v(), self._Gv
        for s in range(len(Q)):
            self._set(self._x(Q[s]), zero)
            out[s] = G.T @ self._gravity()
        return out.reshape(batch + (self.nv,))

    @_guarded
    def bias(self, q, qd) -> np.ndarray:
        """C(q, qd) qd + g(q), shape (..., nv)."""
        batch, (Q, V) = self._states(q, qd)
        out = np.empty(V.shape)
        G = self._Gv
        for s in range(len(Q)):
            self._set(self._x(Q[s]), G @ V[s])
            out[s] = G.T @ self._bias()
        return out.reshape(batch + (self.nv,))

    def _to_base(self) -> np.ndarray | None:
        """(6, 6) rotation of world components into the base link's, or None at the root
        (and floating, where quantities stay in the world)."""
        if self.model.base == self.model.root or self.floating:
            return None
        R = self._frame(self.model.base)[:3, :3].T
        out = np.zeros((6, 6))
        out[:3, :3] = out[3:, 3:] = R
        return out

    @_guarded
    def jacobian(self, q, link) -> np.ndarray:
        """Geometric Jacobian of ``link``'s origin, shape (..., 6, nv): rows 0-2 linear
        velocity [m/s per unit rate], rows 3-5 angular velocity, base-link frame
        (floating: world frame). A sequence of links: theirs stacked, (..., 6 k, nv),
        each state set once for all of them."""
        links = [link] if isinstance(link, str) else list(link)
        batch, (Q,) = self._states(q)
        out = np.empty((len(Q), len(links), 6, self.nv))
        zero, G = self._zero_v(), self._Gv
        for s in range(len(Q)):
            self._set(self._x(Q[s]), zero)
            R = self._to_base()
            for k, name in enumerate(links):
                J = self._jacobian(name) @ G
                out[s, k] = J if R is None else R @ J
        return out.reshape(batch + (6 * len(links), self.nv))

    @_guarded
    def jacobian_dot_qd(self, q, qd, link) -> np.ndarray:
        """d/dt(J) qd of ``link``'s origin, shape (..., 6): classical linear acceleration
        [m/s^2] and angular acceleration [rad/s^2] at qdd = 0, base-link frame
        (floating: world frame). A sequence of links: theirs stacked, (..., 6 k)."""
        links = [link] if isinstance(link, str) else list(link)
        batch, (Q, V) = self._states(q, qd)
        out = np.empty((len(Q), len(links), 6))
        G = self._Gv
        for s in range(len(Q)):
            self._set(self._x(Q[s]), G @ V[s])
            R = self._to_base()
            for k, name in enumerate(links):
                a = self._jacobian_dot_qd(name)
                out[s, k] = a if R is None else R @ a
        return out.reshape(batch + (6 * len(links),))

    @property
    def tree_is_coordinates(self) -> bool:
        """True when the engine's joints are the coordinates, reordered (no mimic joint,
        no joint off the chain): its own forward dynamics then applies."""
        return self.G.shape[0] == self.G.shape[1] and bool(np.all(self.c == 0)) and np.array_equal(
            np.sort(self.G, axis=None)[-self.G.shape[1]:], np.ones(self.G.shape[1])) and bool(
            np.all(np.abs(self.G).sum(0) == 1) and np.all(np.abs(self.G).sum(1) == 1))

    @_guarded
    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """Joint accelerations under generalized forces ``tau``, shape (..., dof): the
        engine's own forward dynamics where :attr:`tree_is_coordinates`, otherwise
        ``solve(M, tau - bias)`` with the engine's coupled M and bias (NaN where M is
        singular, which the diagnosis names as that engine's failure)."""
        batch, (Q, V, T) = self._states(q, qd, tau)
        out = np.empty(V.shape)
        own = self.tree_is_coordinates
        G = self._Gv
        for s in range(len(Q)):
            self._set(self._x(Q[s]), G @ V[s])
            a = self._forward_dynamics(G @ T[s]) if own else None
            if a is not None:
                out[s] = G.T @ a
            else:
                M = G.T @ self._mass_matrix() @ G
                try:
                    out[s] = np.linalg.solve(M, T[s] - G.T @ self._bias())
                except np.linalg.LinAlgError:  # a singular M (a massless leaf on a joint): no qdd, said by NaN
                    out[s] = np.nan
        return out.reshape(batch + (self.nv,))


def parse_engines(text: str | None) -> tuple[str, ...]:
    """``"pinocchio,mujoco"`` -> ``("pinocchio", "mujoco")``; None or ``"all"``: every
    *installed* engine (:func:`skipped_engines` names the others).

    Raises
    ------
    EngineError
        An unknown engine, or one named that is not installed (with how to install it).
    """
    if text is None or text.strip() == "all":
        return available_engines()
    names = tuple(n.strip().lower() for n in text.split(",") if n.strip())
    unknown = [n for n in names if n not in ENGINE_NAMES]
    if unknown or not names:
        raise EngineError(f"--engines: unknown engine {', '.join(unknown) or '(none)'}; choose from {', '.join(ENGINE_NAMES)}")
    missing = [n for n in names if n not in available_engines(names)]
    if missing:
        raise EngineError(f"--engines: {', '.join(missing)} not installed; {INSTALL_HINT} (or leave "
                          f"{', '.join(missing)} out of --engines)")
    return tuple(dict.fromkeys(names))


def skipped_engines(text: str | None) -> tuple[str, ...]:
    """The engines a default ``--engines`` (None or ``"all"``) skips because they are not
    installed (say so with :func:`missing_engine_hint`)."""
    if text is None or text.strip() == "all":
        return tuple(n for n in ENGINE_NAMES if n not in available_engines())
    return ()


def load_engine(name: str, model: UrdfModel, gravity: float, keep_joint_dynamics: bool = False,
                floating: bool = False, as_loaded: bool = False, precheck: bool = True) -> Engine:
    """One engine's model of ``model`` (see :class:`Engine`).

    An engine that can end the process on a file it does not accept (Drake's C++
    aborts; :data:`.isolated.PRECHECKED`) first loads it in a persistent worker process
    (:func:`.isolated.run_isolated`): a crash there is an :class:`EngineError` naming the
    signal and Drake's message, and the file costs that engine, not the run; when the
    worker survives, the engine loads here (``precheck=False`` skips the worker).

    Raises
    ------
    EngineError
        Unknown or missing engine, a file the engine refuses, or one it crashed on.
    """
    if name not in _MODULES:
        raise EngineError(f"unknown engine {name!r}; choose from {', '.join(ENGINE_NAMES)}")
    try:
        module = importlib.import_module(f"{__name__}.{_MODULES[name]}")
    except ImportError as exc:
        raise EngineError(f"{name}: not installed ({exc}); {INSTALL_HINT}") from None
    if precheck:
        from .isolated import PRECHECKED, WorkerUnavailable, run_isolated

        if name in PRECHECKED:
            try:
                run_isolated(_precheck, name, model, gravity, keep_joint_dynamics, floating, as_loaded,
                             what=f"{name}: {model.label}")
            except WorkerUnavailable:
                pass  # no worker here (a daemonic process may not start one): load in this process only
    return module.ENGINE(model, gravity, keep_joint_dynamics, floating, as_loaded)


def _precheck(name: str, model: UrdfModel, gravity: float, keep: bool, floating: bool, as_loaded: bool) -> None:
    """The worker's side of :func:`load_engine`'s pre-check: load, and drop the engine."""
    load_engine(name, model, gravity, keep, floating, as_loaded, precheck=False)


def load_engines(names, model: UrdfModel, gravity: float, keep_joint_dynamics: bool = False,
                 floating: bool = False) -> dict[str, Engine]:
    """Every named engine's model of ``model``, by name."""
    return {n: load_engine(n, model, gravity, keep_joint_dynamics, floating) for n in names}
