"""The one place that reads the model and the basis for the package: the derivation as a
:class:`~gradflow_codegen.runtime.spec.ControllerSpec` (written as ``spec.json``; the
templates, the package's constants and its runtime read that)."""

from __future__ import annotations

from ..derivation.derive import Derivation
from ..runtime.constants import c_table
from ..runtime.spec import ControllerSpec
from ..version import __version__
from .files import library_name
from .functions import PYTHON_FUNCTIONS


def controller_spec(derivation: Derivation, key: str) -> ControllerSpec:
    """The package's spec for the build ``key``."""
    model, basis = derivation.model, derivation.basis
    robot, obstacles = model.robot, model.objective.obstacles
    limits, rate_limits = robot.bounds
    plant, objective, design, nominal = (model.plant, model.objective, model.controller,
                                         model.simulation)
    return ControllerSpec(
        name=model.name, version=__version__, model_hash=model.hash, build_key=key,
        library=library_name(model.name, key),
        description=model.presentation.description or "",
        states=tuple(plant.states), controls=tuple(plant.controls), time=plant.time,
        parameters=dict(plant.parameters), gamma=design.gamma, epsilon=design.epsilon,
        simulation={"x0": list(nominal.x0), "t0": nominal.t0, "t_final": nominal.t_final,
                    "substeps": derivation.substeps},
        basis=basis.names(plant.controls), fields=tuple(basis.fields),
        brackets=tuple(entry.inputs()[:2] for entry in basis.brackets),
        kappa=tuple(basis.kappa),
        degrees=tuple(entry.degree for entry in basis.brackets),
        signs=tuple(entry.inputs()[2] for entry in basis.brackets),
        functions=PYTHON_FUNCTIONS, constants=c_table(),
        limits=dict(limits), rate_limits=dict(rate_limits),
        actuators=tuple(actuator.name for actuator in robot.actuators), hold=robot.hold,
        smooth=robot.smooth, sampling=robot.sampling, max_epsilon=robot.max_epsilon,
        units={"states": dict(robot.units[0]), "controls": dict(robot.units[1])},
        angles=tuple(plant.angles),
        target=None if objective.target is None else tuple(objective.target_values),
        moving_target=objective.target is not None and any(
            plant.time in {str(symbol) for symbol in expr.free_symbols}
            for expr in objective.target),
        feedforward=any(expr != 0 for expr in design.feedforward),
        workspace=obstacles is not None and obstacles.workspace is not None,
        obstacles=0 if obstacles is None else
        len(obstacles.disks) + (obstacles.workspace is not None),
        positions=() if obstacles is None else tuple(obstacles.coordinates),
        moving_obstacles=obstacles is not None and obstacles.moving)
