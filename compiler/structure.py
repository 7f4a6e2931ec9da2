"""Structural analysis: aliases, determinedness, index reduction, BLT sorting, block solving.

``analyse(model)`` takes a ``SymbolicModel`` and returns a ``StructuredModel``: the states, and a
sequence of blocks that computes every other unknown and the state derivatives from the states,
inputs, parameters and time. In order, each step one algorithm of ``structural``:

1. alias elimination (``a = b``, ``a = -b``, ``a = k*b`` and ``a = parameter expression``),
2. over/under-determined systems reported with the equations and variables responsible
   (Dulmage–Mendelsohn decomposition of the incidence graph),
3. Pantelides' algorithm when the system is high-index (constraints among differentiated
   variables), then dummy derivatives (Mattsson–Söderlind) chosen at the start values,
4. BLT sorting by strongly connected components and solving each block (``algebra``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from mdlsim.dsl.diagnostics import Diagnostic, MdlError

from . import algebra, numeric_calls
from .ir import Alias, Assignment, Block, NewtonBlock, Reduction, StructuredModel, SymbolicModel, SymEquation
from .structural.aliases import eliminate_aliases
from .structural.dummy_derivatives import NoRegularChoice, dummy_derivatives
from .structural.matching import Decomposition, dulmage_mendelsohn
from .structural.pantelides import IndexStructure, pantelides
from .symbolic import TIME, der_symbol, is_der, var_symbol

#: seeds of the random points at which Jacobians are checked (fixed: the result is deterministic)
BLOCK_CHECK_SEED = 12345
DUMMY_CHOICE_SEED = 2024


# ============================================================================ helpers

def _priority(name: str, model: SymbolicModel, differentiated: set[str]) -> tuple:
    """Higher is kept: declared by the top model, differentiated, an output, shallow, declared early.

    Top-level names come first so that a state keeps the name the modeller gave it at the top
    (``v = chassis.v;`` makes ``v`` the state, with ``der(chassis.v)`` rewritten to ``der(v)``)."""
    var = model.variables.get(name)
    order = list(model.variables).index(name) if name in model.variables else 0
    return (bool(var and var.top_level), name in differentiated, name in model.outputs,
            -name.count("."), -order)


def _order_of(sym: sp.Symbol) -> tuple[str, int]:
    """``('x', 2)`` for ``der(der(x))``."""
    name, k = sym.name, 0
    while name.startswith("der(") and name.endswith(")"):
        name, k = name[4:-1], k + 1
    return name, k


def _symbol_of(base: str, order: int) -> sp.Symbol:
    s = var_symbol(base)
    for _ in range(order):
        s = der_symbol(s.name)
    return s


def _fail(model: SymbolicModel, message: str, notes=()) -> MdlError:
    return MdlError(Diagnostic(message, None, file=model.file, notes=tuple(notes)))


def _describe_eq(eq: SymEquation) -> str:
    return eq.describe()


def _numeric_point(model: SymbolicModel, symbols, rng) -> dict:
    """Values for a structural Jacobian check: parameters, start values, else nominal or random."""
    values: dict[sp.Symbol, float] = {var_symbol(n): v for n, v in model.parameter_values.items()}
    for n, expr in model.dependent:
        try:
            values[var_symbol(n)] = float(expr.xreplace(values))
        except (TypeError, ValueError):
            values[var_symbol(n)] = 1.0
    for s in symbols:
        if s in values:
            continue
        base, order = _order_of(s)
        start = model.starts.get(base) if order == 0 else None
        val = None
        if start is not None:
            try:
                val = float(start.xreplace(values))
            except (TypeError, ValueError):
                val = None
        if val is None or val == 0.0:
            var = model.variables.get(base)
            nominal = var.attr("nominal") if var is not None else None
            scale = float(nominal.value) if nominal is not None and hasattr(nominal, "value") else 1.0
            val = (val or 0.0) + scale * float(rng.uniform(0.5, 1.5))
        values[s] = val
    values[TIME] = 0.0
    return values


# ============================================================================ the pass

def analyse(model: SymbolicModel) -> StructuredModel:
    """Structural analysis of a symbolic model (see the module docstring)."""
    elimination = eliminate_aliases(
        [e.residual for e in model.equations], unknowns={var_symbol(n) for n in model.unknowns},
        # top-level inputs can be alias targets (a component input bound to one, ``gearbox.gear = gear``)
        inputs={var_symbol(n) for n in model.inputs},
        parameters={var_symbol(n) for n in model.parameters} | {var_symbol(n) for n, _ in model.dependent},
        priority=lambda name, differentiated: _priority(name, model, differentiated))
    residuals = list(elimination.residuals)
    equations = [model.equations[k] for k in elimination.kept]
    aliases = list(elimination.aliases)
    eliminated = {a.name for a in aliases}
    unknown_names = [n for n in model.unknowns if n not in eliminated]
    _check_interface(model, residuals, aliases, unknown_names)
    differentiated = _differentiated(model, residuals, unknown_names)
    # unknowns of the index-1 view: algebraic variables and the derivatives of the states
    unknowns = [var_symbol(n) for n in unknown_names if n not in differentiated] + \
        [der_symbol(n) for n in differentiated]
    dm = _check_determined(model, residuals, equations, unknowns, unknown_names, differentiated, len(aliases))
    states0, reduction = set(differentiated), Reduction()
    if not dm.perfect:
        residuals, equations, unknowns, states0, reduction = _reduce_index(
            model, residuals, equations, unknown_names, differentiated)
    states = [n for n in differentiated if n in states0]
    blocks = _propagate_constants(_solve(model, residuals, unknowns, equations))
    algebraics = tuple(b.var.name for b in _flat_assignments(blocks) if not is_der(b.var))
    return StructuredModel(
        name=model.name, file=model.file, states=tuple(states), algebraics=algebraics, inputs=model.inputs,
        outputs=model.outputs, discrete=model.discrete, parameters=model.parameters,
        parameter_values=model.parameter_values, dependent=model.dependent, blocks=tuple(blocks),
        equations=tuple(equations), aliases=tuple(aliases), reduction=reduction,
        starts=_merged_starts(model, aliases), variables=model.variables, inverse=model.inverse,
        description=model.description, n_equations=len(model.equations),
        initial_equations=model.initial_equations, hybrid=model.hybrid)


def _check_interface(model: SymbolicModel, residuals, aliases: list[Alias], unknown_names: list[str]) -> None:
    """No discrete unknowns; every input drives an equation and every output is computed by one."""
    held = set(model.hybrid.discrete_states) if model.hybrid is not None else set()
    equal_to_held = {a.target for a in aliases if a.name in held and a.target}    # Integer i = integer(x)
    for name in unknown_names:
        if name in model.discrete and name not in equal_to_held:
            var = model.variables[name]
            raise MdlError(Diagnostic(f"discrete variable '{name}' ({var.type}) must be a parameter, a top-level "
                                      "input, or equal to one: discrete equations are not supported", var.span))
    used = set().union(*(r.free_symbols for r in residuals)) if residuals else set()
    used |= {var_symbol(s.name[4:-1]) for s in used if is_der(s)}      # der(u) uses u (reported below)
    for clause in (model.hybrid.clauses if model.hybrid is not None else ()):     # when-clauses use inputs too
        for b in clause.branches:
            used |= set().union(sp.sympify(b.condition).free_symbols, *(sp.sympify(a.value).free_symbols
                                                                       for a in b.actions))
    alias_targets = {a.target for a in aliases if a.target}
    eliminated = {a.name for a in aliases}
    for name in model.inputs:
        if var_symbol(name) not in used and name not in alias_targets:
            var = model.variables[name]
            raise MdlError(Diagnostic(f"input '{name}' is not used by any equation: the model cannot be "
                                      "driven by it", var.span))
    for name in model.outputs:
        if name not in eliminated and var_symbol(name) not in used:
            var = model.variables[name]
            raise MdlError(Diagnostic(f"output '{name}' is not computed by any equation", var.span))


def _differentiated(model: SymbolicModel, residuals, unknown_names: list[str]) -> list[str]:
    """The variables under der(), in declaration order; each must be a continuous unknown."""
    declared = {n: k for k, n in enumerate(model.variables)}
    differentiated = sorted({s.name[4:-1] for r in residuals for s in r.free_symbols if is_der(s)},
                            key=lambda n: (declared.get(n, len(declared)), n))
    for name in differentiated:
        if name not in unknown_names:
            var = model.variables.get(name)
            what = ("an input" if name in model.inputs else
                    "a parameter" if var and var.is_parameter else "not a variable")
            raise MdlError(Diagnostic(f"der({name}) is used but '{name}' is {what}; only continuous "
                                      "variables can be differentiated", var.span if var else None,
                                      file=model.file))
    return differentiated


@dataclass(frozen=True, kw_only=True)
class _Determinedness:
    """The Dulmage–Mendelsohn decompositions of the index-1 view (the states' derivatives are the
    unknowns) and of the merged view (each state merged with its derivative)."""

    dm: Decomposition
    merged_dm: Decomposition
    unknowns: list[sp.Symbol]
    merged: list[sp.Symbol]
    n_equations: int


def _check_determined(model, residuals, equations, unknowns, unknown_names, differentiated,
                      n_aliases: int) -> Decomposition:
    """Raise when the system is over- or under-determined; the index-1 view's decomposition."""
    dm = dulmage_mendelsohn(algebra.incidence(residuals, unknowns))
    # the structural test that index reduction can fix: merge each state with its derivative
    merged = [var_symbol(n) for n in unknown_names]
    to_merged = {der_symbol(n): var_symbol(n) for n in differentiated}
    merged_dm = dulmage_mendelsohn(algebra.incidence(residuals, merged, to_merged))
    if len(residuals) != len(unknowns) or not merged_dm.perfect:
        found = _Determinedness(dm=dm, merged_dm=merged_dm, unknowns=unknowns, merged=merged,
                                n_equations=len(residuals))
        raise _structural_error(model, equations, found, n_aliases)
    return dm


