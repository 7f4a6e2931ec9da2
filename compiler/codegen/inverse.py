"""The inverse simulation module: ψ⁻¹ (``states``), u = β⁻¹(y⁽ʳ⁾ − α) (``inputs``, eq. 3.9), the
zero dynamics η′ = s(η, Y) (eq. 3.10) and its Jacobian, and ``simulate``.

Everything is evaluated on whole arrays: an algebraic inverse model (no zero dynamics) runs over
the whole time grid in one vectorised pass; the zero-dynamics solvers (``mdlsim.stdlib.runtime.zerodynamics``)
call these functions on whole trajectories too. The numba flavours are in ``inverse_compiled``.
"""
from __future__ import annotations

from dataclasses import dataclass

from mdlsim.dsl.diagnostics import Diagnostic, MdlError

from .. import numeric_calls
from ..algebra import NewtonBlock
from ..inversion import InverseSystem
from ..ir import InitialSystem, InverseInitial
from . import inverse_compiled
from .hybrid import hybrid_functions, inverse_rows
from .emit import BlockEmitter
from .forward import model_function
from .layout import constant, wrap_module
from .module import (Context, Local, Origin, Parameters, algebraic_symbols, aliases_function, context, function,
                     header, local, module_tail, names_for, parameters_of, preamble)
from .names import comment_text, py_literal
from .printing import Printer, cse_lines


@dataclass(frozen=True)
class _Locals:
    """The statements that can make a function's arguments locals (each function keeps those it uses)."""

    parameters: Parameters      # P
    known: list[Local]          # w, and the piecewise-constant variables made from it
    outputs: list[Local]        # Y: each output and its derivatives
    eta: list[Local]
    states: list[Local]         # x
    inputs: list[Local]         # u


def _locals(inv: InverseSystem, ctx: Context) -> _Locals:
    ss, pr = inv.statespace, ctx.printer
    known = [local(pr.names[n], f"w[{k}]") for k, n in enumerate(ss.known)]
    # piecewise-constant variables (functions of parameters and discrete known inputs, e.g. a gear ratio)
    emitter = BlockEmitter(pr, {}, frozen=False, where=ctx.origin.where)
    known += [Local((pr.doprint(b.var),), emitter.assignment(b, "    ")) for b in ss.known_blocks]
    outputs = []
    for i, group in enumerate(inv.y_symbols):
        idents = tuple(pr.doprint(s) for s in group)
        comma = "," if len(group) == 1 else ""
        outputs.append(Local(idents, f"    {', '.join(idents)}{comma} = Y[{i}][:{len(group)}]"))
    return _Locals(parameters=parameters_of(ss, pr), known=known, outputs=outputs,
                   eta=[local(pr.names[n], f"eta[{k}]") for k, n in enumerate(inv.eta)],
                   states=[local(pr.names[n], f"x[{k}]") for k, n in enumerate(ss.states)],
                   inputs=[local(pr.names[n], f"u[{k}]") for k, n in enumerate(ss.inputs)])


def _constants(inv: InverseSystem) -> list[str]:
    op = inv.operating_point
    d = len(inv.eta)
    values = [
        ("ETA", inv.eta),
        ("RELATIVE_DEGREE", inv.relative_degree),
        ("ETA_REASON", inv.eta_reason),
        ("PSI_INVERSE", "closed form" if inv.psi_closed else "numeric (Newton)"),
        ("OPERATING_POINT", {k: float(v) for k, v in op.values.items()}),
        ("OPERATING_POINT_SOURCE", op.source),
        ("ETA_OPERATING_POINT", tuple(float(op.values[n]) for n in inv.eta)),
    ]
    return [line for name, value in values for line in constant(name, value)] + [
        f"ZD_MATRIX = np.array({py_literal(inv.zd_matrix.tolist())}, dtype=float).reshape({d}, {d})",
        f"ZD_EIGENVALUES = np.array({py_literal([complex(e) for e in inv.zd_eigenvalues])}, dtype=complex)",
        *constant("ZD_CLASS", inv.zd_class),
        *constant("ZD_LINEAR", bool(inv.zd_linear)),
        *constant("SINGULAR_WHERE", inv.singular_where),
        *constant("SINGULAR_CONDITIONS", tuple(str(c) for c in inv.singular_conditions)),
        "",
    ]


#: the first statement of each whole-grid function: the shape of its points (``_rt.points_shape``),
#: which every entry of its result is broadcast to (a constant entry too: gravity in alpha)
_POINTS = {"states": "    _g = _rt.points_shape(Y + (eta,), P + w)",
           "inputs": "    _g = _rt.points_shape(Y + (x,), P + w)",
           "model": "    _g = _rt.points_shape((x, u), P + w)"}


