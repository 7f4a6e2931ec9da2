"""Resolve dotted class names to classes in files, as docs/language.md says (and as Modelica does).

``Powertrain.Engine.IntakeManifold`` is ``<root>/Powertrain/Engine/IntakeManifold.mdl``, or a class
of that name nested in ``<root>/Powertrain/Engine.mdl`` or ``<root>/Powertrain/Engine/package.mdl``.
Roots are searched in order: the referencing file's own folder (and the package root its
``within`` clause implies), each entry of ``MDLPATH``, each ``--path``, then the library root the
caller gives (the compiler gives the shipped ``stdlib/``). Inside a class, names are first looked
up lexically (nested classes and imports of the class and its enclosing classes, then the
enclosing packages), as in Modelica.
"""
from __future__ import annotations

import os
import threading
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterable

from . import ast
from .diagnostics import Diagnostic, MdlError, suggest
from .parser import parse_file
from .subset import pending_errors, subset_errors

BUILTIN_TYPES = ("Real", "Integer", "Boolean", "String")


@dataclass(frozen=True)
class Scope:
    """Where the names used inside a class are looked up."""

    package: str                                # fully qualified name of the enclosing package
    file: str                                   # the file the class is written in
    roots: tuple[Path, ...]                     # own folder (+ within root) first
    enclosing: tuple["ResolvedClass", ...] = ()  # enclosing classes in the same file, outermost first


@dataclass(frozen=True)
class ResolvedClass:
    """A class found by the loader: its fully qualified name, definition and inner scope."""

    name: str
    cls: ast.ClassDef
    file: str
    package: str                                # qualified name of the package it sits in
    roots: tuple[Path, ...] = field(compare=False, default=())
    enclosing: tuple["ResolvedClass", ...] = field(compare=False, default=())

    @property
    def inner_scope(self) -> Scope:
        """The scope for names used inside this class."""
        return Scope(self.name, self.file, self.roots, self.enclosing + (self,))

    @property
    def is_builtin(self) -> bool:
        return self.file == "<builtin>"


def builtin(name: str) -> ResolvedClass:
    return ResolvedClass(name, ast.ClassDef(kind="type", name=name), "<builtin>", "")


def _mdlpath_entries() -> list[Path]:
    raw = os.environ.get("MDLPATH", "")
    return [Path(p) for p in raw.split(os.pathsep) if p.strip()]


