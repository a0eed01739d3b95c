"""gradflow-codegen: oscillating controls that make driftless systems follow a gradient flow.

Pipeline (one module per stage): ``load_model`` (model file -> Model), ``derive.derive``
(Model -> Derivation, exact sympy), ``build_functions`` (Derivation -> CasADi functions),
``emit_package`` (-> generated package on disk); ``generate`` chains them.

The symbolic stages are imported here; the CasADi ones (build, emit, pipeline) on first use,
so that ``check`` and ``report`` do not pay for CasADi.
"""

from importlib import import_module

from .basis import Basis, lie_bracket
# The derive stage's function stays ``gradflow_codegen.derive.derive``: re-exported here it
# would shadow its own module (``import gradflow_codegen.derive as d`` would give the function).
from .derive import Derivation
from .errors import BasisError, ExpressionError, ModelError, UsageError
from .expressions import parse_expression
from .model import Model, load_model
from .python_api import cache_folder, compile, load_model_text, model, model_from_dict
from .version import __version__

_PUBLIC = {
    "Functions": "functions", "build_functions": "functions",
    "EmitResult": "emit", "emit_package": "emit",
    "generate": "pipeline", "generate_model": "pipeline", "import_package": "pipeline",
    "sweep": "studies",
}
__all__ = ["__version__", "sweep", "Basis", "lie_bracket", "Derivation", "BasisError",
           "ExpressionError", "ModelError", "UsageError", "parse_expression", "Model",
           "load_model", "load_model_text", "model", "model_from_dict", "compile",
           "cache_folder", *_PUBLIC]


def __getattr__(name: str):
    if name in _PUBLIC:
        return getattr(import_module(f".{_PUBLIC[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
