"""gradflow-codegen: oscillating controls that make driftless systems follow a gradient flow.

Pipeline (one module per stage): ``load_model`` (model file -> Model), ``derive.derive``
(Model -> Derivation, exact sympy), ``build_functions`` (Derivation -> CasADi functions),
``emit_package`` (-> generated package on disk); ``generate`` chains them and
``compile_model`` also imports the package.

The symbolic stages are imported here; the CasADi ones (build, emit, pipeline, studies) on
first use, so that importing the tool to load or define a model does not load CasADi.
"""

from importlib import import_module

from .basis import Basis, lie_bracket
# The derive stage's function stays ``gradflow_codegen.derive.derive``: re-exported here it
# would shadow its own module (``import gradflow_codegen.derive as d`` would give the function).
from .derive import Derivation
from .errors import BasisError, ExpressionError, ModelError, UsageError
from .expressions import parse_expression
from .model import Model, load_model
from .python_api import load_model_text, model_from_dict, model_from_sympy
from .version import __version__

_PUBLIC = {
    "Functions": "functions", "build_functions": "functions",
    "EmitResult": "emit", "emit_package": "emit",
    "generate": "pipeline", "generate_model": "pipeline", "import_package": "pipeline",
    "compile_model": "pipeline", "cache_folder": "pipeline",
    "sweep": "studies",
}
__all__ = ["__version__", "Basis", "lie_bracket", "Derivation", "BasisError",
           "ExpressionError", "ModelError", "UsageError", "parse_expression", "Model",
           "load_model", "load_model_text", "model_from_sympy", "model_from_dict", *_PUBLIC]


def __getattr__(name: str):
    if name in _PUBLIC:
        return getattr(import_module(f".{_PUBLIC[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
