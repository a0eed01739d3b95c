"""Load stage: a model file -> a validated, frozen :class:`Model` (docs/method.md, the model file).

Every key is checked, unknown keys are refused, and every error names the file, the field
path and the line. Expressions are parsed by :mod:`.expressions`; nothing in the file is
ever evaluated as code.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import dataclasses
from dataclasses import dataclass

import sympy

from ..errors import ModelError
from ..runtime.constants import DEFAULT_SUBSTEPS, MAX_SUBSTEPS
from ..version import __version__
from . import schema
from .basis_entries import BasisReader
from .expressions import RESERVED_NAMES, describe
from .parts import ControllerDesign, Objective, Plant, Presentation, SimulationSettings
from .robot import (RobotSettings, read_actuators, read_bounds, read_hold, read_sampling,
                    read_smooth, read_units)
from .sugar import check_start, expand_potential_sugar, read_target, values_at_start
from .yamlsafe import Document, FieldPath, read_document

#: Most states and most inputs a model may declare.
MAX_STATES = 64
MAX_CONTROLS = 32
#: Longest model name (it names the package folder, the library and every C symbol).
MAX_NAME_LENGTH = 64
#: Most parameters and most definitions.
MAX_NAMES = 256

#: Modules the generated package imports (or that Python needs): a model may not be named so.
RESERVED_PACKAGE_NAMES = frozenset(sys.stdlib_module_names) | {
    "numpy", "casadi", "gradflow_codegen", "yaml", "sympy", "jinja2", "matplotlib", "scipy",
    "pytest", "hypothesis", "numba", "setuptools", "pip",
}

# The keys every mapping may hold: the one field table, also the editors' JSON Schema.
_TOP_KEYS = schema.keys("model")
_REQUIRED_KEYS = schema.required("model")
_CONTROLLER_KEYS = schema.keys("controller")
_PLOT_KEYS = schema.keys("plot")
_SIMULATION_KEYS = schema.keys("simulation")


@dataclass(frozen=True)
class Model:
    """A validated model, in its parts: the plant, the objective, the controller's design,
    the robot's bounds, the nominal simulation and the presentation. Expressions are sympy,
    over :attr:`state_symbols`, :attr:`time_symbol` and :attr:`parameter_symbols`
    (definitions are already substituted)."""

    file: str
    name: str
    plant: Plant
    objective: Objective
    controller: ControllerDesign
    simulation: SimulationSettings
    normalized: str                                     # canonical JSON of the model
    robot: RobotSettings = RobotSettings()              # limits, rates, actuators, hold
    presentation: Presentation = Presentation()
    warnings: tuple[str, ...] = ()                      # rendered, for the command line

    @property
    def n(self) -> int:
        return len(self.plant.states)

    @property
    def m(self) -> int:
        return len(self.plant.controls)

    @property
    def limits(self) -> tuple[tuple[str, float], ...]:
        """(control, U): |u_k| <= U_k (controller.limits)."""
        return self.robot.limits

    @property
    def state_symbols(self) -> tuple[sympy.Symbol, ...]:
        return tuple(sympy.Symbol(name, real=True) for name in self.plant.states)

    @property
    def time_symbol(self) -> sympy.Symbol:
        return sympy.Symbol(self.plant.time, real=True)

    @property
    def parameter_symbols(self) -> tuple[sympy.Symbol, ...]:
        return tuple(sympy.Symbol(name, real=True) for name, _ in self.plant.parameters)

    @property
    def hash(self) -> str:
        return model_hash(self.normalized)

    def _repr_latex_(self) -> str:
        """The model's formulas, for notebooks: the fields and the potential."""
        fields = ", ".join(f"{name} = {sympy.latex(sympy.Matrix(column))}"
                           for name, column in zip(self.plant.controls,
                                                   self.plant.vector_fields))
        return (f"$\\text{{{self.name}}}:\\ {fields},\\quad "
                f"P = {sympy.latex(self.objective.potential)}$")

    def __repr__(self) -> str:
        return (f"Model({self.name!r}, states={list(self.plant.states)}, "
                f"controls={list(self.plant.controls)}, file={self.file!r})")


