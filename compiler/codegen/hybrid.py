"""The discrete part of a forward module (``ss.hybrid``): the when-clauses as functions the
forward runtime's event iteration calls (mdlsim.stdlib.runtime.forward_hybrid).

- ``HYBRID``, ``WHEN_BRANCHES`` ((clause, 'File.mdl:LINE (when)') per branch),
  ``WHEN_AT_START`` (per branch: an assert, checked at the start as well), ``WHEN_LEVEL`` (per
  branch: an equation v = f(pre(v)), acting wherever its condition holds), ``DISCRETE_STATES``;
- ``_samples(P)``: the ``sample(start, interval)`` calls, ``_time_events(P)``: the times where a
  condition on time alone switches;
- ``_when_conditions_s(t, x, u, w, P, pre, flags)``: each branch's condition (``flags``:
  initial(), terminal(), then each sample's value; ``pre``: the states before the event);
- ``_when_actions_s(t, x, u, w, P, pre, fire)``: the states after the branches ``fire`` have
  acted, and the assertions and terminations they raised, as ``(kind, message, place)``.

Without when-clauses the module has ``HYBRID = False`` only.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from mdlsim.dsl.diagnostics import Diagnostic, MdlError

from ..hybrid import place
from ..hybrid_space import INITIAL_FLAG
from ..symbolic import TERMINAL
from .emit import BlockEmitter, needed_blocks
from .layout import constant
from .module import Context, argument_locals, function, local, parameters_of
from .names import py_literal
from .printing import ScalarPrinter


@dataclass(frozen=True)
class Flavour:
    """What the when-functions carry: the forward module's states (``x``), or the inverse
    module's known inputs (passed as ``x``, the prescribed outputs' values at the point as ``u``:
    ``rows[i]`` values of output i, y, y', ...)."""

    carrier: tuple[str, ...]
    rows: tuple[int, ...] | None = None

    def locals(self, ctx: Context, pr) -> list:
        if self.rows is None:
            return argument_locals(ctx.ss, pr)
        out = [local(pr.names[n], f"x[{k}]") for k, n in enumerate(self.carrier)]
        offset = 0
        for i, n in enumerate(self.rows):
            out += [local(f"_y{i}_{j}", f"u[{offset + j}]") for j in range(n)]
            offset += n
        return out


def _pre_map(ctx: Context, exprs, carrier) -> dict:
    """pre(v) -> the symbol ``_pre<k>`` of the carried variable k; pre() of anything else is refused."""
    states = {n: k for k, n in enumerate(carrier)}
    out = {}
    for e in exprs:
        for s in sp.sympify(e).free_symbols:
            if s.name.startswith("pre(") and s not in out:
                name = s.name[4:-1]
                if name not in states:
                    raise MdlError(Diagnostic(f"pre({name}): '{name}' is not a state or a variable assigned in a "
                                              "when-clause; pre() of other variables is not supported yet",
                                              file=ctx.ss.file))
                out[s] = sp.Symbol(f"_pre{states[name]}")
    return out


def _flags(ctx: Context) -> dict:
    flags = {INITIAL_FLAG: "flags[0]", TERMINAL: "flags[1]"}
    flags.update({sp.Symbol(f"_sample{k}"): f"flags[{k + 2}]" for k in range(len(ctx.ss.hybrid.samples))})
    return flags


def _function(ctx: Context, signature: str, doc: str, exprs, tail, flavour: Flavour) -> list[str]:
    """A plain-Python function of (t, x, u, w, P, pre, ...): the blocks ``exprs`` need, the pre
    values and flags they use as locals, then ``tail(printer, substitution)``'s lines."""
    pr = ScalarPrinter(ctx.names)
    pre = _pre_map(ctx, exprs, flavour.carrier)
    used = set().union(*(sp.sympify(e).free_symbols for e in exprs)) if exprs else set()
    idx = needed_blocks(ctx.ss.blocks, used, ctx.conditions)
    body = BlockEmitter(pr, ctx.conditions, frozen=False, where=ctx.origin.where).emit(ctx.ss.blocks, idx, "    ",
                                                                                  ctx.block_labels)
    head = [f"    {sym.name} = pre[{sym.name[4:]}]" for sym in sorted(set(pre.values()), key=lambda s: s.name)]
    head += [f"    {sym.name} = {source}" for sym, source in _flags(ctx).items() if sym in used]
    return function(signature, doc, flavour.locals(ctx, pr), head + body + tail(pr, pre),
                    parameters_of(ctx.ss, pr)) + [""]


