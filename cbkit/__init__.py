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

#: where each public name lives; imported on first use (PEP 562), so that `import cbkit`
#: and the `cbkit` command start without loading numpy and the kernels first
_PUBLIC = {
    "CBKitError": "errors",
    "DHTableError": "errors",
    "EngineError": "errors",
    "InputError": "errors",
    "ModelError": "errors",
    "RobotFileError": "errors",
    "RobotNotFoundError": "errors",
    "URDFExportError": "errors",
    "URDFImportError": "errors",
    "Dynamics": "dynamics",
    "assemble_matrix_system": "dynamics",
    "inverse_dynamics": "dynamics",
    "IKResult": "ik",
    "inverse_kinematics": "ik",
    "Kinematics": "kinematics",
    "com_in_body": "notation",
    "derivative_sums": "kinematics",
    "forward_kinematics": "kinematics",
    "jacobian": "kinematics",
    "jacobian_dot_qd": "kinematics",
    "Joint": "model",
    "JointType": "model",
    "Link": "model",
    "Robot": "model",
    "inertia_tensor": "model",
    "body_matrices": "notation",
    "joint_matrix": "notation",
    "shape_matrix": "notation",
    "variable_matrices": "notation",
    "random_robot": "randomize",
    "bias_forces": "rigid_body",
    "forward_dynamics": "rigid_body",
    "gravity_torques": "rigid_body",
    "kinetic_energy": "rigid_body",
    "mass_matrix": "rigid_body",
    "potential_energy": "rigid_body",
    "Simulation": "simulate",
    "simulate": "simulate",
    "bundled_robots": "robotfile",
    "load_robot": "robotfile",
    "robot_from_toml": "robotfile",
    "robot_to_toml": "robotfile",
    "write_robot": "robotfile",
    "KinematicSpaces": "spaces",
    "kinematic_spaces": "spaces",
    "Sweep": "sweep",
    "dynamic_sweep": "sweep",
    "WorkspaceSample": "workspace",
    "end_effector_positions": "workspace",
    "sample_workspace": "workspace",
}


def __getattr__(name: str):
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_PUBLIC))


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
