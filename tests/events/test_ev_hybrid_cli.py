"""mdlc check and mdlc info on hybrid models: accepted, and described (the when-clauses, what
each branch sets, the discrete variables counted in the balance as Modelica counts them: a
when-equation defines its left-hand side), and an inverse compile refused at the clause."""
from __future__ import annotations

import json

from tests.compiler.helpers import write

COUNTER = """
    model Counter
      Integer n(start = 0);
      Real x(start = 0, fixed = true);
    equation
      der(x) = n;
      when sample(0, 0.1) then
        n = pre(n) + 1;
      end when;
    end Counter;
"""


def test_check_accepts_a_hybrid_model_and_says_so(tmp_path, cli):
    path = write(tmp_path, "Counter", COUNTER)
    rc, out, err = cli("check", path)
    assert rc == 0, err
    assert out.strip() == f"{path}: ok (model Counter; hybrid: 1 when-clause or assert)"


def test_info_describes_the_when_clauses_and_counts_the_discrete_variable(tmp_path, cli):
    """Two equations for the two unknowns n and x: der(x) = n and the when-equation for n."""
    path = write(tmp_path, "Counter", COUNTER)
    rc, out, err = cli("info", path, "--json")
    assert rc == 0, err
    info = json.loads(out)
    assert info["n_equations"] == 2 and info["states"] == ["n", "x"]
    assert info["discrete_states"] == ["n"]
    assert info["samples"] == ["sample(0, 0.1)"]
    assert info["when_clauses"] == [[{"place": "Counter.mdl:6 (when)", "condition": "sample(0, 0.1)",
                                      "sets": ["n"], "checks": []}]]
    rc, out, err = cli("info", path)
    assert "    when sample(0, 0.1) (Counter.mdl:6 (when)): n" in out
    assert "discrete variables (each defined by its when-clause, constant between events): n" in out


def test_over_determined_when_variable_is_a_located_error(tmp_path, cli):
    """A variable defined by a when-clause and by another equation: two equations for it."""
    path = write(tmp_path, "Twice", """
        model Twice
          discrete Real y(start = 0);
          Real x(start = 0, fixed = true);
        equation
          der(x) = 1;
          y = 2*x;
          when x > 1 then
            y = 5;
          end when;
        end Twice;
    """)
    rc, out, err = cli("compile", path, "-o", tmp_path / "out.py")
    assert rc != 0
    assert "Twice.mdl" in err and "over-determined" in err, err


def test_inverse_compile_of_a_clause_on_a_state_is_refused_at_the_clause(tmp_path, cli):
    """x is a state the inverse computes (not a prescribed output): the clause cannot be evaluated
    before the run."""
    path = write(tmp_path, "Counter", COUNTER.replace("sample(0, 0.1)", "x > 0.5"))
    rc, out, err = cli("compile", path, "--mode", "inverse", "-o", tmp_path / "out.py")
    assert rc != 0
    assert "Counter.mdl:6:8: error: the when-clause at Counter.mdl:6 cannot be part of an inverse run: it " \
           "depends on 'x', which the inverse run does not know before it runs" in err, err
