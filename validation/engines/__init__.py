"""Reference engines behind one protocol: Pinocchio, MuJoCo and Drake.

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
root welded to the world. Mimic joints are computed on the unfolded tree and coupled
back with ``G`` (:meth:`UrdfModel.coupling`), on every engine alike.
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from cbkit.errors import EngineError

from .urdf_model import UrdfModel, read_urdf

__all__ = ["ENGINE_NAMES", "engine_versions", "Engine", "EngineInfo", "load_engine", "load_engines", "parse_engines", "read_urdf", "UrdfModel"]

#: the engines cbkit knows, in the order the report shows them
ENGINE_NAMES = ("pinocchio", "mujoco", "drake")

_MODULES = {"pinocchio": "pinocchio_engine", "mujoco": "mujoco_engine", "drake": "drake_engine"}
_DISTRIBUTIONS = {"pinocchio": "pin", "mujoco": "mujoco", "drake": "drake"}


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
    """

    name = ""

    def __init__(self, model: UrdfModel, gravity: float, keep_joint_dynamics: bool = False):
        self.model = model
        self.gravity_magnitude = float(gravity)
        self.keep = bool(keep_joint_dynamics)
        self.settings: list[str] = [f"gravity {self.gravity_magnitude:g} m/s^2 along -Z of the root link"]
        try:
            self.tree_joints = tuple(self._load())
        except EngineError:
            raise
        except Exception as exc:  # each engine raises its own types on a file it refuses
            raise EngineError(f"{self.name}: cannot load {model.label}: {' '.join(str(exc).split())}") from None
        self.G, self.c = model.coupling(self.tree_joints)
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
        """Set joint values and rates (tree order) and update what the queries read."""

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

    # -- public, batched, coordinates ------------------------------------------------
    def describe(self) -> EngineInfo:
        return EngineInfo(self.name, self.version(), tuple(self.settings))

    def _states(self, *arrays):
        arrays = [np.asarray(a, float) for a in arrays]
        batch = arrays[0].shape[:-1]
        for a in arrays:
            if a.shape[-1:] != (self.model.dof,):
                raise EngineError(f"{self.name}: expected (..., {self.model.dof}) joint arrays, got {a.shape}")
        return batch, [a.reshape(-1, self.model.dof) for a in arrays]

    def _x(self, q):
        return self.G @ q + self.c

    def frames(self, q, links) -> np.ndarray:
        """Frames of ``links`` in the base link's frame, shape (..., len(links), 4, 4)."""
        batch, (Q,) = self._states(q)
        out = np.empty((len(Q), len(links), 4, 4))
        zero = np.zeros(len(self.tree_joints))
        for s in range(len(Q)):
            self._set(self._x(Q[s]), zero)
            base_inv = np.linalg.inv(self._frame(self.model.base)) if self.model.base != self.model.root else None
            for k, link in enumerate(links):
                T = self._frame(link)
                out[s, k] = T if base_inv is None else base_inv @ T
        return out.reshape(batch + out.shape[1:])

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """Generalized forces tau, shape (..., dof) [N m or N]."""
        batch, (Q, V, A) = self._states(q, qd, qdd)
        out = np.empty(Q.shape)
        for s in range(len(Q)):
            self._set(self._x(Q[s]), self.G @ V[s])
            out[s] = self.G.T @ self._inverse_dynamics(self.G @ A[s])
        return out.reshape(batch + (self.model.dof,))

    def mass_matrix(self, q) -> np.ndarray:
        """M(q), shape (..., dof, dof)."""
        batch, (Q,) = self._states(q)
        out = np.empty((len(Q), self.model.dof, self.model.dof))
        zero = np.zeros(len(self.tree_joints))
        for s in range(len(Q)):
            self._set(self._x(Q[s]), zero)
            out[s] = self.G.T @ self._mass_matrix() @ self.G
        return out.reshape(batch + out.shape[1:])

    def gravity(self, q) -> np.ndarray:
        """g(q), shape (..., dof)."""
        batch, (Q,) = self._states(q)
        out = np.empty(Q.shape)
        zero = np.zeros(len(self.tree_joints))
        for s in range(len(Q)):
            self._set(self._x(Q[s]), zero)
            out[s] = self.G.T @ self._gravity()
        return out.reshape(batch + (self.model.dof,))

    def bias(self, q, qd) -> np.ndarray:
        """C(q, qd) qd + g(q), shape (..., dof)."""
        batch, (Q, V) = self._states(q, qd)
        out = np.empty(Q.shape)
        for s in range(len(Q)):
            self._set(self._x(Q[s]), self.G @ V[s])
            out[s] = self.G.T @ self._bias()
        return out.reshape(batch + (self.model.dof,))

    def _to_base(self) -> np.ndarray | None:
        """(6, 6) rotation of world components into the base link's, or None at the root."""
        if self.model.base == self.model.root:
            return None
        R = self._frame(self.model.base)[:3, :3].T
        out = np.zeros((6, 6))
        out[:3, :3] = out[3:, 3:] = R
        return out

    def jacobian(self, q, link: str) -> np.ndarray:
        """Geometric Jacobian of ``link``'s origin, shape (..., 6, dof): rows 0-2 linear
        velocity [m/s per unit rate], rows 3-5 angular velocity, base-link frame."""
        batch, (Q,) = self._states(q)
        out = np.empty((len(Q), 6, self.model.dof))
        zero = np.zeros(len(self.tree_joints))
        for s in range(len(Q)):
            self._set(self._x(Q[s]), zero)
            J = self._jacobian(link) @ self.G
            R = self._to_base()
            out[s] = J if R is None else R @ J
        return out.reshape(batch + out.shape[1:])

    def jacobian_dot_qd(self, q, qd, link: str) -> np.ndarray:
        """d/dt(J) qd of ``link``'s origin, shape (..., 6): classical linear acceleration
        [m/s^2] and angular acceleration [rad/s^2] at qdd = 0, base-link frame."""
        batch, (Q, V) = self._states(q, qd)
        out = np.empty((len(Q), 6))
        for s in range(len(Q)):
            self._set(self._x(Q[s]), self.G @ V[s])
            a = self._jacobian_dot_qd(link)
            R = self._to_base()
            out[s] = a if R is None else R @ a
        return out.reshape(batch + (6,))

    @property
    def tree_is_coordinates(self) -> bool:
        """True when the engine's joints are the coordinates, reordered (no mimic joint,
        no joint off the chain): its own forward dynamics then applies."""
        return self.G.shape[0] == self.G.shape[1] and bool(np.all(self.c == 0)) and np.array_equal(
            np.sort(self.G, axis=None)[-self.G.shape[1]:], np.ones(self.G.shape[1])) and bool(
            np.all(np.abs(self.G).sum(0) == 1) and np.all(np.abs(self.G).sum(1) == 1))

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """Joint accelerations under generalized forces ``tau``, shape (..., dof): the
        engine's own forward dynamics where :attr:`tree_is_coordinates`, otherwise
        ``solve(M, tau - bias)`` with the engine's coupled M and bias."""
        batch, (Q, V, T) = self._states(q, qd, tau)
        out = np.empty(Q.shape)
        own = self.tree_is_coordinates
        for s in range(len(Q)):
            self._set(self._x(Q[s]), self.G @ V[s])
            a = self._forward_dynamics(self.G @ T[s]) if own else None
            if a is not None:
                out[s] = self.G.T @ a
            else:
                M = self.G.T @ self._mass_matrix() @ self.G
                out[s] = np.linalg.solve(M, T[s] - self.G.T @ self._bias())
        return out.reshape(batch + (self.model.dof,))


