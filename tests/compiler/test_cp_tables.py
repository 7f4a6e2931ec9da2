"""Tables in the language (issue 19): ``table1D(x, {nodes}, {values})`` and ``table1D(x, "f.csv")``.

The reference is scipy's own interpolating cubic spline through the nodes (``make_interp_spline``,
k = 3) and finite differences; the inverse through a table is checked by its round trip (the
inverse run's input, fed to the forward model, gives back the prescribed output) and against the
table inverted by root finding on scipy's spline."""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from scipy.interpolate import make_interp_spline
from scipy.optimize import brentq

from mdlsim.compiler import cli
from mdlsim.compiler.tables import TableSpline, table
from mdlsim.stdlib.runtime import table_spline

from .helpers import module, spline_input, write

NODES = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0]
VALUES = [0.0, 0.393469, 0.632121, 0.77687, 0.864665, 0.917915, 0.950213]   # 1 - exp(-x), rounded

TABLE_MODEL = """
model TableOut "a position seen through a table, driven by a force: relative degree 2 through it"
  input Real u(unit="1", start=0) "Force";
  output Real y(unit="1", start=0) "The table at the position";
  Real x(unit="1", start=0.5) "Position";
  Real w(unit="1", start=0) "Speed";
equation
  der(x) = w;
  der(w) = u - 0.3*w;
  y = table1D(x, TABLE);
  annotation(inverse(inputs={u}, outputs={y}));
end TableOut;
"""


def _generated(x, nu):
    """The generated code's evaluation of the test table (its data as the compiler builds it)."""
    _, _, (degree, knots, coefficients) = table(sp.Symbol("x"), NODES, VALUES).args
    return table_spline(x, nu, int(degree), tuple(float(v) for v in knots),
                        tuple(float(v) for v in coefficients))


def test_exact_on_the_nodes_and_scipys_spline_between():
    ref = make_interp_spline(NODES, VALUES, k=3)
    assert np.max(np.abs(_generated(np.array(NODES), 0) - VALUES)) < 1e-14
    x = np.random.default_rng(1).uniform(0.0, 3.0, 500)
    for nu in (0, 1, 2):
        assert np.max(np.abs(_generated(x, nu) - ref(x, nu))) < 1e-12


def test_c2_at_the_interior_nodes():
    h = 1e-7
    for node in NODES[1:-1]:
        left, right = node - h, node + h
        for nu in (0, 1, 2):
            # continuous: the jump over 2h is of order h (the next derivative times 2h)
            assert abs(_generated(right, nu) - _generated(left, nu)) < 1e-5
    # the third derivative is piecewise constant and jumps at the interior knots of the spline
    knots = table(sp.Symbol("x"), NODES, VALUES).args[2][1]
    interior = sorted(set(float(k) for k in knots[4:-4]))
    assert any(abs(_generated(k + h, 3) - _generated(k - h, 3)) > 1e-3 for k in interior)


def test_the_derivative_rule_against_finite_differences():
    s = sp.Symbol("s", real=True)
    expr = table(s**2 + 0.5, NODES, VALUES)              # the chain rule through the argument
    d1, d2 = sp.diff(expr, s), sp.diff(expr, s, 2)
    assert d1.has(TableSpline) and not d1.has(sp.Derivative)
    value = sp.lambdify(s, expr, modules=[{"TableSpline": lambda x, nu, data: _evaluate(x, nu)}, "numpy"])
    f1 = sp.lambdify(s, d1, modules=[{"TableSpline": lambda x, nu, data: _evaluate(x, nu)}, "numpy"])
    f2 = sp.lambdify(s, d2, modules=[{"TableSpline": lambda x, nu, data: _evaluate(x, nu)}, "numpy"])
    h = 1e-5
    for s0 in (0.3, 0.7, 1.1, 1.4):
        fd1 = (value(s0 + h) - value(s0 - h)) / (2 * h)
        fd2 = (value(s0 + h) - 2 * value(s0) + value(s0 - h)) / h**2
        assert f1(s0) == pytest.approx(fd1, rel=1e-7)
        assert f2(s0) == pytest.approx(fd2, rel=1e-4)
    # a number as argument evaluates at once
    assert float(table(sp.Float(1.0), NODES, VALUES)) == pytest.approx(0.632121, abs=1e-12)


