"""The explicit state-space form x' = f(x, u, w, t), y = h(x, u, w, t).

States are the variables under ``der`` that survived index reduction, in declaration order, with
the model's start values. Inputs are split as the generated-code contract says
(docs/architecture.md): ``inputs`` (u) are the ones the inverse problem solves for (the
``inverse`` annotation, default all), ``known`` (w) the rest.
``outputs`` are the prescribed outputs (the annotation, default all) and ``extra_outputs`` the
model's other outputs (e.g. a fuel flow), computed in both modes.

Switches: every ``Piecewise`` condition that is not under ``noEvent`` and depends on a continuous
quantity becomes an *event condition* ``_c<k>``: the generated code can freeze it between events
and the forward solver stops exactly where its zero-crossing function changes sign.
"""
from __future__ import annotations

import dataclasses

import sympy as sp

from mdlsim.dsl import ast
from mdlsim.dsl.diagnostics import Diagnostic, MdlError, suggest

from .ir import (Assignment, Attributes, Block, EventCondition, Interface, NewtonBlock, Parameters, Solution,
                 StartValues, StateSpace, StructuredModel, map_expressions)
from .hybrid_space import hybrid_space
from .symbolic import INITIAL, TIME, NoEvent, der_symbol, var_symbol


def _attr_number(var, name: str):
    expr = var.attr(name) if var is not None else None
    if expr is None:
        return None
    if isinstance(expr, ast.Number):
        return float(expr.value)
    if isinstance(expr, ast.UnaryOp) and expr.op == "-" and isinstance(expr.operand, ast.Number):
        return -float(expr.operand.value)
    return None


def _merged_limits(name: str, variables, aliases) -> tuple[float | None, float | None]:
    """``(min, max)`` of ``name``: the tightest of its own and of every variable that alias
    elimination made equal to it (``alias = c * name`` with a number c > 0), so that a bound a
    component declares holds in every model composed from it."""
    var = variables.get(name)
    lows, highs = [_attr_number(var, "min")], [_attr_number(var, "max")]
    for al in aliases:
        if al.target != name or not al.coefficient.is_number or not al.coefficient.is_positive:
            continue
        c = float(al.coefficient)
        other = variables.get(al.name)
        lo, hi = _attr_number(other, "min"), _attr_number(other, "max")
        lows.append(None if lo is None else lo / c)
        highs.append(None if hi is None else hi / c)
    lows = [v for v in lows if v is not None]
    highs = [v for v in highs if v is not None]
    return (max(lows) if lows else None, min(highs) if highs else None)


def _attr_string(var, name: str) -> str:
    expr = var.attr(name) if var is not None else None
    return expr.value if isinstance(expr, ast.String) else ""


def _atomic_relations(cond: sp.Basic) -> list[sp.Basic]:
    if isinstance(cond, (sp.And, sp.Or, sp.Not)):
        out = []
        for a in cond.args:
            out.extend(_atomic_relations(a))
        return out
    if isinstance(cond, sp.core.relational.Relational):
        return [cond]
    return []


def _collect_event_relations(expr: sp.Expr, continuous: set[sp.Symbol], found: list, hidden=False):
    if isinstance(expr, NoEvent):
        hidden = True
    if isinstance(expr, sp.Piecewise) and not hidden:
        for _, cond in expr.args:
            for rel in _atomic_relations(cond):
                if isinstance(rel, (sp.Eq, sp.Ne)) or rel.has(NoEvent):     # noEvent(x > 1): no event
                    continue
                if rel.free_symbols & continuous and rel not in found:
                    found.append(rel)
    for a in expr.args:
        if isinstance(a, sp.Basic) and not isinstance(a, sp.core.relational.Relational):
            _collect_event_relations(a, continuous, found, hidden)


