"""The forward simulation module: rhs, outputs, Jacobian, event functions and ``simulate``.

Everything is vectorised: ``x`` may be ``(n_states,)``, ``(n_states, n_times)`` or
``(n_states, n_batch, n_times)``; a parameter given as an array ``(n_batch,)`` broadcasts along
the batch axis. The solver loop itself lives in ``mdlsim.stdlib.runtime``; the module only carries the
model. Event conditions can be frozen (``mode``) so the solver integrates a smooth system
between switches and stops exactly on each switching surface.
"""
from __future__ import annotations

import sympy as sp

from ..algebra import Assignment, NewtonBlock
from ..statespace import StateSpace
from ..symbolic import der_symbol, var_symbol
from .common import BlockEmitter, CompiledPrinter, Names, Printer, ScalarPrinter, comment_text, cse_lines, header, needed_blocks, py_literal


def _names_for(ss: StateSpace) -> Names:
    names = Names()
    for n in ss.parameters:
        names.add(n)
    for n, _ in ss.dependent:
        names.add(n)
    for group in (ss.states, ss.inputs, ss.known):
        for n in group:
            names.add(n)
    for b in ss.blocks:
        if isinstance(b, Assignment):
            names.add(b.var.name)
        else:
            for s in b.unknowns:
                names.add(s.name)
    return names


def _float(expr) -> float | None:
    try:
        return float(expr)
    except (TypeError, ValueError):
        return None


def _parameters_function(ss: StateSpace, pr: Printer) -> list[str]:
    lines = [
        "def parameters(p=None):",
        '    """The parameter tuple the model functions use: defaults, overridden by ``p``',
        "    (name -> value or array (n_batch,)), with the dependent parameters computed.\"\"\"",
        "    _p = _rt.merge_parameters(PARAMETERS, p)",
    ]
    for n in ss.parameters:
        lines.append(f"    {pr.names[n]} = _p[{n!r}]")
    for n, expr in ss.dependent:
        lines.append(f"    {pr.names[n]} = {pr.doprint(expr)}")
    allp = [pr.names[n] for n in ss.parameters] + [pr.names[n] for n, _ in ss.dependent]
    lines.append(f"    return ({', '.join(allp)}{',' if len(allp) == 1 else ''})")
    return lines


def algebraic_symbols(ss: StateSpace) -> list:
    """Every algebraic variable the blocks compute (explicit ones and Newton unknowns), in order."""
    out = []
    for b in ss.blocks:
        for v in ([b.var] if isinstance(b, Assignment) else list(b.unknowns)):
            if not v.name.startswith("der("):
                out.append(v)
    return out


def _unpack_compiled(ss: StateSpace, pr: Printer, indent="    ") -> list[str]:
    """Unpacking for the numba-compilable flavour: every argument is a float64 array."""
    lines = []
    allp = [pr.names[n] for n in ss.parameters] + [pr.names[n] for n, _ in ss.dependent]
    for k, name in enumerate(allp):
        lines.append(f"{indent}{name} = P[{k}]")
    for group, var in ((ss.states, "x"), (ss.inputs, "u"), (ss.known, "w")):
        for k, n in enumerate(group):
            lines.append(f"{indent}{pr.names[n]} = {var}[{k}]")
    return lines


def compiled_function(signature: str, doc: str, ss: StateSpace, pr: Printer, results, frozen: bool,
                      as_bool: bool = False) -> list[str]:
    """A numba-compilable function of (t, x, u, w, P[, mode, frozen]) returning a float64 array."""
    conditions = {e.symbol: e.condition for e in ss.events}
    lines = [f"def {signature}:", f'    """{doc}"""']
    lines += _unpack_compiled(ss, pr)
    targets = set()
    for e in results:
        targets |= sp.sympify(e).free_symbols
    idx = needed_blocks(ss.blocks, targets, conditions)
    em = BlockEmitter(pr, conditions, frozen=frozen)
    em.frozen_test = "frozen"
    body = em.emit(ss.blocks, idx, "    ", {})
    lines += [ln.replace(" if mode is None else mode[", " if not frozen else mode[") for ln in body]
    n = len(results)
    lines.append(f"    out = np.empty({n}, dtype=np.bool_)" if as_bool else f"    out = np.empty({n})")
    for k, e in enumerate(results):
        lines.append(f"    out[{k}] = {pr.doprint(e)}")
    lines.append("    return out")
    lines.append("")
    return lines


