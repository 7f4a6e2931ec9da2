"""Forward simulation: the scipy path (LSODA) against the compiled integrator (numba), one run.

    python bench/bench_forward.py [--repeat 3] [--no-cold] [--no-rumoca]

Cases (NEDC on its 0.1-s grid, the cycle's gear schedule): the basic powertrain over the whole
cycle and the flexible powertrain over its first 200 s, each with a given throttle (the inverse
run's A_eff, smooth:a=5, clipped to the input limits) and with the PID driver (kp=8e-5, ki=1e-6)
from rest. Methods: LSODA (the scipy path), compiled (DOPRI5 switching to RODAS4),
compiled:rodas4 and compiled:dopri5, each at rtol 1e-6 and 1e-3 (atol the default:
rtol·max(|x0|, nominal)·1e-2). Wall time is the best of --repeat runs after compilation; "error"
is the largest over the states of max_t |x − x_ref| / max_t |x_ref|, x_ref from compiled:rodas4
at rtol 1e-10 (tests/fastode check it against LSODA at 1e-9). Also: the cold compile of the
kernel and of a model's functions in a fresh process with an empty numba cache, and the same
from the cache; and, when rumoca is installed, rumoca's forward run of FlexPowertrain.mdl with
constant inputs over 1180 s against ours. Prints a table and writes bench/results/forward.md.
"""
from __future__ import annotations

import argparse
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mdlsim.compiler.pipeline import load  # noqa: E402
from mdlsim.stdlib.cycles import load_cycle  # noqa: E402
from mdlsim.stdlib.drivers import PIDDriver  # noqa: E402
from mdlsim.stdlib.simulation import known_inputs, run_cycle, time_grid  # noqa: E402
from mdlsim.stdlib.runtime import SimulationError  # noqa: E402

METHODS = [("LSODA", 1e-6), ("LSODA", 1e-3),
           ("compiled", 1e-6), ("compiled", 1e-3),
           ("compiled:rodas4", 1e-6), ("compiled:rodas4", 1e-3),
           ("compiled:dopri5", 1e-6), ("compiled:dopri5", 1e-3)]


def given_throttle(name: str, t_end: float | None):
    inv = load(ROOT / "models" / f"{name}.mdl", "inverse")
    fw = load(ROOT / "models" / f"{name}.mdl", "forward")
    run = run_cycle(inv, "NEDC", "smooth:a=5", t_end=t_end)
    u = np.clip(run.result.u, *fw.INPUT_LIMITS["A_eff"])
    return fw, run.result.t, u, run.known, run.result.x[:, 0].copy()


def pid_case(name: str, t_end: float | None):
    fw = load(ROOT / "models" / f"{name}.mdl", "forward")
    cyc = load_cycle("NEDC")
    t = time_grid(cyc, 0.1, t_end)
    x0 = np.array(fw.initial_state(), dtype=float)
    x0[fw.STATES.index("v")] = cyc.speed(t[0])
    return fw, t, PIDDriver(8e-5, 1e-6, cycle=cyc), known_inputs(fw, cyc, t), x0


def timed(fw, t, u, w, x0, method, rtol, repeat):
    best, res = np.inf, None
    for _ in range(repeat):
        started = time.perf_counter()
        res = fw.simulate(t, u, x0=x0, w=w, rtol=rtol, method=method)
        best = min(best, time.perf_counter() - started)
    return best, res


def rel_error(x, ref) -> float:
    return float(np.max(np.max(np.abs(x - ref), axis=1) / np.maximum(np.max(np.abs(ref), axis=1), 1e-300)))


def cold_compile() -> list[tuple[str, float]]:
    """Import of the kernel and the compile of a model's functions, in fresh processes, first with
    an empty numba cache (NUMBA_CACHE_DIR a new folder), then from that cache."""
    code = (
        "import time, sys\n"
        f"sys.path.insert(0, {str(ROOT)!r})\n"
        "t0 = time.perf_counter(); import numba; t1 = time.perf_counter()\n"
        "from mdlsim.stdlib.runtime import forward_compiled\n"
        "forward_compiled.kernel(); t2 = time.perf_counter()\n"
        "from mdlsim.compiler.pipeline import load\n"
        f"m = load({str(ROOT / 'models' / 'BasicPowertrainFlat.mdl')!r}, 'forward'); t3 = time.perf_counter()\n"
        "forward_compiled.compile_module(m); t4 = time.perf_counter()\n"
        "from mdlsim.compiler.pipeline import generate\nfrom mdlsim.stdlib.runtime import import_text\n"
        f"text = generate({str(ROOT / 'models' / 'BasicPowertrainFlat.mdl')!r}, 'forward')[0]\n"
        "m2 = import_text(text, 'bf_nofile'); t5 = time.perf_counter()\n"
        "forward_compiled.compile_module(m2); t6 = time.perf_counter()\n"
        "print(t1 - t0, t2 - t1, t4 - t3, t6 - t5)\n")
    out = []
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ("empty numba cache", "from numba's cache"):
            started = time.perf_counter()
            proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
            if proc.returncode != 0:
                raise RuntimeError(proc.stderr)
            imp, kern, model, nofile = (float(v) for v in proc.stdout.split())
            out.append((label, imp, kern, model, nofile, time.perf_counter() - started))
    return out


