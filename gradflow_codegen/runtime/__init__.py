"""The runtime of every generated package, copied whole into it as ``_runtime/``.

A generated ``__init__.py`` holds only the model's constants; it builds one
:class:`Runtime` from them and re-exports its methods. This package imports numpy, ctypes
and casadi, never the generator (``gradflow_codegen``), so that a generated package works
where the tool is not installed. The generator imports it for the shared numbers
(:mod:`.constants`) and the one Python test of "F is singular" (:mod:`.linalg`).

Modules: ``constants`` (the numbers the C shares), ``core`` (:class:`Runtime`: the model
functions and the law), ``simulation`` (the closed loops, run by the compiled library),
``controller`` (:class:`SampledController`), ``trajectory`` (what runs return),
``library`` (the C API), ``arguments``, ``errors``, ``linalg``.
"""

from .constants import KEEP, MODES, STATUS
from .controller import SampledController
from .core import Runtime, Spec
from .errors import ArgumentError, NotCompiledError, SimulationError
from .linalg import is_singular, solve_checked
from .trajectory import BasisTable, Trajectory, TrajectoryBatch

__all__ = ["KEEP", "MODES", "STATUS", "SampledController", "Runtime", "Spec",
           "ArgumentError", "NotCompiledError", "SimulationError", "is_singular",
           "solve_checked", "BasisTable", "Trajectory", "TrajectoryBatch"]
