"""The engines beside cbkit at one state: the app's live cross-check.

:class:`LiveCheck` loads the installed engines once per robot (on the URDF cbkit exports)
and answers :meth:`LiveCheck.check` with a :class:`CrossCheck`: tau and M of each engine
beside cbkit's, the validation suite's metric and tolerances, and, where they disagree,
the findings of ``cbkit compare``'s diagnosis. The application (:mod:`cbkit.app`) only
shows what this returns: it has no numerics of its own.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cbkit.dynamics import inverse_dynamics
from cbkit.errors import CBKitError
from cbkit.model import Robot
from cbkit.rigid_body import mass_matrix

from .tolerances import tolerance, within

__all__ = ["CrossCheck", "LiveCheck"]


@dataclass(frozen=True, eq=False)
class CrossCheck:
    """Engines against cbkit at one state.

    Attributes
    ----------
    tau : dict of str to ndarray, shape (dof,)
        ``cbkit`` (exact formulation) and each engine that loaded, C-B order [N, N m].
    mass_matrix : dict of str to ndarray, shape (dof, dof)
    errors : dict of str to dict of str to float
        Per engine: the validation metric's error of tau and M against cbkit.
    refused : dict of str to str
        Engines that could not load the exported URDF, and why.
    causes : tuple of str
        The diagnosis' findings that explain a disagreement (empty when they agree).
    tolerance : dict of str to float
        The tolerance of each quantity in ``errors``.
    """

    tau: dict
    mass_matrix: dict
    errors: dict
    refused: dict
    causes: tuple = ()
    tolerance: dict = field(default_factory=dict)

    @property
    def agree(self) -> bool:
        """Every engine's every error within its tolerance (the one rule: finite and <=, a
        NaN never agrees), and at least one engine compared."""
        return bool(self.errors) and all(within(e[k], self.tolerance[k]) for e in self.errors.values() for k in e)

    @property
    def badge(self) -> str:
        """One line for the user: agree (engines, largest error), disagree (causes), or
        why no engine compared."""
        if not self.errors:
            return "no engine could load the robot: " + "; ".join(f"{k}: {v}" for k, v in self.refused.items())
        if self.agree:
            worst = max(v for e in self.errors.values() for v in e.values())
            return f"agree ({', '.join(self.errors)}; largest error {worst:.1e})"
        return "disagree: " + ("; ".join(self.causes) if self.causes else "no known cause (please report it)")


class LiveCheck:
    """The engines loaded once per robot, checked against cbkit state by state.

    Parameters
    ----------
    engines : iterable of str, optional
        Engine names (default: every engine cbkit knows; one that cannot load is in
        :attr:`CrossCheck.refused` with its reason).
    """

    def __init__(self, engines=None):
        self.engines = None if engines is None else tuple(engines)
        self._loaded: tuple | None = None

    def _load(self, robot: Robot) -> tuple:
        if self._loaded is not None and self._loaded[0] == robot:
            return self._loaded
        from cbkit.converters.urdf import frame_link_name, to_urdf

        from .engines import ENGINE_NAMES, load_engine, read_urdf

        if robot.is_chain:
            model = read_urdf(to_urdf(robot), tip_link=frame_link_name(robot.n + 1))
        else:  # a tree: whole, its joints by name
            model = read_urdf(to_urdf(robot), whole=True)
        loaded, refused = {}, {}
        for name in self.engines or ENGINE_NAMES:
            try:
                loaded[name] = load_engine(name, model, robot.gravity)
            except CBKitError as exc:
                refused[name] = exc.one_line()
        index = np.array([list(model.coordinates).index(v) for v in robot.variable_names])
        self._loaded = (robot, model, loaded, refused, index)
        return self._loaded

    def check(self, robot: Robot, q, qd, qdd) -> CrossCheck:
        """cbkit's tau and M at one state beside each engine's.

        Parameters
        ----------
        robot : Robot
            A fixed base (a floating one is refused in :attr:`CrossCheck.refused`).
        q, qd, qdd : array_like, shape (dof,)
            The state, C-B order [rad, m; /s; /s^2].

        Returns
        -------
        CrossCheck
        """
        from .compare import diagnose
        from .suite import robot_floors, scaled_error

        if robot.floating:
            return CrossCheck({}, {}, {}, {"every engine": "the live check is of fixed bases; `cbkit compare "
                                                           "--floating FILE.urdf` compares a floating robot"})
        _, model, loaded, refused, index = self._load(robot)
        q, qd, qdd = (np.asarray(x, dtype=float)[None] for x in (q, qd, qdd))
        tau = {"cbkit": inverse_dynamics(robot, q, qd, qdd).tau[0]}
        M = {"cbkit": mass_matrix(robot, q)[0]}

        def engine_order(x):
            out = np.empty_like(x)
            out[..., index] = x
            return out

        floors = robot_floors(robot)
        errors = {}
        for name, engine in loaded.items():
            tau[name] = engine.inverse_dynamics(engine_order(q), engine_order(qd), engine_order(qdd))[0][index]
            M[name] = engine.mass_matrix(engine_order(q))[0][np.ix_(index, index)]
            errors[name] = {
                "tau": float(scaled_error(tau[name][None], tau["cbkit"][None], floors["tau"])[1][0]),
                "mass_matrix": float(scaled_error(M[name][None], M["cbkit"][None], floors["mass_matrix"])[1][0]),
            }
        tol = {"tau": tolerance("tau"), "mass_matrix": tolerance("mass_matrix")}
        causes: tuple = ()
        if any(not within(e[k], tol[k]) for e in errors.values() for k in e):
            findings = diagnose(model, engine_order(q))
            bad = {(n, k) for n, e in errors.items() for k, v in e.items() if not within(v, tol[k])}
            label = {"tau": "tau", "mass_matrix": "M"}
            causes = tuple(f"{f.element} at {f.where}: {f.detail}" for f in findings
                           if any(f.explains("cbkit", n, label[k]) for n, k in bad))
        return CrossCheck(tau, M, errors, refused, causes, tol)