def rumoca_side_by_side(repeat: int):
    """rumoca's forward run of models/FlexPowertrain.mdl (inputs bound to constants in a wrapper
    model, as tests/models/test_md_rumoca.py does) and ours, 1180 s on a 0.1-s grid."""
    try:
        import rumoca
    except ImportError:
        return None
    name, values = "FlexPowertrain", {"A_eff": 6e-5, "gear": 2}
    root = Path(tempfile.mkdtemp())
    try:
        lib = ROOT / "stdlib" / "Powertrain"
        for f in lib.rglob("*.mdl"):
            target = root / f.relative_to(lib.parent).with_suffix(".mo")
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(f, target)
        src = (ROOT / "models" / f"{name}.mdl").read_text()
        src = src.replace(f"model {name}", f"model {name}Bound", 1).replace(f"end {name};", f"end {name}Bound;")
        src = re.sub(r"\s*annotation\(inverse\([^;]*\);", "", src)
        src = src.replace("equation\n", "equation\n" + "".join(f"  {k} = {v!r};\n" for k, v in values.items()), 1)
        for k in values:
            src = re.sub(rf"input (Real|Integer) {k}\(", rf"\1 {k}(", src)
        session = rumoca.Session(roots=[str(root)])
        model = session.loads(src, model=f"{name}Bound", filename=str(root / f"{name}Bound.mo"))
        rows = []
        fw = load(ROOT / "models" / f"{name}.mdl", "forward")
        t = np.round(np.arange(11801) * 0.1, 10)
        u = np.full((1, t.size), values["A_eff"])
        w = {"gear": float(values["gear"])}
        fw.simulate(t, u, w=w, method="compiled")                 # compile (or load) first
        for rtol in (1e-6, 1e-3):
            best = np.inf
            for _ in range(repeat):
                started = time.perf_counter()
                run = model.simulate(t=1180.0, dt=0.1, config=rumoca.SimConfig(rtol=rtol, atol=rtol * 1e-2))
                best = min(best, time.perf_counter() - started)
            v_rumoca = float(np.asarray(run.to_dict()["data"]["v"])[-1])
            ours_t, ours = timed(fw, t, u, w, None, "compiled", rtol, repeat)
            lsoda_t, lsoda = timed(fw, t, u, w, None, "LSODA", rtol, 1)
            rows.append((rtol, best, v_rumoca, ours_t, float(ours.x[0, -1]), ours.stats["steps"],
                         lsoda_t, float(lsoda.x[0, -1])))
        return rows
    except Exception as exc:                                  # rumoca is a moving target
        return f"rumoca failed: {type(exc).__name__}: {str(exc).splitlines()[0]}"
    finally:
        shutil.rmtree(root, ignore_errors=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-cold", action="store_true", help="skip the cold-compile measurement (~1 min)")
    ap.add_argument("--no-rumoca", action="store_true")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "forward.md"))
    args = ap.parse_args(argv)

    cases = [("basic", "given throttle", "NEDC 1180 s", lambda: given_throttle("BasicPowertrainFlat", None)),
             ("basic", "PID driver", "NEDC 1180 s", lambda: pid_case("BasicPowertrainFlat", None)),
             ("flexible", "given throttle", "NEDC 0-200 s", lambda: given_throttle("FlexPowertrainFlat", 200.0)),
             ("flexible", "PID driver", "NEDC 0-200 s", lambda: pid_case("FlexPowertrainFlat", 200.0))]
    rows, compile_times, failures = [], {}, []
    for model, inp, span, make in cases:
        fw, t, u, w, x0 = make()
        first = fw.simulate(t, u, x0=x0, w=w, rtol=1e-6, method="compiled")       # compile (or load)
        compile_times[model] = compile_times.get(model, first.stats["compile_time"])
        ref = fw.simulate(t, u, x0=x0, w=w, rtol=1e-10, method="compiled:rodas4")
        for method, rtol in METHODS:
            try:
                wall, res = timed(fw, t, u, w, x0, method, rtol, args.repeat)
            except SimulationError as err:         # reported in the table, not a crash of the benchmark
                failures.append((model, inp, span, method, rtol, str(err)))
                print(f"{model:8s} {inp:14s} {method:16s} {rtol:7.0e} failed: {err}", flush=True)
                continue
            st = res.stats
            rows.append((model, inp, span, method, rtol, wall, st["steps"], st["rhs_evaluations"],
                         st.get("rejected_steps", ""), st["events"], rel_error(res.x, ref.x)))
            print(f"{model:8s} {inp:14s} {method:16s} {rtol:7.0e} {wall * 1e3:10.1f} ms {st['steps']:7d} steps "
                  f"{st['rhs_evaluations']:8d} rhs  error {rows[-1][-1]:.1e}", flush=True)

    cold = None if args.no_cold else cold_compile()
    rumo = None if args.no_rumoca else rumoca_side_by_side(args.repeat)

    lines = ["# Forward simulation: scipy (LSODA) and the compiled integrator", "",
             f"`python bench/bench_forward.py --repeat {args.repeat}` on {platform.machine()}, "
             f"{os.cpu_count()} cores (shared: load average {', '.join(f'{v:.1f}' for v in os.getloadavg())} "
             f"at the end), Python {platform.python_version()}, numpy {np.__version__}"
             + (f", numba {__import__('numba').__version__}" if _has_numba() else "") + ".",
             "",
             "Wall time: best of the repeats, after compilation, of `module.simulate(t, u, x0, w, rtol, method)`"
             " (the whole call: the integration and the outputs on the grid). Steps: accepted steps; rhs: "
             "evaluations of the model's x′ (with the driver's); error: largest over the states of "
             "max_t |x − x_ref| / max_t |x_ref| against compiled:rodas4 at rtol 1e-10.", "",
             "| model | input | span | method | rtol | wall [ms] | steps | rhs evaluations | rejected | events | "
             "error | speed-up vs LSODA |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    base = {(r[0], r[1], r[4]): r[5] for r in rows if r[3] == "LSODA"}
    for r in rows:
        key = (r[0], r[1], r[4])
        speed = f"{base[key] / r[5]:.0f}×" if key in base else "-"
        lines.append(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]} | {r[4]:.0e} | {r[5] * 1e3:.1f} | {r[6]} | {r[7]} | "
                     f"{r[8]} | {r[9]} | {r[10]:.1e} | {speed} |")
    for model, inp, span, method, rtol, message in failures:
        lines.append(f"| {model} | {inp} | {span} | {method} | {rtol:.0e} | failed | | | | | | |")
    if failures:
        lines += ["", "Failed runs (the solver's error as the user sees it):", ""]
        lines += [f"- {m}, {i}, {meth} at rtol {r:.0e}: {msg}" for m, i, _, meth, r, msg in failures]
    lines += ["", "Compile time in this process (first `method=\"compiled\"` call: the model's functions, "
              "and once the kernel; both loaded from numba's on-disk cache when it has them): "
              + ", ".join(f"{k} {v:.2f} s" for k, v in compile_times.items()) + "."]
    if cold:
        lines += ["", "Fresh processes with NUMBA_CACHE_DIR set to a new folder (first: empty; second: what the "
                  "first left there):", "",
                  "| numba cache | import numba [s] | kernel [s] | BasicPowertrainFlat's functions, module "
                  "from `load` (a file in the mdlsim cache) [s] | the same, module from `import_text` without a "
                  "file (numba cannot cache it) [s] | process [s] |",
                  "|---|---|---|---|---|---|"]
        for label, imp, kern, model, nofile, proc in cold:
            lines.append(f"| {label} | {imp:.2f} | {kern:.2f} | {model:.2f} | {nofile:.2f} | {proc:.1f} |")
    if isinstance(rumo, list):
        lines += ["", "rumoca side by side: `models/FlexPowertrain.mdl` (the composed model, 4 states) with "
                  "A_eff = 6e-5 and gear = 2 bound in a wrapper model (rumoca takes no input signals), "
                  "1180 s, 0.1-s grid, best of the repeats; ours: the same file, method=\"compiled\":", "",
                  "| rtol | rumoca [ms] | rumoca v(1180) | compiled [ms] | compiled v(1180) | compiled steps | "
                  "LSODA [ms] | LSODA v(1180) |",
                  "|---|---|---|---|---|---|---|---|"]
        for rtol, rt, rv, ot, ov, os_, lt, lv in rumo:
            lines.append(f"| {rtol:.0e} | {rt * 1e3:.1f} | {rv:.6g} | {ot * 1e3:.1f} | {ov:.6g} | {os_} | "
                         f"{lt * 1e3:.0f} | {lv:.6g} |")
    elif isinstance(rumo, str):
        lines += ["", rumo]
    text = "\n".join(lines) + "\n"
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(text)
    print()
    print(text)
    return 0


def _has_numba() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


if __name__ == "__main__":
    raise SystemExit(main())
