"""Bad input: every error names the exact line and column and says what is wrong in words.

Syntax errors come from the parser (``parse``), semantic ones from ``mdlc check`` (loading and
flattening); several errors in one file are all reported, without cascades.
"""
from __future__ import annotations

import pytest

from mdlsim.dsl.diagnostics import Diagnostic, MdlError, render
from mdlsim.dsl.parser import parse

from .helpers import dedent, syntax_errors

# ----------------------------------------------------------------------------- syntax errors
SYNTAX = {
    "unterminated comment": (
        """
        model A
          Real x; /* the rest
        equation
          x = 1;
        end A;
        """, [(2, 11, "unterminated comment: '/*' has no matching '*/'")]),
    "unterminated string": (
        """
        model A
          Real x "Speed;
        equation
          x = 1;
        end A;
        """, [(2, 10, "unterminated string: '\"' has no matching closing quote")]),
    "unterminated string followed by other strings": (
        """
        model A
          parameter Real m = 1 "Mass;
          parameter Real r = 0.3 "Radius";
        end A;
        """, [(2, 24, "unterminated string: this string runs on to line 3; is its closing '\"' missing?")]),
    "missing semicolon after a declaration": (
        """
        model A
          parameter Real m = 1700
          Real v;
        equation
          v = m;
        end A;
        """, [(2, 26, "missing ';' after this (before name 'Real')")]),
    "missing semicolon after an equation, before end": (
        """
        model A
          Real v;
        equation
          v = 1 // the comment is skipped
        end A;
        """, [(4, 8, "missing ';' after this (before 'end')")]),
    "missing semicolon before a block comment": (
        """
        model A
          Real v;
        equation
          v = 1 /* a comment
                   over two lines */
        end A;
        """, [(4, 8, "missing ';' after this (before 'end')")]),
    "end name mismatch": (
        """
        model Engine
          Real w;
        equation
          w = 1;
        end Engin;
        """, [(5, 5, "'end Engin' does not match the class name 'Engine' (expected 'end Engine;')")]),
    "chained power": (
        """
        model A
          Real x;
        equation
          x = 2^3^2;
        end A;
        """, [(4, 10, "'^' cannot be chained: in Modelica a^b^c is an error; write (a^b)^c or a^(b^c)")]),
    "chained comparison": (
        """
        model A
          Boolean b;
          Real x;
        equation
          b = 0 < x < 1;
        end A;
        """, [(5, 13, "comparisons cannot be chained (a < b < c); combine them with 'and'")]),
    "sign after an operator": (
        """
        model A
          Real x, y;
        equation
          x = x * -y;
        end A;
        """, [(4, 11, "a sign after '*' must be in parentheses: write x * (-y), not x * -y")]),
    "= in an algorithm": (
        """
        function f
          input Real a;
          output Real b;
        algorithm
          b = 2*a;
        end f;
        """, [(5, 5, "use ':=' for assignments in an algorithm section")]),
    ":= in equations": (
        """
        model A
          Real x;
        equation
          x := 1;
        end A;
        """, [(4, 5, "use '=' in equations (':=' is for algorithm sections)")]),
    "unexpected character": (
        """
        model A
          Real x;
        equation
          x = 2 @ 3;
        end A;
        """, [(4, 9, "unexpected character '@'")]),
    "missing end": (
        """
        model Vehicle
          Real v;
        equation
          der(v) = -v;
        """, [(4, 14, "unexpected end of file; the class is not closed (missing 'end Vehicle;'?)")]),
    "end without the name": (
        """
        model A
          Real x;
        equation
          x = 1;
        end;
        """, [(5, 4, "expected the class name after 'end': write 'end A;'")]),
    "misspelt keyword": (
        """
        model A
          paramter Real m = 1;
        end A;
        """, [(2, 3, "unknown keyword 'paramter' (did you mean 'parameter'?)")]),
    "elsif": (
        """
        model A
          Real x;
        equation
          x = if x > 1 then 1 elsif x > 0 then 2 else 3;
        end A;
        """, [(4, 23, "unknown keyword 'elsif' (did you mean 'elseif'?)")]),
    "expression expected": (
        """
        model A
          Real x;
        equation
          x = 3 + ;
        end A;
        """, [(4, 11, "unexpected ';'; expected an expression")]),
    "unbalanced parenthesis": (
        """
        model A
          Real x;
        equation
          x = (1 + 2;
        end A;
        """, [(4, 13, "unexpected ';'; expected ')'")]),
    "class annotation written after an equation": (
        """
        model A
          input Real u;
          output Real y;
        equation
          y = u
          annotation(inverse(inputs={u}, outputs={y}));
        end A;
        """, [(6, 14, "the inverse annotation belongs to the class, not to this equation: write it as an "
                      "item of its own (is a ';' missing before 'annotation'?)")]),
    "two description strings": (
        """
        model A
          Real x "speed" "of the car";
        end A;
        """, [(2, 18, "two strings in a row: a description is one string, or several joined with '+' "
                      "(\"a\" + \"b\")")]),
    "equation keyword missing": (
        """
        model A
          Real x, y;
          x = 1;
          der(y) = x;
        end A;
        """, [(3, 3, "this is an equation, among the declarations: is the keyword 'equation' missing before it?")]),
    "declaration among the equations": (
        """
        model A
          Real x;
        equation
          x = 1;
          Real y;
        end A;
        """, [(5, 3, "this is a declaration, among the equations: declarations go before the keyword 'equation'")]),
    "algorithm keyword missing": (
        """
        function f
          input Real a;
          output Real b;
          b := 2*a;
        end f;
        """, [(4, 3, "this is an assignment, among the declarations: is the keyword 'algorithm' missing before it?")]),
    "== for =": (
        """
        model A
          Real v;
        equation
          v == 1;
        end A;
        """, [(4, 5, "an equation is written with '=' ('==' is a comparison)")]),
    "semicolon after the class name": (
        """
        model Car;
          Real v;
        end Car;
        """, [(1, 10, "no ';' after the class name: write 'model Car' alone on its line (the class ends "
                      "with 'end Car;')")]),
    "misspelt section keyword": (
        """
        model A
          Real x;
        equations
          x = 1;
        end A;
        """, [(3, 1, "unknown keyword 'equations' (did you mean 'equation'?)")]),
}


