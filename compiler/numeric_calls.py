"""Calls of user functions that cannot be inlined: opaque sympy functions of their arguments.

A function whose algorithm the model's values decide (see :mod:`.function_source`) becomes
``NumericCall(key, (output, *element), *arguments)``: one scalar output of the Python function
compiled from its algorithm, at the arguments flattened (an array argument element by element,
its shape in the registry). The passes treat it as any function of its arguments; its
derivative is the function of its ``annotation(derivative = f_der)`` (Modelica 12.7.1: f_der
takes the inputs, then the derivatives of the Real inputs, and gives the derivatives of the
outputs), evaluated at a unit direction per argument. Without the annotation the derivative is
the marker :class:`MissingDerivative`, which the passes that need it refuse by name (an
algebraic loop through the function, a Lie derivative of the inverse) or replace by differences
(the forward Jacobian). The printers write a call of the compiled function (``numeric_call``);
a module carries the functions' text (:func:`definitions`).
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np
import sympy as sp
from sympy.core.relational import Relational
from sympy.core.symbol import Str
from sympy.core.traversal import iterargs
from sympy.logic.boolalg import BooleanAtom, BooleanFunction

from mdlsim.stdlib import runtime as _rt

from . import external_c
from .function_source import python_name


@dataclass(frozen=True)
class NumericFunction:
    """One user function at one signature of argument shapes."""

    key: str
    name: str                               # the Modelica name
    text: str                               # its Python text and that of the functions it calls
    shapes: tuple[tuple[int, ...], ...]     # of each input (() a scalar)
    differentiable: tuple[bool, ...]        # which inputs have derivative inputs in f_der
    derivative: str | None                  # the key of f_der at the matching signature
    place: str                              # file:line of the function
    objects: bool = False                   # takes or makes an external object: never folded

    @property
    def python(self) -> str:
        return python_name(self.name)

    def sizes(self) -> list[int]:
        return [int(np.prod(s)) if s else 1 for s in self.shapes]


_REGISTRY: dict[str, NumericFunction] = {}
_CONDITIONS = (Relational, BooleanFunction)
_COMPILED: dict[str, object] = {}


def register(name: str, text: str, shapes, differentiable, derivative: str | None, place: str,
             objects: bool = False) -> NumericFunction:
    digest = hashlib.sha1(f"{text}|{shapes}|{differentiable}|{derivative}".encode()).hexdigest()[:12]
    fn = NumericFunction(f"{name}@{digest}", name, text, tuple(shapes), tuple(differentiable), derivative, place,
                         objects)
    _REGISTRY[fn.key] = fn
    return fn


def lookup(key: str) -> NumericFunction:
    return _REGISTRY[key]


def compiled(fn: NumericFunction):
    """The Python function of ``fn`` (its text executed once per process)."""
    if fn.key not in _COMPILED:
        namespace = {"np": np, "math": math, "_rt": _rt}
        exec(compile(fn.text, f"<function {fn.name}>", "exec"), namespace)     # noqa: S102 (our own text)
        _COMPILED[fn.key] = namespace[fn.python]
    return _COMPILED[fn.key]


def grouped(fn: NumericFunction, flat) -> list:
    """The flat arguments as the inputs: scalars, and nested lists of an array's elements."""
    out, k = [], 0
    for shape, size in zip(fn.shapes, fn.sizes()):
        part = list(flat[k:k + size])
        k += size
        out.append(part[0] if not shape else np.array(part, dtype=object).reshape(shape).tolist())
    return out


def evaluate(key: str, output: tuple, *flat):
    """The value of a call at numbers (sympy's ``lambdify`` and constant folding)."""
    fn = lookup(key)
    return _rt.functions.elementwise(compiled(fn), output, fn.shapes, *flat)


class MissingDerivative(sp.Function):
    """``MissingDerivative(name, k)``: the derivative of the function ``name`` by its argument ``k``,
    which it does not give (no derivative annotation)."""

    @property
    def function(self) -> str:
        return str(self.args[0])

    def _eval_is_real(self):
        return True


