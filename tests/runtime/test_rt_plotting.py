"""Plots: headless, files by suffix, several runs overlaid, time window."""
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from standin import first_order
from mdlsim.stdlib.cycles import Cycle
from mdlsim.stdlib.drivers import PIDDriver, SmoothDriver
from mdlsim.stdlib.plotting import plot_runs, save_figure
from mdlsim.stdlib.runtime import Result


def _runs():
    cyc = Cycle("hill", t=[0.0, 20.0, 40.0, 80.0, 100.0, 300.0], v=[0.0, 0.0, 10.0, 10.0, 0.0, 0.0])
    t = np.linspace(0.0, 300.0, 3001)
    fwd = first_order(5.0, 2.0).simulate(t, PIDDriver(2.0, 0.5, cycle=cyc))
    R = SmoothDriver(5).reference(cyc, t, 1)
    inv = Result(t=t, x=R[:1], u=(R[0] + 5.0 * R[1])[None] / 2.0, y=R[:1], states=("v",),
                 inputs=("u",), outputs=("v",), mode="inverse", model="FirstOrder")
    return cyc, {"forward (PID)": fwd, "inverse (a=5)": inv}


def test_png_and_svg_with_overlaid_runs_and_window(tmp_path):
    cyc, runs = _runs()
    fig = plot_runs(runs, cyc, window=(0, 200), path=tmp_path / "runs.png")
    png = (tmp_path / "runs.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    axes = fig.get_axes()
    assert len(axes) == 3  # speed, deviation, input u (the state v is the speed itself)
    assert axes[0].get_ylabel() == "v [km/h]" and axes[2].get_ylabel() == "u"
    assert axes[1].get_ylabel() == "v − v_c [km/h]"
    assert axes[-1].get_xlabel() == "time [s]" and axes[-1].get_xlim() == (0.0, 200.0)
    labels = [line.get_label() for line in axes[0].get_lines()]
    assert labels == ["cycle hill", "forward (PID)", "inverse (a=5)"]
    # the speed panel is in km/h and the window is applied to the data
    x, y = axes[0].get_lines()[2].get_data()
    assert x.max() <= 200.0 and np.isclose(y.max(), 36.0, atol=1e-9)
    save_figure(fig, tmp_path / "runs.svg")
    assert (tmp_path / "runs.svg").read_text().lstrip().startswith(("<?xml", "<svg"))
    with pytest.raises(ValueError, match="use a .png, .svg or .pdf suffix"):
        save_figure(fig, tmp_path / "runs.jpeg")
    fig2 = plot_runs(runs["inverse (a=5)"], variables=["u", "v"], units={"u": "m2", "v": "m/s"})
    assert [a.get_ylabel() for a in fig2.get_axes()] == ["u [m²]", "v [m/s]"]   # no cycle: no speed panel


def test_headless_and_leaves_the_users_backend_alone(tmp_path):
    code = textwrap.dedent(f"""
        import sys, matplotlib
        matplotlib.use("svg")                       # the user's own choice, made before us
        from mdlsim.stdlib.plotting import plot_runs
        from mdlsim.stdlib.runtime import Result
        import numpy as np
        t = np.linspace(0, 10, 11)
        r = Result(t=t, x=t[None], u=t[None], y=t[None], states=("v",), inputs=("u",), outputs=("v",))
        plot_runs(r, path={str(tmp_path / 'a.png')!r})
        assert matplotlib.get_backend().lower() == "svg", matplotlib.get_backend()
        assert "matplotlib.pyplot" not in sys.modules
        print("ok")
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={"PATH": "/usr/bin:/bin", "MPLBACKEND": ""}, cwd=str(tmp_path.parent))
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
    assert (tmp_path / "a.png").stat().st_size > 1000
