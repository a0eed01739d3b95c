"""Safe YAML reading that remembers where every value came from.

PyYAML's safe composer builds a node graph (it constructs no objects); this module walks
that graph into plain dicts, lists and scalars, and records the line of every value by its
field path, so that a later error can say ``model.yaml:12: vector_fields.f1[2]: ...``.
Tags other than YAML's plain scalar, sequence and mapping types are refused, duplicate keys
are refused (PyYAML would keep the last silently), and aliases are followed only up to a
node budget, which stops "billion laughs" documents and recursive anchors.
"""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dataclass_field

import yaml

from ..errors import ModelError
from .sizes import MAX_FILE_BYTES

#: Most values a document may expand to (aliases counted every time they are used).
MAX_VALUES = 100_000
#: Deepest nesting of lists and mappings.
MAX_NESTING = 20

FieldPath = tuple[str | int, ...]

_SCALAR_TAGS = {
    "tag:yaml.org,2002:str", "tag:yaml.org,2002:int", "tag:yaml.org,2002:float",
    "tag:yaml.org,2002:bool", "tag:yaml.org,2002:null",
}


#: Line breaks for YAML that editors and grep do not show (NEL, LINE/PARAGRAPH SEPARATOR).
HIDDEN_BREAKS = "\x85\u2028\u2029"
#: The largest integer a YAML scalar may hold (about 400 digits, a double's range and then
#: some; far below Python's 4,300-digit int-to-text limit).
MAX_INTEGER_BITS = 1330


def render_path(path: FieldPath) -> str:
    """``("vector_fields", "f1", 2)`` -> ``vector_fields.f1[2]``."""
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


@dataclass(frozen=True)
class Document:
    """A YAML document as plain Python values, with the line of every field path."""

    file: str
    data: object
    lines: dict[FieldPath, int] = dataclass_field(default_factory=dict)

    def line(self, path: FieldPath) -> int | None:
        """The line of ``path``, or of its nearest ancestor that has one."""
        while path:
            if path in self.lines:
                return self.lines[path]
            path = path[:-1]
        return self.lines.get((), None)

    def error(self, path: FieldPath, message: str, kind: type[ModelError] = ModelError) -> ModelError:
        """An error (to be raised by the caller) located at ``path``."""
        return kind(message, file=self.file, field=render_path(path) or None,
                    line=self.line(path))


def read_document(path: str) -> Document:
    """Read and safely parse one YAML model file."""
    try:
        with open(path, "rb") as handle:
            raw = handle.read(MAX_FILE_BYTES + 1)
    except OSError as error:
        raise ModelError(f"cannot read the model file: {error.strerror}", file=path) from None
    if len(raw) > MAX_FILE_BYTES:
        raise ModelError(f"the file is larger than {MAX_FILE_BYTES} bytes", file=path)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ModelError(f"the file is not UTF-8 text ({error.reason} at byte {error.start})",
                         file=path) from None
    return parse_document(text, path)


def parse_document(text: str, file: str = "<model>") -> Document:
    """Parse YAML text into a :class:`Document` (one document, safe tags only)."""
    for number, line in enumerate(text.split("\n"), start=1):
        hidden = next((c for c in line if c in HIDDEN_BREAKS), None)
        if hidden is not None:
            # YAML breaks lines there, editors and grep do not: a comment line could hide a
            # real key behind one
            raise ModelError(f"the line holds U+{ord(hidden):04X}, a line break that editors "
                             "do not show; remove it", file=file, line=number)
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.composer.ComposerError as error:
        raise ModelError(_yaml_message(error), file=file, line=_yaml_line(error)) from None
    except yaml.YAMLError as error:
        raise ModelError(f"not valid YAML: {_yaml_message(error)}", file=file,
                         line=_yaml_line(error)) from None
    except RecursionError:
        raise ModelError(f"the YAML is nested deeper than {MAX_NESTING} levels",
                         file=file) from None
    if node is None:
        raise ModelError("the file is empty; expected a mapping with name, states, ...",
                         file=file)
    walker = _Walker(file)
    data = walker.value(node, ())
    return Document(file=file, data=data, lines=walker.lines)


