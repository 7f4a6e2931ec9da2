"""Plots built from the model, one kind of model each: a vehicle whose speed output is not called
``v`` (a user's road-load model, on a drive cycle), a model of the diesel's shape (two prescribed
outputs, two solved inputs and a zero-dynamics state), a non-vehicle model (a tank level), and a
sweep. Each figure is checked from the Figure object: its panels, their labels and units (the
model's declared ``unit``s, scaled where the numbers would not read well: ``q_in [10⁻³ m³/s]``),
the data in that scale, the legends, and that matplotlib warns of nothing."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.cycles import load_cycle
from mdlsim.stdlib.plotting import axis_unit, plot_runs, plot_sweep, pretty_unit
from mdlsim.stdlib.simulation import run_cycle
from mdlsim.stdlib.sweep import sweep

MDL = Path(__file__).resolve().parent / "mdl"
pytestmark = pytest.mark.filterwarnings("error")       # no matplotlib warning (e.g. an empty legend)


@pytest.fixture(scope="module", autouse=True)
def _private_cache(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("MDLSIM_CACHE", str(tmp_path_factory.mktemp("plot-cache")))
    yield
    mp.undo()


def _labels(fig) -> list[str]:
    return [ax.get_ylabel() for ax in fig.get_axes()]


def _legend_texts(ax) -> list[str]:
    legend = ax.get_legend()
    return [] if legend is None else [t.get_text() for t in legend.get_texts()]


def test_units_printed_and_scaled():
    assert pretty_unit("m2") == "m²" and pretty_unit("N.m") == "N·m" and pretty_unit("m/s2") == "m/s²"
    assert pretty_unit("J/(kg.K)") == "J/(kg·K)" and pretty_unit("1") == "–"
    assert axis_unit("Pa", 5.2e4) == (1e-3, "kPa")
    assert axis_unit("N", 4500.0) == (1.0, "N")              # between 0.01 and 10⁴: as it is
    assert axis_unit("m2", 5e-3) == (1e3, "10⁻³ m²")        # a prefix would mean mm² = 10⁻⁶ m²
    assert axis_unit("kg/s", 2e-3) == (1e3, "g/s")
    assert axis_unit("rad/s", 600.0) == (1.0, "rad/s")
    assert axis_unit("1", 3e-4) == (1e6, "10⁻⁶")
    assert axis_unit("m", 0.7) == (1.0, "m")


def test_vehicle_with_a_speed_output_not_called_v(tmp_path):
    inv = load(str(MDL / "RoadLoad.mdl"), "inverse")
    run = run_cycle(inv, "NEDC", "smooth:a=2", t_end=200.0)
    path = tmp_path / "roadload.png"
    fig = plot_runs({"inverse (a=2)": run.result}, run.cycle, path=path, speed="speed", window=(0, 200))
    assert path.stat().st_size > 10_000
    assert _labels(fig) == ["speed [km/h]", "speed − v_c [km/h]", "F [N]"]
    speed_ax, dev_ax, force_ax = fig.get_axes()
    legend = _legend_texts(speed_ax)
    assert legend == ["tolerance band ±2 km/h, ±1 s", "cycle NEDC", "inverse (a=2)"]
    assert "±2 km/h (the band's speed limits)" in _legend_texts(dev_ax)
    # the first 195 s of the NEDC (one ECE-15 cycle) peak at 50 km/h; the run's speed is drawn in km/h
    x, y = speed_ax.get_lines()[1].get_data()
    assert np.isclose(np.max(y), 50.0, atol=0.2) and np.max(x) <= 200.0
    # the force as computed, in N (F = m v' + the road load: at 1.04 m/s², the ECE's steepest, 1.6 kN and more)
    _, f = force_ax.get_lines()[0].get_data()
    assert np.allclose(f, run.result["F"][run.result.t <= 200.0]) and 1.6e3 < np.max(f) < 2.5e3
    for ax in fig.get_axes():   # the legends are outside the axes (right of them), never over the data
        lg = ax.get_legend()
        if lg is not None:
            fig.canvas.draw()
            assert lg.get_window_extent().x0 >= ax.get_window_extent().x1


def test_two_outputs_two_inputs_and_a_zero_dynamics_state():
    inv = load(str(MDL / "TwoTanks.mdl"), "inverse")
    t = np.linspace(0.0, 300.0, 601)
    h1 = 0.5 + 0.2 * np.sin(t / 40.0)
    h2 = 0.5 + 0.1 * (1 - np.cos(t / 60.0))
    Y = {"h1": np.vstack([h1, 0.2 / 40.0 * np.cos(t / 40.0)]), "h2": np.vstack([h2, 0.1 / 60.0 * np.sin(t / 60.0)])}
    res = inv.simulate(t, Y)
    fig = plot_runs(res)
    assert _labels(fig) == ["h1 [m]", "h2 [m]", "q1 [10⁻³ m³/s]", "q2 [10⁻³ m³/s]", "T [K]"]
    assert all(ax.get_lines() for ax in fig.get_axes())           # no empty panel
    # q1 = A1 h1' + k h1 (the model's first equation solved for the input), drawn in 10⁻³ m³/s
    _, q1 = fig.get_axes()[2].get_lines()[0].get_data()
    assert np.allclose(q1, (0.5 * Y["h1"][1] + 2e-3 * h1) * 1e3, rtol=1e-6, atol=1e-9)
    assert fig.get_axes()[-1].get_xlabel() == "time [s]"


def test_non_vehicle_model_forward_and_inverse():
    fwd = load(str(MDL / "Tank.mdl"), "forward")
    inv = load(str(MDL / "Tank.mdl"), "inverse")
    t = np.linspace(0.0, 600.0, 601)
    level = inv.simulate(t, {"h": np.vstack([0.5 + 0.3 * t / 600.0, np.full_like(t, 0.3 / 600.0)])})
    filled = fwd.simulate(t, np.full((1, t.size), 2e-3))
    fig = plot_runs({"inverse": level, "forward": filled})
    assert _labels(fig) == ["h [m]", "q_in [10⁻³ m³/s]"]
    assert _legend_texts(fig.get_axes()[0]) == ["inverse", "forward"]
    # Torricelli: q_in = A h' + a sqrt(2 g h), drawn in 10⁻³ m³/s
    lines = fig.get_axes()[1].get_lines()
    h = 0.5 + 0.3 * t / 600.0
    assert np.allclose(lines[0].get_ydata(), (0.5 * 0.3 / 600.0 + 4e-4 * np.sqrt(2 * 9.81 * h)) * 1e3, rtol=1e-6)
    assert np.allclose(lines[1].get_ydata(), 2.0)


def test_sweep_over_two_parameters_marks_the_feasible_sets(tmp_path):
    inv = load(str(MDL / "RoadLoad.mdl"), "inverse")
    # a force limit of 6 kN: a 7-tonne car cannot make the NEDC's accelerations of about 1 m/s²
    res = sweep(inv, load_cycle("NEDC"), ["m=1000:7000:4", "c_d=0.25,0.4"], driver="smooth:a=2", progress=False)
    feasible = np.asarray(res["feasible"]) == 1
    assert feasible.any() and not feasible.all()
    fig = plot_sweep(res, "tracking_rms_kmh", units=inv.UNITS, path=tmp_path / "sweep.svg")
    ax = fig.get_axes()[0]
    assert ax.get_xlabel() == "m [kg]" and ax.get_ylabel() == "c_d [–]"
    texts = _legend_texts(ax)
    assert "feasible (no infeasible stretch)" in texts and "infeasible stretches" in texts
    assert any(t.startswith("best feasible") for t in texts)
    assert fig.get_axes()[1].get_ylabel() == "tracking RMS [km/h]"      # the colour bar
    one = plot_sweep(res.subset(np.flatnonzero(np.asarray(res["c_d"]) == 0.25)), "tracking_rms_kmh",
                     names=["m"], units=inv.UNITS)
    assert one.get_axes()[0].get_xlabel() == "m [kg]"
    with pytest.raises(ValueError, match="one or two swept parameters"):
        plot_sweep(res, names=[])


ARRAYS = """
model Decays "x[i]' = -i x[i], x[i](0) = 1: x[i] = exp(-i t); y = x[1] + x[2]"
  parameter Integer n = {n};
  Real x[n](each start = 1, each unit = "K");
  output Real y(unit = "K");