def _evaluate(x, nu):
    return _generated(np.asarray(x, dtype=float), int(nu))


def test_extrapolation_holds_the_end_nodes():
    assert _generated(-1.0, 0) == pytest.approx(0.0, abs=1e-14)
    assert _generated(7.0, 0) == pytest.approx(VALUES[-1], abs=1e-14)
    assert _generated(-1.0, 1) == 0.0 and _generated(7.0, 2) == 0.0


@pytest.mark.parametrize("data", ["{0, 0.5, 1, 1.5, 2, 2.5, 3}, {0, 0.393469, 0.632121, 0.77687, 0.864665, "
                                  "0.917915, 0.950213}", '"curve.csv"'], ids=["inline", "csv"])
def test_inverse_through_a_table_round_trip(tmp_path, data):
    (tmp_path / "curve.csv").write_text("x,y\n" + "".join(f"{a},{b}\n" for a, b in zip(NODES, VALUES)))
    path = write(tmp_path, "TableOut", TABLE_MODEL.replace("TABLE", data))
    inv, fwd = module(path, "inverse"), module(path, "forward")
    assert inv.RELATIVE_DEGREE == (2,)
    # the forward module's compiled (numba) flavour cannot call scipy: it says so and runs on
    # NumPy; the inverse's compiled outputs evaluate the table with the runtime's numba spline
    assert not fwd.NUMBA_READY and inv.NUMBA_OUTPUTS
    t = np.linspace(0.0, 6.0, 601)
    y = np.array([0.5 + 0.2 * np.sin(t), 0.2 * np.cos(t), -0.2 * np.sin(t)])
    res = inv.simulate(t, {"y": y})
    ref = make_interp_spline(NODES, VALUES, k=3)
    x_ref = np.array([brentq(lambda z: ref(z) - yk, 0.0, 3.0, xtol=1e-14) for yk in y[0]])
    assert np.max(np.abs(res["x"] - x_ref)) < 1e-9
    f = fwd.simulate(t, spline_input(t, res.u), x0=res.x[:, 0], rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(f["y"] - y[0])) < 1e-5


def test_bad_tables_are_located_errors(tmp_path, capsys):
    bad = TABLE_MODEL.replace("TABLE", "{0, 1, 1, 2}, {0, 1, 2, 3}")
    path = write(tmp_path, "TableOut", bad)
    assert cli.main(["info", str(path)]) == 1
    err = capsys.readouterr().err
    assert "TableOut.mdl:9:" in err and "nodes must increase strictly" in err
    path = write(tmp_path, "TableOut", TABLE_MODEL.replace("TABLE", '"missing.csv"'))
    assert cli.main(["info", str(path)]) == 1
    assert "cannot read table file" in capsys.readouterr().err


# ---- 2-D tables: z = x1 (1 + x2^2) / (1 + x1) sampled on a grid, rounded
N1 = [0.0, 0.5, 1.0, 1.5, 2.0, 3.0]
N2 = [0.0, 0.4, 0.8, 1.2, 1.6]
Z = [[round(a * (1 + b * b) / (1 + a), 6) for b in N2] for a in N1]

TABLE2D_MODEL = """
model Table2Out "a position seen through a 2-D table at a fixed second argument q: relative degree 1"
  parameter Real q(unit="1") = 0.7 "Second argument of the table";
  input Real u(unit="1", start=0) "Speed";
  output Real y(unit="1", start=0) "The table at the position";
  Real x(unit="1", start=1.0) "Position";
equation
  der(x) = u;
  y = table2D(x, q, TABLE);
  annotation(inverse(inputs={u}, outputs={y}));
end Table2Out;
"""


def _literal(rows) -> str:
    return "{" + ", ".join("{" + ", ".join(repr(v) for v in r) + "}" for r in rows) + "}"


def _generated2d(x1, x2, nu1, nu2):
    from mdlsim.compiler.tables import table2d
    from mdlsim.stdlib.runtime import table_spline2d
    _, _, _, _, data = table2d(sp.Symbol("a"), sp.Symbol("b"), N1, N2, Z).args
    n1, n2, z = (tuple(float(v) for v in seq) for seq in data)
    return table_spline2d(x1, x2, nu1, nu2, n1, n2, z)


