"""Resolve dotted class names to classes in files, as docs/language.md says (and as Modelica does).

``Powertrain.Engine.IntakeManifold`` is ``<root>/Powertrain/Engine/IntakeManifold.mdl``, or a class
of that name nested in ``<root>/Powertrain/Engine.mdl`` or ``<root>/Powertrain/Engine/package.mdl``.
Roots are searched in order: the referencing file's own folder (and the package root its
``within`` clause implies), each entry of ``MDLPATH``, each ``--path``, then the library root the
caller gives (the compiler gives the shipped ``stdlib/``). Inside a class, a name is looked up as
Modelica's chapter 5 says: in the class and its enclosing classes, innermost first (their nested
classes, inherited ones included, and their imports; an ``encapsulated`` class ends this walk),
then among the classes the file defines at its top level (several classes may share a file, and a
package file may name itself by its full name), then in the enclosing packages, then on the roots.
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
#: the top-level package of the shipped subset of the Modelica Standard Library, and where it is described
MODELICA = "Modelica"
SUBSET_DOC = "see docs/language.md, 'The Modelica subset'"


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
        #: file -> (its modification time and size, its top-level classes by name)
        self._tops: dict[str, tuple[tuple[int, int], dict[str, ResolvedClass]]] = {}
        #: (file, package) -> the roots of the file (``_file_roots``)
        self._roots: dict[tuple[str, str], tuple[Path, ...]] = {}
        #: (class, name) -> the class of that name it inherits (None: none)
        self._inherited: dict[tuple[str, str, str], ResolvedClass | None] = {}
        self._resolving: set[str] = set()           # classes whose base classes are being looked up
        #: places a class was looked for and not found (``X.mdl``, ``X/``): a file made there
        #: later would be found first, so a compile depends on their absence as on the files read
        self._absent: set[str] = set()
        #: (package, roots, file) -> the imports of that enclosing package (``_imported_by``)
        self._package_imports: dict[tuple[str, tuple[Path, ...], str], tuple[ast.Import, ...]] = {}
        #: user roots -> their folders 'Modelica' (``_user_modelica_folders``)
        self._modelica_folders: dict[tuple[Path, ...], list[Path]] = {}
        self._lock = threading.Lock()

    # ----------------------------------------------------------------- files
    def files_read(self) -> list[str]:
        """Every file parsed so far, and every place a class was looked for in vain (the
        dependencies of what was loaded: a change of any, or a new file at one, changes it)."""
        with self._lock:
            return sorted(set(self._files) | self._absent)

    def _note_absent(self, *places: Path) -> None:
        with self._lock:
            self._absent.update(str(p.resolve()) for p in places)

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
        tree = _short_builtin_types(parse_file(path))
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
        return list(self._top_classes(path).values())

    def _top_classes(self, path: str | Path) -> dict[str, ResolvedClass]:
        """The classes a file defines at its top level, by name (in the package of its ``within``);
        looked up once per version of the file (its modification time and size)."""
        st = os.stat(path)
        stamp = (st.st_mtime_ns, st.st_size)
        known = self._tops.get(str(path))
        if known is not None and known[0] == stamp:
            return known[1]
        tree = self.parse(path)
        package = tree.within or ""
        roots = self._file_roots(Path(path), package)
        tops = {c.name: ResolvedClass(_join(package, c.name), c, str(path), package, roots) for c in tree.classes}
        self._tops[str(path)] = (stamp, tops)
        return tops

    def _file_classes(self, file: str) -> dict[str, ResolvedClass]:
        """The top-level classes of ``file`` when it is a .mdl file ({} for a package folder)."""
        if not file.endswith(".mdl"):
            return {}
        try:
            return self._top_classes(file)
        except OSError:
            return {}

    def find_class(self, path: str | Path, name: str | None) -> ResolvedClass:
        """The class ``name`` of a file (dotted for a nested class, with or without the package of
        the file's ``within``); its first top-level class when ``name`` is None."""
        tops = self._top_classes(path)
        if not tops:
            raise MdlError(Diagnostic("the file defines no class", file=str(path)))
        if name is None:
            return _default_class(path, tops)
        first = next(iter(tops.values()))
        if first.package and name.startswith(first.package + "."):
            name = name[len(first.package) + 1:]
        head, _, rest = name.partition(".")
        top = tops.get(head)
        found = self._descend(top, rest) if top is not None and rest else top
        if found is None:
            pool = [n for rc in tops.values() for n in _nested_names(rc.cls, rc.cls.name)]
            raise MdlError(Diagnostic(f"no class '{name}' in this file{suggest(name, pool)}", file=str(path)))
        return found

    def _file_roots(self, path: Path, package: str) -> tuple[Path, ...]:
        """The file's own folder, then the root of the package its ``within`` names."""
        key = (str(path), package)
        if key not in self._roots:
            self._roots[key] = self._roots_of(path, package)
        return self._roots[key]

    @staticmethod
    def _roots_of(path: Path, package: str) -> tuple[Path, ...]:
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
        # an encapsulated class sees, beyond itself and the classes it is nested in, only the top level
        sealed = any(c.cls.encapsulated for c in scope.enclosing)
        hit = self._lexical(first, scope)
        if hit is None and not (sealed and scope.enclosing[0].package):
            hit = self._in_file(first, scope.file)
        if hit is not None:
            return self._descend(hit, rest) if rest else hit
        # the enclosing packages, innermost first, then the top level
        prefix = "" if sealed else scope.package
        while True:
            hit = self._global(_join(prefix, name), scope.roots, scope.file)
            if hit is None and prefix:
                hit = self._imported_by(prefix, first, scope)
                hit = self._descend(hit, rest) if hit is not None and rest else hit
            if hit is not None:
                return hit
            if not prefix:
                break
            prefix = prefix.rpartition(".")[0]
        return None

    def _imported_by(self, package: str, first: str, scope: Scope) -> ResolvedClass | None:
        """``first`` through an import of the enclosing package ``package`` (the MSL's
        ``import Modelica.Units.SI;`` of ``Modelica.Mechanics`` gives its examples ``SI``)."""
        key = (package, scope.roots, scope.file)
        imports = self._package_imports.get(key)
        if imports is None:
            owner = self._global(package, scope.roots, scope.file)
            imports = owner.cls.imports if owner is not None and not owner.is_builtin else ()
            self._package_imports[key] = imports
        for imp in imports:
            target = self._via_import(imp, first, scope)
            if target is not None:
                return target
        return None

    def _lexical(self, first: str, scope: Scope) -> ResolvedClass | None:
        """``first`` in the enclosing classes, innermost first: a nested class (its own or
        inherited) or an import; the walk ends at an encapsulated class."""
        for outer in reversed(scope.enclosing):
            nested = outer.cls.nested(first)
            if nested is not None:
                return ResolvedClass(_join(outer.name, first), nested, outer.file, outer.name, outer.roots,
                                     outer.enclosing + (outer,))
            for imp in outer.cls.imports:
                target = self._via_import(imp, first, scope)
                if target is not None:
                    return target
            inherited = self._inherited_class(outer, first)
            if inherited is not None:
                return inherited
            if outer.cls.encapsulated:
                break
        return None

    def _in_file(self, first: str, file: str) -> ResolvedClass | None:
        """The class ``first`` defined at the top level of ``file`` (a .mdl file), if any."""
        return self._file_classes(file).get(first)

    def _inherited_class(self, cls: ResolvedClass, name: str) -> ResolvedClass | None:
        """The class ``name`` that ``cls`` inherits from a base class (nested in it or inherited by
        it), looked up once per class; the base classes are looked up without it (Modelica 5.6.1)."""
        if not cls.cls.extends or cls.name in self._resolving:
            return None
        key = (cls.file, cls.name, name)
        if key in self._inherited:
            return self._inherited[key]
        found = None
        self._resolving.add(cls.name)
        try:
            for ext in cls.cls.extends:
                base = self.try_lookup(ext.base, cls.inner_scope)
                if base is None or base.is_builtin:
                    continue
                nested = base.cls.nested(name)
                found = ResolvedClass(_join(base.name, name), nested, base.file, base.name, base.roots,
                                      base.enclosing + (base,)) if nested is not None else \
                    self._inherited_class(base, name)
                if found is not None:
                    break
        finally:
            self._resolving.discard(cls.name)
        self._inherited[key] = found
        return found

    def check_import(self, imp: ast.Import, scope: Scope) -> str | None:
        """What is wrong with an import (its target is unknown, or a wildcard's is not a package)."""
        target = self._global(imp.path, scope.roots, scope.file)
        if target is None and not imp.wildcard and self.constant_of(imp.path, scope) is not None:
            return None                                 # import Modelica.Constants.pi;
        if target is None:
            self._broken_imports.add(_import_key(scope.file, imp))
            top = Scope("", scope.file, scope.roots)       # import names are fully qualified
            return self._unknown_message(imp.path, top, f"cannot import '{imp.path}'")
        if imp.wildcard and target.cls.kind != "package":
            return f"'import {imp.path}.*' needs a package, but '{imp.path}' is a {target.cls.kind}"
        return None

    def constant_of(self, qualified: str, scope: Scope) -> ast.Component | None:
        """The constant a fully qualified name such as ``Modelica.Constants.pi`` names (None: none)."""
        package, _, name = qualified.rpartition(".")
        owner = self._global(package, scope.roots, scope.file) if package else None
        comp = owner.cls.component(name) if owner is not None and not owner.is_builtin else None
        return comp if comp is not None and comp.variability == "constant" else None

    def _via_import(self, imp: ast.Import, first: str, scope: Scope) -> ResolvedClass | None:
        if imp.wildcard:
            return self._global(f"{imp.path}.{first}", scope.roots, scope.file)
        if imp.local_name == first:
            return self._global(imp.path, scope.roots, scope.file)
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
            if sub is None:                 # a class the package inherits (package SIunits extends SI)
                sub = self._inherited_class(cls, part)
            if sub is None:
                return None
            cls = sub
        return cls

    def _global(self, qualified: str, local_roots: tuple[Path, ...] = (), file: str = "") -> ResolvedClass | None:
        """A fully qualified name, searched among the top-level classes of ``file`` (of the package
        its ``within`` names), then in the local roots, then the global ones; the first root that
        holds its top-level package decides (packages are not merged across roots)."""
        first, _, rest = qualified.partition(".")
        if file:
            tops = self._file_classes(file)
            top = next(iter(tops.values()), None)
            package = top.package if top is not None else ""
            if package and qualified.startswith(package + "."):
                first, _, rest = qualified[len(package) + 1:].partition(".")
            elif package:
                first = ""
            hit = tops.get(first)
            if hit is not None:
                return self._descend(hit, rest) if rest else hit
            first, _, rest = qualified.partition(".")
        roots = list(local_roots) + [r for r in self.global_roots() if r not in local_roots]
        if first == MODELICA and self.stdlib_root is not None:
            return self._in_modelica(rest, [r for r in roots if r != self.stdlib_root])
        for root in roots:
            top = self._entity(root, first, "")
            if top is not None:
                return self._descend(top, rest) if rest else top
        return None

    def _in_modelica(self, rest: str, user_roots: list[Path]) -> ResolvedClass | None:
        """``Modelica.<rest>``: the shipped subset, which a user's folder ``Modelica`` (on any root)
        extends with the classes the subset does not have (``within Modelica.Mechanics.Rotational.
        Examples;``), but may not redefine: a user's file defining a class of the subset is an error."""
        cls = self._entity(self.stdlib_root, MODELICA, "")
        if cls is None:
            return None
        folders = self._user_modelica_folders(tuple(user_roots), cls)
        parts = rest.split(".") if rest else []
        for k, part in enumerate(parts):
            shipped = self._descend(cls, part)
            if shipped is None:         # a user's class, in the first user folder that has it
                user = next((hit for f in folders if (hit := self._entity(f, part, cls.name)) is not None), None)
                if user is None:
                    return None
                return self._descend(user, ".".join(parts[k + 1:])) if k + 1 < len(parts) else user
            self._refuse_redefinition(folders, part, shipped)
            folders = [f / part for f in folders if (f / part).is_dir()]
            cls = shipped
        return cls

    def _user_modelica_folders(self, user_roots: tuple[Path, ...], shipped: ResolvedClass) -> list[Path]:
        """The folders ``Modelica`` of ``user_roots`` (looked for once per loader: every name
        ``Modelica.X`` asks); an error when a root defines the class ``Modelica`` itself."""
        known = self._modelica_folders.get(user_roots)
        if known is None:
            self._refuse_redefinition(list(user_roots), MODELICA, shipped)
            known = [r / MODELICA for r in user_roots if (r / MODELICA).is_dir()]
            self._modelica_folders[user_roots] = known
        return known

    def _refuse_redefinition(self, folders: list[Path], name: str, shipped: ResolvedClass) -> None:
        """An error when a user's folder defines ``name``, a class of the shipped subset."""
        for folder in folders:
            for file in (folder / f"{name}.mdl", folder / name / "package.mdl"):
                if file.is_file():
                    raise MdlError(Diagnostic(
                        f"this file defines '{shipped.name}', a class of mdlsim's Modelica subset: a folder "
                        f"'{MODELICA}' of your own may add classes to the shipped {MODELICA} package (an "
                        "Examples package, say), but not redefine its classes; rename your package, or "
                        f"remove this file ({SUBSET_DOC})", file=str(file)))
            self._note_absent(folder / f"{name}.mdl", folder / name / "package.mdl")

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
            self._note_absent(file, pkg_file)
            return ResolvedClass(_join(package, name), ast.ClassDef(kind="package", name=name),
                                 str(pkg_dir), package, (folder,))
        self._note_absent(file, pkg_dir)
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
            names.update(self._file_classes(scope.file))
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
                hit = self._global(pkg, scope.roots, scope.file)
                if hit is not None:
                    names.update(c.name for c in hit.cls.classes)
        return names

    def outside_subset(self, name: str, scope: Scope) -> str | None:
        """For a dotted name into the shipped Modelica subset that names nothing there
        (``Modelica.Blocks.Tables.CombiTable1Ds``, or ``SI.Foo`` through an import): the message
        that says so; None for any other name."""
        parts = name.split(".")
        for k in range(len(parts) - 1, 0, -1):
            hit = self.try_lookup(".".join(parts[:k]), scope)
            if hit is not None:
                if not self.is_shipped(hit) or hit.name.partition(".")[0] != MODELICA:
                    return None             # (a user's class within Modelica: an unknown class of theirs)
                missing, bad = ".".join([hit.name] + parts[k:]), parts[k]
                pool = {c.name for c in hit.cls.classes} | {c.name for c in hit.cls.components} | \
                    self.candidates(scope, hit.name)
                hint = suggest(bad, pool) if k == len(parts) - 1 else ""      # a misspelt last name
                return f"'{missing}' is not in mdlsim's Modelica subset ({SUBSET_DOC}){hint}"
        return None

    def is_shipped(self, cls: ResolvedClass) -> bool:
        """Whether ``cls`` is a class of the shipped library."""
        return self.stdlib_root is not None and Path(cls.file).resolve().is_relative_to(self.stdlib_root.resolve())

    def _unknown_message(self, name: str, scope: Scope, lead: str | None = None) -> str:
        """'unknown class ...', saying which part of a dotted name is wrong, with a suggestion."""
        parts = name.split(".")
        subset = self.outside_subset(name, scope)
        if subset is not None:
            return f"{lead}: {subset}" if lead else subset
        # find the longest prefix that resolves, to say which part is wrong
        for k in range(len(parts) - 1, 0, -1):
            prefix = ".".join(parts[:k])
            hit = self.try_lookup(prefix, scope)
            if hit is not None:
                bad = parts[k]
                pool = {c.name for c in hit.cls.classes} | self.candidates(scope, hit.name)
                return f"{lead or f'unknown class {name!r}'}: '{hit.name}' has no class '{bad}'{suggest(bad, pool)}"
        if name == "Clock" and not lead:                   # Modelica's built-in type of clocks (chapter 16)
            return ("'Clock' is the type of clock variables of models (Clock c = Clock(0.1)); it is not supported "
                    "as a class here (docs/language.md, 'Clocked models')")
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


def _short_builtin_types(tree: ast.StoredDefinition) -> ast.StoredDefinition:
    """``tree`` with each type whose only content is an extends of a built-in type (``type Len
    extends Real(unit = "m"); end Len;``) written as the short class it is (``type Len = Real(unit
    = "m")``), which is how the passes read a type."""
    def short(cls: ast.ClassDef) -> ast.ClassDef:
        classes = tuple(short(c) for c in cls.classes)
        if (cls.kind == "type" and len(cls.extends) == 1 and cls.extends[0].base in BUILTIN_TYPES
                and not (cls.components or cls.classes or cls.equations or cls.initial_equations or cls.algorithms)):
            ext = cls.extends[0]
            return replace(cls, extends=(), short_base=ext.base, short_modifications=ext.modifications)
        return replace(cls, classes=classes) if classes != cls.classes else cls

    return replace(tree, classes=tuple(short(c) for c in tree.classes))


#: the kinds of class a run can simulate
RUNNABLE_KINDS = ("model", "block", "class")


def names_used(cls: ast.ClassDef) -> set[str]:
    """The last part of every class name ``cls`` and the classes nested in it use as a component's
    type or a base class."""
    used = {c.type_name.rpartition(".")[2] for c in cls.components}
    used |= {e.base.rpartition(".")[2] for e in cls.extends}
    for inner in cls.classes:
        used |= names_used(inner)
    return used


def _default_class(path, tops: dict[str, ResolvedClass]) -> ResolvedClass:
    """The class a file's run simulates when none is named: where the first top-level class is not
    a model (a connector, a component the others use: the classic circuit file starts with ``connector
    Pin``), the one model or block of the file that no other of its classes uses; else the first."""
    classes = list(tops.values())
    used = set().union(*(names_used(rc.cls) for rc in classes))
    roots = [rc for rc in classes if rc.cls.kind in RUNNABLE_KINDS and rc.cls.name not in used]
    if classes[0] in roots or not roots:
        return classes[0]
    if len(roots) == 1:
        return roots[0]
    names = ", ".join(rc.cls.name for rc in roots)
    raise MdlError(Diagnostic(f"this file defines several models that no other of its classes uses ({names}): "
                              "name the one to run with --model", file=str(path)))


def _nested_names(cls: ast.ClassDef, name: str) -> list[str]:
    """The dotted names of ``cls`` (named ``name``) and of the classes nested in it."""
    return [name] + [n for c in cls.classes for n in _nested_names(c, f"{name}.{c.name}")]


def _import_key(file: str, imp: ast.Import) -> tuple[str, int, int]:
    """An import, told apart from the others by its file and place."""
    return file, imp.span.line, imp.span.column


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name
