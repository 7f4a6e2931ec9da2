"""The class loader on a temporary tree: files, folders, package.mdl, within, imports, search order
(own folder -> MDLPATH -> --path -> stdlib) and the parse cache."""
from __future__ import annotations

import io
import os
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest

import mdlsim.dsl.loader
from mdlsim.compiler.cli import main
from mdlsim.dsl.diagnostics import MdlError
from mdlsim.dsl.loader import Loader
from mdlsim.stdlib import MDL_ROOT

from .helpers import write


@pytest.fixture
def lib(tmp_path, monkeypatch):
    """A library root ``lib/`` holding package A as a folder:

    A/package.mdl (package A, constant k), A/B/package.mdl, A/B/C.mdl (model C),
    A/D.mdl (package D stored in one file, with nested model E), X/Y.mdl (folder X without package.mdl).
    """
    monkeypatch.delenv("MDLPATH", raising=False)
    root = tmp_path / "lib"
    write(root, "A/package.mdl", """
        package A "top package"
          constant Real k = 2;
        end A;
        """)
    write(root, "A/B/package.mdl", """
        within A;
        package B
        end B;
        """)
    write(root, "A/B/C.mdl", """
        within A.B;
        model C
          parameter Real c = 1;
          Real x;
        equation
          x = c;
        end C;
        """)
    write(root, "A/D.mdl", """
        within A;
        package D
          model E
            Real e;
          equation
            e = 1;
          end E;
          model F
            E inner_e "the sibling E, found lexically";
          end F;
        end D;
        """)
    write(root, "X/Y.mdl", """
        within X;
        model Y
        end Y;
        """)
    return root


def user_model(folder: Path, body: str, name: str = "U") -> Path:
    return write(folder, f"{name}.mdl", f"model {name}\n{body}\nend {name};\n")


def resolve(loader: Loader, path: Path, name: str):
    (top,) = loader.load_file(path)
    return loader.lookup(name, top.inner_scope)


def test_dotted_names_map_to_files_folders_and_nested_classes(lib, tmp_path):
    loader = Loader(paths=[lib], use_mdlpath=False)
    user = user_model(tmp_path / "work", "")
    c = resolve(loader, user, "A.B.C")
    assert (c.name, c.cls.kind, Path(c.file)) == ("A.B.C", "model", lib / "A/B/C.mdl")
    e = resolve(loader, user, "A.D.E")
    assert (e.name, e.cls.kind, Path(e.file)) == ("A.D.E", "model", lib / "A/D.mdl")
    a = resolve(loader, user, "A")
    assert (a.name, a.cls.kind, a.cls.description, Path(a.file)) == ("A", "package", "top package",
                                                                      lib / "A/package.mdl")
    b = resolve(loader, user, "A.B")
    assert (b.name, Path(b.file)) == ("A.B", lib / "A/B/package.mdl")
    x = resolve(loader, user, "X")                       # a folder without package.mdl is a package too
    assert (x.name, x.cls.kind) == ("X", "package")
    assert resolve(loader, user, "X.Y").name == "X.Y"
    assert loader.try_lookup("A.D.Nope", loader.load_file(user)[0].inner_scope) is None


def test_names_inside_a_class_are_found_lexically(lib):
    loader = Loader(paths=[lib], use_mdlpath=False)
    f = resolve(loader, lib / "A/D.mdl", "A.D.F")
    assert loader.lookup("E", f.inner_scope).name == "A.D.E"          # sibling in the same package
    assert loader.lookup("B.C", f.inner_scope).name == "A.B.C"        # via the enclosing package A


def test_within_makes_the_package_root_visible(lib, tmp_path):
    # C.mdl is checked directly: its within clause puts lib/ on the path, so A.D.E is found
    loader = Loader(use_mdlpath=False, stdlib_root=tmp_path / "nostdlib")
    (c,) = loader.load_file(lib / "A/B/C.mdl")
    assert c.name == "A.B.C" and c.package == "A.B"
    assert loader.lookup("A.D.E", c.inner_scope).file == str(lib / "A/D.mdl")


def test_imports_single_wildcard_and_alias(lib, tmp_path):
    loader = Loader(paths=[lib], use_mdlpath=False)
    user = write(tmp_path / "work", "U.mdl", """
        model U
          import A.B.C;
          import A.D.*;
          import AB = A.B;
          C c1;
          E e1;
          AB.C c2;
        end U;
        """)
    (top,) = loader.load_file(user)
    scope = top.inner_scope
    assert loader.lookup("C", scope).name == "A.B.C"
    assert loader.lookup("E", scope).name == "A.D.E"
    assert loader.lookup("F", scope).name == "A.D.F"
    assert loader.lookup("AB.C", scope).name == "A.B.C"
    with pytest.raises(MdlError) as info:
        loader.lookup("AB.Cc", scope)
    assert info.value.diagnostics[0].message == \
        "unknown class 'AB.Cc': 'A.B' has no class 'Cc' (did you mean 'C'?)"
    code = run_check(user, "--path", str(lib))
    assert code == (0, "", f"{user}: ok (model U)\n")


