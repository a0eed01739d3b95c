"""gradflow-codegen: oscillating controls that make driftless systems follow a gradient flow.

The folders are the pipeline: ``frontend`` (model file -> Model: ``load_model``),
``derivation`` (Model -> Derivation, exact sympy: ``gradflow_codegen.derivation.derive.derive``),
``codegen`` (Derivation -> CasADi functions: ``build_functions``; -> the generated package on
disk: ``emit_package``; ``generate`` chains them and ``compile_model`` also imports the
package), ``runtime`` (what every package runs), ``analysis``, ``studies``, ``viz`` and ``cli``.

Importing the tool loads neither sympy nor CasADi: every name below is imported on first
use, so that a cache hit of ``compile_model`` (a package this cache built from the same model
file) starts as fast as importing the package itself (tested).
"""

from .errors import BasisError, ExpressionError, ModelError, UsageError
from .version import __version__

#: The public names, by the module that defines them (imported on first use).
_LAZY = {
    "derivation.basis": ("Basis", "lie_bracket"),
    "derivation.derive": ("Derivation",),
    "frontend.expressions": ("parse_expression",),
    "frontend.model": ("Model", "load_model"),
    "frontend.python_api": ("load_model_text", "model_from_dict", "model_from_sympy"),
    "codegen.functions": ("Functions", "build_functions"),
    "codegen.emit": ("EmitResult", "emit_package"),
    "codegen.pipeline": ("generate", "generate_model", "import_package", "compile_model",
                         "cache_folder"),
    "studies.sweep": ("sweep",),
    "analysis.check": ("check",),
    "analysis.report": ("report",),
}
__all__ = ["__version__", "BasisError", "ExpressionError", "ModelError", "UsageError",
           *(name for names in _LAZY.values() for name in names)]


def __getattr__(name: str):
    """A public name, imported on first use (each import written out)."""
    if name in _LAZY["derivation.basis"]:
        from .derivation import basis as module
    elif name in _LAZY["derivation.derive"]:
        from .derivation import derive as module
    elif name in _LAZY["frontend.expressions"]:
        from .frontend import expressions as module
    elif name in _LAZY["frontend.model"]:
        from .frontend import model as module
    elif name in _LAZY["frontend.python_api"]:
        from .frontend import python_api as module
    elif name in _LAZY["codegen.functions"]:
        from .codegen import functions as module
    elif name in _LAZY["codegen.emit"]:
        from .codegen import emit as module
    elif name in _LAZY["codegen.pipeline"]:
        from .codegen import pipeline as module
    elif name in _LAZY["studies.sweep"]:
        from .studies import sweep as module
    elif name in _LAZY["analysis.check"]:
        from .analysis import check as module
    elif name in _LAZY["analysis.report"]:
        from .analysis import report as module
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(module, name)
