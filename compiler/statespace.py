"""The explicit state-space form x' = f(x, u, w, t), y = h(x, u, w, t).

States are the variables under ``der`` that survived index reduction, in declaration order, with
the model's start values. Inputs are split as the generated-code contract says (docs/architecture.md): ``inputs`` (u) are the ones the
inverse problem solves for (the ``inverse`` annotation, default all), ``known`` (w) the rest.
``outputs`` are the prescribed outputs (the annotation, default all) and ``extra_outputs`` the
model's other outputs (e.g. a fuel flow), computed in both modes.

Switches: every ``Piecewise`` condition that is not under ``noEvent`` and depends on a continuous
quantity becomes an *event condition* ``_c<k>``: the generated code can freeze it between events
and the forward solver stops exactly where its zero-crossing function changes sign.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import sympy as sp

from mdlsim.dsl.diagnostics import Diagnostic, MdlError, suggest

from .algebra import Assignment, Block, NewtonBlock
from .structure import Alias, Reduction, StructuredModel
from .symbolic import TIME, NoEvent, der_symbol, var_symbol


@dataclass(frozen=True)
class EventCondition:
    """``symbol`` stands for the relational ``condition``; ``crossing`` is zero on its surface."""

    symbol: sp.Symbol
    condition: sp.Basic           # in terms of block variables
    crossing: sp.Expr


@dataclass(frozen=True)
class StateSpace:
    name: str
    file: str
    description: str
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    known: tuple[str, ...]
    outputs: tuple[str, ...]
    extra_outputs: tuple[str, ...]
    discrete: frozenset[str]
    parameters: tuple[str, ...]
    parameter_values: Mapping[str, float]
    dependent: tuple[tuple[str, sp.Expr], ...]
    blocks: tuple[Block, ...]                      # with event conditions replaced by their symbols
    events: tuple[EventCondition, ...]
    output_exprs: tuple[sp.Expr, ...]              # outputs + extra outputs, in block variables
    f: tuple[sp.Expr, ...] | None                  # closed forms in x, u, w, p, t (real conditions)
    h: tuple[sp.Expr, ...] | None                  # closed forms of outputs + extra outputs
    x0: tuple[sp.Expr, ...]                        # start values (in parameters)
    u0: tuple[sp.Expr, ...]
    w0: tuple[sp.Expr, ...]
    input_limits: Mapping[str, tuple[float | None, float | None]]
    aliases: tuple[Alias, ...]
    units: Mapping[str, str]
    descriptions: Mapping[str, str]
    reduction: Reduction
    n_equations: int
    block_sizes: tuple[int, ...]
    eta_hint: tuple[str, ...] | None = None        # from the inverse annotation
    eta_hint_source: str = ""
    nominal: tuple[float, ...] = ()                # size of each state (nominal attribute, else 1)
    known_blocks: tuple[Assignment, ...] = ()      # piecewise-constant variables kept as symbols in f, h
    guesses: Mapping[str, float] = field(default_factory=dict)   # start values of Newton unknowns

    @property
    def implicit(self) -> bool:
        return any(isinstance(b, NewtonBlock) for b in self.blocks)

    def symbols(self, names) -> list[sp.Symbol]:
        return [var_symbol(n) for n in names]


def _attr_number(var, name: str):
    expr = var.attr(name) if var is not None else None
    if expr is None:
        return None
    from mdlsim.dsl import ast
    if isinstance(expr, ast.Number):
        return float(expr.value)
    if isinstance(expr, ast.UnaryOp) and expr.op == "-" and isinstance(expr.operand, ast.Number):
        return -float(expr.operand.value)
    return None


def _attr_string(var, name: str) -> str:
    expr = var.attr(name) if var is not None else None
    from mdlsim.dsl import ast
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
        elif isinstance(a, tuple):
            pass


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
    if inputs is None and inv is not None and inv.inputs is not None:
        inputs = inv.inputs
        check(inputs, st.inputs, "an input", lambda n: spans.get(("inputs", n)))
    if outputs is None and inv is not None and inv.outputs is not None:
        outputs = inv.outputs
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


def to_statespace(st: StructuredModel, inputs=None, outputs=None, eta=None,
                  source: str = "inverse annotation") -> StateSpace:
    """Build the explicit state-space form of a structured model."""
    inputs, outputs = _resolve_interface(st, inputs, outputs, source)
    known = tuple(n for n in st.inputs if n not in inputs)
    extra = tuple(n for n in st.outputs if n not in outputs)
    aliases = {a.name: a for a in st.aliases}

    def output_expr(name):
        if name in aliases:
            a = aliases[name]
            return a.coefficient * var_symbol(a.target) if a.target else a.coefficient
        return var_symbol(name)

    # event conditions: relations on continuous quantities (not the discrete known inputs)
    continuous = {var_symbol(n) for n in st.states} | {var_symbol(n) for n in st.algebraics} | \
        {var_symbol(n) for n in inputs} | {var_symbol(n) for n in known if n not in st.discrete} | {TIME}
    for b in st.blocks:
        if isinstance(b, NewtonBlock):
            continuous |= set(b.tears)
    relations: list = []
    for b in st.blocks:
        exprs = [b.expr] if isinstance(b, Assignment) else list(b.residuals) + [a.expr for a in b.inner]
        for e in exprs:
            _collect_event_relations(e, continuous, relations)
    events = []
    replace_map = {}
    for k, rel in enumerate(relations):
        sym = sp.Symbol(f"_c{k}")
        crossing = rel.lhs - rel.rhs
        events.append(EventCondition(sym, rel, crossing))
        replace_map[rel] = sym

    def rep(e):
        return e.xreplace(replace_map) if replace_map else e

    blocks = []
    for b in st.blocks:
        if isinstance(b, Assignment):
            blocks.append(Assignment(b.var, rep(b.expr), b.source))
        else:
            blocks.append(NewtonBlock(b.tears, tuple(Assignment(a.var, rep(a.expr), a.source) for a in b.inner),
                                      tuple(rep(r) for r in b.residuals),
                                      tuple(tuple(rep(e) for e in row) for row in b.jacobian), b.sources))
    # variables that only depend on parameters and discrete known inputs (a gear ratio) are
    # piecewise constant: the closed forms keep them as symbols (their time derivative is zero)
    known_syms = {var_symbol(n) for n in st.parameters} | {var_symbol(n) for n, _ in st.dependent} | \
        {var_symbol(n) for n in known if n in st.discrete}
    known_blocks = []
    for b in st.blocks:
        if isinstance(b, Assignment) and b.expr.free_symbols <= known_syms and not b.var.name.startswith("der("):
            known_blocks.append(b)
            known_syms.add(b.var)
    known_vars = {b.var for b in known_blocks}
    # closed forms (only when every block is explicit)
    f = h = None
    if not any(isinstance(b, NewtonBlock) for b in st.blocks):
        sub: dict = {}
        for b in st.blocks:
            if b.var in known_vars:
                continue
            sub[b.var] = b.expr.xreplace(sub)
        f = tuple(sub.get(der_symbol(n), der_symbol(n)) for n in st.states)
        h = tuple(output_expr(n).xreplace(sub) for n in outputs + extra)
    variables = st.variables
    params = {var_symbol(n) for n in st.parameters} | {var_symbol(n) for n, _ in st.dependent}

    def start(name):
        expr = st.starts.get(name)
        if expr is None and name in aliases and aliases[name].target:
            pass
        return expr if expr is not None else sp.Integer(0)

    limits = {}
    for n in inputs + known + st.states:
        var = variables.get(n)
        limits[n] = (_attr_number(var, "min"), _attr_number(var, "max"))
    units, descriptions = {}, {}
    for n, var in variables.items():
        u = _attr_string(var, "unit")
        if u:
            units[n] = u
        if var.description:
            descriptions[n] = var.description
    eta_hint = tuple(eta) if eta is not None else (st.inverse.eta if st.inverse is not None else None)
    eta_source = ("command line" if eta is not None else "inverse annotation") if eta_hint else ""
    sizes = tuple(1 if isinstance(b, Assignment) else len(b.unknowns) for b in st.blocks)
    nominal = tuple(abs(_attr_number(variables.get(n), "nominal") or 1.0) for n in st.states)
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
    return StateSpace(
        st.name, st.file, st.description, st.states, inputs, known, outputs, extra, st.discrete,
        st.parameters, st.parameter_values, st.dependent, tuple(blocks), tuple(events),
        tuple(output_expr(n) for n in outputs + extra), f, h,
        tuple(start(n) for n in st.states), tuple(start(n) for n in inputs), tuple(start(n) for n in known),
        limits, st.aliases, units, descriptions, st.reduction, st.n_equations, sizes, eta_hint, eta_source,
        nominal, known_blocks=tuple(known_blocks), guesses=guesses)