@pytest.mark.parametrize("name", list(SYNTAX))
def test_syntax_error(name):
    text, expected = SYNTAX[name]
    assert syntax_errors(text) == expected


def test_messages_never_show_token_names():
    texts = [v[0] for v in SYNTAX.values()] + [
        "model A Real x(;", "model A\n  Real x = {1, 2;\nend A;", "model A\nequation\n  connect(a b);\nend A;",
        "model A\n  import ;\nend A;", "package P\n  model\nend P;", "model A\n  Real x\n", "within A.;"]
    raw = ("SEMICOLON", "IDENT", "UNSIGNED_NUMBER", "LPAR", "RPAR", "EQUAL", "ADD_OP", "MUL_OP", "REL_OP",
           "$END", "BADCHAR", "RBRACE", "COMMA", "something else")
    for text in texts:
        for line, col, message in syntax_errors(text):
            assert line > 0 and col > 0
            assert not any(word in message for word in raw), message


# ----------------------------------------------------------------------------- several syntax errors
def test_several_syntax_errors_are_all_reported_without_cascades():
    text = """
        model A
          parameter Real m = 1
          Real v, x;
        equation
          v = m * ;
          x = (v + 1;
          der(x) = v v;
          x := 2;
        end B;
        """
    assert syntax_errors(text) == [
        (2, 23, "missing ';' after this (before name 'Real')"),
        (5, 11, "unexpected ';'; expected an expression"),
        (6, 13, "unexpected ';'; expected ')'"),
        (7, 14, "unexpected name 'v'; expected an operator, ';', '.', '(' or '['"),
        (8, 5, "use '=' in equations (':=' is for algorithm sections)"),
        (9, 5, "'end B' does not match the class name 'A' (expected 'end A;')"),
    ]


def test_at_most_twenty_syntax_errors():
    text = "model A\n  Real x;\nequation\n" + "".join(f"  x = {k} + ;\n" for k in range(30)) + "end A;\n"
    with pytest.raises(MdlError) as info:
        parse(text, "A.mdl")
    diagnostics = info.value.diagnostics
    assert [d.span.line for d in diagnostics] == list(range(4, 24))
    assert diagnostics[-1].notes == ("(stopped after 20 errors; the rest of the file was not checked)",)


