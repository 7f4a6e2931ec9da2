"""The layout the project keeps: no import cycle, no import against the layering, no import of
the folders by their bare names, no function over the length and parameter limits, and ruff clean.

Each check is first shown to find what it looks for on a small made-up case, so that a check that
could never fail does not pass for a clean project.
"""
from __future__ import annotations

import subprocess
import sys

from tests.layout import functions, imports
from tests.layout.imports import ROOT, Edge


def _edge(source: str, target: str) -> Edge:
    return Edge(source, target, 1, False)


def test_cycles_are_found_in_a_made_up_graph():
    found = [_edge("mdlsim.compiler.a", "mdlsim.compiler.b"), _edge("mdlsim.compiler.b", "mdlsim.compiler.c"),
             _edge("mdlsim.compiler.c", "mdlsim.compiler.a"), _edge("mdlsim.compiler.c", "mdlsim.dsl.ast")]
    assert imports.cycles(found) == [["mdlsim.compiler.a", "mdlsim.compiler.b", "mdlsim.compiler.c"]]


def test_upward_imports_are_found_in_a_made_up_graph():
    up = [_edge("mdlsim.dsl.loader", "mdlsim.stdlib"), _edge("mdlsim.stdlib.runtime.forward", "mdlsim.compiler.cache"),
          _edge("mdlsim.stdlib.sweep.run", "mdlsim.compiler.pipeline")]
    down = [_edge("mdlsim.compiler.flatten", "mdlsim.dsl.ast"),
            _edge("mdlsim.compiler.cli.check", "mdlsim.stdlib.sweep"),
            _edge("mdlsim.stdlib.sweep.run", "mdlsim.stdlib.runtime.forward")]
    assert imports.layering_violations(up + down) == up


def test_the_project_has_no_import_cycle():
    assert imports.cycles(imports.edges()) == []


def test_the_project_imports_only_down_the_layers():
    assert [f"{e.source} -> {e.target} (line {e.line})" for e in imports.layering_violations(imports.edges())] == []


def test_the_project_imports_its_folders_through_the_mdlsim_namespace():
    assert imports.bare_imports() == []


def test_the_function_census_sees_long_functions_and_many_parameters(tmp_path, monkeypatch):
    body = "\n".join(f"    x{i} = {i}" for i in range(functions.MAX_LINES + 5))
    source = f"def long(a, b, c, d, e, f, g, h):\n{body}\n    return x0\n\ndef short(a):\n    return a\n"
    (tmp_path / "made_up.py").write_text(source, encoding="utf-8")
    monkeypatch.setattr(functions, "sources", lambda: {"made_up": tmp_path / "made_up.py"})
    monkeypatch.setattr(functions, "ROOT", tmp_path)
    found = {f.where.rsplit(":", 1)[1]: f for f in functions.functions()}
    assert found["long"].lines == functions.MAX_LINES + 7 and found["long"].parameters == 8
    assert found["short"].lines == 2 and found["short"].parameters == 1


def _offenders() -> dict[str, list[str]]:
    found = functions.functions()
    return {
        "over the length limit": [f"{f.where} ({f.lines} lines)" for f in found if f.lines > functions.MAX_LINES],
        "long": [f"{f.where} ({f.lines} lines)" for f in found if f.lines > functions.LONG_LINES],
        "many parameters": [f"{f.where} ({f.parameters})" for f in found if f.parameters > functions.MAX_PARAMETERS],
    }


def test_no_function_is_over_the_length_limit():
    assert _offenders()["over the length limit"] == []


def test_only_a_handful_of_functions_are_long():
    long = _offenders()["long"]
    assert len(long) <= functions.MAX_LONG, long


def test_no_function_takes_more_than_seven_parameters():
    assert _offenders()["many parameters"] == []


def _ruff_findings() -> list[str]:
    """ruff (a test dependency) with the project's configuration in pyproject.toml, one finding a line."""
    run = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--output-format", "concise", "."],
                         capture_output=True, text=True, cwd=ROOT)
    assert run.returncode in (0, 1), run.stderr
    return [line for line in run.stdout.splitlines() if line.count(":") >= 3 and not line.startswith(" ")]


def test_ruff_is_clean():
    assert _ruff_findings() == []
