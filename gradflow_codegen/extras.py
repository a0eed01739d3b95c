"""The optional parts of the install and what each needs. The core (``pip install
gradflow-codegen``) derives, generates, compiles, simulates, checks and reports; a command or
function that needs an extra refuses in one line naming it, before anything runs."""

from __future__ import annotations

import importlib.util

from .errors import UsageError

#: extra -> the importable packages it brings that the code asks for (pyproject.toml's
#: optional-dependencies list them with their versions).
EXTRAS = {
    "plots": ("matplotlib", "tqdm"),  # --plot, --animate (its progress bar)
    "studies": ("pandas", "pyarrow", "matplotlib", "tqdm"),  # sweep: tables, report, progress
}


def missing(extra: str) -> list[str]:
    """The packages of ``extra`` that this environment cannot import."""
    return [name for name in EXTRAS[extra] if importlib.util.find_spec(name) is None]


def require(extra: str, field: str, what: str, file: str | None = None) -> None:
    """UsageError naming ``field`` (and ``file``) when ``extra`` is not (wholly) installed:
    ``what`` needs the missing packages, and the line says which extra to install."""
    lacking = missing(extra)
    if lacking:
        raise UsageError(f"{what} needs {' and '.join(lacking)}: pip install "
                         f"'gradflow-codegen[{extra}]'", file=file, field=field)
