"""The compiled kernels of this checkout against another checkout's, in one run: speed and results.

    python bench/bench_kernels_against.py --against-python OTHER_VENV/bin/python [--repeat 5] [--rounds 2]

``--against-python``: an interpreter whose ``mdlsim`` is the other checkout (an editable install of
it); this script's own interpreter is this one. Each runs this script as a child (``--child``), the
two taking turns ``--rounds`` times, so that both see the machine alike. A child runs:

* the forward integrator (``compiled``, ``compiled:rodas4``, ``compiled:dopri5`` at rtol 1e-6 and
  1e-3) on the cases of bench/bench_forward.py (the basic and the flexible powertrain over NEDC,
  given throttle and PID driver) and on every shipped model in ``models/`` (the powertrains with
  the inverse run's throttle over the first 60 s of NEDC, the Diesel engines from their operating
  point with the inputs varied around it over 5 s);
* the compiled zero dynamics (BDF2 step by step) of the flexible powertrain over NEDC, from the
  slow manifold and from a given p_i(0).

Per case the best wall time of ``--repeat`` calls over all rounds (the whole ``simulate`` call,
and the kernel's own: ``integration_time`` of the forward runs, the call of ``causal_bdf2``), the
ratio this/other, and whether the trajectories (states, inputs, outputs, η) are bit-identical;
where not, the largest difference relative to each row's size. Writes a markdown table (``--out``).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
METHODS = [("compiled", 1e-6), ("compiled", 1e-3), ("compiled:rodas4", 1e-6), ("compiled:rodas4", 1e-3),
           ("compiled:dopri5", 1e-6), ("compiled:dopri5", 1e-3)]
#: the span of the shipped models' identity runs [s]
SHIPPED_SPAN = 60.0
DIESEL_SPAN = 5.0


def _given_throttle(load, run_cycle, name: str, t_end):
    inv = load(ROOT / "models" / f"{name}.mdl", "inverse")
    fw = load(ROOT / "models" / f"{name}.mdl", "forward")
    run = run_cycle(inv, "NEDC", "smooth:a=5", t_end=t_end)
    u = np.clip(run.result.u, *fw.INPUT_LIMITS[fw.INPUTS[0]])
    return fw, run.result.t, u, run.known, run.result.x[:, 0].copy()


def _pid(load, name: str, t_end):
    from mdlsim.stdlib.cycles import load_cycle
    from mdlsim.stdlib.drivers import PIDDriver
    from mdlsim.stdlib.simulation import known_inputs, time_grid
    fw = load(ROOT / "models" / f"{name}.mdl", "forward")
    cyc = load_cycle("NEDC")
    t = time_grid(cyc, 0.1, t_end)
    x0 = np.array(fw.initial_state(), dtype=float)
    x0[fw.STATES.index("v")] = cyc.speed(t[0])
    return fw, t, PIDDriver(8e-5, 1e-6, cycle=cyc), known_inputs(fw, cyc, t), x0


def _diesel(load, name: str):
    fw = load(ROOT / "models" / f"{name}.mdl", "forward")
    t = np.round(np.arange(0.0, DIESEL_SPAN + 1e-9, 0.01), 10)
    u0 = np.asarray(fw.INPUT_START, dtype=float).reshape(-1, 1)
    u = u0 * (1.0 + 0.2 * np.sin(2.0 * t)[None, :])
    return fw, t, u, None, None


def forward_cases(load, run_cycle) -> list:
    """(name, timed, setup) of every forward case."""
    cases = [("bench basic given throttle NEDC", True,
              lambda: _given_throttle(load, run_cycle, "BasicPowertrainFlat", None)),
             ("bench basic PID NEDC", True, lambda: _pid(load, "BasicPowertrainFlat", None)),
             ("bench flexible given throttle 200 s", True,
              lambda: _given_throttle(load, run_cycle, "FlexPowertrainFlat", 200.0)),
             ("bench flexible PID 200 s", True, lambda: _pid(load, "FlexPowertrainFlat", 200.0))]
    for path in sorted((ROOT / "models").glob("*.mdl")):
        name = path.stem
        if name.startswith("Diesel"):
            cases.append((f"{name} around its operating point {DIESEL_SPAN:g} s", False,
                          lambda name=name: _diesel(load, name)))
        else:
            cases.append((f"{name} given throttle {SHIPPED_SPAN:g} s", False,
                          lambda name=name: _given_throttle(load, run_cycle, name, SHIPPED_SPAN)))
            cases.append((f"{name} PID {SHIPPED_SPAN:g} s", False, lambda name=name: _pid(load, name, SHIPPED_SPAN)))
    return cases


def child(out: Path, repeat: int, only: str) -> dict:
    """Run every case (of ``only``: forward, zero-dynamics, all) ``repeat`` times; the trajectories
    into ``out`` (npz), the timings returned."""
    from mdlsim.compiler.pipeline import load
    from mdlsim.stdlib.runtime import SimulationError
    from mdlsim.stdlib.simulation import run_cycle
    import mdlsim.stdlib.runtime as runtime
    arrays, timings = {}, {"runtime": str(Path(runtime.__file__).parent)}
    for case, timed, setup in forward_cases(load, run_cycle) if only != "zero-dynamics" else ():
        try:
            fw, t, u, w, x0 = setup()
            fw.simulate(t, u, x0=x0, w=w, rtol=1e-6, method="compiled")         # compile (or load)
        except Exception as exc:                 # (a model this case does not fit)
            print(f"{case}: skipped ({type(exc).__name__}: {exc})", file=sys.stderr)
            continue
        for method, rtol in METHODS:
            key = f"{case} | {method} | {rtol:g}"
            best, best_kernel = np.inf, np.inf
            try:
                for _ in range(repeat if timed else 1):
                    started = time.perf_counter()
                    res = fw.simulate(t, u, x0=x0, w=w, rtol=rtol, method=method)
                    best = min(best, time.perf_counter() - started)
                    best_kernel = min(best_kernel, res.stats.get("integration_time", np.nan))
            except SimulationError as exc:       # (a failed run is left out of the table; stderr names it)
                print(f"{key}: {exc}", file=sys.stderr)
                continue
            st = res.stats
            timings[key] = {"wall": best, "kernel": best_kernel, "timed": timed, "method": st["method"],
                            "steps": st.get("steps"), "rhs": st.get("rhs_evaluations"), "events": st.get("events")}
            arrays[key + " | x"], arrays[key + " | u"], arrays[key + " | y"] = res.x, res.u, res.y
    if only != "forward":
        _zero_dynamics(repeat, timings, arrays)
    np.savez(out, **arrays)
    return timings


def _zero_dynamics(repeat: int, timings: dict, arrays: dict) -> None:
    """The compiled BDF2 of the flexible powertrain's inverse over NEDC (0.1-s grid, smooth:a=2)."""
    from mdlsim.compiler.pipeline import load
    from mdlsim.stdlib.runtime import inverse_compiled
    from mdlsim.stdlib.simulation import _driver, as_cycle, known_inputs, reference, time_grid
    mod = load(ROOT / "models" / "FlexPowertrain.mdl", "inverse")
    cyc = as_cycle("NEDC")
    t = time_grid(cyc, 0.1, None)
    Y, w = reference(mod, cyc, t, _driver("smooth:a=2", "inverse")), known_inputs(mod, cyc, t, None, "auto")
    inverse_compiled.use_compiled_inverse(mod, True)
    k = inverse_compiled._zd_kernel()
    kernel, spent = k.causal_bdf2, []

    def timed_kernel(*args):
        started = time.perf_counter()
        status = kernel(*args)
        spent.append(time.perf_counter() - started)
        return status

    k.causal_bdf2 = timed_kernel                  # (the kernel's own time, as integration_time)
    for eta0 in (None, [9000.0]):
        key = f"FlexPowertrain inverse NEDC, eta0 {eta0} | compiled BDF2 | -"
        mod.simulate(t, Y, w=w, eta0=eta0)
        best = np.inf
        spent.clear()
        for _ in range(repeat):
            started = time.perf_counter()
            res = mod.simulate(t, Y, w=w, eta0=eta0)
            best = min(best, time.perf_counter() - started)
        timings[key] = {"wall": best, "kernel": min(spent), "timed": True, "method": res.stats["method"],
                        "steps": res.stats.get("iterations"), "rhs": res.stats.get("evaluations"), "events": None}
        for part in ("eta", "x", "u", "y"):
            arrays[f"{key} | {part}"] = getattr(res, part)


