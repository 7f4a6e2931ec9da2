"""Benchmark: the thesis' 5^5 = 3125-run gear-ratio sweep (section 5.3.2) of the basic powertrain on
NEDC (0.1 s grid, inverse, smooth:a=2; five values per ratio, default ±10 %).

Measures the local backend (auto chunk: the compiled loop, COMPILED_CHUNK sets per call; one set
per call as before; one thread, two threads, two forked processes), the same sweep on a dask
LocalCluster of two worker processes (with and without the cluster's start-up), n separate runs for
a subset (extrapolated to 3125), the chunk size against the throughput, and a profile of where a
run's time goes. Prints a table and writes ``bench/results/sweep.md``. Not a timed test.

    python bench/bench_sweep.py [--model models/BasicPowertrainFlat.mdl] [--quick] [--no-dask]
"""
from __future__ import annotations

import argparse
import cProfile
import os
import platform
import pstats
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mdlsim.compiler.pipeline import load  # noqa: E402
from mdlsim.stdlib.simulation import run_cycle  # noqa: E402
from mdlsim.stdlib.sweep import ParamSpace, sweep  # noqa: E402

#: issue 20: the 3125-set sweep in under 3 s wall on the two cores
TARGET_S = 3.0
DRIVER = "smooth:a=2"


