"""Limits fail fast with a located message, in bounded time and memory (issue 17, "Resource
limits"); each attack runs in a child process whose time and peak memory are checked."""
from __future__ import annotations

import subprocess
import sys
import time

import numpy as np

import pytest

from mdlsim.stdlib.runtime import import_text

from .conftest import ROOT

HEAD = "model M\n  input Real u(start=0);\n  output Real y(start=1);\nequation\n  der(y) = -y + u;\n"


# the child's peak memory is its address space's high-water mark (VmHWM, kB): getrusage's ru_maxrss
# would carry over the parent's peak from the fork (a test worker of 1 GB reads as a 1-GB child)
CHILD = """
import os, sys
from mdlsim.compiler.cli import main
try:
    status = main(sys.argv[1:])
finally:
    with open("/proc/self/status") as st, open(os.environ["MDLC_PEAK_FILE"], "w") as fh:
        fh.write(next(line.split()[1] for line in st if line.startswith("VmHWM:")))
sys.exit(status)
"""


def _run(*argv, timeout=120):
    """``mdlc`` in a child: (exit status, stderr, wall seconds, the child's peak memory in MB)."""
    import os
    import tempfile
    with tempfile.NamedTemporaryFile("r") as peak_file:
        started = time.monotonic()
        done = subprocess.run([sys.executable, "-c", CHILD, *map(str, argv)], cwd=ROOT, capture_output=True,
                              text=True, timeout=timeout, env=dict(os.environ, MDLC_PEAK_FILE=peak_file.name))
        wall = time.monotonic() - started
        peak = int(peak_file.read() or 0) / 1024          # kB
    return done.returncode, done.stderr, wall, peak


@pytest.mark.parametrize("line", ["@" * 1_000_000, "@ " * 500_000])
def test_a_megabyte_line_of_bad_characters(tmp_path, line):
    path = tmp_path / "M.mdl"
    path.write_text(HEAD + line + "\nend M;\n")
    rc, err, wall, peak = _run("check", path)
    assert rc == 1 and err.startswith(f"{path}:6:1: error: unexpected character '@'")
    assert len(err) < 1000                                              # the line cut, not printed whole
    assert wall < 60 and peak < 1000


def test_a_50_megabyte_file_is_refused_before_it_is_read(tmp_path):
    path = tmp_path / "M.mdl"
    with path.open("w") as fh:
        fh.write(HEAD)
        fh.write("@" * 50_000_000)
    rc, err, wall, peak = _run("check", path)
    assert rc == 1 and "error: the file has 47.7 MB, more than the 8 MB a .mdl file may have" in err
    assert wall < 60 and peak < 1000


def test_an_unterminated_string_of_megabytes_is_not_quoted_whole(tmp_path):
    path = tmp_path / "M.mdl"
    path.write_text('model M\n  Real x "' + "a" * 7_000_000 + "\nequation\n  x = 1;\nend M;\n")
    rc, err, wall, peak = _run("check", path)
    assert rc == 1 and "2:10: error: unterminated string" in err and len(err) < 1000
    assert wall < 60 and peak < 1000


def _sum_model(n: int) -> str:
    decl = "".join(f"  parameter Real a{k} = {k};\n" for k in range(n))
    terms = " + ".join(f"a{k}" for k in range(n))
    return f"model S\n{decl}  output Real y(start=0);\nequation\n  der(y) = -y + {terms};\nend S;\n"


@pytest.mark.slow
def test_a_sum_of_1000_terms_checks_and_compiles(tmp_path):
    path = tmp_path / "S.mdl"
    path.write_text(_sum_model(1000))
    rc, err, wall, peak = _run("check", path)
    assert rc == 0, err
    rc, err, wall, peak = _run("compile", path, "-o", tmp_path / "s.py", timeout=300)
    assert rc == 0, err
    module = import_text((tmp_path / "s.py").read_text(), "mdlsim_test_sum_1000")
    assert module.rhs(0.0, [0.0], [])[0] == 999 * 1000 / 2
    assert peak < 1500


def test_a_product_of_3000_factors_compiles(tmp_path):
    path = tmp_path / "M.mdl"
    path.write_text(HEAD.replace("-y + u", "-y + " + "*".join(["u"] * 3000)) + "end M;\n")
    rc, err, _, _ = _run("check", path)
    assert rc == 0, err


def test_nesting_beyond_the_stated_depth_is_refused_with_its_place(tmp_path):
    path = tmp_path / "M.mdl"
    path.write_text(HEAD.replace("-y + u", "-y + " + " + ".join(["u"] * 25_000)) + "end M;\n")
    rc, err, wall, _ = _run("check", path)
    assert rc == 1 and "M.mdl:5:" in err and "nested more than 20000 levels deep" in err
    assert wall < 60


def test_a_constant_power_tower_does_not_hang(tmp_path):
    path = tmp_path / "M.mdl"
    path.write_text(HEAD.replace("-y + u", "-y + u + 10^(10^(10^10))") + "end M;\n")
    rc, err, wall, peak = _run("compile", path)
    assert rc == 1 and "M.mdl:5:25: error: the constant 10^1e+10 is larger than the largest number" in err
    assert wall < 60 and peak < 1000


