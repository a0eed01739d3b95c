"""The module graph of a source tree of gradflow_codegen, for the layer test: every import
statement (module level or inside a function; ``if TYPE_CHECKING:`` blocks aside, they do
not run) resolved to the module it loads, and every use of importlib that loads code."""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

#: importlib's parts that only look things up or read data (no code runs): allowed anywhere.
LOOKUPS = {"importlib.resources", "importlib.metadata", "importlib.util.find_spec"}


@dataclass(frozen=True)
class Import:
    source: str      # the importing module
    target: str      # the module it loads (a known module of the tree)
    line: int


@dataclass(frozen=True)
class Problem:
    module: str
    line: int
    what: str


def module_names(root: Path) -> dict[str, Path]:
    """Every module of the package at ``root`` by dotted name (a package by its own)."""
    names = {}
    for path in sorted(root.rglob("*.py")):
        parts = (root.name, *path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        names[".".join(parts)] = path
    return names


def _typing_only(tree: ast.AST) -> set[int]:
    """The ids of the nodes inside ``if TYPE_CHECKING:`` blocks."""
    skipped = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and (
                getattr(node.test, "id", None) == "TYPE_CHECKING"
                or getattr(node.test, "attr", None) == "TYPE_CHECKING"):
            for child in node.body:
                skipped.update(id(n) for n in ast.walk(child))
    return skipped


def _dotted(node: ast.AST) -> str | None:
    """``a.b.c`` of a Name/Attribute chain, None for anything else."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    return ".".join([node.id, *reversed(parts)])


class Graph:
    """The imports and the code-loading uses of importlib of every module under ``root``."""

    def __init__(self, root: Path):
        self.root = root.name
        self.modules = module_names(root)
        self.imports: list[Import] = []
        self.problems: list[Problem] = []
        self.loaders: dict[str, list[int]] = {}  # module -> lines that load code dynamically
        for name, path in self.modules.items():
            self._read(name, path)

    def _package_of(self, name: str) -> list[str]:
        is_package = self.modules[name].name == "__init__.py"
        return name.split(".") if is_package else name.split(".")[:-1]

    def _resolve(self, name: str, node: ast.AST) -> list[str]:
        """The dotted modules an import statement names (of this tree only)."""
        if isinstance(node, ast.Import):
            return [alias.name for alias in node.names]
        base = node.module.split(".") if node.module else []
        if node.level:
            package = self._package_of(name)
            base = package[:len(package) - node.level + 1] + base
        module = ".".join(base)
        return [f"{module}.{alias.name}" if f"{module}.{alias.name}" in self.modules
                else module for alias in node.names]

    def _read(self, name: str, path: Path) -> None:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        skipped = _typing_only(tree)
        aliases = {}  # local name -> the dotted importlib name it stands for
        for node in ast.walk(tree):
            if id(node) in skipped:
                continue
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for target in self._resolve(name, node):
                    self._add(name, target, node.lineno)
                if isinstance(node, ast.ImportFrom) and (node.module or "").startswith(
                        "importlib") and not node.level:
                    for alias in node.names:
                        aliases[alias.asname or alias.name] = f"{node.module}.{alias.name}"
            elif isinstance(node, (ast.Name, ast.Attribute)):
                dotted = _dotted(node)
                if dotted is None:
                    continue
                head, _, rest = dotted.partition(".")
                full = aliases[head] + (f".{rest}" if rest else "") if head in aliases \
                    else dotted
                if full == "__import__" or (full.startswith("importlib.") and not any(
                        full == allowed or full.startswith(allowed + ".")
                        for allowed in LOOKUPS) and not self._prefix_of_lookup(full)):
                    self.loaders.setdefault(name, []).append(node.lineno)

    @staticmethod
    def _prefix_of_lookup(full: str) -> bool:
        """``importlib.util`` inside ``importlib.util.find_spec`` (the walk sees both)."""
        return any(allowed.startswith(full + ".") for allowed in LOOKUPS)

    def _add(self, source: str, target: str, line: int) -> None:
        if target.split(".")[0] != self.root:
            return
        if target not in self.modules:
            self.problems.append(Problem(source, line, f"imports {target}, which is not a "
                                                       "module of the package"))
            return
        if target != source:
            self.imports.append(Import(source, target, line))

    def edges(self) -> dict[str, set[str]]:
        graph = {name: set() for name in self.modules}
        for edge in self.imports:
            graph[edge.source].add(edge.target)
        return graph

    def cycles(self) -> list[list[str]]:
        """The strongly connected groups of more than one module (Tarjan's algorithm)."""
        graph, index, low, stack, on_stack, found = self.edges(), {}, {}, [], set(), []

        def visit(node: str) -> None:
            index[node] = low[node] = len(index)
            stack.append(node)
            on_stack.add(node)
            for successor in sorted(graph[node]):
                if successor not in index:
                    visit(successor)
                    low[node] = min(low[node], low[successor])
                elif successor in on_stack:
                    low[node] = min(low[node], index[successor])
            if low[node] == index[node]:
                group = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    group.append(member)
                    if member == node:
                        break
                if len(group) > 1:
                    found.append(sorted(group))

        for node in sorted(graph):
            if node not in index:
                visit(node)
        return found
