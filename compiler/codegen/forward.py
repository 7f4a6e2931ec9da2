"""The forward simulation module: rhs, outputs, Jacobian, event functions and ``simulate``.

Everything is vectorised: ``x`` may be ``(n_states,)``, ``(n_states, n_times)`` or
``(n_states, n_batch, n_times)``; a parameter given as an array ``(n_batch,)`` broadcasts along
the batch axis. The solver loop itself lives in ``mdlsim.stdlib.runtime``; the module only carries the
model. Event conditions can be frozen (``mode``) so the solver integrates a smooth system
between switches and stops exactly on each switching surface. Each function comes in up to three
flavours: whole arrays (NumPy), one point as plain Python (``_s``, what scipy's solvers call) and
one point in the subset of Python that numba compiles (``_n``).
"""
from __future__ import annotations

import functools
from typing import Callable

import sympy as sp

from ..delays import Delay, DelayOf, describe, state_space_delays
from ..ir import InitialSystem, Plan
from ..statespace import StateSpace
from ..symbolic import der_symbol, var_symbol
from ..vectorise import vectorise
from .emit import BlockEmitter, needed_blocks
from .hybrid import hybrid_functions
from .layout import identifiers, wrap_module
from .module import (Context, Origin, algebraic_symbols, aliases_function, argument_locals, context, function, header,
                     module_tail, names_for, noevent_time_crossings, noevent_time_instants, parameter_idents,
                     parameters_of, preamble)
from .names import comment_text
from .runs import LOOPS, SLICES, Runs, overlay
from .. import numeric_calls
from .printing import CompiledPrinter, Printer, ScalarPrinter, cse_lines, without_tables

#: how the compiled flavour reads a frozen event condition (the NumPy flavours: ``mode is None``)
_FROZEN_NUMPY, _FROZEN_COMPILED = " if mode is None else mode[", " if not frozen else mode["


def _targets(results) -> set:
    out: set = set()
    for e in results:
        out |= sp.sympify(e).free_symbols
    return out


def _plan(ctx: Context, idx: list[int]) -> Plan | None:
    """The runs of array elements among the blocks ``idx`` (None: none, or not vectorised)."""
    if not ctx.vectorised:
        return None
    plan = vectorise(ctx.ss.blocks, idx, {"x": ctx.ss.states, "u": ctx.ss.inputs}, ctx.conditions)
    return plan if plan.runs else None


def _body(ctx: Context, pr: Printer, results, frozen: bool, style: str | None) -> tuple[list[str], Runs | None]:
    """The statements computing what ``results`` need (``style``: how runs are written, None:
    every block on its own), and the runs they hold (None: none)."""
    ss = ctx.ss
    idx = needed_blocks(ss.blocks, _targets(results), ctx.conditions)
    emitter = BlockEmitter(pr, ctx.conditions, frozen=frozen, where=ctx.origin.where)
    labels = ctx.block_labels if style != LOOPS else {}
    plan = _plan(ctx, idx) if style is not None else None
    if plan is None:
        return emitter.emit(ss.blocks, idx, "    ", labels), None
    runs = Runs(plan, ctx.names, style)
    with overlay(pr, runs.elements):
        body = emitter.emit_plan(ss.blocks, plan, "    ", labels, runs)
    if style == SLICES and _full_rows(ctx, pr, body):
        body.insert(0, _full_rows(ctx, pr, body))
    return body, runs


def _full_rows(ctx: Context, pr: Printer, body: list[str]) -> str:
    """The line that broadcasts ``x`` and ``u`` (those ``body`` uses) to the points' shape of
    everything else it uses, so that their slices broadcast as their rows one at a time do."""
    used = identifiers(body)
    rows = [a for a in ("x", "u") if a in used]
    if not rows:
        return ""
    known = [pr.names[n] for n in ctx.ss.known]
    entries = [e for e in ["t"] + parameter_idents(ctx.ss, pr) + known if e in used]
    tail = "," if len(entries) == 1 else ""
    return (f"    {', '.join(rows)}, = _rt.full_rows(({', '.join(rows)},), ({', '.join(entries)}{tail}))"
            "   # (their slices broadcast as their rows do)")