def _structural_error(model: SymbolicModel, equations, found: _Determinedness, n_aliases: int) -> MdlError:
    """The diagnostic of an over- or under-determined system, with the counts as the modeller wrote
    them (alias elimination removes as many equations as variables)."""
    n_eq, n_var = found.n_equations, len(found.unknowns)
    shown = f"{n_eq + n_aliases} equations for {n_var + n_aliases} unknowns"
    dm, merged_dm, merged = found.dm, found.merged_dm, found.merged
    notes = []
    if n_eq > n_var or merged_dm.over_rows and n_eq >= n_var:
        over = merged_dm.unmatched_rows or dm.unmatched_rows
        head = f"the system is over-determined: {shown}" if n_eq > n_var else \
            "the system is structurally singular: some equations over-determine their variables"
        notes.append("equations not matched to any unknown: "
                     + "; ".join(_describe_eq(equations[i]) for i in over[:8]))
        rows = [i for i in merged_dm.over_rows if i not in over][:8]
        if rows:
            notes.append("they compete for the variables of: " + "; ".join(_describe_eq(equations[i]) for i in rows))
        if merged_dm.unmatched_cols:     # an over- and an under-determined part at once: name both
            cols = merged_dm.under_cols or merged_dm.unmatched_cols
            notes.append("variables the equations do not determine: " + ", ".join(merged[j].name for j in cols[:12]))
        return MdlError(Diagnostic(head, None, file=model.file, notes=tuple(notes)))
    under = merged_dm.unmatched_cols or dm.unmatched_cols
    names = [merged[j].name if j < len(merged) else found.unknowns[j].name for j in under]
    head = f"the system is under-determined: {shown}" if n_eq < n_var else \
        "the system is structurally singular: some variables are not determined"
    notes.append("variables not determined by any equation: " + ", ".join(names[:12]))
    return MdlError(Diagnostic(head, None, file=model.file, notes=tuple(notes)))


