"""Every construct of docs/language.md parsed, with its AST (and a few spans) checked."""
from __future__ import annotations

import pytest

from mdlsim.dsl import ast
from mdlsim.dsl.ast import (ArrayLit, Assignment, BinaryOp, Bool, Call, ComponentRef, Connect, Equation, IfExpr,
                     IfStatement, Import, InverseSpec, Modification, NamedArg, Number, RefPart, String,
                     UnaryOp)
from mdlsim.dsl.parser import parse, parse_expression

from .helpers import dedent


def ref(*names: str) -> ComponentRef:
    return ComponentRef(tuple(RefPart(n) for n in names))


def num(text: str) -> Number:
    return Number(float(text), text, is_integer=not any(c in text for c in ".eE"))


def one_class(text: str) -> ast.ClassDef:
    tree = parse(dedent(text), "T.mdl")
    assert len(tree.classes) == 1
    return tree.classes[0]


@pytest.mark.parametrize("kind", ["model", "block", "connector", "function", "record", "package"])
def test_class_kinds(kind):
    cls = one_class(f'{kind} K "A {kind}"\nend K;\n')
    assert (cls.kind, cls.name, cls.description) == (kind, "K", f"A {kind}")
    assert cls.components == () and cls.equations == () and not cls.partial


def test_class_is_a_model_and_partial_is_kept():
    assert one_class("class C end C;").kind == "model"
    assert one_class("partial model P end P;").partial


def test_short_type_definition():
    cls = one_class('type Torque = Real(unit="N.m", min=-1e3) "Torque";')
    assert cls.kind == "type" and cls.name == "Torque" and cls.description == "Torque"
    assert cls.short_base == "Real"
    assert cls.short_modifications == (Modification("unit", value=String("N.m")),
                                       Modification("min", value=UnaryOp("-", num("1e3"))))


def test_within_and_imports():
    tree = parse(dedent("""
        within Powertrain.Engine;
        model M
          import Powertrain.Functions.throttleFlow;
          import Powertrain.Interfaces.*;
          import SI = Powertrain.SI;
        end M;
        """), "M.mdl")
    assert tree.within == "Powertrain.Engine"
    single, wildcard, alias = tree.classes[0].imports
    assert single == Import("Powertrain.Functions.throttleFlow")
    assert single.local_name == "throttleFlow"
    assert wildcard == Import("Powertrain.Interfaces", wildcard=True) and wildcard.local_name is None
    assert alias == Import("Powertrain.SI", alias="SI") and alias.local_name == "SI"
    assert parse("within;\nmodel A end A;", "A.mdl").within == ""
    assert parse("model A end A;", "A.mdl").within is None


def test_extends_with_nested_modifiers():
    cls = one_class("""
        model Car
          extends Base(m=1500, engine(J=0.2, w(start=80)), final k=2) annotation(x=1);
        end Car;
        """)
    (ext,) = cls.extends
    assert ext.base == "Base"
    m, engine, k = ext.modifications
    assert m == Modification("m", value=num("1500"))
    assert engine == Modification("engine", nested=(
        Modification("J", value=num("0.2")),
        Modification("w", nested=(Modification("start", value=num("80")),))))
    assert k.final and k.value == num("2")


def test_declarations_with_prefixes_modifiers_and_descriptions():
    cls = one_class('''
        model M
          parameter Real m(unit="kg") = 1700 "Vehicle mass";
          constant Real g = 9.81;
          input Real A_eff(unit="m2", min=0) "Effective" + " throttle area";
          output Real v(unit="m/s");
          Real p_i(start=0.5e5, unit="Pa", nominal=1e5, fixed=true) "Intake manifold pressure";
          discrete Integer n;
          Real a, b = 2 "second";
          IdealGear gear(ratio=3.46, flange_a(phi(start=0)));
          Powertrain.Interfaces.Flange flange;
        protected
          Real hidden;
        end M;
        ''')
    names = [c.name for c in cls.components]
    assert names == ["m", "g", "A_eff", "v", "p_i", "n", "a", "b", "gear", "flange", "hidden"]
    m, g, a_eff, v, p_i, n, a, b, gear, flange, hidden = cls.components
    assert (m.variability, m.type_name, m.binding, m.description) == ("parameter", "Real", num("1700"),
                                                                        "Vehicle mass")
    assert m.modifications == (Modification("unit", value=String("kg")),)
    assert (g.variability, g.binding) == ("constant", num("9.81"))
    assert a_eff.causality == "input" and a_eff.description == "Effective throttle area"
    assert a_eff.modifications[1] == Modification("min", value=num("0"))
    assert v.causality == "output" and v.variability is None
    assert [mod.name for mod in p_i.modifications] == ["start", "unit", "nominal", "fixed"]
    assert p_i.modifications[0].value == num("0.5e5") and p_i.modifications[3].value == Bool(True)
    assert (n.variability, n.type_name) == ("discrete", "Integer")
    assert (a.binding, b.binding, b.description) == (None, num("2"), "second")
    assert gear.type_name == "IdealGear"
    assert gear.modifications == (
        Modification("ratio", value=num("3.46")),
        Modification("flange_a", nested=(Modification("phi", nested=(Modification("start", value=num("0")),)),)))
    assert flange.type_name == "Powertrain.Interfaces.Flange"
    assert hidden.protected and not m.protected