def _stacked(pr: Printer, results, runs: Runs | None) -> str:
    """The NumPy flavour's ``_rt.stack`` of ``results``, a run's elements as slices of its array."""
    if runs is None:
        return f"_rt.stack([{', '.join(pr.doprint(e) for e in results)}])"
    parts = []
    with overlay(pr, runs.elements):
        for part in runs.parts(results):
            parts.append(f"[{', '.join(pr.doprint(e) for e in part[1])}]" if part[0] == "entries"
                         else runs.rows_text(*part[1:]))
    return f"_rt.stack_rows({', '.join(parts)})"


def model_function(signature: str, doc: str, ctx: Context, pr: Printer, results, frozen: bool,
                   scalar: bool = False) -> list[str]:
    """A function of (t, x, u, w, P) computing the blocks ``results`` need and returning them stacked.

    ``scalar``: the plain-Python flavour for one point at a time (x, u, w are sequences of floats);
    without results it returns an empty array (a model without states has a right-hand side of
    none), the NumPy flavour None. The NumPy flavour computes runs of array elements as slices.
    """
    ss = ctx.ss
    body, runs = _body(ctx, pr, results, frozen, None if scalar or not results else SLICES)
    if not results:
        body.append("    return np.zeros(0)" if scalar else "    return None")
    elif scalar:
        body.append(f"    return np.array([{', '.join(pr.doprint(e) for e in results)}])")
    else:
        body.append(f"    return {_stacked(pr, results, runs)}")
    return function(signature, doc, argument_locals(ss, pr), body, parameters_of(ss, pr)) + [""]


def _compiled_results(pr: Printer, results, runs: Runs | None) -> list[str]:
    """``out[k] = ...`` for each result, a run's elements as one slice assignment."""
    if runs is None:
        return [f"    out[{k}] = {pr.doprint(e)}" for k, e in enumerate(results)]
    lines, k = [], 0
    with overlay(pr, runs.elements):
        for part in runs.parts(results):
            if part[0] == "entries":
                lines += [f"    out[{k + m}] = {pr.doprint(e)}" for m, e in enumerate(part[1])]
                k += len(part[1])
            else:
                n = part[3] - part[2]
                lines.append(f"    out[{k}:{k + n}] = {runs.rows_text(*part[1:])}")
                k += n
    return lines


def compiled_function(signature: str, doc: str, ctx: Context, pr: Printer, results, frozen: bool,
                      as_bool: bool = False) -> list[str]:
    """A numba-compilable function of (t, x, u, w, P[, mode, frozen]) returning a float64 array;
    runs of array elements as loops."""
    ss = ctx.ss
    body, runs = _body(ctx, pr, results, frozen, None if as_bool else LOOPS)
    body = [ln.replace(_FROZEN_NUMPY, _FROZEN_COMPILED) for ln in body]
    body.append(f"    out = np.empty({len(results)}, dtype=np.bool_)" if as_bool
                else f"    out = np.empty({len(results)})")
    body += _compiled_results(pr, results, runs)
    return function(signature, doc, argument_locals(ss, pr), body + ["    return out"],
                    parameters_of(ss, pr, slices=False)) + [""]


def _jacobian_entries(ss: StateSpace) -> dict[tuple[int, int], sp.Expr]:
    """The nonzero d f_i / d x_j by (i, j), row by row, of the closed forms with the event
    conditions as frozen symbols: each f_i differentiated by the states it contains only, so that
    a model of n cells costs O(n), not O(n^2), and its code lists the nonzero entries."""
    sub: dict = {}
    for b in ss.blocks:
        sub[b.var] = b.expr.xreplace(sub)
    index = {var_symbol(n): j for j, n in enumerate(ss.states)}
    entries = {}
    for i, n in enumerate(ss.states):
        f = sub[der_symbol(n)]
        for x in sorted(f.free_symbols & index.keys(), key=index.get):
            d = sp.diff(f, x)
            if d != 0:
                entries[(i, index[x])] = d
    return entries