# ============================================================================ index reduction

class _SymbolicIndex:
    """The sympy side of Pantelides' algorithm: the equations and variables, kept in step with the
    ``IndexStructure`` the algorithm grows; equations are differentiated symbolically."""

    def __init__(self, residuals: list[sp.Expr], variables: list[sp.Symbol], time_varying: set[str],
                 model: SymbolicModel):
        self.eqs = list(residuals)
        self.vars = list(variables)
        self.var_index = {v: j for j, v in enumerate(self.vars)}
        var_derivative = [-1] * len(self.vars)
        for j, v in enumerate(self.vars):
            base, k = _order_of(v)
            higher = _symbol_of(base, k + 1)
            if higher in self.var_index:
                var_derivative[j] = self.var_index[higher]
        self.time_varying = time_varying
        self.discrete = set(model.discrete)
        self.inputs = set(model.inputs)
        self.input_derivatives: set[str] = set()
        self.structure = IndexStructure(incidence=[self._incidence(r) for r in self.eqs],
                                        var_derivative=var_derivative)

    def _incidence(self, expr: sp.Expr) -> list[int]:
        return [self.var_index[s] for s in expr.free_symbols if s in self.var_index]

    def add_derivative(self, j: int) -> None:
        base, order = _order_of(self.vars[j])
        new = _symbol_of(base, order + 1)
        self.var_index[new] = len(self.vars)
        self.vars.append(new)

    def differentiate_equation(self, equation: int) -> list[int]:
        self.eqs.append(self.differentiate(self.eqs[equation]))
        return self._incidence(self.eqs[-1])

    def differentiate(self, expr: sp.Expr) -> sp.Expr:
        """The total time derivative (discrete inputs and parameters are constant)."""
        out = sp.Integer(0)
        for s in sorted(expr.free_symbols, key=lambda x: x.name):
            base, k = _order_of(s)
            if s == TIME:
                out += sp.diff(expr, s)
            elif base in self.discrete or base not in self.time_varying:
                continue
            else:
                if base in self.inputs:
                    self.input_derivatives.add(base)
                d = _symbol_of(base, k + 1)
                out += sp.diff(expr, s) * d
        return out


