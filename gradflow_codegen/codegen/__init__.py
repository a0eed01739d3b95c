"""Code generation: Derivation -> CasADi functions (``functions``) -> the generated package
on disk (``emit``: render, compile, install atomically, reuse by build key), and the stages
chained with the per-user cache (``pipeline``)."""