def _psi_labels(inv: InverseSystem) -> dict[int, str]:
    return {k: f"psi{k}" for k, b in enumerate(inv.psi_blocks) if isinstance(b, NewtonBlock)}


def _guesses(inv: InverseSystem) -> list[str]:
    out = []
    values = inv.operating_point.values
    for k, label in _psi_labels(inv).items():
        guess = tuple(float(values.get(s.name, 0.0)) for s in inv.psi_blocks[k].tears)
        out.append(f"NEWTON_START[{label!r}] = {guess!r}")
    return out + [""]


def _states(inv: InverseSystem, pr: Printer, loc: _Locals) -> list[str]:
    """ψ⁻¹: one common-subexpression pass over the closed forms, or the blocks with Newton solves."""
    if inv.psi_closed:
        cse, exprs = cse_lines(pr, inverse_compiled.closed_psi_inverse(inv), "    ", prefix="_s")
        body = cse + [f"    {pr.doprint(b.var)} = {e}" for b, e in zip(inv.psi_blocks, exprs)]
    else:
        em = BlockEmitter(pr, {}, frozen=False)
        body = em.emit(inv.psi_blocks, range(len(inv.psi_blocks)), "    ", _psi_labels(inv))
    body.append(f"    return _rt.stack([{', '.join(pr.names[n] for n in inv.statespace.states)}], _g)")
    return function("_states(t, Y, eta, w, P, guess=None)",
                    "x = psi^-1(xi, eta): the states that produce the prescribed outputs.",
                    loc.known + loc.outputs + loc.eta, [_POINTS["states"]] + body, loc.parameters) + [""]


def _inputs_affine(inv: InverseSystem, pr: Printer) -> list[str]:
    q = len(inv.statespace.inputs)
    lines, exprs = cse_lines(pr, list(inv.alpha) + [e for row in inv.beta for e in row], "    ", prefix="_a")
    beta = exprs[q:]
    rows = ", ".join("[" + ", ".join(beta[i * q:(i + 1) * q]) + "]" for i in range(q))
    return lines + [f"    alpha = _rt.stack([{', '.join(exprs[:q])}], _g)",
                    f"    beta = _rt.stack2([{rows}], _g)",
                    f"    y_r = _rt.stack([{', '.join(pr.doprint(group[-1]) for group in inv.y_symbols)}], _g)",
                    "    return _rt.solve_decoupling(beta, y_r - alpha, t)"]


def _inputs_newton(inv: InverseSystem, pr: Printer) -> list[str]:
    """Non-affine (3.1.3): phi_r(x, u) = y^(r) solved for u by Newton, Jacobian beta(x, u)."""
    yr = [group[-1] for group in inv.y_symbols]
    res = ", ".join(f"{pr.doprint(e)} - {pr.doprint(y)}" for e, y in zip(inv.phi_r, yr))
    jac = ", ".join("(" + ", ".join(pr.doprint(e) for e in row) + ",)" for row in inv.beta)
    return [f"    def _phi({', '.join(pr.names[n] for n in inv.statespace.inputs)}):",
            f"        return ({res},), ({jac},)",
            "    u = _rt.newton(_phi, INPUT_START, guess, t, 'the input equation (3.9)')",
            "    return _rt.stack(u, _g)"]


def _inputs(inv: InverseSystem, pr: Printer, loc: _Locals) -> list[str]:
    body = _inputs_affine(inv, pr) if inv.affine else _inputs_newton(inv, pr)
    return function("_inputs(t, Y, x, w, P, guess=None)",
                    "u = beta^-1 (y^(r) - alpha), eq. (3.9): alpha and beta evaluated, beta solved numerically.",
                    loc.known + loc.outputs + loc.states, [_POINTS["inputs"]] + body, loc.parameters) + [""]


def _singular(inv: InverseSystem, pr: Printer, loc: _Locals) -> list[str]:
    """Which of SINGULAR_CONDITIONS (where beta is zero) hold at each point: rows of 0/1."""
    signature = "_singular(t, x, u, w, P)"
    doc = "1 where each of SINGULAR_CONDITIONS (an if-branch with beta = 0) holds, else 0."
    if not inv.singular_conditions:
        return function(signature, doc, [], ["    return None"]) + [""]
    conds = ", ".join(f"np.where({pr.doprint(c)}, 1.0, 0.0)" for c in inv.singular_conditions)
    body = [_POINTS["model"], f"    return _rt.stack([{conds}], _g)"]
    return function(signature, doc, loc.known + loc.states + loc.inputs, body, loc.parameters) + [""]


def _matrix_lines(pr: Printer, name: str, rows, indent: str = "    ") -> list[str]:
    flat = [e for row in rows for e in row]
    if not flat:
        return [f"{indent}{name} = None"]
    lines, exprs = cse_lines(pr, flat, indent, prefix=f"_{name}")
    ncol = len(rows[0])
    body = ", ".join("[" + ", ".join(exprs[i * ncol:(i + 1) * ncol]) + "]" for i in range(len(rows)))
    lines.append(f"{indent}{name} = _rt.stack2([{body}], _g)")
    return lines


