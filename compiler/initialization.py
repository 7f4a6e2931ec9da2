"""Initialization: the initial system of a model and its solution for the states at t0.

``initialize(model)`` takes a ``StructuredModel`` and returns an ``InitialSystem``. As Modelica
defines it (specification section 8.6), the initial system is the model's equations, its initial
equations and the start values of the variables with ``fixed = true``. The model's blocks already
compute every algebraic variable and every derivative from the states, so what remains is one
condition per state:

1. the conditions: start values with ``fixed = true`` (of any variable, a state or not), then
   the initial equations, with the model's aliases substituted;
2. where they do not fix every state, the start value of a state whose ``fixed`` is not given is
   used (with a warning): a start value with ``fixed = false`` stays a guess; start values the
   model gives come before the default 0, and the states an initial equation names last, so that
   ``der(y) = 0`` fixes y rather than a neighbour whose start value would be dropped;
3. which conditions fix which states is a bipartite matching (conditions × states, each
   condition depending on the states its variables are computed from), made one condition at a
   time in that order (Kuhn's augmenting paths): a start value that would over-determine the
   system is left out; a fixed start value or an initial equation that cannot be matched is an
   error naming it (over-determined), a state left without a condition is an error naming the
   states the conditions do not determine (under-determined);
4. the conditions, with the model's explicit blocks substituted, are sorted into blocks (BLT)
   and solved like the model's own: in closed form where the compiler can, otherwise by a
   Newton solve from the states' start values.

``initial()`` is true here and false everywhere else.

``for_inverse(model, initial, inverse)`` is the same matching for an inverse run: there the
prescribed outputs fix ξ(t0) and (3.9) the inputs, so the conditions are matched after them, and
those that still find a state fix η(t0); the others are overridden by the outputs.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import sympy as sp
from scipy.sparse import csr_matrix

from mdlsim.dsl import ast
from mdlsim.dsl.diagnostics import Diagnostic, MdlError

from . import algebra
from .delays import undelayed_blocks
from .ir import (Assignment, Block, InitialCondition, InitialSystem, InitialValue, InverseInitial, InverseSystem,
                 NewtonBlock, StructuredModel)
from .structural.blt import block_lower_triangular
from .structural.matching import dulmage_mendelsohn
from .symbolic import INITIAL, der_symbol, pre_symbol, var_symbol

#: the kinds of condition, in the order they are matched
FIXED, EQUATION, START = "fixed start value", "initial equation", "start value"


# ============================================================================ the conditions

def _fixed(var) -> bool | None:
    """The ``fixed`` attribute of a declaration: True, False, or None where it is not given."""
    expr = var.attr("fixed")
    if expr is None:
        return None
    if isinstance(expr, ast.Bool):
        return expr.value
    raise MdlError(Diagnostic(f"the fixed attribute of '{var.name}' must be true or false", expr.span))


def _alias_substitution(st: StructuredModel) -> dict[sp.Symbol, sp.Expr]:
    """Eliminated aliases (and their derivatives) in terms of the variables that stayed."""
    sub: dict[sp.Symbol, sp.Expr] = {}
    for a in st.aliases:
        target = var_symbol(a.target) * a.coefficient if a.target else a.coefficient
        sub[var_symbol(a.name)] = target
        # alias coefficients are parameters: constant in time
        sub[der_symbol(a.name)] = der_symbol(a.target) * a.coefficient if a.target else sp.Integer(0)
    return sub


def _start(st: StructuredModel, name: str) -> sp.Expr:
    """The start value of ``name`` in parameters (Modelica's default: 0)."""
    return sp.sympify(st.starts.get(name, sp.Integer(0)))


def _start_condition(st: StructuredModel, name: str, kind: str, aliases) -> InitialCondition:
    var = st.variables[name]
    start_attr = var.attr("start")
    span = start_attr.span if start_attr is not None else var.span
    if kind == FIXED and var.attr("fixed") is not None:
        span = var.attr("fixed").span
    start = _start(st, name)
    return InitialCondition(residual=var_symbol(name).xreplace(aliases) - start, kind=kind, variable=name,
                            span=span, text=f"{name} = {_shown_value(start)}")


def _shown_value(expr: sp.Expr) -> str:
    """A start value as the modeller wrote it: a number in its shortest form, else the expression."""
    return f"{float(expr):.10g}" if expr.is_number else str(expr)


def _fixed_conditions(st: StructuredModel, aliases) -> list[InitialCondition]:
    """``v = v.start`` for every variable with ``fixed = true`` (a parameter of ``fixed = false``
    is a variable by now: mdlsim.compiler.computed_parameters); for a discrete variable an
    equation computes (not a state), fixed = true means pre(v) = v.start (Modelica 8.6), which
    only the initial equations read (mdlsim.compiler.initial_pre)."""
    out = []
    states = {var_symbol(n) for n in st.states}
    for name, var in st.variables.items():
        fixed = _fixed(var)
        if var.is_parameter:
            continue
        computed = ((var.type in ("Integer", "Boolean") or var.variability == "discrete")
                    and not var_symbol(name).xreplace(aliases).free_symbols & states)
        if fixed and name not in st.inputs and name not in st.discrete and not computed:
            out.append(_start_condition(st, name, FIXED, aliases))
    return out


def _equation_conditions(st: StructuredModel, aliases, unknowns: set) -> list[InitialCondition]:
    out = []
    for eq in st.initial_equations:
        residual = eq.residual.xreplace(aliases)
        if not residual.free_symbols & unknowns:
            raise MdlError(Diagnostic(f"the initial equation '{eq.text}' contains no variable of the model "
                                      "(only parameters, inputs or time): it cannot fix an initial value",
                                      eq.span))
        out.append(InitialCondition(residual=residual, kind=EQUATION, span=eq.span, text=eq.text))
    return out


def _optional_starts(st: StructuredModel, names: list[str], required, aliases) -> list[InitialCondition]:
    """The start values that may fix the states the required conditions leave free, in the order
    they are matched: a start value the model gives before the default 0, and among each, the
    states an initial equation names (``der(x) = 0`` is about x) last. The matching keeps the
    first that fit: an initial equation then fixes the state it names, not a neighbour of it
    whose given start value would be dropped for its default."""
    named = set().union(*(c.residual.free_symbols for c in required if c.kind == EQUATION)) if required else set()

    def rank(name: str) -> tuple[bool, bool]:
        return name not in st.starts, bool({var_symbol(name), der_symbol(name)} & named)

    return [_start_condition(st, n, START, aliases) for n in sorted(names, key=rank)]


def _assigned_at_initial(st: StructuredModel) -> dict[str, object]:
    """The variables a when-branch assigns at the start (its condition holds with initial()
    true, as ``when {initial(), sample(...)}``), each with its branch."""
    out: dict[str, object] = {}
    for clause in (st.hybrid.clauses if st.hybrid is not None else ()):
        for branch in clause.branches:
            if sp.sympify(branch.condition).xreplace({INITIAL: sp.true}) == sp.true:
                for a in branch.actions:
                    if a.kind == "assign":
                        out.setdefault(a.target, branch)
                break                        # (the first branch that fires takes the clause)
    return out


def _overwritten_at_initial(st: StructuredModel) -> set[str]:
    """The variables a when-branch assigns at initial() whose pre() nothing reads: their value
    before that first firing is never used, so a start value with ``fixed = false`` (Modelica's
    "a guess") does not leave them undetermined (OpenModelica's TestTwoOut: ``Real out(fixed =
    false)`` set by ``when {sample(0, 0.1), initial()}``)."""
    at_initial = _assigned_at_initial(st)
    if not at_initial:
        return set()
    read: set = set()
    for clause in st.hybrid.clauses:
        for branch in clause.branches:
            read |= sp.sympify(branch.condition).free_symbols
            for a in branch.actions:
                read |= sp.sympify(a.value).free_symbols
    for b in st.blocks:
        for e in (b.expr,) if isinstance(b, Assignment) else b.residuals:
            read |= e.free_symbols
    return {n for n in at_initial if pre_symbol(n) not in read}


def _refuse_initial_firing(st: StructuredModel, required: list[InitialCondition]) -> None:
    """An initial equation on a variable that a when-clause assigns at initial(): in Modelica
    its pre(v) is then an unknown of the initial system, told apart from v after that first
    firing (``d = 1`` with ``d = pre(d) + 0.1`` gives pre(d) = 0.9); the initial system here
    has one value per variable, so such a model is refused rather than started wrong."""
    at_initial = _assigned_at_initial(st)
    if not at_initial:
        return
    for c in required:
        named = sorted(n for n in at_initial if var_symbol(n) in c.residual.free_symbols) if c.kind == EQUATION else []
        if named:
            branch = at_initial[named[0]]
            where = branch.text.split(" ", 1)[0] if branch.text else "a when-clause"
            raise MdlError(Diagnostic(
                f"the initial equation '{c.text}' is on '{named[0]}', which the when-clause at {where} assigns "
                f"at initial(): an initial equation on such a variable (its value before and after that first "
                f"firing, pre({named[0]}) and {named[0]}) is not supported; give '{named[0]}' a start value "
                f"instead (with fixed = true it is pre({named[0]}) at the start)", c.span, file=st.file))


# ============================================================================ the model's blocks

@dataclass
class _Closure:
    """The model's blocks as seen from the states: each block variable's closed form (explicit
    blocks) or the states it depends on (the unknowns of Newton blocks, which stay symbols)."""

    closed: dict[sp.Symbol, sp.Expr] = field(default_factory=dict)
    implicit: dict[sp.Symbol, frozenset[sp.Symbol]] = field(default_factory=dict)

    def depends(self, expr: sp.Expr, states: set[sp.Symbol]) -> set[sp.Symbol]:
        out = set(expr.free_symbols & states)
        for s in expr.free_symbols:
            out |= self.implicit.get(s, frozenset())
        return out


def _needed(blocks, symbols: set[sp.Symbol]) -> list[int]:
    """The blocks ``symbols`` depend on, transitively, in block order."""
    need, keep = set(symbols), []
    for k in range(len(blocks) - 1, -1, -1):
        b = blocks[k]
        provides = {b.var} if isinstance(b, Assignment) else set(b.unknowns)
        if provides & need:
            keep.append(k)
            exprs = [b.expr] if isinstance(b, Assignment) else list(b.residuals) + [a.expr for a in b.inner]
            for e in exprs:
                need |= e.free_symbols
    return keep[::-1]


def _closure(st: StructuredModel, symbols: set[sp.Symbol], states: set[sp.Symbol]) -> _Closure:
    out = _Closure()
    on_init = {INITIAL: sp.true}
    for k in _needed(st.blocks, symbols):
        b = st.blocks[k]
        if isinstance(b, Assignment):
            out.closed[b.var] = b.expr.xreplace(on_init).xreplace(out.closed)
            continue
        deps: set[sp.Symbol] = set()
        for e in list(b.residuals) + [a.expr for a in b.inner]:
            deps |= out.depends(e.xreplace(out.closed), states)
        for s in b.unknowns:
            out.implicit[s] = frozenset(deps)
    return out


# ============================================================================ matching

class _Matching:
    """Conditions matched to states one at a time by augmenting paths (Kuhn): a row that finds
    none leaves the matching as it was."""

    def __init__(self, n_states: int):
        self.rows: list[list[int]] = []
        self.row_of_col = [-1] * n_states
        self.col_of_row: list[int] = []

    def add(self, incidence: list[int]) -> bool:
        self.rows.append(incidence)
        self.col_of_row.append(-1)
        return self._augment(len(self.rows) - 1, set())

    def drop_last(self) -> None:
        self.rows.pop()
        self.col_of_row.pop()

    def _augment(self, row: int, seen: set[int]) -> bool:
        # iterative depth-first search for an augmenting path from ``row``
        stack = [(row, iter(self.rows[row]))]
        parent: dict[int, tuple[int, int]] = {}
        while stack:
            r, cols = stack[-1]
            advanced = False
            for c in cols:
                if c in seen:
                    continue
                seen.add(c)
                owner = self.row_of_col[c]
                if owner < 0:
                    self._flip(r, c, parent)
                    return True
                parent[owner] = (r, c)
                stack.append((owner, iter(self.rows[owner])))
                advanced = True
                break
            if not advanced:
                stack.pop()
        return False

    def _flip(self, r: int, c: int, parent: dict[int, tuple[int, int]]) -> None:
        while True:
            previous = self.col_of_row[r]
            self.col_of_row[r] = c
            self.row_of_col[c] = r
            if r not in parent:
                return
            r, c = parent[r]
            assert previous == c


# ============================================================================ the pass

def initialize(st: StructuredModel) -> InitialSystem:
    """The initial system of ``st`` solved for its states (see the module docstring)."""
    st = dataclasses.replace(st, blocks=undelayed_blocks(st.blocks))
    states = [var_symbol(n) for n in st.states]
    state_set = set(states)
    aliases = _alias_substitution(st)
    unknowns = state_set | {der_symbol(n) for n in st.states} | _block_unknowns(st)
    required = _fixed_conditions(st, aliases) + _equation_conditions(st, aliases, unknowns)
    _refuse_initial_firing(st, required)
    fixed_given = {c.variable for c in required if c.kind == FIXED}
    overwritten = _overwritten_at_initial(st)
    optional = _optional_starts(st, [n for n in st.states if n not in fixed_given
                                     and (_fixed(st.variables[n]) is None or n in overwritten)], required, aliases)
    symbols = set().union(*(c.residual.free_symbols for c in required + optional)) if required + optional else set()
    closure = _closure(st, symbols, state_set)
    index = {s: j for j, s in enumerate(states)}

    def reduced(c: InitialCondition) -> sp.Expr:
        return c.residual.xreplace({INITIAL: sp.true}).xreplace(closure.closed)

    matching = _Matching(len(states))
    kept: list[InitialCondition] = []
    residuals: list[sp.Expr] = []
    for c in required + optional:
        r = reduced(c)
        incidence = sorted(index[s] for s in closure.depends(r, state_set))
        if matching.add(incidence):
            kept.append(c)
            residuals.append(r)
            continue
        matching.drop_last()
        if c.kind != START:
            raise _over_determined(st, c, required, kept, residuals, closure, state_set)
    unmatched = [states[j].name for j, r in enumerate(matching.row_of_col) if r < 0]
    if unmatched:
        raise _under_determined(st, kept, residuals, closure, states, unmatched)
    blocks, order = _solve(st, kept, residuals, closure, states)
    return InitialSystem(states=st.states, conditions=tuple(kept), blocks=tuple(blocks),
                         guesses=_guesses(st, blocks), values=_values(st, kept, order),
                         warnings=tuple(_warnings(st, kept)))


def _block_unknowns(st: StructuredModel) -> set[sp.Symbol]:
    out: set[sp.Symbol] = set()
    for b in st.blocks:
        out |= {b.var} if isinstance(b, Assignment) else set(b.unknowns)
    return out


# ============================================================================ solving

def _solve(st, kept, residuals, closure: _Closure, states):
    """BLT of the conditions over the states, each block solved (closed form, else Newton)."""
    index = {s: j for j, s in enumerate(states)}
    rows, cols = [], []
    for i, r in enumerate(residuals):
        for s in closure.depends(r, set(states)):
            rows.append(i)
            cols.append(index[s])
    graph = csr_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(len(residuals), len(states)))
    order = block_lower_triangular(graph)
    blocks: list[Block] = []
    for eqs, unk in order:
        res = [residuals[i] for i in eqs]
        implicit = [s for r in res for s in r.free_symbols if s in closure.implicit]
        if implicit:
            raise MdlError(Diagnostic(
                "the initial system needs a variable the model solves by Newton ("
                + ", ".join(sorted({s.name for s in implicit})) + ") to fix its states: this is not supported yet",
                kept[eqs[0]].span, file=st.file))
        try:
            blocks.extend(algebra.solve_block(res, [states[j] for j in unk], list(eqs), keep_roots=True))
        except ValueError:
            raise MdlError(Diagnostic("the initial system is structurally singular",
                                      kept[eqs[0]].span, file=st.file,
                                      notes=tuple(kept[i].describe() for i in eqs))) from None
    return blocks, order


