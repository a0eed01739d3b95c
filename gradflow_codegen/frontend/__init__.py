"""The front end: a model file (or a mapping, or sympy objects) -> a validated, frozen
:class:`~.model.Model`. Safe YAML with line numbers (``yamlsafe``), the expression language
(``expressions``), checked fields (``reader``), the field table and JSON Schema (``schema``),
obstacles and their potentials (``obstacles``, ``sugar``), the load stage (``model``) and
the Python ways in (``python_api``). Nothing here loads CasADi at import."""
