"""The derivation: Model -> Derivation, exact in sympy. The basis S1, S2, S3 and its
frequencies (``basis``), the brackets, F, grad P and the control law (``derive``), and the
numerical checks that need P before any package exists (``numeric``)."""
