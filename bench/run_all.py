"""Every benchmark of issue 7 in one process, one run, one machine: writes bench/results/latest.md
(and prints it), plus bench/results/fastsim.md and bench/results/rumoca.md from the same run.

    python bench/run_all.py [--full] [--repeat N] [--out bench/results/latest.md]

What it measures, in this order (the headline targets first, while the process is fresh):

1. the headline targets: the basic powertrain's inverse on NEDC's 0.1-s grid (and its ratio to
   the forward run with the PID driver, scipy LSODA and the compiled integrator), the flexible
   powertrain's inverse on NEDC, the diesel inverse with five Picard iterations, the 3125-run
   gear-ratio sweep (bench/bench_sweep.py's space and driver), the forward basic powertrain against
   rumoca (bench/bench_rumoca.py) and the per-cycle inverse against FASTSim (bench/bench_fastsim.py);
2. compile times of every shipped model, forward and inverse: cold (an empty MDLSIM_CACHE in a
   temporary folder, a fresh interpreter per compile) and cached (a fresh interpreter on the filled
   cache, and in this process with the module read back from the disk cache);
3. the Table 7.1 analogue with docs/experiments/table_7_1.py's drivers, gear schedules and start
   states (per model and cycle: wall time and steps, forward and inverse; by default one PID
   driver per model and the flexible powertrain's LSODA run over the cycle's first 200 s; --full:
   all three PID drivers over the whole cycles, each in a forked child with table_7_1's time limit);
4. the other benchmarks as subprocesses writing into a temporary folder (parse, smoothing,
   forward, and the sweep benchmark: --quick --no-dask by default, its defaults with --full),
   their result pages included;
5. a cProfile of every missed target (top entries by own time) and what would reach it.

The machine is shared (2 cores): every figure is the best of N runs with the median beside it,
comparisons are ratios measured in the same process, and the load average is recorded before
and after each section.
"""
from __future__ import annotations

import argparse
import cProfile
import json
import os
import platform
import pstats
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "bench"
EXPERIMENTS = ROOT / "docs" / "experiments"
for p in (str(ROOT), str(BENCH), str(EXPERIMENTS)):
    if p not in sys.path:
        sys.path.insert(0, p)

from mdlsim.compiler import cache as module_cache  # noqa: E402
from mdlsim.compiler import pipeline  # noqa: E402
from mdlsim.compiler.pipeline import load  # noqa: E402
from mdlsim.stdlib.cycles import load_cycle  # noqa: E402
from mdlsim.stdlib.drivers import PIDDriver  # noqa: E402
from mdlsim.stdlib.simulation import _driver, known_inputs, reference, run_cycle, time_grid  # noqa: E402

MODELS = ROOT / "models"
SHIPPED = sorted(p.stem for p in MODELS.glob("*.mdl"))
MODES = ("forward", "inverse")

T_BASIC_INV = 2e-3          # s, basic inverse NEDC 0.1 s
RATIO_FWD_INV = 1000.0      # forward PID / inverse
T_FLEX_INV = 50e-3          # s
T_DIESEL_INV = 0.5          # s, five Picard iterations
T_SWEEP = 10.0              # s
RATIO_RUMOCA = 3.0          # ours / rumoca at most
T_COMPILE_COLD, T_COMPILE_CACHED = 5.0, 0.2


# ============================================================================ helpers

def loadavg() -> tuple[float, float, float]:
    try:
        return os.getloadavg()
    except OSError:                                  # pragma: no cover
        return (float("nan"),) * 3


def cpu_time() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def timed(fn, repeat: int, warmup: int = 1):
    """(last result, list of wall times) of ``repeat`` calls after ``warmup`` calls."""
    out = None
    for _ in range(warmup):
        out = fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, times


def best(times) -> float:
    return min(times) if times else float("nan")


def med(times) -> float:
    return statistics.median(times) if times else float("nan")


def ms(x) -> str:
    return "" if x is None or x != x else f"{1e3 * x:.2f}"


def sec(x, spec=".3g") -> str:
    return "" if x is None or x != x else format(x, spec)


def table(header, rows) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(out)


def short_error(exc: BaseException, n: int = 240) -> str:
    return f"{type(exc).__name__}: {' '.join(str(exc).split())[:n]}"


def machine() -> dict:
    cpu, cores_per_socket, sockets = platform.processor() or platform.machine(), None, set()
    flags = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, val = line.partition(":")
            key, val = key.strip(), val.strip()
            if key == "model name":
                cpu = val
            elif key == "cpu cores":
                cores_per_socket = int(val)
            elif key == "physical id":
                sockets.add(val)
            elif key == "cpu MHz" and not flags:
                flags = f"{float(val):.0f} MHz"
    except OSError:
        pass
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:                           # pragma: no cover
        affinity = os.cpu_count()
    versions = {}
    for mod in ("numpy", "scipy", "sympy", "numba", "fastsim", "rumoca"):
        try:
            m = __import__(mod)
            versions[mod] = getattr(m, "__version__", None) or (m.version() if hasattr(m, "version") else "?")
        except Exception:
            versions[mod] = "not installed"
    try:
        mem = next(line.split()[1] for line in Path("/proc/meminfo").read_text().splitlines()
                   if line.startswith("MemTotal"))
        mem = f"{int(mem) / 2**20:.1f} GiB"
    except Exception:
        mem = "?"
    return {"cpu": cpu, "clock": flags, "logical": os.cpu_count(), "usable": affinity,
            "cores": cores_per_socket * max(len(sockets), 1) if cores_per_socket else None,
            "memory": mem, "system": f"{platform.system()} {platform.release()}",
            "python": platform.python_version(), "versions": versions}


def git_commit() -> str:
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=all", "--", "compiler", "stdlib",
                                "dsl", "models", "bench", "docs/experiments"],
                               cwd=ROOT, capture_output=True, text=True).stdout.split("\n")
        dirty = [d[3:] for d in dirty if d.strip() and not d[3:].startswith("bench/results")]
        return head + (f" with uncommitted changes in {', '.join(sorted(dirty))}" if dirty else "")
    except Exception:                                # pragma: no cover
        return "unknown"


class Report:
    """The targets and the sections of latest.md, and the load average along the way."""

    def __init__(self):
        self.targets: list[dict] = []
        self.sections: list[tuple[str, str]] = []
        self.loads: list[tuple[str, tuple, tuple, float]] = []
        self.profiles: dict[str, object] = {}

    def target(self, name, figure, goal, met, detail="", profile=None, remedy="", skip=()):
        self.targets.append({"name": name, "figure": figure, "goal": goal, "met": met, "detail": detail,
                             "profile": profile, "remedy": remedy, "skip": skip})
        print(f"  target {name}: {figure} (target {goal}): {'met' if met else 'MISSED' if met is not None else 'n/a'}",
              flush=True)

    def section(self, title, text):
        self.sections.append((title, text))


def section_timer(report: Report, name: str):
    class _T:
        def __enter__(self):
            self.l0, self.t0 = loadavg(), time.perf_counter()
            print(f"== {name} (load {self.l0[0]:.2f})", flush=True)
            return self

        def __exit__(self, *exc):
            report.loads.append((name, self.l0, loadavg(), time.perf_counter() - self.t0))
    return _T()


def _where(file: str, line: int, fn_name: str) -> str:
    f = file
    cache = str(module_cache.cache_dir()) + os.sep
    if f.startswith(cache):
        f = "<generated>/" + f[len(cache):].split("-", 1)[0][:8] + ".py"
    elif f.startswith(str(ROOT) + os.sep):
        f = f[len(str(ROOT)) + 1:]
    elif "site-packages" in f:
        f = f.split("site-packages" + os.sep, 1)[1]
    return f"{f}:{line}({fn_name})"


