"""The compiled zero-dynamics kernel (``causal_bdf2``) against another revision's, in one process.

    python bench/bench_zd_kernel_against.py --other-kernel OTHER/stdlib/runtime/zero_dynamics_kernel.py
        [--repeat 40] [--out bench/results/zero_dynamics_kernel.md]

``--other-kernel``: the file of a revision whose ``causal_bdf2`` takes its arrays by position
(``point, t, YT, WT, P, eta0, tear, a0, a1, a2, c, opts, ETA, X, U, stats, info``), loaded as a
module of its own (numba caches it next to the file). Both kernels get the same arguments: those
this revision's inverse run of the flexible powertrain over NEDC (0.1-s grid, smooth:a=2, from
p_i(0) = 9000 Pa) passes to its kernel. The calls alternate, ``--repeat`` each; the table gives the
best and the median of each, their ratio, and whether η, x and u are bit-identical.
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def captured_call():
    """(point function, ZeroDynamicsRun, ZeroDynamicsOptions) of this revision's run."""
    from mdlsim.compiler.pipeline import load
    from mdlsim.stdlib.runtime import inverse_compiled
    from mdlsim.stdlib.simulation import _driver, as_cycle, known_inputs, reference, time_grid
    mod = load(ROOT / "models" / "FlexPowertrain.mdl", "inverse")
    cyc = as_cycle("NEDC")
    t = time_grid(cyc, 0.1, None)
    Y, w = reference(mod, cyc, t, _driver("smooth:a=2", "inverse")), known_inputs(mod, cyc, t, None, "auto")
    inverse_compiled.use_compiled_inverse(mod, True)
    k = inverse_compiled._zd_kernel()
    kernel, calls = k.causal_bdf2, []

    def capture(*args):
        calls.append(args)
        return kernel(*args)

    k.causal_bdf2 = capture
    try:
        method = mod.simulate(t, Y, w=w, eta0=[9000.0]).stats["method"]
    finally:
        k.causal_bdf2 = kernel
    assert "compiled" in method, method
    return kernel, calls[-1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--other-kernel", required=True)
    ap.add_argument("--repeat", type=int, default=40)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "zero_dynamics_kernel.md"))
    args = ap.parse_args(argv)
    spec = importlib.util.spec_from_file_location("other_zero_dynamics_kernel", args.other_kernel)
    other = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = other                          # (numba's cache imports it by name)
    spec.loader.exec_module(other)
    this, (point, run, options) = captured_call()

    def call_this():
        r = run._replace(ETA=np.empty_like(run.ETA), X=np.empty_like(run.X), U=np.empty_like(run.U),
                         stats=np.zeros(3), info=np.zeros(2))
        started = time.perf_counter()
        status = this(point, r, options)
        return time.perf_counter() - started, status, (r.ETA, r.X, r.U)

    def call_other():
        rows = (np.empty_like(run.ETA), np.empty_like(run.X), np.empty_like(run.U))
        opts = np.array([options.tol, options.max_iter, 1.0 if options.slow_manifold else 0.0])
        started = time.perf_counter()
        status = other.causal_bdf2(point, run.t, run.YT, run.WT, run.P, run.eta0, run.tear, run.a0, run.a1, run.a2,
                                   run.c, opts, *rows, np.zeros(3), np.zeros(2))
        return time.perf_counter() - started, status, rows

    times = {"other": [], "this": []}
    results = {}
    for _ in range(args.repeat + 1):                       # (the first of each: a warm-up)
        for side, call in (("other", call_other), ("this", call_this)):
            dt, status, rows = call()
            times[side].append(dt)
            results[side] = (status, rows)
    same = results["other"][0] == results["this"][0] and all(
        np.array_equal(a, b) for a, b in zip(results["other"][1], results["this"][1]))
    best = {s: min(v[1:]) for s, v in times.items()}
    median = {s: statistics.median(v[1:]) for s, v in times.items()}
    lines = ["# The compiled zero-dynamics kernel against another revision's, one process", "",
             f"`python bench/bench_zd_kernel_against.py --other-kernel {args.other_kernel} --repeat {args.repeat}` "
             f"on {platform.machine()}, {os.cpu_count()} cores (shared: load average "
             f"{', '.join(f'{v:.1f}' for v in os.getloadavg())} at the end), Python {platform.python_version()}, "
             f"numpy {np.__version__}, numba {__import__('numba').__version__}.", "",
             "The flexible powertrain's inverse over NEDC (0.1-s grid, smooth:a=2, p_i(0) = 9000 Pa): "
             f"{run.t.shape[0]} grid points; the two kernels called in turn with the same arguments.", "",
             "| kernel | best [ms] | median [ms] |", "|---|---:|---:|",
             f"| other ({args.other_kernel}) | {best['other'] * 1e3:.1f} | {median['other'] * 1e3:.1f} |",
             f"| this ({Path(sys.modules[this.py_func.__module__].__file__)}) | {best['this'] * 1e3:.1f} | "
             f"{median['this'] * 1e3:.1f} |", "",
             f"Ratio this/other: {best['this'] / best['other']:.3f} (best), "
             f"{median['this'] / median['other']:.3f} (median). Status and η, x, u bit-identical: "
             f"{'yes' if same else 'NO'}.", ""]
    Path(args.out).write_text("\n".join(lines))
    print("\n".join(lines))
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
