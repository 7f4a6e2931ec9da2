"""delay() (Modelica 3.7.4.1) in forward runs, against closed forms and scipy: x' = -x(t - 1) by
the method of steps, a delayed input, the Mackey-Glass equation against solve_ivp interval by
interval, a delay time that varies; the history's memory bounded by the delay; the refusals."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mdlsim.compiler.pipeline import Options, generate, import_text
from mdlsim.dsl.diagnostics import MdlError
from mdlsim.stdlib.runtime import SimulationError

from .helpers import RTOL, forward, messages, model_path, relative_error, simulate

PATH = model_path("Delays.mdl")


def linear_dde(t: np.ndarray) -> np.ndarray:
    """x' = -x(t - 1), x = 1 for t <= 0, by the method of steps: on [n - 1, n],
    x(t) = sum_{k=0}^{n} (-1)^k (t - k + 1)^k / k!."""
    n = np.maximum(np.ceil(t), 1).astype(int)
    return np.array([sum((-1) ** k * (s - k + 1) ** k / math.factorial(k) for k in range(m + 1))
                     for s, m in zip(t, n)])


def test_linear_delay_equation_against_the_method_of_steps():
    res = simulate(PATH, "Delays.Linear", t_end=4.0, n=401)
    assert relative_error(res["x"], linear_dde(res.t)) < RTOL
    # the closed form's pieces: 1 - t on [0, 1], 1 - t + (t - 1)^2 / 2 on [1, 2]
    assert res["x"][50] == pytest.approx(0.5, rel=1e-9)
    assert res["x"][150] == pytest.approx(1 - 1.5 + 0.5 ** 2 / 2, rel=1e-9)
    assert res.stats["delays"]["breaking_points"] == 3          # t = 1, 2, 3: segment ends


def test_a_delay_of_a_delay_reaches_back_through_both():
    res = simulate(PATH, "Delays.Nested", t_end=4.0, n=401)
    assert relative_error(res["x"], linear_dde(res.t)) < RTOL
    assert res.stats["delays"]["calls"][1] == "delay(delay(x, 0.5), 0.5) at Delays.mdl:13"


def test_the_compiled_integrator_falls_back_saying_why():
    t = np.linspace(0.0, 2.0, 21)
    res = forward(PATH, "Delays.Linear").simulate(t, np.zeros((0, t.size)), method="auto", rtol=1e-10, atol=1e-12)
    assert res.stats["method"] == ("LSODA (auto: the compiled path is not used: Delays.Linear has delay() (delay(x, 1) "
                                   "at Delays.mdl:7), whose history only the scipy integrator keeps)")
    assert relative_error(res["x"], linear_dde(t)) < RTOL


def test_a_delayed_input_is_its_start_value_then_the_shifted_signal():
    res = simulate(PATH, "Delays.DelayedSine", t_end=3.0, n=301)
    t = res.t
    assert relative_error(res["y"], np.where(t > 0.5, np.sin(t - 0.5), 0.0)) < RTOL
    assert relative_error(res["z"], np.where(t > 0.5, 1 - np.cos(t - 0.5), 0.0)) < RTOL
    other = simulate(PATH, "Delays.DelayedSine", t_end=3.0, n=301, p={"T": 1.25})
    assert relative_error(other["y"], np.where(t > 1.25, np.sin(t - 1.25), 0.0)) < RTOL


def _method_of_steps(rhs, tau: float, x0: float, t_end: float):
    """x' = rhs(t, x, x(t - tau)), x = x0 up to t = 0, by the method of steps: on each
    [k tau, (k + 1) tau] an ODE whose lagged term is the previous interval's dense solution
    (x0 before t = tau), solve_ivp with tight tolerances; returns x(t)."""
    pieces, start, x = [], 0.0, x0
    while start < t_end:
        previous = pieces[-1] if pieces else None

        def f(s, y, previous=previous):
            return [rhs(s, y[0], x0 if previous is None else previous.sol(s - tau)[0])]

        sol = solve_ivp(f, (start, start + tau), [x], method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
        pieces.append(sol)
        start, x = start + tau, sol.y[0, -1]

    def value(s):
        k = min(int(s // tau), len(pieces) - 1)
        return pieces[k].sol(s)[0]

    return value


def _mackey_glass_steps(t_end: float, beta=2.0, gamma=1.0, n=9.65, tau=2.0, x0=0.5):
    """The Mackey-Glass equation x' = beta x(t - tau) / (1 + x(t - tau)^n) - gamma x."""
    return _method_of_steps(lambda s, x, lagged: beta * lagged / (1 + lagged ** n) - gamma * x, tau, x0, t_end)