def _unpack(ss: StateSpace, pr: Printer, indent="    ", scalar: bool = False) -> list[str]:
    allp = [pr.names[n] for n in ss.parameters] + [pr.names[n] for n, _ in ss.dependent]
    lines = []
    if allp:
        lines.append(f"{indent}({', '.join(allp)},) = P")
    if scalar:
        for group, var in ((ss.states, "x"), (ss.inputs, "u"), (ss.known, "w")):
            if group:
                lines.append(f"{indent}({', '.join(pr.names[n] for n in group)},) = {var}")
        return lines
    for k, n in enumerate(ss.states):
        lines.append(f"{indent}{pr.names[n]} = x[{k}]")
    for k, n in enumerate(ss.inputs):
        lines.append(f"{indent}{pr.names[n]} = u[{k}]")
    for k, n in enumerate(ss.known):
        lines.append(f"{indent}{pr.names[n]} = w[{k}]")
    return lines


def preamble(ss: StateSpace, pr: Printer, mode: str, doc: str, source_hash: str, version: str,
             block_labels) -> list[str]:
    """Imports, the contract's constants, ``parameters()``, ``initial_state()`` and start values."""
    out = [
        py_literal(doc),                 # the docstring, as a literal: a model name may hold quotes
        "import math",
        "",
        "import numpy as np",
        "",
        "from mdlsim.stdlib import runtime as _rt",
        "",
        f"MODEL = {py_literal(ss.name)}",
        f"MODE = {mode!r}",
        f"SOURCE = {py_literal({'file': ss.file, 'sha256': source_hash, 'mdlc': version})}",
        f"DESCRIPTION = {py_literal(ss.description)}",
        f"STATES = {py_literal(ss.states)}",
        f"INPUTS = {py_literal(ss.inputs)}",
        f"KNOWN = {py_literal(ss.known)}",
        f"OUTPUTS = {py_literal(ss.outputs)}",
        f"EXTRA_OUTPUTS = {py_literal(ss.extra_outputs)}",
        f"DISCRETE = {py_literal(tuple(n for n in ss.known if n in ss.discrete))}",
        f"PARAMETERS = {py_literal({n: float(ss.parameter_values[n]) for n in ss.parameters})}",
        f"DEPENDENT_PARAMETERS = {py_literal(tuple(n for n, _ in ss.dependent))}",
        f"INPUT_LIMITS = {py_literal({n: ss.input_limits.get(n, (None, None)) for n in ss.inputs})}",
        f"KNOWN_LIMITS = {py_literal({n: ss.input_limits.get(n, (None, None)) for n in ss.known})}",
        f"STATE_LIMITS = {py_literal({n: ss.input_limits[n] for n in ss.states if ss.input_limits.get(n, (None, None)) != (None, None)})}",
        f"UNITS = {py_literal(dict(sorted(ss.units.items())))}",
        f"DESCRIPTIONS = {py_literal(dict(sorted(ss.descriptions.items())))}",
        f"EVENTS = {py_literal(tuple(str(e.condition) for e in ss.events))}",
        f"NOMINAL = {py_literal(tuple(float(v) for v in ss.nominal))}",
        f"ALGEBRAIC = {py_literal(tuple(v.name for v in algebraic_symbols(ss)))}",
        "",
        "NEWTON_START = {}   # the torn blocks' start values (Newton's first guess), by block",
    ]
    for k, b in enumerate(ss.blocks):
        if isinstance(b, NewtonBlock):
            start = tuple(ss.guesses.get(s.name, 0.0) for s in b.tears)
            out.append(f"NEWTON_START[{block_labels[k]!r}] = {start!r}")
    out.append("")
    out += _parameters_function(ss, pr)
    out += [
        "",
        "def initial_state(p=None):",
        '    """The start values of the states (they may depend on parameters)."""',
        "    P = parameters(p)",
    ]
    if ss.parameters or ss.dependent:      # the first line of _unpack unpacks the parameters
        out += _unpack(ss, pr)[:1]
    out.append(f"    return _rt.stack([{', '.join(pr.doprint(e) for e in ss.x0)}])")
    out += [
        "",
        f"INPUT_START = {py_literal(tuple(_float(e) if _float(e) is not None else 0.0 for e in ss.u0))}",
        f"KNOWN_START = {py_literal(tuple(_float(e) if _float(e) is not None else 0.0 for e in ss.w0))}",
        "",
    ]
    return out