class _DummyChoice:
    """The dummy-derivative selection on the symbolic system (``structural.dummy_derivatives``):
    candidates ranked with the preferred states last, Jacobians at the start values."""

    def __init__(self, model: SymbolicModel, index: _SymbolicIndex, differentiated: set[str]):
        self.model = model
        self.index = index
        self.differentiated = differentiated
        self.rng = np.random.default_rng(DUMMY_CHOICE_SEED)

    def candidates(self, equations, among):
        ix = self.index
        found = set()
        for k in equations:
            for s in ix.eqs[k].free_symbols:
                base, order = _order_of(s)
                if order < 1 or base not in ix.time_varying or base in self.model.inputs:
                    continue
                if among is not None:
                    if s in among:      # one order below the last level's dummies
                        found.add(s)
                elif ix.structure.var_derivative[ix.var_index[s]] < 0 if s in ix.var_index else True:
                    found.add(s)
        # a derivative of order 2 or more cannot be a state's derivative in a first-order model: dummies first
        def rank(s):
            base, order = _order_of(s)
            return -order, _priority(base, self.model, self.differentiated), s.name

        return sorted(found, key=rank)

    def jacobian(self, equations, variables) -> np.ndarray:
        jac = sp.Matrix([[sp.diff(self.index.eqs[k], s) for s in variables] for k in equations])
        symbols = set()
        for e in jac:
            symbols |= e.free_symbols
        values = _numeric_point(self.model, symbols, self.rng)
        return np.array(jac.xreplace(values).evalf(), dtype=float)

    def lower(self, s: sp.Symbol) -> sp.Symbol:
        base, order = _order_of(s)
        return _symbol_of(base, order - 1)