def _zero_dynamics(inv: InverseSystem, pr: Printer, loc: _Locals) -> list[str]:
    signature = "_zero_dynamics(t, Y, x, u, w, P)"
    doc = "eta' = f_eta(x, u) at x = psi^-1(Y, eta) and u from (3.9): eq. (3.10)."
    if not inv.eta:
        return function(signature, doc, [], ["    return None"]) + [""]
    cse, exprs = cse_lines(pr, list(inv.f_eta), "    ", prefix="_z")
    body = [_POINTS["model"]] + cse + [f"    return _rt.stack([{', '.join(exprs)}], _g)"]
    return function(signature, doc, loc.known + loc.states + loc.inputs, body, loc.parameters) + [""]


def _zd_jacobian(inv: InverseSystem, pr: Printer, loc: _Locals) -> list[str]:
    signature = "_zd_jacobian(t, Y, x, u, w, P)"
    doc = "d s / d eta by implicit differentiation through psi^-1 and (3.9), shape (d, d, ...)."
    if not inv.eta:
        return function(signature, doc, [], ["    return None"]) + [""]
    body = [_POINTS["model"]]
    for name, rows in (("Jpsi", inv.jac_psi), ("Phi_x", inv.phi_x), ("Phi_u", inv.beta), ("F_x", inv.f_eta_x),
                       ("F_u", inv.f_eta_u)):
        body += _matrix_lines(pr, name, rows)
    body.append(f"    return _rt.zero_dynamics_jacobian(Jpsi, Phi_x, Phi_u, F_x, F_u, {sum(inv.relative_degree)})")
    return function(signature, doc, loc.known + loc.states + loc.inputs, body, loc.parameters) + [""]


def _on_points(lines: list[str]) -> list[str]:
    """A whole-grid function of (t, x, u, w, P) whose stacked result is broadcast to its points."""
    out = []
    for line in lines:
        if line.startswith("    return _rt.stack(["):
            out += [_POINTS["model"], line[:-1] + ", _g)"]
        else:
            out.append(line)
    return out


def _forward_model(ctx: Context) -> list[str]:
    """The forward model's outputs and algebraic variables, from the inverse run's x and u."""
    ss, pr = ctx.ss, ctx.printer
    return _on_points(
        model_function("_outputs(t, x, u, w, P, mode=None, guess=None)",
                       "OUTPUTS then EXTRA_OUTPUTS (the forward model's h).", ctx, pr, list(ss.output_exprs),
                       frozen=False)
        + model_function("_algebraic(t, x, u, w, P, mode=None, guess=None)",
                         "Every algebraic variable (ALGEBRAIC).",
                         ctx, pr, algebraic_symbols(ss), frozen=False))


def _call(name: str, doc: str, body: list[str]) -> list[str]:
    return [f"def {name}(Y, eta=None, p=None, w=None, t=None):", f'    """{doc}"""',
            "    Y, eta, w, P, t = _rt.prepare_inverse_call(_MODULE, Y, eta, w, p, t)",
            "    with np.errstate(all='ignore'):"] + [f"        {line}" for line in body] + [""]


def _public_api() -> list[str]:
    return (_call("states", "psi^-1: the states for Y (output -> array (r+1, ...)) and eta (array (len(ETA), ...)).",
                  ["return _states(t, Y, eta, w, P)"])
            + _call("inputs", "u_d = beta^-1 (y_d^(r) - alpha), eq. (3.9).",
                    ["return _inputs(t, Y, _states(t, Y, eta, w, P), w, P)"])
            + _call("zero_dynamics", "eta' = s(eta, Y), eq. (3.10) (None when there are no zero dynamics).",
                    ["x = _states(t, Y, eta, w, P)", "return _zero_dynamics(t, Y, x, _inputs(t, Y, x, w, P), w, P)"])
            + ["def simulate(t, Y, p=None, eta0=None, w=None, method=None, tol=1e-9, iterations=None, "
               "max_iterations=50, strict=False):",
               '    """Inverse simulation on the grid ``t`` for the prescribed outputs ``Y`` (dict name ->',
               "    array (r+1, len(t))).",
               "    Zero dynamics: causal (stable), Picard iteration (unstable, eq. 3.13-3.14) or exact (linear);",
               "    ``method``: 'bdf2' (default for stable), 'picard', a scipy solver name, 'compiled' (the numba",
               "    flavour for this call, see mdlsim.stdlib.runtime.inverse_compiled) or 'numpy' (never the numba",
               "    flavour). Where psi^-1 or (3.9) has no solution the run goes on (result.feasible, the",
               "    inputs held there) unless ``strict``, which makes such points an error.\"\"\"",
               "    return _rt.simulate_inverse(_MODULE, t, Y, p=p, eta0=eta0, w=w, method=method, tol=tol,",
               "                                iterations=iterations, max_iterations=max_iterations, strict=strict)",
               ""])


