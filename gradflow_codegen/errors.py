"""The tool's one exception family.

Every error a user can act on is a :class:`ModelError` (or a subclass) carrying the file,
the field path inside the model (``vector_fields.f1[2]``), the YAML line where known, and
what was expected. The command line turns it into one line on stderr and exit status 2.
"""

from __future__ import annotations

import unicodedata


def printable(text: str) -> str:
    """``text`` safe for one terminal line: control characters (ESC, CR, NUL, ...), line and
    paragraph separators and other unprintable characters become escapes like ``\\x1b``."""
    out = []
    for character in str(text):
        if character.isprintable() and unicodedata.category(character) not in ("Zl", "Zp"):
            out.append(character)
        else:
            out.append(character.encode("unicode_escape").decode("ascii"))
    return "".join(out)


class ModelError(ValueError):
    """A model file is unusable: bad YAML, bad field, bad expression or a bad basis."""

    def __init__(self, message: str, *, file: str | None = None, field: str | None = None,
                 line: int | None = None) -> None:
        self.message = message
        self.file = file
        self.field = field
        self.line = line
        super().__init__(self.render())

    def render(self) -> str:
        """``file:line: field: message``, leaving out what is unknown; every part escaped
        (a file name, a field key or a message from a hostile file cannot move the cursor or
        forge a second line)."""
        where = printable(self.file or "<model>")
        if self.line is not None:
            where += f":{self.line}"
        if self.field:
            where += f": {printable(self.field)}"
        return f"{where}: {printable(self.message)}"

    def located(self, *, file: str | None = None, field: str | None = None,
                line: int | None = None) -> "ModelError":
        """The same error with missing location parts filled in (raised by the caller)."""
        return type(self)(self.message, file=self.file or file, field=self.field or field,
                          line=self.line if self.line is not None else line)


class ExpressionError(ModelError):
    """An expression is outside the language (docs/method.md, the model file) or not finite."""


class BasisError(ModelError):
    """The basis is malformed, singular, or the system is not bracket-generating of degree 2 or 3."""


class UsageError(ModelError):
    """Bad command-line usage or an unusable output location."""

    def render(self) -> str:
        """As a ModelError's; a usage error of no file and no field (the command line as a
        whole) is its message alone."""
        if self.file is None and self.field is None and self.line is None:
            return printable(self.message)
        return super().render()


class CompileError(RuntimeError):
    """The C compiler rejected code that gradflow-codegen generated: not the user's input
    (exit status 1), a bug of the tool or of the compiler."""


class BudgetExceeded(BaseException):
    """A stage ran out of its time budget. A BaseException, so that no ``except Exception``
    or ``except ValueError`` on the way (a number's parser, a YAML scalar) can swallow it; the
    command line catches it at the top and reports ``error`` (a ModelError) with exit 2."""

    def __init__(self, error: ModelError) -> None:
        super().__init__(error.render())
        self.error = error