def _frozen_conditions(ctx: Context, pr: Printer, entries, labels) -> list[str]:
    """The event conditions the Jacobian's ``entries`` use, frozen (from ``mode``) unless ``mode`` is None."""
    conditions = ctx.conditions
    used = set()
    for e in entries:
        used |= {s for s in e.free_symbols if s in conditions}
    if not used:
        return []
    idx = needed_blocks(ctx.ss.blocks, set().union(*(conditions[c].free_symbols for c in used)), conditions)
    em = BlockEmitter(pr, conditions, frozen=True, where=ctx.origin.where)
    lines = em.emit(ctx.ss.blocks, idx, "    ", labels)
    for c in sorted(used, key=lambda s: s.name):
        if c not in em.defined:
            lines.append(f"    {c.name} = {pr.doprint(conditions[c])}{_FROZEN_NUMPY}{int(c.name[2:])}]")
    return lines


def _compiled_jacobian(ctx: Context, pr: Printer, entries: dict) -> list[str]:
    body = [ln.replace(_FROZEN_NUMPY, _FROZEN_COMPILED) for ln in _frozen_conditions(ctx, pr, entries.values(), {})]
    cse, exprs = cse_lines(pr, list(entries.values()), "    ")
    body += cse
    n = len(ctx.ss.states)
    body.append(f"    out = np.zeros(({n}, {n}))")
    body += [f"    out[{i}, {j}] = {e}" for (i, j), e in zip(entries, exprs)]
    return function("_jacobian_n(t, x, u, w, P, mode, frozen)",
                    "d f / d x for one point, (n_states, n_states), analytic.", argument_locals(ctx.ss, pr),
                    body + ["    return out"], parameters_of(ctx.ss, pr, slices=False)) + [""]


def _jacobian(ctx: Context, entries: Callable[[], dict]) -> list[str]:
    """The NumPy Jacobian: closed forms (common subexpressions shared; ``entries()``: the nonzero
    ones, :func:`_jacobian_entries`), or differences of ``_rhs``."""
    ss, pr = ctx.ss, ctx.printer
    if ss.implicit or numeric_calls.missing_derivatives(entries().values()):
        # (a function compiled from its algorithm without a derivative annotation: differences)
        body = ["    return _rt.numeric_jacobian(lambda x: _rhs(t, x, u, w, P, mode, guess), x)"]
    else:
        jac = entries()
        body = _frozen_conditions(ctx, pr, jac.values(), ctx.block_labels)
        cse, exprs = cse_lines(pr, list(jac.values()), "    ")
        n = len(ss.states)
        nonzero = ", ".join(f"({i}, {j}): {e}" for (i, j), e in zip(jac, exprs))
        body += cse + [f"    return _rt.sparse_matrix({n}, {n}, {{{nonzero}}})"]
    return function("_jacobian(t, x, u, w, P, mode=None, guess=None)",
                    "d f / d x, shape (n_states, n_states, ...), analytic (common subexpressions shared).",
                    argument_locals(ss, pr), body, parameters_of(ss, pr)) + [""]


def _event_function(ctx: Context, signature: str, doc: str, exprs, returns: str) -> list[str]:
    """``_crossings`` or ``_modes``: ``returns`` formats the printed ``exprs`` (None without events)."""
    if not ctx.ss.events:
        return function(signature, doc, [], ["    return None"]) + [""]
    pr = ctx.printer
    idx = needed_blocks(ctx.ss.blocks, _targets(exprs), ctx.conditions)
    emitter = BlockEmitter(pr, ctx.conditions, frozen=False, where=ctx.origin.where)
    body = emitter.emit(ctx.ss.blocks, idx, "    ", ctx.block_labels)
    body.append(f"    return {returns.format(', '.join(pr.doprint(e) for e in exprs))}")
    return function(signature, doc, argument_locals(ctx.ss, pr), body, parameters_of(ctx.ss, pr)) + [""]


