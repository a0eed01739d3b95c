"""gradflow-codegen: oscillating controls that make driftless systems follow a gradient flow.

Pipeline (one module per stage): ``load_model`` (model file -> Model), ``derive``
(Model -> Derivation, exact sympy), ``build_functions`` (Derivation -> CasADi functions),
``emit_package`` (-> generated package on disk).
"""

__version__ = "0.1.0"