def test_parameter_arrays():
    cls = one_class("""
        model M
          parameter Real gears[5] = {13.1482, 6.8464, 4.5902, 3.4621, 2.7320};
          parameter Real k[:] = {1, 2};
          Real x[3];
        equation
          x[1] = gears[2];
        end M;
        """)
    gears, k, x = cls.components
    assert gears.dims == (num("5"),)
    assert gears.binding == ArrayLit(tuple(num(t) for t in ("13.1482", "6.8464", "4.5902", "3.4621", "2.7320")))
    assert k.dims == (ComponentRef((RefPart(":"),)),)
    assert x.dims == (num("3"),) and x.binding is None
    (eq,) = cls.equations
    assert eq.lhs == ComponentRef((RefPart("x", (num("1"),)),))
    assert eq.rhs == ComponentRef((RefPart("gears", (num("2"),)),))
    assert eq.lhs.has_subscripts and eq.lhs.dotted == "x"


def test_connector_flow_and_connect():
    tree = parse(dedent("""
        connector Flange "Rotational flange"
          Real phi;
          flow Real tau;
        end Flange;
        model Drive
          Flange a, b;
        equation
          connect(a, b);
          connect(engine.flange_b, gearbox.flange_a);
        end Drive;
        """), "D.mdl")
    flange, drive = tree.classes
    assert flange.kind == "connector"
    assert [(c.name, c.flow) for c in flange.components] == [("phi", False), ("tau", True)]
    assert drive.equations == (Connect(ref("a"), ref("b")),
                               Connect(ref("engine", "flange_b"), ref("gearbox", "flange_a")))


def test_function_with_algorithm_assignments_and_if_statements():
    cls = one_class("""
        function throttleFlow "Flow function"
          input Real p_r;
          input Real gamma = 1.4;
          output Real Psi;
        protected
          Real p_crit;
        algorithm
          p_crit := (2/(gamma + 1))^(gamma/(gamma - 1));
          if p_r >= 1 then
            Psi := 0;
          elseif p_r > p_crit then
            Psi := sqrt(1 - p_r);
          else
            Psi := 1;
            if gamma > 2 then Psi := 2; end if;
          end if;
        end throttleFlow;
        """)
    assert cls.kind == "function"
    assert [(c.name, c.causality, c.protected) for c in cls.components] == [
        ("p_r", "input", False), ("gamma", "input", False), ("Psi", "output", False), ("p_crit", None, True)]
    assert cls.components[1].binding == num("1.4")
    first, if_stmt = cls.algorithms
    assert first == Assignment(ref("p_crit"), BinaryOp(
        "^", BinaryOp("/", num("2"), BinaryOp("+", ref("gamma"), num("1"))),
        BinaryOp("/", ref("gamma"), BinaryOp("-", ref("gamma"), num("1")))))
    assert isinstance(if_stmt, IfStatement)
    (c1, body1), (c2, body2) = if_stmt.branches
    assert c1 == BinaryOp(">=", ref("p_r"), num("1")) and body1 == (Assignment(ref("Psi"), num("0")),)
    assert c2 == BinaryOp(">", ref("p_r"), ref("p_crit"))
    assert body2 == (Assignment(ref("Psi"), Call(ref("sqrt"), (BinaryOp("-", num("1"), ref("p_r")),))),)
    assert if_stmt.else_[0] == Assignment(ref("Psi"), num("1"))
    assert if_stmt.else_[1] == IfStatement(
        ((BinaryOp(">", ref("gamma"), num("2")), (Assignment(ref("Psi"), num("2")),)),))