def test_2d_exact_on_the_nodes_and_scipys_spline_between():
    from scipy.interpolate import RectBivariateSpline
    a, b = np.meshgrid(N1, N2, indexing="ij")
    assert np.max(np.abs(_generated2d(a, b, 0, 0) - np.array(Z))) < 1e-12
    ref = RectBivariateSpline(N1, N2, np.array(Z), kx=3, ky=3, s=0)
    rng = np.random.default_rng(2)
    x1, x2 = rng.uniform(0, 3, 300), rng.uniform(0, 1.6, 300)
    for nu in ((0, 0), (1, 0), (0, 1), (1, 1), (2, 0), (0, 2)):
        assert np.max(np.abs(_generated2d(x1, x2, *nu) - ref.ev(x1, x2, dx=nu[0], dy=nu[1]))) < 1e-12
    # held at the edges outside the box, and flat there along the argument that is outside
    assert _generated2d(5.0, 0.8, 0, 0) == pytest.approx(_generated2d(3.0, 0.8, 0, 0), abs=1e-14)
    assert _generated2d(5.0, 0.8, 1, 0) == 0.0 and _generated2d(5.0, 0.8, 0, 1) != 0.0


def test_2d_derivative_rule_against_finite_differences():
    from mdlsim.compiler.tables import table2d
    s = sp.Symbol("s", real=True)
    expr = table2d(1 + s, s**2, N1, N2, Z)
    d1 = sp.diff(expr, s)
    ev = {"TableSpline2D": lambda a, b, n1, n2, data: _generated2d(a, b, int(n1), int(n2))}
    f, f1 = (sp.lambdify(s, e, modules=[ev, "numpy"]) for e in (expr, d1))
    h = 1e-6
    for s0 in (0.2, 0.6, 1.0):
        assert f1(s0) == pytest.approx((f(s0 + h) - f(s0 - h)) / (2 * h), rel=1e-7)


@pytest.mark.parametrize("how", ["inline", "csv"])
def test_inverse_through_a_2d_table_round_trip(tmp_path, how):
    from scipy.interpolate import RectBivariateSpline
    header = "x1\\x2," + ",".join(repr(b) for b in N2) + "\n"
    (tmp_path / "map.csv").write_text(header + "".join(
        f"{a!r}," + ",".join(repr(v) for v in row) + "\n" for a, row in zip(N1, Z)))
    data = ('"map.csv"' if how == "csv" else
            "{" + ", ".join(map(repr, N1)) + "}, {" + ", ".join(map(repr, N2)) + "}, " + _literal(Z))
    path = write(tmp_path, "Table2Out", TABLE2D_MODEL.replace("TABLE", data))
    inv, fwd = module(path, "inverse"), module(path, "forward")
    assert inv.RELATIVE_DEGREE == (1,)
    t = np.linspace(0.0, 5.0, 501)
    y = np.array([0.6 + 0.15 * np.sin(t), 0.15 * np.cos(t)])
    res = inv.simulate(t, {"y": y})
    ref = RectBivariateSpline(N1, N2, np.array(Z), kx=3, ky=3, s=0)
    x_ref = np.array([brentq(lambda z: ref.ev(z, 0.7) - yk, 0.0, 3.0, xtol=1e-14) for yk in y[0]])
    assert np.max(np.abs(res["x"] - x_ref)) < 1e-9
    f = fwd.simulate(t, spline_input(t, res.u), x0=res.x[:, 0], rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(f["y"] - y[0])) < 1e-5


def test_bad_2d_tables_are_located_errors(tmp_path, capsys):
    data = "{0, 1, 2, 3}, {0, 1, 2, 3}, {{0, 1, 2, 3}, {1, 2, 3, 4}}"
    path = write(tmp_path, "Table2Out", TABLE2D_MODEL.replace("TABLE", data))
    assert cli.main(["info", str(path)]) == 1
    err = capsys.readouterr().err
    assert "Table2Out.mdl:8:" in err and "the values must be 4 rows of 4" in err