class NumericCall(sp.Function):
    """``NumericCall(key, (output, *element), *arguments)`` (see the module's docstring)."""

    @classmethod
    def eval(cls, key, output, *flat):
        if flat and all(a.is_Number for a in flat) and not lookup(str(key)).objects:
            try:
                value = float(evaluate(str(key), tuple(int(k) for k in output), *(float(a) for a in flat)))
            except (ArithmeticError, ValueError, TypeError, RuntimeError):
                return None
            return sp.Float(value) if math.isfinite(value) else None
        return None

    def _eval_evalf(self, prec):
        # a call on an external object is never folded into the model (the object is made at run
        # time); the compiler's own numeric checks evaluate it (objects made in the compiler live
        # until its process ends)
        flat = self.args[2:]
        if not flat or not all(a.is_Number for a in flat):
            return None
        try:
            value = float(evaluate(str(self.args[0]), tuple(int(k) for k in self.args[1]), *(float(a) for a in flat)))
        except (ArithmeticError, ValueError, TypeError, RuntimeError):
            return None
        return sp.Float(value, prec) if math.isfinite(value) else None

    @property
    def function(self) -> NumericFunction:
        return lookup(str(self.args[0]))

    def _eval_derivative(self, s):
        out = sp.Integer(0)
        for k, a in enumerate(self.args[2:]):
            da = a.diff(s)
            if da != 0:
                out += self.partial(k) * da
        return out

    def partial(self, k: int) -> sp.Expr:
        """The derivative by the ``k``-th flat argument."""
        fn = self.function
        if fn.derivative is None:
            return MissingDerivative(Str(fn.name), sp.Integer(k))
        starts = np.cumsum([0] + fn.sizes())
        which = int(np.searchsorted(starts, k, side="right")) - 1
        if not fn.differentiable[which]:
            return sp.Integer(0)        # an Integer or Boolean input, or one of noDerivative
        direction = []
        for j, size in enumerate(fn.sizes()):
            if fn.differentiable[j]:
                direction += [sp.Integer(1 if j == which and starts[j] + e == k else 0) for e in range(size)]
        return NumericCall(Str(fn.derivative), self.args[1], *self.args[2:], *direction)

    def _eval_is_real(self):
        return True

    def _numpycode(self, printer):
        if hasattr(printer, "numeric_call"):
            return printer.numeric_call(self)
        args = ", ".join(printer.doprint(a) for a in self.args[2:])
        return f"_numeric_call({str(self.args[0])!r}, {tuple(int(k) for k in self.args[1])!r}, {args})"


def makes_objects(expr) -> bool:
    """Whether ``expr`` calls a function that takes or makes an external object (a parameter bound
    to it is computed at run time, never a number of the compile)."""
    return isinstance(expr, sp.Basic) and any(c.function.objects for c in expr.atoms(NumericCall))


def missing_derivatives(exprs) -> list[str]:
    """The functions whose missing derivative ``exprs`` hold, by name (one walk over each
    expression's nodes: sympy's ``has`` caches its answers, and so first hashes every new
    expression, a Jacobian's entries and Lie derivatives here, at several times the walk's cost)."""
    names: set[str] = set()
    for e in exprs:
        if isinstance(e, sp.Basic):
            names |= {node.function for node in iterargs(e) if isinstance(node, MissingDerivative)}
    return sorted(names)


def definitions(keys) -> list[str]:
    """The text of the functions of ``keys`` for a generated module, each once."""
    seen, lines = set(), []
    for key in sorted(keys):
        fn = lookup(key)
        for block in fn.text.split("\n\n\n"):
            block = block.strip("\n")
            if block and block not in seen:
                seen.add(block)
                lines += [f"# function {fn.name} ({fn.place}): compiled from its algorithm (its relations generate "
                          "no events)"] if block.startswith(f"def {fn.python}(") else []
                lines += block.splitlines() + ["", ""]
    return lines


def _inputs(conv, func, args: list, call) -> dict | None:
    """The value of every input of ``func`` at ``call`` (positional, named, defaults), or None
    after reporting."""
    names = [n for n, _ in func.inputs]
    if len(args) > len(names):
        conv.sink.add(f"'{func.name}' takes {len(names)} inputs, {len(args)} given", call.span)
        return None
    env = dict(zip(names, args))
    for named in call.named_args:
        if named.name not in names:
            conv.sink.add(f"'{func.name}' has no input '{named.name}'", named.span)
            return None
        env[named.name] = conv.argument(named.value, None)
    for name, default in func.inputs:
        if name not in env:
            if default is None:
                conv.sink.add(f"input '{name}' of '{func.name}' is not given", call.span)
                return None
            env[name] = conv.argument(default, env)
    return env if conv._array_inputs_fit(func, env, call) else None