def test_equations_initial_equations_and_if_expressions():
    cls = one_class("""
        model M
          Real v, x;
        initial equation
          v = 0;
        equation
          m*der(v) = F - 0.5*rho*v^2;
          x = if v > 1 then 1 elseif v > 0 and not b then v else -v "clamped";
        end M;
        """)
    assert cls.initial_equations == (Equation(ref("v"), num("0")),)
    newton, clamp = cls.equations
    assert newton.lhs == BinaryOp("*", ref("m"), Call(ref("der"), (ref("v"),)))
    assert newton.rhs == BinaryOp("-", ref("F"), BinaryOp("*", BinaryOp("*", num("0.5"), ref("rho")),
                                                         BinaryOp("^", ref("v"), num("2"))))
    assert clamp.rhs == IfExpr(
        ((BinaryOp(">", ref("v"), num("1")), num("1")),
         (BinaryOp("and", BinaryOp(">", ref("v"), num("0")), UnaryOp("not", ref("b"))), ref("v"))),
        UnaryOp("-", ref("v")))
    assert clamp.description == "clamped"


def test_if_and_when_equations_and_call_equations():
    cls = one_class("""
        model H
          Real h, v;
          Boolean b;
        equation
          if h > 1 then
            der(h) = v;
          elseif h > 0 then
            der(h) = -v;
          else
            der(h) = 0;
          end if;
          when {h <= 0, b} then
            reinit(v, -0.8*pre(v));
            b = false;
          elsewhen time > 3 then
            terminate("done");
          end when;
          assert(h < 10, "too high");
        algorithm
          when sample(0, 0.1) then
            b := not pre(b);
          end when;
        end H;
        """)
    if_eq, when_eq, check = cls.equations
    assert isinstance(if_eq, ast.IfEquation) and len(if_eq.branches) == 2
    assert if_eq.branches[0][0] == BinaryOp(">", ref("h"), num("1"))
    assert if_eq.branches[1][1] == (Equation(Call(ref("der"), (ref("h"),)), UnaryOp("-", ref("v"))),)
    assert if_eq.else_ == (Equation(Call(ref("der"), (ref("h"),)), num("0")),)
    assert isinstance(when_eq, ast.WhenEquation) and len(when_eq.branches) == 2
    (c1, body1), (c2, body2) = when_eq.branches
    assert c1 == ArrayLit((BinaryOp("<=", ref("h"), num("0")), ref("b")))
    assert body1[0] == ast.CallEquation(Call(ref("reinit"), (
        ref("v"), UnaryOp("-", BinaryOp("*", num("0.8"), Call(ref("pre"), (ref("v"),)))))))
    assert body1[1] == Equation(ref("b"), Bool(False))
    assert body2 == (ast.CallEquation(Call(ref("terminate"), (String("done"),))),)
    assert check == ast.CallEquation(Call(ref("assert"), (BinaryOp("<", ref("h"), num("10")), String("too high"))))
    assert check.span.line == 18 and check.call.name == "assert"
    (when_stmt,) = cls.algorithms
    assert isinstance(when_stmt, ast.WhenStatement)
    assert when_stmt.branches == ((Call(ref("sample"), (num("0"), num("0.1"))),
                                   (Assignment(ref("b"), UnaryOp("not", Call(ref("pre"), (ref("b"),)))),)),)


def test_operators_literals_and_calls():
    e = parse_expression("-2^2 + atan2(y, x)*1.8e-3 - f(a, k=2) <> 0 or true and false")
    left = BinaryOp("-", BinaryOp("+", UnaryOp("-", BinaryOp("^", num("2"), num("2"))),
                                  BinaryOp("*", Call(ref("atan2"), (ref("y"), ref("x"))), num("1.8e-3"))),
                    Call(ref("f"), (ref("a"),), (NamedArg("k", num("2")),)))
    assert e == BinaryOp("or", BinaryOp("<>", left, num("0")), BinaryOp("and", Bool(True), Bool(False)))
    assert parse_expression("a <= b") == BinaryOp("<=", ref("a"), ref("b"))
    assert parse_expression("a == b") == BinaryOp("==", ref("a"), ref("b"))
    assert parse_expression("{1, x}") == ArrayLit((num("1"), ref("x")))
    assert parse_expression('"a\\"b\\n"') == String('a"b\n')
    assert parse_expression("a.b[2].c") == ComponentRef((RefPart("a"), RefPart("b", (num("2"),)), RefPart("c")))
    assert parse_expression("noEvent(x)") == Call(ref("noEvent"), (ref("x"),))
    assert parse_expression("initial()") == Call(ref("initial"), ())
    assert parse_expression("7").is_integer and not parse_expression("7.").is_integer


