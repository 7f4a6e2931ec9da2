"""Tearing of algebraic loops given by their incidence, with hand-derived answers."""
from __future__ import annotations

from mdlsim.compiler.structural.tearing import tear, tear_ranked


def _always(i, var):
    return f"{var} from equation {i}"


def test_a_single_loop_needs_exactly_one_tear():
    # a -> c -> b -> a: no equation has one unknown; tearing a (first of the equally busy ones)
    # makes equation 0 give c and equation 1 give b; equation 2 is left as the residual of a
    loop = [{"a", "c"}, {"b", "a"}, {"c", "b"}]
    t = tear(loop, ["a", "b", "c"], _always)
    assert t.tears == ("a",)
    assert [(v, i) for v, _, i in t.assignments] == [("c", 0), ("b", 1)]
    assert t.residuals == (2,)
    assert t.assignments[0][1] == "c from equation 0"


def test_the_busiest_variable_is_torn():
    # b occurs in all three equations: tearing it leaves a and c causal
    loop = [{"a", "b"}, {"b", "c"}, {"a", "b", "c"}]
    t = tear(loop, ["a", "b", "c"], _always)
    assert t.tears == ("b",)
    assert [(v, i) for v, _, i in t.assignments] == [("a", 0), ("c", 1)]
    assert t.residuals == (2,)


def test_an_equation_that_cannot_be_solved_for_its_variable_becomes_the_residual():
    # as the single loop, but equation 0 cannot be solved for c (say c**3 + c = a):
    # b comes from equation 1, then c from equation 2, and equation 0 is the residual
    loop = [{"a", "c"}, {"b", "a"}, {"c", "b"}]
    t = tear(loop, ["a", "b", "c"], lambda i, v: None if (i, v) == (0, "c") else _always(i, v))
    assert t.tears == ("a",)
    assert [(v, i) for v, _, i in t.assignments] == [("b", 1), ("c", 2)]
    assert t.residuals == (0,)


def test_a_triangular_system_needs_no_tear():
    t = tear([{"a"}, {"a", "b"}, {"b", "c"}], ["a", "b", "c"], _always)
    assert t.tears == () and t.residuals == ()
    assert [v for v, _, _ in t.assignments] == ["a", "b", "c"]


def test_a_dense_block_needs_all_but_one_unknown_torn():
    # every equation holds every unknown: an assignment needs the other two known, so two tears;
    # then equation 0 gives the last unknown and equations 1 and 2 are the residuals
    dense = [{"a", "b", "c"}] * 3
    t = tear(dense, ["a", "b", "c"], _always)
    assert t.tears == ("a", "b")
    assert [(v, i) for v, _, i in t.assignments] == [("c", 0)]
    assert t.residuals == (1, 2)


def test_ties_are_broken_by_the_given_order():
    loop = [{"a", "c"}, {"b", "a"}, {"c", "b"}]
    t = tear(loop, ["a", "b", "c"], _always, key=lambda v: {"a": 2, "b": 0, "c": 1}[v])
    assert t.tears == ("b",)


def test_ranked_tearing_avoids_dividing_by_a_varying_quantity():
    # a resistor heated by its own loss power: R = R0 (1 + a (T - T0)) (0), v = R i (1), P = v i (2),
    # G (T - T0) = P (3), v known. Cellier tears P (first of the equally busy) and solves (2) for
    # i = P/v (then R = v/i), which fails where v = 0; ranked (1: the coefficient varies), tearing i gives
    # P = v i, T from P, R from T, all with constant coefficients, and the residual (1)
    loop = [{"R", "T"}, {"R", "i"}, {"P", "i"}, {"T", "P"}]
    varying = {(1, "R"), (1, "i"), (2, "i")}            # R's coefficient in (1) is i, i's is R, in (2) v

    def rank(i, var):
        return int((i, var) in varying)

    plain = tear(loop, ["P", "R", "T", "i"], _always, key=str)
    assert plain.tears == ("P",) and sum(rank(i, v) for v, _, i in plain.assignments) == 2   # i = P/v, R = v/i
    ranked = tear_ranked(loop, ["P", "R", "T", "i"], _always, str, rank)
    assert ranked.tears == ("i",)
    assert [(v, i) for v, _, i in ranked.assignments] == [("P", 2), ("T", 3), ("R", 0)]
    assert ranked.residuals == (1,)


def test_ranked_tearing_keeps_cellier_s_when_nothing_is_better():
    loop = [{"a", "c"}, {"b", "a"}, {"c", "b"}]
    t = tear_ranked(loop, ["a", "b", "c"], _always, str, lambda i, v: 1)
    assert t.tears == ("a",) and [(v, i) for v, _, i in t.assignments] == [("c", 0), ("b", 1)]
