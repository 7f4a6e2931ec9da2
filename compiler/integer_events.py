"""``floor``, ``ceil``, ``integer``, ``div``, ``mod`` and ``rem`` of a variable that changes
continuously (Modelica 3.7.1), for ``flatten``: their value is held between events, and an event
comes where it jumps.

Each such call (among the equations and in when-conditions, not under ``noEvent()``, not in a
value a when-clause sets, which is taken at its event) becomes a discrete variable ``n`` that a
when-clause of its own sets: at ``initial()`` and wherever the argument leaves the interval on
which ``n`` is the value (``floor(a)``: ``a >= pre(n) + 1`` or ``a < pre(n)``; ``ceil``:
``a > pre(n)`` or ``a <= pre(n) - 1``; the truncation of ``div``, ``rem``: its own intervals),
located by the solver as any event of a when-condition; where ``a`` is linear in time with
parameter coefficients, ``s*time + o``, also at the time events ``sample(-o/s, 1/abs(s))`` of its
crossings, scheduled exactly. ``mod(a, b)`` is ``a - floor(a/b)*b``,
``rem(a, b)`` is ``a - div(a, b)*b`` with the floor and div held. The held variable is named after
its function and a number (``integer#1``), its description the call as written.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

from mdlsim.dsl import ast

from .ir import FlatAction, FlatModel, FlatVariable, FlatWhen

#: the integer functions and their numbers of arguments
INTEGER_CALLS = {"floor": 1, "ceil": 1, "integer": 1, "div": 2, "mod": 2, "rem": 2}
_ONE = ast.Number(value=1.0, text="1", is_integer=True)
_ZERO = ast.Number(value=0.0, text="0", is_integer=True)


def _call(name: str, *args, span=ast.NOWHERE) -> ast.Call:
    return ast.Call(ast.ComponentRef(name, span), tuple(args), span=span)


def _op(op: str, a, b, span=ast.NOWHERE) -> ast.BinaryOp:
    return ast.BinaryOp(op=op, left=a, right=b, span=span)


def _linear_in_time(e, parameters: set[str]):
    """``e`` as slope * time + offset (expressions of parameters and numbers), or None."""
    if isinstance(e, ast.ComponentRef):
        if e.dotted == "time":
            return _ONE, _ZERO
        return (_ZERO, e) if e.dotted in parameters and not e.has_subscripts else None
    if isinstance(e, ast.Number):
        return _ZERO, e
    if isinstance(e, ast.UnaryOp) and e.op in ("-", "+"):
        inner = _linear_in_time(e.operand, parameters)
        if inner is None or e.op == "+":
            return inner
        return tuple(ast.UnaryOp(op="-", operand=v, span=e.span) for v in inner)
    if not isinstance(e, ast.BinaryOp) or e.op not in ("+", "-", "*", "/"):
        return None
    left, right = _linear_in_time(e.left, parameters), _linear_in_time(e.right, parameters)
    if left is None or right is None:
        return None
    if e.op in ("+", "-"):
        return _op(e.op, left[0], right[0], e.span), _op(e.op, left[1], right[1], e.span)
    if e.op == "*" and (left[0] is _ZERO or right[0] is _ZERO):
        factor, linear = (left[1], right) if left[0] is _ZERO else (right[1], left)
        return _op("*", factor, linear[0], e.span), _op("*", factor, linear[1], e.span)
    if e.op == "/" and right[0] is _ZERO:
        return _op("/", left[0], right[1], e.span), _op("/", left[1], right[1], e.span)
    return None


@dataclass
class _Held:
    """The held variables made so far: (kind, argument) -> the variable's reference."""

    model: FlatModel
    text: callable
    continuous: set[str]
    refs: dict = field(default_factory=dict)
    variables: list = field(default_factory=list)
    whens: list = field(default_factory=list)
    parameters: set[str] = field(default_factory=set)

    def held(self, kind: str, arg: ast.Expr, call: ast.Call) -> ast.ComponentRef:
        key = (kind, arg)
        if key not in self.refs:
            name = f"{'integer' if kind == 'integer' else kind}#{len(self.refs) + 1}"
            ref = ast.ComponentRef(name, call.span)
            self.refs[key] = ref
            self.variables.append(FlatVariable(
                name=name, type="Integer" if kind in ("integer", "div") else "Real", variability="discrete",
                causality="local", description=f"{self.text(call.span)} (held between its events)",
                span=call.span))
            self.whens.append(_clause(kind, arg, ref, call.span, _linear_in_time(arg, self.parameters)))
        return self.refs[key]

    def reads_continuous(self, e) -> bool:
        stack = [e]
        while stack:
            n = stack.pop()
            if isinstance(n, (tuple, list)):
                stack.extend(n)
            elif isinstance(n, ast.ComponentRef):
                if n.dotted == "time" or n.dotted in self.continuous:
                    return True
                stack.extend(p.subscripts for p in n.parts)
            elif isinstance(n, ast.Call):
                if n.name not in ("pre", "noEvent"):
                    stack.extend((n.args, tuple(a.value for a in n.named_args)))
            elif hasattr(n, "__dataclass_fields__") and not isinstance(n, (ast.Span, ast.Number, ast.String,
                                                                           ast.Bool)):
                stack.extend(getattr(n, f) for f in n.__dataclass_fields__ if f != "span")
        return False

    def rewrite(self, node):
        """``node`` with each integer call on a continuous argument replaced by its held value."""
        if isinstance(node, tuple):
            new = tuple(self.rewrite(n) for n in node)
            return node if all(a is b for a, b in zip(new, node)) else new
        if isinstance(node, ast.Call):
            if node.name in ("noEvent", "pre", "initial", "sample", "edge", "change"):
                return node
            args = self.rewrite(node.args)
            if node.name in INTEGER_CALLS and len(args) == INTEGER_CALLS[node.name] \
                    and self.reads_continuous(args):
                return self.replaced(node, args)
            return node if args is node.args else replace(node, args=args)
        if not hasattr(node, "__dataclass_fields__") or isinstance(node, (ast.Span, ast.Number, ast.String, ast.Bool,
                                                                          ast.ComponentRef)):
            return node
        changes = {}
        for f in node.__dataclass_fields__:
            if f != "span":
                value = getattr(node, f)
                new = self.rewrite(value)
                if new is not value:
                    changes[f] = new
        return replace(node, **changes) if changes else node

    def replaced(self, call: ast.Call, args: tuple) -> ast.Expr:
        name, span = call.name, call.span
        if name in ("floor", "ceil", "integer"):
            return self.held(name, args[0], call)
        quotient = _op("/", args[0], args[1], span)
        if name == "mod":
            return _op("-", args[0], _op("*", self.held("floor", quotient, call), args[1], span), span)
        truncated = self.held("div", quotient, call)
        return truncated if name == "div" else _op("-", args[0], _op("*", truncated, args[1], span), span)


