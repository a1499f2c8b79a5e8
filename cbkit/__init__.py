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
dynamics; spaces, sweeps and simulation; converters; errors. The validation, above all
of these in the layers, is imported from its own package (``cbkit.validation.compare``,
``cbkit.validation.run``, ``cbkit.validation.regression``): this module names nothing of it.
Everything else (the notation's factor matrices, the packed chain, the kernels, the
oracles of the tests) stays in its module: ``cbkit.notation``, ``cbkit.chain``,
``cbkit.kinematics.derivative_sums`` and so on.
"""

from __future__ import annotations

import sys
import types

#: typing's constant, without importing typing (the ``cbkit`` command's first milliseconds
#: import this file: see cbkit.__main__); a type checker reads the block below as true
TYPE_CHECKING = False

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
        "rnea_derivatives": "derivatives", "forward_dynamics_derivatives": "derivatives",
        "joint_torque_regressor": "regressor",
    },
    "spaces, sweeps and simulation": {
        "kinematic_spaces": "spaces", "KinematicSpaces": "spaces", "dynamic_sweep": "sweep", "Sweep": "sweep",
        "sample_workspace": "workspace", "WorkspaceSample": "workspace", "simulate": "simulate",
        "Simulation": "simulate",
    },
    "closed chains": {
        "Loop": "model", "assemble": "loops", "closure_residual": "loops", "closure_jacobian": "loops",
        "degrees_of_freedom": "loops", "constrained_forward_dynamics": "loops", "AssemblyError": "loops",
    },
    "converters": {
        "to_urdf": "converters.urdf", "write_urdf": "converters.urdf", "from_urdf": "converters.urdf_reader",
        "from_dh": "converters.dh", "from_mjcf": "converters.mjcf", "to_mjcf": "converters.mjcf",
        "write_mjcf": "converters.mjcf", "from_sdf": "converters.sdf",
    },
    "errors": {
        "CBKitError": "errors", "InputError": "errors", "ModelError": "errors", "RobotFileError": "errors",
        "RobotNotFoundError": "errors", "DHTableError": "errors", "EngineError": "errors",
        "URDFExportError": "errors", "URDFImportError": "errors",
    },
}
if TYPE_CHECKING:  # what a type checker sees of the lazy names: the same names from the same modules
    # (tests/test_api.py holds this block equal to _TIERS)
    from typing import Any

    __version__: str
    # models and robot files
    from .model import Robot, Joint, Link, JointType, Frame, Mimic, inertia_tensor, inertia_products
    from .loading import load_robot
    from .robotfile import bundled_robots, robot_from_toml, robot_to_toml, write_robot
    from .randomize import random_robot
    from .notation import shape_matrix
    # kinematics
    from .kinematics import forward_kinematics, Kinematics, jacobian, jacobian_dot_qd, frame_pose
    from .ik import inverse_kinematics, IKResult
    # dynamics
    from .dynamics import inverse_dynamics, rnea, Dynamics, assemble_matrix_system
    from .rigid_body import (
        mass_matrix, bias_forces, gravity_torques, forward_dynamics, kinetic_energy, potential_energy,
    )
    from .whole_body import center_of_mass, com_jacobian, centroidal_momentum, centroidal_momentum_matrix
    from .derivatives import rnea_derivatives, forward_dynamics_derivatives
    from .regressor import joint_torque_regressor
    # spaces, sweeps and simulation
    from .spaces import kinematic_spaces, KinematicSpaces
    from .sweep import dynamic_sweep, Sweep
    from .workspace import sample_workspace, WorkspaceSample
    from .simulate import simulate, Simulation
    # closed chains
    from .model import Loop
    from .loops import (
        assemble, closure_residual, closure_jacobian, degrees_of_freedom, constrained_forward_dynamics, AssemblyError,
    )
    # converters
    from .converters.urdf import to_urdf, write_urdf
    from .converters.urdf_reader import from_urdf
    from .converters.dh import from_dh
    from .converters.mjcf import from_mjcf, to_mjcf, write_mjcf
    from .converters.sdf import from_sdf
    # errors
    from .errors import (
        CBKitError, InputError, ModelError, RobotFileError, RobotNotFoundError, DHTableError, EngineError,
        URDFExportError, URDFImportError,
    )

_PUBLIC = {name: module for tier in _TIERS.values() for name, module in tier.items()}
#: names this module once had lazily, above it in the layers: where they are (a string, never imported here)
_VALIDATION = {"compare_urdf": "validation.compare", "validate_robot": "validation.run",
               "check_baseline_file": "validation.regression"}


def __getattr__(name: str) -> Any:
    if name == "__version__":
        from .version import cbkit_version

        value = cbkit_version()
    else:
        module = _PUBLIC.get(name)
        if module is None:
            where = _VALIDATION.get(name)
            hint = f" (the validation's entry points live in their package: cbkit.{where}.{name})" if where else ""
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}{hint}")
        import importlib

        value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


class _Facade(types.ModuleType):
    """The package's module type: importing a submodule whose name is also a public
    function's (``cbkit.simulate``, the module, beside ``cbkit.simulate()``) does not
    replace the function by the module (the import system sets the package attribute
    after the submodule loads); the submodule stays in ``sys.modules``."""

    def __setattr__(self, name: str, value: Any) -> None:
        if isinstance(value, types.ModuleType) and _PUBLIC.get(name) == name:
            return  # the public function of that name is loaded (or kept) by __getattr__
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Facade


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC) | {"__version__"})


__all__ = [*_PUBLIC, "__version__"]