def _resolve_interface(st: StructuredModel, inputs, outputs, source: str):
    """Which inputs are solved for and which outputs are prescribed (annotation or command line)."""
    def check(names, pool, what, span_of):
        for n in names:
            if n not in pool:
                raise MdlError(Diagnostic(f"{source}: '{n}' is not {what} of the model"
                                          f"{suggest(n, pool)}; its {what.split()[-1]}s are: "
                                          + ", ".join(pool), span_of(n), file=st.file))

    inv = st.inverse
    spans = {}
    if inv is not None:
        for fieldname, name, span in inv.name_spans:
            spans[(fieldname, name)] = span
            for element in whole_arrays((name,), st.variables):
                spans.setdefault((fieldname, element), span)
    inputs = None if inputs is None else whole_arrays(inputs, st.variables)
    outputs = None if outputs is None else whole_arrays(outputs, st.variables)
    if inputs is None and inv is not None and inv.inputs is not None:
        inputs = whole_arrays(inv.inputs, st.variables)
        check(inputs, st.inputs, "an input", lambda n: spans.get(("inputs", n)))
    if outputs is None and inv is not None and inv.outputs is not None:
        outputs = whole_arrays(inv.outputs, st.variables)
        check(outputs, st.outputs, "an output", lambda n: spans.get(("outputs", n)))
    inputs = tuple(inputs) if inputs is not None else tuple(n for n in st.inputs if n not in st.discrete)
    outputs = tuple(outputs) if outputs is not None else st.outputs
    check(inputs, st.inputs, "an input", lambda n: None)
    check(outputs, st.outputs, "an output", lambda n: None)
    for n in inputs:
        if n in st.discrete:
            raise MdlError(Diagnostic(f"{source}: '{n}' is a discrete (Integer/Boolean) input and cannot be "
                                      "solved for", spans.get(("inputs", n)), file=st.file))
    return inputs, outputs


def whole_arrays(names, variables) -> tuple[str, ...]:
    """``names`` with each name of a whole array (``T``, not a variable itself) replaced by its
    elements in declaration order (``T[1]``, ``T[2]``, ...)."""
    out: list[str] = []
    for name in names:
        elements = [] if name in variables else [v for v in variables if v.startswith(name + "[")
                                                 and "." not in v[len(name):].split("]", 1)[-1][:1]]
        out += elements or [name]
    return tuple(out)


def to_statespace(st: StructuredModel, inputs=None, outputs=None, eta=None,
                  source: str = "inverse annotation") -> StateSpace:
    """Build the explicit state-space form of a structured model."""
    st = _after_initialization(st)
    interface = _interface(st, inputs, outputs, source)
    hybrid, watched = hybrid_space(st)
    eta_hint = tuple(eta) if eta is not None else (st.inverse.eta if st.inverse is not None else None)
    eta_hint = None if eta_hint is None else whole_arrays(eta_hint, st.variables)
    eta_source = ("command line" if eta is not None else "inverse annotation") if eta_hint else ""
    return StateSpace(
        name=st.name, file=st.file, description=st.description, interface=interface,
        params=Parameters(names=st.parameters, values=st.parameter_values, dependent=st.dependent),
        solution=_solution(st, interface, watched), starts=_start_values(st, interface),
        attributes=_attributes(st, interface), aliases=st.aliases, reduction=st.reduction,
        eta_hint=eta_hint, eta_hint_source=eta_source, hybrid=hybrid)


def _after_initialization(st: StructuredModel) -> StructuredModel:
    """The blocks with ``initial()`` false (it is true only in the initial system)."""
    if not any(b.expr.has(INITIAL) if isinstance(b, Assignment) else
               any(e.has(INITIAL) for e in list(b.residuals) + [a.expr for a in b.inner]) for b in st.blocks):
        return st
    off = {INITIAL: sp.false}
    return dataclasses.replace(st, blocks=tuple(map_expressions(b, lambda e: e.xreplace(off)) for b in st.blocks))