def test_recovery_skips_the_rest_of_a_broken_item():
    # after the error the parser resumes at the next item; the rest of this one is not reported
    text = """
        model A
          Real x;
        equation
          x = ) ( 1 2 3;
          x = 2;
          x = ;
        end A;
        """
    assert syntax_errors(text) == [(4, 7, "unexpected ')'; expected an expression"),
                                   (6, 7, "unexpected ';'; expected an expression")]


def test_errors_in_nested_classes_and_after_a_loop():
    text = """
        package P
          model B
            Real y
          equation
            y = ;
          end B;
          function f
            input Real a;
            output Real b;
          algorithm
            for i in 1:3 loop
              b := a;
            end for;
          end f;
          function g
            input Real a;
            output Real b;
          algorithm
            if a > 0 then
              b := a
            else
              b := -a;
            end if;
          end g;
        end P;
        """
    assert syntax_errors(text) == [
        (3, 11, "missing ';' after this (before 'equation')"),
        (5, 9, "unexpected ';'; expected an expression"),
        (20, 13, "missing ';' after this (before 'else')"),
    ]


# ----------------------------------------------------------------------------- rendering
def test_rendering_shows_the_source_line_and_a_caret():
    text = dedent("""
        model A
          Real x;
        equation
          x = 2^3^2;
        end A;
        """)
    with pytest.raises(MdlError) as info:
        parse(text, "models/A.mdl")
    assert info.value.render() == (
        "models/A.mdl:4:10: error: '^' cannot be chained: in Modelica a^b^c is an error; write (a^b)^c or a^(b^c)\n"
        "    x = 2^3^2;\n"
        "           ^")
    d = Diagnostic("undefined variable 'omega_w'", info.value.diagnostics[0].span.__class__("models/A.mdl", 4, 3, 4, 3))
    assert render(d).splitlines()[0] == "models/A.mdl:4:3: error: undefined variable 'omega_w'"
    whole = Diagnostic("the system is over-determined", file="models/A.mdl")
    assert render(whole) == "models/A.mdl: error: the system is over-determined"


def test_an_unclosed_bracket_is_named():
    with pytest.raises(MdlError) as info:
        parse(dedent("""
            model A
              Real x(start=1, unit="m";
            end A;
            """), "A.mdl")
    assert info.value.render() == ("A.mdl:2:27: error: unexpected ';'; expected ')' or ','\n"
                                   '    Real x(start=1, unit="m";\n'
                                   "                            ^\n"
                                   "  (the '(' at line 2, column 9 is not closed)")


def test_caret_underlines_the_whole_token():
    with pytest.raises(MdlError) as info:
        parse("model A\n  Real x;\nequation\n  x := 1;\nend A;\n", "A.mdl")
    assert info.value.render().splitlines()[1:] == ["    x := 1;", "      ^~"]


# ----------------------------------------------------------------------------- semantic errors
def test_undefined_class_with_suggestion(check):
    assert check("""
        model M
          Rael x;
          Powertrain.Functions.throtleFlow f;
        equation
          x = 1;
        end M;
        """) == [
        (2, 3, "unknown class 'Rael' (did you mean 'Real'?)"),
        (3, 3, "unknown class 'Powertrain.Functions.throtleFlow': 'Powertrain.Functions' has no class "
               "'throtleFlow' (did you mean 'throttleFlow'?)"),
    ]   # and no cascade: x, whose type is unknown, is not reported as undefined in 'x = 1'


def test_unknown_attribute_modifier(check):
    assert check("""
        model M
          Real x(strat=1);
        equation
          x = 1;
        end M;
        """) == [(2, 10, "unknown modifier 'strat' for a Real variable (did you mean 'start'?); a Real has "
                         "the attributes start, fixed, min, max, unit, nominal")]


def test_unknown_modifier_on_a_component(check):
    assert check("""
        model M
          model Gear
            parameter Real ratio = 1;
            Real w(start=0);
          equation
            der(w) = ratio;
          end Gear;
          Gear g(ratoi=3.46);
          Gear h(w(strat=2));
        end M;
        """) == [
        (8, 10, "unknown modifier 'ratoi': 'M.Gear' has no element 'ratoi' (did you mean 'ratio'?)"),
        (9, 12, "unknown modifier 'strat' for a Real variable (did you mean 'start'?); a Real has the "
                "attributes start, fixed, min, max, unit, nominal"),
    ]


