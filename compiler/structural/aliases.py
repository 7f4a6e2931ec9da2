"""Alias elimination: equations ``a = b``, ``a = -b``, ``a = k*b`` (``k`` a parameter expression)
and ``a = parameter expression`` remove one unknown each, substituted everywhere else.

Of two aliased variables the one with the higher ``priority`` is kept; top-level inputs are kept
always (they can be alias targets, never dropped). Constraints between two differentiated
variables with a ratio other than ±1 are left to index reduction; a differentiated variable
is never set to a constant. Parameter coefficients are taken to be nonzero (a gear ratio, a
radius).
"""
from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from typing import Callable, Container, Mapping, Sequence

import sympy as sp

from ..delays import DelayOf, symbols_in
from ..ir import Alias
from ..symbolic import der_symbol, is_der, var_symbol

#: ``priority(name, differentiated names)``: of two aliased variables the higher one is kept
Priority = Callable[[str, set[str]], tuple]


@dataclass(frozen=True, kw_only=True)
class AliasElimination:
    """The aliases (in terms of surviving variables), the substitution applied, and the equations
    left: their indices in the input and their residuals with the aliases substituted."""

    aliases: tuple[Alias, ...]
    substitution: Mapping[sp.Symbol, sp.Expr]
    kept: tuple[int, ...]
    residuals: tuple[sp.Expr, ...]


def linear_pair(r: sp.Expr, unknowns: Container[sp.Symbol], params: set[sp.Symbol]):
    """(a, ca, b, cb) if r = ca*a + cb*b with parameter coefficients, or (a, ca, None, c0) if r = ca*a + c0."""
    syms = r.free_symbols
    uk = [s for s in syms if s in unknowns]
    if not uk or len(uk) > 2 or any(s not in unknowns and s not in params for s in syms):
        return None
    if r.atoms(sp.Piecewise):
        return None
    split = _linear_terms(r, uk)
    if split is not None:
        coeffs, rest = split
    else:
        coeffs = []
        for s in uk:
            c = sp.diff(r, s)
            if c.free_symbols & set(uk):
                return None
            coeffs.append(c)
        rest = sp.expand(r - sum(c * s for c, s in zip(coeffs, uk)))
    if len(uk) == 2:
        if rest != 0:
            return None
        return uk[0], coeffs[0], uk[1], coeffs[1]
    if rest.free_symbols - params:
        return None
    return uk[0], coeffs[0], None, rest


def _linear_terms(r: sp.Expr, uk: list[sp.Symbol]):
    """(coefficients of ``uk``, the rest expanded) where ``r`` is a sum whose every term is free of
    ``uk`` or one of them times a factor free of them (``Q1 - G*T1 + T2/C``), read off the terms;
    None for any other form (``G*(T1 - T2)``: differentiated instead). The coefficients are those
    sympy's diff gives, without its cost (an elimination reads one per equation)."""
    coeffs = dict.fromkeys(uk, sp.Integer(0))
    rest = []
    for term in sp.Add.make_args(r):
        inside = [s for s in uk if term.has(s)]
        if not inside:
            rest.append(term)
            continue
        if len(inside) > 1:
            return None
        c, m = term.as_independent(inside[0], as_Add=False)
        if m != inside[0]:
            return None
        coeffs[inside[0]] += c
    return [coeffs[s] for s in uk], sp.expand(sp.Add(*rest))


def _ratio(expr: sp.Expr, sym: sp.Symbol) -> sp.Expr:
    """``expr / sym`` for an alias ``expr = c * sym``: sympy's own cancellation takes ``sym`` out
    of the product; the (slow) simplify only where it did not."""
    ratio = expr / sym
    return sp.simplify(ratio) if ratio.has(sym) else ratio


class _Either:
    """Membership in either of two sets, without building their union (an elimination asks once
    per equation: a union would make it O(n^2))."""

    def __init__(self, first: set, second: set):
        self.first, self.second = first, second

    def __contains__(self, item) -> bool:
        return item in self.first or item in self.second


def _free_symbols(expr: sp.Basic) -> set:
    return expr.free_symbols