def _interface(st: StructuredModel, inputs, outputs, source: str) -> Interface:
    inputs, outputs = _resolve_interface(st, inputs, outputs, source)
    return Interface(states=st.states, inputs=inputs, known=tuple(n for n in st.inputs if n not in inputs),
                     outputs=outputs, extra_outputs=tuple(n for n in st.outputs if n not in outputs),
                     discrete=st.discrete)


def _event_conditions(st: StructuredModel, io: Interface, watched=()) -> tuple[EventCondition, ...]:
    """Relations on continuous quantities (not the discrete known inputs), in block order, then
    the when-clauses' relations the solver watches (``watched``)."""
    continuous = {var_symbol(n) for n in st.states} | {var_symbol(n) for n in st.algebraics} | \
        {var_symbol(n) for n in io.inputs} | {var_symbol(n) for n in io.known if n not in st.discrete} | {TIME}
    for b in st.blocks:
        if isinstance(b, NewtonBlock):
            continuous |= set(b.tears)
    relations: list = []
    for b in st.blocks:
        exprs = [b.expr] if isinstance(b, Assignment) else list(b.residuals) + [a.expr for a in b.inner]
        found: list = []
        for e in exprs:
            _collect_event_relations(e, continuous, found)
        if isinstance(b, NewtonBlock):
            _refuse_mixed_block(st, b, found)
        relations += [r for r in found if r not in relations]
    relations += [r for r in watched if r not in relations]
    return tuple(EventCondition(symbol=sp.Symbol(f"_c{k}"), condition=rel, crossing=rel.lhs - rel.rhs)
                 for k, rel in enumerate(relations))


def _refuse_mixed_block(st: StructuredModel, b: NewtonBlock, relations: list) -> None:
    """A relation on an unknown of the algebraic loop it is in (``x + (if y > 0 then 2*y else
    y) = z`` with y and z solved together): Modelica calls it a mixed system, whose solution
    searches the branch that agrees with its own result; not supported, refused by name (the
    generated code would read y before solving for it)."""
    unknowns = set(b.unknowns)
    for rel in relations:
        inside = sorted(s.name for s in rel.free_symbols & unknowns)
        if inside:
            written = [st.equations[k] for k in list(b.sources) + [a.source for a in b.inner]
                       if k is not None and 0 <= k < len(st.equations)]
            holding = [e for e in written if rel in e.residual.atoms(sp.core.relational.Relational)]
            eq = (holding or written or [None])[0]
            raise MdlError(Diagnostic(
                f"the condition '{rel}' depends on {', '.join(repr(n) for n in inside)}, which the algebraic loop it "
                f"is in solves for (unknowns {', '.join(s.name for s in b.unknowns)}): such a mixed system of "
                "equations is not supported; write the condition on a variable computed outside the loop, or "
                "break the loop", eq.span if eq is not None else None, file=st.file))


def _with_events(blocks, events: tuple[EventCondition, ...]) -> tuple[Block, ...]:
    """The blocks with each event condition replaced by its symbol."""
    replace_map = {e.condition: e.symbol for e in events}

    def rep(e):
        return e.xreplace(replace_map) if replace_map else e

    return tuple(map_expressions(b, rep) for b in blocks)


def _known_blocks(st: StructuredModel, io: Interface) -> tuple[Assignment, ...]:
    """Variables that only depend on parameters and discrete known inputs (a gear ratio): piecewise
    constant, so the closed forms keep them as symbols (their time derivative is zero)."""
    known_syms = {var_symbol(n) for n in st.parameters} | {var_symbol(n) for n, _ in st.dependent} | \
        {var_symbol(n) for n in io.known if n in st.discrete}
    known_blocks = []
    for b in st.blocks:
        if isinstance(b, Assignment) and b.expr.free_symbols <= known_syms and not b.var.name.startswith("der("):
            known_blocks.append(b)
            known_syms.add(b.var)
    return tuple(known_blocks)


