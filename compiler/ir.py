"""The intermediate representations of the compiler pipeline, one type per stage.

Each pass takes one of these and returns the next (docs/architecture.md):

    flatten      class            → ``FlatModel``        (``FlatVariable``, ``FlatEquation``, ``FlatFunction``)
    symbolic     ``FlatModel``     → ``SymbolicModel``    (``SymEquation``: residuals as sympy)
    structure    ``SymbolicModel`` → ``StructuredModel``  (``Alias``, ``Reduction``, ``Block``)
    statespace   ``StructuredModel`` → ``StateSpace``     (``Interface``, ``Parameters``, ``Solution``, ...)
    inversion    ``StateSpace``    → ``InverseSystem``    (``OperatingPoint``)

Every type is a frozen dataclass built by keyword. Names are flat model names (``engine.omega``,
``i[2]``); in sympy a variable is a real ``Symbol`` of that name and ``der(x)`` the symbol
``der(x)`` (``mdlsim.compiler.symbolic``). This module imports nothing of the passes.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Mapping

import numpy as np
import sympy as sp

from mdlsim.dsl import ast
from mdlsim.dsl.ast import Span
from mdlsim.dsl.diagnostics import Diagnostic


def _view(group: str, name: str) -> property:
    """A read-only attribute ``self.<name>`` for ``self.<group>.<name>``."""
    return property(lambda self: getattr(getattr(self, group), name), doc=f"``{group}.{name}``")


# ============================================================================ flatten → FlatModel

@dataclass(frozen=True, kw_only=True)
class FlatVariable:
    """One scalar variable, parameter or constant of the flat model."""

    name: str
    type: str                               # 'Real' | 'Integer' | 'Boolean' | 'String'
    variability: str                        # 'continuous' | 'discrete' | 'parameter' | 'constant'
    causality: str                          # 'input' | 'output' | 'local'
    flow: bool = False
    binding: ast.Expr | None = None
    attributes: tuple[tuple[str, ast.Expr], ...] = ()
    description: str = ""
    top_level: bool = False                 # declared by the top model itself (its interface)
    protected: bool = False
    span: Span = field(compare=False, default=ast.NOWHERE)

    def attr(self, name: str) -> ast.Expr | None:
        for key, value in self.attributes:
            if key == name:
                return value
        return None

    @property
    def is_parameter(self) -> bool:
        return self.variability in ("parameter", "constant")


@dataclass(frozen=True, kw_only=True)
class FlatEquation:
    """``lhs = rhs`` with fully qualified names; ``origin`` says where it came from."""

    lhs: ast.Expr
    rhs: ast.Expr
    span: Span = field(compare=False, default=ast.NOWHERE)
    origin: str = "equation"                # 'equation' | 'binding' | 'connect' | 'unconnected flow'
    text: str = ""                          # the equation as written, for diagnostics


@dataclass(frozen=True, kw_only=True)
class FlatExternal:
    """The ``external "C"`` clause of a function (Modelica 12.9): the C function's name, the output
    it returns (None: none), its arguments (the function's names, ``size(a, k)``), the ``Include``
    code and the folders and libraries of its annotation (``modelica://`` URIs resolved)."""

    name: str
    result: str | None
    args: tuple[ast.Expr, ...]
    include: str = ""
    include_dirs: tuple[str, ...] = ()
    libraries: tuple[str, ...] = ()
    library_dirs: tuple[str, ...] = ()
    span: Span = field(compare=False, default=ast.NOWHERE)


@dataclass(frozen=True, kw_only=True)
class FlatFunction:
    """A user function, its algorithm with calls resolved to qualified function names."""

    name: str
    inputs: tuple[tuple[str, ast.Expr | None], ...]          # name, default
    outputs: tuple[str, ...]
    locals: tuple[tuple[str, ast.Expr | None], ...]          # protected variables, initial value
    algorithm: tuple[ast.Statement, ...]
    span: Span = field(compare=False, default=ast.NOWHERE)
    #: the array inputs and their declared sizes (an entry ':' for a size the argument gives)
    array_inputs: tuple[tuple[str, tuple[ast.Expr, ...]], ...] = ()
    #: the array outputs and protected arrays and their sizes (expressions of the inputs)
    array_variables: tuple[tuple[str, tuple[ast.Expr, ...]], ...] = ()
    #: the inputs of type Real (not Integer or Boolean): those a derivative function has derivatives of
    real_inputs: tuple[str, ...] = ()
    #: ``annotation(derivative = f_der)``: f_der's qualified name, and the inputs it has no
    #: derivatives of (``noDerivative``, ``zeroDerivative``)
    derivative: str | None = None
    no_derivative: tuple[str, ...] = ()
    #: the inputs and outputs of type Integer or Boolean (int in C)
    integer_variables: tuple[str, ...] = ()
    external: FlatExternal | None = None
    #: the inputs and outputs of an external-object type (a pointer in C, Modelica 12.9.7)
    objects: tuple[str, ...] = ()
    #: of an external object's constructor: its class's destructor (qualified)
    destructor: str | None = None
    #: the inputs, outputs and locals of a record type and their fields: a record ``r`` is the
    #: variables ``r.x``, ``r.y`` among the function's (in the order of its fields)
    records: tuple[tuple[str, tuple[str, ...]], ...] = ()


@dataclass(frozen=True, kw_only=True)
class FlatAction:
    """One equation of a when-clause's branch: ``target = value`` (kind 'assign'),
    ``reinit(target, value)``, ``assert(value, message, level)`` or ``terminate(message)``;
    ``args`` holds the message (and the level) as written."""

    kind: str                               # 'assign' | 'reinit' | 'assert' | 'terminate'
    target: str = ""
    value: ast.Expr | None = None
    args: tuple[ast.Expr, ...] = ()
    span: Span = field(compare=False, default=ast.NOWHERE)


@dataclass(frozen=True, kw_only=True)
class FlatWhen:
    """``when c1 then ... elsewhen c2 then ... end when;`` (or an ``assert`` equation, a clause
    whose one branch fires where its condition is false, also at the start: ``checked_at_start``;
    or a when-statement of an algorithm section, ``section``)."""

    branches: tuple[tuple[ast.Expr, tuple[FlatAction, ...]], ...]
    span: Span = field(compare=False, default=ast.NOWHERE)
    branch_spans: tuple[Span, ...] = ()
    checked_at_start: bool = False
    #: the algorithm section of a when-statement (its clauses may assign the same variable), -1: an equation
    section: int = -1


@dataclass(frozen=True, kw_only=True)
class FlatPartition:
    """A clocked base partition (Modelica 16.7): its equations, solved at every tick of its base
    clock ``sample(0, interval)`` (``interval`` in seconds), with the clocked operators rewritten
    (``previous(x)`` is ``pre(x)``, ``sample(u, c)`` is ``u``). ``clocks`` gives each equation and
    each variable its sub-clock as (factor, shift) in base ticks: it is active at the base ticks
    k with k >= shift and (k - shift) divisible by factor."""

    interval: ast.Expr
    equations: tuple[FlatEquation, ...]
    variables: tuple[str, ...]
    equation_clocks: tuple[tuple[int, int], ...]
    variable_clocks: tuple[tuple[int, int], ...]
    span: Span = field(compare=False, default=ast.NOWHERE)


@dataclass(frozen=True, kw_only=True)
class FlatModel:
    """A model instantiated into scalar variables and equations (no classes, no connections left)."""

    name: str
    file: str
    variables: tuple[FlatVariable, ...]
    equations: tuple[FlatEquation, ...]
    initial_equations: tuple[FlatEquation, ...] = ()
    functions: tuple[FlatFunction, ...] = ()
    inverse: ast.InverseSpec | None = None
    description: str = ""
    connections: int = 0                    # number of connection sets expanded
    whens: tuple[FlatWhen, ...] = ()        # when-equations and assert-equations (hybrid models)
    partitions: tuple[FlatPartition, ...] = ()   # clocked partitions (synchronous models)

    def variable(self, name: str) -> FlatVariable | None:
        for v in self.variables:
            if v.name == name:
                return v
        return None

    def function(self, name: str) -> FlatFunction | None:
        for f in self.functions:
            if f.name == name:
                return f
        return None


# ============================================================================ symbolic → SymbolicModel

@dataclass(frozen=True, kw_only=True)
class WhenAction:
    """A when-branch's equation in sympy (``FlatAction``): ``value`` is the new value of
    ``target`` (Booleans as 1/0) or, for 'assert', the condition that must hold."""

    kind: str
    target: str = ""
    value: sp.Basic = sp.Integer(0)
    message: str = ""
    level: str = "error"                    # 'error' | 'warning' (assert)
    span: Span = field(compare=False, default=ast.NOWHERE)
    where: str = ""                         # the place its messages name (default: the span's File.mdl:LINE)


@dataclass(frozen=True, kw_only=True)
class WhenBranch:
    """One branch of a when-clause: it fires where ``condition`` becomes true (and no earlier
    branch of its clause fires). ``pre(v)`` is the symbol ``pre(v)``, ``sample(...)`` the
    symbols of ``Hybrid.samples``, ``initial()``/``terminal()`` their symbols."""

    condition: sp.Basic
    actions: tuple[WhenAction, ...]
    span: Span = field(compare=False, default=ast.NOWHERE)
    text: str = ""                          # 'File.mdl:LINE when h <= 0', for messages


@dataclass(frozen=True, kw_only=True)
class WhenClause:
    branches: tuple[WhenBranch, ...]
    span: Span = field(compare=False, default=ast.NOWHERE)
    checked_at_start: bool = False
    #: an equation ``v = f(pre(v), ...)`` (mdlsim.compiler.discrete_equations): its one branch acts
    #: at every step of an event iteration where its condition holds, not only where it rises
    level: bool = False


@dataclass(frozen=True, kw_only=True)
class Hybrid:
    """The discrete part of a model (Modelica 8.5-8.6): its when-clauses, the ``sample(start,
    interval)`` calls they hold (in parameters), and the variables the when-clauses assign, which
    the continuous system carries as states whose derivative is zero."""

    clauses: tuple[WhenClause, ...] = ()
    samples: tuple[tuple[sp.Expr, sp.Expr], ...] = ()
    discrete_states: tuple[str, ...] = ()
    time_events: tuple[sp.Expr, ...] = ()   # where a condition on time alone switches (time >= T)

@dataclass(frozen=True, kw_only=True)
class SymEquation:
    """One equation as the residual ``lhs - rhs`` (sympy), with the place it was written."""

    residual: sp.Expr
    span: Span = field(compare=False, default=ast.NOWHERE)
    text: str = ""
    origin: str = "equation"

    def describe(self) -> str:
        where = f"{self.span.file}:{self.span.line}" if self.span.line else self.span.file
        if self.origin in ("connect", "unconnected flow", "binding"):
            return f"{where} ({self.origin}: {self.text})" if self.text else f"{where} ({self.origin})"
        return f"line {self.span.line} '{self.text}'" if self.text else where


@dataclass(frozen=True, kw_only=True)
class SymbolicModel:
    """The model as sympy: unknowns, inputs, parameters (kept symbolic) and residual equations."""

    name: str
    file: str
    unknowns: tuple[str, ...]                      # continuous variables determined by equations
    inputs: tuple[str, ...]                        # top-level inputs, continuous and discrete
    outputs: tuple[str, ...]                       # top-level outputs
    discrete: frozenset[str]                       # Integer/Boolean inputs: piecewise constant, der = 0
    parameters: tuple[str, ...]                    # free parameters (values can be set at run time)
    parameter_values: Mapping[str, float]
    dependent: tuple[tuple[str, sp.Expr], ...]     # parameters computed from others, in order
    equations: tuple[SymEquation, ...]
    initial_equations: tuple[SymEquation, ...]
    variables: Mapping[str, FlatVariable]          # every flat variable by name (attributes, spans)
    starts: Mapping[str, sp.Expr]                  # start values (in parameters)
    inverse: ast.InverseSpec | None = None
    description: str = ""
    hybrid: Hybrid | None = None
    table_files: tuple[str, ...] = ()              # CSV files of table1D/table2D (compile cache inputs)
    warnings: tuple[Diagnostic, ...] = ()          # e.g. a parameter whose value is its start value
    #: pre(v) outside when-clauses (read as v), with where each was written
    pre_reads: tuple[tuple[str, Span], ...] = field(compare=False, default=())


# ============================================================================ structure → StructuredModel

@dataclass(frozen=True, kw_only=True)
class Assignment:
    """``var := expr`` computed from variables known before it."""

    var: sp.Symbol
    expr: sp.Expr
    source: int = -1                 # index of the equation it came from


@dataclass(frozen=True, kw_only=True)
class NewtonBlock:
    """Solve ``residuals(tears) = 0`` numerically; ``inner`` computes the torn-out unknowns from the
    tears; ``jacobian[i][j] = d residual_i / d tear_j`` with the inner assignments substituted."""

    tears: tuple[sp.Symbol, ...]
    inner: tuple[Assignment, ...]
    residuals: tuple[sp.Expr, ...]
    jacobian: tuple[tuple[sp.Expr, ...], ...]
    sources: tuple[int, ...] = ()

    @property
    def unknowns(self) -> tuple[sp.Symbol, ...]:
        return self.tears + tuple(a.var for a in self.inner)


#: one step of a BLT-sorted solution: an explicit assignment or an implicit (Newton) block
Block = Assignment | NewtonBlock


def map_expressions(block: Block, fn) -> Block:
    """``block`` with ``fn`` applied to each of its expressions: an assignment's, or a Newton
    block's inner assignments, residuals and Jacobian entries (its unknowns stay)."""
    if isinstance(block, Assignment):
        return replace(block, expr=fn(block.expr))
    return replace(block, inner=tuple(replace(a, expr=fn(a.expr)) for a in block.inner),
                   residuals=tuple(fn(r) for r in block.residuals),
                   jacobian=tuple(tuple(fn(e) for e in row) for row in block.jacobian))


# ============================================================================ vectorise → Plan

@dataclass(frozen=True, kw_only=True)
class Slice:
    """Where the elements of one operand of a ``Run`` are: rows ``start``, ``start + step``, ...
    of ``source`` (``"x"``: the states, ``"u"``: the inputs, else the ``key`` of an earlier run)."""

    source: str
    start: int
    step: int


@dataclass(frozen=True, kw_only=True)
class Run:
    """Assignments of the same expression over a range of array elements, computed as one array
    operation: element ``j`` is ``template`` with each placeholder of ``operands`` standing for
    element ``j`` of its ``Slice``; ``targets[j]`` is what ``blocks[j]`` assigns."""

    key: str                                      # its name as model text: "der(T[2])..der(T[5])"
    blocks: tuple[int, ...]                       # the assignments it replaces, in element order
    targets: tuple[sp.Symbol, ...]
    template: sp.Expr
    operands: tuple[tuple[sp.Symbol, Slice], ...]  # placeholder -> where its elements are
    sources: tuple[int, ...] = ()                 # the equations they come from, once each

    @property
    def length(self) -> int:
        return len(self.blocks)


@dataclass(frozen=True, kw_only=True)
class Plan:
    """What a generated function computes, in order: the index of a block (emitted as it is) or a
    ``Run`` (emitted as one array operation)."""

    items: tuple[int | Run, ...]

    @property
    def runs(self) -> tuple[Run, ...]:
        return tuple(i for i in self.items if isinstance(i, Run))


@dataclass(frozen=True, kw_only=True)
class Alias:
    """``name = coefficient * target`` (``target`` None: ``name = coefficient``)."""

    name: str
    coefficient: sp.Expr
    target: str | None


@dataclass(frozen=True, kw_only=True)
class Reduction:
    """What index reduction did, for ``mdlc info``."""

    differentiated: tuple[str, ...] = ()          # descriptions of the differentiated equations
    dummy_derivatives: tuple[str, ...] = ()       # variables demoted from state to algebraic
    index: int = 1                                # differentiation index before reduction (1 if none)


@dataclass(frozen=True, kw_only=True)
class StructuredModel:
    """The states and a BLT-sorted sequence of blocks that computes every other unknown and the
    state derivatives from the states, inputs, parameters and time."""

    name: str
    file: str
    states: tuple[str, ...]
    algebraics: tuple[str, ...]                   # every other unknown, in block order
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    discrete: frozenset[str]
    parameters: tuple[str, ...]
    parameter_values: Mapping[str, float]
    dependent: tuple[tuple[str, sp.Expr], ...]
    blocks: tuple[Block, ...]
    equations: tuple[SymEquation, ...]            # the equations the blocks came from (incl. differentiated)
    aliases: tuple[Alias, ...]
    reduction: Reduction
    starts: Mapping[str, sp.Expr]
    variables: Mapping[str, FlatVariable]
    inverse: ast.InverseSpec | None = None
    description: str = ""
    n_equations: int = 0                          # equations of the flat model
    initial_equations: tuple[SymEquation, ...] = ()   # as written (aliases not substituted)
    hybrid: Hybrid | None = None                  # as written (aliases not substituted)


# ============================================================================ initialization → InitialSystem

@dataclass(frozen=True, kw_only=True)
class InitialCondition:
    """One equation of the initial system beyond the model's own (Modelica 8.6): an initial
    equation, a start value with ``fixed = true``, or the start value of a state that nothing else
    fixes; ``residual = 0`` at t0, in the model's symbols (aliases substituted)."""

    residual: sp.Expr
    kind: str                                     # 'initial equation' | 'fixed start value' | 'start value'
    variable: str = ""                            # whose start value it is (the two start kinds)
    span: Span = field(compare=False, default=ast.NOWHERE)
    text: str = ""                                # as written; for start values 'x = <start>'

    def describe(self) -> str:
        line = f"line {self.span.line}" if self.span.line else self.span.file
        if self.kind == "initial equation":
            return f"{line} '{self.text}'" if self.text else line
        if self.kind == "fixed start value":
            return f"the start value of '{self.variable}' (fixed = true, {line})"
        return f"the start value of '{self.variable}' ({line})"


@dataclass(frozen=True, kw_only=True)
class InitialValue:
    """How one state gets its value at t0 (for ``mdlc info``)."""

    state: str
    by: str                                       # 'initial equation' | 'fixed start value' |
    #                                               'start value (not fixed)' | 'several conditions'
    conditions: tuple[str, ...]                   # the conditions it follows from, described


@dataclass(frozen=True, kw_only=True)
class InitialSystem:
    """The initial system solved for the states at t0: the conditions that hold there besides the
    model's equations, and the blocks (BLT order) that compute the states from them, with the
    model's explicit blocks substituted (closed forms in parameters, inputs, known inputs, t0)."""

    states: tuple[str, ...]
    conditions: tuple[InitialCondition, ...]      # one per state, in matching order
    blocks: tuple[Block, ...]                     # the states from the conditions
    guesses: Mapping[str, float]                  # Newton's start values (the states' start values)
    values: tuple[InitialValue, ...]              # per state, in ``states`` order
    warnings: tuple[Diagnostic, ...] = ()         # severity 'warning'


@dataclass(frozen=True, kw_only=True)
class InverseInitial:
    """eta(t0) of an inverse run: the initial system's conditions that the prescribed outputs
    leave in force (the others fix states the outputs determine), completed for the remaining
    zero-dynamics coordinates by their default start (the quasi-static one, der(eta) = 0, for
    stable nonlinear zero dynamics; the operating point otherwise); ``residuals = 0`` at t0 is
    solved for eta with the states from psi^-1 and the inputs from (3.9). No residuals: no condition
    is left in force, and the run starts as its zero dynamics' class says."""

    residuals: tuple[sp.Expr, ...] = ()           # in the model's symbols
    kept: tuple[str, ...] = ()                    # the conditions that fix eta(0), described
    overridden: tuple[str, ...] = ()              # conditions the prescribed outputs override


# ============================================================================ statespace → StateSpace

@dataclass(frozen=True, kw_only=True)
class EventCondition:
    """``symbol`` stands for the relational ``condition``; ``crossing`` is zero on its surface."""

    symbol: sp.Symbol
    condition: sp.Basic           # in terms of block variables
    crossing: sp.Expr


@dataclass(frozen=True, kw_only=True)
class Interface:
    """The variables of x' = f(x, u, w, t), y = h(x, u, w, t) by role (the generated-code contract)."""

    states: tuple[str, ...]                        # x: under der() after index reduction, declaration order
    inputs: tuple[str, ...]                        # u: solved for by the inverse problem
    known: tuple[str, ...]                         # w: the other inputs
    outputs: tuple[str, ...]                       # y: the prescribed outputs
    extra_outputs: tuple[str, ...]                 # the model's other outputs, computed in both modes
    discrete: frozenset[str]                       # Integer/Boolean inputs (piecewise constant)


@dataclass(frozen=True, kw_only=True)
class Parameters:
    """Free parameters (their values can be set at run time) and those computed from them."""

    names: tuple[str, ...]
    values: Mapping[str, float]
    dependent: tuple[tuple[str, sp.Expr], ...]     # in evaluation order


@dataclass(frozen=True, kw_only=True)
class Solution:
    """The solved equations: blocks, switching conditions, outputs and, when every block is
    explicit, the closed forms f and h."""

    blocks: tuple[Block, ...]                      # with event conditions replaced by their symbols
    events: tuple[EventCondition, ...]
    output_exprs: tuple[sp.Expr, ...]              # outputs + extra outputs, in block variables
    known_blocks: tuple[Assignment, ...] = ()      # piecewise-constant variables kept as symbols in f, h
    f: tuple[sp.Expr, ...] | None = None           # closed forms in x, u, w, p, t (real conditions)
    h: tuple[sp.Expr, ...] | None = None           # closed forms of outputs + extra outputs


@dataclass(frozen=True, kw_only=True)
class StartValues:
    """Start values, as expressions in the parameters, and the numeric guesses of Newton unknowns."""

    states: tuple[sp.Expr, ...]                    # x0
    inputs: tuple[sp.Expr, ...]                    # u0
    known: tuple[sp.Expr, ...]                     # w0
    guesses: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class Attributes:
    """What the declarations say about the variables beyond their equations."""

    limits: Mapping[str, tuple[float | None, float | None]]   # min, max of inputs and states
    units: Mapping[str, str]
    descriptions: Mapping[str, str]
    nominal: tuple[float, ...] = ()                # size of each state (nominal attribute, else 1)
    declared: tuple[str, ...] = ()                 # every variable but parameters and constants, in declaration order


@dataclass(frozen=True, kw_only=True)
class StateSpace:
    """The explicit state-space form x' = f(x, u, w, t), y = h(x, u, w, t) of a model."""

    name: str
    file: str
    description: str
    interface: Interface
    params: Parameters
    solution: Solution
    starts: StartValues
    attributes: Attributes
    aliases: tuple[Alias, ...]
    reduction: Reduction
    eta_hint: tuple[str, ...] | None = None        # from the inverse annotation or the command line
    eta_hint_source: str = ""
    hybrid: Hybrid | None = None                   # in block variables (aliases substituted)

    # the flat names code generation reads
    states = _view("interface", "states")
    inputs = _view("interface", "inputs")
    known = _view("interface", "known")
    outputs = _view("interface", "outputs")
    extra_outputs = _view("interface", "extra_outputs")
    discrete = _view("interface", "discrete")
    parameters = _view("params", "names")
    parameter_values = _view("params", "values")
    dependent = _view("params", "dependent")
    blocks = _view("solution", "blocks")
    events = _view("solution", "events")
    output_exprs = _view("solution", "output_exprs")
    known_blocks = _view("solution", "known_blocks")
    f = _view("solution", "f")
    h = _view("solution", "h")
    x0 = _view("starts", "states")
    u0 = _view("starts", "inputs")
    w0 = _view("starts", "known")
    guesses = _view("starts", "guesses")
    input_limits = _view("attributes", "limits")
    units = _view("attributes", "units")
    descriptions = _view("attributes", "descriptions")
    nominal = _view("attributes", "nominal")
    declared = _view("attributes", "declared")

    @property
    def implicit(self) -> bool:
        return any(isinstance(b, NewtonBlock) for b in self.solution.blocks)


# ============================================================================ inversion → InverseSystem

@dataclass(frozen=True, kw_only=True)
class OperatingPoint:
    """The point of the linearisation of the zero dynamics."""

    values: Mapping[str, float]          # states, inputs, known inputs (by name)
    source: str                          # 'start values' | 'given (--at)' | ...


@dataclass(frozen=True, kw_only=True)
class InverseSystem:
    """The stable-inversion form of a state space (thesis chapter 3): relative degree, ξ, η, ψ⁻¹,
    u = β⁻¹(y⁽ʳ⁾ − α) (3.9), the zero dynamics η′ = s(η, Y) (3.10) and their linearisation."""

    statespace: StateSpace
    relative_degree: tuple[int, ...]
    xi: tuple[sp.Expr, ...]                      # ξ in output order, functions of x (and w, t)
    y_symbols: tuple[tuple[sp.Symbol, ...], ...]  # per output (y, y', ..., y^(r))
    eta: tuple[str, ...]
    eta_reason: str
    psi_blocks: tuple[Block, ...]                # non-η states from (Y, η)
    psi_closed: bool
    phi_r: tuple[sp.Expr, ...]                   # y_i^(r_i) = φ_r,i(x, u)
    affine: bool
    alpha: tuple[sp.Expr, ...]                   # φ_r at u = 0 (affine case)
    beta: tuple[tuple[sp.Expr, ...], ...]        # ∂φ_r/∂u
    f_eta: tuple[sp.Expr, ...]                   # η' = f_η(x, u)
    jac_psi: tuple[tuple[sp.Expr, ...], ...]     # ∂(ξ, η)/∂x
    phi_x: tuple[tuple[sp.Expr, ...], ...]       # ∂φ_r/∂x
    f_eta_x: tuple[tuple[sp.Expr, ...], ...]
    f_eta_u: tuple[tuple[sp.Expr, ...], ...]
    operating_point: OperatingPoint
    decoupling: np.ndarray                       # β̃ at the operating point
    zd_matrix: np.ndarray                        # ∂s/∂η at the operating point
    zd_eigenvalues: np.ndarray
    zd_class: str
    zd_linear: bool                              # s(η, Y) is linear in η with constant coefficients
    singular_where: tuple[str, ...] = ()         # where β vanishes (relative degree undefined)
    singular_conditions: tuple[sp.Basic, ...] = ()   # the if-expression conditions where an entry of β is 0
    notes: tuple[str, ...] = ()
    #: the delays of known signals, known inputs of the inverse (compiler.inverse_delays.KnownDelay)
    known_delays: tuple = ()
