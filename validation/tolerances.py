"""Tolerances of the validation suite, one place, per quantity.

Each check compares an array of cbkit's with a reference array state by state. The
error of a state is ``max |cbkit - reference| / max(floor, max |reference|)``: relative to
the quantity's magnitude in that state, and to the quantity's characteristic magnitude for
the robot (the floor, :func:`cbkit.validation.suite.metric_floors`) where the magnitude is
smaller. A state with a non-finite value on either side (NaN, an infinity) has an
infinite error (:func:`cbkit.validation.suite.scaled_error`, the one place it is
computed), so it fails every tolerance. A check passes when the largest error over its
states is at most the tolerance below: :func:`within`, the one place a verdict compares an
error with its tolerance (finite and ``<=``; an infinite tolerance, as forward dynamics
gets at a singular mass matrix, does not let an infinite error through).
"""

from __future__ import annotations

from types import MappingProxyType

__all__ = ["TOLERANCES", "tolerance", "within", "forward_dynamics_tolerance", "ABSURD", "CONDITIONING_SLACK"]

#: machine epsilon of float64
EPS = 2.220446049250313e-16

#: forward dynamics solves M qdd = tau - b: two parties whose M and b agree to rounding
#: still differ in qdd by up to cond(M) * eps * (rounding of an n-term recursion, which
#: grows like n), times this slack (the bound is a bound, rounding errors add up)
CONDITIONING_SLACK = 10.0

#: an engine's output beyond this many times the model's own scale of the quantity (its
#: floor, cbkit.validation.suite.metric_floors) is not physics but the engine failing:
#: an arm's tau reaches a few hundred times its floor at the seeded rates, never 1e8
ABSURD = 1e8

TOLERANCES = MappingProxyType(
    {
        # 4x4 products of O(n) factors: rounding grows like n * eps * |lengths|
        "frames": (1e-10, "homogeneous frames: a few dozen rounding errors of 4x4 products"),
        "velocities": (1e-10, "origin velocities: first derivative, one more product per factor"),
        "accelerations": (1e-10, "classical accelerations: second derivative, products of rates"),
        "tau": (1e-9, "generalized forces: sums over up to n links of inertial loads"),
        "forces": (1e-9, "joint forces: accumulated from the end effector to the base"),
        "moments": (1e-9, "joint moments: accumulated with lever arms up to the robot's reach"),
        "mass_matrix": (1e-9, "mass matrix: sums over the links below each joint pair, like tau"),
        "gravity": (1e-9, "gravity torques: weights times lever arms up to the robot's reach"),
        "bias": (1e-9, "Coriolis, centrifugal and gravity terms: products of rates and lever arms"),
        "jacobian": (1e-10, "Jacobian columns and d/dt(J) qd: unit axes times lever arms, like the frames"),
        "forward_dynamics": (1e-9, "qdd = M^-1 (tau - b): rounding times cond(M), up to 3e4 on the thesis robots"),
        "matrix_vs_recursive": (1e-11, "same equations, LU solve vs backward substitution"),
        "derivative_sums": (1e-12, "same products as the recursion, summed in another order"),
        "baseline": (1e-9, "stored results of an earlier run; allows a change of numpy/BLAS"),
        "layout_maps": (1e-12, "one state mapped into two engines' floating-base layouts: the maps are exact "
                               "(rotations and a cross product), so only rounding of the engines' own recursions "
                               "differs; measured 2e-16 to 6e-14 on solo12, ANYmal C, Talos and the Panda"),
        # closed chains (validation/loops_check.py, docs/closed-chains.md)
        "closure_rigid": (1e-9, "constrained qdd and constraint forces against Pinocchio's rigid constraintDynamics: "
                                "the same KKT system solved two ways (Schur complement and SVD, proximal Cholesky); "
                                "the Delta's 2e-10 is its export's 1e-12 kg S-joint links"),
        "closure_soft": (1.0, "error over the engine's stated softness (at most 1: within it): MuJoCo's equality rows "
                              "regularised by (1-d)/d A_ii at solimp d = 0.9999, Drake SAP's by beta^2/(4 pi^2) W_ii "
                              "with beta = 0.1, Drake's own constant (kBeta, sap_ball_constraint.cc); both carried to "
                              "qdd and J_c^T f through the rigid solution"),
    }
)


def tolerance(quantity: str) -> float:
    """The tolerance of a quantity (see :data:`TOLERANCES`)."""
    return TOLERANCES[quantity][0]


def within(error, tol):
    """Whether ``error`` is within ``tol``: finite and at most ``tol`` (elementwise for
    arrays, a bool for scalars). The one comparison of an error with its tolerance that
    every verdict makes (``compare``, ``validate``'s checks, ``check``, the zoo, the
    app, the pytest plugin): an error exactly at the tolerance passes, and a NaN or an
    infinity never does, whatever the tolerance (an infinite one included)."""
    import numpy as np

    error = np.asarray(error, dtype=float)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(error) & (error <= np.asarray(tol, dtype=float))
    return bool(ok) if ok.ndim == 0 else ok


def forward_dynamics_tolerance(cond, n: int):
    """The tolerance of forward dynamics at states of mass-matrix condition numbers
    ``cond`` (array, 2-norm) for ``n`` velocities: ``max(tolerance("forward_dynamics"),
    CONDITIONING_SLACK * n * cond * eps)``. An ill-conditioned arm whose tau and M agree
    to rounding may differ by that much in qdd, and that is not a disagreement: the
    error its conditioning allows. Well-conditioned robots keep the fixed 1e-9."""
    import numpy as np

    return np.maximum(tolerance("forward_dynamics"), CONDITIONING_SLACK * max(int(n), 1) * np.asarray(cond, float) * EPS)