def run_check(*args) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(["check", *map(str, args)])
    return code, err.getvalue(), out.getvalue()


def shared(root: Path, where: str) -> None:
    write(root, "Shared.mdl", f'model Shared "{where}"\nend Shared;\n')


def test_search_order_own_folder_mdlpath_path_stdlib(tmp_path, monkeypatch):
    own, env1, env2, opt, std = (tmp_path / n for n in ("own", "env1", "env2", "opt", "std"))
    for root, where in ((own, "own"), (env1, "env1"), (env2, "env2"), (opt, "opt"), (std, "std")):
        shared(root, where)
    user = user_model(own, "  Shared s;")
    monkeypatch.setenv("MDLPATH", os.pathsep.join([str(env1), str(env2)]))

    def found() -> str:
        loader = Loader(paths=[opt], stdlib_root=std)
        return resolve(loader, user, "Shared").cls.description

    assert found() == "own"
    (own / "Shared.mdl").unlink()
    assert found() == "env1"
    (env1 / "Shared.mdl").unlink()
    assert found() == "env2"
    (env2 / "Shared.mdl").unlink()
    assert found() == "opt"
    (opt / "Shared.mdl").unlink()
    assert found() == "std"
    (std / "Shared.mdl").unlink()
    loader = Loader(paths=[opt], stdlib_root=std)
    with pytest.raises(MdlError) as info:
        resolve(loader, user, "Shared")
    assert info.value.diagnostics[0].message == "unknown class 'Shared'"


def test_the_shipped_stdlib_is_searched_last(tmp_path, monkeypatch):
    monkeypatch.delenv("MDLPATH", raising=False)
    user = user_model(tmp_path, "  import Powertrain.Functions.throttleFlow;")
    loader = Loader(stdlib_root=MDL_ROOT)
    f = resolve(loader, user, "throttleFlow")
    assert f.name == "Powertrain.Functions.throttleFlow" and f.cls.kind == "function"
    assert Path(f.file).parts[-4:] == ("stdlib", "Powertrain", "Functions", "throttleFlow.mdl")
    # a package of the same name in the own folder hides the shipped one (no merging of packages)
    write(tmp_path, "Powertrain/package.mdl", "package Powertrain\nend Powertrain;\n")
    scope = loader.load_file(user)[0].inner_scope
    assert Loader(stdlib_root=MDL_ROOT).try_lookup("Powertrain.Functions", scope) is None


def test_within_clause_must_match_where_the_file_is(lib, tmp_path):
    write(lib, "A/B/Wrong.mdl", "within A.Q;\nmodel Wrong\nend Wrong;\n")
    loader = Loader(paths=[lib], use_mdlpath=False)
    user = user_model(tmp_path / "work", "")
    with pytest.raises(MdlError) as info:
        resolve(loader, user, "A.B.Wrong")
    d = info.value.diagnostics[0]
    assert d.message == ("the file says 'within A.Q;' but it is found as class 'A.B.Wrong' here; "
                         "write 'within A.B;'")
    assert d.file == str(lib / "A/B/Wrong.mdl")


def test_parse_cache(tmp_path, monkeypatch):
    calls = []
    real = mdlsim.dsl.loader.parse_file
    monkeypatch.setattr(mdlsim.dsl.loader, "parse_file", lambda p: calls.append(Path(p).name) or real(p))
    path = write(tmp_path, "M.mdl", "model M\n  Real x;\nequation\n  x = 1;\nend M;\n")
    loader = Loader(use_mdlpath=False)
    first = loader.parse(path)
    monkeypatch.chdir(tmp_path)
    assert loader.parse(path) is first and loader.parse("M.mdl") is first
    assert calls == ["M.mdl"]                               # unchanged: parsed once
    path.write_text("model M\n  Real y;\nequation\n  y = 2;\nend M;\n", encoding="utf-8")
    stat = path.stat()
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000))
    second = loader.parse(path)
    assert calls == ["M.mdl", "M.mdl"]                      # changed: parsed again
    assert second is not first and second.classes[0].components[0].name == "y"
    assert loader.parse(path) is second and len(calls) == 2


def test_a_file_must_hold_the_class_it_is_named_after(tmp_path, monkeypatch):
    monkeypatch.delenv("MDLPATH", raising=False)
    write(tmp_path, "Foo.mdl", "model Bar\nend Bar;\n")
    user = user_model(tmp_path, "  Foo f;")
    code, err, out = run_check(user)
    assert code == 1
    assert err.splitlines() == [
        f"{tmp_path / 'Foo.mdl'}: error: the file is where class 'Foo' would be, but it defines 'Bar'; "
        "a file holds the class it is named after",
        f"  (while looking up 'Foo' for {user}:2:3)",
        "1 error in 1 file"]