class Loader:
    """Finds, parses (once, cached by modification time) and resolves classes.

    ``paths`` are the roots searched after ``MDLPATH`` (``--path``); ``stdlib_root``, the folder of
    the shipped ``.mdl`` library, is searched last (None: no library).
    """

    def __init__(self, paths: Iterable[str | Path] = (), use_mdlpath: bool = True,
                 stdlib_root: Path | None = None):
        self.extra_roots = [Path(p) for p in paths]
        self.use_mdlpath = use_mdlpath
        self.stdlib_root = stdlib_root
        self._files: dict[str, tuple[tuple[int, int], ast.StoredDefinition]] = {}
        #: imports already reported as unknown (file, line, column): names through them are not reported again
        self._broken_imports: set[tuple[str, int, int]] = set()
        self._lock = threading.Lock()

    # ----------------------------------------------------------------- files
    def global_roots(self) -> list[Path]:
        library = [self.stdlib_root] if self.stdlib_root is not None else []
        return (_mdlpath_entries() if self.use_mdlpath else []) + self.extra_roots + library

    def parse(self, path: str | Path) -> ast.StoredDefinition:
        """Parse a file, from the cache when it has not changed since; raise ``MdlError`` when it
        does not parse or holds what the .mdl language leaves out (``subset_errors``)."""
        path = Path(path)
        key = str(path.resolve())
        try:
            st = path.stat()
            stamp = (st.st_mtime_ns, st.st_size)
        except OSError as exc:
            raise MdlError(Diagnostic(f"cannot read the file: {exc.strerror}", file=str(path))) from None
        with self._lock:
            hit = self._files.get(key)
            if hit is not None and hit[0] == stamp:
                return hit[1]
        tree = parse_file(path)
        errors = subset_errors(tree) + pending_errors(tree)
        if errors:
            raise MdlError(errors)
        with self._lock:
            self._files[key] = (stamp, tree)
        return tree

    def load_file(self, path: str | Path) -> list[ResolvedClass]:
        """The top-level classes of a file, resolved with the scope the file implies."""
        path = Path(path)
        tree = self.parse(path)
        package = tree.within or ""
        if package:
            # within A.B: the file is A/B/Name.mdl (or A/B/Name/package.mdl) under some root
            folders = path.resolve().parent.parts[:-1 if path.name == "package.mdl" else None]
            parts = tuple(package.split("."))
            if folders[-len(parts):] != parts:
                raise MdlError(Diagnostic(
                    f"the file says 'within {package};' but is not in the folder {'/'.join(parts)}/ "
                    "of that package", file=str(path)))
        roots = self._file_roots(path, package)
        return [ResolvedClass(_join(package, c.name), c, str(path), package, roots) for c in tree.classes]

    def _file_roots(self, path: Path, package: str) -> tuple[Path, ...]:
        folder = path.resolve().parent
        roots = [folder]
        if package:
            depth = len(package.split("."))
            top = folder
            for _ in range(depth):
                top = top.parent
            if top not in roots:
                roots.append(top)
        return tuple(roots)

    # ----------------------------------------------------------------- lookup
    def lookup(self, name: str, scope: Scope, span: ast.Span | None = None) -> ResolvedClass:
        """Resolve the (possibly dotted) class name ``name`` used in ``scope``."""
        if name in BUILTIN_TYPES:
            return builtin(name)
        try:
            found = self.try_lookup(name, scope)
        except MdlError as err:             # a broken library file: say where it was needed
            if span is None or span.line <= 0:
                raise
            raise MdlError(replace(d, notes=d.notes + (f"(while looking up '{name}' for {span})",))
                           for d in err.diagnostics) from None
        if found is not None:
            return found
        first = name.partition(".")[0]
        for outer in scope.enclosing:
            for imp in outer.cls.imports:
                if _import_key(outer.file, imp) in self._broken_imports and (imp.local_name == first or imp.wildcard):
                    raise MdlError(())          # the import itself is the error, and was reported
        raise MdlError(Diagnostic(self._unknown_message(name, scope), span, file=scope.file))

    def try_lookup(self, name: str, scope: Scope) -> ResolvedClass | None:
        if name in BUILTIN_TYPES:
            return builtin(name)
        first, _, rest = name.partition(".")
        # 1. lexical: nested classes and imports of the enclosing classes, innermost first
        for outer in reversed(scope.enclosing):
            nested = outer.cls.nested(first)
            if nested is not None:
                hit = ResolvedClass(_join(outer.name, first), nested, outer.file, outer.name, outer.roots,
                                    outer.enclosing + (outer,))
                return self._descend(hit, rest) if rest else hit
            for imp in outer.cls.imports:
                target = self._via_import(imp, first, scope)
                if target is not None:
                    return self._descend(target, rest) if rest else target
        # 2. the enclosing packages, innermost first, then the top level
        prefix = scope.package
        while True:
            hit = self._global(_join(prefix, name), scope.roots)
            if hit is not None:
                return hit
            if not prefix:
                break
            prefix = prefix.rpartition(".")[0]
        return None

    def check_import(self, imp: ast.Import, scope: Scope) -> str | None:
        """What is wrong with an import (its target is unknown, or a wildcard's is not a package)."""
        target = self._global(imp.path, scope.roots)
        if target is None:
            self._broken_imports.add(_import_key(scope.file, imp))
            top = Scope("", scope.file, scope.roots)       # import names are fully qualified
            return self._unknown_message(imp.path, top, f"cannot import '{imp.path}'")
        if imp.wildcard and target.cls.kind != "package":
            return f"'import {imp.path}.*' needs a package, but '{imp.path}' is a {target.cls.kind}"
        return None

    def _via_import(self, imp: ast.Import, first: str, scope: Scope) -> ResolvedClass | None:
        if imp.wildcard:
            return self._global(f"{imp.path}.{first}", scope.roots)
        if imp.local_name == first:
            return self._global(imp.path, scope.roots)
        return None

    def _descend(self, cls: ResolvedClass, rest: str) -> ResolvedClass | None:
        """The class ``rest`` (dotted) inside ``cls``: nested in it, or, for a package stored as a
        folder, a file or folder in it."""
        for part in rest.split("."):
            nested = cls.cls.nested(part)
            if nested is not None:
                cls = ResolvedClass(_join(cls.name, part), nested, cls.file, cls.name, cls.roots,
                                    cls.enclosing + (cls,))
                continue
            folder = _package_folder(cls)
            sub = self._entity(folder, part, cls.name) if folder is not None else None
            if sub is None:
                return None
            cls = sub
        return cls

    def _global(self, qualified: str, local_roots: tuple[Path, ...] = ()) -> ResolvedClass | None:
        """A fully qualified name, searched in the local roots then the global ones; the first root
        that holds its top-level package decides (packages are not merged across roots)."""
        first, _, rest = qualified.partition(".")
        roots = list(local_roots) + [r for r in self.global_roots() if r not in local_roots]
        for root in roots:
            top = self._entity(root, first, "")
            if top is not None:
                return self._descend(top, rest) if rest else top
        return None

    def _entity(self, folder: Path, name: str, package: str) -> ResolvedClass | None:
        """The class ``name`` stored in ``folder``: ``name.mdl``, or the package folder ``name/``
        (described by its ``package.mdl`` when there is one)."""
        file = folder / f"{name}.mdl"
        if file.is_file():
            return self._class_in_file(file, name, package)
        pkg_dir = folder / name
        if pkg_dir.is_dir():
            pkg_file = pkg_dir / "package.mdl"
            if pkg_file.is_file():
                return self._class_in_file(pkg_file, name, package)
            return ResolvedClass(_join(package, name), ast.ClassDef(kind="package", name=name),
                                 str(pkg_dir), package, (folder,))
        return None

    def _class_in_file(self, file: Path, name: str, package: str) -> ResolvedClass | None:
        tree = self.parse(file)
        for cls in tree.classes:
            if cls.name == name:
                if tree.within is not None and tree.within != package:
                    where = f"'within {package};'" if package else "no within clause (or 'within;')"
                    raise MdlError(Diagnostic(
                        f"the file says 'within {tree.within};' but it is found as class "
                        f"'{_join(package, name)}' here; write {where}", file=str(file)))
                return ResolvedClass(_join(package, name), cls, str(file), package,
                                     self._file_roots(file, package))
        if tree.classes:
            found = ", ".join(f"'{c.name}'" for c in tree.classes)
            raise MdlError(Diagnostic(f"the file is where class '{_join(package, name)}' would be, but it "
                                      f"defines {found}; a file holds the class it is named after",
                                      file=str(file)))
        return None

    # ----------------------------------------------------------------- diagnostics
    def candidates(self, scope: Scope, dotted_prefix: str = "") -> set[str]:
        """Class names visible under ``dotted_prefix`` (for 'did you mean' suggestions)."""
        names: set[str] = set()
        if not dotted_prefix:
            names.update(BUILTIN_TYPES)
            for outer in scope.enclosing:
                names.update(c.name for c in outer.cls.classes)
                names.update(i.local_name for i in outer.cls.imports if i.local_name)
        roots = list(scope.roots) + self.global_roots()
        packages = [dotted_prefix] if dotted_prefix else [""]
        if not dotted_prefix and scope.package:
            pkg = scope.package
            while pkg:
                packages.append(pkg)
                pkg = pkg.rpartition(".")[0]
        for pkg in packages:
            for root in roots:
                folder = root.joinpath(*pkg.split(".")) if pkg else root
                if folder.is_dir():
                    for entry in folder.iterdir():
                        if entry.suffix == ".mdl" and entry.stem != "package":
                            names.add(entry.stem)
                        elif entry.is_dir() and not entry.name.startswith((".", "_")):
                            names.add(entry.name)
            if pkg:
                hit = self._global(pkg, scope.roots)
                if hit is not None:
                    names.update(c.name for c in hit.cls.classes)
        return names

    def _unknown_message(self, name: str, scope: Scope, lead: str | None = None) -> str:
        """'unknown class ...', saying which part of a dotted name is wrong, with a suggestion."""
        parts = name.split(".")
        # find the longest prefix that resolves, to say which part is wrong
        for k in range(len(parts) - 1, 0, -1):
            prefix = ".".join(parts[:k])
            hit = self.try_lookup(prefix, scope)
            if hit is not None:
                bad = parts[k]
                pool = {c.name for c in hit.cls.classes} | self.candidates(scope, hit.name)
                return f"{lead or f'unknown class {name!r}'}: '{hit.name}' has no class '{bad}'{suggest(bad, pool)}"
        hint = suggest(parts[0], self.candidates(scope))
        if not hint and len(parts) == 1:                  # 'equations' for 'equation', ...
            from .syntax_errors import KEYWORDS_OF_ITEMS
            keyword = suggest(name.lower(), KEYWORDS_OF_ITEMS)
            hint = keyword.replace("did you mean '", "did you mean the keyword '")
        if lead:
            return f"{lead}: there is no class '{parts[0]}'{hint}"
        return f"unknown class '{name}'{hint}"


def _package_folder(cls: ResolvedClass) -> Path | None:
    """The folder of a package stored as a folder (``P/`` or ``P/package.mdl``), else None."""
    if cls.cls.kind != "package" or cls.enclosing:
        return None
    path = Path(cls.file)
    if path.name == "package.mdl":
        return path.parent
    if path.is_dir():
        return path
    return None


def _import_key(file: str, imp: ast.Import) -> tuple[str, int, int]:
    """An import, told apart from the others by its file and place."""
    return file, imp.span.line, imp.span.column


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name
