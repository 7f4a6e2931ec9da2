"""Structural analysis: aliases, determinedness, index reduction, BLT sorting, block solving.

``analyse(model)`` takes a ``SymbolicModel`` and returns a ``StructuredModel``: the states, and a
sequence of blocks that computes every other unknown and the state derivatives from the states,
inputs, parameters and time. In order:

1. alias elimination (``a = b``, ``a = -b``, ``a = k*b`` and ``a = parameter expression``),
2. over/under-determined systems reported with the equations and variables responsible
   (Dulmage–Mendelsohn decomposition of the incidence graph),
3. Pantelides' algorithm when the system is high-index (constraints among differentiated
   variables), then dummy derivatives (Mattsson–Söderlind) chosen at the start values,
4. BLT sorting by strongly connected components and solving each block (``algebra``).
"""
from __future__ import annotations


import numpy as np
import sympy as sp

from mdlsim.dsl.diagnostics import Diagnostic, MdlError

from . import algebra
from .ir import Alias, Assignment, Block, NewtonBlock, Reduction, StructuredModel, SymbolicModel, SymEquation
from .symbolic import TIME, der_symbol, is_der, var_symbol


# ============================================================================ alias elimination

def _priority(name: str, model: SymbolicModel, differentiated: set[str]) -> tuple:
    """Higher is kept: declared by the top model, differentiated, an output, shallow, declared early.

    Top-level names come first so that a state keeps the name the modeller gave it at the top
    (``v = chassis.v;`` makes ``v`` the state, with ``der(chassis.v)`` rewritten to ``der(v)``)."""
    var = model.variables.get(name)
    order = list(model.variables).index(name) if name in model.variables else 0
    return (bool(var and var.top_level), name in differentiated, name in model.outputs,
            -name.count("."), -order)


def _linear_pair(r: sp.Expr, unknowns: set[sp.Symbol], params: set[sp.Symbol]):
    """(a, ca, b, cb) if r = ca*a + cb*b with parameter coefficients, or (a, ca, None, c0) if r = ca*a + c0."""
    syms = r.free_symbols
    uk = [s for s in syms if s in unknowns]
    if not uk or len(uk) > 2 or any(s not in unknowns and s not in params for s in syms):
        return None
    if r.atoms(sp.Piecewise):
        return None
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


def _ratio(expr: sp.Expr, sym: sp.Symbol) -> sp.Expr:
    """``expr / sym`` for an alias ``expr = c * sym``: sympy's own cancellation takes ``sym`` out
    of the product; simplify (costly: its first call imports sympy.physics) only where it did not."""
    ratio = expr / sym
    return sp.simplify(ratio) if ratio.has(sym) else ratio


def eliminate_aliases(model: SymbolicModel, residuals: list[sp.Expr], eq_ok: list[bool]):
    """Alias elimination in place: returns the aliases and the substitution applied."""
    differentiated = {s.name[4:-1] for r in residuals for s in r.free_symbols if is_der(s)}
    unknowns = {var_symbol(n) for n in model.unknowns}
    # top-level inputs can be alias targets (a component input bound to one, ``gearbox.gear = gear``),
    # never dropped
    inputs = {var_symbol(n) for n in model.inputs}
    params = {var_symbol(n) for n in model.parameters} | {var_symbol(n) for n, _ in model.dependent}
    aliases: list[Alias] = []
    substitution: dict[sp.Symbol, sp.Expr] = {}
    changed = True
    while changed:
        changed = False
        for k, r in enumerate(residuals):
            if not eq_ok[k]:
                continue
            pair = _linear_pair(r, unknowns | inputs, params)
            if pair is None:
                continue
            a, ca, b, cb = pair
            if b is None:
                # a = -c0/ca: only for variables that are not differentiated
                if a in inputs or a.name in differentiated or ca.free_symbols or ca == 0:
                    continue
                value = -cb / ca
                keep, drop, expr = None, a, value
            else:
                if a in inputs and b in inputs:
                    continue
                both_der = a.name in differentiated and b.name in differentiated
                ratio_ab = -cb / ca          # a = ratio_ab * b
                if both_der and not (ratio_ab == 1 or ratio_ab == -1):
                    continue                 # leave constraints between states to index reduction
                # parameter coefficients are taken to be nonzero (a gear ratio, a radius)
                pa, pb = _priority(a.name, model, differentiated), _priority(b.name, model, differentiated)
                if a in inputs:
                    pa, pb = (1,), (0,)
                elif b in inputs:
                    pa, pb = (0,), (1,)
                if (pa >= pb and cb != 0) or ca == 0:
                    keep, drop, expr = a, b, (-ca / cb) * a
                else:
                    keep, drop, expr = b, a, ratio_ab * b
                if drop in inputs:
                    continue
            sub = {drop: expr}
            if drop.name in differentiated:
                if keep is None or keep in inputs:
                    continue
                sub[der_symbol(drop.name)] = (expr / keep) * der_symbol(keep.name)
                differentiated.add(keep.name)    # der(keep) now appears in the equations
            for j in range(len(residuals)):
                if eq_ok[j] and j != k:
                    residuals[j] = residuals[j].xreplace(sub)
            for s, e in list(substitution.items()):
                substitution[s] = e.xreplace(sub)
            substitution.update(sub)
            eq_ok[k] = False
            unknowns.discard(drop)
            coef = _ratio(expr, keep) if keep is not None else expr
            aliases.append(Alias(name=drop.name, coefficient=coef, target=keep.name if keep is not None else None))
            changed = True
    # express every alias in terms of surviving variables
    final = []
    for al in aliases:
        expr = substitution[var_symbol(al.name)]
        syms = [s for s in expr.free_symbols if s in unknowns or s in inputs]
        if len(syms) == 1:
            final.append(Alias(name=al.name, coefficient=_ratio(expr, syms[0]), target=syms[0].name))
        elif not syms:
            final.append(Alias(name=al.name, coefficient=expr, target=None))
        else:
            final.append(al)
    return final, substitution