def model_function(signature: str, doc: str, ss: StateSpace, pr: Printer, results, block_labels,
                   frozen: bool, scalar: bool = False) -> list[str]:
    """A function of (t, x, u, w, P) computing the blocks ``results`` need and returning them stacked.

    ``scalar``: the plain-Python flavour for one point at a time (x, u, w are sequences of floats).
    """
    conditions = {e.symbol: e.condition for e in ss.events}
    lines = [f"def {signature}:", f'    """{doc}"""']
    lines += _unpack(ss, pr, scalar=scalar)
    targets = set()
    for e in results:
        targets |= sp.sympify(e).free_symbols
    idx = needed_blocks(ss.blocks, targets, conditions)
    lines += BlockEmitter(pr, conditions, frozen=frozen).emit(ss.blocks, idx, "    ", block_labels)
    if not results:
        lines.append("    return None")
    elif scalar:
        lines.append(f"    return np.array([{', '.join(pr.doprint(e) for e in results)}])")
    else:
        lines.append(f"    return _rt.stack([{', '.join(pr.doprint(e) for e in results)}])")
    lines.append("")
    return lines


def _compiled_jacobian(ss: StateSpace, pr: Printer, entries) -> list[str]:
    conditions = {e.symbol: e.condition for e in ss.events}
    lines = ["def _jacobian_n(t, x, u, w, P, mode, frozen):",
             '    """d f / d x for one point, (n_states, n_states), analytic."""']
    lines += _unpack_compiled(ss, pr)
    used = set()
    for e in entries:
        used |= {s for s in e.free_symbols if s in conditions}
    if used:
        idx = needed_blocks(ss.blocks, set().union(*(conditions[c].free_symbols for c in used)), conditions)
        em = BlockEmitter(pr, conditions, frozen=True)
        body = em.emit(ss.blocks, idx, "    ", {})
        for c in sorted(used, key=lambda s: s.name):
            if c not in em.defined:
                body.append(f"    {c.name} = {pr.doprint(conditions[c])} if mode is None else mode[{int(c.name[2:])}]")
        lines += [ln.replace(" if mode is None else mode[", " if not frozen else mode[") for ln in body]
    cse, exprs = cse_lines(pr, entries, "    ")
    lines += cse
    n = len(ss.states)
    lines.append(f"    out = np.empty(({n}, {n}))")
    for i in range(n):
        for j in range(n):
            lines.append(f"    out[{i}, {j}] = {exprs[i * n + j]}")
    lines.append("    return out")
    lines.append("")
    return lines


