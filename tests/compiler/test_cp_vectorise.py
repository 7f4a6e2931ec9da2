"""Runs of array elements as array operations (compiler.vectorise and codegen.runs, issue 14).

The pass alone on block sequences given directly; then generated modules of models with regular
patterns (shifts, strides, reversals, 2-D arrays, irregular elements among them), their
vectorised right-hand side against the one with a statement per element (to 1e-15), and a heat
rod written as Modelica by Example writes it against scipy on a hand-written right-hand side."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from mdlsim.compiler.codegen import Origin, generate_forward
from mdlsim.compiler.ir import Assignment, Run
from mdlsim.compiler.pipeline import analyse_file, equation_places, generate, import_text
from mdlsim.compiler.vectorise import MIN_RUN, element, vectorise

from .helpers import MODELS, write

_names = itertools.count()


def S(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


def X(i) -> sp.Symbol:
    return S(f"x[{i}]")


# ============================================================================ the pass alone

def test_element_names_family_and_subscripts():
    assert element("cell[3].T[2]") == ("cell[#].T[#]", (3, 2))
    assert element("der(z[2,13])") == ("der(z[#,#])", (2, 13))
    assert element("engine.omega") is None


def test_a_stencil_is_one_run_of_three_slices_of_x():
    k = S("k")
    n = 8
    blocks = [Assignment(var=S(f"der(x[{i}])"), expr=k * (X(i - 1) - 2 * X(i) + X(i + 1)), source=i)
              for i in range(2, n)]
    plan = vectorise(blocks, range(len(blocks)), {"x": [f"x[{i}]" for i in range(1, n + 1)]})
    assert len(plan.items) == 1 and isinstance(plan.items[0], Run)
    run = plan.items[0]
    assert run.blocks == tuple(range(n - 2))
    slices = sorted((sl.start, sl.step) for _, sl in run.operands)
    assert slices == [(0, 1), (1, 1), (2, 1)]          # x[i-1], x[i], x[i+1] for i = 2..7 (rows 0-based)
    # the template at the operands' first elements is the first assignment
    first = {ph: X(sl.start + 1) for ph, sl in run.operands}
    assert sp.simplify(run.template.xreplace(first) - blocks[0].expr) == 0


def test_without_runs_the_blocks_keep_their_order():
    a, b = S("a"), S("b")
    blocks = [Assignment(var=S("y"), expr=a + 1), Assignment(var=S("z"), expr=S("y") * b),
              Assignment(var=S("q[1]"), expr=X(1)), Assignment(var=S("q[2]"), expr=X(2))]   # 2 < MIN_RUN
    assert MIN_RUN == 3
    plan = vectorise(blocks, [0, 1, 2, 3], {"x": ["x[1]", "x[2]"]})
    assert plan.items == (0, 1, 2, 3)


def test_a_recurrence_stays_scalar():
    blocks = [Assignment(var=S("s[1]"), expr=X(1))]
    blocks += [Assignment(var=S(f"s[{i}]"), expr=S(f"s[{i - 1}]") + X(i)) for i in range(2, 7)]
    plan = vectorise(blocks, range(len(blocks)), {"x": [f"x[{i}]" for i in range(1, 7)]})
    assert plan.items == tuple(range(len(blocks)))


def test_an_operand_of_parameters_stays_scalar():
    blocks = [Assignment(var=S(f"der(x[{i}])"), expr=-S(f"c[{i}]") * X(i)) for i in range(1, 6)]
    plan = vectorise(blocks, range(5), {"x": [f"x[{i}]" for i in range(1, 6)]})
    assert plan.items == tuple(range(5))


def test_a_run_of_a_runs_results_slices_its_array_and_comes_after_it():
    n = 7
    # the second family first in the block order: the plan must put the run it reads before it
    q = [Assignment(var=S(f"q[{i}]"), expr=X(i) - X(i + 1)) for i in range(1, n)]
    d = [Assignment(var=S(f"der(x[{i}])"), expr=S(f"q[{i - 1}]") - S(f"q[{i}]")) for i in range(2, n)]
    blocks = q + d
    plan = vectorise(blocks, range(len(blocks)), {"x": [f"x[{i}]" for i in range(1, n + 1)]})
    runs = plan.runs
    assert [r.key for r in runs] == ["q[1]..q[6]", "der(x[2])..der(x[6])"]
    assert sorted((sl.source, sl.start) for _, sl in runs[1].operands) == [("q[1]..q[6]", 0), ("q[1]..q[6]", 1)]


def test_an_irregular_element_splits_the_run():
    blocks = [Assignment(var=S(f"der(x[{i}])"), expr=-X(i)) for i in range(1, 5)]
    blocks.append(Assignment(var=S("der(x[5])"), expr=-X(5) + 1))      # another expression
    blocks += [Assignment(var=S(f"der(x[{i}])"), expr=-X(i)) for i in range(6, 10)]
    plan = vectorise(blocks, range(len(blocks)), {"x": [f"x[{i}]" for i in range(1, 10)]})
    assert [r.blocks for r in plan.runs] == [(0, 1, 2, 3), (5, 6, 7, 8)]
    assert 4 in plan.items


# ============================================================================ generated modules

def _both(path):
    """The module with a statement per element and the vectorised one, for the model at ``path``."""
    compiled = analyse_file(path)
    origin = Origin(source_hash=compiled.source_hash, version="test", regenerate="test",
                    equations=equation_places(compiled.structured.equations, path))
    texts = [generate_forward(compiled.statespace, origin, compiled.initialization, vectorised=v)
             for v in (False, True)]
    k = next(_names)
    return [import_text(t, f"mdlsim_test_vec_{k}_{i}") for i, t in enumerate(texts)], texts


def _same_rhs(mods, seed: int = 0) -> None:
    """The two modules' right-hand sides at random points, one point, a grid and a batch of
    parameters, equal to 1e-15."""
    scalar, vector = mods
    n, q = len(scalar.STATES), len(scalar.INPUTS)
    rng = np.random.default_rng(seed)
    for shape in [(), (5,), (3, 4)]:
        x = rng.uniform(-1.0, 1.0, size=(n,) + shape)
        u = rng.uniform(-1.0, 1.0, size=(q,) + shape)
        a, b = scalar.rhs(0.3, x, u), vector.rhs(0.3, x, u)
        assert a.shape == b.shape == (n,) + shape
        np.testing.assert_allclose(b, a, rtol=1e-15, atol=1e-15)
    first = scalar.PARAMETERS and next(iter(scalar.PARAMETERS))
    if first:
        batch = {first: np.array([0.5, 1.5, 2.5])}
        x = rng.uniform(-1.0, 1.0, size=n)
        u = rng.uniform(-1.0, 1.0, size=q)
        np.testing.assert_allclose(vector.rhs(0.3, x, u, p=batch), scalar.rhs(0.3, x, u, p=batch),
                                   rtol=1e-15, atol=1e-15)
    x = rng.uniform(-1.0, 1.0, size=n)
    u = rng.uniform(-1.0, 1.0, size=q)
    P = np.array(scalar.parameters(), dtype=float)
    args = (0.3, x, u, np.zeros(0), P, np.zeros(len(scalar.EVENTS), dtype=np.bool_), False)
    np.testing.assert_allclose(vector._rhs_n(*args), scalar._rhs_n(*args), rtol=1e-15, atol=1e-15)


#: terms of a cell's right-hand side: (text with {i} the cell, lowest and highest offset it reads)
_TERMS = [("(-c*x[{i}])", 0, 0), ("k*(x[{i} - 1] - x[{i}])", -1, 0), ("k*(x[{i} + 1] - 2*x[{i}] + x[{i} - 1])", -1, 1),
          ("sin(x[{i} + 1])*x[{i}]", 0, 1), ("exp(-x[{i}]^2)", 0, 0), ("u[1]*x[{i} - 2]", -2, 0),
          ("tanh(x[{i}] - x[{i} + 2])", 0, 2), ("x[{i} - 1]/(1 + x[{i}]^2)", -1, 0)]


def _pattern_model(name: str, n: int, terms: list[int], irregular: int | None, stride: bool) -> str:
    body = " + ".join(_TERMS[t][0] for t in terms)
    lo = 1 - min(_TERMS[t][1] for t in terms)
    hi = n - max(_TERMS[t][2] for t in terms)
    lines = [f"model {name}", f"  parameter Integer n = {n};", "  parameter Real c = 0.7;",
             "  parameter Real k = 1.3;", "  input Real u[2];", "  Real x[n](each start = 0.1);",
             "  Real y(start = 0);", "equation", "  der(y) = u[1] - u[2];"]
    covered = set(range(lo, hi + 1))
    if irregular is not None and lo < irregular < hi:
        lines.append(f"  for i in {lo}:{irregular - 1} loop\n    der(x[i]) = {body.format(i='i')};\n  end for;")
        lines.append(f"  der(x[{irregular}]) = -x[{irregular}] + u[2];")
        lines.append(f"  for i in {irregular + 1}:{hi} loop\n    der(x[i]) = {body.format(i='i')};\n  end for;")
    elif stride:
        odd = [i for i in covered if i % 2 == 1]
        even = [i for i in covered if i % 2 == 0]
        lines.append(f"  for j in {(min(odd) + 1) // 2}:{(max(odd) + 1) // 2} loop\n"
                     f"    der(x[2*j - 1]) = {body.format(i='2*j - 1')};\n  end for;")
        lines.append(f"  for j in {min(even) // 2}:{max(even) // 2} loop\n"
                     f"    der(x[2*j]) = u[1]*x[2*j - 1] - x[n + 1 - 2*j];\n  end for;")
    else:
        lines.append(f"  for i in {lo}:{hi} loop\n    der(x[i]) = {body.format(i='i')};\n  end for;")
    lines += [f"  der(x[{i}]) = -x[{i}];" for i in range(1, n + 1) if i not in covered]
    return "\n".join(lines + [f"end {name};"]) + "\n"


_PATTERNS = dict(n=st.integers(9, 16),
                 terms=st.lists(st.integers(0, len(_TERMS) - 1), min_size=1, max_size=3, unique=True),
                 irregular=st.one_of(st.none(), st.integers(4, 8)), stride=st.booleans())


def _check_pattern(folder, n, terms, irregular, stride) -> None:
    name = f"Pattern{next(_names)}"
    path = write(folder, name, _pattern_model(name, n, terms, irregular, stride))
    mods, texts = _both(path)
    assert "_rt.stack_rows(" in texts[1] and "for _j in range(" in texts[1]     # runs were found
    assert len(texts[1].splitlines()) < len(texts[0].splitlines())
    _same_rhs(mods)


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture],
          phases=[Phase.explicit, Phase.generate], derandomize=True)   # (no shrinking: a compile a try)
@given(**_PATTERNS)
def test_random_patterns_vectorised_rhs_equals_the_scalar_one(tmp_path, n, terms, irregular, stride):
    _check_pattern(tmp_path, n, terms, irregular, stride)


@pytest.mark.slow
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture],
          phases=[Phase.explicit, Phase.generate], derandomize=True)   # (no shrinking: a compile a try)
@given(**_PATTERNS)
def test_many_random_patterns_vectorised_rhs_equals_the_scalar_one(tmp_path, n, terms, irregular, stride):
    _check_pattern(tmp_path, n, terms, irregular, stride)


def test_a_2d_array_runs_along_its_rows(tmp_path):
    path = write(tmp_path, "Plate", """
        model Plate "a plate of 4 x 9 cells, heat flowing along the rows and between them"
          parameter Integer m = 4, n = 9;
          parameter Real a = 0.8, b = 0.3;
          Real z[m, n](each start = 1);
        equation
          for i in 1:m loop
            der(z[i, 1]) = -a*z[i, 1];
            for j in 2:n loop
              der(z[i, j]) = a*(z[i, j - 1] - z[i, j]) + b*z[i, j]^2;
            end for;
          end for;
        end Plate;
        """)
    mods, texts = _both(path)
    assert texts[1].count("der_z_") < texts[0].count("der_z_")
    assert "der_z_1_2_to_1_9 = " in texts[1]
    _same_rhs(mods)


# ============================================================================ a textbook rod

#: Modelica by Example's heat rod with a for-equation (chapter "Array Equations"), as written there
ROD = """
model Rod_ForLoop "Modeling heat conduction in a rod using a for loop"
  type Temperature=Real(unit="K", min=0);
  type ConvectionCoefficient=Real(unit="W/K", min=0);
  type ConductionCoefficient=Real(unit="W.m-1.K-1", min=0);
  type Mass=Real(unit="kg", min=0);
  type SpecificHeat=Real(unit="J/(K.kg)", min=0);
  type Density=Real(unit="kg/m3", min=0);
  type Area=Real(unit="m2");
  type Volume=Real(unit="m3");
  type Length=Real(unit="m", min=0);
  type Radius=Real(unit="m", min=0);

  constant Real pi = 3.14159;

  parameter Integer n=10;
  parameter Length L=1.0;
  parameter Radius R=0.1;
  parameter Density rho=2.0;
  parameter ConvectionCoefficient h=2.0;
  parameter ConductionCoefficient k=10;
  parameter SpecificHeat C=10.0;
  parameter Temperature Tamb=300 "Ambient temperature";

  parameter Area A_c = pi*R^2, A_s = 2*pi*R*L;
  parameter Volume V = A_c*L/n;

  Temperature T[n];
