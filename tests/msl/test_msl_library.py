"""The shipped Modelica subset passes mdlc check file by file, and follows the library's
conventions: a within clause that matches the folder, one class per file named like it, a
description on every class and element."""
from __future__ import annotations

import contextlib
import io
from pathlib import Path

import pytest

from mdlsim.compiler import cli
from mdlsim.dsl.parser import parse_file
from mdlsim.stdlib import MDL_ROOT

LIBRARY = Path(MDL_ROOT) / "Modelica"
FILES = sorted(LIBRARY.rglob("*.mdl")) + [Path(MDL_ROOT) / "StateSelect.mdl"]


def _rel(p: Path) -> str:
    return str(p.relative_to(MDL_ROOT))


@pytest.mark.parametrize("path", FILES, ids=_rel)
def test_mdlc_check_passes(path):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = cli.main(["check", str(path)])
    assert status == 0, err.getvalue()


def _classes(cls):
    yield cls
    for nested in cls.classes:
        yield from _classes(nested)


@pytest.mark.parametrize("path", FILES, ids=_rel)
def test_file_conventions(path):
    tree = parse_file(path)
    assert len(tree.classes) == 1
    cls = tree.classes[0]
    folder = path.parent.relative_to(MDL_ROOT)
    if path.name == "package.mdl":
        assert cls.name == path.parent.name and cls.kind == "package"
        expected_within = ".".join(folder.parts[:-1]) or None
    else:
        assert cls.name == path.stem
        expected_within = ".".join(folder.parts) or None
    assert (tree.within or None) == expected_within
    problems = [f"class {c.name} has no description" for c in _classes(cls) if not c.description.strip()]
    problems += [f"{c.name}.{comp.name} has no description" for c in _classes(cls) for comp in c.components
                 if not comp.description.strip()]
    assert not problems, problems