def _numpy_functions(ctx: Context) -> list[str]:
    ss, pr = ctx.ss, ctx.printer
    ders = [der_symbol(n) for n in ss.states]
    return (model_function("_rhs(t, x, u, w, P, mode=None, guess=None)",
                           "x' = f(x, u, w, t); ``mode`` freezes the event conditions (a tuple of bools).",
                           ctx, pr, ders, frozen=True)
            + model_function("_outputs(t, x, u, w, P, mode=None, guess=None)", "OUTPUTS then EXTRA_OUTPUTS.",
                             ctx, pr, list(ss.output_exprs), frozen=True))


def _scalar_functions(ctx: Context) -> list[str]:
    """The plain-Python flavours the forward solver calls one point at a time."""
    ss = ctx.ss
    spr = ScalarPrinter(ctx.names)
    outputs = list(ss.output_exprs[:len(ss.outputs)])
    return (model_function("_rhs_s(t, x, u, w, P, mode=None, guess=None)", "_rhs for one point (sequences of floats).",
                           ctx, spr, [der_symbol(n) for n in ss.states], frozen=True, scalar=True)
            + model_function("_outputs_s(t, x, u, w, P, mode=None, guess=None)", "OUTPUTS for one point.",
                             ctx, spr, outputs, frozen=True, scalar=True)
            + model_function("_crossings_s(t, x, u, w, P, guess=None)", "_crossings for one point.",
                             ctx, spr, [e.crossing for e in ss.events], frozen=False, scalar=True)
            + _tracked_function(ctx, spr) + _events_function(ctx, spr))


def _tracked_function(ctx: Context, spr) -> list[str]:
    """``TRACKED`` (how many) and ``_tracked_s``: the zero-crossing functions of the relations
    under noEvent that depend on time itself, which the scipy runtime integrates along with the
    states for its step control (none: no function)."""
    tracked, instants = noevent_time_crossings(ctx.ss), noevent_time_instants(ctx.ss)
    lines = [f"TRACKED = {len(tracked)}", f"NOEVENT_INSTANTS = {len(instants)}", ""]
    if tracked:
        lines += model_function("_tracked_s(t, x, u, w, P, guess=None)",
                                "The zero-crossing functions of the noEvent relations on time (TRACKED).",
                                ctx, spr, list(tracked), frozen=False, scalar=True)
    if instants:
        lines += model_function("_noevent_instants_s(t, x, u, w, P, guess=None)",
                                "The times at which the noEvent relations on time alone switch "
                                "(NOEVENT_INSTANTS): a run's segments end there.",
                                ctx, spr, list(instants), frozen=False, scalar=True)
    return lines


def _events_function(ctx: Context, spr: ScalarPrinter) -> list[str]:
    """``_events_s``: the event conditions (as ``_modes``) and their zero-crossing functions at one
    point, from one evaluation of the blocks both need (the scipy integrator's check after each step)."""
    ss = ctx.ss
    signature, doc = "_events_s(t, x, u, w, P, guess=None)", "(_modes, _crossings_s) for one point."
    if not ss.events:
        return function(signature, doc, [], ["    return None"]) + [""]
    conditions, crossings = [e.condition for e in ss.events], [e.crossing for e in ss.events]
    idx = needed_blocks(ss.blocks, _targets(conditions + crossings), ctx.conditions)
    body = BlockEmitter(spr, ctx.conditions, frozen=False, where=ctx.origin.where).emit(ss.blocks, idx, "    ",
                                                                                          ctx.block_labels)
    body.append(f"    return ({''.join(f'bool({spr.doprint(c)}), ' for c in conditions)}), "
                f"[{', '.join(spr.doprint(g) for g in crossings)}]")
    return function(signature, doc, argument_locals(ss, spr), body, parameters_of(ss, spr)) + [""]