def _guesses(st: StructuredModel, blocks) -> dict[str, float]:
    """Newton's start values: the start values of the states a block solves for, at the default
    parameter values (0 where they cannot be evaluated)."""
    values = {var_symbol(n): float(v) for n, v in st.parameter_values.items()}
    for n, expr in st.dependent:
        values[var_symbol(n)] = expr.xreplace(values)
    out = {}
    for b in blocks:
        if isinstance(b, NewtonBlock):
            for s in b.unknowns:
                try:
                    out[s.name] = float(_start(st, s.name).xreplace(values))
                except (TypeError, ValueError):
                    out[s.name] = 0.0
    return out


def _values(st: StructuredModel, kept: list[InitialCondition], order) -> list[InitialValue]:
    """For each state, the conditions of the block that solves for it."""
    block_of_state: dict[int, int] = {}
    for k, (_, unk) in enumerate(order):
        for j in unk:
            block_of_state[j] = k
    out = []
    for j, name in enumerate(st.states):
        eqs, _ = order[block_of_state[j]]
        found = [kept[i] for i in eqs]
        kinds = {c.kind for c in found}
        by = kinds.pop() if len(kinds) == 1 else "several conditions"
        if by == START:
            by = "start value (not fixed)"
        out.append(InitialValue(state=name, by=by, conditions=tuple(_shown(c) for c in found)))
    return out


