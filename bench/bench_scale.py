"""Compile time against model size (issue 14): a heat rod of n cells written with for-equations,
each cell with 9 scalar equations (its temperature, the heat flow through its left face, and a
chain of 7 algebraic quantities; 9 n + 2 in all), compiled cold (a fresh process, no module cache) to a forward
module, for several n. Run from the repository root:

    python bench/bench_scale.py [--cells 100 200 500 1000] [--timeout 1800]

It prints a table with the time of flatten alone and of the whole compile (pipeline.generate: all
the passes and the code), and the exponent fitted to the compile time between the smallest and the
largest size, and writes bench/results/scale.md.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: scalar equations per cell of the generated rod (and 2 more: the flow out of the right end, Qsum)
EQUATIONS_PER_CELL = 9

ROD = """model Rod "a heat rod of {n} cells, {per} equations each"
  parameter Integer n = {n};
  parameter Real G = 2 "conductance between cells";
  parameter Real C = 3 "heat capacity of a cell";
  parameter Real a = 0.5;
  Real T[n](each start = 1) "cell temperatures";
  Real Q[n + 1] "heat flow into cell i through its left face";
  Real h1[n], h2[n], h3[n], h4[n], h5[n], h6[n], h7[n] "derived quantities of each cell";
  Real Qsum "heat flow out of the right end";
equation
  Q[1] = 1;
  for i in 2:n loop
    Q[i] = G*(T[i - 1] - T[i]);
  end for;
  Q[n + 1] = G*T[n];
  for i in 1:n loop
    C*der(T[i]) = Q[i] - Q[i + 1];
    h1[i] = a*T[i];
    h2[i] = h1[i] + T[i];
    h3[i] = h2[i]*a;
    h4[i] = h3[i] - h1[i];
    h5[i] = h4[i] + Q[i];
    h6[i] = h5[i]*a + h2[i];
    h7[i] = h6[i] - h3[i];
  end for;
  Qsum = Q[n + 1];
end Rod;
"""

#: run in a fresh interpreter: the passes timed one by one, as pipeline.generate runs them
CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
from mdlsim.compiler.flatten import flatten_file
from mdlsim.compiler.pipeline import generate
t_import = time.perf_counter()
flat = flatten_file(sys.argv[1]); t1 = time.perf_counter(); c1 = time.process_time()
text, compiled = generate(sys.argv[1], "forward"); t2 = time.perf_counter(); c2 = time.process_time()
print(json.dumps({"equations": len(flat.equations), "states": len(compiled.statespace.states),
                  "flatten": t1 - t_import, "total": t2 - t1, "cpu": c2 - c1}))
"""


def run(cells: int, folder: Path, timeout: float) -> dict | None:
    """The pass times of one cold compile of the rod of ``cells`` cells (None: over ``timeout``)."""
    path = folder / f"Rod{cells}.mdl"
    path.write_text(ROD.format(n=cells, per=EQUATIONS_PER_CELL), encoding="utf-8")
    env = dict(os.environ, MDLSIM_CACHE=str(folder / "cache"))
    try:
        out = subprocess.run([sys.executable, "-c", CHILD, str(path)], capture_output=True, text=True,
                             timeout=timeout, env=env, check=True).stdout
    except subprocess.TimeoutExpired:
        return None
    return json.loads(out.strip().splitlines()[-1])


def exponent(rows: list[dict], key: str = "total") -> float | None:
    """The slope of log(time) against log(equations) by least squares over the rows (``key``:
    "total", the wall time, or "cpu")."""
    if len(rows) < 2:
        return None
    xs = [math.log(r["equations"]) for r in rows]
    ys = [math.log(r[key]) for r in rows]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)


def table(rows: list[dict], skipped: list[int]) -> list[str]:
    lines = ["| cells | scalar equations | states | flatten alone (s) | compile, all passes (s) | compile, CPU (s) |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['cells']} | {r['equations']} | {r['states']} | {r['flatten']:.2f} | {r['total']:.2f} | "
                     f"{r['cpu']:.2f} |")
    lines += [f"| {c} | {c * EQUATIONS_PER_CELL + 2} | | | over the time limit | |" for c in skipped]
    return lines


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, nargs="+", default=[100, 200, 500, 1000])
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds per compile")
    args = ap.parse_args(argv)
    rows, skipped = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for cells in args.cells:
            if skipped:
                skipped.append(cells)           # a larger model would not finish either
                continue
            result = run(cells, Path(tmp), args.timeout)
            if result is None:
                skipped.append(cells)
                continue
            rows.append(dict(result, cells=cells))
            print(table(rows, [])[-1], flush=True)
    slope = exponent(rows)
    revision = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True).stdout.strip()
    text = ["# Compile time against model size", "",
            f"`python bench/bench_scale.py --cells {' '.join(map(str, args.cells))}` at {revision}, "
            f"{time.strftime('%Y-%m-%d %H:%M')}, Python {platform.python_version()}, {os.cpu_count()} CPUs "
            f"(a machine shared with other jobs: load average {os.getloadavg()[0]:.1f} at the end; the CPU "
            "time of the compiling process is what a quiet machine's wall time would be).", "",
            f"A heat rod of n cells, {EQUATIONS_PER_CELL} scalar equations each and 2 more, written with "
            "for-equations; "
            "each size compiled cold in a fresh process (imports not counted) to a forward module.", ""]
    text += table(rows, skipped)
    text += ["", f"Fitted exponent ({rows[0]['equations']} to {rows[-1]['equations']} equations): wall time "
             f"{slope:.2f}, CPU time {exponent(rows, 'cpu'):.2f}" if slope is not None else
             "Fitted exponent: fewer than two sizes finished."]
    out = ROOT / "bench" / "results" / "scale.md"
    out.write_text("\n".join(text) + "\n", encoding="utf-8")
    print("\n".join(text[-1:]))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
