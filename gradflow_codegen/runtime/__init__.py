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

#: The public names, by the module that defines them: imported on first use, so that the
#: generator's light modules (manifest, constants, interface, spec) come without numpy and
#: the loop.
_NAMES = {
    "constants": ("KEEP", "MODES", "STATUS"),
    "controller": ("SampledController",),
    "core": ("Runtime",),
    "errors": ("ArgumentError", "NotCompiledError", "SimulationError"),
    "linalg": ("is_singular",),
    "spec": ("ControllerSpec",),
    "trajectory": ("BasisTable", "Trajectory", "TrajectoryBatch"),
}
__all__ = [name for names in _NAMES.values() for name in names]


def __getattr__(name: str):
    """A public name, imported on first use (each import written out)."""
    if name in _NAMES["constants"]:
        from . import constants as module
    elif name in _NAMES["controller"]:
        from . import controller as module
    elif name in _NAMES["core"]:
        from . import core as module
    elif name in _NAMES["errors"]:
        from . import errors as module
    elif name in _NAMES["linalg"]:
        from . import linalg as module
    elif name in _NAMES["spec"]:
        from . import spec as module
    elif name in _NAMES["trajectory"]:
        from . import trajectory as module
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(module, name)
