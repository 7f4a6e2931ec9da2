"""When-statements of algorithm sections (Modelica 11.2.7) as ``FlatWhen`` records, for ``flatten``.

``when c then S1 elsewhen c2 then S2 end when;`` at the top of an algorithm section becomes a
when-clause whose branches act as their statements run in order: each variable a branch assigns
gets the value it has at the branch's end (a later statement reads what an earlier one assigned,
an if-statement's branches merge into if-expressions), and a variable read before the branch
assigns it has its value at the algorithm's start, which for a variable the section's
when-statements assign is ``pre(v)`` (Modelica 11.1.2: such a variable is discrete, and outside
the when-statements it keeps its value). ``reinit``, ``assert`` and ``terminate`` are statements of
the branch. Several when-statements of one section may assign the same variable: where they act
at the same instant, the later one's value is the result, as the section runs them in order
(``FlatWhen.section`` lets the clauses share it).

Refused with the place: a when-statement inside an if-, for- or while-statement (``algorithms``
says so), a variable of the when-statements also assigned outside them in the section, and a
when-statement that reads (not under ``pre()``) a variable an earlier when-statement of the section
assigns (its value would depend on whether that one acts at the same instant).
"""
from __future__ import annotations

from dataclasses import replace

from mdlsim.dsl import ast

from mdlsim.dsl.diagnostics import DiagnosticSink

from .algorithms import Section, _Run, names_in
from .arrays import substitute
from .ir import FlatAction, FlatWhen
from .when_clauses import WhenFlattener

#: the calls a when-statement's branch may hold as statements
_CALLS = ("reinit", "assert", "terminate")


def split(statements: tuple) -> tuple[tuple, tuple]:
    """(the statements outside when-statements, the when-statements), each in order."""
    whens = tuple(s for s in statements if isinstance(s, ast.WhenStatement))
    return tuple(s for s in statements if not isinstance(s, ast.WhenStatement)), whens


class _BranchRun(_Run):
    """The statements of one branch: assignments (as in algorithms), and reinit, assert and
    terminate as actions in the order written."""

    def __init__(self, section: Section, flattener: WhenFlattener):
        super().__init__(section)
        self.flattener = flattener
        self.calls: list[FlatAction] = []

    def statement(self, stmt) -> None:
        if isinstance(stmt, ast.CallStatement) and stmt.call.name in _CALLS:
            values = dict(self.env)
            inner = WhenFlattener(self.flattener.qualify, lambda e: substitute(self.s.expand(e), values),
                                  self.s.sink)
            action = inner.call(stmt.call, stmt.span)
            if action is not None:
                self.calls += action if isinstance(action, list) else [action]
            return
        if isinstance(stmt, ast.WhenStatement):
            self.s.sink.add("a when-statement inside a when-statement is not allowed (Modelica 11.2.7)", stmt.span)
            return
        super().statement(stmt)


class _Statements:
    """The when-statements of one algorithm section."""

    def __init__(self, section: Section, index: int, outside: set[str]):
        self.s, self.index, self.outside = section, index, outside
        self.flattener = WhenFlattener(section.qualify, section.expand, section.sink)
        self.discrete: list[str] = []          # flat names the section's when-statements assign
        self.assigned_before: set[str] = set()  # ... by the when-statements so far

    def discover(self, statements) -> list[str]:
        """The flat names the when-statements assign, in order: their branches run once without
        reporting (the run that counts reports)."""
        quiet = replace(self.s, sink=DiagnosticSink())
        out: list[str] = []
        for stmt in statements:
            for _, body in stmt.branches:
                run = _BranchRun(quiet, WhenFlattener(quiet.qualify, quiet.expand, quiet.sink))
                run.statements(body)
                out += [n for n in run.env if n not in out]
        return out

    def clause(self, stmt: ast.WhenStatement) -> FlatWhen | None:
        branches, spans = [], []
        mine: set[str] = set()
        for condition, body in stmt.branches:
            conds = self.flattener.conditions(condition, stmt.span)
            actions = self.branch(body, stmt.span, mine)
            if conds is None or actions is None:
                return None
            branches += [(self._entry(c), actions) for c in conds]
            spans += [getattr(condition, "span", stmt.span)] * len(conds)
        self.assigned_before |= mine
        return FlatWhen(branches=tuple(branches), span=stmt.span, branch_spans=tuple(spans), section=self.index)

    def branch(self, body, span: ast.Span, mine: set[str]) -> tuple | None:
        run = _BranchRun(self.s, self.flattener)
        for name in self.discrete:               # their value at the start: pre(v), put in at the end
            run.env[name] = ast.ComponentRef((ast.RefPart(name, (), span),), span)
        start = dict(run.env)
        run.statements(body)
        raw = []
        for name in self.discrete:
            if run.env[name] is not start[name]:
                mine.add(name)
                raw.append(FlatAction(kind="assign", target=name, value=run.env[name], span=run.spans.get(name, span)))
        raw += run.calls
        if not self._reads_ok(raw, span):
            return None
        return tuple(replace(a, value=self._entry(a.value)) if a.value is not None else a for a in raw)

    def _reads_ok(self, actions, span: ast.Span) -> bool:
        """No action reads (other than under pre()) a variable an earlier when-statement assigns."""
        for a in actions:
            early = sorted(names_in(a.value, skip_pre=True) & self.assigned_before) if a.value is not None else []
            if early:
                self.s.sink.add(f"this when-statement reads '{early[0]}', which an earlier when-statement of the "
                                f"algorithm assigns: its value would depend on whether that one acts at the same "
                                f"instant; write pre({early[0]}) for its value before the event", a.span or span)
                return False
        return True

    def _entry(self, node):
        """``node`` with the section's discrete variables read at the algorithm's start: pre(v)
        (not inside a pre() already written)."""
        if isinstance(node, tuple):
            return tuple(self._entry(n) for n in node)
        if isinstance(node, ast.Call) and node.func.dotted == "pre":
            return node
        if isinstance(node, ast.ComponentRef):
            first = node.parts[0]
            if len(node.parts) == 1 and not first.subscripts and first.name in self.discrete:
                return ast.Call(func=ast.ComponentRef((ast.RefPart("pre", (), node.span),), node.span),
                                args=(node,), span=node.span)
            return node
        if not hasattr(node, "__dataclass_fields__") or isinstance(node, (ast.Span, ast.Number, ast.String, ast.Bool)):
            return node
        return replace(node, **{f: self._entry(getattr(node, f)) for f in node.__dataclass_fields__ if f != "span"})


def whens_of(statements: tuple, section: Section, index: int, outside: set[str]) -> list[FlatWhen]:
    """The when-clauses of one algorithm section's when-statements (``index``: the section's, unique
    in the model; ``outside``: the flat names its other statements assign)."""
    run = _Statements(section, index, outside)
    run.discrete = run.discover(statements)
    both = [n for n in run.discrete if n in outside]
    if both:
        section.sink.add(f"'{both[0]}' is assigned both inside and outside the when-statements of this algorithm "
                         "section: a variable a when-statement assigns is discrete and keeps its value between "
                         "events; assign it in when-statements only", statements[0].span)
        return []
    out = []
    for stmt in statements:
        flat = run.clause(stmt)
        if flat is not None:
            out.append(flat)
    return out