def _tick(kind: str, linear: tuple, span) -> tuple:
    """The branch of a time event for an argument linear in time, ``s*time + o`` (s, o parameter
    expressions): it crosses an integer at ``sample(-o/s, 1/abs(s))`` (from there on; earlier
    crossings are the state events'), where its value after the instant is the function of the
    midpoint beyond the integer it reaches (the same whatever branch acted first at that instant)."""
    slope, offset = linear
    at = _call("floor", _op("+", _op("+", _op("*", slope, ast.ComponentRef("time", span), span), offset, span),
                            ast.Number(value=0.5, text="0.5"), span), span=span)
    half = ast.IfExpr(((_op(">", slope, _ZERO, span), ast.Number(value=0.5, text="0.5")),),
                      ast.Number(value=-0.5, text="-0.5"), span)
    beyond = _op("+", at, half, span)
    value = {"floor": "floor", "integer": "floor", "ceil": "ceil"}.get(kind)
    after = _call(value, beyond, span=span) if value is not None else ast.IfExpr(
        ((_op(">=", beyond, _ZERO), _call("floor", beyond, span=span)),), _call("ceil", beyond, span=span), span)
    start = ast.UnaryOp(op="-", operand=_op("/", offset, slope, span), span=span)
    interval = _op("/", _ONE, _call("abs", slope, span=span), span)
    return _call("sample", start, interval, span=span), after


def _clause(kind: str, a: ast.Expr, n: ast.ComponentRef, span, linear: tuple | None = None) -> FlatWhen:
    """The when-clause that sets the held value ``n`` of ``kind`` of ``a``: at the start, and where
    ``a`` leaves the interval on which ``n`` is the value (each branch's value at least one step
    on, whatever the rounding at the located event); where ``a`` is linear in time (``linear``,
    its slope and offset), first at the time events of its crossings."""
    pre = _call("pre", n, span=span)
    value = {"floor": "floor", "integer": "floor", "ceil": "ceil"}.get(kind)
    if value is not None:
        now = _call(value, a, span=span)
        up = _op(">=", a, _op("+", pre, _ONE), span) if kind != "ceil" else _op(">", a, pre, span)
        down = _op("<", a, pre, span) if kind != "ceil" else _op("<=", a, _op("-", pre, _ONE), span)
    else:       # div: the truncation toward zero, floor(a) for a >= 0, ceil(a) below
        now = ast.IfExpr(((_op(">=", a, _ZERO), _call("floor", a, span=span)),), _call("ceil", a, span=span), span)
        up = _op("or", _op("and", _op("<", pre, _ZERO), _op(">", a, pre)),
                 _op("and", _op(">=", pre, _ZERO), _op(">=", a, _op("+", pre, _ONE))), span)
        down = _op("or", _op("and", _op(">", pre, _ZERO), _op("<", a, pre)),
                   _op("and", _op("<=", pre, _ZERO), _op("<=", a, _op("-", pre, _ONE))), span)
    at_least = _call("max", now, _op("+", pre, _ONE), span=span)
    at_most = _call("min", now, _op("-", pre, _ONE), span=span)

    def act(v):
        return (FlatAction(kind="assign", target=n.dotted, value=v, span=span),)

    ticks = () if linear is None else ((lambda c, v: ((c, act(v)),))(*_tick(kind, linear, span)))
    branches = ((_call("initial", span=span), act(now)),) + ticks + ((up, act(at_least)), (down, act(at_most)))
    return FlatWhen(branches=branches, span=span, branch_spans=(span,) * len(branches))


def held_integers(model: FlatModel, text) -> FlatModel:
    """``model`` with its integer calls on continuous arguments held between events (``text``:
    the source text of a span, for the held variables' descriptions)."""
    assigned = {a.target for w in model.whens for _, acts in w.branches for a in acts if a.kind == "assign"}
    clocked = {n for p in model.partitions for n in p.variables}
    continuous = {v.name for v in model.variables if v.variability == "continuous" and v.type == "Real"
                  and v.name not in assigned and v.name not in clocked}
    held = _Held(model, text, continuous, parameters={v.name for v in model.variables if v.is_parameter})
    equations = tuple(held.rewrite(e) for e in model.equations)
    whens = tuple(replace(w, branches=tuple((held.rewrite(c), acts) for c, acts in w.branches))
                  for w in model.whens)
    if not held.variables:
        return model
    return replace(model, variables=model.variables + tuple(held.variables), equations=equations,
                   whens=whens + tuple(held.whens))
