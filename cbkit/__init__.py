"""cbkit: kinematics and dynamics of robots in C-B notation (Donoso 1992).

Quick start::

    import cbkit
    robot = cbkit.load_robot("cincinnati_t3")
    k = cbkit.forward_kinematics(robot, robot.home, qd=[1.0] * robot.dof)
    k.positions[-1]          # end-effector point, base frame [m]
    d = cbkit.inverse_dynamics(robot, robot.home, [1.0] * robot.dof, [1.0] * robot.dof)
    d.tau, d.forces, d.moments

Units are SI everywhere in the API; robot files use degrees (see ``robotfile``).

The names here are the public API, in tiers: models and robot files; kinematics;
dynamics; spaces, sweeps and simulation; converters; validation entry points; errors.
Everything else (the notation's factor matrices, the packed chain, the kernels, the
oracles of the tests) stays in its module: ``cbkit.notation``, ``cbkit.chain``,
``cbkit.kinematics.derivative_sums`` and so on. This module is the top of the package:
it may name the converters and the validation, which nothing below it imports.
"""

from __future__ import annotations

#: where each public name lives, tier by tier; imported on first use (PEP 562), so that
#: `import cbkit` and the `cbkit` command start without loading numpy and the kernels
_TIERS = {
    "models and robot files": {
        "Robot": "model", "Joint": "model", "Link": "model", "JointType": "model", "Frame": "model", "Mimic": "model",
        "load_robot": "loading", "bundled_robots": "robotfile", "robot_from_toml": "robotfile",
        "robot_to_toml": "robotfile", "write_robot": "robotfile", "random_robot": "randomize",
        "shape_matrix": "notation", "inertia_tensor": "model", "inertia_products": "model",
    },
    "kinematics": {
        "forward_kinematics": "kinematics", "Kinematics": "kinematics", "jacobian": "kinematics",
        "jacobian_dot_qd": "kinematics", "frame_pose": "kinematics", "inverse_kinematics": "ik", "IKResult": "ik",
    },
    "dynamics": {
        "inverse_dynamics": "dynamics", "rnea": "dynamics", "Dynamics": "dynamics",
        "assemble_matrix_system": "dynamics", "mass_matrix": "rigid_body", "bias_forces": "rigid_body",
        "gravity_torques": "rigid_body", "forward_dynamics": "rigid_body", "kinetic_energy": "rigid_body",
        "potential_energy": "rigid_body", "center_of_mass": "whole_body", "com_jacobian": "whole_body",
        "centroidal_momentum": "whole_body", "centroidal_momentum_matrix": "whole_body",
    },
    "spaces, sweeps and simulation": {
        "kinematic_spaces": "spaces", "KinematicSpaces": "spaces", "dynamic_sweep": "sweep", "Sweep": "sweep",
        "sample_workspace": "workspace", "WorkspaceSample": "workspace", "simulate": "simulate",
        "Simulation": "simulate",
    },
    "converters": {
        "to_urdf": "converters.urdf", "write_urdf": "converters.urdf", "from_urdf": "converters.urdf_reader",
        "from_dh": "converters.dh",
    },
    "validation": {
        "compare_urdf": "validation.compare", "validate_robot": "validation.run",
        "check_baseline_file": "validation.regression",
    },
    "errors": {
        "CBKitError": "errors", "InputError": "errors", "ModelError": "errors", "RobotFileError": "errors",
        "RobotNotFoundError": "errors", "DHTableError": "errors", "EngineError": "errors",
        "URDFExportError": "errors", "URDFImportError": "errors",
    },
}
_PUBLIC = {name: module for tier in _TIERS.values() for name, module in tier.items()}


def __getattr__(name: str):
    if name == "__version__":
        from .version import cbkit_version

        value = cbkit_version()
    else:
        module = _PUBLIC.get(name)
        if module is None:
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
        import importlib

        value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_PUBLIC) | {"__version__"})


__all__ = [*_PUBLIC, "__version__"]