def _initial_eta(ctx: Context, start: InverseInitial | None) -> list[str]:
    """ETA_INITIAL and ``_initial_residuals``: the conditions that fix eta(t0), on the forward model's
    x and u (the runtime solves them for eta; without: the default start of the zero dynamics)."""
    if start is None or not start.residuals:
        return ["ETA_INITIAL = ()   # no initial condition fixes eta: the default start", ""]
    return ([f"ETA_INITIAL = {py_literal(start.kept)}", ""]
            + model_function("_initial_residuals(t, x, u, w, P, mode=None, guess=None)",
                             "The conditions that fix eta(t0) (ETA_INITIAL), zero at the start of a run.",
                             ctx, ctx.printer, list(start.residuals), frozen=False))


def _known_delays(inv: InverseSystem, ctx: Context) -> list[str]:
    """``DELAYED_KNOWN`` (the known inputs that are delays of known signals) and, with some,
    ``DELAY_OUTPUT_ROWS`` (the rows of each output ``V`` holds), ``_delay_times(P)`` and
    ``_delay_args_known(t, V, P)`` (their arguments from the outputs' rows ``V`` at the times
    ``t``), which the runtime evaluates along the prescribed trajectory before the run."""
    delays = inv.known_delays
    lines = constant("DELAYED_KNOWN", tuple(d.name for d in delays)) + [""]
    if not delays:
        return lines
    pr, rows = ctx.printer, tuple(r + 1 for r in inv.relative_degree)
    locs, offset = [], 0
    for i, n in enumerate(rows):
        locs += [local(f"_y{i}_{j}", f"V[{offset + j}]") for j in range(n)]
        offset += n
    for d in delays:
        high = [s.name for s in d.argument.free_symbols if s.name.startswith("_y")
                and int(s.name.rsplit("_", 1)[1]) >= rows[int(s.name[2:].split("_")[0])]]
        if high:
            raise MdlError(Diagnostic(f"{d.name} at {d.place} cannot be part of an inverse run: its argument needs "
                                      "a derivative of a prescribed output beyond its relative degree",
                                      file=inv.statespace.file))
    params = parameters_of(inv.statespace, pr)
    return (lines + constant("DELAY_OUTPUT_ROWS", rows)
            + function("_delay_times(P)", "The delay time of each of DELAYED_KNOWN.", [],
                       [f"    return ({', '.join(pr.doprint(d.delay_time) for d in delays)},)"], params)
            + function("_delay_args_known(t, V, P)", "The arguments of DELAYED_KNOWN at the times t (V: the "
                       "outputs' rows there).", locs,
                       [f"    return [{', '.join(pr.doprint(d.argument) for d in delays)}]"], params) + [""])


def generate_inverse(inv: InverseSystem, origin: Origin, initial: InitialSystem | None = None,
                     start: InverseInitial | None = None) -> str:
    """The text of the inverse module for ``inv`` (``initial``: the model's initial system;
    ``start``: the conditions that fix eta(t0) of a run, from ``initialization.for_inverse``)."""
    ss = inv.statespace
    names = names_for(ss)
    for group in inv.y_symbols:
        for s in group:
            names.add(s.name)
    # (every function of the inverse module returns the grid's shape, _on_points: one statement
    # per array element, not the forward module's runs)
    ctx = context(ss, names, Printer(names, fast_powers=True), origin, initial, vectorised=False)
    pr = ctx.printer
    doc = f"Inverse simulation of {comment_text(ss.name)} by stable inversion (Froberg 2005, chapter 3)."
    out = header("inverse", ss, origin) + preamble(ctx, "inverse", doc, origin) + _constants(inv) + _guesses(inv)
    out += _known_delays(inv, ctx)
    loc = _locals(inv, ctx)
    out += _states(inv, pr, loc) + _inputs(inv, pr, loc)
    out += inverse_compiled.algebraic_inverse(inv, ctx) + inverse_compiled.zero_dynamics_point(inv, ctx)
    out += inverse_compiled.outputs_grid(inv, ctx)
    out += _zero_dynamics(inv, pr, loc) + _zd_jacobian(inv, pr, loc) + _singular(inv, pr, loc)
    out += aliases_function(inv.statespace, pr) + _forward_model(ctx)
    out += hybrid_functions(ctx, inverse_rows(inv))
    out += _initial_eta(ctx, start) + _public_api()
    out += numeric_calls.definitions(names.numeric) + module_tail()
    return wrap_module("\n".join(out))
