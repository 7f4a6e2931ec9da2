"""A function whose own file holds an error: a model that calls it gets that error, located in
the function's file and noting the call, not a misleading "unknown function" (Modelica by
Example's IntegrateInterpolatedVector calls a function with an assert statement)."""
from __future__ import annotations

import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.dsl.diagnostics import MdlError
from tests.compiler.helpers import write


def test_the_called_functions_own_error_is_reported(tmp_path):
    write(tmp_path, "Clip", """
        function Clip
          input Real x;
          output Real y;
        algorithm
          terminate("x must be at most 10");
          y := min(x, 5);
        end Clip;
    """)
    path = write(tmp_path, "UseClip", """
        model UseClip
          Real x(start = 0, fixed = true);
        equation
          der(x) = Clip(time);
        end UseClip;
    """)
    with pytest.raises(MdlError) as err:
        load(path, "forward")
    text = str(err.value)
    assert "unknown function" not in text
    assert "Clip.mdl:5:3: error: 'terminate(...)' as a statement is not supported" in text


def test_a_function_that_does_not_exist_is_still_unknown(tmp_path):
    path = write(tmp_path, "UseNothing", """
        model UseNothing
          Real x(start = 0, fixed = true);
        equation
          der(x) = Nothing(time);
        end UseNothing;
    """)
    with pytest.raises(MdlError, match=r"UseNothing.mdl:4:12: error: unknown function 'Nothing'"):
        load(path, "forward")