def _text(conv, func) -> str:
    """The Python text of ``func`` and of the user functions it calls (errors into ``conv.sink``)."""
    from .function_source import function_source

    def constant(name: str):
        value = conv.constants.get(name)
        return float(value) if value is not None and value.is_number else None

    done, pending, texts = set(), [func.name], []
    while pending:
        name = pending.pop()
        if name in done:
            continue
        done.add(name)
        func_here = conv.functions[name]
        library = ""
        if func_here.external is not None:
            library = _library(conv, func_here)
            if func_here.destructor is not None and func_here.destructor in conv.functions:
                destructor = conv.functions[func_here.destructor]
                library = (library, (_library(conv, destructor), destructor.external.name))
        source = function_source(func_here, conv.functions, constant, conv.sink, library)
        texts.append(source.text)
        pending += sorted(source.requires - done)
    return "\n\n\n".join(texts)


def _library(conv, func) -> str:
    """The shared library of the external function ``func`` (built; its C files are sources)."""
    conv.table_files.update(str(p) for p in external_c.included_files(func)[0])
    return external_c.build(func, conv.sink) or ""


def _register(conv, func, shapes: list) -> str:
    """The key of ``func`` at the argument ``shapes`` (its derivative function's too)."""
    differentiable = [n in func.real_inputs and n not in func.no_derivative for n, _ in func.inputs]
    derivative = None
    if func.derivative is not None and func.derivative in conv.functions:
        der = conv.functions[func.derivative]
        der_shapes = list(shapes) + [s for s, d in zip(shapes, differentiable) if d]
        if len(der.inputs) != len(der_shapes):
            conv.sink.add(f"the derivative function '{der.name}' of '{func.name}' must take {len(der_shapes)} "
                          f"inputs (the inputs of '{func.name}', then the derivatives of its Real ones), "
                          f"not {len(der.inputs)}", der.span)
        else:
            derivative = _register(conv, der, der_shapes)
    place = f"{str(func.span.file).rsplit('/', 1)[-1]}:{func.span.line}"
    return register(func.name, _text(conv, func), shapes, differentiable, derivative, place,
                    bool(func.objects)).key


def make_call(conv, func, args: list, call) -> sp.Expr:
    """``func``'s output ``call.output`` (``call.element``) at ``args`` as a :class:`NumericCall`."""
    env = _inputs(conv, func, args, call)
    if env is None:
        return sp.Integer(0)
    values = [env[n] for n, _ in func.inputs]
    shapes = [v.shape if isinstance(v, np.ndarray) else () for v in values]
    flat = []
    for v in values:
        flat += [sp.sympify(a) for a in v.ravel()] if isinstance(v, np.ndarray) else [sp.sympify(v)]
    # a Boolean argument (a condition) as 1 or 0
    flat = [sp.Piecewise((sp.Integer(1), a), (sp.Integer(0), True)) if isinstance(a, _CONDITIONS)
            else sp.Integer(int(a == sp.true)) if isinstance(a, BooleanAtom) else a for a in flat]
    if call.output >= len(func.outputs):
        conv.sink.add(f"'{func.name}' has {len(func.outputs)} output(s)", call.span)
        return sp.Integer(0)
    key = _register(conv, func, shapes)
    return NumericCall(Str(key), sp.Tuple(sp.Integer(call.output), *map(sp.Integer, call.element)), *flat)


def loop_functions(residuals, unknowns) -> list[str]:
    """The functions without a derivative that solving ``residuals`` for ``unknowns`` by Newton
    would differentiate (an unknown among a call's arguments), by name."""
    calls = [r for r in residuals if r.has(NumericCall)]
    if not calls:
        return []
    return missing_derivatives(sp.diff(r, u) for r in calls for u in unknowns if u in r.free_symbols)


def derivative_hint(names) -> str:
    if "delay()" in names:
        return ("the operator 'delay()' is not differentiated (its derivative is the delayed derivative of its "
                "argument, whose history is not kept)")
    quoted = ", ".join(f"'{n}'" for n in names)
    return (f"the function {quoted} is compiled from its algorithm (it cannot be inlined) and has no derivative: "
            f"give it annotation(derivative = ...) (Modelica 12.7.1)")