def _reduce_index(model, residuals, equations, unknown_names, differentiated):
    """Pantelides + dummy derivatives; returns the index-1 system."""
    index = _pantelides(model, residuals, unknown_names, differentiated)
    structure = index.structure
    new_eqs = list(equations)
    for k in range(len(equations), len(index.eqs)):
        base_eq = new_eqs[structure.eq_parent[k]]
        new_eqs.append(SymEquation(residual=index.eqs[k], span=base_eq.span,
                                   text=f"d/dt({base_eq.text})" if base_eq.text else "", origin="differentiated"))
    _check_derivatives(model, index.eqs, new_eqs)
    depth = [structure.depth(k) for k in range(len(index.eqs))]
    highest = [k for k in range(len(index.eqs)) if structure.eq_derivative[k] < 0 and depth[k] > 0]
    try:
        dummies = dummy_derivatives(_DummyChoice(model, index, set(differentiated)), highest,
                                    structure.eq_parent, depth)
    except NoRegularChoice as err:
        raise _fail(model, "index reduction failed: no dummy derivatives make the differentiated "
                           "constraints regular at the start values",
                    ["constraints: " + "; ".join(str(index.eqs[k]) for k in err.equations)]) from None
    demoted = {_order_of(s)[0] for s in dummies if _order_of(s)[1] == 1} & set(differentiated)
    states = [n for n in differentiated if n not in demoted]
    unknowns = _index_one_unknowns(model, index, set(states), dummies, unknown_names)
    differentiated_text = tuple(new_eqs[structure.eq_parent[k]].describe()
                                for k in range(len(equations), len(index.eqs)))
    reduction = Reduction(differentiated=differentiated_text, dummy_derivatives=tuple(sorted(demoted)),
                          index=structure.index())
    return list(index.eqs), new_eqs, unknowns, set(states), reduction


def _pantelides(model, residuals, unknown_names, differentiated) -> _SymbolicIndex:
    """Pantelides' algorithm on the symbolic system; refuses derivatives of inputs."""
    time_varying = set(unknown_names) | set(model.inputs)
    variables = [var_symbol(n) for n in unknown_names] + [der_symbol(n) for n in differentiated]
    index = _SymbolicIndex(residuals, variables, time_varying, model)
    try:
        pantelides(index.structure, index.differentiate_equation, index.add_derivative)
    except RuntimeError:
        raise _fail(model, "index reduction failed: the system stays singular however often its "
                           "constraints are differentiated") from None
    if index.input_derivatives:
        names = ", ".join(sorted(index.input_derivatives))
        raise _fail(model, f"index reduction needs the time derivative of the input(s) {names}: "
                           "a constraint between states depends on them; make the input smooth by "
                           "adding a state (e.g. a first-order actuator) or use a discrete input")
    return index


def _index_one_unknowns(model, index: _SymbolicIndex, states: set[str], dummies: set,
                        unknown_names) -> list[sp.Symbol]:
    """The unknowns of the index-1 system: every time-varying symbol but the states and inputs."""
    all_syms = set()
    for r in index.eqs:
        all_syms |= r.free_symbols
    unknowns = []
    for s in sorted(all_syms, key=lambda x: x.name):
        base, order = _order_of(s)
        if base not in index.time_varying or base in model.inputs:
            continue
        if order == 0 and base in states:
            continue
        if order >= 2 and s not in dummies:
            raise _fail(model, f"'{base}' would need a second derivative as a state; write the model "
                               "in first-order form")
        unknowns.append(s)
    order_map = {n: k for k, n in enumerate(unknown_names)}
    unknowns.sort(key=lambda s: (_order_of(s)[1], order_map.get(_order_of(s)[0], 0), s.name))
    if len(unknowns) != len(index.eqs):
        raise _fail(model, f"index reduction produced {len(index.eqs)} equations for {len(unknowns)} unknowns")
    return unknowns


# ============================================================================ blocks

def _solve(model: SymbolicModel, residuals, unknowns, equations) -> list[Block]:
    """BLT-sort the index-1 system and solve each block, checking it is regular first."""
    try:
        order = algebra.blt(residuals, unknowns)
    except ValueError:
        raise _fail(model, "the system is structurally singular after index reduction") from None
    blocks: list[Block] = []
    rng = np.random.default_rng(BLOCK_CHECK_SEED)
    constants = frozenset(model.parameters) | frozenset(name for name, _ in model.dependent)
    _check_derivatives(model, residuals, equations)
    for rows, cols in order:
        res = [residuals[i] for i in rows]
        unk = [unknowns[j] for j in cols]
        _check_loop_functions(model, res, unk, [equations[i] for i in rows])
        _check_pre_loops(model, unk, [equations[i] for i in rows])
        _check_block_regular(model, res, unk, [equations[i] for i in rows], rng)
        try:
            solved = algebra.solve_block(res, unk, rows, constants=constants)
        except ValueError:
            raise _fail(model, "an algebraic block is structurally singular",
                        [_describe_eq(equations[i]) for i in rows]) from None
        _check_discrete_newton(model, solved, [equations[i] for i in rows])
        blocks.extend(solved)
    return blocks


