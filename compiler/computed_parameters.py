"""Parameters that the initialization computes (Modelica 8.6): a ``parameter Real k(fixed =
false)`` without a binding is an unknown of the initial system, fixed by an initial equation, and
constant afterwards. The pass makes such a parameter a variable held constant, ``der(k) = 0``,
whose start value is only a guess: the initial system then solves for it as for any state whose
start is not fixed, and the run keeps it at that value.

A flat-model pass: FlatModel -> FlatModel.
"""
from __future__ import annotations

from dataclasses import replace

from mdlsim.dsl import ast
from mdlsim.dsl.diagnostics import Diagnostic, MdlError

from .ir import FlatEquation, FlatModel, FlatVariable

#: the origin of the equation der(k) = 0 that holds a computed parameter
ORIGIN = "computed parameter"


def _computed(v: FlatVariable) -> bool:
    """Whether ``v`` is a parameter with ``fixed = false`` (refusing the forms this does not take)."""
    fixed = v.attr("fixed")
    if v.variability != "parameter" or not isinstance(fixed, ast.Bool) or fixed.value:
        return False
    if v.type != "Real":
        raise MdlError(Diagnostic(f"parameter '{v.name}' has fixed = false: only a Real parameter can be computed "
                                  "by the initial equations", fixed.span))
    if v.binding is not None:
        raise MdlError(Diagnostic(f"parameter '{v.name}' has fixed = false and a value: a parameter the initial "
                                  "equations compute has no value (its start value is a guess)", fixed.span))
    return True


def _held(v: FlatVariable) -> FlatEquation:
    """``der(k) = 0`` at the declaration of ``k``."""
    ref = ast.ComponentRef((ast.RefPart(v.name, (), v.span),), v.span)
    der = ast.Call(ast.ComponentRef((ast.RefPart("der", (), v.span),), v.span), (ref,), (), v.span)
    return FlatEquation(lhs=der, rhs=ast.Number(0.0, "0", v.span, is_integer=True), span=v.span, origin=ORIGIN,
                        text=f"der({v.name}) = 0 (parameter {v.name}, fixed = false: computed by the initial "
                             "equations)")


def computed_parameters(flat: FlatModel) -> FlatModel:
    """``flat`` with each parameter of ``fixed = false`` a variable held constant (``der(k) = 0``)."""
    computed = [v for v in flat.variables if _computed(v)]
    if not computed:
        return flat
    names = {v.name for v in computed}
    variables = tuple(replace(v, variability="continuous") if v.name in names else v for v in flat.variables)
    return replace(flat, variables=variables, equations=flat.equations + tuple(_held(v) for v in computed))