def test_duplicate_variable(check):
    assert check("""
        model M
          Real x;
          parameter Real k = 2;
          Real x;
        equation
          x = k;
        end M;
        """) == [(4, 8, "duplicate declaration of 'x' (first declared at line 2)")]


def test_extends_cycle(check):
    assert check("""
        model A
          extends B;
        end A;
        """, name="A.mdl", B="""
        model B
          extends A;
          Real y;
        equation
          y = 1;
        end B;
        """) == [(2, 3, "extends cycle: A -> B -> A")]


def test_undefined_variable_with_suggestion(check):
    assert check("""
        model M
          Real omega_e, T;
        equation
          der(omega_e) = T;
          T = 2*omega_w;
        end M;
        """) == [(5, 9, "undefined variable 'omega_w' (did you mean 'omega_e'?)")]


def test_unknown_function(check):
    assert check("""
        model M
          Real x;
        equation
          x = sqr(2) + throttleFlw(1, 2);
        end M;
        """) == [(4, 7, "unknown function 'sqr' (did you mean 'sqrt'?)"),
                 (4, 16, "unknown function 'throttleFlw'")]


def test_component_used_as_a_variable(check):
    assert check("""
        model M
          model G
            Real w;
          equation
            w = 1;
          end G;
          G g;
          Real x;
        equation
          x = g + g.ww;
        end M;
        """) == [(10, 7, "'g' is a component of type 'M.G', not a variable"),
                 (10, 11, "'g.ww': 'M.G' has no variable 'ww' (did you mean 'w'?)")]


def test_bad_inverse_annotation_fields(check):
    assert check("""
        model M
          input Real u;
          output Real y;
        equation
          y = u;
          annotation(inverse(inputs={u}, outptus={y}, eta=3));
        end M;
        """) == [
        (6, 34, "unknown field 'outptus' in inverse annotation (did you mean 'outputs'?); expected inputs, "
                "outputs or eta"),
        (6, 51, "inverse annotation field 'eta' must be a list of variable names, e.g. eta={v}"),
    ]


def test_constructs_outside_the_language_and_a_malformed_inverse_annotation(check):
    """Reported when the file is loaded, at the class name and at the annotation's field; each
    class after the classes nested in it."""
    assert check("""
        model M
          operator O
          end O;
          expandable connector C
            Real x;
          end C;
          Real y;
        equation
          y = 1;
          annotation(inverse(inputs={y}, inputs={y}, outputs=y + 1, eta={2*y}), inverse=3);
        end M;
        """) == [
        (2, 12, "'operator' classes are not part of the .mdl language (docs/language.md)"),
        (4, 24, "expandable connectors are not part of the .mdl language (docs/language.md)"),
        (10, 34, "'inputs' is given twice in the inverse annotation"),
        (10, 54, "inverse annotation field 'outputs' must be a list of variable names, e.g. outputs={v}"),
        (10, 66, "inverse annotation field 'eta' must list variable names, not expressions"),
    ]


def test_equations_the_compiler_does_not_take_yet(check):
    """When-equations, assert-equations and a model's when-statements pass the front end (the
    compiler takes them: hybrid models); a when-statement in a function parses (it is Modelica)
    and is refused where it is written, with what it is (the if-equation is fine)."""
    assert check("""
        model M
          Real x;
          Boolean b;
        equation
          if x > 1 then
            der(x) = 1;
          else
            der(x) = 0;
          end if;
          when x > 2 then
            b = true;
          end when;
          assert(x < 3, "x too large");
        algorithm
          when x > 2.5 then
            reinit(x, 0);
          end when;
        end M;
        function f
          input Real u;
          output Real y;
        algorithm
          when u > 1 then
            y := 1;
          end when;
        end f;
        """) == [
        (23, 3, "a when-statement is not allowed in a function (Modelica 12.2)"),
    ]