def _check_discrete_newton(model: SymbolicModel, solved: list[Block], equations) -> None:
    """A Boolean, Integer or discrete variable that only Newton's method would solve for: an
    equation that reads the variable it defines (a latch written without pre(), ``b = b or u >
    0.5``) has no value Newton's method could find but a fixed point it happens to reach."""
    for b in solved:
        if not isinstance(b, NewtonBlock):
            continue
        for s in b.unknowns:
            var = model.variables.get(s.name)
            if var is not None and (var.type in ("Integer", "Boolean") or var.variability == "discrete"):
                which = ", ".join(u.name for u in b.unknowns)
                raise MdlError(Diagnostic(
                    f"the {var.type} '{s.name}' is in an algebraic loop (unknowns {which}): an equation of a "
                    f"discrete variable that reads the variable itself, not its pre(), is not supported (Newton's "
                    f"method would find whichever fixed point it reaches); write pre({s.name}) for its value "
                    f"before the event (a latch: b = pre(b) or u > 0.5), or assign it in a when-clause",
                    equations[0].span, file=model.file,
                    notes=tuple(_describe_eq(e) for e in equations)))


def _check_derivatives(model: SymbolicModel, residuals, equations) -> None:
    """An equation that index reduction differentiated through a function without a derivative."""
    for k, r in enumerate(residuals):
        names = numeric_calls.missing_derivatives([r])
        if names:
            eq = equations[k] if k < len(equations) else None
            raise MdlError(Diagnostic("index reduction differentiates an equation that calls a function without a "
                                      f"derivative: {numeric_calls.derivative_hint(names)}",
                                      getattr(eq, "span", None), file=model.file))


def _check_loop_functions(model: SymbolicModel, residuals, unknowns, equations) -> None:
    """An algebraic loop (or an equation solved for an argument of a call) through a function
    without a derivative: Newton's method needs it."""
    names = numeric_calls.loop_functions(residuals, unknowns)
    if names:
        which = ", ".join(u.name for u in unknowns)
        raise MdlError(Diagnostic(f"the algebraic loop of the unknowns {which} goes through a function: "
                                  f"solving it needs its derivative, and {numeric_calls.derivative_hint(names)}",
                                  equations[0].span, file=model.file,
                                  notes=tuple(_describe_eq(e) for e in equations)))


def _check_pre_loops(model: SymbolicModel, unknowns, equations) -> None:
    """pre(v) written in an equation of the block that computes v (a latch or a hysteresis,
    ``y = not pre(y) and u > 0.8 or pre(y) and u >= 0.2``): pre(v) is read as v, which it equals
    once the event iteration has settled, and that turns the memory into a loop of v on itself,
    solved for whichever fixed point Newton's method finds."""
    names = {u.name for u in unknowns}
    lines = {(e.span.file, e.span.line) for e in equations if e.span.line}
    for name, span in model.pre_reads:
        if name in names and (span.file, span.line) in lines:
            which = ", ".join(sorted(names))
            raise MdlError(Diagnostic(
                f"pre({name}) in an equation of the algebraic loop that computes '{name}' (unknowns {which}): a "
                f"variable defined from its own pre() needs the event iteration to solve it from pre({name}), which "
                f"is not supported yet; set '{name}' in a when-clause instead (when c then {name} = pre({name}) + 1; "
                "end when;)", span,
                file=model.file))