initial equation
  T = linspace(200,300,n);
equation
  rho*V*C*der(T[1]) = -h*A_s*(T[1]-Tamb)-k*A_c*(T[1]-T[2])/(L/n);
  for i in 2:(n-1) loop
    rho*V*C*der(T[i]) = -h*A_s*(T[i]-Tamb)-k*A_c*(T[i]-T[i-1])/(L/n)-k*A_c*(T[i]-T[i+1])/(L/n);
  end for;
  rho*V*C*der(T[end]) = -h*A_s*(T[end]-Tamb)-k*A_c*(T[end]-T[end-1])/(L/n);
end Rod_ForLoop;
"""


def _rod_rhs(t, T, n=10, L=1.0, R=0.1, rho=2.0, h=2.0, k=10.0, C=10.0, Tamb=300.0, pi=3.14159):
    """The rod's right-hand side by hand, in NumPy."""
    A_c, A_s = pi * R ** 2, 2 * pi * R * L
    V, dx = A_c * L / n, L / n
    conv = -h * A_s * (T - Tamb)
    cond = np.zeros_like(T)
    cond[1:] -= k * A_c * (T[1:] - T[:-1]) / dx
    cond[:-1] -= k * A_c * (T[:-1] - T[1:]) / dx
    return (conv + cond) / (rho * V * C)


