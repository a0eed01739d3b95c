"""The runtime of every generated package, copied whole into it as ``_runtime/``.

A generated ``__init__.py`` reads the package's ``spec.json`` (:class:`ControllerSpec`),
builds one :class:`Runtime` from it and re-exports its methods and the model's constants.
This package imports numpy, ctypes and casadi, never the generator (``gradflow_codegen``),
so that a generated package works where the tool is not installed. The generator imports
it for the spec (:mod:`.spec`), the shared numbers (:mod:`.constants`), the C API table
(:mod:`.interface`) and the one Python test of "F is singular" (:mod:`.linalg`).

Modules: ``spec`` (what the package knows of its model), ``constants`` (the numbers the C
shares), ``core`` (:class:`Runtime`: the model functions and the law), ``simulation`` (the
closed loops, run by the compiled library), ``controller`` (:class:`SampledController`),
``trajectory`` (what runs return), ``interface`` (the C API declared once: prototypes,
options struct, keyword bindings), ``library`` (loading it), ``options``, ``arguments``,
``errors``, ``linalg``.
"""

from .constants import KEEP, MODES, STATUS
from .controller import SampledController
from .core import Runtime
from .errors import ArgumentError, NotCompiledError, SimulationError
from .linalg import is_singular
from .spec import ControllerSpec
from .trajectory import BasisTable, Trajectory, TrajectoryBatch

__all__ = ["KEEP", "MODES", "STATUS", "SampledController", "Runtime", "ControllerSpec",
           "ArgumentError", "NotCompiledError", "SimulationError", "is_singular",
           "BasisTable", "Trajectory", "TrajectoryBatch"]
