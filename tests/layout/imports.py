"""The project's import graph, read from the sources (every import statement, function-local ones
included; those under ``if TYPE_CHECKING:`` left out), and the layering it must keep.

Layers (docs/architecture.md): ``mdlsim.dsl`` imports nothing else of the project; the compiler's
passes import the front end, the runtime (to load what they generate) and the library's location;
the runtime (``mdlsim.stdlib.runtime``, with the leaf ``mdlsim.stdlib.common``) imports only itself;
the user tools (the rest of ``mdlsim.stdlib``) import the runtime; the command line imports anything.

Run as a script to print the cycles and the edges that break the layering.
"""
from __future__ import annotations

import ast
import sys
from dataclasses import dataclass
from pathlib import Path

from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

ROOT = Path(__file__).resolve().parents[2]
FOLDERS = ("dsl", "compiler", "stdlib", "models")

ALLOWED = {
    "dsl": {"dsl"},
    "compiler": {"dsl", "compiler", "runtime", "library"},
    "library": set(),
    "runtime": {"runtime"},
    "tools": {"tools", "runtime", "library"},
    "models": set(),
    "cli": {"dsl", "compiler", "runtime", "tools", "library", "cli"},
}


@dataclass(frozen=True)
class Edge:
    source: str
    target: str
    line: int
    local: bool          # inside a function


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(["mdlsim", *parts])


def layer(module: str) -> str:
    parts = module.split(".")
    if parts[1] == "compiler":
        return "cli" if len(parts) > 2 and parts[2] == "cli" else "compiler"
    if parts[1] == "stdlib":
        if len(parts) == 2:
            return "library"
        return "runtime" if parts[2] in ("runtime", "common") else "tools"
    return parts[1]


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(tree: ast.AST, module: str, is_package: bool):
    """(target, line, local) of every project import in ``tree``."""
    package = module if is_package else module.rpartition(".")[0]
    stack = [(tree, False)]
    while stack:
        node, local = stack.pop()
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                continue
            inner = local or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.Import):
                for alias in child.names:
                    yield alias.name, child.lineno, local
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:
                    up = package.split(".")[: len(package.split(".")) - (child.level - 1)]
                    base = ".".join(up + ([base] if base else []))
                for alias in child.names:     # a submodule where there is one, else the module itself
                    yield (f"{base}.{alias.name}" if base else alias.name), child.lineno, local
            stack.append((child, inner))


def sources() -> dict[str, Path]:
    return {module_name(p): p for f in FOLDERS for p in sorted((ROOT / f).rglob("*.py"))
            if "__pycache__" not in p.parts}


def edges() -> list[Edge]:
    """Project-internal import edges, each to the nearest module that exists."""
    modules = sources()
    found = set()
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for target, line, local in _imports(tree, name, path.name == "__init__.py"):
            while target and target not in modules:
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(Edge(name, target, line, local))
    return sorted(found, key=lambda e: (e.source, e.target, e.line))


def bare_imports() -> list[str]:
    """Imports of the folders by their bare names (``import dsl``): the namespace is ``mdlsim``."""
    out = []
    for name, path in sources().items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else []
            out += [f"{path.relative_to(ROOT)}:{node.lineno}: {n}" for n in names if n.split(".")[0] in FOLDERS]
    return out


def cycles(found: list[Edge]) -> list[list[str]]:
    """The strongly connected components of more than one module."""
    names = sorted({e.source for e in found} | {e.target for e in found})
    index = {n: i for i, n in enumerate(names)}
    rows = [index[e.source] for e in found]
    cols = [index[e.target] for e in found]
    graph = csr_matrix(([1] * len(rows), (rows, cols)), shape=(len(names), len(names)))
    _, labels = connected_components(graph, directed=True, connection="strong")
    groups: dict[int, list[str]] = {}
    for n, lab in zip(names, labels):
        groups.setdefault(int(lab), []).append(n)
    return sorted(g for g in groups.values() if len(g) > 1)


def layering_violations(found: list[Edge]) -> list[Edge]:
    return [e for e in found if layer(e.target) not in ALLOWED[layer(e.source)] | {layer(e.source)}]


def main() -> int:
    found = edges()
    cyc, bad, bare = cycles(found), layering_violations(found), bare_imports()
    local = [e for e in found if e.local]
    print(f"{len(found)} project-internal import edges, {len(local)} of them function-local")
    for c in cyc:
        print("cycle:", " <-> ".join(c))
    for e in bad:
        print(f"against the layering: {e.source} ({layer(e.source)}) -> {e.target} ({layer(e.target)}), line {e.line}")
    for b in bare:
        print("bare import:", b)
    return 1 if cyc or bad or bare else 0


if __name__ == "__main__":
    sys.exit(main())