def _importable(name: str) -> bool:
    """Whether ``import name`` would find another module in this environment (a package
    named so would shadow it, e.g. matplotlib's pyparsing), or Python runs it by itself at
    start-up (sitecustomize, usercustomize)."""
    import importlib.util
    from pathlib import Path as FilePath

    if name in ("sitecustomize", "usercustomize"):
        return True
    loaded = sys.modules.get(name)
    if loaded is not None and isinstance(getattr(loaded, "MODEL_HASH", None), str) \
            and getattr(loaded, "NAME", None) == name:
        return False  # a package gradflow-codegen generated, already imported (its folder may be gone)
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return False
    if spec is None:
        return False
    folders = list(spec.submodule_search_locations or [])
    if spec.origin:
        folders.append(str(FilePath(spec.origin).parent))
    # a package gradflow-codegen generated (this model's, or an older one of that name)
    return not any((FilePath(folder) / "model.sha256").exists() for folder in folders)


def model_hash(normalized: str) -> str:
    """SHA-256 of the normalized model and the tool's version (what a generated package keys on)."""
    return hashlib.sha256(f"gradflow-codegen {__version__}\n{normalized}".encode()).hexdigest()


def load_model(path: str) -> Model:
    """Read, validate and parse a model file.

    Parameters
    ----------
    path : str
        The model file (YAML, read with a safe loader and a size cap; never evaluated).

    Returns
    -------
    Model

    Raises
    ------
    ModelError
        One message naming the file, the line and the field, and what was expected
        (``ExpressionError`` and ``BasisError`` are kinds of it).
    """
    return build_model(read_document(path))


def as_model(model_or_path) -> Model:
    """A Model as it is, or the model file at a path loaded (what the Python functions that
    take either accept); ModelError for anything else."""
    if isinstance(model_or_path, Model):
        return model_or_path
    if isinstance(model_or_path, (str, os.PathLike)):
        return load_model(os.fspath(model_or_path))
    raise ModelError(f"expected a Model or a model file's path, got {describe(model_or_path)}")


def normalize_document(document: Document) -> str:
    """Canonical JSON of a document's data (key order kept: it is meaningful in the model)."""
    return json.dumps(document.data, separators=(",", ":"), ensure_ascii=True, default=str)


def build_model(document: Document) -> Model:
    """Validate a parsed document and build the :class:`Model`."""
    return _Builder(document).build()


