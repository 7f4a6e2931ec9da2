"""The event check's cost on the shipped models' compiled forward runs: this checkout against
another, in one run, by CPU time, with the integrator's counts (issue 15).

    python bench/bench_events_against.py --against-python OTHER_VENV/bin/python [--repeat 20] [--rounds 4]

``--against-python``: an interpreter whose ``mdlsim`` is the other checkout (an editable install
of it, e.g. of 44cb844^, the commit before the compiled integrator's check for a pair of
crossings). Both run this script as a child (``--child``), taking turns ``--rounds`` times. A
child runs ``method="compiled"`` at rtol 1e-6 on:

* DieselEGRVGT and DieselEGRVGTFlat from their operating point, the inputs varied by 20 % around
  it (``sin(2 t)``) over ``--diesel-span`` s on a 0.01-s grid (their pressure-ratio conditions
  stay near zero: the check works on every step);
* BasicPowertrain and FlexPowertrain with the inverse run's throttle over the first 60 s of NEDC
  (the cases of bench_kernels_against.py), whose conditions are mostly far from zero.

Per case the best of ``--repeat`` calls over all rounds of the process's CPU time of the whole
``simulate`` call and of the kernel's own wall time (``integration_time``), the ratios this/other,
the counts (accepted and rejected steps, right-hand sides, event evaluations: the switching
functions and conditions evaluated beyond each step's end), and whether the states are
bit-identical. Writes bench/results/events_against.md (``--out``).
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
#: the powertrains' span [s] (the first minute of NEDC)
SHIPPED_SPAN = 60.0
COUNTS = ("steps", "rejected_steps", "rhs_evaluations", "event_evaluations")


def _diesel(load, name: str, span: float):
    fw = load(ROOT / "models" / f"{name}.mdl", "forward")
    t = np.round(np.arange(0.0, span + 1e-9, 0.01), 10)
    u0 = np.asarray(fw.INPUT_START, dtype=float).reshape(-1, 1)
    return fw, t, u0 * (1.0 + 0.2 * np.sin(2.0 * t)[None, :]), None


def _given_throttle(load, run_cycle, name: str):
    inv = load(ROOT / "models" / f"{name}.mdl", "inverse")
    fw = load(ROOT / "models" / f"{name}.mdl", "forward")
    run = run_cycle(inv, "NEDC", "smooth:a=5", t_end=SHIPPED_SPAN)
    u = np.clip(run.result.u, *fw.INPUT_LIMITS[fw.INPUTS[0]])
    return fw, run.result.t, u, run.known


def cases(load, run_cycle, span: float) -> list:
    """(name, setup) of every case."""
    out = [(f"{name} around its operating point {span:g} s", lambda name=name: _diesel(load, name, span))
           for name in ("DieselEGRVGT", "DieselEGRVGTFlat")]
    out += [(f"{name} given throttle {SHIPPED_SPAN:g} s", lambda name=name: _given_throttle(load, run_cycle, name))
            for name in ("BasicPowertrain", "FlexPowertrain")]
    return out


def child(out: Path, repeat: int, span: float) -> dict:
    """Every case ``repeat`` times after a first call; the states into ``out`` (npz)."""
    from mdlsim.compiler.pipeline import load
    from mdlsim.stdlib.simulation import run_cycle
    import mdlsim.stdlib.runtime as runtime
    arrays, rows = {}, {"runtime": str(Path(runtime.__file__).parent)}
    for case, setup in cases(load, run_cycle, span):
        fw, t, u, w = setup()
        fw.simulate(t, u, w=w, rtol=1e-6, method="compiled")         # (compile or load)
        cpu = kernel = np.inf
        for _ in range(repeat):
            started = time.process_time()
            res = fw.simulate(t, u, w=w, rtol=1e-6, method="compiled")
            cpu = min(cpu, time.process_time() - started)
            kernel = min(kernel, res.stats["integration_time"])
        rows[case] = {"cpu": cpu, "kernel": kernel, **{k: int(res.stats[k]) for k in COUNTS}}
        arrays[case] = res.x
    np.savez(out, **arrays)
    return rows


def _run(python: str, npz: Path, args) -> tuple:
    """One child run, with a module cache of its own per side (the checkouts' modules may differ)."""
    env = {**os.environ, "MDLSIM_CACHE": str(npz.parent / f"cache_{npz.stem.rstrip('0123456789')}")}
    proc = subprocess.run([python, __file__, "--child", str(npz), "--repeat", str(args.repeat),
                           "--diesel-span", str(args.diesel_span)], capture_output=True, text=True,
                          cwd=npz.parent, env=env)
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr)
    rows = json.loads(proc.stdout.strip().splitlines()[-1])
    with np.load(npz) as data:
        return rows, {k: data[k] for k in data.files}


def table(args, runs: dict) -> str:
    other, this = runs["other"], runs["this"]
    lines = ["# The event check on the compiled forward runs: this checkout against another", "",
             f"`python bench/bench_events_against.py --against-python {args.against_python} --repeat {args.repeat} "
             f"--rounds {args.rounds} --diesel-span {args.diesel_span:g}` on {platform.machine()}, "
             f"{os.cpu_count()} cores (shared: load average {', '.join(f'{v:.1f}' for v in os.getloadavg())} "
             f"at the end), Python {platform.python_version()}, numpy {np.__version__}.", "",
             f"other: `{other[0][0]['runtime']}`; this: `{this[0][0]['runtime']}`; taking turns, {args.rounds} "
             f"rounds of {args.repeat} calls each; best over all rounds. CPU: the process's CPU time of the whole "
             "`simulate(..., method=\"compiled\", rtol=1e-6)` call; kernel: its `integration_time` (wall). "
             "Counts: this (other) where they differ; event evaluations: the switching functions and "
             "conditions evaluated beyond each step's end.", "",
             "| case | other CPU [ms] | this CPU [ms] | CPU ratio | other kernel [ms] | this kernel [ms] | "
             "kernel ratio | steps | rejected | rhs | event evaluations | states identical |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for case in [k for k in this[0][0] if k != "runtime"]:
        best = {side: {key: min(r[0][case][key] for r in runs[side]) for key in ("cpu", "kernel")}
                for side in runs}
        o, t = other[0][0][case], this[0][0][case]
        counts = [f"{t[k]}" if t[k] == o[k] else f"{t[k]} ({o[k]})" for k in COUNTS]
        same = "yes" if np.array_equal(this[0][1][case], other[0][1][case]) else "NO"
        bo, bt = best["other"], best["this"]
        lines.append(f"| {case} | {bo['cpu'] * 1e3:.3f} | {bt['cpu'] * 1e3:.3f} | {bt['cpu'] / bo['cpu']:.3f} | "
                     f"{bo['kernel'] * 1e3:.3f} | {bt['kernel'] * 1e3:.3f} | {bt['kernel'] / bo['kernel']:.3f} | "
                     + " | ".join(counts) + f" | {same} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against-python", required=False)
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--diesel-span", type=float, default=20.0)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "events_against.md"))
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(Path(args.child), args.repeat, args.diesel_span)))
        return 0
    if not args.against_python:
        ap.error("--against-python is required")
    runs: dict = {"other": [], "this": []}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for side, python in (("other", args.against_python), ("this", sys.executable)):
                runs[side].append(_run(python, Path(tmp) / f"{side}{r}.npz", args))
                print(f"round {r + 1} {side} done", flush=True)
    text = table(args, runs)
    Path(args.out).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
