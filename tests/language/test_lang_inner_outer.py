"""inner and outer elements (Modelica specification 5.4): rooms sharing an inner parameter, and
an inner component with a connector (an ambient that every room's wall connects to); each room
against its closed form T = T_amb + (T0 - T_amb) exp(-G t / C). A missing inner element, a
modified outer one and 'inner outer' are located errors."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.checking import check_files
from tests.language.helpers import RTOL, messages, model_path, relative_error, rumoca_run, simulate

T_END, N = 3.0, 31


def _room(t, t_amb, c, g, t0=20.0):
    return t_amb + (t0 - t_amb) * np.exp(-g * t / c)


def test_rooms_see_the_nearest_inner_parameter():
    """House declares inner T_amb = 5; its room r1 and the rooms of the floor f (one level
    further down) use it; the rooms of ColdFloor use ColdFloor's own inner T_amb = -10."""
    res = simulate(model_path("InnerRooms.mdl"), "House", t_end=T_END, n=N)
    t = res.t
    for name, t_amb, c, g in [("r1", 5, 2, 0.5), ("f.a", 5, 2, 0.5), ("f.b", 5, 1, 1), ("cold.c", -10, 1, 0.5)]:
        assert relative_error(res[f"{name}.T"], _room(t, t_amb, c, g)) < RTOL, name


def test_the_inner_parameter_is_one_parameter_of_the_run():
    """p = {'T_amb': 12} moves every room that sees House's T_amb, not the cold floor's."""
    res = simulate(model_path("InnerRooms.mdl"), "House", t_end=T_END, n=N, p={"T_amb": 12.0})
    t = res.t
    assert relative_error(res["f.b.T"], _room(t, 12, 1, 1)) < RTOL
    assert relative_error(res["cold.c.T"], _room(t, -10, 1, 0.5)) < RTOL


def test_an_inner_component_with_a_connector():
    """inner Ambient ambient(T = 280) with a HeatPort: each room connects its wall to
    ambient.port from inside; the ambient takes the sum of the rooms' heat flows."""
    res = simulate(model_path("InnerAmbient.mdl"), "Building", t_end=T_END, n=N)
    t = res.t
    t1, t2 = _room(t, 280, 2, 0.5, 300), _room(t, 280, 1, 1, 300)
    assert relative_error(res["r1.air.T"], t1) < RTOL
    assert relative_error(res["r2.air.T"], t2) < RTOL
    assert relative_error(res["Q_out"], 0.5 * (t1 - 280) + 1.0 * (t2 - 280)) < RTOL


@pytest.mark.parametrize("file, model, names", [
    ("InnerRooms.mdl", "House", ("r1.T", "f.a.T", "f.b.T", "cold.c.T")),
    ("InnerAmbient.mdl", "Building", ("r1.air.T", "r2.air.T", "Q_out")),
])
def test_inner_outer_models_match_rumoca(tmp_path, file, model, names):
    theirs = rumoca_run(model_path(file), model, t_end=T_END, dt=0.1, tmp_dir=tmp_path)
    ours = simulate(model_path(file), model, t_end=T_END, n=theirs["time"].size)
    assert np.allclose(ours.t, theirs["time"], rtol=0, atol=1e-12)
    for name in names:
        assert relative_error(ours[name], theirs[name]) < RTOL, name


def test_component_classes_with_outer_elements_check(tmp_path):
    """mdlc check of the files: Room and Floor are components of a model that declares the
    inner element, not errors."""
    diagnostics, _ = check_files([model_path("InnerRooms.mdl"), model_path("InnerAmbient.mdl")])
    assert diagnostics == []


ROOM = "model Room\n  outer parameter Real T_amb;\n  Real T(start = 20, fixed = true);\nequation\n" \
       "  der(T) = T_amb - T;\nend Room;\n"


@pytest.mark.parametrize("top, expected", [
    ("model M\n  Room r;\nend M;\n",
     (2, 24, "the outer element 'T_amb' of 'r' has no inner element: no enclosing instance declares "
             "'inner Real T_amb' (Modelica 5.4; mdlc adds no default)")),
    ("model M\n  inner parameter Real T_amb = 5;\n  Room r(T_amb = 3);\nend M;\n",
     (9, 10, "the outer element 'T_amb' cannot be given a value or a modification (Modelica 5.4): give it "
             "to the inner element 'T_amb'")),
    ("model M\n  inner outer parameter Real T_amb;\n  Room r;\nend M;\n",
     (8, 3, "'inner outer' elements are not supported ('T_amb'): declare it 'inner' in the model that "
            "shares it and 'outer' in the ones that use it")),
])
def test_refused_forms_name_their_place(tmp_path, top, expected):
    path = tmp_path / "F.mdl"
    path.write_text(ROOM + top)
    found = messages(str(path), "M")
    assert expected in found, found


def test_check_reports_a_modified_outer_element(tmp_path):
    """What compile refuses, check reports (a missing inner element aside: a class without it is
    a component of a model that declares it)."""
    path = tmp_path / "F.mdl"
    path.write_text(ROOM + "model M\n  inner parameter Real T_amb = 5;\n  Room r(T_amb = 3);\nend M;\n")
    diagnostics, _ = check_files([path])
    assert [(d.span.line, d.span.column) for d in diagnostics] == [(9, 10)], diagnostics


@pytest.mark.parametrize("model, expected", [
    ("BadVariability", (15, 24, "the outer element 'T_amb' is a parameter, but the inner element it stands for is "
                                "not (declared at line 22): declare it 'inner parameter'")),
    ("BadClass", (16, 9, "the inner element 'ambient' of type 'Sky' does not fit the outer element of type "
                         "'Ambient': it has no element 'port'")),
    ("BadBuiltin", (16, 9, "the outer element 'ambient' is of type 'Ambient', but the inner element it stands for "
                           "is of type 'Real'")),
])
def test_an_inner_element_that_does_not_fit_the_outer_one(model, expected):
    assert messages(model_path("InnerFit.mdl"), model) == [expected]


def test_an_inner_element_that_fits():
    """u.x' = T_amb - ambient.T = 3 - 1 from x(0) = 1."""
    res = simulate(model_path("InnerFit.mdl"), "Good", t_end=T_END, n=N)
    assert relative_error(res["u.x"], 1.0 + 2.0 * res.t) < RTOL
