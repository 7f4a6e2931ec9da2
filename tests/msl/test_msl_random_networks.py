"""Generated random circuits (property tests): resistors, capacitors and inductors of the shipped
Modelica subset between random nodes, driven by a sine voltage source, connected with connect()
the way a Modelica user draws them. Each is compared with its modified nodal analysis written
by hand here, the linear DAE E z' = A z + b(t) in the node voltages, inductor currents and the
source current, reduced to an ODE on the range of E (index 1: the projected algebraic block is
invertible, else the seed's circuit is skipped for the next) and integrated by solve_ivp. The
reference knows nothing of flattening, connection sets, state selection or the generated code."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import null_space, orth

from mdlsim.compiler.pipeline import load
from tests.compiler.helpers import scaled_error, seeds

T_END = 2.0
TOLERANCE = 1e-6
#: the projected algebraic block's condition number above which a circuit counts as index > 1
INDEX_ONE_CONDITION = 1e8
QUICK_SEEDS = range(4)
SLOW_SEEDS = range(4, 34)
KINDS = {"R": "Resistor", "C": "Capacitor", "L": "Inductor"}
PARAMETER = {"R": "R", "C": "C", "L": "L"}


@dataclass(frozen=True)
class Edge:
    kind: str          # "R", "C" or "L"
    a: int             # node of pin p (0: ground)
    b: int             # node of pin n
    value: float

    @property
    def name(self) -> str:
        return f"{self.kind.lower()}{self.a}{self.b}"


@dataclass(frozen=True)
class Circuit:
    nodes: int                  # non-ground nodes 1..nodes; the source drives node 1
    edges: tuple
    amplitude: float
    frequency: float
    phase: float


def random_circuit(rng) -> Circuit:
    nodes = int(rng.integers(2, 5))
    edges = [Edge("R", k, 0, float(np.round(rng.uniform(0.5, 5.0), 3))) for k in range(1, nodes + 1)]
    for k in range(2, nodes + 1):
        edges.append(_edge(rng, k, int(rng.integers(1, k))))
    for _ in range(int(rng.integers(0, 3))):
        a, b = (int(v) for v in rng.choice(nodes + 1, size=2, replace=False))
        edges.append(_edge(rng, a, b))
    names = {}
    for e in edges:                       # (one component per kind and node pair)
        names.setdefault(e.name, e)
    return Circuit(nodes, tuple(names.values()), float(np.round(rng.uniform(0.5, 2.0), 3)),
                   float(np.round(rng.uniform(0.2, 1.5), 3)), float(np.round(rng.uniform(0.0, 1.5), 3)))


def _edge(rng, a: int, b: int) -> Edge:
    kind = str(rng.choice(list(KINDS)))
    return Edge(kind, a, b, float(np.round(rng.uniform(0.1, 2.0), 3)))


def model_text(name: str, c: Circuit) -> str:
    lines = [f"model {name}",
             "  Modelica.Electrical.Analog.Basic.Ground ground;",
             f"  Modelica.Electrical.Analog.Sources.SineVoltage source(V = {c.amplitude!r}, f = {c.frequency!r}, "
             f"phase = {c.phase!r});"]
    lines += [f"  Modelica.Electrical.Analog.Basic.{KINDS[e.kind]} {e.name}({PARAMETER[e.kind]} = {e.value!r});"
              for e in c.edges]
    lines += ["equation", "  connect(source.n, ground.p);"]
    pins = {0: "ground.p", 1: "source.p"}
    for e in c.edges:
        for pin, node in (("p", e.a), ("n", e.b)):
            if node in pins:
                lines.append(f"  connect({e.name}.{pin}, {pins[node]});")
            else:
                pins[node] = f"{e.name}.{pin}"
    lines.append(f"end {name};")
    return "\n".join(lines) + "\n"


class NodalAnalysis:
    """E z' = A z + b(t), z = (node voltages, inductor currents, source current), reduced to an
    ODE on the range of E (E is symmetric positive semidefinite)."""

    def __init__(self, c: Circuit):
        self.c = c
        self.inductors = [e for e in c.edges if e.kind == "L"]
        n, m = c.nodes, len(self.inductors)
        size = n + m + 1
        E, A = np.zeros((size, size)), np.zeros((size, size))
        for e in c.edges:
            inc = np.zeros(size)
            if e.a:
                inc[e.a - 1] += 1.0
            if e.b:
                inc[e.b - 1] -= 1.0
            if e.kind == "R":
                A[:n, :n] -= np.outer(inc[:n], inc[:n]) / e.value
            elif e.kind == "C":
                E[:n, :n] += np.outer(inc[:n], inc[:n]) * e.value
        for j, e in enumerate(self.inductors):
            inc = np.zeros(n)
            if e.a:
                inc[e.a - 1] += 1.0
            if e.b:
                inc[e.b - 1] -= 1.0
            A[:n, n + j] -= inc                 # KCL: the inductor current leaves node a
            A[n + j, :n] = inc                  # L i' = v_a - v_b
            E[n + j, n + j] = e.value
        A[0, size - 1] -= 1.0                   # the source current leaves node 1 into pin p
        A[size - 1, 0] = 1.0                    # 0 = v_1 - V sin(2 pi f t + phase)
        self.E, self.A, self.size = E, A, size
        self.P, self.Q = orth(E), null_space(E)
        block = self.Q.T @ A @ self.Q
        self.index_one = np.linalg.cond(block) < INDEX_ONE_CONDITION
        if self.index_one:
            self.block_inv = np.linalg.inv(block)
            self.M = np.linalg.inv(self.P.T @ E @ self.P)

    def b(self, t: float) -> np.ndarray:
        out = np.zeros(self.size)
        c = self.c
        out[-1] = -c.amplitude * np.sin(2 * np.pi * c.frequency * t + c.phase)
        return out

    def q_of(self, p, t):
        return -self.block_inv @ (self.Q.T @ (self.A @ (self.P @ p) + self.b(t)))

    def rhs(self, t, p):
        z = self.P @ p + self.Q @ self.q_of(p, t)
        return self.M @ (self.P.T @ (self.A @ z + self.b(t)))

    def solve(self, t: np.ndarray) -> np.ndarray:
        """z on the grid from rest (capacitor voltages and inductor currents 0: p(0) = 0)."""
        sol = solve_ivp(self.rhs, (t[0], t[-1]), np.zeros(self.P.shape[1]), t_eval=t, rtol=1e-11, atol=1e-13,
                        method="DOP853")
        return self.P @ sol.y + self.Q @ np.column_stack([self.q_of(sol.y[:, k], tk) for k, tk in enumerate(t)])

    def branch(self, z: np.ndarray, e: Edge) -> tuple[np.ndarray, np.ndarray | None]:
        """(v, i) of a component: i for resistors and inductors, None for capacitors (its i is C v')."""
        va = z[e.a - 1] if e.a else 0.0
        vb = z[e.b - 1] if e.b else 0.0
        v = va - vb
        if e.kind == "R":
            return v, v / e.value
        if e.kind == "L":
            return v, z[self.c.nodes + self.inductors.index(e)]
        return v, None


def _circuit(seed: int) -> tuple[Circuit, NodalAnalysis]:
    rng = np.random.default_rng(seed)
    while True:                          # (the next circuit of the stream where one is index 2)
        c = random_circuit(rng)
        ref = NodalAnalysis(c)
        if ref.index_one:
            return c, ref


def _check(seed: int, tmp_path) -> None:
    c, ref = _circuit(seed)
    text = model_text(f"Circuit{seed}", c)
    path = tmp_path / f"Circuit{seed}.mdl"
    path.write_text(text, encoding="utf-8")
    fwd = load(path, "forward")
    t = np.linspace(0.0, T_END, 81)
    res = fwd.simulate(t, None, method="LSODA", rtol=1e-10, atol=1e-12)
    z = ref.solve(t)
    for e in c.edges:
        v, i = ref.branch(z, e)
        for var, expected in ((f"{e.name}.v", v), (f"{e.name}.i", i)):
            if expected is None:
                continue
            err = scaled_error(res[var], expected)
            assert err < TOLERANCE, f"{var}: {err:.2e}\n{text}"


@pytest.mark.parametrize("seed", seeds(QUICK_SEEDS, SLOW_SEEDS))
def test_random_circuit_against_nodal_analysis(seed, tmp_path):
    _check(seed, tmp_path)