def _shown(c: InitialCondition) -> str:
    """A condition as ``mdlc info`` lists it."""
    value = c.text.partition(" = ")[2]
    if c.kind == FIXED:
        return f"start value {value} (fixed = true)"
    if c.kind == START:
        return f"start value {value} (not fixed: nothing else fixes it)"
    return f"initial equation {c.describe()}"


def _warnings(st: StructuredModel, kept: list[InitialCondition]) -> list[Diagnostic]:
    out = []
    held = set(st.hybrid.discrete_states) if st.hybrid is not None else set()
    for c in kept:
        if c.kind != START or c.variable in held:     # a when-assigned variable starts at pre(v) = start
            continue
        var = st.variables[c.variable]
        given = c.variable in st.starts               # (its own, or an alias's)
        value = c.text.partition(" = ")[2]
        what = f"its start value {value}" if given else "the default start value 0"
        out.append(Diagnostic(f"the initial value of '{c.variable}' is {what}: nothing else fixes it "
                              "(add an initial equation, or fixed = true to say so)", var.span,
                              severity="warning"))
    return out


# ============================================================================ diagnostics

def _count(n_conditions: int, n_states: int) -> str:
    return (f"{n_conditions} condition{'s' if n_conditions != 1 else ''} for "
            f"{n_states} state{'s' if n_states != 1 else ''}")