@pytest.mark.parametrize("expr, why", [
    ("(10^10)^(10^10)", "the constant 1e+10^1e+10 is larger than the largest number (about 1e308)"),
    ("0^(-1)", "the constant 0^(-1) is infinite (zero to a negative power)"),
    ("(-8)^(1/3)", "the constant (-8)^0.333333 is not a real number (a negative number to a fractional power)"),
])
def test_constant_powers_that_are_no_number(tmp_path, cli, expr, why):
    path = tmp_path / "M.mdl"
    path.write_text(HEAD.replace("-y + u", f"-y + u + {expr}") + "end M;\n")
    rc, _, err = cli("compile", path)
    assert rc == 1 and f"M.mdl:5:21: error: {why}" in err


def test_constant_powers_that_are_numbers_are_folded(tmp_path):
    path = tmp_path / "M.mdl"
    path.write_text(HEAD.replace("-y + u", "-y + u + 2^10 + (-2)^3 + 10^308 - 10^308") + "end M;\n")
    from mdlsim.compiler.pipeline import load
    assert load(path, "forward").rhs(0.0, [0.0], [0.0])[0] == 1016.0


def test_a_parameter_space_of_1e10_sets_is_refused_up_front():
    from mdlsim.stdlib.sweep import ParamSpace, SweepError
    started = time.monotonic()
    with pytest.raises(SweepError, match=r"has 1e\+10 sets, more than the 10,000,000 a sweep may have"):
        ParamSpace.parse(["a=0:1:100000", "b=0:1:100000"])
    with pytest.raises(SweepError, match=r"10000000000 values, more than the 10,000,000 parameter sets"):
        ParamSpace.parse(["a=0:1:10000000000"])
    assert time.monotonic() - started < 1


def _chain(kind: str, depth: int) -> str:
    """A model nested ``depth`` levels deep in one way (each of the attacks of issue 17)."""
    if kind == "minus":           # -(-(...(u)...)): an even depth is u
        return HEAD.replace("-y + u", "-y + (" + "-(" * depth + "u" + ")" * depth + ")") + "end M;\n"
    if kind == "parentheses":
        return HEAD.replace("-y + u", "-y + " + "(" * depth + "u" + ")" * depth) + "end M;\n"
    if kind == "if":              # if u > k then (...) else k, k = depth - 1 outermost
        e = "u"
        for k in range(depth):
            e = f"(if u > {k} then {e} else {k})"
        return HEAD.replace("-y + u", "-y + " + e) + "end M;\n"
    if kind == "extends":
        base = "model E0\n  Real z(start=0);\nequation\n  der(z) = 1;\nend E0;\n"
        chain = "".join(f"model E{i}\n  extends E{i - 1};\nend E{i};\n" for i in range(1, depth))
        return base + chain + f"model M\n  extends E{depth - 1};\nend M;\n"
    base = "model C0\n  Real z(start=0);\nequation\n  der(z) = 1;\nend C0;\n"
    chain = "".join(f"model C{i}\n  C{i - 1} c;\nend C{i};\n" for i in range(1, depth))
    return base + chain + f"model M\n  C{depth - 1} c;\nend M;\n"


@pytest.mark.parametrize("kind, depth, slope", [
    ("minus", 2000, -1.0 + 0.5),          # at y = 1, u = 0.5: -y + u
    ("parentheses", 3000, -1.0 + 0.5),
    ("if", 150, -1.0 + 149.0),            # u = 0.5 is not above 149: the else of the outermost
    ("extends", 200, 1.0),
    ("components", 200, 1.0),
])
def test_deep_nesting_of_each_kind_compiles_to_the_right_model(tmp_path, kind, depth, slope):
    """Deep unary minus, parentheses, if-expressions, extends chains and component nesting (each
    gave a RecursionError once) compile in bounded time, and the model computes what is written."""
    from mdlsim.compiler.pipeline import Options, generate

    path = tmp_path / "M.mdl"
    path.write_text(_chain(kind, depth))
    started = time.monotonic()
    text, _ = generate(path, "forward", Options(model="M"))
    assert time.monotonic() - started < 60
    module = import_text(text, f"mdlsim_test_deep_{kind}")
    u = np.array([0.5]) if module.INPUTS else np.zeros(0)
    assert module.rhs(0.0, np.ones(len(module.STATES)), u)[0] == pytest.approx(slope, rel=1e-12)


def test_if_expressions_nested_deeper_than_python_parses_are_refused_at_their_equation(tmp_path, cli):
    """300 nested if-expressions: the generated code would nest its parentheses deeper than Python's
    parser takes (it was an internal error at import); refused at the equation, for compile and
    simulate alike."""
    path = tmp_path / "M.mdl"
    path.write_text(_chain("if", 300))
    for argv in (("compile", path, "-o", tmp_path / "m.py"), ("simulate", path, "--input", "u=0.5", "--t-end", "1")):
        rc, _, err = cli(*argv)
        assert rc == 1 and "M.mdl:5:1: error: this equation's expression is nested too deeply" in err, err
        assert "internal error" not in err
    assert not (tmp_path / "m.py").exists()