equation
  for i in 1:n loop
    der(x[i]) = -i*x[i];
  end for;
  y = x[1] + x[2];
end Decays;
"""


@pytest.mark.parametrize("n", [3, 20])
def test_an_array_is_one_panel_coloured_along_it(tmp_path, n):
    """The states x[1..n] share one panel (labelled with the array's name and unit), each element
    a line with the closed form's values; up to 8 elements are each named in the legend, more only
    the first and the last; the scalar output has its own panel."""
    path = tmp_path / "Decays.mdl"
    path.write_text(ARRAYS.replace("{n}", str(n)))
    t = np.linspace(0.0, 1.0, 41)
    res = load(str(path), "forward").simulate(t, None, rtol=1e-10, atol=1e-12)
    fig = plot_runs(res)
    assert _labels(fig) == ["y [K]", "x [K]"]
    y_ax, x_ax = fig.get_axes()
    lines = x_ax.get_lines()
    assert len(lines) == n
    for i, line in enumerate(lines, start=1):
        assert np.allclose(line.get_ydata(), np.exp(-i * t), rtol=1e-6, atol=1e-9)
    assert len({line.get_color() for line in lines}) == n           # coloured along the array
    named = [f"x[{i}]" for i in range(1, n + 1)] if n <= 8 else ["x[1]", f"x[{n}]"]
    assert _legend_texts(x_ax) == named
    assert np.allclose(y_ax.get_lines()[0].get_ydata(), np.exp(-t) + np.exp(-2 * t), rtol=1e-6)
