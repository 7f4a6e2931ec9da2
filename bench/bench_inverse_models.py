"""The figures of the inversion issue for each of its test models: relative degree, η, the
zero-dynamics eigenvalues (beside python-control's transmission zeros for the linear ones) and
class, and the round trip (the inverse's inputs fed open-loop into the forward model, tight
tolerances: the largest error of the outputs relative to their size), plus the wall time of the
basic powertrain's inverse on NEDC's 0.1-s grid. The models and reference trajectories are the
tests' own (``tests/compiler/test_cp_inversion.py``), so the figures are what the tests assert.

    python bench/bench_inverse_models.py        # prints the table, writes bench/results/inverse_models.md
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.compiler import test_cp_inversion as T  # noqa: E402
from tests.compiler.helpers import MODELS, inverse_system, module, relative_error, spline_input, write  # noqa: E402


def _eig(values) -> str:
    vals = sorted(np.asarray(values, dtype=complex), key=lambda z: (z.real, z.imag))
    return ", ".join(f"{z.real:+.6g}" + (f"{z.imag:+.3g}j" if abs(z.imag) > 1e-9 else "") for z in vals) or "none"


def _round_trip(inv, fwd, t, Y, outputs, **kw):
    res = inv.simulate(t, Y, **kw.pop("inverse", {}))
    back = fwd.simulate(t, spline_input(t, res.u), x0=res.x[:, 0], **kw)
    return max(relative_error(back[name], Y[name][0]) for name in outputs)


def rows(folder: Path):
    out = []
    # thesis examples 3.1-3.4: the road load with the energy as a state
    path = write(folder, "RoadLoad", T.ROAD_LOAD)
    sysinv = inverse_system(path)
    t = np.linspace(0.0, 5.0, 2001)
    err = _round_trip(module(path, "inverse"), module(path, "forward"), t, {"v": T._road_load_trajectory(t)}, ["v"],
                      inverse={"eta0": [0.0], "method": "RK45"}, **T.TIGHT)
    out.append(["RoadLoad (examples 3.1-3.4)", sysinv.relative_degree, sysinv.eta, _eig(sysinv.zd_eigenvalues),
                "-", sysinv.zd_class, err])
    # the flat basic powertrain, third gear
    path = MODELS / "BasicPowertrainFlat.mdl"
    sysinv = inverse_system(path)
    t = np.linspace(0.0, 10.0, 1001)
    err = _round_trip(module(path, "inverse"), module(path, "forward"), t, {"v": T._speed_profile(t)}, ["v"],
                      inverse={"w": {"gear": 3}}, w={"gear": 3}, **T.TIGHT)
    out.append(["BasicPowertrainFlat", sysinv.relative_degree, sysinv.eta, _eig(sysinv.zd_eigenvalues), "-",
                sysinv.zd_class, err])
    # linear SISO and MIMO systems
    for name, (make, _) in T.LINEAR.items():
        A, B, C = make()
        path = write(folder, name, T.linear_mdl(name, A, B, C))
        sysinv = inverse_system(path)
        inv, fwd = module(path, "inverse"), module(path, "forward")
        t = np.linspace(0.0, 3.0, 12001)
        Y = T._rest_to_rest(t, inv.RELATIVE_DEGREE)
        err = _round_trip(inv, fwd, t, Y, list(Y), **T.TIGHT)
        out.append([name, sysinv.relative_degree, sysinv.eta, _eig(sysinv.zd_eigenvalues), _eig(T._zeros(A, B, C)),
                    sysinv.zd_class, err])
    # the diesel EGR/VGT model, small deviation
    path = MODELS / "DieselEGRVGTFlat.mdl"
    sysinv = inverse_system(path)
    t = np.linspace(0.0, 3.0, 3001)
    Y = {"lambda": T.smooth_step(t, 0.5, 2.0, 2.77, 2.77 * 1.01, 1),
         "x_egr": T.smooth_step(t, 0.5, 2.0, 0.071, 0.076, 1)}
    err = _round_trip(module(path, "inverse"), module(path, "forward"), t, Y, list(Y), rtol=1e-10)
    out.append(["DieselEGRVGTFlat", sysinv.relative_degree, sysinv.eta, _eig(sysinv.zd_eigenvalues), "-",
                sysinv.zd_class, err])
    return out


def basic_nedc_time(repeat: int = 20):
    from mdlsim.compiler.pipeline import load
    from mdlsim.stdlib.simulation import _driver, as_cycle, known_inputs, reference, time_grid
    mod = load(MODELS / "BasicPowertrain.mdl", "inverse")
    cyc = as_cycle("NEDC")
    t = time_grid(cyc, 0.1, None)
    Y = reference(mod, cyc, t, _driver("smooth:a=2", "inverse"))
    w = known_inputs(mod, cyc, t, None, "auto")
    from mdlsim.stdlib.runtime import use_compiled_inverse
    times = {}
    for compiled in (False, True):             # the NumPy passes (default), the compiled loop (numba)
        use_compiled_inverse(mod, compiled)
        ts = []
        for _ in range(repeat + 3):
            started = time.perf_counter()
            res = mod.simulate(t, Y, w=w)
            ts.append(time.perf_counter() - started)
        times[res.stats["method"]] = min(ts[3:])
    use_compiled_inverse(mod, False)
    return times


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        table = rows(Path(tmp))
    head = ["model", "relative degree", "eta", "zero-dynamics eigenvalues", "python-control zeros", "class",
            "round trip, max rel. error"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in table:
        lines.append("| " + " | ".join([r[0], str(tuple(r[1])), str(tuple(r[2])) if r[2] else "none", r[3], r[4], r[5],
                                        f"{r[6]:.2g}"]) + " |")
    timing = basic_nedc_time()
    lines += ["", "Basic powertrain (`models/BasicPowertrain.mdl`), inverse, NEDC on the 0.1-s grid (11 801 points), "
              "`simulate` alone (Y_d smoothed beforehand), best of 20 after 3 warm-up calls:", ""]
    lines += [f"- {m}: {1e3 * s:.2f} ms" for m, s in timing.items()]
    text = "\n".join(lines)
    print(text)
    out = ROOT / "bench" / "results" / "inverse_models.md"
    import os
    load = os.getloadavg()
    out.write_text("# Inversion figures per test model\n\n`python bench/bench_inverse_models.py` on "
                   + time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
                   + f", load average {load[0]:.2f}. Round trips with rtol 1e-10 (the tests' settings).\n\n"
                   + text + "\n", encoding="utf-8")
    print(f"\nwrote {out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
