"""gradflow-codegen: oscillating controls that make driftless systems follow a gradient flow.

The folders are the pipeline: ``frontend`` (model file -> Model: ``load_model``),
``derivation`` (Model -> Derivation, exact sympy: ``gradflow_codegen.derivation.derive.derive``),
``codegen`` (Derivation -> CasADi functions: ``build_functions``; -> the generated package on
disk: ``emit_package``; ``generate`` chains them and ``compile_model`` also imports the
package), ``runtime`` (what every package runs), ``analysis``, ``studies``, ``viz`` and ``cli``.

The symbolic stages are imported here (sympy and numpy); the CasADi ones (build, emit,
pipeline, studies) on first use, so that importing the tool to load or define a model does
not load CasADi (tested).
"""

from .derivation.basis import Basis, lie_bracket
from .derivation.derive import Derivation
from .errors import BasisError, ExpressionError, ModelError, UsageError
from .frontend.expressions import parse_expression
from .frontend.model import Model, load_model
from .frontend.python_api import load_model_text, model_from_dict, model_from_sympy
from .version import __version__

#: The CasADi stages' public names, by the module that defines them (imported on first use).
_LAZY = {
    "codegen.functions": ("Functions", "build_functions"),
    "codegen.emit": ("EmitResult", "emit_package"),
    "codegen.pipeline": ("generate", "generate_model", "import_package", "compile_model",
                         "cache_folder"),
    "studies.sweep": ("sweep",),
}
__all__ = ["__version__", "Basis", "lie_bracket", "Derivation", "BasisError",
           "ExpressionError", "ModelError", "UsageError", "parse_expression", "Model",
           "load_model", "load_model_text", "model_from_sympy", "model_from_dict",
           *(name for names in _LAZY.values() for name in names)]


def __getattr__(name: str):
    """A CasADi stage's public name, imported on first use (each import written out)."""
    if name in _LAZY["codegen.functions"]:
        from .codegen import functions as module
    elif name in _LAZY["codegen.emit"]:
        from .codegen import emit as module
    elif name in _LAZY["codegen.pipeline"]:
        from .codegen import pipeline as module
    elif name in _LAZY["studies.sweep"]:
        from .studies import sweep as module
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(module, name)
