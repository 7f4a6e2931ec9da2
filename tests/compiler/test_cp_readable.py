"""Generated modules a user can read line by line (docs/architecture.md, "The generated-code
contract"): lines wrapped at ``layout.WIDTH`` without changing what they compute, reciprocals as
quotients, parameter aliases resolved to their root, each function reading only the arguments it
uses, and each equation's code naming the .mdl file and line it comes from."""
from __future__ import annotations

import ast
import functools
import math
import os
import random
import re
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp

from mdlsim.compiler.codegen.layout import WIDTH, constant, wrap, wrap_module
from mdlsim.compiler.codegen.names import Names
from mdlsim.compiler.codegen.printing import CompiledPrinter, Printer, ScalarPrinter
from mdlsim.compiler.pipeline import generate
from mdlsim.stdlib import MDL_ROOT
from mdlsim.stdlib import runtime as _rt

from .helpers import MODELS

x, y, z = sp.symbols("x y z", real=True)
POINTS = {"x": np.array([0.7, 1.3, -2.1]), "y": np.array([1.1, 0.4, 3.0]), "z": np.array([0.9, -2.2, 0.35])}


def _names() -> Names:
    names = Names()
    for s in (x, y, z):
        names.add(s.name)
    return names


def _evaluate(code: str, names: Names, scalar: bool = False) -> np.ndarray:
    values = {names[k]: v for k, v in POINTS.items()}
    namespace = {"np": np, "math": math, "_rt": _rt}
    if scalar:
        return np.array([eval(code, {**namespace, **{k: float(v[i]) for k, v in values.items()}}) for i in range(3)])
    with np.errstate(all="ignore"):
        return np.asarray(eval(code, {**namespace, **values}), dtype=float) * np.ones(3)


def _exact(expr) -> np.ndarray:
    """The value at the points by sympy's own arbitrary-precision evaluation (the reference)."""
    return np.array([float(expr.subs({x: POINTS["x"][i], y: POINTS["y"][i], z: POINTS["z"][i]}).evalf(30))
                     for i in range(3)])


RECIPROCALS = [
    (1 / x, "1/x_"),
    (x**-2, "1/x_**2"),
    (1 / (x + y), "1/(x_ + y)"),
    ((x + y) ** -3, "1/(x_ + y)**3"),
    (y ** (1 / (x * x + 2)), "y**(1/(x_**2 + 2))"),
    (1 / x + 1 / y**2, "1/y**2 + 1/x_"),
    (1 / sp.sqrt(x * x + 1), "1/np.sqrt(x_**2 + 1)"),
]


@pytest.mark.parametrize("expr, text", RECIPROCALS)
def test_reciprocals_are_printed_as_quotients(expr, text):
    names = _names()
    assert Printer(names).doprint(expr) == text
    for printer, scalar in ((Printer(names), False), (Printer(names, fast_powers=True), False),
                            (ScalarPrinter(names), True), (CompiledPrinter(names), True)):
        code = printer.doprint(expr)
        assert "**(-" not in code
        assert np.allclose(_evaluate(code, names, scalar), _exact(expr), rtol=1e-14, atol=0)


def test_a_quotient_under_a_power_keeps_its_parentheses():
    names = _names()
    expr = sp.Pow(1 / (x * x + 1), sp.Float(0.3), evaluate=False)
    code = Printer(names).doprint(expr)
    assert code == "(1/(x_**2 + 1))**0.3"
    assert np.allclose(_evaluate(code, names), _exact(expr), rtol=1e-14, atol=0)


def test_compiled_forward_code_keeps_reciprocals_as_powers():
    """numba's Python error model raises on 1/0 where pow(0, -1) is inf: the forward module's
    compiled flavour keeps the power."""
    names = _names()
    assert CompiledPrinter(names, zero_division_raises=True).doprint(1 / x) == "x_**(-1.0)"


def _random_expression(rng: random.Random, depth: int):
    if depth == 0:
        return rng.choice([x, y, z, sp.Float(rng.uniform(0.5, 2.0)), sp.Integer(rng.randint(1, 3))])
    a, b = _random_expression(rng, depth - 1), _random_expression(rng, depth - 1)
    return rng.choice([a + b, a * b, a / (b * b + 1), sp.sqrt(a * a + 1), sp.exp(-a * a) * b,
                       sp.Piecewise((a, b > 0), (b, True))])


@pytest.mark.parametrize("seed", range(20))
def test_wrapped_lines_compute_the_same(seed):
    rng = random.Random(seed)
    names = _names()
    exprs = [_random_expression(rng, 5) for _ in range(4)]
    line = f"    out = _rt.stack([{', '.join(Printer(names).doprint(e) for e in exprs)}])  # Model.mdl:12"
    src = "def f(x_, y, z):\n" + line + "\n    return out\n"
    wrapped = wrap_module(src)
    assert len(wrapped.splitlines()) > 3 and max(map(len, wrapped.splitlines())) <= WIDTH
    assert "    # Model.mdl:12" in wrapped.splitlines()
    results = []
    for text in (src, wrapped):
        namespace = {"np": np, "_rt": _rt}
        exec(text, namespace)
        with np.errstate(all="ignore"):
            results.append(namespace["f"](POINTS["x"], POINTS["y"], POINTS["z"]))
    assert np.array_equal(results[0], results[1], equal_nan=True)