def _solution(st: StructuredModel, io: Interface, watched=()) -> Solution:
    aliases = {a.name: a for a in st.aliases}

    def output_expr(name):
        if name in aliases:
            a = aliases[name]
            return a.coefficient * var_symbol(a.target) if a.target else a.coefficient
        return var_symbol(name)

    events = _event_conditions(st, io, watched)
    known_blocks = _known_blocks(st, io)
    known_vars = {b.var for b in known_blocks}
    f = h = None
    if not any(isinstance(b, NewtonBlock) for b in st.blocks):
        # closed forms (only when every block is explicit), with the real conditions
        targets = [der_symbol(n) for n in st.states] + [output_expr(n) for n in io.outputs + io.extra_outputs]
        sub: dict = {}
        needed = _needed(st.blocks, known_vars, targets)
        for b in st.blocks:
            if b.var in needed:
                sub[b.var] = b.expr.xreplace(sub)
        f = tuple(sub.get(der_symbol(n), der_symbol(n)) for n in st.states)
        h = tuple(output_expr(n).xreplace(sub) for n in io.outputs + io.extra_outputs)
    return Solution(blocks=_with_events(st.blocks, events), events=events,
                    output_exprs=tuple(output_expr(n) for n in io.outputs + io.extra_outputs),
                    known_blocks=known_blocks, f=f, h=h)


def _needed(blocks, known_vars, targets) -> set:
    """The variables of the explicit ``blocks`` that the expressions ``targets`` depend on (through
    other blocks): only their closed forms are built. A variable that nothing of f and h uses (a
    component's margin, say) is left out: substituting everything into a condition such as
    abs(I) >= 0 made sympy fold the nested Piecewise of the whole model."""
    exprs = {b.var: b.expr for b in blocks if b.var not in known_vars}
    needed: set = set()
    stack = [s for t in targets for s in sp.sympify(t).free_symbols if s in exprs]
    while stack:
        sym = stack.pop()
        if sym in needed:
            continue
        needed.add(sym)
        stack.extend(s for s in exprs[sym].free_symbols if s in exprs and s not in needed)
    return needed


def _start_values(st: StructuredModel, io: Interface) -> StartValues:
    held = {var_symbol(n): sp.sympify(st.starts.get(n, 0)) for n in st.states}

    def start(name):
        # a start value may name a parameter the initial equations compute (a state here): its start
        expr = st.starts.get(name)
        return sp.sympify(expr).xreplace(held).xreplace(held) if expr is not None else sp.Integer(0)

    # Newton solves start from the start values of their unknowns (as in Modelica), else 0
    pvals = {var_symbol(n): float(v) for n, v in st.parameter_values.items()}
    for n, expr in st.dependent:
        pvals[var_symbol(n)] = expr.xreplace(pvals)
    guesses = {}
    for b in st.blocks:
        for sym in (b.unknowns if isinstance(b, NewtonBlock) else ()):
            try:
                guesses[sym.name] = float(sp.sympify(st.starts[sym.name]).xreplace(pvals))
            except (KeyError, TypeError, ValueError):
                pass
    return StartValues(states=tuple(start(n) for n in st.states), inputs=tuple(start(n) for n in io.inputs),
                       known=tuple(start(n) for n in io.known), guesses=guesses)


def _attributes(st: StructuredModel, io: Interface) -> Attributes:
    variables = st.variables
    limits = {n: _merged_limits(n, variables, st.aliases) for n in io.inputs + io.known + st.states}
    units, descriptions = {}, {}
    for n, var in variables.items():
        u = _attr_string(var, "unit")
        if u:
            units[n] = u
        if var.description:
            descriptions[n] = var.description
    nominal = tuple(abs(_attr_number(variables.get(n), "nominal") or 1.0) for n in st.states)
    declared = tuple(n for n, var in variables.items() if var.variability not in ("parameter", "constant"))
    return Attributes(limits=limits, units=units, descriptions=descriptions, nominal=nominal, declared=declared)
