"""The discrete part of a model in an inverse compile (for ``pipeline``'s inverse mode).

An inverse run knows, before it runs, the time, the prescribed outputs and their derivatives
(Y) and the known inputs. A when-clause whose conditions and assigned values depend on those
alone (and on discrete variables of such clauses, their ``pre`` values, ``sample`` and
``initial()``) is evaluated along the prescribed trajectory first: the variables it assigns are
then known, piecewise-constant inputs of the inverse problem (as a gear is). Any other hybrid
construct is refused with a message naming the clause and its place: a condition on a state
or an input the inverse solves for, a ``reinit`` (the inverse has no states of its own to set),
``assert`` and ``terminate``.

In the rewritten conditions the prescribed output ``y_i`` is the symbol ``_y<i>_0`` and its
k-th derivative ``_y<i>_<k>``.
"""
from __future__ import annotations

import dataclasses

import sympy as sp

from mdlsim.dsl.diagnostics import Diagnostic, MdlError

from .ir import Hybrid, StateSpace, WhenBranch
from .symbolic import TIME, der_symbol, pre_symbol, var_symbol


def output_symbols(ss: StateSpace) -> dict:
    """The model's variables (and their derivatives) that a prescribed output gives: v -> y/c
    for an output y = c v, der(v) -> y'/c."""
    out: dict = {}
    for i, expr in enumerate(ss.output_exprs[:len(ss.outputs)]):
        coefficient, symbol = expr.as_coeff_Mul() if isinstance(expr, sp.Mul) else (sp.Integer(1), expr)
        if isinstance(symbol, sp.Symbol) and coefficient.is_number and coefficient != 0:
            out[symbol] = sp.Symbol(f"_y{i}_0") / coefficient
            out[der_symbol(symbol.name)] = sp.Symbol(f"_y{i}_1") / coefficient
    return out


def _refuse(branch: WhenBranch, why: str, span=None) -> MdlError:
    what = "the clocked partition" if branch.text.endswith("(clocked)") else "the when-clause"
    return MdlError(Diagnostic(f"{what} at {branch.text.split(' ')[0]} cannot be part of an inverse "
                               f"run: {why}", span or branch.span))


def _known_symbols(ss: StateSpace, held: tuple[str, ...]) -> set:
    flags = {sp.Symbol("_initial"), sp.Symbol("_terminal")} | {sp.Symbol(f"_sample{k}")
                                                              for k in range(len(ss.hybrid.samples))}
    return ({TIME} | {var_symbol(n) for n in ss.parameters} | {var_symbol(n) for n, _ in ss.dependent}
            | {var_symbol(n) for n in ss.known} | {var_symbol(n) for n in held}
            | {pre_symbol(n) for n in held} | flags)


def _rewritten(expr: sp.Basic, sub: dict, known: set, branch: WhenBranch, span) -> sp.Basic:
    out = sp.sympify(expr).xreplace(sub)
    unknown = sorted(s.name for s in out.free_symbols if s not in known and not s.name.startswith("_y"))
    if unknown:
        raise _refuse(branch, f"it depends on '{unknown[0]}', which the inverse run does not know before it runs "
                              "(only time, the prescribed outputs and their derivatives, the known inputs and "
                              "the variables such when-clauses assign)", span)
    return out


def _checked(ss: StateSpace, sub: dict, known: set) -> Hybrid:
    clauses = []
    for clause in ss.hybrid.clauses:
        branches = []
        for b in clause.branches:
            odd = next((a for a in b.actions if a.kind != "assign"), None)
            if odd is not None:
                what = {"reinit": "reinit() sets a state, and an inverse run has no states of its own to set",
                        "assert": "assert() is not checked in inverse runs yet",
                        "terminate": "terminate() is not supported in inverse runs"}[odd.kind]
                raise _refuse(b, what, odd.span)
            actions = tuple(dataclasses.replace(a, value=_rewritten(a.value, sub, known, b, a.span)) for a in b.actions)
            branches.append(dataclasses.replace(b, condition=_rewritten(b.condition, sub, known, b, b.span),
                                                actions=actions))
        clauses.append(dataclasses.replace(clause, branches=tuple(branches)))
    return dataclasses.replace(ss.hybrid, clauses=tuple(clauses))


def known_discrete(ss: StateSpace) -> StateSpace:
    """``ss`` for an inverse compile: its when-assigned variables moved from the states to the
    known (piecewise-constant) inputs, its when-clauses in terms of Y (see the module docstring)."""
    if ss.hybrid is None:
        return ss
    held = ss.hybrid.discrete_states
    hybrid = _checked(ss, output_symbols(ss), _known_symbols(ss, held))
    keep = [k for k, n in enumerate(ss.states) if n not in held]
    ders = {der_symbol(n) for n in held}
    interface = dataclasses.replace(ss.interface, states=tuple(ss.states[k] for k in keep),
                                    known=ss.known + held, discrete=frozenset(ss.discrete | set(held)))
    blocks = tuple(b for b in ss.blocks if getattr(b, "var", None) not in ders)
    f = None if ss.f is None else tuple(ss.f[k] for k in keep)
    solution = dataclasses.replace(ss.solution, blocks=blocks, f=f)
    starts = dataclasses.replace(ss.starts, states=tuple(ss.x0[k] for k in keep),
                                 known=ss.w0 + tuple(ss.x0[ss.states.index(n)] for n in held))
    nominal = tuple(ss.nominal[k] for k in keep) if ss.nominal else ss.nominal
    attributes = dataclasses.replace(ss.attributes, nominal=nominal)
    return dataclasses.replace(ss, interface=interface, solution=solution, starts=starts, attributes=attributes,
                               hybrid=hybrid)