class _Elimination:
    """The state of one elimination: equations still in play, the unknowns left, what was done."""

    def __init__(self, residuals: Sequence[sp.Expr], unknowns: set[sp.Symbol], inputs: set[sp.Symbol],
                 parameters: set[sp.Symbol], priority: Priority):
        self.residuals = list(residuals)
        self.live = [True] * len(self.residuals)
        #: the symbols a substitution must reach (those of delays' arguments too, where there are any)
        self.symbols = symbols_in if any(r.has(DelayOf) for r in self.residuals) else _free_symbols
        self.differentiated = {s.name[4:-1] for r in self.residuals for s in self.symbols(r) if is_der(s)}
        self.unknowns = set(unknowns)
        self.inputs = set(inputs)
        self.parameters = set(parameters)
        self.priority = priority
        self.aliases: list[Alias] = []
        self.substitution: dict[sp.Symbol, sp.Expr] = {}
        # which equations, and which substitutions, a symbol occurs in: a substitution is applied
        # where its variable occurs only, so that an elimination costs O(n), not O(n^2)
        self.occurs_in: dict[sp.Symbol, set[int]] = defaultdict(set)
        for j, r in enumerate(self.residuals):
            for sym in self.symbols(r):
                self.occurs_in[sym].add(j)
        self.used_by: dict[sp.Symbol, set[sp.Symbol]] = defaultdict(set)

    def alias_of(self, r: sp.Expr):
        """``(keep, drop, expr)``: equation ``r`` says ``drop = expr`` (``keep`` its one variable, or
        None for a parameter expression), or None."""
        pair = linear_pair(r, _Either(self.unknowns, self.inputs), self.parameters)
        if pair is None:
            return None
        a, ca, b, cb = pair
        if b is None:
            # a = -c0/ca: only for variables that are not differentiated
            if a in self.inputs or a.name in self.differentiated or ca.free_symbols or ca == 0:
                return None
            return None, a, -cb / ca
        if a in self.inputs and b in self.inputs:
            return None
        ratio_ab = -cb / ca          # a = ratio_ab * b
        if a.name in self.differentiated and b.name in self.differentiated and not (ratio_ab == 1 or ratio_ab == -1):
            return None              # leave constraints between states to index reduction
        pa, pb = self.priority(a.name, self.differentiated), self.priority(b.name, self.differentiated)
        if a in self.inputs:
            pa, pb = (1,), (0,)
        elif b in self.inputs:
            pa, pb = (0,), (1,)
        keep, drop, expr = (a, b, (-ca / cb) * a) if (pa >= pb and cb != 0) or ca == 0 else (b, a, ratio_ab * b)
        return None if drop in self.inputs else (keep, drop, expr)

    def substitution_for(self, keep, drop, expr) -> dict | None:
        """``drop -> expr``, with ``der(drop)`` too when ``drop`` is differentiated (or None)."""
        sub = {drop: expr}
        if drop.name in self.differentiated:
            if keep is None or keep in self.inputs:
                return None
            sub[der_symbol(drop.name)] = (expr / keep) * der_symbol(keep.name)
            self.differentiated.add(keep.name)    # der(keep) now appears in the equations
        return sub

    def apply(self, k: int, keep, drop, expr, sub: dict) -> None:
        """Drop equation ``k`` and variable ``drop``; substitute ``sub`` in every other equation."""
        for j in sorted(set().union(*(self.occurs_in.get(v, ()) for v in sub))):
            if self.live[j] and j != k:
                self.residuals[j] = self.residuals[j].xreplace(sub)
                for sym in self.symbols(self.residuals[j]):
                    self.occurs_in[sym].add(j)
        for s in list(set().union(*(self.used_by.get(v, ()) for v in sub))):
            self.substitution[s] = self.substitution[s].xreplace(sub)
            for sym in self.symbols(self.substitution[s]):
                self.used_by[sym].add(s)
        self.substitution.update(sub)
        for s, e in sub.items():
            for sym in self.symbols(e):
                self.used_by[sym].add(s)
        self.live[k] = False
        self.unknowns.discard(drop)
        coef = _ratio(expr, keep) if keep is not None else expr
        self.aliases.append(Alias(name=drop.name, coefficient=coef, target=keep.name if keep is not None else None))

    def final_aliases(self) -> tuple[Alias, ...]:
        """Every alias in terms of surviving variables."""
        final = []
        for al in self.aliases:
            expr = self.substitution[var_symbol(al.name)]
            syms = [s for s in expr.free_symbols if s in self.unknowns or s in self.inputs]
            if len(syms) == 1:
                final.append(Alias(name=al.name, coefficient=_ratio(expr, syms[0]), target=syms[0].name))
            elif not syms:
                final.append(Alias(name=al.name, coefficient=expr, target=None))
            else:
                final.append(al)
        return tuple(final)


def eliminate_aliases(residuals: Sequence[sp.Expr], *, unknowns: set[sp.Symbol], inputs: set[sp.Symbol],
                      parameters: set[sp.Symbol], priority: Priority) -> AliasElimination:
    """Eliminate the aliases among ``residuals`` (see the module docstring), until none is left."""
    state = _Elimination(residuals, unknowns, inputs, parameters, priority)
    changed = True
    while changed:
        changed = False
        for k, r in enumerate(state.residuals):
            if not state.live[k]:
                continue
            found = state.alias_of(r)
            if found is None:
                continue
            sub = state.substitution_for(*found)
            if sub is None:
                continue
            state.apply(k, *found, sub)
            changed = True
    kept = tuple(k for k, live in enumerate(state.live) if live)
    return AliasElimination(aliases=state.final_aliases(), substitution=state.substitution, kept=kept,
                            residuals=tuple(state.residuals[k] for k in kept))