class _Builder(BasisReader):
    """Reads the model's own keys (the obstacle sugar is read by :mod:`.sugar`)."""

    def __init__(self, document: Document) -> None:
        super().__init__(document)
        self.state_names: set[str] = set()

    def declare(self, name: str, path: FieldPath, meaning: sympy.Expr) -> None:
        if name in RESERVED_NAMES:
            raise self.fail(path, f"{name!r} is a function or constant of the expression "
                                  "language and cannot be declared")
        if name in self.namespace:
            raise self.fail(path, f"{name!r} is declared twice (states, time, parameters "
                                  "and definitions share one namespace)")
        self.namespace[name] = meaning

    # -- the model ----------------------------------------------------------------------

    def build(self) -> Model:
        data = self.mapping(self.doc.data, (), _TOP_KEYS)
        for key in _REQUIRED_KEYS:
            if key not in data:
                raise self.fail((), f"missing required key {key!r}")

        name = self.model_name(data["name"])
        description = data.get("description", "")
        if not isinstance(description, str):
            raise self.fail(("description",), f"expected text, got {describe(description)}")

        time = self.identifier(data.get("time", "t"), ("time",), "time name")
        states = self.states(data["states"], time)
        self.declare(time, ("time",), sympy.Symbol(time, real=True))
        self.time_name = time
        parameters = self.parameters(data.get("parameters", {}))
        self.parameter_defaults = parameters
        self.definitions(data.get("definitions", {}))

        controls, fields = self.vector_fields(data["vector_fields"], len(states))
        obstacles, target = None, None
        potential_value = data["potential"]
        if isinstance(potential_value, dict) or "obstacles" in data:
            potential, obstacles, target = expand_potential_sugar(self, data, states)
        else:
            potential = self.expression(potential_value, ("potential",))
        if "target" in data:
            if target is not None:
                raise self.fail(("target",), "the potential already declares its target; "
                                             "give it once")
            target = read_target(self, data["target"], ("target",), len(states))
        basis = self.basis(data["basis"], controls) if "basis" in data else None
        gamma, epsilon, feedforward, robot = self.controller(
            data.get("controller", {}), controls, has_target=target is not None)
        robot = self.robot(data, robot, controls, states, time)
        flow, rho = self.flow(data.get("controller", {}), target is not None)
        x0, t0, t_final, substeps = self.simulation(data.get("simulation", {}), len(states))
        self.check_clock(epsilon, t0, t_final, substeps)
        angles = self.angles(data.get("angles", []), states)
        plot = self.plot(data["plot"], states) if "plot" in data else None
        target_values = None
        if target is not None:  # declared at the top level or by the potential's kind
            target_path = ("target",) if "target" in data else \
                ("potential", next(iter(potential_value)), "target")
            target_values = values_at_start(self, target, target_path, t0)
        warnings = () if obstacles is None else \
            tuple(check_start(self, obstacles, target_values, x0, t0))

        return Model(
            file=self.doc.file, name=name,
            plant=Plant(states, time, parameters, controls, fields, angles),
            objective=Objective(potential, target, target_values, obstacles, flow, rho),
            controller=ControllerDesign(basis, gamma, epsilon, feedforward),
            simulation=SimulationSettings(x0, t0, t_final, substeps),
            normalized=normalize_document(self.doc), robot=robot,
            presentation=Presentation(description, plot), warnings=warnings)

    def flow(self, data: dict, has_target: bool) -> tuple[str, float]:
        """controller.flow (gradient or normalized) and controller.rho."""
        flow = data.get("flow", "gradient")
        if flow not in ("gradient", "normalized"):
            raise self.fail(("controller", "flow"), f"expected gradient or normalized, got "
                                                    f"{describe(flow)}")
        if flow == "normalized" and not has_target:
            raise self.fail(("controller", "flow"), "the normalized flow slows down near the "
                                                    "target: declare target")
        if "rho" in data and flow != "normalized":
            raise self.fail(("controller", "rho"), "rho is the normalized flow's: give "
                                                   "flow: normalized")
        return flow, self.positive(data.get("rho", 0.5), ("controller", "rho"))

    def robot(self, data: dict, declared: RobotSettings, controls, states, time: str):
        """The controller's bounds with the actuators and the units."""
        actuators = read_actuators(self, data["actuators"], controls, states, time) \
            if "actuators" in data else ()
        units = read_units(self, data["units"], states,
                           controls + tuple(a.name for a in actuators)) \
            if "units" in data else ((), ())
        return dataclasses.replace(declared, actuators=actuators, units=units)

    def model_name(self, value: object) -> str:
        """The model's name: an identifier that names a folder and C symbols, and shadows
        no importable module."""
        name = self.identifier(value, ("name",), "model name")
        if len(name) > MAX_NAME_LENGTH:
            raise self.fail(("name",), f"the model name has {len(name)} characters; the limit "
                                       f"is {MAX_NAME_LENGTH} (it names a folder and C symbols)")
        if name in RESERVED_PACKAGE_NAMES or _importable(name):
            raise self.fail(("name",), f"{name!r} is the name of a module that Python, the "
                                       "tool or this environment provides (a package named "
                                       "so would shadow it); choose another name")
        return name

    def states(self, value: object, time: str) -> tuple[str, ...]:
        items = self.sequence(value, ("states",), what="state names")
        if not items:
            raise self.fail(("states",), "expected at least one state")
        if len(items) > MAX_STATES:
            raise self.fail(("states",), f"{len(items)} states; the limit is {MAX_STATES}")
        names = []
        for index, item in enumerate(items):
            path = ("states", index)
            state = self.identifier(item, path, "state name")
            if state == time:
                raise self.fail(path, f"{state!r} is the time name and cannot be a state")
            self.declare(state, path, sympy.Symbol(state, real=True))
            names.append(state)
        self.state_names = set(names)
        return tuple(names)

    def parameters(self, value: object) -> tuple[tuple[str, float], ...]:
        if not isinstance(value, dict):
            raise self.fail(("parameters",), f"expected a mapping of names to numbers, got "
                                             f"{describe(value)}")
        if len(value) > MAX_NAMES:
            raise self.fail(("parameters",), f"more than {MAX_NAMES} parameters")
        result = []
        for key, default in value.items():
            path = ("parameters", key)
            self.identifier(key, path, "parameter name")
            number = self.constant(default, path, "a number or a constant expression")
            self.declare(key, path, sympy.Symbol(key, real=True))
            result.append((key, number))
        return tuple(result)

    def definitions(self, value: object) -> None:
        if not isinstance(value, dict):
            raise self.fail(("definitions",), f"expected an ordered mapping of names to "
                                              f"expressions, got {describe(value)}")
        if len(value) > MAX_NAMES:
            raise self.fail(("definitions",), f"more than {MAX_NAMES} definitions")
        for key, text in value.items():
            path = ("definitions", key)
            self.identifier(key, path, "definition name")
            expression = self.expression(text, path)
            self.declare(key, path, expression)

    def vector_fields(self, value: object, n: int) -> tuple[tuple[str, ...], tuple]:
        if not isinstance(value, dict) or not value:
            raise self.fail(("vector_fields",), "expected a mapping of control names to lists "
                                                f"of {n} expressions, got {describe(value)}")
        if len(value) > MAX_CONTROLS:
            raise self.fail(("vector_fields",), f"{len(value)} inputs; the limit is "
                                                f"{MAX_CONTROLS}")
        controls, fields = [], []
        for control, components in value.items():
            path = ("vector_fields", control)
            self.identifier(control, path, "control name")
            items = self.sequence(components, path, n, "expressions (one per state)")
            fields.append(tuple(self.expression(item, path + (index,))
                                for index, item in enumerate(items)))
            controls.append(control)
        return tuple(controls), tuple(fields)

    def controller(self, value: object, controls: tuple[str, ...], has_target: bool):
        data = self.mapping(value, ("controller",), _CONTROLLER_KEYS)
        gamma = self.positive(data.get("gamma", 1.0), ("controller", "gamma"))
        epsilon = self.positive(data.get("epsilon", 0.1), ("controller", "epsilon"))
        feedforward = tuple(sympy.Integer(0) for _ in controls)
        if "feedforward" in data:
            path = ("controller", "feedforward")
            items = self.sequence(data["feedforward"], path, len(controls),
                                  "expressions (one per control)")
            feedforward = tuple(self.expression(item, path + (index,))
                                for index, item in enumerate(items))
            for index, expr in enumerate(feedforward):
                used = sorted(symbol.name for symbol in expr.free_symbols
                              if symbol.name in self.state_names)
                if used:
                    raise self.fail(path + (index,), "the feedforward is a function of time "
                                                     f"and parameters only; it uses {used}")
        path = ("controller",)
        limits, rates = (read_bounds(self, data[key], path + (key,), controls, what)
                         if key in data else ()
                         for key, what in (("limits", "bounds"), ("rate_limits", "rate bounds")))
        hold = read_hold(self, data["hold"], has_target) if "hold" in data else None
        smooth = read_smooth(self, data["smooth"]) if "smooth" in data else None
        sampling, longest = read_sampling(self, data["sampling"], epsilon) \
            if "sampling" in data else ("fixed", None)
        return gamma, epsilon, feedforward, RobotSettings(limits, rates, hold, smooth,
                                                          sampling, longest)

    def numbers(self, value: object, path: FieldPath, n: int) -> tuple[float, ...]:
        items = self.sequence(value, path, n, "numbers (one per state)")
        return tuple(self.constant(item, path + (index,)) for index, item in enumerate(items))

    def state_name(self, value: object, path: FieldPath, states: tuple[str, ...]) -> int:
        if not isinstance(value, str) or value not in states:
            raise self.fail(path, f"expected one of the states {list(states)}, got "
                                  f"{describe(value)}")
        return states.index(value)

    def angles(self, value: object, states: tuple[str, ...]) -> tuple[str, ...]:
        items = self.sequence(value, ("angles",), what="state names")
        indices = [self.state_name(item, ("angles", k), states) for k, item in enumerate(items)]
        if len(set(indices)) != len(indices):
            raise self.fail(("angles",), f"a state is listed twice: {items}")
        return tuple(states[index] for index in sorted(indices))

    def plot(self, value: object, states: tuple[str, ...]):
        data = self.mapping(value, ("plot",), _PLOT_KEYS)
        self.require(data, ("plot",), ("position",), " (the position states, e.g. [x1, x2])")
        path = ("plot", "position")
        items = self.sequence(data["position"], path, 2, "state names (x and y)")
        position = tuple(self.state_name(item, path + (k,), states) for k, item in
                         enumerate(items))
        if position[0] == position[1]:
            raise self.fail(path, f"the two position states must differ, got {items}")
        heading = None
        if "heading" in data:
            heading = self.state_name(data["heading"], ("plot", "heading"), states)
        trailers = []
        path = ("plot", "trailers")
        for k, item in enumerate(self.sequence(data.get("trailers", []), path,
                                               what="trailers {heading, hitch}")):
            if heading is None:
                raise self.fail(path, "trailers are drawn behind the robot: give plot.heading")
            entry = self.mapping(item, path + (k,), ("heading", "hitch"))
            self.require(entry, path + (k,), ("heading", "hitch"),
                         " (the trailer's heading state and its hitch length)")
            trailers.append((self.state_name(entry["heading"], path + (k, "heading"), states),
                             self.positive(entry["hitch"], path + (k, "hitch"))))
        return position, heading, tuple(trailers)

    def check_clock(self, epsilon: float, t0: float, t_final: float, substeps: int | None) -> None:
        """The sampling schedule must have at least one interval, and time must advance by
        every RK4 step at t0 and t_final (at |t| = 1e17 a double cannot tell t + 0.1 from t)."""
        if t_final - t0 < epsilon / 2:
            raise self.fail(("controller", "epsilon"),
                            f"epsilon = {epsilon:g} is longer than the horizon t_final - t0 = "
                            f"{t_final - t0:g}: the run would have no sampling interval")
        step = epsilon / (substeps or DEFAULT_SUBSTEPS)
        for name, value in (("t0", t0), ("t_final", t_final)):
            if abs(value) * 2.0 ** -40 > step:
                raise self.fail(("simulation", name),
                                f"{name} = {value:g} is so large that the RK4 step eps/"
                                f"substeps = {step:g} is below the resolution of time there; "
                                "shift the time origin")

    def simulation(self, value: object, n: int):
        data = self.mapping(value, ("simulation",), _SIMULATION_KEYS)
        x0 = tuple(0.0 for _ in range(n))
        if "x0" in data:
            items = self.sequence(data["x0"], ("simulation", "x0"), n,
                                  "numbers (one per state)")
            x0 = tuple(self.constant(item, ("simulation", "x0", index))
                       for index, item in enumerate(items))
        t0 = self.constant(data.get("t0", 0.0), ("simulation", "t0"))
        t_final = self.constant(data.get("t_final", t0 + 10.0), ("simulation", "t_final"))
        if t_final <= t0:
            raise self.fail(("simulation", "t_final"), f"expected t_final > t0 = {t0:g}, got "
                                                       f"{t_final:g}")
        substeps = data.get("substeps")  # None: chosen from the dithers (default_substeps)
        if substeps is None:
            return x0, t0, t_final, None
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise self.fail(("simulation", "substeps"), f"expected a whole number >= 1, got "
                                                        f"{describe(substeps)}")
        if substeps > MAX_SUBSTEPS:
            raise self.fail(("simulation", "substeps"), f"{substeps} substeps per interval is "
                                                        f"more than the limit of {MAX_SUBSTEPS}")
        return x0, t0, t_final, substeps