def test_mackey_glass_against_scipy_by_the_method_of_steps():
    res = simulate(PATH, "Delays.MackeyGlass", t_end=20.0, n=401)
    ref = _mackey_glass_steps(20.0)
    assert relative_error(res["x"], [ref(s) for s in res.t]) < RTOL
    lagged = [ref(s - 2.0) if s > 2.0 else 0.5 for s in res.t]
    assert relative_error(res["lagged"], lagged) < RTOL


def test_the_delay_blocks_of_the_modelica_library_in_a_block_diagram():
    res = simulate(model_path("DelayBlocks.mdl"), "DelayBlocks", t_end=4.0, n=401)
    t = res.t
    delayed_sine = np.where(t > 0.3, 2 * np.sin(np.pi * (t - 0.3)), 0.0)
    assert relative_error(res["fixedDelay.y"], delayed_sine) < RTOL
    assert relative_error(res["variableDelay.y"], np.clip((t - 0.4) / 2, 0.0, 1.0)) < RTOL
    # the integrator fed back through its own delay: x' = 2 (sine(t - 0.3) - x(t - 0.5)), x = 0 before
    loop = _method_of_steps(lambda s, x, lagged: 2 * ((2 * np.sin(np.pi * (s - 0.3)) if s > 0.3 else 0.0) - lagged),
                            0.5, 0.0, 4.0)
    assert relative_error(res["integrator.y"], [loop(s) for s in t]) < RTOL


def test_a_delay_time_that_varies_up_to_delay_max():
    res = simulate(PATH, "Delays.VaryingDelay", t_end=3.0, n=301)
    t = res.t
    back = t - (0.3 + 0.2 * np.sin(3 * t))
    assert relative_error(res["y"], np.where(back > 0, np.cos(back), 1.0)) < RTOL


def test_the_history_is_bounded_by_the_delay():
    mod = forward(PATH, "Delays.Linear")
    t = np.linspace(0.0, 40.0, 401)
    res = mod.simulate(t, np.zeros((0, t.size)), rtol=1e-8, atol=1e-10)
    kept, steps = res.stats["delays"]["steps_kept_at_most"], res.stats["steps"]
    assert kept < steps / 10, (kept, steps)
    assert relative_error(res["x"][:101], linear_dde(t[:101])) < 1e-5


def test_a_delay_time_of_zero_is_refused_at_the_run():
    with pytest.raises(SimulationError, match=r"delay time of delay\(sin\(time\), T\) at Delays.mdl:21 is 0"):
        simulate(PATH, "Delays.DelayedSine", p={"T": 0.0})


def test_a_model_with_delays_outside_a_run_says_why():
    mod = forward(PATH, "Delays.Linear")
    with pytest.raises(SimulationError, match="outside a run"):
        mod.rhs(0.0, np.array([1.0]), np.zeros(0))


@pytest.mark.parametrize("call, message", [
    ("delay(x, x)", "the delayTime of delay() must be a parameter expression ('x' is a variable): give delayMax, "
                    "delay(expr, delayTime, delayMax), for a delay time that varies"),
    ("delay(x, 1, x)", "the delayMax of delay() must be a parameter expression ('x' is a variable)"),
    ("delay(x, -1)", "the delay time of delay() must be at least 0, not -1"),
    ("delay(x, 2, 1)", "the delayTime of delay() (2) exceeds its delayMax (1)"),
    ("delay(x)", "'delay' takes 2 arguments, 1 given"),
])
def test_bad_delays_are_errors_at_the_call(tmp_path, call, message):
    path = tmp_path / "Bad.mdl"
    path.write_text(f"model Bad\n  Real x(start = 1, fixed = true);\nequation\n  der(x) = -{call};\nend Bad;\n")
    assert messages(str(path), "Bad") == [(4, 13, message)]


def test_an_index_reduction_through_a_delay_is_refused_by_name(tmp_path):
    path = tmp_path / "Index.mdl"
    path.write_text("model Index\n  Real x(start = 0);\n  Real v;\nequation\n  der(x) = v;\n"
                    "  x = delay(sin(time), 1);\nend Index;\n")
    assert messages(str(path), "Index") == [
        (6, 3, "index reduction differentiates an equation that calls a function without a derivative: the "
               "operator 'delay()' is not differentiated (its derivative is the delayed derivative of its argument, "
               "whose history is not kept)")]


def test_a_delay_time_past_delay_max_stops_the_run(tmp_path):
    path = tmp_path / "Past.mdl"
    path.write_text("model Past\n  Real y;\nequation\n  y = delay(sin(time), 0.5 + time, 1);\nend Past;\n")
    with pytest.raises(SimulationError, match=r"the delay time of delay\(sin\(time\), time \+ 0.5\) at Past.mdl:4 is "
                                              r"1.0\d* s at t = 0.5\d* s, outside 0 .. delayMax = 1 s"):
        simulate(str(path), "Past", t_end=1.0)


def _inverse(model: str):
    text, _ = generate(PATH, "inverse", Options(model=model))
    return import_text(text, "mdlsim_language_delay_" + model.replace(".", "_"))