def _named(c: InitialCondition) -> str:
    return f"the initial equation {c.describe()}" if c.kind == EQUATION else c.describe()


def _over_determined(st, surplus: InitialCondition, required, kept, residuals, closure, state_set) -> MdlError:
    """A fixed start value or an initial equation that no state is left for."""
    n_required = len(required)
    touched = closure.depends(surplus.residual.xreplace({INITIAL: sp.true}).xreplace(closure.closed), state_set)
    rivals = [c for c, r in zip(kept, residuals) if closure.depends(r, state_set) & touched]
    head = (f"the initial system is over-determined: {_count(n_required, len(st.states))}"
            if n_required > len(st.states) else
            "the initial system is structurally singular: some conditions over-determine their states")
    notes = [f"{_named(surplus)} fixes nothing the other conditions leave free"]
    if rivals:
        notes.append("it competes with: " + "; ".join(_named(c) for c in rivals[:8]))
    if touched:
        notes.append("states involved: " + ", ".join(sorted(s.name for s in touched)))
    return MdlError(Diagnostic(head, surplus.span, file=st.file, notes=tuple(notes)))


def _under_determined(st, kept, residuals, closure, states, unmatched) -> MdlError:
    """States left without a condition: those of the under-determined part are named."""
    index = {s: j for j, s in enumerate(states)}
    rows, cols = [], []
    for i, r in enumerate(residuals):
        for s in closure.depends(r, set(states)):
            rows.append(i)
            cols.append(index[s])
    graph = csr_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(len(residuals), len(states)))
    dm = dulmage_mendelsohn(graph)
    free = [states[j].name for j in (dm.under_cols or dm.unmatched_cols)] or unmatched
    n_needed = len(kept)
    guesses = [n for n in free if _fixed(st.variables[n]) is False]
    notes = ["not determined by any condition: " + ", ".join(free[:12])
             + (" (their start values are guesses: fixed = false)" if guesses else "")]
    if kept:
        notes.append("the conditions: " + "; ".join(_named(c) for c in kept[:8]))
    notes.append(f"add {len(unmatched)} initial equation{'s' if len(unmatched) != 1 else ''}, "
                 "or give start values with fixed = true")
    head = f"the initial system is under-determined: {_count(n_needed, len(st.states))}"
    return MdlError(Diagnostic(head, st.variables[unmatched[0]].span, file=st.file, notes=tuple(notes)))