def _rod_reference(t):
    sol = solve_ivp(_rod_rhs, (t[0], t[-1]), np.linspace(200.0, 300.0, 10), method="Radau", t_eval=t,
                    rtol=1e-11, atol=1e-9)
    assert sol.success
    return sol.y


def test_textbook_rod_vectorised_against_scipy(tmp_path):
    path = write(tmp_path, "Rod_ForLoop", ROD)
    mods, texts = _both(path)
    vector = mods[1]
    assert "der_T_2_to_9 = " in texts[1] and "# der(T[2])..der(T[9]): Rod_ForLoop.mdl:33" in texts[1]
    t = np.linspace(0.0, 2.0, 21)
    ref = _rod_reference(t)
    # the right-hand side along the reference trajectory, the whole grid in one call
    np.testing.assert_allclose(vector.rhs(t, ref, np.zeros((0, len(t)))), _rod_rhs(0.0, ref), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(vector.initial_state(), dtype=float), ref[:, 0], rtol=1e-12)
    _same_rhs(mods)


@pytest.mark.slow
def test_textbook_rod_compiled_run_against_scipy(tmp_path):
    path = write(tmp_path, "Rod_ForLoop", ROD)
    mods, _ = _both(path)
    t = np.linspace(0.0, 2.0, 21)
    ref = _rod_reference(t)
    res = mods[1].simulate(t, np.zeros((0, len(t))), method="compiled", rtol=1e-9)
    assert "compiled" in res.stats["method"]
    np.testing.assert_allclose(res.x, ref, rtol=1e-6)