def test_modelica_constructs_that_parse_but_are_refused_where_written(check):
    """Modelica constructs the compiler does not handle yet parse, and are refused at their place
    with what they are (not as a syntax error)."""
    assert check("""
        model A
          outer model B = A;
        end A;
        """) == [(2, 3, "'outer' classes are not supported yet")]


def test_inverse_annotation_names(check):
    assert check("""
        model M
          input Real u;
          input Real w;
          output Real y;
          parameter Real k = 1;
        equation
          y = u + w;
          annotation(inverse(inputs={u, y, uu}, outputs={y, y}, eta={k}));
        end M;
        """) == [
        (8, 33, "inverse annotation: 'y' is not an input of 'M' (its inputs must be declared 'input Real y')"),
        (8, 36, "inverse annotation: 'M' has no variable 'uu' (did you mean 'u'?)"),
        (8, 53, "inverse annotation: 'y' is listed twice in outputs"),
        (8, 62, "inverse annotation: 'k' is a parameter, not a variable the model solves for, so it cannot "
                "be a zero-dynamics coordinate (eta)"),
    ]


def test_several_semantic_errors_in_one_file_are_all_reported(check):
    errors = check("""
        model M
          Real x(strat=1);
          Rael y;
          Real x;
        equation
          x = omga + 1;
          y = foo(x);
        end M;
        """)
    assert [(line, col) for line, col, _ in errors] == [(2, 10), (3, 3), (4, 8), (6, 7), (7, 7)]
    assert errors[3][2] == "undefined variable 'omga'"     # no close name: no suggestion
    assert errors[4][2] == "unknown function 'foo' (did you mean 'floor'?)"
    # y has an unknown type: it is not reported again as undefined where it is used


def test_empty_file(check):
    assert check("// nothing here\n") == [(0, 0, "the file defines no class")]


def test_imports_of_unknown_classes(check):
    assert check("""
        model M
          import Nope.Thing;
          import Powertrain.Functions.throtleFlow;
          import Powertrain.Functions.throttleFlow.*;
          Thing t;
        end M;
        """) == [
        (2, 3, "cannot import 'Nope.Thing': there is no class 'Nope'"),
        (3, 3, "cannot import 'Powertrain.Functions.throtleFlow': 'Powertrain.Functions' has no class "
               "'throtleFlow' (did you mean 'throttleFlow'?)"),
        (4, 3, "'import Powertrain.Functions.throttleFlow.*' needs a package, but "
               "'Powertrain.Functions.throttleFlow' is a function"),
    ]   # 'Thing t;' is not reported again: its import is the error


def test_classes_of_the_wrong_kind(check):
    assert check("""
        model M
          extends Powertrain;
          Powertrain.Functions p;
          Real a, b;
        equation
          connect(a, b);
        end M;
        """) == [
        (2, 3, "'M' is a model and cannot extend the package 'Powertrain'"),
        (3, 24, "'Powertrain.Functions' is a package and cannot be used as the type of a component"),
        (6, 11, "connect() joins connectors: 'a' is a variable, not a connector"),
        (6, 14, "connect() joins connectors: 'b' is a variable, not a connector"),
    ]


def test_connect_to_a_missing_connector(check):
    assert check("""
        model M
          Powertrain.Interfaces.Flange f;
          Powertrain.Mechanics.Inertia inertia(J=1);
        equation
          connect(f, inertia.flange_c);
          connect(inertia.flange_a, nothing);
        end M;
        """) == [
        (5, 14, "'inertia.flange_c': 'Powertrain.Mechanics.Inertia' has no connector 'flange_c' "
                "(did you mean 'flange_b'?)"),
        (6, 29, "undefined connector 'nothing'"),
    ]


def test_within_must_match_the_folder(check):
    assert check("within Somewhere;\nmodel M\nend M;\n") == [
        (0, 0, "the file says 'within Somewhere;' but is not in the folder Somewhere/ of that package")]


def test_byte_order_mark_and_control_characters(check):
    assert check("\ufeffmodel M\n  Real x;\nequation\n  x = 1;\nend M;\n") == []
    with pytest.raises(MdlError) as info:
        parse("model M\n  Real x;\nequation\n  x = 1;\x00\nend M;\n", "M.mdl")
    assert info.value.render() == ("M.mdl:4:9: error: unexpected character U+0000\n"
                                   "    x = 1;?\n"
                                   "          ^")
