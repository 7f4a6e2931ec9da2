"""Which shipped vehicle follows which shipped cycle (issue 19): the inverse run of every vehicle
model on every shipped cycle, the feasible fraction of the grid (the inverse has a solution and no
input or state is beyond its min/max), the infeasible stretches (limits) and the infeasible points
(the run's own mask: no solution there, or an input beyond its limits), or why the run stops.

    python bench/bench_feasibility.py [--out bench/results/feasibility.md]

The vehicles: the thesis' basic powertrain (no brake, as the thesis' tables need it), the same
vehicle with a friction brake and a drive/brake pedal split (BasicPowertrainBraked), and the
flexible powertrain (no brake). Driver ``smooth:a=2``, 0.1-s grid, each cycle's gear schedule or
the shift strategy.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.cycles import CYCLE_NAMES
from mdlsim.stdlib.metrics import limit_tolerance
from mdlsim.stdlib.simulation import run_cycle

ROOT = Path(__file__).resolve().parents[1]
VEHICLES = ("BasicPowertrain", "BasicPowertrainBraked", "FlexPowertrain")
DRIVER = "smooth:a=2"


def feasible_fraction(module, result) -> float:
    """The fraction of grid samples where the inverse has a solution and every limited input and
    state is within its limits."""
    limits = {**module.INPUT_LIMITS, **getattr(module, "STATE_LIMITS", {})}
    ok = np.ones(result.t.size, dtype=bool)
    if getattr(result, "feasible", None) is not None:
        ok &= np.asarray(result.feasible, dtype=bool)
    for name, (lo, hi) in limits.items():
        try:
            u = np.asarray(result[name], dtype=float)
        except KeyError:
            continue
        if lo is not None:
            ok &= u >= lo - limit_tolerance(u, lo)
        if hi is not None:
            ok &= u <= hi + limit_tolerance(u, hi)
    return float(ok.mean())


def one(module, cycle: str) -> tuple[str, str]:
    """(feasible fraction, stretches and points without a solution) of one run, or ("stops", the
    reason)."""
    try:
        run = run_cycle(module, cycle, DRIVER)
    except Exception as exc:  # the runtime's own located message is the finding
        return "stops", str(exc).splitlines()[0]
    st = run.summary.stretches
    kinds = sorted({f"{s.input} {s.kind}" for s in st})
    listed = f"{len(st)}" + (f" ({', '.join(kinds)})" if kinds else "")
    feasible = getattr(run.result, "feasible", None)
    if feasible is not None and not np.all(feasible):
        listed += f"; {int(np.sum(~np.asarray(feasible, dtype=bool)))} infeasible points"
    return f"{100 * feasible_fraction(module, run.result):.1f} %", listed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    lines = ["| vehicle | cycle | feasible | infeasible stretches (or why the run stops) |", "|---|---|---|---|"]
    for name in VEHICLES:
        module = load(ROOT / "models" / f"{name}.mdl", "inverse")
        for cycle in CYCLE_NAMES:
            frac, what = one(module, cycle)
            lines.append(f"| {name} | {cycle} | {frac} | {what} |")
            print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    if args.out:
        args.out.write_text(f"# Feasibility of the shipped vehicles on the shipped cycles\n\n"
                            f"`python bench/bench_feasibility.py --out {args.out}`\n\n{text}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