def parse_engines(text: str | None) -> tuple[str, ...]:
    """``"pinocchio,mujoco"`` -> ``("pinocchio", "mujoco")``; None or ``"all"``: every engine."""
    if text is None or text.strip() == "all":
        return ENGINE_NAMES
    names = tuple(n.strip().lower() for n in text.split(",") if n.strip())
    unknown = [n for n in names if n not in ENGINE_NAMES]
    if unknown or not names:
        raise EngineError(f"--engines: unknown engine {', '.join(unknown) or '(none)'}; choose from {', '.join(ENGINE_NAMES)}")
    return tuple(dict.fromkeys(names))


def load_engine(name: str, model: UrdfModel, gravity: float, keep_joint_dynamics: bool = False) -> Engine:
    """One engine's model of ``model`` (see :class:`Engine`)."""
    if name not in _MODULES:
        raise EngineError(f"unknown engine {name!r}; choose from {', '.join(ENGINE_NAMES)}")
    try:
        module = importlib.import_module(f"{__name__}.{_MODULES[name]}")
    except ImportError as exc:
        raise EngineError(f"{name}: not installed ({exc})") from None
    return module.ENGINE(model, gravity, keep_joint_dynamics)


def load_engines(names, model: UrdfModel, gravity: float, keep_joint_dynamics: bool = False) -> dict[str, Engine]:
    """Every named engine's model of ``model``, by name."""
    return {n: load_engine(n, model, gravity, keep_joint_dynamics) for n in names}