def profile_of(fn, top: int = 12) -> tuple[str, list[tuple[str, float]]]:
    """cProfile of ``fn()``: the top entries by own time, and the project's own functions
    (compiler/, dsl/, stdlib/, generated modules) by cumulative time. Returns the text and the
    project entries [(function, cumulative s)]."""
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    try:
        fn()
    finally:
        prof.disable()
    wall = time.perf_counter() - t0
    st = pstats.Stats(prof)
    total = sum(v[2] for v in st.stats.values())
    rows = sorted(st.stats.items(), key=lambda kv: -kv[1][2])[:top]
    lines = [f"profiled wall time {wall:.3f} s (under cProfile), "
             f"{total:.3f} s of own time in {len(st.stats)} functions",
             "", "by own time:", f"{'calls':>9} {'own s':>8} {'own %':>6} {'cum s':>8}  function"]
    for (file, line, fn_name), (cc, nc, tt, ct, _) in rows:
        lines.append(f"{nc:>9} {tt:>8.3f} {100 * tt / max(total, 1e-12):>5.1f}% {ct:>8.3f}  "
                     f"{_where(file, line, fn_name)}")
    own = []
    for (file, line, fn_name), (cc, nc, tt, ct, _) in st.stats.items():
        rel = _where(file, line, fn_name)
        if rel.startswith(("compiler/", "dsl/", "stdlib/", "<generated>")) and fn_name not in ("<module>",):
            own.append((rel, ct, nc))
    own.sort(key=lambda r: -r[1])
    lines += ["", "the project's functions by cumulative time:", f"{'calls':>9} {'cum s':>8} {'cum %':>6}  function"]
    lines += [f"{nc:>9} {ct:>8.3f} {100 * ct / max(total, 1e-12):>5.1f}%  {rel}" for rel, ct, nc in own[:top]]
    return "\n".join(lines), [(rel, ct) for rel, ct, _ in own]


def top_entries(entries, skip=(), n: int = 4) -> str:
    """'f (1.2 s), g (0.8 s)' from a profile's project entries, leaving out wrappers in ``skip``."""
    picked = [(f, c) for f, c in entries if not any(k in f for k in skip)][:n]
    return ", ".join(f"`{f}` ({c:.2f} s)" for f, c in picked)


# ============================================================================ 1. headline targets

def inverse_pass(mod, cycle: str = "NEDC", driver: str = "smooth:a=2", dt: float = 0.1, n: int = 1):
    """What run_cycle's wall time covers for an inverse module (smoothing + simulate), ``n`` times:
    the function to profile (the gear schedule and the summary metrics are outside that time)."""
    cyc = load_cycle(cycle)
    t = time_grid(cyc, dt)
    drv = _driver(driver, "inverse")
    w = known_inputs(mod, cyc, t)

    def run():
        for _ in range(n):
            mod.simulate(t, reference(mod, cyc, t, drv), w=w)
    return run


INV_SKIP = ("(simulate)", "(simulate_inverse)", "(evaluate)", "(run)")
INV_REMEDY = ("The largest entries of our code by cumulative time: {top}. With the NumPy passes (the default "
              "for one run) the generated expressions of the inverse (_inputs, _states, _outputs) are each a "
              "chain of temporaries over the 11 801 points; the compiled flavour (numba: _inverse_n and "
              "_outputs_grid_n, one loop each) leaves the per-point arithmetic (about 90 ns a point here, a "
              "third of it the engine speed's power), the smoothing (about 0.5 ms: the kernel aligned to the "
              "cycle's kinks) and the call's checks and result assembly (about 0.3 ms).")


