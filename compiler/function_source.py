"""A user function that cannot be inlined, as the text of a plain Python/NumPy function.

``symbolic`` inlines a function by running its algorithm on sympy expressions; a function whose
algorithm the values of the model decide (a ``while`` loop on its inputs, ``break``, ``return``,
whole-array expressions and slices, subscripts computed from its inputs) is written here as a
Python function of one point instead, statement for statement: ``while``, ``for`` (Modelica's
inclusive ranges), ``if``, ``break``, ``return``, ``assert``, array expressions with NumPy
(1-based subscripts checked against their bounds, ``*`` as Modelica's matrix product), the sizes
of ``[:]`` inputs from the arguments. It returns the tuple of its outputs. Calls of other user
functions call their Python functions (``requires``). Constructs outside this are reported at
their place (``sink``) and the text is not used.
"""
from __future__ import annotations

import keyword
import re
from dataclasses import dataclass, field
from typing import Callable

from mdlsim.dsl import ast
from mdlsim.dsl.diagnostics import DiagnosticSink

from .ir import FlatFunction

#: the identifiers a function's text uses itself (a variable of the same name gets a trailing '_')
_RESERVED = {"np", "math", "_rt", "int", "float", "range", "len", "min", "max", "abs", "sum", "tuple", "list",
             "None", "True", "False", "print"}
_MATH = {"sqrt": "np.sqrt", "exp": "np.exp", "log": "np.log", "log10": "np.log10", "sin": "np.sin", "cos": "np.cos",
         "tan": "np.tan", "asin": "np.arcsin", "acos": "np.arccos", "atan": "np.arctan", "sinh": "np.sinh",
         "cosh": "np.cosh", "tanh": "np.tanh", "abs": "np.abs", "sign": "np.sign", "floor": "np.floor",
         "ceil": "np.ceil", "transpose": "np.transpose", "vector": "np.ravel", "sum": "np.sum", "product": "np.prod",
         "identity": "np.eye"}
_RELATIONS = {"<": "<", "<=": "<=", ">": ">", ">=": ">=", "==": "==", "<>": "!="}
_ARITHMETIC = {"+": "+", "-": "-", "/": "/", ".+": "+", ".-": "-", ".*": "*", "./": "/", ".^": "**"}
#: the most iterations of a while-loop in a compiled function before it is an error (an endless loop)
MAX_LOOP_ITERATIONS = 1_000_000
#: the prefix of a compiled function's Python name (``_mf_Package_f``)
PREFIX = "_mf_"


def python_name(function: str) -> str:
    """The identifier of the Python function compiled from the Modelica function ``function``."""
    return PREFIX + re.sub(r"[^A-Za-z0-9_]", "_", function)


def identifier(name: str) -> str:
    name = name.replace(".", "__")          # r.x, a field of a record variable
    return name + "_" if keyword.iskeyword(name) or name in _RESERVED or name.startswith("_") else name


@dataclass
class FunctionSource:
    """The Python text of one function and the user functions it calls."""

    name: str
    text: str
    requires: set[str] = field(default_factory=set)