def test_an_inverse_run_with_the_delay_of_a_known_signal():
    mod = _inverse("Delays.InverseDelayedInput")
    t = np.linspace(0.0, 4.0, 301)          # steps of 1/75 s: t - 0.37 falls between grid points
    Y = {"y": np.vstack([np.sin(2 * t), 2 * np.cos(2 * t)])}
    res = mod.simulate(t, Y)
    d = np.where(t > 0.37, np.sin(t - 0.37), 0.0)
    assert relative_error(res["d"], d) < RTOL
    assert relative_error(res["u"], 2 * np.cos(2 * t) + np.sin(2 * t) - d) < RTOL
    assert mod.KNOWN == ("delay(sin(time), T)",)
    # the public functions compute it as well, on the grid they are given
    assert relative_error(mod.inputs(Y, t=t)[0], res["u"]) < 1e-12


def test_an_inverse_run_with_the_delay_of_the_prescribed_output():
    mod = _inverse("Delays.InverseDelayedOutput")
    t = np.linspace(0.0, 4.0, 301)
    res = mod.simulate(t, {"y": np.vstack([np.sin(2 * t), 2 * np.cos(2 * t)])}, p={"k": 0.5})
    lagged = np.where(t > 0.37, np.sin(2 * (t - 0.37)), 0.0)     # y(t - T), y(0) = 0 before
    assert relative_error(res["u"], 2 * np.cos(2 * t) + np.sin(2 * t) + 0.5 * lagged) < RTOL


STATE = """model InverseDelayedState "A delay of a state the outputs do not give"
  input Real u;
  output Real y(start = 0, fixed = true);
  Real z(start = 0, fixed = true);
equation
  der(z) = -z + y;
  der(y) = -y + u + delay(z, 0.5);
  annotation(inverse(inputs = {u}, outputs = {y}));
end InverseDelayedState;
"""
MEASUREMENT = """model InverseDelayedMeasurement "An output through a delay: its Lie derivative needs the delay's"
  input Real u;
  Real x(start = 0, fixed = true);
  output Real y;
equation
  der(x) = -x + u;
  y = x + delay(sin(time), 1);
  annotation(inverse(inputs = {u}, outputs = {y}));
end InverseDelayedMeasurement;
"""


@pytest.mark.parametrize("text, message", [
    (STATE, "delay(z, 0.5) at M.mdl:7 cannot be part of an inverse run: its argument depends on 'z', which the "
            "inverse run does not know before it runs (only the delay of a known signal is: time, the prescribed "
            "outputs and their derivatives, parameters)"),
    (MEASUREMENT, "the inverse needs the time derivative of delay(sin(time), 1) (the Lie derivatives of stable "
                  "inversion), which is not kept: the operator 'delay()' is not differentiated"),
])
def test_other_delays_are_refused_in_an_inverse_compile(tmp_path, text, message):
    path = tmp_path / "M.mdl"
    path.write_text(text)
    with pytest.raises(MdlError) as err:
        generate(str(path), "inverse")
    assert [d.message for d in err.value.diagnostics] == [message]


def test_a_varying_delay_time_is_refused_in_an_inverse_compile(tmp_path):
    path = tmp_path / "Vary.mdl"
    path.write_text("model Vary\n  input Real u;\n  output Real y(start = 0, fixed = true);\nequation\n"
                    "  der(y) = -y + u + delay(sin(time), 0.2 + 0.1*sin(time), 0.3);\n"
                    "  annotation(inverse(inputs = {u}, outputs = {y}));\nend Vary;\n")
    with pytest.raises(MdlError) as err:
        generate(str(path), "inverse", Options(model="Vary"))
    assert [d.message for d in err.value.diagnostics] == [
        "delay(sin(time), 0.1*sin(time) + 0.2) at Vary.mdl:5 cannot be part of an inverse run: a delay time that "
        "varies is not supported in an inverse run (a parameter expression is)"]


def test_an_event_on_a_delayed_signal(tmp_path):
    path = tmp_path / "Ev.mdl"
    path.write_text("model Ev\n  Real y;\n  Real z(start = 0, fixed = true);\nequation\n"
                    "  y = if delay(sin(time), 0.5) > 0.5 then 1 else 0;\n  der(z) = y;\nend Ev;\n")
    res = simulate(str(path), "Ev", t_end=10.0, n=1001)
    # sin(s - 0.5) > 0.5 on (0.5 + pi/6, 0.5 + 5 pi/6) and 2 pi later: z is the time spent there
    a, b = 0.5 + np.pi / 6, 0.5 + 5 * np.pi / 6
    expected = np.clip(res.t - a, 0, b - a) + np.clip(res.t - a - 2 * np.pi, 0, b - a)
    assert relative_error(res["z"], expected) < RTOL
    assert res.stats["events"] == 4