def basic_inverse(report: Report, repeat: int) -> dict:
    inv = load(MODELS / "BasicPowertrain.mdl", "inverse")
    flat = load(MODELS / "BasicPowertrainFlat.mdl", "inverse")
    fw = load(MODELS / "BasicPowertrain.mdl", "forward")
    out = {}
    for label, mod in (("BasicPowertrain", inv), ("BasicPowertrainFlat", flat)):
        runs, calls = timed(lambda: run_cycle(mod, "NEDC", "smooth:a=2", dt=0.1), repeat, warmup=2)
        walls = []
        for _ in range(repeat):
            walls.append(run_cycle(mod, "NEDC", "smooth:a=2", dt=0.1).summary.wall_time)
        cyc = load_cycle("NEDC")
        t = time_grid(cyc, 0.1)
        drv = _driver("smooth:a=2", "inverse")
        Y = reference(mod, cyc, t, drv)
        w = known_inputs(mod, cyc, t)
        _, sim = timed(lambda: mod.simulate(t, Y, w=w), repeat, warmup=1)
        _, ref = timed(lambda: drv.reference(cyc, t, 2), repeat, warmup=1)
        out[label] = {"call": calls, "wall": walls, "simulate": sim, "reference": ref, "n": t.size,
                      "steps": runs.summary.steps}
    # the same runs on the compiled loop of the algebraic inverse (numba: what sweeps and
    # CycleObjective run; a plain run_cycle keeps the NumPy passes)
    from mdlsim.stdlib.runtime import use_compiled_inverse
    use_compiled_inverse(inv, True)
    try:
        run_cycle(inv, "NEDC", "smooth:a=2", dt=0.1)                      # compile (or load) the loop
        walls_c = [run_cycle(inv, "NEDC", "smooth:a=2", dt=0.1).summary.wall_time for _ in range(repeat)]
        _, sim_c = timed(lambda: inv.simulate(t, Y, w=w), repeat, warmup=1)
        method_c = inv.simulate(t, Y, w=w).stats["method"]
    finally:
        use_compiled_inverse(inv, False)
    out["compiled"] = {"wall": walls_c, "simulate": sim_c, "method": method_c}
    # the forward run with the PID driver (Table 7.2's second basic driver, brake-free), same process
    from table_7_1 import PIDS, U_MIN_FREE
    kp, ki = PIDS["Basic"][1]
    pid = PIDDriver(kp=kp, ki=ki, u_min=U_MIN_FREE)
    fwd = {}
    for method, n, warm in (("LSODA", 3, 0), ("compiled", max(3, repeat // 4), 1)):
        try:
            r, tt = timed(lambda: run_cycle(fw, "NEDC", driver=pid, method=method), n, warmup=warm)
            fwd[method] = {"times": tt, "steps": r.summary.steps, "method": r.result.stats.get("method"),
                           "rms": r.summary.tracking_rms}
        except Exception as exc:
            fwd[method] = {"times": [], "error": short_error(exc)}
    out["forward"] = fwd
    out["pid"] = (kp, ki)
    b = out["BasicPowertrain"]
    fig = best(b["wall"])
    inv_profile = inverse_pass(inv, n=50)
    c = out["compiled"]
    figc = best(c["wall"])
    report.target("basic powertrain, inverse, NEDC, 0.1-s grid, compiled loop (numba, as sweeps run it)",
                  f"{ms(figc)} ms (median {ms(med(c['wall']))} ms)", "< 2 ms", figc < T_BASIC_INV,
                  detail=(f"run_cycle(inv, 'NEDC', 'smooth:a=2').summary.wall_time (smoothing + simulate) with "
                          f"mdlsim.stdlib.use_compiled_inverse(inv) ({c['method']}), best of {repeat}; "
                          f"simulate alone {ms(best(c['simulate']))} ms"),
                  profile=inv_profile, remedy=INV_REMEDY, skip=INV_SKIP)
    report.target("basic powertrain, inverse, NEDC, 0.1-s grid (NumPy passes, the default)",
                  f"{ms(fig)} ms (median {ms(med(b['wall']))} ms)",
                  "< 2 ms", fig < T_BASIC_INV,
                  detail=(f"run_cycle(inv, 'NEDC', 'smooth:a=2').summary.wall_time (smoothing + simulate), "
                          f"best of {repeat}; simulate alone {ms(best(b['simulate']))} ms, "
                          f"smoothing alone {ms(best(b['reference']))} ms, "
                          f"the whole run_cycle call with the summary {ms(best(b['call']))} ms; "
                          f"BasicPowertrainFlat {ms(best(out['BasicPowertrainFlat']['wall']))} ms"),
                  profile=inv_profile,
                  remedy=INV_REMEDY, skip=INV_SKIP)
    for method, f in fwd.items():
        if not f.get("times"):
            report.target(f"inverse ≥ 1000× faster than forward with the PID driver ({method})", "forward failed",
                          "≥ 1000×", False, detail=f.get("error", ""))
            continue
        ratio = best(f["times"]) / fig
        name = ("inverse ≥ 1000× faster than forward with the PID driver "
                f"({'scipy LSODA, the default' if method == 'LSODA' else 'compiled integrator'})")
        report.target(name, f"{ratio:,.0f}× ({sec(best(f['times']))} s / {ms(fig)} ms)", "≥ 1000×",
                      ratio >= RATIO_FWD_INV,
                      detail=(f"forward: run_cycle(fw, 'NEDC', PIDDriver(kp={kp:g}, ki={ki:g}, u_min={U_MIN_FREE:g}), "
                              f"method='{method}'), best of {len(f['times'])} (all: "
                              f"{', '.join(sec(x) for x in f['times'])} s), "
                              f"{f['steps']} steps ({f['method'] or 'LSODA'}), "
                              f"tracking RMS {f['rms']:.3f} m/s; a ratio of two best-of-N wall times on shared "
                              "cores: compare with the same forward run in the Table 7.1 section"),
                      profile=inv_profile, skip=INV_SKIP,
                      remedy=(f"The forward run takes {sec(best(f['times']))} s, so 1000× needs the inverse at "
                              f"{ms(best(f['times']) / RATIO_FWD_INV)} ms instead of {ms(fig)} ms"
                              + (" (the compiled forward run is what got faster: the ratio is not a cost to cut "
                                 "in the forward direction)" if method != "LSODA" else "")
                              + ". The profile is the inverse run's (smoothing + simulate, 50 runs). " + INV_REMEDY))
    return out


def flex_inverse(report: Report, repeat: int) -> dict:
    from mdlsim.stdlib.runtime import use_compiled_inverse
    inv = load(MODELS / "FlexPowertrain.mdl", "inverse")
    n = max(3, repeat // 4)
    _, calls = timed(lambda: run_cycle(inv, "NEDC", "smooth:a=2"), n, warmup=1)
    walls = [run_cycle(inv, "NEDC", "smooth:a=2").summary.wall_time for _ in range(n)]
    r = run_cycle(inv, "NEDC", "smooth:a=2")
    # the compiled flavour (numba: BDF2 step by step), as sweeps and CycleObjective run it
    use_compiled_inverse(inv, True)
    try:
        first = time.perf_counter()
        rc = run_cycle(inv, "NEDC", "smooth:a=2")                         # compile (or load) it
        first = time.perf_counter() - first
        walls_c = [run_cycle(inv, "NEDC", "smooth:a=2").summary.wall_time for _ in range(repeat)]
        profile_c = inverse_pass(inv, n=20)
    finally:
        use_compiled_inverse(inv, False)
    agree = max(float(np.max(np.abs(a - b_) / np.max(np.abs(b_), axis=-1, keepdims=True)))
                for a, b_ in ((rc.result.x, r.result.x), (rc.result.u, r.result.u)))
    fig_c = best(walls_c)
    st = rc.result.stats
    report.target("flexible powertrain, inverse, NEDC, compiled BDF2 (numba, as sweeps run it)",
                  f"{ms(fig_c)} ms (median {ms(med(walls_c))} ms)", "< 50 ms", fig_c < T_FLEX_INV,
                  detail=(f"run_cycle(inv, 'NEDC', 'smooth:a=2').summary.wall_time with "
                          f"mdlsim.stdlib.use_compiled_inverse(inv), best of {len(walls_c)}; {st.get('method')}: "
                          f"{rc.summary.steps} grid points, {st.get('iterations')} Newton iterations, "
                          f"{st.get('evaluations')} point evaluations, {st.get('jacobians')} Jacobians; x and u "
                          f"agree with the NumPy solver's to {agree:.1e} (relative); the first call in this process "
                          f"(numba compile or cache load) {sec(first)} s"),
                  profile=profile_c, skip=INV_SKIP,
                  remedy="Largest entries of our code by cumulative time: {top}.")
    fig = best(walls)
    report.target("flexible powertrain, inverse, NEDC (NumPy passes, the default)",
                  f"{ms(fig)} ms (median {ms(med(walls))} ms)", "< 50 ms",
                  fig < T_FLEX_INV,
                  detail=(f"run_cycle(inv, 'NEDC', 'smooth:a=2').summary.wall_time, best of {len(walls)}; "
                          f"{r.result.stats.get('method')}, {r.summary.steps} grid points"),
                  profile=inverse_pass(inv, n=5),
                  skip=INV_SKIP,
                  remedy=("Largest entries of our code by cumulative time: {top}. "
                          "The zero dynamics η = p_i is integrated by BDF2 with Newton iterations over the whole "
                          "grid at once; each iteration evaluates ψ⁻¹ (the generated _psi1/_states), the "
                          "zero-dynamics Jacobian and batched small linear solves on all 11 801 points. The "
                          "compiled flavour (the row above) runs the same BDF2 step by step in machine code."))
    return {"wall": walls, "call": calls, "compiled": walls_c}


def diesel(report: Report, repeat: int) -> dict:
    import sec_7_5 as D
    from mdlsim.stdlib.runtime import simulate_inverse
    dinv, dfw = load(MODELS / "DieselEGRVGT.mdl", "inverse"), load(MODELS / "DieselEGRVGT.mdl", "forward")
    t = np.round(np.arange(0.0, D.T_END + D.DT / 2, D.DT), 10)
    Y = D.trajectories(t, 1.0)
    out = {}
    for its in (1, 5):
        r, tt = timed(lambda: simulate_inverse(dinv, t, Y, iterations=its), max(3, repeat // 4), warmup=1)
        out[its] = {"times": tt, "steps": r.stats.get("steps"), "result": r}
    r5 = out[5]["result"]
    rows = {}
    for label, kw in (("LSODA rtol 1e-9", {"method": "LSODA", "rtol": 1e-9}),
                      ("LSODA rtol 1e-6", {"method": "LSODA", "rtol": 1e-6}),
                      ("compiled rtol 1e-6", {"method": "compiled", "rtol": 1e-6})):
        try:
            rf, tt = timed(lambda: dfw.simulate(t, np.asarray(r5.u), x0=np.asarray(r5.x)[:, 0], **kw), 2, warmup=1)
            rows[label] = {"times": tt, "steps": rf.stats.get("steps"), "method": rf.stats.get("method")}
        except Exception as exc:
            rows[label] = {"times": [], "error": short_error(exc)}
    out["forward"] = rows
    out["n"] = t.size
    fig = best(out[5]["times"])
    report.target("diesel, inverse, five Picard iterations", f"{sec(fig)} s (median {sec(med(out[5]['times']))} s)",
                  "< 0.5 s", fig < T_DIESEL_INV,
                  detail=(f"simulate_inverse(..., iterations=5) on section 7.5's 10-s trajectory, {t.size} points "
                          f"(0.01 s), best of {len(out[5]['times'])}; one iteration {sec(best(out[1]['times']))} s"),
                  profile=lambda: simulate_inverse(dinv, t, Y, iterations=5),
                  remedy=("Each Picard iteration is a non-causal integration of the zero dynamics over the grid "
                          "plus a full evaluation of the inverse; compiling that loop or stopping at the "
                          "iteration where the change falls below the tolerance would reach it."))
    return out


def sweep_target(report: Report, repeat: int) -> dict:
    import bench_sweep as S
    from mdlsim.stdlib.sweep import sweep
    module = load(MODELS / "BasicPowertrainFlat.mdl", "inverse")
    space = S.gear_space(module, 0.10, 5)
    # warm-up: a sweep large enough (COMPILED_SETS) that the sweep's instance of the module has its
    # compiled loop (numba; loaded from numba's disk cache in the forked workers)
    sweep(module, "NEDC", S.gear_space(module, 0.10, 3), driver=S.DRIVER, progress=False)
    serial, forked, same = [], [], True
    for _ in range(repeat):       # one process, then two forked worker processes, alternately
        c0, t0 = cpu_time(), time.perf_counter()
        res = sweep(module, "NEDC", space, driver=S.DRIVER, progress=False)
        serial.append((time.perf_counter() - t0, cpu_time() - c0, res.info))
        t0 = time.perf_counter()
        res2 = sweep(module, "NEDC", space, driver=S.DRIVER, progress=False, processes=True, workers=2)
        forked.append((time.perf_counter() - t0, None, res2.info))
        same = same and all(np.array_equal(res[c], res2[c], equal_nan=True) for c in res.names)
    wall1 = min(r[0] for r in serial)
    wall2 = min(r[0] for r in forked)
    info = min(serial)[2]
    small = S.gear_space(module, 0.10, 3)
    profile = lambda: sweep(module, "NEDC", small, driver=S.DRIVER, workers=1, progress=False)  # noqa: E731
    common = (f"mdlsim.stdlib.sweep.sweep(BasicPowertrainFlat inverse, 'NEDC', bench_sweep.gear_space(±10 %, 5), "
              f"driver='{S.DRIVER}'), best of {repeat}: chunk {info.get('chunk')}")
    report.target(f"{len(space)}-run gear-ratio sweep, local backend, two forked processes (`processes=True`)",
                  f"{wall2:.2f} s (median {med([r[0] for r in forked]):.2f} s)", "< 10 s", wall2 < T_SWEEP,
                  detail=(f"{common}, processes=True, workers=2 (one per core), {1e3 * wall2 / len(space):.2f} ms "
                          f"of wall per set; rows bit-identical to the one-process run: {same}"),
                  profile=profile,
                  remedy=("Each worker runs the chunks as the one-process sweep does; the profile (243 sets, "
                          "one process) shows where a set's time goes: the generated inverse expressions "
                          "and the per-set metrics."))
    report.target(f"{len(space)}-run gear-ratio sweep, local backend, one process",
                  f"{wall1:.2f} s (median {med([r[0] for r in serial]):.2f} s)", "< 10 s", wall1 < T_SWEEP,
                  detail=(f"{common}, 1 thread, {1e3 * wall1 / len(space):.2f} ms per set; CPU "
                          f"{min(serial)[1]:.2f} s"),
                  profile=profile,
                  remedy=("The sweep is 3125 inverse evaluations of about the cost of the basic inverse above "
                          "in one process; 10 s needs 3.2 ms per set. The profile (243 sets) shows where it "
                          "goes: the generated inverse expressions and the per-set metrics; the two cores "
                          "together (processes=True, above) or a fused (numba) inverse would reach it."))
    return {"reps": serial, "forked": forked, "n": len(space)}


def rumoca_target(report: Report, repeat: int) -> dict | None:
    try:
        import rumoca  # noqa: F401
    except ImportError:
        report.target("forward basic powertrain within 3× of rumoca", "rumoca not installed", "≤ 3×", None)
        return None
    import bench_rumoca as R
    res = R.measure(repeat=repeat, lsoda_repeat=2)
    b = R.basic_ratio(res)
    lsoda_profile = R.lsoda_run(300.0)
    for q in b["rows"]:
        report.target("forward basic powertrain (given inputs) within 3× of rumoca "
                      f"({q['method'].removeprefix('mdlsim ')})",
                      f"{q['ratio']:.2f}× ({q['ours_ms']:.1f} ms vs rumoca {q['rumoca_ms']:.1f} ms)", "≤ 3×",
                      q["ratio"] <= RATIO_RUMOCA,
                      detail=("BasicPowertrainIndex1 (the flat file with the index-2 equation differentiated by hand; "
                              "rumoca reports the shipped basic powertrains structurally singular), "
                              "1180 s, 0.1-s grid"),
                      profile=lsoda_profile if "LSODA" in q["method"] else None,
                      skip=("(simulate)", "(simulate_forward)"),
                      remedy=("Profile: the LSODA run over the first 300 s. What limits us: " + R.limits_text(res)
                              + " The compiled integrator meets the target; making it the default where numba is "
                              "installed would too.") if q["ratio"] > RATIO_RUMOCA else "")
    return res


def fastsim_target(report: Report, repeat: int) -> dict | None:
    try:
        import fastsim  # noqa: F401
    except ImportError:
        report.target("per-cycle inverse faster than FASTSim", "fastsim not installed", "faster", None)
        return None
    import bench_fastsim as F
    res = F.measure(repeat)
    for q in res["ratios"]:
        ok = q["ratio"] > 1 if q["ratio"] == q["ratio"] else False
        report.target(f"per-cycle inverse faster than FASTSim ({q['cycle']}, our grid {q['dt']:g} s)",
                      (f"FASTSim {q['fastsim_ms']:.2f} ms / ours {q['ours_ms']:.2f} ms = {q['ratio']:.1f}×"
                       if q["ratio"] == q["ratio"] else "our run failed"), "> 1×", ok,
                      detail="best of the repeats, whole calls (SimDrive + run(); run_cycle)",
                      remedy="" if ok else "See the basic inverse's profile: the same pass over the grid.")
    return res


# ============================================================================ 2. compile times

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
from mdlsim.compiler.pipeline import load
t1 = time.perf_counter()
import numpy
t2 = time.perf_counter()
try:
    if len(sys.argv) > 3:
        import cProfile, io, pstats
        prof = cProfile.Profile()
        prof.enable()
        load(sys.argv[1], sys.argv[2])
        prof.disable()
        prof.dump_stats(sys.argv[3])
    else:
        load(sys.argv[1], sys.argv[2])
    err = None
except Exception as exc:
    err = f"{type(exc).__name__}: {exc}"
t3 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "numpy": t2 - t1, "load": t3 - t2, "error": err}))
"""


def _child(path: Path, mode: str, cache: str, stats_file: str | None = None) -> dict:
    env = dict(os.environ, MDLSIM_CACHE=cache,
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", CHILD, str(path), mode] + ([stats_file] if stats_file else []),
                         capture_output=True, text=True, env=env, cwd=ROOT, timeout=600)
    wall = time.perf_counter() - t0
    try:
        out = json.loads(res.stdout.strip().splitlines()[-1])
    except Exception:
        out = {"import": float("nan"), "numpy": float("nan"), "load": float("nan"),
               "error": (res.stderr or res.stdout)[-300:]}
    out["process"] = wall
    return out


def compile_times(report: Report, cold_repeat: int, cached_repeat: int) -> dict:
    rows, data = [], {}
    worst_cold, worst_cached = (0.0, ""), (0.0, "")
    for name in SHIPPED:
        path = MODELS / f"{name}.mdl"
        for mode in MODES:
            cold, cached, inproc = [], [], []
            error = None
            with tempfile.TemporaryDirectory(prefix="mdlsim-cold-") as cache:
                for k in range(cold_repeat):
                    shutil.rmtree(cache)
                    os.mkdir(cache)
                    cold.append(_child(path, mode, cache))
                for _ in range(cached_repeat):
                    cached.append(_child(path, mode, cache))
                old = os.environ.get("MDLSIM_CACHE")
                os.environ["MDLSIM_CACHE"] = cache
                try:
                    for _ in range(cached_repeat + 2):
                        for key in [k for k in module_cache._MODULES if k.startswith(cache)]:
                            del module_cache._MODULES[key]
                        t0 = time.perf_counter()
                        load(path, mode)
                        inproc.append(time.perf_counter() - t0)
                    t0 = time.perf_counter()
                    load(path, mode)
                    memo = time.perf_counter() - t0
                except Exception as exc:
                    error = short_error(exc)
                    memo = float("nan")
                finally:
                    if old is None:
                        os.environ.pop("MDLSIM_CACHE", None)
                    else:
                        os.environ["MDLSIM_CACHE"] = old
                    for key in [k for k in module_cache._MODULES if k.startswith(cache)]:
                        del module_cache._MODULES[key]
            error = error or next((c["error"] for c in cold + cached if c.get("error")), None)
            c_load = [c["load"] for c in cold]
            k_load = [c["load"] for c in cached]
            k_strict = [c["load"] + c["numpy"] for c in cached]
            data[(name, mode)] = {"cold": cold, "cached": cached, "inproc": inproc, "memo": memo, "error": error,
                                  "path": path}
            if best(c_load) > worst_cold[0]:
                worst_cold = (best(c_load), f"{name} {mode}")
            if best(k_strict) > worst_cached[0]:
                worst_cached = (best(k_strict), f"{name} {mode}")
            rows.append([name, mode, sec(best(c_load)), sec(med(c_load)), sec(best([c["process"] for c in cold])),
                         ms(best(k_strict)), ms(med(k_strict)), ms(best(k_load)),
                         ms(best([c["numpy"] for c in cached])),
                         ms(best([c["import"] for c in cached])),
                         sec(best([c["process"] for c in cached])), ms(best(inproc)), ms(med(inproc)),
                         f"{1e6 * memo:.0f} µs" if memo == memo else "",
                         "failed: " + error if error else ""])
            print(f"  {name} {mode}: cold {best(c_load):.2f} s, cached {1e3 * best(k_strict):.1f} ms (fresh process), "
                  f"{1e3 * best(inproc):.1f} ms (in process)", flush=True)
    failed = [f"{n} {m}" for (n, m), d in data.items() if d["error"]]
    slow_cold = [f"{n} {m} {best([c['load'] for c in d['cold']]):.1f} s" for (n, m), d in data.items()
                 if best([c["load"] for c in d["cold"]]) >= T_COMPILE_COLD]
    report.target("compile of each shipped model, cold", f"worst {worst_cold[0]:.2f} s ({worst_cold[1]})", "< 5 s",
                  worst_cold[0] < T_COMPILE_COLD and not failed,
                  detail=f"parse → module written, fresh interpreter, empty cache; best of {cold_repeat}"
                         + (f"; failed: {', '.join(failed)}" if failed else ""),
                  profile=(lambda: _profile_cold(worst_cold[1])) if worst_cold[0] >= T_COMPILE_COLD else None,
                  skip=("pipeline.py", "cache.py"),
                  remedy=lambda entries: cold_remedy(entries, slow_cold))
    np_import = best([c["numpy"] for d in data.values() for c in d["cached"]])
    worst_wo = max(best([c["load"] for c in d["cached"]]) for d in data.values())
    report.target("compile of each shipped model, from the cache",
                  f"worst {1e3 * worst_cached[0]:.0f} ms ({worst_cached[1]})",
                  "< 0.2 s", worst_cached[0] < T_COMPILE_CACHED,
                  detail=(f"load() in a fresh interpreter on the filled cache, best of {cached_repeat}, including the "
                          f"import of NumPy the generated module triggers (timed apart: {1e3 * np_import:.0f} ms at "
                          f"best; the load without it, worst over the models, {1e3 * worst_wo:.0f} ms); in this "
                          "process (NumPy loaded) at most "
                          f"{1e3 * max(best(d['inproc']) for d in data.values()):.0f} ms"),
                  profile=(_profile_cached(worst_cached[1]) if worst_cached[0] >= T_COMPILE_CACHED else None),
                  skip=("(load)", "(lookup)"),
                  remedy=("In a fresh interpreter the cached load is mostly imports: NumPy (which any NumPy "
                          "program pays once), stdlib's runtime, and `importlib.metadata.version('mdlsim')` in "
                          "`compiler_version()` for the cache key (it scans the installed distributions); then "
                          "hashing the compiler's sources and the model's files and exec'ing the module. Largest "
                          "entries of our code: {top}. A version constant instead of the metadata lookup and an "
                          "mtime-keyed index of the hashes would bring the part we control well under the target; "
                          "the NumPy import stays."))
    text = (f"Every shipped model, both modes. Cold: `load(path, mode)` (parse → flatten → … → module written) in a "
            f"fresh interpreter with `MDLSIM_CACHE` set to an empty temporary folder, best/median of {cold_repeat}; "
            f"'process' is the interpreter's whole life (start, imports, compile, exit). Cached, fresh process: the "
            f"same call in a new interpreter on the filled cache (best/median of {cached_repeat}), including the "
            f"import of NumPy that the generated module triggers (the child imports NumPy just before the load to "
            f"time it apart); `import mdlsim.compiler.pipeline` is not included. Cached, in process: "
            f"this process, the module "
            f"dropped from the in-memory table and read back from the disk cache (best/median of {cached_repeat + 2}); "
            f"'memo' is a repeated `load` served from memory. Forward modules' numba functions are compiled "
            f"lazily at the first compiled run, not here (bench/results/forward.md measures them).\n\n"
            + table(["model", "mode", "cold [s]", "cold median [s]", "cold process [s]", "cached [ms]",
                     "cached median [ms]", "cached without NumPy's import [ms]", "NumPy import [ms]",
                     "import mdlsim.compiler.pipeline [ms]", "cached process [s]", "in process [ms]",
                     "in process median [ms]", "memo", "note"], rows))
    report.section("Compile times", text)
    return data


def cold_remedy(entries, slow) -> str:
    """What would bring the slowest cold compiles under 5 s, from the profile's project entries."""
    cum = {}
    for f, c in entries:
        name = f.rsplit("(", 1)[-1].rstrip(")")
        cum[name] = max(cum.get(name, 0.0), c)
    total = cum.get("load", 0.0) or max(cum.values(), default=0.0)
    out = [f"Over 5 s: {', '.join(slow) or 'none'}. The compiler's largest entries by cumulative time in the "
           "profile of the slowest: {top}; the own-time list shows that the time is spent inside SymPy."]
    if total and cum.get("cse_lines", 0) > 0.25 * total:
        out.append(f"Common-subexpression elimination in code generation (`cse_lines`, "
                   f"{100 * cum['cse_lines'] / total:.0f} % of the compile; sympy.cse on the inverse's matrices) "
                   "is the first thing to cut: one cse over all of a module's expressions instead of one per "
                   "matrix, or a cheaper CSE on the already-structured matrices.")
    if total and cum.get("invert", 0) > 0.15 * total:
        out.append(f"The inversion (`invert`, {100 * cum['invert'] / total:.0f} %) substitutes the operating point "
                   "into symbolic matrices (`_smooth_at`, `_evaluate`); evaluating them numerically "
                   "(lambdify once, then call) would take a fraction of that.")
    return " ".join(out)


def _profile_cached(label: str):
    """The cached load of ``label`` ('Model mode') profiled in a fresh interpreter (this process has
    everything imported already): (text, project entries), as profile_of returns. The child does
    not import NumPy before the load here, so its import shows."""
    name, mode = label.split()
    path = MODELS / f"{name}.mdl"
    with tempfile.TemporaryDirectory(prefix="mdlsim-prof-") as cache:
        _child(path, mode, cache)                                   # fill the cache
        stats = os.path.join(cache, "load.prof")
        child = CHILD.replace("import numpy\n", "")
        env = dict(os.environ, MDLSIM_CACHE=cache, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        subprocess.run([sys.executable, "-c", child, str(path), mode, stats], capture_output=True, text=True,
                       env=env, cwd=ROOT, timeout=600, check=True)
        st = pstats.Stats(stats)
        total = max(v[3] for v in st.stats.values())
        rows = sorted(st.stats.items(), key=lambda kv: -kv[1][3])[:16]
        lines = [f"a fresh interpreter's cached load of {label} under cProfile: {total:.3f} s", "",
                 "by cumulative time:", f"{'calls':>9} {'own s':>8} {'cum s':>8}  function"]
        lines += [f"{nc:>9} {tt:>8.3f} {ct:>8.3f}  {_where(f, ln, fn)}" for (f, ln, fn), (cc, nc, tt, ct, _) in rows]
        own = sorted(((_where(f, ln, fn), ct) for (f, ln, fn), (cc, nc, tt, ct, _) in st.stats.items()
                      if _where(f, ln, fn).startswith(("compiler/", "dsl/", "stdlib/"))), key=lambda r: -r[1])
        return "\n".join(lines), own


def _profile_cold(label: str):
    name, mode = label.split()
    with tempfile.TemporaryDirectory() as cache:
        old = os.environ.get("MDLSIM_CACHE")
        os.environ["MDLSIM_CACHE"] = cache
        try:
            pipeline.load(MODELS / f"{name}.mdl", mode, use_cache=False)
        finally:
            if old is None:
                os.environ.pop("MDLSIM_CACHE", None)
            else:
                os.environ["MDLSIM_CACHE"] = old


# ============================================================================ 3. Table 7.1 analogue

def _table_7_1_ratios(T, timing: dict) -> list:
    """Forward / inverse rows per model, cycle and forward method: the mean forward wall time over the
    drivers run on the whole cycle against the mean over the inverse drivers, beside the thesis' means
    (``timing``: (model, cycle, direction, method) -> wall times)."""
    ratios = []
    for short in T.MODELS:
        for cyc in T.CYCLES:
            inv_t = np.nanmean(timing.get((short, cyc, "inverse", "inverse"), [np.nan]))
            th_f = np.mean([T.THESIS[(short, n, cyc)][0] for n in (1, 2, 3)])
            th_i = np.mean([T.THESIS[(short, n, cyc)][0] for n in (4, 5, 6)])
            for method in ("LSODA", "compiled"):
                f = timing.get((short, cyc, "forward", method))
                if not f:
                    continue
                fm = np.nanmean(f)
                ratios.append([short, cyc, method, sec(fm), sec(inv_t), sec(fm / inv_t) if fm == fm else "",
                               f"{th_f:.3g} / {th_i:.3g} = {th_f / th_i:.3g}"])
    return ratios


def _table_7_1_diesel_rows(T, d: dict) -> list:
    """The diesel rows: the inverse with 1 and 5 Picard iterations and the forward runs on its inputs,
    best and median wall time of ``d`` (the diesel section's measurements) beside the thesis'."""
    drows = [["inverse, 1 Picard iteration", sec(best(d[1]["times"])), sec(med(d[1]["times"])), d[1]["steps"],
              f"{T.THESIS_DIESEL['inverse'][0]:g} / {T.THESIS_DIESEL['inverse'][1]}"],
             ["inverse, 5 Picard iterations", sec(best(d[5]["times"])), sec(med(d[5]["times"])), d[5]["steps"], ""]]
    for label, f in d["forward"].items():
        drows.append([f"forward (the inverse's inputs), {label}", sec(best(f["times"])), sec(med(f["times"])),
                      f.get("steps", "") if f.get("times") else "failed: " + f.get("error", ""),
                      f"{T.THESIS_DIESEL['forward'][0]:g} / {T.THESIS_DIESEL['forward'][1]}"])
    return drows


def _table_7_1_inverse_rows(T, inv, short: str, cyc: str, gears: dict, repeat: int, timing: dict) -> list:
    """The inverse runs of model ``short`` on ``cyc`` with Table 7.3's drivers (best of several each):
    their table rows; each wall time is appended to ``timing`` under (short, cyc, "inverse", "inverse")."""
    rows = []
    for n, a in enumerate(T.SMOOTH, start=4):
        th = T.THESIS[(short, n, cyc)]
        try:
            walls = []
            for _ in range(max(3, repeat // 4)):
                r = run_cycle(inv, cyc, driver=f"smooth:a={a}", **gears)
                walls.append(r.summary.wall_time)
            method = str(r.result.stats.get("method", ""))
            note = (f"best of {len(walls)}, median {sec(med(walls))} s; "
                    f"tracking RMS {r.summary.tracking_rms:.3f} m/s")
            wall, steps = best(walls), r.summary.steps
        except Exception as exc:
            wall, steps, method, note = float("nan"), None, "", "failed: " + short_error(exc, 160)
        timing.setdefault((short, cyc, "inverse", "inverse"), []).append(wall)
        rows.append([f"{short} {n}", cyc, "inverse", f"a = {a}", method.split(":")[0], sec(wall),
                     steps if steps is not None else "", f"{th[0]:g} / {th[1]}", note])
        print("  ", rows[-1][:7], flush=True)
    return rows


def table_7_1(report: Report, full: bool, repeat: int, diesel_data: dict) -> None:
    import table_7_1 as T
    gear_options = getattr(T, "gear_options", lambda cycle: {})
    choose = {"Basic": (1, 2, 3), "Flex": (1, 2, 3)} if full else {"Basic": (2,), "Flex": (3,)}
    flex_t_end = None if full else 200.0
    rows, timing = [], {}
    for short, name in T.MODELS.items():
        fw, inv = load(MODELS / f"{name}.mdl", "forward"), load(MODELS / f"{name}.mdl", "inverse")
        for a in T.SMOOTH:
            run_cycle(inv, "NEDC", driver=f"smooth:a={a}", t_end=30.0)
        for cyc in T.CYCLES:
            gears = gear_options(cyc)
            try:
                x0 = T.start_state(inv, cyc) if short == "Flex" else None
            except Exception as exc:
                x0 = None
                print(f"  start state of {name} on {cyc} failed: {short_error(exc)}", flush=True)
            for n in choose[short]:
                kp, ki = T.PIDS[short][n - 1]
                th = T.THESIS[(short, n, cyc)]
                for method in ("LSODA", "compiled"):
                    t_end = flex_t_end if (short == "Flex" and method == "LSODA") else None
                    label = f"{method}" + (f", first {t_end:g} s" if t_end else "")
                    g = gears
                    if t_end and "w" in gears:            # a schedule on the whole grid, cut to the span
                        n_t = time_grid(load_cycle(cyc), 0.1, t_end).size
                        g = {"w": {k: np.asarray(v)[:n_t] for k, v in gears["w"].items()}}
                    try:
                        if full and method == "LSODA" and hasattr(T, "forward_run"):
                            o = T.forward_run(name, cyc, kp, ki, T.U_MIN_FREE, x0, gears)
                            if o[0] != "ok":
                                raise RuntimeError(f"stopped after {T.TIME_LIMIT:g} s" if o[0] == "stopped" else o[1])
                            wall, steps, note = o[1], o[2], f"tracking RMS {o[3]:.3f} m/s"
                        else:
                            r = run_cycle(fw, cyc, driver=PIDDriver(kp=kp, ki=ki, u_min=T.U_MIN_FREE), method=method,
                                          t_end=t_end, **({} if x0 is None else {"x0": x0}), **g)
                            wall, steps = r.summary.wall_time, r.summary.steps
                            note = f"tracking RMS {r.summary.tracking_rms:.3f} m/s"
                            if method == "compiled" and r.result.stats.get("compile_time"):
                                note += f"; incl. numba compile {r.result.stats['compile_time']:.2f} s"
                    except Exception as exc:
                        wall, steps, note = float("nan"), None, "failed: " + short_error(exc, 160)
                    if t_end is None:
                        timing.setdefault((short, cyc, "forward", method), []).append(wall)
                    rows.append([f"{short} {n}", cyc, "forward", f"PID Kp={kp:g}, Ki={ki:g}", label, sec(wall),
                                 steps if steps is not None else "", f"{th[0]:g} / {th[1]}", note])
                    print("  ", rows[-1][:7], flush=True)
            rows += _table_7_1_inverse_rows(T, inv, short, cyc, gears, repeat, timing)
    ratios = _table_7_1_ratios(T, timing)
    drows = _table_7_1_diesel_rows(T, diesel_data)
    scope = ("all three PID drivers of Table 7.2 over the whole cycles (LSODA runs in forked children with "
             f"table_7_1's {getattr(T, 'TIME_LIMIT', 0):g}-s limit)" if full else
             "one PID driver per model (Table 7.2's #2 for the basic, #3 for the flexible powertrain); the "
             "flexible powertrain's LSODA run covers the cycle's first 200 s only (the whole NEDC takes several "
             "minutes; `--full` runs it)")
    text = (f"With `docs/experiments/table_7_1.py`'s drivers (brake-free PID, u_min = {T.U_MIN_FREE:g} m²), "
            "gear schedules (FTP75: its later up-shifts where it defines them) and start states (the flexible "
            f"powertrain from the inverse run's state at t = 0): {scope}. Wall time is "
            "`run_cycle(...).summary.wall_time` (the simulation call; compiling excluded); inverse runs best of "
            "several. The thesis' figures (Matlab/Simulink, 2005) compare only as ratios.\n\n"
            + table(["model / #", "cycle", "direction", "driver", "method", "wall [s]", "steps", "thesis s / steps",
                     "note"], rows)
            + "\n\nDiesel engine, section 7.5's 10-s small-deviation trajectory (0.01-s grid):\n\n"
            + table(["run", "best [s]", "median [s]", "steps", "thesis s / steps"], drows)
            + "\n\nForward / inverse (mean forward over the drivers run, mean inverse over a = 1, 2, 5; "
              "full cycles only):\n\n"
            + table(["model", "cycle", "forward method", "forward [s]", "inverse [s]", "ratio", "thesis fwd / inv"],
                    ratios))
    report.section("Table 7.1 analogue", text)


# ============================================================================ 4. the other benchmarks

def sub_benchmarks(report: Report, full: bool, tmp: Path) -> None:
    runs = [("Parse", "bench_parse.py", ["--repeat", "5"], "parse.md"),
            ("Smoothing drivers", "bench_smoothing.py", ["--repeat", "10"], "smoothing.md")]
    if (BENCH / "bench_forward.py").is_file():
        runs.append(("Forward integrators", "bench_forward.py",
                     ([] if full else ["--repeat", "2", "--no-cold"]) + ["--no-rumoca"], "forward.md"))
    runs.append(("Sweep", "bench_sweep.py", [] if full else ["--quick", "--no-dask", "--repeat", "1", "--subset", "10"],
                 "sweep.md"))
    for title, script, args, page in runs:
        out = tmp / page
        cmd = [sys.executable, str(BENCH / script), *args, "--out", str(out)]
        l0, t0 = loadavg(), time.perf_counter()
        print(f"  running {' '.join(['bench/' + script, *args])}", flush=True)
        try:
            res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900)
            ok = res.returncode == 0 and out.is_file()
            err = "" if ok else (res.stderr or res.stdout)[-1500:]
        except subprocess.TimeoutExpired:
            ok, err = False, "stopped after 900 s"
        wall = time.perf_counter() - t0
        head = (f"`python bench/{script} {' '.join(args)}` as a subprocess of this run: {wall:.0f} s, load average "
                f"{l0[0]:.2f} before, {loadavg()[0]:.2f} after."
                + (" With `--quick` it sweeps 3^5 = 243 sets (its 'Target' line is about those); the 3125-run "
                   "target is measured in this process above." if "--quick" in args else "") + "\n\n")
        if ok:
            body = out.read_text(encoding="utf-8")
            body = "\n".join(("##" + line) if line.startswith("#") else line for line in body.splitlines())
            # its own first heading duplicates ours
            lines = body.splitlines()
            if lines and lines[0].startswith("###"):
                lines = lines[1:]
            report.section(f"{title} (bench/{script})", head + "\n".join(lines).strip())
        else:
            report.section(f"{title} (bench/{script})", head + "**failed**:\n\n```\n" + err + "\n```")


# ============================================================================ the page

def headline_section(report: Report, basic, flex, diesel_data, sweep_data) -> None:
    b, f = basic["BasicPowertrain"], basic["forward"]
    rows = [["BasicPowertrain inverse, run_cycle wall (smoothing + simulate)", ms(best(b["wall"])),
             ms(med(b["wall"])), len(b["wall"])],
            ["BasicPowertrain inverse, the whole run_cycle call (with the summary)", ms(best(b["call"])),
             ms(med(b["call"])), len(b["call"])],
            ["BasicPowertrain inverse, simulate alone (reference given)", ms(best(b["simulate"])),
             ms(med(b["simulate"])), len(b["simulate"])],
            ["BasicPowertrain inverse on its compiled loop (numba), run_cycle wall",
             ms(best(basic["compiled"]["wall"])), ms(med(basic["compiled"]["wall"])), len(basic["compiled"]["wall"])],
            ["BasicPowertrain inverse on its compiled loop (numba), simulate alone",
             ms(best(basic["compiled"]["simulate"])), ms(med(basic["compiled"]["simulate"])),
             len(basic["compiled"]["simulate"])],
            ["smoothing alone (smooth:a=2, orders 0-2, 11 801 points)", ms(best(b["reference"])),
             ms(med(b["reference"])), len(b["reference"])],
            ["BasicPowertrainFlat inverse, run_cycle wall", ms(best(basic["BasicPowertrainFlat"]["wall"])),
             ms(med(basic["BasicPowertrainFlat"]["wall"])), len(basic["BasicPowertrainFlat"]["wall"])]]
    kp, ki = basic["pid"]
    for method, v in f.items():
        rows.append([f"BasicPowertrain forward, PID Kp={kp:g}, Ki={ki:g}, {method}"
                     + (f" ({v['steps']} steps)" if v.get("times") else f" (failed: {v.get('error')})"),
                     ms(best(v["times"])), ms(med(v["times"])), len(v["times"])])
    rows += [["FlexPowertrain inverse, run_cycle wall", ms(best(flex["wall"])), ms(med(flex["wall"])),
              len(flex["wall"])],
             ["FlexPowertrain inverse on its compiled BDF2 (numba), run_cycle wall", ms(best(flex["compiled"])),
              ms(med(flex["compiled"])), len(flex["compiled"])],
             ["DieselEGRVGT inverse, 5 Picard iterations", ms(best(diesel_data[5]["times"])),
              ms(med(diesel_data[5]["times"])), len(diesel_data[5]["times"])],
             ["DieselEGRVGT inverse, 1 Picard iteration", ms(best(diesel_data[1]["times"])),
              ms(med(diesel_data[1]["times"])), len(diesel_data[1]["times"])]]
    reps = sweep_data["reps"]
    rows.append([f"{sweep_data['n']}-run sweep, local backend, one process (wall; CPU {min(reps)[1]:.2f} s)",
                 ms(min(r[0] for r in reps)), ms(med([r[0] for r in reps])), len(reps)])
    forked = sweep_data["forked"]
    rows.append([f"{sweep_data['n']}-run sweep, local backend, two forked processes (wall)",
                 ms(min(r[0] for r in forked)), ms(med([r[0] for r in forked])), len(forked)])
    report.section("Headline measurements", "All on NEDC's 0.1-s grid with smooth:a=2 unless said otherwise.\n\n"
                   + table(["what", "best [ms]", "median [ms]", "runs"], rows))


def render(report: Report, info: dict, args, started: float, l_before, l_after, commit: str) -> str:
    v = info["versions"]
    lines = ["# Benchmarks (issue 7): latest run", "",
             f"`python bench/run_all.py{' --full' if args.full else ''}` on "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
             f"commit {commit}; {time.perf_counter() - started:.0f} s in all.", "",
             f"**Machine**: {info['cpu']} ({info['clock']}), {info['logical']} logical CPUs"
             + (f" ({info['cores']} cores)" if info["cores"] else "") + f", {info['usable']} usable by this process, "
             f"{info['memory']}, {info['system']}; Python {info['python']}, NumPy {v['numpy']}, SciPy {v['scipy']}, "
             f"SymPy {v['sympy']}, numba {v['numba']}, FASTSim {v['fastsim']}, rumoca {v['rumoca']}.", "",
             f"**Load average** (1/5/15 min) before: {l_before[0]:.2f} / {l_before[1]:.2f} / {l_before[2]:.2f}, "
             f"after: {l_after[0]:.2f} / {l_after[1]:.2f} / {l_after[2]:.2f}. The cores are shared with other jobs: "
             + ("the machine was loaded during this run (a 1-min load above the 2 cores means other processes "
                "had CPU time we waited for), so wall times are stretched; best-of-N and same-process ratios are "
                "the robust figures." if max(l_before[0], l_after[0], *(x[1][0] for x in report.loads)) > 1.5 else
                "it was quiet during this run.") + " Per section:", "",
             table(["section", "load before", "load after", "wall [s]"],
                   [[n, f"{a[0]:.2f}", f"{b[0]:.2f}", f"{w:.0f}"] for n, a, b, w in report.loads]), "",
             "## Targets", "",
             table(["target", "measured", "goal", "verdict"],
                   [[t["name"], t["figure"], t["goal"],
                     "n/a" if t["met"] is None else ("**met**" if t["met"] else "**missed**")]
                    for t in report.targets]),
             "", "How each was measured:", ""]
    lines += [f"- {t['name']}: {t['detail']}" for t in report.targets if t["detail"]]
    lines.append("")
    for title, text in report.sections:
        lines += [f"## {title}", "", text.strip(), ""]
    missed = [t for t in report.targets if t["met"] is False]
    lines += ["## Profiles of the missed targets", ""]
    if not missed:
        lines += ["Every target was met.", ""]
    for t in missed:
        lines += [f"### {t['name']}: {t['figure']} (goal {t['goal']})", ""]
        if t.get("profile_same_as"):
            lines += [f"(the same profile as under “{t['profile_same_as']}” above)", ""]
        elif t.get("profile_text"):
            lines += ["```", t["profile_text"], "```", ""]
        elif t.get("profile_error"):
            lines += [f"(profiling failed: {t['profile_error']})", ""]
        else:
            lines += ["(no profile: the figure is a ratio of two runs profiled elsewhere on this page, "
                      "or a comparison)", ""]
        if t["remedy"]:
            lines += ["What would reach it: " + t["remedy"], ""]
    return "\n".join(lines).rstrip() + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="the whole Table 7.1 and the sub-benchmarks' defaults (long)")
    ap.add_argument("--repeat", type=int, default=20, help="repeats of the fast measurements (best and median)")
    ap.add_argument("--out", default=str(BENCH / "results" / "latest.md"))
    args = ap.parse_args(argv)
    started = time.perf_counter()
    commit = git_commit()
    info = machine()
    l_before = loadavg()
    report = Report()
    print(f"{info['cpu']}, {info['logical']} CPUs; load {l_before[0]:.2f}; commit {commit}", flush=True)

    with section_timer(report, "headline: basic inverse and forward"):
        basic = basic_inverse(report, args.repeat)
    with section_timer(report, "headline: flexible inverse"):
        flex = flex_inverse(report, args.repeat)
    with section_timer(report, "headline: diesel"):
        diesel_data = diesel(report, args.repeat)
    with section_timer(report, "headline: 3125-run sweep"):
        sweep_data = sweep_target(report, 2)
    headline_section(report, basic, flex, diesel_data, sweep_data)
    with section_timer(report, "rumoca side by side"):
        rum = rumoca_target(report, 5)
    with section_timer(report, "FASTSim side by side"):
        fs = fastsim_target(report, args.repeat)
    with section_timer(report, "compile times"):
        compile_times(report, cold_repeat=2 if args.full else 1, cached_repeat=3 if args.full else 2)
    with section_timer(report, "Table 7.1 analogue"):
        table_7_1(report, args.full, args.repeat, diesel_data)
    results = BENCH / "results"
    results.mkdir(parents=True, exist_ok=True)
    if fs is not None:
        import bench_fastsim as F
        page = F.markdown(fs)
        (results / "fastsim.md").write_text(page + f"\nMeasured by `python bench/run_all.py` (commit {commit}); "
                                            "the machine and its load average: bench/results/latest.md.\n",
                                            encoding="utf-8")
        report.section("FASTSim side by side (bench/bench_fastsim.py)", page.split("\n", 2)[2])
    if rum is not None:
        import bench_rumoca as R
        page = R.markdown(rum)
        tail = (f"\nTarget: {R.verdict_text(R.basic_ratio(rum))}.\n\nWhat limits us: {R.limits_text(rum)}\n")
        (results / "rumoca.md").write_text(page + tail + f"\nMeasured by `python bench/run_all.py` (commit {commit}); "
                                           "the machine and its load average: bench/results/latest.md.\n",
                                           encoding="utf-8")
        body = page.split("\n", 2)[2].replace("\n## ", "\n### ")
        report.section("rumoca side by side (bench/bench_rumoca.py)", body + tail)
    with section_timer(report, "sub-benchmarks (subprocesses)"):
        with tempfile.TemporaryDirectory(prefix="mdlsim-bench-") as tmp:
            sub_benchmarks(report, args.full, Path(tmp))
    with section_timer(report, "profiles of missed targets"):
        done = {}
        for t in report.targets:
            if t["met"] is False and t["profile"] is not None:
                key = id(t["profile"])
                try:
                    if key in done:
                        t["profile_same_as"], entries = done[key]
                    elif callable(t["profile"]):
                        t["profile_text"], entries = profile_of(t["profile"])
                    else:                                   # a text measured elsewhere (a subprocess)
                        t["profile_text"], entries = t["profile"]
                    done[key] = (t["name"], entries)
                    if callable(t["remedy"]):
                        t["remedy"] = t["remedy"](entries)
                    t["remedy"] = t["remedy"].replace("{top}", top_entries(entries, t.get("skip", ())))
                except Exception as exc:
                    t["profile_error"] = short_error(exc)
            if callable(t["remedy"]):
                t["remedy"] = t["remedy"]([])
            t["remedy"] = t["remedy"].replace("{top}", "(see the profile)")
    l_after = loadavg()
    text = render(report, info, args, started, l_before, l_after, commit)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    print(text)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
