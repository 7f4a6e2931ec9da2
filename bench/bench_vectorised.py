"""Runs of array elements as array operations (issue 14): the forward module of a for-generated
model with every element its own statement ("scalar", ``generate_forward(..., vectorised=False)``,
what the code generator wrote before) against the same model with its runs of elements as one
NumPy slice operation (NumPy flavour) or one loop (numba flavour) ("vectorised"), in one run:

    python bench/bench_vectorised.py [--cells 100 1000 10000] [--models rod chain] [--timeout 1500]

Models: a heat rod of n cells (``rod``: a temperature and a heat flow per cell) and a chain of n
masses and springs (``chain``: position, velocity and spring force per mass, one end driven by
sin(time)), both written with for-equations and their end elements apart, as Modelica users write
them. Each size and flavour runs in a fresh process: the analysis (flatten to state space, the
same for both), code generation and numba's compile of the module's functions are measured in
CPU time of that process (the machine is shared); one evaluation of the right-hand side at a
point is the best of 20 calls of ``rhs`` (the NumPy flavour) and of 200 calls of the compiled
``_rhs_n``; the forward run over 1 s (``simulate``, compiled DOPRI5: the rod and the chain are
not stiff with these parameters) is the best of 3 wall times after the compile. The largest
difference of the two flavours' right-hand sides and final states is noted too. Writes
bench/results/vectorised.md.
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

MODELS = {
    "rod": """model HeatRod "a heat rod of {n} cells, heated at its left end"
  parameter Integer n = {n};
  parameter Real G = 1 "conductance between neighbouring cells";
  parameter Real C = 1 "heat capacity of a cell";
  parameter Real h = 0.1 "conductance of a cell to the ambient";
  parameter Real Tamb = 300 "ambient temperature";
  Real T[n](each start = 300, each fixed = true) "cell temperatures";
  Real Q[n - 1] "heat flow from cell i to cell i + 1";
equation
  for i in 1:n - 1 loop
    Q[i] = G*(T[i] - T[i + 1]);
  end for;
  C*der(T[1]) = 10 - Q[1] - h*(T[1] - Tamb);
  for i in 2:n - 1 loop
    C*der(T[i]) = Q[i - 1] - Q[i] - h*(T[i] - Tamb);
  end for;
  C*der(T[n]) = Q[n - 1] - h*(T[n] - Tamb);
end HeatRod;
""",
    "chain": """model Chain "a chain of {n} masses and springs, its first spring's end driven"
  parameter Integer n = {n};
  parameter Real m = 1 "mass";
  parameter Real k = 1 "spring stiffness";
  parameter Real d = 0.1 "damping";
  Real x[n](each start = 0, each fixed = true) "positions";
  Real v[n](each start = 0, each fixed = true) "velocities";
  Real F[n] "force of spring i on mass i";
equation
  F[1] = k*(sin(time) - x[1]);
  for i in 2:n loop
    F[i] = k*(x[i - 1] - x[i]);
  end for;
  for i in 1:n - 1 loop
    der(x[i]) = v[i];
    m*der(v[i]) = F[i] - F[i + 1] - d*v[i];
  end for;
  der(x[n]) = v[n];
  m*der(v[n]) = F[n] - d*v[n];
end Chain;
""",
}

#: run in a fresh interpreter: the analysis once, then each flavour's code, module and runs
CHILD = r"""
import json, sys, time, timeit
import numpy as np
from mdlsim.compiler.pipeline import analyse_file
from mdlsim.compiler.codegen import Origin, generate_forward
from mdlsim.stdlib.runtime import import_text
from mdlsim.stdlib.runtime.forward_compiled import compile_module, kernel
kernel()                                                  # (the integrator's kernel, cached on disk)
vectorised = sys.argv[2] == "vectorised"
c0 = time.process_time()
c = analyse_file(sys.argv[1])
c1 = time.process_time()
origin = Origin(source_hash=c.source_hash, version="bench", regenerate="bench")
text = generate_forward(c.statespace, origin, c.initialization, vectorised=vectorised)
c2 = time.process_time()
m = import_text(text, "bench_" + sys.argv[2])
n = len(c.statespace.states)
x = np.random.default_rng(0).normal(size=n) + 300.0
u = np.zeros(len(m.INPUTS))
numpy_rhs = min(timeit.repeat(lambda: m.rhs(0.5, x, u), number=1, repeat=20))
c3 = time.process_time()
(rhs_n, *_), _ = compile_module(m)
c4 = time.process_time()
P = np.array(m.parameters(), dtype=float)
args = (0.5, x, u, np.zeros(0), P, np.zeros(len(m.EVENTS), dtype=np.bool_), False)
numba_rhs = min(timeit.repeat(lambda: rhs_n(*args), number=1, repeat=200))
t = np.linspace(0.0, 1.0, 11)
runs = []
for _ in range(3):
    t0 = time.perf_counter()
    res = m.simulate(t, np.zeros((len(m.INPUTS), len(t))), method="compiled:dopri5")
    runs.append(time.perf_counter() - t0)
np.save(sys.argv[3], np.stack([m.rhs(0.5, x, u), res.x[:, -1]]))
print(json.dumps({"states": n, "analysis": c1 - c0, "codegen": c2 - c1, "lines": len(text.splitlines()),
                  "numpy_rhs": numpy_rhs, "numba_compile": c4 - c3, "numba_rhs": numba_rhs, "run": min(runs),
                  "steps": res.stats.get("steps", 0)}))