def test_annotations_are_kept_and_inverse_is_interpreted():
    cls = one_class("""
        model M
          input Real A_eff;
          output Real v;
          Real p_i;
        equation
          der(v) = A_eff - p_i;
          der(p_i) = v;
          annotation(inverse(inputs={A_eff}, outputs={v}, eta={p_i}), Documentation(info="x"));
        end M;
        """)
    assert cls.inverse == InverseSpec(("A_eff",), ("v",), ("p_i",))
    assert [m.name for m in cls.annotation.modifications] == ["inverse", "Documentation"]
    doc = cls.annotation.get("Documentation")
    assert doc.nested == (Modification("info", value=String("x")),)
    spans = {(f, n): s for f, n, s in cls.inverse.name_spans}
    assert (spans["inputs", "A_eff"].line, spans["inputs", "A_eff"].column) == (8, 30)
    assert (spans["eta", "p_i"].line, spans["eta", "p_i"].column) == (8, 56)
    # defaults: fields not given are None; other annotations are only kept
    assert one_class("model N annotation(inverse(outputs={v})); end N;").inverse == InverseSpec(None, ("v",), None)
    other = one_class("model O annotation(experiment(StopTime=1)); end O;")
    assert other.inverse is None and other.annotation.get("experiment") is not None


def test_annotations_on_declarations_and_equations_are_kept_as_data():
    cls = one_class("""
        model M
          Real x annotation(Evaluate=true);
        equation
          x = 1 annotation(HideResult=true);
        end M;
        """)
    assert cls.components[0].annotation.get("Evaluate").value == Bool(True)
    assert cls.equations == (Equation(ref("x"), num("1")),)


def test_quoted_identifiers_and_comments():
    cls = one_class("""
        // a line comment
        model 'Odd model' /* a block
           comment over lines */
          Real 'x y' = 1; // trailing
          Real z /* inside */ = 'x y' + 1;
        end 'Odd model';
        """)
    assert cls.name == "'Odd model'"
    assert [c.name for c in cls.components] == ["'x y'", "z"]
    assert cls.components[1].binding == BinaryOp("+", ref("'x y'"), num("1"))


def test_spans_point_at_the_source():
    tree = parse(dedent("""
        model M "desc"
          parameter Real m = 1700;
        equation
          m*der(v) =
            F - 2;
        end M;
        """), "S.mdl")
    cls = tree.classes[0]
    assert (cls.span.file, cls.span.line, cls.span.column, cls.span.end_line, cls.span.end_column) == \
        ("S.mdl", 1, 1, 6, 5)
    assert (cls.name_span.line, cls.name_span.column) == (1, 7)
    m = cls.components[0]
    assert (m.name_span.line, m.name_span.column, m.name_span.end_column) == (2, 18, 18)
    assert (m.type_span.line, m.type_span.column, m.type_span.end_column) == (2, 13, 16)
    assert (m.binding.span.line, m.binding.span.column, m.binding.span.end_column) == (2, 22, 25)
    (eq,) = cls.equations
    assert (eq.span.line, eq.span.column, eq.span.end_line, eq.span.end_column) == (4, 3, 5, 9)
    der = eq.lhs.right
    assert (der.span.line, der.span.column, der.span.end_column) == (4, 5, 10)
    assert (eq.rhs.span.line, eq.rhs.span.column, eq.rhs.span.end_column) == (5, 5, 9)
    assert str(eq.span) == "S.mdl:4:3"


def test_shipped_models_parse(shipped_files):
    for path in shipped_files:
        tree = parse(path.read_text(encoding="utf-8"), str(path))
        assert tree.classes, path


def test_lalr_table_cache(tmp_path):
    from mdlsim.dsl import tables

    grammar = tmp_path / "grammar.lark"
    grammar.write_text(tables.GRAMMAR_FILE.read_text(encoding="utf-8"), encoding="utf-8")
    built = tables.cached_table(grammar)                  # builds and stores
    (cache,) = (tmp_path / "__pycache__").glob("grammar.*.lalr")
    assert tables.cached_table(grammar) == built          # read back
    cache.write_bytes(b"not a table")                     # a damaged cache is rebuilt (lark may number
    rebuilt = tables.cached_table(grammar)                # the states differently from run to run)
    assert tables.cached_table(grammar) == rebuilt and len(rebuilt.shifts) == len(built.shifts)
    assert len(built.shifts) == len(tables.lalr_table().shifts)
