"""The nesting limit of the parser (MAX_DEPTH levels) is checked on the subtrees whose text is
long enough to reach it: a long file of ordinary equations is accepted whatever its length, and
an expression nested beyond the limit is refused at its place wherever it sits in the file."""
from __future__ import annotations

import threading

import pytest

from mdlsim.dsl.diagnostics import MdlError
from mdlsim.dsl.parser import MAX_DEPTH, parse

PADDING = 3000          # ordinary equations before the deep one (some 30,000 tokens)


def _model(deep_rhs: str) -> str:
    lines = ["model M", "  Real x;", "  Real y[%d];" % PADDING, "equation"]
    lines += [f"  y[{k}] = 2*x + sin(y[{k}]) - {k};" for k in range(1, PADDING + 1)]
    lines += [f"  x = {deep_rhs};", "end M;", ""]
    return "\n".join(lines)


def _parse_deep(text: str):
    """parse() in a thread with a large stack (as the compiler runs it)."""
    out = {}

    def run():
        try:
            out["tree"] = parse(text, "M.mdl")
        except MdlError as err:
            out["error"] = err
    threading.stack_size(256 << 20)
    t = threading.Thread(target=run)
    t.start()
    t.join()
    threading.stack_size(0)
    return out


def test_a_long_file_of_shallow_equations_is_accepted():
    assert "tree" in _parse_deep(_model("1 + x"))


@pytest.mark.parametrize("levels, refused", [(MAX_DEPTH // 2, False), (MAX_DEPTH + 10, True)])
def test_an_expression_nested_beyond_the_limit_is_refused_at_its_line(levels, refused):
    out = _parse_deep(_model("y[1]" + " + 1" * levels))        # a sum of n terms: n levels deep
    if not refused:
        assert "tree" in out
        return
    diag = out["error"].diagnostics[0]
    assert f"nested more than {MAX_DEPTH} levels deep" in diag.message
    assert diag.span.line == PADDING + 5          # the deep equation's line