# ============================================================================ the inverse run

def for_inverse(st: StructuredModel, initial: InitialSystem, inv: InverseSystem) -> InverseInitial:
    """The conditions that fix eta(t0) of an inverse run (see the module docstring), with the
    default start for the coordinates they leave free; none where no condition is left."""
    columns = [var_symbol(n) for n in st.states] + [var_symbol(n) for n in inv.statespace.inputs]
    index = {s: j for j, s in enumerate(columns)}
    column_set = set(columns)
    conditions = [c for c in initial.conditions if c.kind != START]
    symbols = set().union(*(c.residual.free_symbols for c in conditions)) if conditions else set()
    symbols |= {der_symbol(n) for n in inv.eta}
    closure = _closure(st, symbols, column_set)

    def incidence(expr) -> list[int]:
        reduced = expr.xreplace({INITIAL: sp.true}).xreplace(closure.closed)
        return sorted(index[s] for s in closure.depends(reduced, column_set))

    matching = _Matching(len(columns))
    for e in list(inv.xi) + list(inv.phi_r):          # the prescribed outputs fix xi and (3.9) u
        if not matching.add(incidence(e)):
            matching.drop_last()
    kept, overridden = [], []
    for c in conditions:
        if matching.add(incidence(c.residual)):
            kept.append(c)
        else:
            matching.drop_last()
            overridden.append(c)
    if not kept:
        return InverseInitial(overridden=tuple(_shown(c) for c in overridden))
    residuals = [c.residual.xreplace({INITIAL: sp.true}) for c in kept]
    described = [_shown(c) for c in kept]
    for residual, text in _eta_defaults(inv):
        if matching.add(incidence(residual)):
            residuals.append(residual)
            described.append(text)
        else:
            matching.drop_last()
    if len(residuals) != len(inv.eta):
        raise MdlError(Diagnostic(
            f"the initial conditions of the inverse run do not fix the zero-dynamics coordinates "
            f"({', '.join(inv.eta)}): {len(residuals)} condition{'s' if len(residuals) != 1 else ''} for "
            f"{len(inv.eta)}", kept[0].span, file=st.file, notes=tuple(described)))
    return InverseInitial(residuals=tuple(residuals), kept=tuple(described),
                          overridden=tuple(_shown(c) for c in overridden))


def _eta_defaults(inv: InverseSystem) -> list[tuple[sp.Expr, str]]:
    """The default start of each zero-dynamics coordinate: quasi-static (der(eta) = 0) where the
    zero dynamics are stable and nonlinear, the operating point otherwise (as the runtime starts
    a run whose model fixes no eta)."""
    quasi_static = inv.zd_class == "stable" and not inv.zd_linear
    out = []
    for n in inv.eta:
        if quasi_static:
            out.append((der_symbol(n), f"der({n}) = 0 (the quasi-static start of the zero dynamics)"))
        else:
            value = float(inv.operating_point.values[n])
            out.append((var_symbol(n) - value, f"{n} = {value:g} (the operating point)"))
    return out