# ============================================================================ index reduction

def _order_of(sym: sp.Symbol) -> tuple[str, int]:
    name, k = sym.name, 0
    while name.startswith("der(") and name.endswith(")"):
        name, k = name[4:-1], k + 1
    return name, k


def _symbol_of(base: str, order: int) -> sp.Symbol:
    s = var_symbol(base)
    for _ in range(order):
        s = der_symbol(s.name)
    return s


class _Pantelides:
    """Pantelides' algorithm (1988) on the structure, with symbolic differentiation of equations."""

    def __init__(self, residuals: list[sp.Expr], variables: list[sp.Symbol], time_varying: set[str],
                 discrete: set[str], inputs: set[str]):
        self.eqs = list(residuals)
        self.eq_parent: list[int] = [-1] * len(residuals)      # the equation this one is the derivative of
        self.eq_deriv: list[int] = [-1] * len(residuals)       # its derivative, if created
        self.vars = list(variables)
        self.var_index = {v: j for j, v in enumerate(self.vars)}
        self.var_deriv = [-1] * len(self.vars)
        for j, v in enumerate(self.vars):
            base, k = _order_of(v)
            higher = _symbol_of(base, k + 1)
            if higher in self.var_index:
                self.var_deriv[j] = self.var_index[higher]
        self.time_varying = time_varying
        self.discrete = discrete
        self.inputs = inputs
        self.input_derivatives: set[str] = set()

    def _incidence(self, i: int) -> list[int]:
        return [self.var_index[s] for s in self.eqs[i].free_symbols if s in self.var_index]

    def differentiate(self, expr: sp.Expr) -> sp.Expr:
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

    def run(self, max_rounds: int = 50) -> list[int]:
        assign = [-1] * len(self.vars)         # variable -> equation
        n_original = len(self.eqs)
        for k in range(n_original):
            i = k
            rounds = 0
            while True:
                rounds += 1
                if rounds > max_rounds:
                    raise RuntimeError("index reduction does not terminate")
                self.colored_eq: set[int] = set()
                self.colored_var: set[int] = set()
                if self._augment(i, assign):
                    break
                for j in sorted(self.colored_var):
                    if self.var_deriv[j] < 0:
                        base, order = _order_of(self.vars[j])
                        new = _symbol_of(base, order + 1)
                        self.var_index[new] = len(self.vars)
                        self.vars.append(new)
                        self.var_deriv.append(-1)
                        assign.append(-1)
                        self.var_deriv[j] = len(self.vars) - 1
                for l in sorted(self.colored_eq):
                    if self.eq_deriv[l] < 0:
                        self.eqs.append(self.differentiate(self.eqs[l]))
                        self.eq_parent.append(l)
                        self.eq_deriv.append(-1)
                        self.eq_deriv[l] = len(self.eqs) - 1
                for j in sorted(self.colored_var):
                    assign[self.var_deriv[j]] = self.eq_deriv[assign[j]]
                i = self.eq_deriv[i]
        return assign

    def _augment(self, i: int, assign: list[int]) -> bool:
        self.colored_eq.add(i)
        inc = [j for j in self._incidence(i) if self.var_deriv[j] < 0]
        for j in inc:
            if assign[j] < 0:
                assign[j] = i
                return True
        for j in inc:
            if j not in self.colored_var:
                self.colored_var.add(j)
                if self._augment(assign[j], assign):
                    assign[j] = i
                    return True
        return False


