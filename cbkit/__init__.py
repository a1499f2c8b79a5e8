"""cbkit: kinematics and dynamics of robots in C-B notation (Donoso 1992).

Quick start::

    import cbkit
    robot = cbkit.load_robot("cincinnati_t3")
    k = cbkit.forward_kinematics(robot, robot.home, qd=[1.0] * robot.dof)
    k.positions[-1]          # end-effector point, base frame [m]
    d = cbkit.inverse_dynamics(robot, robot.home, [1.0] * robot.dof, [1.0] * robot.dof)
    d.tau, d.forces, d.moments

Units are SI everywhere in the API; robot files use degrees (see ``robotfile``).
"""

from __future__ import annotations

from .errors import (
    CBKitError,
    DHTableError,
    EngineError,
    InputError,
    ModelError,
    RobotFileError,
    RobotNotFoundError,
    URDFExportError,
    URDFImportError,
)
from .dynamics import Dynamics, assemble_matrix_system, inverse_dynamics
from .ik import IKResult, inverse_kinematics
from .kinematics import Kinematics, com_in_body, derivative_sums, forward_kinematics, jacobian, jacobian_dot_qd
from .model import Joint, JointType, Link, Robot, inertia_tensor
from .notation import body_matrices, joint_matrix, shape_matrix, variable_matrices
from .randomize import random_robot
from .rigid_body import bias_forces, forward_dynamics, gravity_torques, kinetic_energy, mass_matrix, potential_energy
from .simulate import Simulation, simulate
from .robotfile import bundled_robots, load_robot, robot_from_toml, robot_to_toml, write_robot
from .spaces import KinematicSpaces, kinematic_spaces
from .sweep import Sweep, dynamic_sweep
from .workspace import WorkspaceSample, end_effector_positions, sample_workspace

__version__ = "0.1.0"

__all__ = [
    "CBKitError",
    "Dynamics",
    "KinematicSpaces",
    "Sweep",
    "WorkspaceSample",
    "assemble_matrix_system",
    "IKResult",
    "Simulation",
    "inverse_kinematics",
    "jacobian",
    "jacobian_dot_qd",
    "kinetic_energy",
    "potential_energy",
    "simulate",
    "bias_forces",
    "forward_dynamics",
    "gravity_torques",
    "mass_matrix",
    "dynamic_sweep",
    "end_effector_positions",
    "inverse_dynamics",
    "kinematic_spaces",
    "sample_workspace",
    "DHTableError",
    "EngineError",
    "InputError",
    "Joint",
    "JointType",
    "Kinematics",
    "Link",
    "ModelError",
    "Robot",
    "RobotFileError",
    "RobotNotFoundError",
    "URDFExportError",
    "URDFImportError",
    "body_matrices",
    "bundled_robots",
    "com_in_body",
    "derivative_sums",
    "forward_kinematics",
    "inertia_tensor",
    "joint_matrix",
    "load_robot",
    "random_robot",
    "robot_from_toml",
    "robot_to_toml",
    "shape_matrix",
    "variable_matrices",
    "write_robot",
    "__version__",
]
