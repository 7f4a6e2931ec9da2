"""A fresh process's single run: the whole ``mdlc simulate`` of the basic powertrain on NEDC (the
inverse run, the default driver) on the NumPy passes (``--solver auto``) against the compiled
loop (``--solver compiled``, numba; its machine code loaded from numba's on-disk cache), and where
the compiled run's fixed cost goes.

    python bench/bench_fresh_run.py [--repeat 7]

Each repetition starts one process per solver, alternately, after a warm-up run of each (which
fills the mdlsim and numba caches); wall and CPU time (user + system of the child) of each. Then
one fresh process times its own parts on the CPU: numba's import, numba's typing and target
registries (which its dispatcher loads at the first call even when the function comes from the
cache), the first compiled ``run_cycle`` (the cache load of the model's two compiled functions and
the run), a second one, and a NumPy ``run_cycle``. Prints a table and writes
``bench/results/fresh_run.md``.
"""
from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "models" / "BasicPowertrain.mdl"
ARGS = [str(MODEL), "--cycle", "NEDC"]
SOLVERS = ("auto", "compiled")

PARTS = f"""
import time
c0 = time.process_time()
import numba
c1 = time.process_time()
from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.simulation import run_cycle
inv = load({str(MODEL)!r}, "inverse")
c2 = time.process_time()
from numba.core.registry import cpu_target
cpu_target.target_context.refresh()
cpu_target.typing_context.refresh()
c3 = time.process_time()
run_cycle(inv, "NEDC", "smooth:a=2", method="compiled")
c4 = time.process_time()
run_cycle(inv, "NEDC", "smooth:a=2", method="compiled")
c5 = time.process_time()
run_cycle(inv, "NEDC", "smooth:a=2", method="numpy")
c6 = time.process_time()
print(c1 - c0, c3 - c2, c4 - c3, c5 - c4, c6 - c5)
"""


def _child_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def one_run(solver: str) -> tuple[float, float]:
    """Wall and CPU seconds of one fresh ``mdlc simulate`` process."""
    c0, w0 = _child_cpu(), time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "mdlsim.compiler.cli", "simulate", *ARGS, "--solver", solver],
                          capture_output=True, text=True)
    wall, cpu = time.perf_counter() - w0, _child_cpu() - c0
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr[-2000:])
    return wall, cpu


def parts() -> list[float]:
    proc = subprocess.run([sys.executable, "-c", PARTS], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr[-2000:])
    return [float(v) for v in proc.stdout.split()]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args(argv)
    for solver in SOLVERS:
        one_run(solver)                                  # (fills the caches)
    runs: dict[str, list[tuple[float, float]]] = {s: [] for s in SOLVERS}
    for rep in range(args.repeat):
        for solver in (SOLVERS if rep % 2 == 0 else SOLVERS[::-1]):
            runs[solver].append(one_run(solver))
    split = parts()
    load = os.getloadavg()
    rows = ["| `--solver` | wall best [ms] | wall median [ms] | CPU best [ms] | CPU median [ms] |",
            "|---|---:|---:|---:|---:|"]
    for solver, vals in runs.items():
        walls, cpus = [w for w, _ in vals], [c for _, c in vals]
        rows.append(f"| {solver} | {1e3 * min(walls):.0f} | {1e3 * statistics.median(walls):.0f} | "
                    f"{1e3 * min(cpus):.0f} | {1e3 * statistics.median(cpus):.0f} |")
    labels = ("import numba", "numba's typing and target registries", "first compiled run_cycle (cache load + run)",
              "second compiled run_cycle", "NumPy run_cycle (after the compiled ones)")
    rows += ["", "One fresh process, CPU time of its parts:", "", "| part | CPU [ms] |", "|---|---:|"]
    rows += [f"| {label} | {1e3 * v:.1f} |" for label, v in zip(labels, split)]
    table = "\n".join(rows)
    print(table)
    out = ROOT / "bench" / "results" / "fresh_run.md"
    out.write_text(f"# A fresh process's single run: NumPy passes against the compiled loop\n\n"
                   f"`python bench/bench_fresh_run.py --repeat {args.repeat}` on {platform.machine()}, "
                   f"{os.cpu_count()} cores (shared: load average {load[0]:.1f}, {load[1]:.1f}, {load[2]:.1f} "
                   f"at the end), Python {platform.python_version()}.\n\n`mdlc simulate "
                   f"models/BasicPowertrain.mdl --cycle NEDC --solver S`, {args.repeat} fresh processes per "
                   "solver, alternately, after one warm-up each (the mdlsim and numba caches filled):\n\n"
                   + table + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