# ============================================================================ the pass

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


def analyse(model: SymbolicModel) -> StructuredModel:
    """Structural analysis of a symbolic model (see the module docstring)."""
    residuals = [e.residual for e in model.equations]
    equations = list(model.equations)
    eq_ok = [True] * len(residuals)
    aliases, alias_sub = eliminate_aliases(model, residuals, eq_ok)
    keep = [k for k in range(len(residuals)) if eq_ok[k]]
    residuals = [residuals[k] for k in keep]
    equations = [equations[k] for k in keep]
    eliminated = {a.name for a in aliases}
    unknown_names = [n for n in model.unknowns if n not in eliminated]

    for name in unknown_names:
        if name in model.discrete:
            var = model.variables[name]
            raise MdlError(Diagnostic(f"discrete variable '{name}' ({var.type}) must be a parameter, a top-level "
                                      "input, or equal to one: discrete equations are not supported", var.span))
    # inputs and outputs that no equation touches
    used = set().union(*(r.free_symbols for r in residuals)) if residuals else set()
    used |= {var_symbol(s.name[4:-1]) for s in used if is_der(s)}      # der(u) uses u (reported below)
    alias_targets = {a.target for a in aliases if a.target}
    for name in model.inputs:
        if var_symbol(name) not in used and name not in alias_targets:
            var = model.variables[name]
            raise MdlError(Diagnostic(f"input '{name}' is not used by any equation: the model cannot be "
                                      "driven by it", var.span))
    for name in model.outputs:
        if name in eliminated:
            continue
        if var_symbol(name) not in used:
            var = model.variables[name]
            raise MdlError(Diagnostic(f"output '{name}' is not computed by any equation", var.span))

    declared = {n: k for k, n in enumerate(model.variables)}
    differentiated = sorted({s.name[4:-1] for r in residuals for s in r.free_symbols if is_der(s)},
                            key=lambda n: (declared.get(n, len(declared)), n))
    for name in differentiated:
        if name not in unknown_names:
            var = model.variables.get(name)
            what = "an input" if name in model.inputs else "a parameter" if var and var.is_parameter else "not a variable"
            raise MdlError(Diagnostic(f"der({name}) is used but '{name}' is {what}; only continuous "
                                      "variables can be differentiated", var.span if var else None,
                                      file=model.file))
    states0 = set(differentiated)
    # unknowns of the index-1 view: algebraic variables and the derivatives of the states
    unknowns = [var_symbol(n) for n in unknown_names if n not in states0] + [der_symbol(n) for n in differentiated]
    graph = algebra.incidence(residuals, unknowns)
    n_eq, n_var = len(residuals), len(unknowns)
    dm = algebra.dulmage_mendelsohn(graph)
    # the structural test that index reduction can fix: merge each state with its derivative
    merged = [var_symbol(n) for n in unknown_names]
    merged_res = [r.xreplace({der_symbol(n): var_symbol(n) for n in differentiated}) for r in residuals]
    dm_merged = algebra.dulmage_mendelsohn(algebra.incidence(merged_res, merged))
    if n_eq != n_var or not dm_merged.perfect:
        # counts as the modeller wrote them (alias elimination removes as many equations as variables)
        raise _structural_error(model, equations, unknowns, dm, dm_merged, merged, n_eq, n_var,
                                n_eq + len(aliases), n_var + len(aliases))

    reduction = Reduction()
    if not dm.perfect:
        residuals, equations, unknowns, states0, reduction = _reduce_index(
            model, residuals, equations, unknown_names, differentiated)

    states = [n for n in differentiated if n in states0]
    # BLT and block solving
    try:
        order = algebra.blt(residuals, unknowns)
    except ValueError:
        raise _fail(model, "the system is structurally singular after index reduction") from None
    blocks: list[Block] = []
    rng = np.random.default_rng(12345)
    for rows, cols in order:
        res = [residuals[i] for i in rows]
        unk = [unknowns[j] for j in cols]
        _check_block_regular(model, res, unk, [equations[i] for i in rows], rng)
        try:
            blocks.extend(algebra.solve_block(res, unk, rows))
        except ValueError:
            raise _fail(model, "an algebraic block is structurally singular",
                        [_describe_eq(equations[i]) for i in rows]) from None
    blocks = _propagate_constants(blocks)
    algebraics = tuple(b.var.name for b in _flat_assignments(blocks) if not is_der(b.var))
    return StructuredModel(
        name=model.name, file=model.file, states=tuple(states), algebraics=algebraics, inputs=model.inputs,
        outputs=model.outputs, discrete=model.discrete, parameters=model.parameters,
        parameter_values=model.parameter_values, dependent=model.dependent, blocks=tuple(blocks),
        equations=tuple(equations), aliases=tuple(aliases), reduction=reduction,
        starts=_merged_starts(model, aliases), variables=model.variables, inverse=model.inverse,
        description=model.description, n_equations=len(model.equations))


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
    exact = {var_symbol(n): v for n, v in model.parameter_values.items()}
    for n, expr in model.dependent:
        try:
            exact[var_symbol(n)] = float(expr.xreplace(exact))
        except (TypeError, ValueError):
            return
    for sym in symbols:
        if sym in exact or sym == TIME:
            continue
        base, order = _order_of(sym)
        start = model.starts.get(base) if order == 0 else None
        if start is None:
            return
        try:
            exact[sym] = float(start.xreplace(exact))
        except (TypeError, ValueError):
            return
    exact[TIME] = 0.0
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