class _Walker:
    def __init__(self, file: str) -> None:
        self.file = file
        self.lines: dict[FieldPath, int] = {}
        self.count = 0
        self.constructor = yaml.SafeLoader("")

    def value(self, node: yaml.Node, path: FieldPath) -> object:
        self.count += 1
        if self.count > MAX_VALUES:
            raise ModelError(f"the document expands to more than {MAX_VALUES} values "
                             "(YAML aliases repeated too often?)", file=self.file,
                             line=node.start_mark.line + 1)
        if len(path) > MAX_NESTING:
            raise ModelError(f"the YAML is nested deeper than {MAX_NESTING} levels",
                             file=self.file, field=render_path(path),
                             line=node.start_mark.line + 1)
        self.lines.setdefault(path, node.start_mark.line + 1)
        if isinstance(node, yaml.MappingNode):
            return self.mapping(node, path)
        if isinstance(node, yaml.SequenceNode):
            if node.tag != "tag:yaml.org,2002:seq":
                raise self.bad_tag(node, path)
            return [self.value(item, path + (index,)) for index, item in enumerate(node.value)]
        if node.tag not in _SCALAR_TAGS:
            raise self.bad_tag(node, path)
        try:
            value = self.constructor.construct_object(node, deep=True)
        except (yaml.YAMLError, ValueError, OverflowError) as error:
            raise ModelError(f"bad YAML scalar {node.value[:40]!r}: {error}", file=self.file,
                             field=render_path(path) or None,
                             line=node.start_mark.line + 1) from None
        return self.checked(value, node, path)

    def checked(self, value: object, node: yaml.Node, path: FieldPath) -> object:
        """Refuse integers too long for Python's int-to-text conversion (hex, base 60) and
        text that no generated file can hold (NUL, lone surrogates, other control bytes)."""
        def fail(message: str) -> ModelError:
            return ModelError(message, file=self.file, field=render_path(path) or None,
                              line=node.start_mark.line + 1)

        if isinstance(value, int) and not isinstance(value, bool) \
                and value.bit_length() > MAX_INTEGER_BITS:
            raise fail(f"the integer {node.value[:20]}... has more than "
                       f"{MAX_INTEGER_BITS * 3 // 10} digits")
        if isinstance(value, str):
            bad = next((c for c in value if (ord(c) < 32 and c not in "\t\n\r")
                        or 0xD800 <= ord(c) <= 0xDFFF or c == "\x7f"), None)
            if bad is not None:
                raise fail(f"the text holds the control or surrogate character "
                           f"U+{ord(bad):04X}, which no generated file can carry")
        return value

    def mapping(self, node: yaml.MappingNode, path: FieldPath) -> dict:
        if node.tag != "tag:yaml.org,2002:map":
            raise self.bad_tag(node, path)
        result: dict = {}
        for key_node, value_node in node.value:
            if (not isinstance(key_node, yaml.ScalarNode)
                    or key_node.tag != "tag:yaml.org,2002:str"):
                where = render_path(path) or "the top level"
                raise ModelError(f"keys in {where} must be plain names, got "
                                 f"{getattr(key_node, 'value', key_node)!r}", file=self.file,
                                 field=render_path(path) or None,
                                 line=key_node.start_mark.line + 1)
            key = key_node.value
            if key == "<<":
                raise ModelError("YAML merge keys (<<) are not supported", file=self.file,
                                 field=render_path(path) or None,
                                 line=key_node.start_mark.line + 1)
            if key in result:
                raise ModelError(f"duplicate key {key!r}", file=self.file,
                                 field=render_path(path + (key,)),
                                 line=key_node.start_mark.line + 1)
            self.lines[path + (key,)] = key_node.start_mark.line + 1
            result[key] = self.value(value_node, path + (key,))
        return result

    def bad_tag(self, node: yaml.Node, path: FieldPath) -> ModelError:
        return ModelError(f"the YAML tag {node.tag!r} is not allowed (plain YAML only)",
                          file=self.file, field=render_path(path) or None,
                          line=node.start_mark.line + 1)


def _yaml_line(error: yaml.YAMLError) -> int | None:
    mark = getattr(error, "problem_mark", None) or getattr(error, "context_mark", None)
    return mark.line + 1 if mark is not None else None


def _yaml_message(error: yaml.YAMLError) -> str:
    """What went wrong, in words a model's author acts on: PyYAML's own terms (block end,
    block mapping start) said as the indentation or bracket they are about."""
    problem = getattr(error, "problem", None) or ""
    context = getattr(error, "context", None) or ""
    mark = getattr(error, "problem_mark", None)
    column = f" (column {mark.column + 1})" if mark is not None else ""
    if "expected <block end>" in problem:
        return (f"this line's indentation{column} does not match the lines above it: keys of "
                "one mapping (and items of one list) start in the same column, nested ones "
                "further right")
    if "flow sequence" in context:
        return f"a [ list ] is not closed{column}: items are separated by , and end with ]"
    if "flow mapping" in context:
        return f"a {{ mapping }} is not closed{column}: entries are key: value, separated by ,"
    if "mapping values are not allowed" in problem:
        return (f"a ':' where no key can start{column}: put text that holds ': ' in quotes, "
                "or start a nested mapping on its own indented line")
    return " ".join(part for part in (context, problem) if part) or str(error).splitlines()[0]