# ============================================================================ the shipped models

def _unchanged(path) -> None:
    compiled = analyse_file(path)
    origin = Origin(source_hash=compiled.source_hash, version="test", regenerate="test",
                    equations=equation_places(compiled.structured.equations, path))
    texts = [generate_forward(compiled.statespace, origin, compiled.initialization, vectorised=v)
             for v in (False, True)]
    assert texts[0] == texts[1]


def test_a_shipped_model_without_arrays_is_generated_as_before():
    _unchanged(MODELS / "BasicPowertrain.mdl")


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(p.name for p in MODELS.glob("*.mdl")))
def test_every_shipped_model_is_generated_as_before(name):
    _unchanged(MODELS / name)


def test_the_inverse_module_of_an_array_model_keeps_a_statement_per_element(tmp_path):
    """(its functions return the grid's shape, which the forward module's runs do not promise)"""
    path = write(tmp_path, "Lags", """
        model Lags "four first-order lags in a row"
          parameter Integer n = 4;
          input Real u(start = 0);
          output Real y;
          Real x[n](each start = 0);
          Real q[n] "heat of each lag";
        equation
          for i in 1:n loop
            q[i] = 2*x[i]^2;
          end for;
          der(x[1]) = u - x[1];
          for i in 2:n loop
            der(x[i]) = x[i - 1] - x[i];
          end for;
          y = x[n];
          annotation(inverse(inputs = {u}, outputs = {y}));
        end Lags;
        """)
    forward, _ = generate(path, "forward")
    inverse, _ = generate(path, "inverse")
    assert "der_x_2_to_4 = " in forward and "stack_rows" not in inverse
    mod = import_text(inverse, f"mdlsim_test_vec_inverse_{next(_names)}")
    t = np.linspace(0.0, 3.0, 31)
    res = mod.simulate(t, {"y": np.vstack([np.sin(t), np.cos(t), -np.sin(t), -np.cos(t), np.sin(t)])})
    # u = (1 + d/dt)^4 y = -4 sin(t) for y = sin(t)
    np.testing.assert_allclose(res.u[0], -4.0 * np.sin(t), atol=1e-9)
    np.testing.assert_allclose(res["x[2]"], 2 * np.cos(t), atol=1e-9)
    np.testing.assert_allclose(res["q[3]"], 2 * (np.sin(t) + np.cos(t)) ** 2, atol=1e-9)
