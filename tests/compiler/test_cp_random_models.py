"""Generated random models (property tests): nonlinear ODEs with algebraic variables written
the acausal way (implicit equations, terms on both sides, equations in random order, the
derivative inside a product), started from start values, from initial equations and from a
steady state at t0 (``der(x) = 0``), integrated forward and compared with scipy's solve_ivp on
the right-hand side the generator writes down by hand in NumPy (and fsolve for the steady start).
Neither reference goes through the compiler."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from .helpers import module, scaled_error, seeds, write

#: bounded nonlinearities: (Modelica text of f(v), NumPy f)
FUNCTIONS = (
    ("tanh({})", np.tanh),
    ("sin({})", np.sin),
    ("({0})/(1 + ({0})^2)", lambda v: v / (1 + v * v)),
    ("cos({})", np.cos),
)
T_END = 3.0
#: the comparison: relative to the signal's scale, after solve_ivp at rtol 1e-11
TOLERANCE = 1e-6
QUICK_SEEDS = range(6)
SLOW_SEEDS = range(6, 46)


@dataclass
class Term:
    """coef * f(var) with var a state x_j or an algebraic z_j."""
    coef: float
    func: int
    var: str

    def text(self) -> str:
        return f"{_num(self.coef)}*" + FUNCTIONS[self.func][0].format(self.var)

    def value(self, env: dict) -> float:
        return self.coef * FUNCTIONS[self.func][1](env[self.var])


@dataclass
class RandomModel:
    """The model: states x1..xn (tau_i x_i' = -x_i + terms + a_i sin(w_i t)), algebraics z1..zm
    (c_k z_k = terms of states and earlier algebraics), and how each state starts."""
    n: int
    tau: list
    forcing: list
    state_terms: list
    c: list
    alg_terms: list
    start: dict = field(default_factory=dict)      # x_i -> (kind, value): start, initial, steady

    def algebraics(self, x, t) -> dict:
        env = {f"x{i + 1}": x[i] for i in range(self.n)}
        for k, terms in enumerate(self.alg_terms):
            env[f"z{k + 1}"] = sum(term.value(env) for term in terms) / self.c[k]
        return env

    def rhs(self, t, x):
        env = self.algebraics(x, t)
        return np.array([(-x[i] + sum(term.value(env) for term in self.state_terms[i])
                          + self.forcing[i][0] * np.sin(self.forcing[i][1] * t)) / self.tau[i]
                         for i in range(self.n)])

    def x0(self) -> np.ndarray:
        """The consistent initial state: the given values, then the steady ones by fsolve."""
        x = np.array([v for _, v in (self.start[f"x{i + 1}"] for i in range(self.n))], dtype=float)
        steady = [i for i in range(self.n) if self.start[f"x{i + 1}"][0] == "steady"]
        if steady:
            def residual(xs):
                y = x.copy()
                y[steady] = xs
                return self.rhs(0.0, y)[steady]
            x[steady] = fsolve(residual, x[steady], xtol=1e-14)
        return x


def _num(v: float) -> str:
    """A number as Modelica text: a negative one in parentheses (``a + -b`` is not Modelica)."""
    return f"({v!r})" if v < 0 else repr(v)


def _terms(rng, names, count) -> list:
    return [Term(float(np.round(rng.uniform(-0.6, 0.6), 3)), int(rng.integers(len(FUNCTIONS))),
                 str(rng.choice(names))) for _ in range(count)]


def random_model(seed: int) -> RandomModel:
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(2, 5)), int(rng.integers(1, 4))
    states = [f"x{i + 1}" for i in range(n)]
    alg_terms = [_terms(rng, states + [f"z{j + 1}" for j in range(k)], int(rng.integers(1, 4))) for k in range(m)]
    names = states + [f"z{k + 1}" for k in range(m)]
    model = RandomModel(
        n=n, tau=[float(np.round(rng.uniform(0.5, 2.0), 3)) for _ in range(n)],
        forcing=[(float(np.round(rng.uniform(-1, 1), 3)), float(np.round(rng.uniform(0.5, 3), 3)))
                 for _ in range(n)],
        state_terms=[_terms(rng, names, int(rng.integers(1, 4))) for _ in range(n)],
        c=[float(np.round(rng.choice([-1, 1]) * rng.uniform(0.5, 2.0), 3)) for _ in range(m)],
        alg_terms=alg_terms)
    kinds = rng.choice(["start", "initial", "steady"], size=n, p=[0.4, 0.3, 0.3])
    for i, kind in enumerate(kinds):
        model.start[f"x{i + 1}"] = (str(kind), float(np.round(rng.uniform(-1.5, 1.5), 3)))
    return model


def _sum(terms) -> str:
    return " + ".join(term.text() for term in terms) or "0"


def _state_equation(rng, model: RandomModel, i: int) -> str:
    """tau x' = -x + terms + a sin(w t), in one of three acausal spellings."""
    x, (a, w) = f"x{i + 1}", model.forcing[i]
    rest, tau = _sum(model.state_terms[i]), model.tau[i]
    forcing = f"{_num(a)}*sin({w!r}*time)"
    spelling = int(rng.integers(3))
    if spelling == 0:
        return f"{tau!r}*der({x}) + {x} = {rest} + {forcing};"
    if spelling == 1:
        return f"{rest} = {tau!r}*der({x}) + {x} - {forcing};"
    return f"0 = {forcing} - {x} - der({x})*{tau!r} + {rest};"


def _algebraic_equation(rng, model: RandomModel, k: int) -> str:
    z, c, rest = f"z{k + 1}", model.c[k], _sum(model.alg_terms[k])
    if rng.integers(2):
        return f"{rest} = {_num(c)}*{z};"
    return f"{_num(c)}*{z} - ({rest}) = 0;"


def model_text(seed: int, model: RandomModel) -> str:
    rng = np.random.default_rng(seed + 10_000)
    lines = [f"model Random{seed}"]
    for i in range(model.n):
        kind, value = model.start[f"x{i + 1}"]
        start = f"(start = {_num(value)})" if kind == "start" else ""
        lines.append(f"  Real x{i + 1}{start};")
    lines += [f"  Real z{k + 1};" for k in range(len(model.c))]
    equations = [_state_equation(rng, model, i) for i in range(model.n)]
    equations += [_algebraic_equation(rng, model, k) for k in range(len(model.c))]
    initial = [f"x{i + 1} = {_num(v)};" if kind == "initial" else f"der(x{i + 1}) = 0;"
               for i, (kind, v) in ((i, model.start[f"x{i + 1}"]) for i in range(model.n)) if kind != "start"]
    if initial:
        lines.append("initial equation")
        lines += [f"  {e}" for e in initial]
    lines.append("equation")
    lines += [f"  {equations[j]}" for j in rng.permutation(len(equations))]
    lines.append(f"end Random{seed};")
    return "\n".join(lines) + "\n"


def _check(seed: int, tmp_path) -> None:
    model = random_model(seed)
    path = write(tmp_path, f"Random{seed}", model_text(seed, model))
    fwd = module(path, "forward")
    t = np.linspace(0.0, T_END, 61)
    x0 = model.x0()
    np.testing.assert_allclose([fwd.initial_state()[fwd.STATES.index(f"x{i + 1}")] for i in range(model.n)],
                               x0, rtol=1e-9, atol=1e-10, err_msg=path.read_text())
    res = fwd.simulate(t, None, method="LSODA", rtol=1e-10, atol=1e-12)
    ref = solve_ivp(model.rhs, (0.0, T_END), x0, t_eval=t, rtol=1e-11, atol=1e-13, method="DOP853")
    for i in range(model.n):
        err = scaled_error(res[f"x{i + 1}"], ref.y[i])
        assert err < TOLERANCE, f"x{i + 1}: {err:.2e}\n{path.read_text()}"
    env = model.algebraics(ref.y, t)
    for k in range(len(model.c)):
        z = f"z{k + 1}"
        assert scaled_error(res[z], env[z]) < TOLERANCE, f"{z}\n{path.read_text()}"


@pytest.mark.parametrize("seed", seeds(QUICK_SEEDS, SLOW_SEEDS))
def test_random_model_against_solve_ivp(seed, tmp_path):
    _check(seed, tmp_path)


STEADY_NEIGHBOUR = """
model SteadyNeighbour "y has no start value; der(y) = 0 fixes it, x keeps its start 1"
  Real y;
  Real x(start = 1);
initial equation
  der(y) = 0;
equation
  der(x) = -x + 0.5*y;
  der(y) = x - y;
end SteadyNeighbour;
"""


def test_an_initial_equation_fixes_the_state_it_names_not_a_given_start(tmp_path):
    """Found by the random models: the default start 0 of y was matched before x's given start, so
    der(y) = 0 fixed x instead, and the run started from x(0) = y(0) = 0 without a word. The
    consistent start: x(0) = 1 (its start value), y(0) = x(0) (der(y) = 0)."""
    fwd = module(write(tmp_path, "SteadyNeighbour", STEADY_NEIGHBOUR), "forward")
    x0 = dict(zip(fwd.STATES, fwd.initial_state()))
    assert (x0["x"], x0["y"]) == (1.0, 1.0)