def _compiled_functions(ctx: Context, entries: Callable[[], dict]) -> list[str]:
    """The numba-compilable flavour (mdlsim.stdlib.runtime.forward_compiled compiles and integrates
    it when numba is there); none when a block needs Newton. ``entries()``: the Jacobian's nonzero
    entries (:func:`_jacobian_entries`)."""
    ss = ctx.ss
    if ss.hybrid is not None:
        return ["NUMBA_READY = False   # when-clauses: the scipy integrator's event iteration only", ""]
    if ctx.names.delays:
        return ["NUMBA_READY = False   # delay(): the history of its argument is kept by the scipy integrator", ""]
    if ss.implicit:
        return ["NUMBA_READY = False   # a block is solved by Newton: no compiled flavour", ""]
    cpr = CompiledPrinter(ctx.names, zero_division_raises=True)
    outputs = list(ss.output_exprs[:len(ss.outputs)])
    rhs = compiled_function("_rhs_n(t, x, u, w, P, mode, frozen)", "x' for one point (float64 arrays).",
                            ctx, cpr, [der_symbol(n) for n in ss.states], frozen=True)
    refused = without_tables(rhs, "NUMBA_READY", "the model")
    if refused is not rhs:      # a table or a function compiled from its algorithm in x': the
        return refused          # flavour's other functions are not made (they would be dropped)
    return without_tables(["NUMBA_READY = True"] + rhs
            + compiled_function("_outputs_n(t, x, u, w, P, mode, frozen)", "OUTPUTS for one point.",
                                ctx, cpr, outputs, frozen=True)
            + compiled_function("_crossings_n(t, x, u, w, P)", "Zero-crossing functions for one point.",
                                ctx, cpr, [e.crossing for e in ss.events], frozen=False)
            + compiled_function("_modes_n(t, x, u, w, P)", "Event conditions for one point.",
                                ctx, cpr, [e.condition for e in ss.events], frozen=False, as_bool=True)
            + _compiled_jacobian(ctx, cpr, entries()), "NUMBA_READY", "the model")


def _delay_functions(ctx: Context, delays: tuple[Delay, ...]) -> list[str]:
    """``DELAYS`` (each call described) and, with delays, what the runtime's history of them calls:
    ``_delay_bounds(P)`` ((T, T_max) of each, T NaN where it varies), ``DELAY_NESTED`` (the delays
    in each one's argument), ``_DELAY_ARGS`` (the function of each one's argument at one point)
    and ``_delay_times_s`` (their delay times at one point)."""
    described = tuple(f"{describe(d.node)} at {d.node.place}" for d in delays)
    lines = [f"DELAYS = {described!r}", ""]
    if not delays:
        return lines
    # the delays inside each one's argument (the history must reach back through both)
    nested = tuple(tuple(sorted(ctx.names.delays[n.index] for n in d.node.argument.atoms(DelayOf))) for d in delays)
    lines = [f"DELAYS = {described!r}", f"DELAY_NESTED = {nested!r}", ""]
    spr = ScalarPrinter(ctx.names)
    bounds = [f"({spr.doprint(d.node.delay_time) if d.constant else 'math.nan'}, {spr.doprint(d.node.delay_max)})"
              for d in delays]
    lines += function("_delay_bounds(P)", "(delayTime, delayMax) of each delay (delayTime NaN where it varies).",
                      [], [f"    return ({', '.join(bounds)},)"], parameters_of(ctx.ss, spr)) + [""]
    for k, d in enumerate(delays):      # one function each: a delay of a delay computes its inner one only
        lines += model_function(f"_delay_arg{k}_s(t, x, u, w, P, mode=None, guess=None)",
                                f"The argument of {described[k]} at one point (its history).", ctx, spr,
                                [d.node.argument], frozen=False, scalar=True)
    return (lines + [f"_DELAY_ARGS = ({''.join(f'_delay_arg{k}_s, ' for k in range(len(delays)))})", ""]
            + model_function("_delay_times_s(t, x, u, w, P, mode=None, guess=None)",
                             "The delay times at one point.", ctx, spr, [d.node.delay_time for d in delays],
                             frozen=False, scalar=True))