def test_a_long_sum_is_put_in_parentheses_and_broken_at_its_operators():
    line = "    value = " + " + ".join(f"a{k}*b{k}" for k in range(40))
    lines = wrap(line)
    assert lines[0].startswith("    value = (a0*b0 + ") and lines[-1].endswith(")")
    assert all(ln.startswith("        + ") for ln in lines[1:]) and max(map(len, lines)) <= WIDTH


def test_constants_fit_the_width_and_read_back():
    value = {f"engine.cylinders.parameter_{k}": k / 7 for k in range(30)}
    text = "\n".join(constant("PARAMETERS", value))
    assert max(map(len, text.splitlines())) <= WIDTH
    namespace: dict = {}
    exec(text, namespace)
    assert namespace["PARAMETERS"] == value


# ---------------------------------------------------------------- the shipped basic powertrain

@functools.lru_cache(maxsize=None)
def _generated(mode: str):
    return generate(MODELS / "BasicPowertrain.mdl", mode)


@pytest.fixture(params=["forward", "inverse"])
def basic(request):
    text, compiled = _generated(request.param)
    return request.param, text, compiled


def _functions(text: str):
    return {node.name: node for node in ast.parse(text).body if isinstance(node, ast.FunctionDef)}


def test_lines_are_wrapped(basic):
    mode, text, _ = basic
    long = [line for line in text.splitlines() if len(line) > WIDTH and not line.startswith("#")]
    assert long == []


def test_parameter_aliases_are_resolved_to_their_root(basic):
    mode, text, compiled = basic
    ss = compiled.statespace
    fn = _functions(text)["parameters"]
    aliases = [s for s in fn.body if isinstance(s, ast.Assign) and isinstance(s.value, ast.Name)]
    assert aliases == []
    entries = fn.body[-1].value.elts
    computing = [n for n, e in ss.dependent if not isinstance(e, sp.Symbol)]
    assert len(entries) == len(ss.parameters) + len(computing)
    assert len(ss.dependent) > 50                      # the component parameters bound to the top level's


def test_functions_read_only_the_arguments_they_use(basic):
    mode, text, _ = basic
    for name, fn in _functions(text).items():
        read = set()
        for stmt in fn.body:
            if isinstance(stmt, ast.Assign) and isinstance(stmt.value, (ast.Subscript,)) \
                    and isinstance(stmt.value.value, ast.Name) and stmt.value.value.id in ("P", "x", "u", "w"):
                read |= {t.id for t in ast.walk(stmt.targets[0]) if isinstance(t, ast.Name)}
        loaded = {n.id for n in ast.walk(fn) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load)}
        assert read <= loaded, (name, read - loaded)


def test_no_negative_powers_outside_the_compiled_forward_functions(basic):
    mode, text, _ = basic
    lines = text.splitlines()
    compiled = {(fn.lineno, fn.end_lineno) for name, fn in _functions(text).items() if name.endswith("_n")}
    for number, line in enumerate(lines, start=1):
        inside = any(a <= number <= b for a, b in compiled) and mode == "forward"
        assert "**(-" not in line or inside, line


def _mdl_line(file: str, line: str) -> tuple[str, int]:
    """The text of ``line`` of ``file`` (a library path or a file beside the model) and the
    number of the file's first ``equation`` line."""
    path = MDL_ROOT / file if (MDL_ROOT / file).is_file() else MODELS / file
    lines = path.read_text(encoding="utf-8").splitlines()
    return lines[int(line) - 1], next(k for k, text in enumerate(lines, start=1) if text.strip() == "equation")


def test_each_equation_names_its_file_and_line(basic):
    mode, text, _ = basic
    places = re.findall(r"# ([\w/]+\.mdl):(\d+)", text)
    assert len(places) > 20
    for file, line in places:
        source, first_equation = _mdl_line(file, line)
        assert int(line) > first_equation and ("=" in source or "connect(" in source), (file, line, source)


@pytest.mark.parametrize("target, written", [("der_p_i", "der(p_i)"), ("der_v", "der(v)"),
                                             ("engine_cylinders_PMEP", "PMEP")])
def test_a_state_derivative_names_the_equation_that_defines_it(target, written):
    text, _ = _generated("forward")
    line = next(ln for ln in text.splitlines() if ln.strip().startswith(f"{target} = "))
    file, number = re.search(r"# ([\w/]+\.mdl):(\d+)$", line).groups()
    assert written in _mdl_line(file, number)[0]


@pytest.mark.slow
def test_generated_text_does_not_depend_on_the_hash_seed(tmp_path):
    """Two interpreters with different string hashing write the same module."""
    script = ("import sys\nfrom mdlsim.compiler.pipeline import generate\n"
              "sys.stdout.write(generate(sys.argv[1], 'inverse')[0])\n")
    texts = [subprocess.run([sys.executable, "-c", script, str(MODELS / "BasicPowertrainFlat.mdl")],
                            capture_output=True, text=True, timeout=600, check=True,
                            env={**os.environ, "PYTHONHASHSEED": seed}).stdout for seed in ("1", "2")]
    assert texts[0] == texts[1] and "def _states" in texts[0]