def _cpu() -> float:
    """CPU seconds of this process and of its children that ended (forked sweep workers)."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime + c.ru_utime + c.ru_stime


def _timed(fn):
    c0, t0 = _cpu(), time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0, _cpu() - c0


def gear_space(module, spread: float, n: int) -> ParamSpace:
    return ParamSpace.parse([f"i[{k}]={(1 - spread) * module.PARAMETERS[f'i[{k}]']!r}:"
                             f"{(1 + spread) * module.PARAMETERS[f'i[{k}]']!r}:{n}" for k in range(1, 6)])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=str(ROOT / "models" / "BasicPowertrainFlat.mdl"))
    ap.add_argument("--spread", type=float, default=0.10, help="relative spread of the ratios (default 0.10)")
    ap.add_argument("--quick", action="store_true", help="3^5 = 243 runs instead of 5^5")
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--repeat", type=int, default=3, help="repetitions of the local sweep (best reported)")
    ap.add_argument("--subset", type=int, default=40, help="separate runs measured for the extrapolation")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "sweep.md"))
    args = ap.parse_args(argv)

    rows: list[tuple[str, str, str, str, str]] = []   # (what, runs, wall, cpu, per run)
    notes: list[str] = []
    load_before = os.getloadavg()
    (module, t_compile, _) = _timed(lambda: load(args.model, "inverse"))
    space = gear_space(module, args.spread, 3 if args.quick else 5)
    n = len(space)
    print(f"{module.MODEL}: {n} gear-ratio sets on NEDC, dt 0.1 s, inverse, {DRIVER}; "
          f"load average {load_before[0]:.2f} on {os.cpu_count()} CPUs", flush=True)

    def add(what, runs, wall, cpu, extra=""):
        rows.append((what, str(runs), f"{wall:.2f}", f"{cpu:.2f}" if cpu is not None else "-",
                     f"{1e3 * wall / runs:.3f}" + extra))
        print(f"  {what:<58} {runs:>5}  wall {wall:8.2f} s  cpu {cpu if cpu is not None else float('nan'):7.2f} s"
              f"  {1e3 * wall / runs:8.3f} ms/run{extra}", flush=True)

    # warm-up: the cycle's smoothing tables, the probe that sizes the chunks, thread-local modules
    sweep(module, "NEDC", gear_space(module, 0.10, 3), driver=DRIVER, progress=False)   # (compiles the loop)

    # ---- local backend, default settings (auto chunk, one thread): best of --repeat
    reps = [_timed(lambda: sweep(module, "NEDC", space, driver=DRIVER, progress=False)) for _ in range(args.repeat)]
    res, wall, cpu = min(reps, key=lambda r: r[1])
    add(f"local, auto chunk ({res.info['chunk']}), {res.info['workers']} thread, best of {args.repeat}", n, wall, cpu)
    if args.repeat > 1:
        notes.append("local backend, auto chunk, one thread, all repetitions: "
                     + ", ".join(f"{w:.2f} s wall / {c:.2f} s cpu" for _, w, c in reps))
    local_cpu, local_info = cpu, res.info
    best = res.top(1)
    # ---- one set per call (the compiled loop as before the chunks of several sets)
    res0, wall0, cpu0 = _timed(lambda: sweep(module, "NEDC", space, driver=DRIVER, chunk=1, progress=False))
    add("local, chunk 1 (one set per call), 1 thread", n, wall0, cpu0)
    same0 = all(np.array_equal(res[c], res0[c]) for c in res.columns if c != "wall_time_s")
    notes.append(f"auto chunk ({res.info['chunk']}) and chunk 1 give bit-identical rows: {same0}")
    # ---- the two cores: two threads (the compiled loop is nogil), two forked processes (start-up included)
    two = [(f"1 thread, auto chunk ({res.info['chunk']})", wall, cpu)]     # (the target: the best of all)
    for what, kw in (("2 threads", {"workers": 2}), ("2 forked processes, start-up included",
                                                     {"workers": 2, "processes": True})):
        reps2 = [_timed(lambda: sweep(module, "NEDC", space, driver=DRIVER, progress=False, **kw))
                 for _ in range(args.repeat)]
        res1, wall1, cpu1 = min(reps2, key=lambda r: r[1])
        add(f"local, auto chunk ({res1.info['chunk']}), {what}, best of {args.repeat}", n, wall1, cpu1)
        same = all(np.array_equal(res[c], res1[c]) for c in res.columns if c != "wall_time_s")
        notes.append(f"{what}: rows bit-identical to one thread's: {same}; all repetitions: "
                     + ", ".join(f"{w:.2f} s wall / {c:.2f} s cpu" for _, w, c in reps2))
        two.append((what, wall1, cpu1))

    # ---- the chunk size against the throughput (a subset of 625 sets, one thread)
    sub = ParamSpace.parse([(ax.name, ax.values) for ax in space.axes[:4]], {"i[5]": space.axes[4].values[2]})
    scan = []
    for chunk in (1, 2, 4, 16, 64, 256):
        r, w, c = _timed(lambda: sweep(module, "NEDC", sub, driver=DRIVER, chunk=chunk, workers=1, progress=False))
        scan.append((chunk, len(sub), w, c))
        print(f"    chunk {chunk:4d}: {1e3 * w / len(sub):.3f} ms/run wall, {1e3 * c / len(sub):.3f} ms/run cpu",
              flush=True)

    # ---- dask: LocalCluster of 2 worker processes, with and without its start-up
    if not args.no_dask:
        try:
            from dask import distributed
        except ImportError:
            notes.append("dask not installed: pip install 'mdlsim[dask]'")
        else:
            chunk = local_info["chunk"]
            rd, wd, cd = _timed(lambda: sweep(module, "NEDC", space, driver=DRIVER, chunk=chunk, backend="dask",
                                              progress=False))
            add("dask, LocalCluster 2 processes, incl. start-up", n, wd, None)
            t0 = time.perf_counter()
            from mdlsim.stdlib.sweep.backends import local_cluster   # the cluster sweep(backend="dask") starts
            with local_cluster(distributed, 2) as cluster, distributed.Client(cluster) as client:
                start = time.perf_counter() - t0
                sweep(module, "NEDC", ["i[1]=13,13.1"], driver=DRIVER, chunk=chunk, backend="dask",
                      scheduler=client, progress=False)               # workers import the module
                w0 = sum(client.run(_cpu).values())
                rd2, wd2, _ = _timed(lambda: sweep(module, "NEDC", space, driver=DRIVER, chunk=chunk,
                                                   backend="dask", scheduler=client, progress=False))
                wcpu = sum(client.run(_cpu).values()) - w0
            add("dask, running cluster (start-up excluded; cpu: the workers')", n, wd2, wcpu)
            ident = all(np.array_equal(rd[c], res[c]) and np.array_equal(rd2[c], res[c])
                        for c in res.columns if c != "wall_time_s")
            notes.append(f"cluster start-up {start:.2f} s; dask rows bit-identical to the local backend's: {ident}")

    # ---- n separate runs (run_cycle each: smoothing, schedule, simulate, summary), extrapolated
    cols = space.columns(np.linspace(0, n - 1, args.subset).astype(int))
    sets = [{k: float(v[j]) for k, v in cols.items()} for j in range(args.subset)]
    _, ws, cs = _timed(lambda: [run_cycle(module, "NEDC", DRIVER, p=p) for p in sets])
    add(f"separate run_cycle calls, {args.subset} measured, extrapolated", n, ws / args.subset * n,
        cs / args.subset * n, " (extrapolated)")
    # separate mdlc simulate processes (import, cache lookup, run), extrapolated from 3
    cmd = [sys.executable, "-m", "mdlsim.compiler.cli", "simulate", args.model, "--cycle", "NEDC", "--mode", "inverse",
           "--driver", DRIVER, "--json"]
    t0 = time.perf_counter()
    for p in sets[:3]:
        subprocess.run(cmd + [a for k, v in p.items() for a in ("--set", f"{k}={v!r}")], check=True,
                       capture_output=True, cwd=ROOT)
    wp = (time.perf_counter() - t0) / 3
    add("separate mdlc simulate processes, 3 measured, extrapolated", n, wp * n, None, " (extrapolated)")

    # ---- profile of a sweep of 1024 sets (one thread, the compiled loop): where does a run's time go?
    small = gear_space(module, args.spread, 4)
    prof = cProfile.Profile()
    prof.enable()
    sweep(module, "NEDC", small, driver=DRIVER, workers=1, progress=False)
    prof.disable()
    st = pstats.Stats(prof)
    cum: dict[str, float] = {}
    parts = {"simulate_inverse": "simulate (the compiled loops, decoupling solve, feasibility, result)",
             "batch_metrics": "sweep metrics (batch_metrics)", "nonfinite_rows": "non-finite rows check",
             "solve_decoupling": "decoupling solve (3.9) with the sign changes of beta",
             "assess": "feasibility.assess"}
    for (file, _, fn), (_, _, tt, ct, _) in st.stats.items():
        if fn in ("_inverse_n", "_outputs_grid_n", "_states", "_inputs", "_outputs") and "stdlib" not in file:
            cum[f"generated {fn}"] = cum.get(f"generated {fn}", 0.0) + ct
        elif fn in parts and "stdlib" in file:
            cum[parts[fn]] = cum.get(parts[fn], 0.0) + ct
        elif fn == "sweep" and file.endswith(os.path.join("sweep", "run.py")):
            cum["the whole sweep"] = ct
    prof_total = cum.get("the whole sweep", 1.0)
    profile = sorted(cum.items(), key=lambda kv: -kv[1])

    # ---- report
    two_best = min(two, key=lambda r: r[1])
    met = two_best[1] < TARGET_S
    lines = [f"# Sweep benchmark: {n} gear-ratio sets of {module.MODEL} on NEDC",
             "",
             f"`python bench/bench_sweep.py` on {platform.node()} ({os.cpu_count()} CPUs, {platform.machine()}, "
             f"Python {platform.python_version()}, NumPy {np.__version__}); load average before the run "
             f"{load_before[0]:.2f} / {load_before[1]:.2f} / {load_before[2]:.2f} (the cores are shared: "
             "wall > cpu / threads means other processes had the CPUs).",
             "",
             f"Sweep: i[1]..i[5] at {3 if args.quick else 5} values each, "
             f"{100 * (1 - args.spread):.0f} %..{100 * (1 + args.spread):.0f} % of the defaults; NEDC, 0.1 s grid "
             f"({local_info['n_times']} points), inverse, driver {DRIVER}. Best set: "
             + ", ".join(f"{k}={best[k][0]:.4f}" for k in best.names)
             + f" at {best['fuel_l_per_100km'][0]:.4f} l/100 km.",
             "",
             "| what | runs | wall [s] | cpu [s] | ms per run |",
             "|---|---:|---:|---:|---:|"]
    lines += [f"| {a} | {b} | {c} | {d} | {e} |" for a, b, c, d, e in rows]
    lines += ["",
              f"Target (issue 20): the {n}-run sweep under {TARGET_S:g} s wall on the two cores: "
              f"**{'met' if met else 'missed'}** (best: {two_best[0]}, {two_best[1]:.2f} s wall, "
              f"{two_best[2]:.2f} s CPU; one thread {1e3 * local_cpu / n:.2f} ms of CPU per set; load average "
              f"{load_before[0]:.2f} before the run).",
              ""]
    lines += [f"- {s}" for s in notes]
    lines += ["", "## Chunk size (625 sets, one thread)", "",
              "| chunk | ms per run, wall | ms per run, cpu |", "|---:|---:|---:|"]
    lines += [f"| {c} | {1e3 * w / k:.3f} | {1e3 * cp / k:.3f} |" for c, k, w, cp in scan]
    lines += ["", "Each chunk is one `simulate` call with parameter arrays of shape (chunk,). On the compiled loop "
              "the chunk's sets run one by one through `_inverse_n` and `_outputs_grid_n`, and the decoupling "
              "solve, the feasibility and the metrics run once per chunk on arrays (chunk, N); larger chunks "
              "grow those temporaries beyond the caches. On the NumPy passes (sweeps under COMPILED_SETS sets) "
              "the chunk comes from a tracemalloc probe sized to a 4 MB working set.", "",
              f"## Profile ({len(small)} sets, one thread, cProfile cumulative time)", "",
              "| function | s | share of the sweep |", "|---|---:|---:|"]
    lines += [f"| {k} | {v:.3f} | {100 * v / prof_total:.0f} % |" for k, v in profile]
    share = {k: 100 * v / prof_total for k, v in profile}
    gen = sum(v for k, v in share.items() if k.startswith("generated"))
    lines += ["",
              "## What limits it", "",
              f"The CPU time per set ({1e3 * local_cpu / n:.2f} ms on one thread) is what the figure rests on; "
              "the wall time depends on who else uses the two shared cores (the repetitions above). "
              f"{gen:.0f} % of the sweep is the generated compiled loops (psi^-1, eq. (3.9), the outputs), the "
              "rest NumPy passes over the chunk's arrays (the sign changes of beta, feasibility, the metrics) "
              "and the interpreter between them. Two threads share the interpreter: only the compiled loops "
              "(nogil) and NumPy's longer passes run in parallel; two forked processes run everything in "
              "parallel and pay their start-up (a fork) once per sweep.", ""]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
