"""gradflow-codegen: oscillating controls that make driftless systems follow a gradient flow.

The folders are the pipeline: ``frontend`` (model file -> Model: ``load_model``),
``derivation`` (Model -> Derivation, exact sympy: ``derivation.derive.derive``), ``codegen``
(Derivation -> CasADi functions: ``build_functions``; -> the generated package on disk:
``emit_package``; ``generate`` chains them and ``compile_model`` also imports the package),
``runtime`` (what every package runs), ``analysis``, ``studies``, ``viz`` and ``cli``.

The symbolic stages are imported here; the CasADi ones (build, emit, pipeline, studies) on
first use, so that importing the tool to load or define a model does not load CasADi.
"""

from importlib import import_module

from .derivation.basis import Basis, lie_bracket
# The derive stage's function stays ``gradflow_codegen.derive.derive``: re-exported here it
# would shadow its own module (``import gradflow_codegen.derive as d`` would give the function).
from .derivation.derive import Derivation
from .errors import BasisError, ExpressionError, ModelError, UsageError
from .frontend.expressions import parse_expression
from .frontend.model import Model, load_model
from .frontend.python_api import load_model_text, model_from_dict, model_from_sympy
from .version import __version__

_PUBLIC = {
    "Functions": "codegen.functions", "build_functions": "codegen.functions",
    "EmitResult": "codegen.emit", "emit_package": "codegen.emit",
    "generate": "codegen.pipeline", "generate_model": "codegen.pipeline",
    "import_package": "codegen.pipeline", "compile_model": "codegen.pipeline",
    "cache_folder": "codegen.pipeline", "sweep": "studies.sweep",
}
__all__ = ["__version__", "Basis", "lie_bracket", "Derivation", "BasisError",
           "ExpressionError", "ModelError", "UsageError", "parse_expression", "Model",
           "load_model", "load_model_text", "model_from_sympy", "model_from_dict", *_PUBLIC]


def __getattr__(name: str):
    if name in _PUBLIC:
        return getattr(import_module(f".{_PUBLIC[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