def _difference(a: np.ndarray, b: np.ndarray) -> float:
    """Largest |a − b| relative to each row's largest |b|."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    if a.shape != b.shape:
        return np.inf
    scale = np.maximum(np.max(np.abs(b), axis=-1, keepdims=True), 1e-300)
    return float(np.max(np.abs(a - b) / scale)) if a.size else 0.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against-python", help="the other checkout's interpreter")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "kernels_against.md"))
    ap.add_argument("--only", choices=("forward", "zero-dynamics", "all"), default="all")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(Path(args.child), args.repeat, args.only)))
        return 0
    runs = {"other": [], "this": []}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for side, python in (("other", args.against_python), ("this", sys.executable)):
                npz = Path(tmp) / f"{side}{r}.npz"
                proc = subprocess.run([python, __file__, "--child", str(npz), "--repeat", str(args.repeat),
                                       "--only", args.only],
                                      capture_output=True, text=True, cwd=tmp)
                if proc.returncode != 0:
                    raise RuntimeError(f"{side}: {proc.stderr}")
                timings = json.loads(proc.stdout.strip().splitlines()[-1])
                with np.load(npz) as data:
                    runs[side].append((timings, {k: data[k] for k in data.files}))
                print(f"round {r + 1} {side}: {timings['runtime']}", flush=True)
    write(args, runs)
    return 0


def write(args, runs) -> None:
    """The table: per case the best over the rounds on both sides, the ratio, the identity."""
    other_t, other_a = runs["other"][0]
    this_t, this_a = runs["this"][0]
    # every round of one side gives the same numbers (the kernel is deterministic)
    stable = all(np.array_equal(a[k], runs[s][0][1][k]) for s in runs for _, a in runs[s] for k in a)
    keys = [k for k in this_t if k != "runtime" and k in other_t]
    lines = ["# The compiled kernels: this checkout against another, one run", "",
             f"`python bench/bench_kernels_against.py --against-python {args.against_python} --repeat {args.repeat} "
             f"--rounds {args.rounds} --only {args.only}` on {platform.machine()}, {os.cpu_count()} cores "
             f"(shared: load average {', '.join(f'{v:.1f}' for v in os.getloadavg())} at the end), "
             f"Python {platform.python_version()}, numpy {np.__version__}.", "",
             f"other: `{other_t['runtime']}`; this: `{this_t['runtime']}`. The two took turns, "
             f"{args.rounds} rounds of {args.repeat} repeats each (the shipped models' runs: one call per round). "
             "Wall: the whole `simulate` call; kernel: the kernel's own time (the forward runs' `integration_time`, "
             "the call of `causal_bdf2`); both the best "
             "over all rounds. Identical: states, inputs, outputs (and η) bit for bit; otherwise the largest "
             "difference relative to each row's size. Steps: accepted steps (forward), Newton iterations (BDF2).",
             f"Every round of each side gave bit-identical arrays: {'yes' if stable else 'NO'}.", "",
             "| case | method | rtol | steps | other wall [ms] | this wall [ms] | ratio | other kernel [ms] | "
             "this kernel [ms] | ratio | identical |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    ratios, kratios, same_all = [], [], True
    for key in keys:
        case, method, rtol = key.split(" | ")
        o, t = other_t[key], this_t[key]
        wo = min(run[0][key]["wall"] for run in runs["other"])
        wt = min(run[0][key]["wall"] for run in runs["this"])
        ko = min(run[0][key]["kernel"] for run in runs["other"])
        kt = min(run[0][key]["kernel"] for run in runs["this"])
        parts = [k for k in this_a if k.startswith(key + " | ")]
        same = all(np.array_equal(this_a[k], other_a[k]) for k in parts) and o["steps"] == t["steps"]
        same_all &= same
        diff = "yes" if same else f"no: {max(_difference(this_a[k], other_a[k]) for k in parts):.1e}"
        if t["timed"]:
            ratios.append(wt / wo)
            if np.isfinite(kt) and np.isfinite(ko):
                kratios.append(kt / ko)
        kcols = (f"{ko * 1e3:.1f} | {kt * 1e3:.1f} | {kt / ko:.2f}" if np.isfinite(kt) and np.isfinite(ko)
                 else " | | ")
        lines.append(f"| {case} | {method} | {rtol} | {t['steps']} | {wo * 1e3:.1f} | {wt * 1e3:.1f} | "
                     f"{wt / wo:.2f} | {kcols} | {diff} |")
    geo = float(np.exp(np.mean(np.log(ratios)))) if ratios else np.nan
    kgeo = float(np.exp(np.mean(np.log(kratios)))) if kratios else np.nan
    lines += ["", f"Timed cases (the forward bench's and the zero dynamics'): geometric mean of this/other "
              f"{geo:.3f} (wall), {kgeo:.3f} (kernel), over {len(ratios)} and {len(kratios)} cases. "
              f"All trajectories bit-identical: {'yes' if same_all else 'no'}.", ""]
    Path(args.out).write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    sys.exit(main())