def test_a_table_of_an_array_element(tmp_path):
    # the table's argument is scalarised like any expression (here an element of an array state)
    text = """
    model TableOfElement "two integrators, the second seen through a table"
      input Real u(unit="1", start=0) "Speed";
      output Real y(unit="1", start=0) "The table at the second position";
      Real x[2](each unit="1", each start=1.0) "Positions";
    equation
      der(x[1]) = -x[1];
      der(x[2]) = u;
      y = table1D(x[2], {0, 0.5, 1, 1.5, 2, 2.5, 3}, {0, 0.393469, 0.632121, 0.77687, 0.864665, 0.917915, 0.950213});
    end TableOfElement;
    """
    fwd = module(write(tmp_path, "TableOfElement", text), "forward")
    t = np.linspace(0.0, 1.0, 11)
    r = fwd.simulate(t, np.full((1, t.size), 0.5), rtol=1e-11, atol=1e-12)
    ref = make_interp_spline(NODES, VALUES, k=3)
    assert np.max(np.abs(r["y"] - ref(1.0 + 0.5 * t))) < 1e-8


def test_a_changed_table_file_recompiles_the_model(tmp_path):
    # the CSV file is a source of the compiled module: the module cache must not serve the old table
    from mdlsim.compiler.pipeline import load

    text = """
    model TableFromFile "an output through a table read from a file next to the model"
      input Real u(unit="1", start=0) "Speed";
      output Real y(unit="1", start=0) "The table at the position";
      Real x(unit="1", start=1.0) "Position";
    equation
      der(x) = u;
      y = table1D(x, "t.csv");
    end TableFromFile;
    """
    path = write(tmp_path, "TableFromFile", text)
    csv_file = tmp_path / "t.csv"
    t = np.array([0.0, 1e-3])
    outs = []
    for scale in (1.0, 2.0):
        csv_file.write_text("x,y\n" + "".join(f"{x!r},{scale * y!r}\n" for x, y in zip(NODES, VALUES)))
        r = load(path, "forward").simulate(t, np.zeros((1, t.size)))
        outs.append(float(r["y"][0]))
    ref = float(make_interp_spline(NODES, VALUES, k=3)(1.0))
    assert outs == pytest.approx([ref, 2 * ref], rel=1e-9)


def test_the_compiled_splines_are_scipys():
    """The numba evaluation of the compiled flavours (knots and coefficients, Piegl & Tiller's
    basis derivatives) against scipy's BSpline and RectBivariateSpline, with the same rule
    outside the nodes."""
    from scipy.interpolate import RectBivariateSpline
    from mdlsim.compiler.tables import bicubic_knots, table2d
    from mdlsim.stdlib.runtime.tables_compiled import spline1d_n, spline2d_n
    spl = make_interp_spline(NODES, VALUES, k=3)
    rng = np.random.default_rng(3)
    for x in [*NODES, *rng.uniform(-0.5, 3.5, 200)]:
        held = min(max(x, NODES[0]), NODES[-1])
        for nu in range(4):
            want = float(spl(held, nu)) if (nu == 0 or held == x) else 0.0
            assert spline1d_n(x, nu, 3, spl.t, spl.c) == pytest.approx(want, rel=1e-13, abs=1e-13)
    ref = RectBivariateSpline(N1, N2, np.array(Z), kx=3, ky=3, s=0)
    _, _, _, _, data = table2d(sp.Symbol("a"), sp.Symbol("b"), N1, N2, Z).args
    k1, k2, c = bicubic_knots(data)
    for a in N1:
        for b, z in zip(N2, Z[N1.index(a)]):
            assert spline2d_n(a, b, 0, 0, k1, k2, c) == pytest.approx(z, abs=1e-12)
    for x1, x2 in zip(rng.uniform(-0.5, 3.5, 200), rng.uniform(-0.3, 1.9, 200)):
        h1, h2 = min(max(x1, N1[0]), N1[-1]), min(max(x2, N2[0]), N2[-1])
        for nu in ((0, 0), (1, 0), (0, 1), (1, 1), (2, 0), (0, 2), (2, 2)):
            flat = (nu[0] and h1 != x1) or (nu[1] and h2 != x2)
            want = 0.0 if flat else float(ref.ev(h1, h2, dx=nu[0], dy=nu[1]))
            assert spline2d_n(x1, x2, *nu, k1, k2, c) == pytest.approx(want, rel=1e-12, abs=1e-12)