def _structural_error(model, equations, unknowns, dm, dm_merged, merged, n_eq, n_var,
                      shown_eq=None, shown_var=None) -> MdlError:
    shown_eq = n_eq if shown_eq is None else shown_eq
    shown_var = n_var if shown_var is None else shown_var
    notes = []
    if n_eq > n_var or dm_merged.over_rows and n_eq >= n_var:
        over = dm_merged.unmatched_rows or dm.unmatched_rows
        head = f"the system is over-determined: {shown_eq} equations for {shown_var} unknowns" if n_eq > n_var else \
            "the system is structurally singular: some equations over-determine their variables"
        notes.append("equations not matched to any unknown: "
                     + "; ".join(_describe_eq(equations[i]) for i in over[:8]))
        rows = [i for i in dm_merged.over_rows if i not in over][:8]
        if rows:
            notes.append("they compete for the variables of: " + "; ".join(_describe_eq(equations[i]) for i in rows))
        if dm_merged.unmatched_cols:     # an over- and an under-determined part at once: name both
            cols = dm_merged.under_cols or dm_merged.unmatched_cols
            notes.append("variables the equations do not determine: " + ", ".join(merged[j].name for j in cols[:12]))
        return MdlError(Diagnostic(head, None, file=model.file, notes=tuple(notes)))
    under = dm_merged.unmatched_cols or dm.unmatched_cols
    names = [merged[j].name if j < len(merged) else unknowns[j].name for j in under]
    head = f"the system is under-determined: {shown_eq} equations for {shown_var} unknowns" if n_eq < n_var else \
        "the system is structurally singular: some variables are not determined"
    notes.append("variables not determined by any equation: " + ", ".join(names[:12]))
    return MdlError(Diagnostic(head, None, file=model.file, notes=tuple(notes)))