def generate_forward(ss: StateSpace, source_hash: str, version: str, regenerate: str) -> str:
    """The text of the forward module for ``ss``."""
    names = _names_for(ss)
    pr = Printer(names)
    conditions = {e.symbol: e.condition for e in ss.events}
    block_labels = {k: f"block{k}" for k, b in enumerate(ss.blocks) if isinstance(b, NewtonBlock)}
    out: list[str] = header("forward", ss, source_hash, version, regenerate)
    out += preamble(ss, pr, "forward", f"Forward simulation of {comment_text(ss.name)}: "
                    "x' = f(x, u, w, t), y = h(x, u, w, t).", source_hash, version, block_labels)

    ders = [der_symbol(n) for n in ss.states]
    alg = algebraic_symbols(ss)
    out += model_function("_rhs(t, x, u, w, P, mode=None, guess=None)",
                          "x' = f(x, u, w, t); ``mode`` freezes the event conditions (a tuple of bools).",
                          ss, pr, ders, block_labels, frozen=True)
    out += model_function("_outputs(t, x, u, w, P, mode=None, guess=None)", "OUTPUTS then EXTRA_OUTPUTS.",
                          ss, pr, list(ss.output_exprs), block_labels, frozen=True)
    # the plain-Python flavours the forward solver calls one point at a time
    spr = ScalarPrinter(names)
    out += model_function("_rhs_s(t, x, u, w, P, mode=None, guess=None)", "_rhs for one point (sequences of floats).",
                          ss, spr, ders, block_labels, frozen=True, scalar=True)
    out += model_function("_outputs_s(t, x, u, w, P, mode=None, guess=None)", "OUTPUTS for one point.",
                          ss, spr, list(ss.output_exprs[:len(ss.outputs)]), block_labels, frozen=True, scalar=True)
    out += model_function("_crossings_s(t, x, u, w, P, guess=None)", "_crossings for one point.",
                          ss, spr, [e.crossing for e in ss.events], block_labels, frozen=False, scalar=True)
    # the numba-compilable flavour (mdlsim.stdlib.fastode compiles and integrates it when numba is there)
    if not ss.implicit:
        cpr = CompiledPrinter(names)
        out.append("NUMBA_READY = True")
        out += compiled_function("_rhs_n(t, x, u, w, P, mode, frozen)", "x' for one point (float64 arrays).",
                                 ss, cpr, ders, frozen=True)
        out += compiled_function("_outputs_n(t, x, u, w, P, mode, frozen)", "OUTPUTS for one point.",
                                 ss, cpr, list(ss.output_exprs[:len(ss.outputs)]), frozen=True)
        out += compiled_function("_crossings_n(t, x, u, w, P)", "Zero-crossing functions for one point.",
                                 ss, cpr, [e.crossing for e in ss.events], frozen=False)
        out += compiled_function("_modes_n(t, x, u, w, P)", "Event conditions for one point.",
                                 ss, cpr, [e.condition for e in ss.events], frozen=False, as_bool=True)
        sub: dict = {}
        for b in ss.blocks:
            sub[b.var] = b.expr.xreplace(sub)
        xs = [var_symbol(n) for n in ss.states]
        jac_entries = [sp.diff(sub[d], xj) for d in ders for xj in xs]
        out += _compiled_jacobian(ss, cpr, jac_entries)
    else:
        out.append("NUMBA_READY = False   # a block is solved by Newton: no compiled flavour")
        out.append("")
    out += model_function("_algebraic(t, x, u, w, P, mode=None, guess=None)",
                          "Every algebraic variable (ALGEBRAIC), for results and plots.",
                          ss, pr, alg, block_labels, frozen=True)
    # --------------------------------------------------------------- events
    out.append("def _crossings(t, x, u, w, P, guess=None):")
    out.append('    """Zero-crossing functions of the event conditions (EVENTS), one row each."""')
    if ss.events:
        out += _unpack(ss, pr)
        targets = set()
        for e in ss.events:
            targets |= e.crossing.free_symbols
        idx = needed_blocks(ss.blocks, targets, conditions)
        out += BlockEmitter(pr, conditions, frozen=False).emit(ss.blocks, idx, "    ", block_labels)
        out.append(f"    return _rt.stack([{', '.join(pr.doprint(e.crossing) for e in ss.events)}])")
    else:
        out.append("    return None")
    out.append("")
    out.append("def _modes(t, x, u, w, P, guess=None):")
    out.append('    """The values of the event conditions at a point (to freeze them until the next event)."""')
    if ss.events:
        out += _unpack(ss, pr)
        targets = set()
        for e in ss.events:
            targets |= e.condition.free_symbols
        idx = needed_blocks(ss.blocks, targets, conditions)
        out += BlockEmitter(pr, conditions, frozen=False).emit(ss.blocks, idx, "    ", block_labels)
        out.append(f"    return tuple(bool(c) for c in ({', '.join(pr.doprint(e.condition) for e in ss.events)},))")
    else:
        out.append("    return None")
    out.append("")
    # --------------------------------------------------------------- Jacobian
    out.append("def _jacobian(t, x, u, w, P, mode=None, guess=None):")
    out.append('    """d f / d x, shape (n_states, n_states, ...), analytic (common subexpressions shared)."""')
    out += _unpack(ss, pr)
    if not ss.implicit:
        # closed forms with the event conditions as frozen symbols
        sub: dict = {}
        for b in ss.blocks:
            sub[b.var] = b.expr.xreplace(sub)
        fs = [sub[d] for d in ders]
        xs = [var_symbol(n) for n in ss.states]
        jac = [sp.diff(fi, xj) for fi in fs for xj in xs]
        used_conds = set()
        for e in jac:
            used_conds |= {s for s in e.free_symbols if s in conditions}
        if used_conds:
            idx = needed_blocks(ss.blocks, set().union(*(conditions[c].free_symbols for c in used_conds)),
                                conditions)
            em = BlockEmitter(pr, conditions, frozen=True)
            out += em.emit(ss.blocks, idx, "    ", block_labels)
            for c in sorted(used_conds, key=lambda s: s.name):
                if c not in em.defined:
                    k = int(c.name[2:])
                    out.append(f"    {c.name} = {pr.doprint(conditions[c])} if mode is None else mode[{k}]")
        lines, exprs = cse_lines(pr, jac, "    ")
        out += lines
        n = len(ss.states)
        rows = ", ".join("[" + ", ".join(exprs[i * n:(i + 1) * n]) + "]" for i in range(n))
        out.append(f"    return _rt.stack2([{rows}])")
    else:
        out.append("    return _rt.numeric_jacobian(lambda x: _rhs(t, x, u, w, P, mode, guess), x)")
    out.append("")
    # --------------------------------------------------------------- public API
    out += [
        "def rhs(t, x, u, p=None, w=None):",
        "    \"\"\"x' = f(x, u, w, t); arrays (n, ...) broadcast; ``p`` overrides PARAMETERS.\"\"\"",
        "    x, u, w, P = _rt.prepare_call(_MODULE, x, u, w, p)",
        "    with np.errstate(all='ignore'):",
        "        return _rhs(t, x, u, w, P)",
        "",
        "def outputs(t, x, u, p=None, w=None):",
        '    """y = h(x, u, w, t): OUTPUTS then EXTRA_OUTPUTS."""',
        "    x, u, w, P = _rt.prepare_call(_MODULE, x, u, w, p)",
        "    with np.errstate(all='ignore'):",
        "        return _outputs(t, x, u, w, P)",
        "",
        "def jacobian(t, x, u, p=None, w=None):",
        '    """d rhs / d x, shape (n_states, n_states, ...)."""',
        "    x, u, w, P = _rt.prepare_call(_MODULE, x, u, w, p)",
        "    with np.errstate(all='ignore'):",
        "        return _jacobian(t, x, u, w, P)",
        "",
        "def algebraic(t, x, u, p=None, w=None):",
        '    """Every algebraic variable (ALGEBRAIC)."""',
        "    x, u, w, P = _rt.prepare_call(_MODULE, x, u, w, p)",
        "    with np.errstate(all='ignore'):",
        "        return _algebraic(t, x, u, w, P)",
        "",
        'def simulate(t, u, p=None, x0=None, w=None, method="LSODA", rtol=1e-6, atol=None, max_step=None):',
        '    """Integrate from ``t[0]`` over the grid ``t``; ``u`` is an array (n_inputs, len(t)),',
        "    a callable u(t, x, y) or a driver (mdlsim.stdlib.drivers). Returns a ``mdlsim.stdlib.result.Result``.\"\"\"",
        "    return _rt.simulate_forward(_MODULE, t, u, p=p, x0=x0, w=w, method=method, rtol=rtol, atol=atol,",
        "                                max_step=max_step)",
        "",
        "import sys as _sys",
        "_MODULE = _sys.modules[__name__]",
        "",
    ]
    return "\n".join(out)