def _conditions(ctx: Context, flavour: Flavour) -> list[str]:
    branches = [b for c in ctx.ss.hybrid.clauses for b in c.branches]

    def tail(pr, pre):
        return [f"    return [{', '.join(f'bool({pr.doprint(b.condition.xreplace(pre))})' for b in branches)}]"]

    return _function(ctx, "_when_conditions_s(t, x, u, w, P, pre, flags, guess=None)",
                     "Each when-branch's condition at one point (WHEN_BRANCHES).",
                     [b.condition for b in branches], tail, flavour)


def _actions(ctx: Context, flavour: Flavour) -> list[str]:
    hybrid, states = ctx.ss.hybrid, flavour.carrier
    branches = [b for c in hybrid.clauses for b in c.branches]
    exprs = [a.value for b in branches for a in b.actions]

    def tail(pr, pre):
        lines = ["    new = list(x)", "    notes = []"]
        for k, b in enumerate(branches):
            lines.append(f"    if fire[{k}]:")
            for a in b.actions:
                value = pr.doprint(sp.sympify(a.value).xreplace(pre))
                where = py_literal(a.where or place(a.span))
                if a.kind in ("assign", "reinit"):
                    lines.append(f"        new[{states.index(a.target)}] = float({value})")
                elif a.kind == "assert":
                    lines.append(f"        if not ({value}):")
                    lines.append(f"            notes.append(({a.level!r}, {py_literal(a.message)}, {where}))")
                elif a.value is sp.true:
                    lines.append(f"        notes.append(('terminate', {py_literal(a.message)}, {where}))")
                else:                       # a terminate() under an if-equation's branch
                    lines.append(f"        if {value}:")
                    lines.append(f"            notes.append(('terminate', {py_literal(a.message)}, {where}))")
            if not b.actions:
                lines.append("        pass")
        return lines + ["    return new, notes"]

    return _function(ctx, "_when_actions_s(t, x, u, w, P, pre, fire, guess=None)",
                     "The states after the firing when-branches have acted, and their notes.", exprs, tail, flavour)


def _parameter_function(ctx: Context, signature: str, doc: str, values: list[str]) -> list[str]:
    body = [f"    return [{', '.join(values)}]"]
    return function(signature, doc, [], body, parameters_of(ctx.ss, ctx.printer)) + [""]


def hybrid_functions(ctx: Context, rows: tuple[int, ...] | None = None) -> list[str]:
    """The module's discrete part (see the module docstring); ``rows``: an inverse module's, the
    number of values of each prescribed output (its relative degree + 1)."""
    hybrid = ctx.ss.hybrid
    if hybrid is None:
        return ["HYBRID = False", ""]
    flavour = Flavour(ctx.ss.known if rows is not None else ctx.ss.states, rows)
    branches = [(k, b.text) for k, c in enumerate(hybrid.clauses) for b in c.branches]
    at_start = tuple(c.checked_at_start for c in hybrid.clauses for _ in c.branches)
    level = tuple(c.level for c in hybrid.clauses for _ in c.branches)
    held = tuple(flavour.carrier.index(n) for n in hybrid.discrete_states)
    pr = ScalarPrinter(ctx.names)
    samples = [f"({pr.doprint(a)}, {pr.doprint(b)})" for a, b in hybrid.samples]
    times = [pr.doprint(e) for e in hybrid.time_events]
    return (["HYBRID = True"] + constant("WHEN_BRANCHES", tuple(branches)) + constant("WHEN_AT_START", at_start)
            + constant("WHEN_LEVEL", level) + constant("DISCRETE_STATES", held)
            + (constant("WHEN_OUTPUT_ROWS", rows) if rows is not None else []) + [""]
            + _parameter_function(ctx, "_samples(P)", "sample(start, interval) of the when-clauses.", samples)
            + _parameter_function(ctx, "_time_events(P)", "Times where a condition on time alone switches.", times)
            + _conditions(ctx, flavour) + _actions(ctx, flavour))


def inverse_rows(inv) -> tuple[int, ...]:
    """The values of each prescribed output the inverse's when-functions get (y, y', ... up to
    its relative degree); a when-clause that uses a higher derivative is refused at its place."""
    rows = tuple(r + 1 for r in inv.relative_degree)
    hybrid = inv.statespace.hybrid
    for b in (b for c in (hybrid.clauses if hybrid else ()) for b in c.branches):
        for e in [b.condition] + [a.value for a in b.actions]:
            for s in sp.sympify(e).free_symbols:
                if s.name.startswith("_y") and "_" in s.name[2:]:
                    i, j = (int(v) for v in s.name[2:].split("_"))
                    if j >= rows[i]:
                        raise MdlError(Diagnostic(f"the when-clause at {b.text.split(' ')[0]} uses derivative {j} "
                                                  f"of the output '{inv.statespace.outputs[i]}', whose relative "
                                                  f"degree is {rows[i] - 1}: the inverse run is not given it",
                                                  b.span))
    return rows