"""


def _child(path: Path, flavour: str, folder: Path, timeout: float) -> dict | None:
    env = dict(os.environ, MDLSIM_CACHE=str(folder / "cache"))
    arrays = folder / f"{path.stem}_{flavour}.npy"
    try:
        done = subprocess.run([sys.executable, "-c", CHILD, str(path), flavour, str(arrays)], capture_output=True,
                              text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return None
    if done.returncode != 0:
        raise RuntimeError(f"{path.name}, {flavour}: {done.stderr[-2000:]}")
    return dict(json.loads(done.stdout.strip().splitlines()[-1]), arrays=np.load(arrays))


def run(model: str, cells: int, folder: Path, timeout: float) -> dict:
    """Each flavour of ``model`` at ``cells`` in a fresh process (None for one over ``timeout``)."""
    path = folder / f"{model}{cells}.mdl"
    path.write_text(MODELS[model].format(n=cells), encoding="utf-8")
    out = {f: _child(path, f, folder, timeout) for f in ("scalar", "vectorised")}
    if out["scalar"] is not None and out["vectorised"] is not None:
        a, b = out["scalar"]["arrays"], out["vectorised"]["arrays"]
        diff = np.max(np.abs(a - b) / np.maximum(1.0, np.abs(a)), axis=1)
        out["rhs_difference"], out["final_difference"] = float(diff[0]), float(diff[1])
    return out


def _ratio(a: float, b: float) -> str:
    return f"{a / b:.1f}x" if b > 0 else "-"


def rows_of(model: str, cells: int, r: dict, timeout: float) -> list[str]:
    out = []
    for name in ("scalar", "vectorised"):
        f = r[name]
        if f is None:
            out.append(f"| {model} | {cells} | | {name} | over the time limit ({timeout:.0f} s) | | | | | |")
            continue
        out.append(f"| {model} | {cells} | {f['states']} | {name} | {f['analysis'] + f['codegen']:.1f} "
                   f"({f['codegen']:.1f}) | {f['lines']} | {f['numpy_rhs'] * 1e6:.0f} | {f['numba_compile']:.1f} | "
                   f"{f['numba_rhs'] * 1e6:.2f} | {f['run']:.4f} |")
    s, v = r["scalar"], r["vectorised"]
    if s is not None and v is not None:
        out.append(f"| {model} | {cells} | | ratio scalar/vectorised | "
                   f"{_ratio(s['analysis'] + s['codegen'], v['analysis'] + v['codegen'])} "
                   f"({_ratio(s['codegen'], v['codegen'])}) | {_ratio(s['lines'], v['lines'])} | "
                   f"{_ratio(s['numpy_rhs'], v['numpy_rhs'])} | {_ratio(s['numba_compile'], v['numba_compile'])} | "
                   f"{_ratio(s['numba_rhs'], v['numba_rhs'])} | {_ratio(s['run'], v['run'])} |")
    return out


HEADER = ["| model | n | states | code | compile, CPU s (code generation alone) | generated lines | "
          "rhs NumPy, µs | numba compile of the functions, CPU s | rhs numba, µs | forward run 1 s, s |",
          "|---|---|---|---|---|---|---|---|---|---|"]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, nargs="+", default=[100, 1000, 10000])
    ap.add_argument("--models", nargs="+", default=list(MODELS), choices=list(MODELS))
    ap.add_argument("--timeout", type=float, default=1500.0, help="seconds per model and size")
    args = ap.parse_args(argv)
    lines, notes = list(HEADER), []
    with tempfile.TemporaryDirectory() as tmp:
        for model in args.models:
            for cells in args.cells:
                r = run(model, cells, Path(tmp), args.timeout)
                lines += rows_of(model, cells, r, args.timeout)
                if "rhs_difference" in r:
                    notes.append(f"- {model}, n = {cells}: largest relative difference of the two right-hand sides "
                                 f"{r['rhs_difference']:.1e}, of the two runs' final states "
                                 f"{r['final_difference']:.1e}; DOPRI5 steps {r['scalar']['steps']} and "
                                 f"{r['vectorised']['steps']}")
                print("\n".join(lines[-3:]), flush=True)
    revision = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True).stdout.strip()
    text = ["# Runs of array elements as array operations", "",
            f"`python bench/bench_vectorised.py --cells {' '.join(map(str, args.cells))} --models "
            f"{' '.join(args.models)}` at {revision}, {time.strftime('%Y-%m-%d %H:%M')}, Python "
            f"{platform.python_version()}, {os.cpu_count()} CPUs (a machine shared with other jobs: load average "
            f"{os.getloadavg()[0]:.1f} at the end).", "",
            "Scalar: every array element its own statement (the code before); vectorised: runs of elements as one "
            "NumPy slice operation (NumPy flavour) or one loop (numba flavour). Compile: the analysis (the same "
            "for both) plus code generation, CPU time; numba's compile of the module's functions, CPU time; the "
            "rhs: best of repeated calls at one point; the forward run: best of 3 wall times.", ""]
    text += lines + [""] + notes
    out = ROOT / "bench" / "results" / "vectorised.md"
    out.write_text("\n".join(text) + "\n", encoding="utf-8")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
