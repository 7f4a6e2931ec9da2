"""The discrete part of a model in the state space's variables (for ``statespace``).

The when-clauses are rewritten with the aliases substituted (a reinit or an assignment of an
alias becomes one of its root), ``initial()`` as the symbol ``_initial``, and their conditions
split into what the forward run watches: relations on continuous quantities become event
conditions of the solver (located by root finding), relations on time and parameters alone
(``time >= T``) time events, scheduled exactly, and ``sample(start, interval)`` time events too.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import sympy as sp

from mdlsim.dsl.diagnostics import Diagnostic, MdlError

from .ir import Assignment, Hybrid, StructuredModel, WhenAction, WhenBranch
from .left_limits import LeftLimits
from .symbolic import INITIAL, TIME, is_der, pre_symbol, var_symbol

#: ``initial()`` in the generated when-functions
INITIAL_FLAG = sp.Symbol("_initial")


def _alias_map(st: StructuredModel) -> dict:
    """name and pre(name) -> their value in the roots, for every eliminated alias."""
    out: dict = {}
    for a in st.aliases:
        root = a.coefficient * var_symbol(a.target) if a.target else a.coefficient
        out[var_symbol(a.name)] = root
        out[pre_symbol(a.name)] = a.coefficient * pre_symbol(a.target) if a.target else a.coefficient
    return out


def _target(st: StructuredModel, action: WhenAction, value: sp.Expr) -> tuple[str, sp.Expr]:
    """The state an assignment or reinit sets, and its new value (through an alias's coefficient)."""
    alias = next((a for a in st.aliases if a.name == action.target), None)
    name = action.target
    if alias is not None:
        if alias.target is None:
            raise MdlError(Diagnostic(f"'{name}' is the constant {alias.coefficient} by the model's equations: "
                                      f"{action.kind} cannot set it", action.span))
        name, value = alias.target, value / alias.coefficient
    if name not in st.states:
        why = ("reinit() can only set a state (a variable under der() the solver integrates)"
               if action.kind == "reinit" else "it is computed by the continuous equations")
        raise MdlError(Diagnostic(f"'{action.target}' cannot be set by this when-clause: {why}", action.span))
    return name, value


def _check_pre(st: StructuredModel, expr: sp.Basic, span) -> None:
    """pre(v) is read from the states before the event: v must be one (or an alias of one), or
    computed from them (left_limits has replaced those)."""
    for s in expr.free_symbols:
        if s.name.startswith("pre(") and s.name[4:-1] not in st.states:
            name = s.name[4:-1]
            raise MdlError(Diagnostic(f"pre({name}): '{name}' is not a state or a variable assigned in a "
                                      "when-clause; pre() of other variables is not supported yet", span))


def _computed(st: StructuredModel) -> frozenset[sp.Symbol]:
    """The variables the model's blocks compute (the derivatives of the states among them)."""
    out: set = set()
    for b in st.blocks:
        out |= {b.var} if isinstance(b, Assignment) else set(b.unknowns)
    return frozenset(out)


def _check_der(expr: sp.Basic, span, computed: frozenset) -> None:
    """der(v) in a when-clause is read from the continuous equations' solution: some block must
    compute it (``computed``: v a state, or a variable whose derivative index reduction formed)."""
    for s in sorted(expr.free_symbols, key=lambda s: s.name):
        if is_der(s) and s not in computed:
            name = s.name[4:-1]
            raise MdlError(Diagnostic(f"der({name}) in a when-clause: '{name}' is not a state, and der() of a "
                                      "variable the equations compute is not supported in when-clauses yet (write "
                                      "its derivative out as an equation of its own)", span))


def _closed_in_time(condition: sp.Basic, st: StructuredModel) -> sp.Basic:
    """``time > T`` as ``time >= T`` (and ``<`` as ``<=``) where T is a parameter expression: the
    same condition but at the instant itself, where the time event is scheduled (a strict relation
    would be false there and rise unseen just after)."""
    params = {var_symbol(n) for n in st.parameters} | {var_symbol(n) for n, _ in st.dependent} | {TIME}

    def strict_in_time(e) -> bool:
        return (isinstance(e, (sp.StrictGreaterThan, sp.StrictLessThan)) and TIME in e.free_symbols
                and e.free_symbols <= params)

    return condition.replace(strict_in_time, lambda e: (sp.Ge if isinstance(e, sp.StrictGreaterThan) else sp.Le)(
        e.lhs, e.rhs))


@dataclass(frozen=True)
class _Space:
    """What a branch is rewritten with: the aliases' substitution, the variables the blocks
    compute, and the left limits of pre() of those."""

    sub: dict
    computed: frozenset
    left: LeftLimits


def _branch(st: StructuredModel, b: WhenBranch, space: _Space, level: bool = False) -> WhenBranch:
    """``b`` in the state space's variables; ``level``: an equation v = f(pre(v)), whose value is
    closed in time as its condition f != pre(v) is (so that the two agree at a time event)."""
    sub, computed = space.sub, space.computed
    condition = space.left.substitute(_closed_in_time(sp.sympify(b.condition), st).xreplace(sub), b.span)
    _check_pre(st, condition, b.span)
    _check_der(condition, b.span, computed)
    actions = []
    for a in b.actions:
        value = (_closed_in_time(sp.sympify(a.value), st) if level else sp.sympify(a.value)).xreplace(sub)
        value = space.left.substitute(value, a.span)
        _check_pre(st, value, a.span)
        _check_der(value, a.span, computed)
        if a.kind in ("assign", "reinit"):
            target, value = _target(st, a, value)
            actions.append(dataclasses.replace(a, target=target, value=value))
        else:
            actions.append(dataclasses.replace(a, value=value))
    return dataclasses.replace(b, condition=condition, actions=tuple(actions))


def _relations(cond: sp.Basic) -> list:
    """The relations of ``cond``, and those inside its (in)equalities: ``f != pre(y)`` of an
    equation y = f(pre(y), ...) switches where a relation of f does."""
    if isinstance(cond, (sp.Eq, sp.Ne)):
        return [cond] + [r for a in cond.args for r in _relations(a)]
    if isinstance(cond, sp.core.relational.Relational):
        return [cond]
    out = []
    for a in getattr(cond, "args", ()):
        if isinstance(a, sp.Basic):
            out.extend(_relations(a))
    return out


def _is_time_event(rel, params: set) -> bool:
    """A relation on time and parameters alone, linear in time (``time >= T``): it switches once,
    at a time known before the run."""
    if TIME not in rel.free_symbols or not rel.free_symbols <= params | {TIME}:
        return False
    return TIME not in sp.diff(rel.lhs - rel.rhs, TIME).free_symbols


def watched(hybrid: Hybrid, st: StructuredModel) -> tuple[list, list]:
    """(relations the solver watches, time-event expressions): the when-conditions' relations on
    continuous quantities (``pre(v)`` as v, which it equals between events), and the times where a
    relation on time and parameters alone, linear in time, switches; a relation on time alone that
    is not linear in it (``sin(time) > 0.5`` switches again and again) is watched by the solver."""
    params = {var_symbol(n) for n in st.parameters} | {var_symbol(n) for n, _ in st.dependent}
    events, times = [], []
    for clause in hybrid.clauses:
        for b in clause.branches:
            for rel in _relations(b.condition):
                rel = rel.xreplace({s: var_symbol(s.name[4:-1]) for s in rel.free_symbols if s.name.startswith("pre(")})
                if isinstance(rel, (sp.Eq, sp.Ne)) or not rel.free_symbols - params:
                    continue
                if _is_time_event(rel, params):
                    times += [s for s in sp.solve(rel.lhs - rel.rhs, TIME) if s not in times]
                elif rel not in events:
                    events.append(rel)
    return events, times


def hybrid_space(st: StructuredModel) -> tuple[Hybrid | None, list]:
    """``st.hybrid`` in the state space's variables (see the module docstring), and the relations
    of its conditions that the solver watches as event conditions."""
    if st.hybrid is None:
        return None, []
    sub = _alias_map(st)
    sub[INITIAL] = INITIAL_FLAG
    space = _Space(sub, _computed(st), LeftLimits(st))
    clauses = tuple(dataclasses.replace(c, branches=tuple(_branch(st, b, space, c.level) for b in c.branches))
                    for c in st.hybrid.clauses)
    held = []
    for c in clauses:
        for b in c.branches:
            held += [a.target for a in b.actions if a.kind == "assign" and a.target not in held]
    hybrid = dataclasses.replace(st.hybrid, clauses=clauses, discrete_states=tuple(n for n in st.states if n in held))
    relations, times = watched(hybrid, st)
    return dataclasses.replace(hybrid, time_events=tuple(times)), relations