class _Translator:
    """AST → Python text for one function (``constant``: the value of a named constant, or None)."""

    def __init__(self, func: FlatFunction, functions: dict[str, FlatFunction],
                 constant: Callable[[str], float | None], sink: DiagnosticSink):
        self.func = func
        #: the shared library of an external function (``function_source``'s ``library``)
        self.library = ""
        self.functions = functions
        self.constant = constant
        self.sink = sink
        self.requires: set[str] = set()
        self.arrays = {n: len(d) for n, d in func.array_inputs + func.array_variables}
        self.names = {n for n, _ in func.inputs} | set(func.outputs) | {n for n, _ in func.locals} | set(self.arrays)
        self.loops: list[str] = []
        self.in_loop = 0
        self.loop_count = 0

    def error(self, message: str, span) -> str:
        self.sink.add(message, span)
        return "0"

    # ------------------------------------------------------------------ expressions
    def expr(self, e: ast.Expr) -> str:
        if isinstance(e, ast.Number):
            return str(int(e.text)) if e.is_integer else repr(float(e.value))
        if isinstance(e, ast.Bool):
            return "True" if e.value else "False"
        if isinstance(e, ast.String):
            return repr(e.value)
        if isinstance(e, ast.ComponentRef):
            return self.reference(e)
        if isinstance(e, ast.UnaryOp):
            operand = self.expr(e.operand)
            return f"(not {operand})" if e.op == "not" else f"({e.op}{operand})"
        if isinstance(e, ast.BinaryOp):
            return self.binary(e)
        if isinstance(e, ast.IfExpr):
            out = self.expr(e.else_)
            for cond, value in reversed(e.branches):
                out = f"({self.expr(value)} if {self.expr(cond)} else {out})"
            return out
        if isinstance(e, ast.ArrayLit):
            return f"np.array([{', '.join(self.expr(v) for v in e.elements)}], dtype=float)"
        if isinstance(e, ast.MatrixLit):
            rows = ", ".join("[" + ", ".join(self.expr(v) for v in row) + "]" for row in e.rows)
            return f"_rt.functions.matrix([{rows}])"
        if isinstance(e, ast.Range):
            return f"_rt.functions.range_array({self._range_args(e)})"
        if isinstance(e, ast.Comprehension):
            return f"np.array([{self.generator(e)}], dtype=float)"
        if isinstance(e, ast.Call):
            return self.call(e)
        return self.error(f"this expression ({type(e).__name__}) is not supported in a function that is "
                          "compiled from its algorithm", e.span)

    def _range_args(self, r: ast.Range) -> str:
        args = [self.expr(r.start), self.expr(r.stop)]
        return ", ".join(args + ([self.expr(r.step)] if r.step is not None else []))

    def generator(self, e: ast.Comprehension) -> str:
        text = self.expr(e.expr)
        for index in reversed(e.indices):
            text = f"{text} for {identifier(index.name)} in {self.iteration(index)}"
        return text

    def iteration(self, index: ast.ForIndex) -> str:
        """What a for-loop or comprehension index runs over."""
        r = index.range
        if isinstance(r, ast.Range):
            return f"_rt.functions.loop_range({self._range_args(r)})"
        if r is None:
            return self.error(f"the for-loop over '{index.name}' needs a range a:b", index.span)
        return f"np.ravel({self.expr(r)})"          # for e in v loop: the elements of v

    def reference(self, e: ast.ComponentRef) -> str:
        name = e.dotted
        if len(e.parts) == 1 and (e.parts[0].name in self.names or e.parts[0].name in self.loops):
            part = e.parts[0]
            base = identifier(part.name)
            if not part.subscripts:
                return base
            subs = ", ".join(self.subscript(s) for s in part.subscripts)
            return f"{base}[_rt.functions.at({base}, {subs})]"
        value = self.constant(name)
        if value is None:
            return self.error(f"'{name}' is not a variable of the function '{self.func.name}' or a constant", e.span)
        return repr(float(value))

    def subscript(self, s: ast.Expr) -> str:
        if isinstance(s, ast.ComponentRef) and s.dotted == ":":
            return "slice(None)"
        if isinstance(s, ast.Range):
            return f"_rt.functions.index_range({self._range_args(s)})"
        return self.expr(s)

    def binary(self, e: ast.BinaryOp) -> str:
        a, b = self.expr(e.left), self.expr(e.right)
        op = e.op
        if op in _RELATIONS:
            return f"({a} {_RELATIONS[op]} {b})"
        if op in ("and", "or"):
            return f"({a} {op} {b})"
        if op == "*":
            return f"_rt.functions.mul({a}, {b})" if self.maybe_array(e.left) and self.maybe_array(e.right) \
                else f"({a} * {b})"
        if op == "^":
            if self.maybe_array(e.left):
                return f"np.linalg.matrix_power({a}, int({b}))"
            return f"({a} ** {b})"
        return f"({a} {_ARITHMETIC[op]} {b})"

    def maybe_array(self, e: ast.Expr) -> bool:
        """Whether ``e`` may be an array (a reference to an array with fewer subscripts than
        dimensions or with a slice, an array literal, a range, an array function's value)."""
        if isinstance(e, ast.ComponentRef):
            part = e.parts[0]
            if len(e.parts) != 1 or part.name not in self.arrays:
                return False
            return len(part.subscripts) < self.arrays[part.name] or any(
                isinstance(s, ast.Range) or isinstance(s, ast.ComponentRef) and s.dotted == ":"
                for s in part.subscripts)
        if isinstance(e, (ast.ArrayLit, ast.MatrixLit, ast.Range, ast.Comprehension)):
            return True
        if isinstance(e, (ast.BinaryOp,)):
            return self.maybe_array(e.left) or self.maybe_array(e.right)
        if isinstance(e, ast.UnaryOp):
            return self.maybe_array(e.operand)
        if isinstance(e, ast.IfExpr):
            return self.maybe_array(e.else_)
        if isinstance(e, ast.Call):
            return e.name in ("zeros", "ones", "fill", "linspace", "identity", "transpose", "vector", "cat",
                              "diagonal", "outerProduct", "cross", "skew") or e.name in self.functions
        return False

    def call(self, e: ast.Call) -> str:
        name = e.name
        if name in self.functions:
            return self.user_call(e)
        args = [self.expr(a) if not isinstance(a, ast.Comprehension) else self.generator(a) for a in e.args]
        special = self.builtin(name, args, e)
        if special is not None:
            return special
        if name in _MATH and len(args) == 1:
            return f"{_MATH[name]}({args[0]})"
        return self.error(f"'{name}()' is not supported in a function that is compiled from its algorithm "
                          f"('{self.func.name}')", e.span)

    def builtin(self, name: str, args: list[str], e: ast.Call) -> str | None:
        n = len(args)
        generated = {
            ("atan2", 2): lambda: f"np.arctan2({args[0]}, {args[1]})",
            ("min", 2): lambda: f"min({args[0]}, {args[1]})", ("max", 2): lambda: f"max({args[0]}, {args[1]})",
            ("min", 1): lambda: f"np.min({args[0]})", ("max", 1): lambda: f"np.max({args[0]})",
            ("noEvent", 1): lambda: args[0], ("smooth", 2): lambda: args[1],
            ("homotopy", 2): lambda: args[0], ("integer", 1): lambda: f"int(np.floor({args[0]}))",
            ("div", 2): lambda: f"np.trunc({args[0]} / {args[1]})",
            ("mod", 2): lambda: f"({args[0]} - np.floor({args[0]} / {args[1]}) * {args[1]})",
            ("rem", 2): lambda: f"({args[0]} - np.trunc({args[0]} / {args[1]}) * {args[1]})",
            ("semiLinear", 3): lambda: f"({args[1]} * {args[0]} if {args[0]} >= 0 else {args[2]} * {args[0]})",
            ("size", 2): lambda: f"np.shape({args[0]})[int({args[1]}) - 1]",
            ("size", 1): lambda: f"np.array(np.shape({args[0]}))", ("ndims", 1): lambda: f"np.ndim({args[0]})",
            ("linspace", 3): lambda: f"np.linspace({args[0]}, {args[1]}, int({args[2]}))",
            ("cat", n): lambda: f"np.concatenate([{', '.join(args[1:])}], axis=int({args[0]}) - 1)",
        }
        if name in ("zeros", "ones") and args:
            return f"np.{name}(({', '.join(f'int({a})' for a in args)},))"
        if name == "fill" and n >= 2:
            return f"np.full(({', '.join(f'int({a})' for a in args[1:])},), {args[0]}, dtype=float)"
        if name in ("sum", "product") and n == 1 and isinstance(e.args[0], ast.Comprehension):
            return f"{'sum' if name == 'sum' else 'math.prod'}([{args[0]}])"
        if name == "String":
            return f"_rt.functions.string({args[0]}{self._digits(e)})"
        make = generated.get((name, n))
        return make() if make is not None else None

    def _digits(self, e: ast.Call) -> str:
        for named in e.named_args:
            if named.name == "significantDigits":
                return f", {self.expr(named.value)}"
        return ""

    def user_call(self, e: ast.Call) -> str:
        callee = self.functions[e.name]
        self.requires.add(e.name)
        args = [self.expr(a) for a in e.args]
        inputs = [n for n, _ in callee.inputs]
        for named in e.named_args:
            if named.name not in inputs:
                return self.error(f"'{callee.name}' has no input '{named.name}'", named.span)
            args.append(f"{identifier(named.name)}={self.expr(named.value)}")
        element = "".join(f"[{k}]" for k in e.element)
        return f"{python_name(callee.name)}({', '.join(args)})[{e.output}]{element}"

    # ------------------------------------------------------------------ statements
    def statements(self, stmts, indent: str) -> list[str]:
        lines: list[str] = []
        for s in stmts:
            lines += self.statement(s, indent)
        return lines or [f"{indent}pass"]

    def statement(self, s: ast.Statement, indent: str) -> list[str]:
        inner = indent + "    "
        if isinstance(s, ast.Assignment):
            return [f"{indent}{self.target(s.target)} = {self.value_of(s.target, s.value)}"]
        if isinstance(s, ast.TupleAssignment):
            targets = ", ".join(self.target(t) if t is not None else "_" for t in s.targets)
            return [f"{indent}{targets}, = {self.user_call_all(s.call, len(s.targets))}"]
        if isinstance(s, ast.IfStatement):
            lines = []
            for k, (cond, body) in enumerate(s.branches):
                lines.append(f"{indent}{'if' if k == 0 else 'elif'} {self.expr(cond)}:")
                lines += self.statements(body, inner)
            if s.else_:
                lines += [f"{indent}else:"] + self.statements(s.else_, inner)
            return lines
        if isinstance(s, ast.ForStatement):
            return self.for_loop(s, indent)
        if isinstance(s, ast.WhileStatement):
            return self.while_loop(s, indent)
        if isinstance(s, ast.Break):
            if not self.in_loop:
                self.error("'break' outside a for- or while-loop", s.span)
            return [f"{indent}break"]
        if isinstance(s, ast.Return):
            return [f"{indent}return {self.returned()}"]
        if isinstance(s, ast.CallStatement):
            return self.assertion(s, indent)
        self.error(f"this statement ({type(s).__name__}) is not supported in a function", s.span)
        return []

    def for_loop(self, s: ast.ForStatement, indent: str) -> list[str]:
        lines, depth = [], indent
        for index in s.indices:
            lines.append(f"{depth}for {identifier(index.name)} in {self.iteration(index)}:")
            depth += "    "
        self.loops.extend(i.name for i in s.indices)
        self.in_loop += 1
        try:
            return lines + self.statements(s.body, depth)
        finally:
            self.in_loop -= 1
            del self.loops[len(self.loops) - len(s.indices):]

    def while_loop(self, s: ast.WhileStatement, indent: str) -> list[str]:
        """``while c loop ... end while``, with a bound on its iterations (an endless loop is a
        run-time error naming the loop, not a run that never ends)."""
        inner = indent + "    "
        self.loop_count += 1
        count = f"_loop{self.loop_count}"
        where = f"{_place(s.span)}, in {self._owner()}"
        self.in_loop += 1
        try:
            body = self.statements(s.body, inner)
        finally:
            self.in_loop -= 1
        return [f"{indent}{count} = 0", f"{indent}while {self.expr(s.condition)}:",
                f"{inner}{count} += 1", f"{inner}if {count} > {MAX_LOOP_ITERATIONS}:",
                f"{inner}    raise _rt.functions.endless_loop({where!r}, {MAX_LOOP_ITERATIONS})"] + body

    def _owner(self) -> str:
        name = self.func.name
        if ".algorithm#" in name:
            return f"the algorithm section of '{name.rsplit('.algorithm#', 1)[0]}'"
        return f"function '{name}'"

    def target(self, t: ast.ComponentRef) -> str:
        return self.reference(t)

    def value_of(self, target: ast.ComponentRef, value: ast.Expr) -> str:
        """An assigned value; a whole array is copied (an assignment never shares an array)."""
        text = self.expr(value)
        if len(target.parts) == 1 and target.parts[0].name in self.arrays and not target.parts[0].subscripts:
            return f"np.array({text}, dtype=float)"
        return text

    def user_call_all(self, call: ast.Call, count: int) -> str:
        text = self.user_call(call)
        return text[:text.rindex("[")] + f"[:{count}]"

    def assertion(self, s: ast.CallStatement, indent: str) -> list[str]:
        call = s.call
        if call.name != "assert" or len(call.args) < 2:
            self.error(f"'{call.name}(...)' as a statement is not supported in functions (assert(...) is)", s.span)
            return []
        level = call.args[2] if len(call.args) > 2 else next((n.value for n in call.named_args if n.name == "level"),
                                                             None)
        warning = isinstance(level, ast.ComponentRef) and level.dotted.endswith("warning")
        where = f"{_place(s.span)}, in function '{self.func.name}'"
        return [f"{indent}_rt.functions.check({self.expr(call.args[0])}, {self.expr(call.args[1])}, "
                f"{warning}, {where!r})"]

    def external_call(self, indent: str) -> list[str]:
        """The body of an external function: its C function called through ctypes (Modelica 12.9.1:
        Real as double, Integer and Boolean as int, arrays by address, outputs by address)."""
        ext = self.func.external
        integers = set(self.func.integer_variables)
        inputs = {n for n, _ in self.func.inputs}
        kinds, values, written = [], [], []
        for a in ext.args:
            kind = self._c_kind(a, inputs, integers)
            if kind is None:
                continue
            kinds.append(kind)
            values.append(self.expr(a.args[0]) if isinstance(a, ast.Call) else identifier(a.dotted))
            if isinstance(a, ast.Call):
                values[-1] = f"np.shape({values[-1]})[{int(a.args[1].value) - 1}]"
            if kind.endswith("&"):
                written.append(identifier(a.dotted))
        objects = set(self.func.objects)
        result = "void" if ext.result is None else "void*" if ext.result in objects else \
            "int" if ext.result in integers else "double"
        targets = ([identifier(ext.result)] if ext.result is not None else []) + written
        call = (f"_rt.functions.c_call(_rt.functions.c_function({self.library!r}, {ext.name!r}, {result!r}, "
                f"{tuple(kinds)!r}){''.join(', ' + v for v in values)})")
        lines = [f"{indent}{', '.join(targets)}, = {call}" if targets else f"{indent}{call}"]
        if result == "void*":
            # a constructor: the object under a handle, destroyed at the end of the run
            library, name = self.destructor
            lines.append(f"{indent}{identifier(ext.result)} = _rt.functions.new_object({identifier(ext.result)}, "
                         f"_rt.functions.c_function({library!r}, {name!r}, 'void', ('void*',)), {self.func.name!r})")
        return lines

    def _c_kind(self, a: ast.Expr, inputs: set, integers: set) -> str | None:
        """The C type of an argument of the external call (None after reporting)."""
        if isinstance(a, ast.Call) and a.name in ("size", "size_t") and len(a.args) == 2 \
                and isinstance(a.args[1], ast.Number):
            return "int" if a.name == "size" else "size_t"
        name = a.dotted if isinstance(a, ast.ComponentRef) and not a.has_subscripts else None
        if name is None or name not in self.names:
            self.error("an argument of an external call must be an input or output of the function or "
                       "size(a, k) of an array", a.span)
            return None
        integer = name in integers
        if name in self.func.objects:
            if name not in inputs and name != self.func.external.result:
                self.error(f"the external object '{name}' can only be an input or the result of an external call",
                           a.span)
                return None
            return "void*"
        if name in self.arrays:
            if name not in inputs:
                self.error(f"the array output '{name}' of an external call is not supported yet (only scalar "
                           "outputs and array inputs)", a.span)
                return None
            return "int*" if integer else "double*"
        if name in inputs:
            return "int" if integer else "double"
        return "int&" if integer else "double&"

    def returned(self) -> str:
        return "_outputs()"

    # ------------------------------------------------------------------ the function
    def text(self) -> str:
        func = self.func
        params = []
        head = []
        for name, default in func.inputs:
            ident = identifier(name)
            params.append(f"{ident}=None" if default is not None else ident)
            if default is not None:
                head.append(f"    if {ident} is None:")
                head.append(f"        {ident} = {self.expr(default)}")
            if name in self.arrays:
                head.append(f"    {ident} = np.asarray({ident}, dtype=float)")
        dims = dict(func.array_variables)
        for name in func.outputs:
            if name not in dims:
                head.append(f"    {identifier(name)} = None")
        for name, d in func.array_variables:
            head.append(f"    {identifier(name)} = np.full(({', '.join(f'int({self.expr(x)})' for x in d)},), np.nan)")
        for name, init in func.locals:
            if init is not None:
                head.append(f"    {identifier(name)} = {self.value_of(ast.ComponentRef((ast.RefPart(name),)), init)}")
        outputs = ", ".join(identifier(n) for n in func.outputs)
        checks = [f"        if {identifier(n)} is None:\n"
                  f"            raise _rt.functions.unassigned({func.name!r}, {n!r})"
                  for n in func.outputs if n not in dims]
        closing = (["    def _outputs():"] + checks + [f"        return ({outputs},)"])
        body = self.external_call("    ") if func.external is not None else self.statements(func.algorithm, "    ")
        doc = f'    """{_comment(func.name)} ({_place(func.span)}), compiled from its algorithm."""'
        return "\n".join([f"def {python_name(func.name)}({', '.join(params)}):", doc] + head + closing + body
                         + ["    return _outputs()", ""])


def _place(span) -> str:
    file = str(getattr(span, "file", "") or "?").rsplit("/", 1)[-1]
    return f"{file}:{getattr(span, 'line', 0)}"


def _comment(text: str) -> str:
    return re.sub(r'[^ -~]|"', "?", text)


def function_source(func: FlatFunction, functions: dict[str, FlatFunction],
                    constant: Callable[[str], float | None], sink: DiagnosticSink,
                    library: str = "") -> FunctionSource:
    """The Python text of ``func`` (errors of constructs it cannot translate into ``sink``;
    ``library``: the shared library of an external function, :mod:`.external_c`; of an external
    object's constructor, (library, (its destructor's library, its C function)))."""
    translator = _Translator(func, functions, constant, sink)
    translator.library, translator.destructor = library if isinstance(library, tuple) else (library, ("", ""))
    text = translator.text()
    return FunctionSource(func.name, text, translator.requires)