def _reduce_index(model, residuals, equations, unknown_names, differentiated):
    """Pantelides + dummy derivatives; returns the index-1 system."""
    time_varying = set(unknown_names) | set(model.inputs)
    variables = [var_symbol(n) for n in unknown_names] + [der_symbol(n) for n in differentiated]
    pant = _Pantelides(residuals, variables, time_varying, set(model.discrete), set(model.inputs))
    try:
        pant.run()
    except RuntimeError:
        raise _fail(model, "index reduction failed: the system stays singular however often its "
                           "constraints are differentiated") from None
    if pant.input_derivatives:
        names = ", ".join(sorted(pant.input_derivatives))
        raise _fail(model, f"index reduction needs the time derivative of the input(s) {names}: "
                           "a constraint between states depends on them; make the input smooth by "
                           "adding a state (e.g. a first-order actuator) or use a discrete input")
    new_eqs = list(equations)
    for k in range(len(equations), len(pant.eqs)):
        parent = pant.eq_parent[k]
        base_eq = new_eqs[parent]
        new_eqs.append(SymEquation(residual=pant.eqs[k], span=base_eq.span,
                                   text=f"d/dt({base_eq.text})" if base_eq.text else "", origin="differentiated"))
    # highest-order version of each differentiated equation family
    depth = {}
    for k in range(len(pant.eqs)):
        d, p = 0, k
        while pant.eq_parent[p] >= 0:
            p = pant.eq_parent[p]
            d += 1
        depth[k] = d
    index = 1 + max(depth.values(), default=0)
    # dummy derivatives (Mattsson–Söderlind): per differentiation level, choose the derivatives
    # that the differentiated constraints determine, keeping preferred variables as states
    rng = np.random.default_rng(2024)
    differentiated_set = set(differentiated)
    highest = [k for k in range(len(pant.eqs)) if pant.eq_deriv[k] < 0 and depth[k] > 0]
    dummies: set[sp.Symbol] = set()
    level_eqs = highest
    candidates_filter = None
    while level_eqs:
        cand = set()
        for k in level_eqs:
            for s in pant.eqs[k].free_symbols:
                base, order = _order_of(s)
                if order >= 1 and base in time_varying and base not in model.inputs:
                    if candidates_filter is not None:
                        if s in candidates_filter:      # one order below the last level's dummies
                            cand.add(s)
                    elif pant.var_deriv[pant.var_index[s]] < 0 if s in pant.var_index else True:
                        cand.add(s)
        # a derivative of order 2 or more cannot be a state's derivative in a first-order model: dummies first
        ranked = sorted(cand, key=lambda s: (-_order_of(s)[1], _priority(_order_of(s)[0], model, differentiated_set),
                                             s.name))
        jac_syms = set()
        rows = [pant.eqs[k] for k in level_eqs]
        jac = sp.Matrix([[sp.diff(r, s) for s in ranked] for r in rows])
        for e in jac:
            jac_syms |= e.free_symbols
        values = _numeric_point(model, jac_syms, rng)
        numeric = np.array(jac.xreplace(values).evalf(), dtype=float)
        chosen: list[int] = []
        for j in range(len(ranked)):
            trial = chosen + [j]
            if np.linalg.matrix_rank(numeric[:, trial]) == len(trial):
                chosen = trial
            if len(chosen) == len(rows):
                break
        if len(chosen) < len(rows):
            raise _fail(model, "index reduction failed: no dummy derivatives make the differentiated "
                               "constraints regular at the start values",
                        ["constraints: " + "; ".join(str(r) for r in rows)])
        level = {ranked[j] for j in chosen}
        dummies |= level
        # next level: the same equations one differentiation lower, for the lower derivatives
        level_eqs = [pant.eq_parent[k] for k in level_eqs if depth[k] > 1]
        candidates_filter = {_symbol_of(_order_of(s)[0], _order_of(s)[1] - 1) for s in level}
    demoted = {_order_of(s)[0] for s in dummies if _order_of(s)[1] == 1} & differentiated_set
    states = [n for n in differentiated if n not in demoted]
    # unknowns of the index-1 system
    all_syms = set()
    for r in pant.eqs:
        all_syms |= r.free_symbols
    unknowns = []
    for s in sorted(all_syms, key=lambda x: x.name):
        base, order = _order_of(s)
        if base not in time_varying or base in model.inputs:
            continue
        if order == 0 and base in states:
            continue
        if order >= 2 and s not in dummies:
            raise _fail(model, f"'{base}' would need a second derivative as a state; write the model "
                               "in first-order form")
        unknowns.append(s)
    order_map = {n: k for k, n in enumerate(unknown_names)}
    unknowns.sort(key=lambda s: (_order_of(s)[1], order_map.get(_order_of(s)[0], 0), s.name))
    if len(unknowns) != len(pant.eqs):
        raise _fail(model, f"index reduction produced {len(pant.eqs)} equations for {len(unknowns)} unknowns")
    differentiated_text = tuple(new_eqs[pant.eq_parent[k]].describe() for k in range(len(equations), len(pant.eqs)))
    reduction = Reduction(differentiated=differentiated_text, dummy_derivatives=tuple(sorted(demoted)), index=index)
    return list(pant.eqs), new_eqs, unknowns, set(states), reduction