def _propagate_constants(blocks: list[Block]) -> list[Block]:
    """Substitute unknowns that came out constant (e.g. the derivative of a gear ratio) downstream."""
    consts: dict[sp.Symbol, sp.Expr] = {}
    out: list[Block] = []
    for b in blocks:
        if isinstance(b, Assignment):
            expr = b.expr.xreplace(consts) if consts else b.expr
            if expr.is_number:
                consts[b.var] = expr
            out.append(Assignment(var=b.var, expr=expr, source=b.source))
        elif consts:
            inner = tuple(Assignment(var=a.var, expr=a.expr.xreplace(consts), source=a.source) for a in b.inner)
            out.append(NewtonBlock(tears=b.tears, inner=inner, residuals=tuple(r.xreplace(consts) for r in b.residuals),
                                   jacobian=tuple(tuple(e.xreplace(consts) for e in row) for row in b.jacobian),
                                   sources=b.sources))
        else:
            out.append(b)
    return out


def _flat_assignments(blocks):
    for b in blocks:
        if isinstance(b, NewtonBlock):
            for t in b.tears:
                yield Assignment(var=t, expr=sp.Integer(0))
            yield from b.inner
        else:
            yield b


def _merged_starts(model: SymbolicModel, aliases: list[Alias]) -> dict:
    starts = dict(model.starts)
    for al in aliases:
        if al.target is None or al.target in starts or al.name not in starts:
            continue
        if al.coefficient != 0:
            starts[al.target] = starts[al.name] / al.coefficient
    return starts


def _check_block_regular(model, residuals, unknowns, equations, rng) -> None:
    """A block whose Jacobian is singular at the start values cannot be solved there: say so."""
    if len(unknowns) == 1:
        d = sp.diff(residuals[0], unknowns[0])
        if d.is_number and d.is_finite and d != 0:
            return      # one unknown with a constant nonzero coefficient (most blocks): regular
        jac = sp.Matrix([[d]])
    else:
        jac = sp.Matrix([[sp.diff(r, u) for u in unknowns] for r in residuals])
    symbols = set().union(*(e.free_symbols for e in jac)) if jac.shape[0] else set()
    if not symbols and all(e.is_number for e in jac):
        values = {}
    else:
        values = _numeric_point(model, symbols, rng)
    try:
        numeric = np.array(jac.xreplace(values).evalf(), dtype=float)
    except (TypeError, ValueError):
        return  # not evaluable here (e.g. a condition on an unknown): leave it to run time
    if not np.all(np.isfinite(numeric)):
        return
    if numeric.size and np.linalg.matrix_rank(numeric) < len(unknowns):
        if all(e.is_number for e in jac):
            raise _fail(model, "an algebraic block is singular: its equations do not determine "
                        + ", ".join(u.name for u in unknowns),
                        ["equations: " + "; ".join(_describe_eq(e) for e in equations)])
    # where every quantity in the Jacobian has an explicit start value, check it right there: a Newton
    # solve that starts on a singular point cannot take its first step
    exact = _start_point(model, symbols)
    if exact is None:
        return
    try:
        at_start = np.array(jac.xreplace(exact).evalf(), dtype=float)
    except (TypeError, ValueError):
        return
    if np.all(np.isfinite(at_start)) and np.linalg.matrix_rank(at_start) < len(unknowns):
        starts = ", ".join(f"{u.name} = {exact.get(u, 0.0):g}" for u in unknowns if u in exact)
        raise _fail(model, "an algebraic block is singular at the start values (" + starts + "): "
                    "a Newton solve cannot start there; give its unknowns start values where its "
                    "equations determine them",
                    ["equations: " + "; ".join(_describe_eq(e) for e in equations),
                     "unknowns: " + ", ".join(u.name for u in unknowns)])


def _start_point(model: SymbolicModel, symbols) -> dict | None:
    """The parameters and explicit start values of ``symbols`` (time 0), or None if one has none."""
    exact = {var_symbol(n): v for n, v in model.parameter_values.items()}
    for n, expr in model.dependent:
        try:
            exact[var_symbol(n)] = float(expr.xreplace(exact))
        except (TypeError, ValueError):
            return None
    for sym in symbols:
        if sym in exact or sym == TIME:
            continue
        base, order = _order_of(sym)
        start = model.starts.get(base) if order == 0 else None
        if start is None:
            return None
        try:
            exact[sym] = float(start.xreplace(exact))
        except (TypeError, ValueError):
            return None
    exact[TIME] = 0.0
    return exact