def _call(name: str, doc: str, call: str) -> list[str]:
    return [f"def {name}(t, x, u, p=None, w=None):", f'    """{doc}"""',
            "    x, u, w, P = _rt.prepare_call(_MODULE, x, u, w, p)",
            "    with np.errstate(all='ignore'):",
            f"        return {call}(t, x, u, w, P)", ""]


def _public_api() -> list[str]:
    return (_call("rhs", "x' = f(x, u, w, t); arrays (n, ...) broadcast; ``p`` overrides PARAMETERS.", "_rhs")
            + _call("outputs", "y = h(x, u, w, t): OUTPUTS then EXTRA_OUTPUTS.", "_outputs")
            + _call("jacobian", "d rhs / d x, shape (n_states, n_states, ...).", "_jacobian")
            + _call("algebraic", "Every algebraic variable (ALGEBRAIC).", "_algebraic")
            + ['def simulate(t, u, p=None, x0=None, w=None, method=None, rtol=1e-6, atol=None, max_step=None):',
               '    """Integrate from ``t[0]`` over the grid ``t``; ``u`` is an array (n_inputs, len(t)),',
               "    a callable u(t, x, y) or a driver (mdlsim.stdlib.drivers); ``method``: None (the",
               "    default: $MDLSIM_SOLVER, else 'auto', the compiled integrator where it applies, else",
               "    LSODA), a scipy method or 'compiled[:rodas4|:dopri5]'. Returns a",
               "    ``mdlsim.stdlib.runtime.Result``.\"\"\"",
               "    return _rt.simulate_forward(_MODULE, t, u, p=p, x0=x0, w=w, method=method, rtol=rtol, "
               "atol=atol,",
               "                                max_step=max_step)",
               ""])


def generate_forward(ss: StateSpace, origin: Origin, initial: InitialSystem | None = None,
                     vectorised: bool = True) -> str:
    """The text of the forward module for ``ss`` (``initial``: its initial system; None: the states
    start at their start values; ``vectorised``: runs of array elements as array operations, else
    one statement per element)."""
    names = names_for(ss)
    delays = state_space_delays(ss)
    names.delays.update({d.node.index: k for k, d in enumerate(delays)})
    ctx = context(ss, names, Printer(names), origin, initial, vectorised)
    doc = f"Forward simulation of {comment_text(ss.name)}: x' = f(x, u, w, t), y = h(x, u, w, t)."
    out = header("forward", ss, origin) + preamble(ctx, "forward", doc, origin) + _delay_functions(ctx, delays)
    entries = functools.cache(lambda: _jacobian_entries(ss))       # the same for both flavours
    out += _numpy_functions(ctx) + _scalar_functions(ctx) + _compiled_functions(ctx, entries)
    out += model_function("_algebraic(t, x, u, w, P, mode=None, guess=None)",
                          "Every algebraic variable (ALGEBRAIC), for results and plots.",
                          ctx, ctx.printer, algebraic_symbols(ss), frozen=True)
    out += _event_function(ctx, "_crossings(t, x, u, w, P, guess=None)",
                           "Zero-crossing functions of the event conditions (EVENTS), one row each.",
                           [e.crossing for e in ss.events], "_rt.stack([{}])")
    out += _event_function(ctx, "_modes(t, x, u, w, P, guess=None)",
                           "The values of the event conditions at a point (to freeze them until the next event).",
                           [e.condition for e in ss.events], "tuple(bool(c) for c in ({},))")
    out += hybrid_functions(ctx)
    out += aliases_function(ss, ctx.printer) + _jacobian(ctx, entries) + _public_api()
    out += numeric_calls.definitions(names.numeric) + module_tail()
    return wrap_module("\n".join(out))
