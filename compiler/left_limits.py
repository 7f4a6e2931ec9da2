"""pre(v) in a when-clause of a variable the continuous equations compute (for ``hybrid_space``):
its left limit at the event, v's closed form from the states as they were before the event.

``c = a + pre(b)`` with ``b = -a`` and ``a = time``: pre(b) is -time there. The closed form goes
through the model's explicit blocks (an algebraic loop's unknown is refused) and must be
continuous in the states: a relation on a variable or on time in it (``b = if x > 0 then 1 else
2``) has, at its own switching instant, a left limit other than its value from the states there,
so that is refused too (declare such a variable discrete: its pre() is then kept exactly).
"""
from __future__ import annotations

import sympy as sp

from mdlsim.dsl.diagnostics import Diagnostic, MdlError

from .ir import Assignment, StructuredModel
from .symbolic import pre_symbol, var_symbol


class LeftLimits:
    """The closed forms of pre(v) for the variables of one model's blocks (computed once each)."""

    def __init__(self, st: StructuredModel):
        self.st = st
        self.states = {var_symbol(n) for n in st.states}
        self.assigned: dict[sp.Symbol, sp.Expr] = {}
        self.implicit: set[sp.Symbol] = set()
        for b in st.blocks:
            if isinstance(b, Assignment):
                self.assigned[b.var] = b.expr
            else:
                self.implicit |= set(b.unknowns)
        self.params = {var_symbol(n) for n in st.parameters} | {var_symbol(n) for n, _ in st.dependent}
        self.memo: dict[sp.Symbol, sp.Expr] = {}

    def substitute(self, expr: sp.Basic, span) -> sp.Basic:
        """``expr`` with pre(v) of every computed variable v as its left limit."""
        sub = {}
        for s in expr.free_symbols:
            if s.name.startswith("pre(") and s.name[4:-1] not in self.st.states:
                sub[s] = self._left_limit(s.name[4:-1], span)
        return expr.xreplace(sub) if sub else expr

    def _left_limit(self, name: str, span) -> sp.Expr:
        value = self._closed(var_symbol(name), name, span)
        for rel in value.atoms(sp.core.relational.Relational):
            if rel.free_symbols - self.params:
                shown = rel.xreplace({s: var_symbol(s.name[4:-1]) for s in rel.free_symbols
                                      if s.name.startswith("pre(")})
                raise MdlError(Diagnostic(
                    f"pre({name}): '{name}' changes at the events of the relation '{sp.sstr(shown)}', and its value "
                    f"before such an event is not kept: declare '{name}' discrete (discrete Real, Integer or "
                    "Boolean, defined by its equation), whose pre() is kept exactly", span))
        return value

    def _closed(self, sym: sp.Symbol, name: str, span) -> sp.Expr:
        """``sym`` from the states before the event (pre(x) for each state x)."""
        if sym in self.memo:
            return self.memo[sym]
        if sym in self.states:
            out = pre_symbol(sym.name)
        elif sym in self.implicit:
            raise MdlError(Diagnostic(
                f"pre({name}): '{name}' depends on '{sym.name}', which an algebraic loop solves for: pre() of such "
                "a variable in a when-clause is not supported yet (pre() of a state or of a variable that "
                "explicit equations compute from the states is)", span))
        elif sym in self.assigned:
            expr = self.assigned[sym]
            out = expr.xreplace({s: self._closed(s, name, span) for s in expr.free_symbols})
        else:                                         # a parameter, an input, time
            out = sym
        self.memo[sym] = out
        return out
