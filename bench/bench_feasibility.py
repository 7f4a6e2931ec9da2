"""Which shipped vehicle follows which shipped cycle (issue 19): the inverse run of every shipped
vehicle model (every model of models/ with a speed output v) on every shipped cycle, the feasible
fraction of the grid (the inverse has a solution, no input or state is beyond its min/max, and
no component's margin variable is below 0), the infeasible stretches (limits) and the infeasible
points (the run's own mask), or why the run stops.

    python bench/bench_feasibility.py [--json FILE] [--before FILE] [--driver SPEC] [--out bench/results/feasibility.md]
        [--vehicles A,B --merge]

``--json``: the fractions as JSON; ``--before``: such a file of an earlier state of the project
(its column "before"); ``--vehicles`` with ``--merge``: only those vehicles measured again, the
others' rows kept from the ``--json`` file. Driver ``smooth:a=2`` (``--driver``), 0.1-s grid, each
cycle's gear schedule or the shift strategy; the electric and hybrid cars from their models' start
SOC.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import numpy as np

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.cycles import CYCLE_NAMES
from mdlsim.stdlib.metrics import limit_tolerance
from mdlsim.stdlib.simulation import run_cycle

ROOT = Path(__file__).resolve().parents[1]
DRIVER = "smooth:a=2"
#: a model that drives a cycle: its speed output
SPEED_OUTPUT = re.compile(r"^\s*output\s+Real\s+v\b", re.MULTILINE)


#: what the kinds of infeasibility in the table are, in words
NOTES = """What the entries are:

- *infeasible points* where the decoupling matrix beta vanishes at p_i = p_a: the prescribed speed
  needs an intake pressure at ambient, i.e. the naturally aspirated engine's full-load torque; the
  throttle (or the requested traction force, the brake released) has no effect there. A real limit
  of the engine (WLTC's extra-high phase, US06's launches and hard accelerations), not of the method.
- *A_eff below min* (the thesis' models, which have no brake): the cycle slows down faster than the
  engine's drag and the road load allow, so the inverse asks for a negative throttle area.
- *p_i below min* (the thesis' models): with the throttle shut the cylinders draw the charge of the
  affine fit (6.8), positive down to p_i = y_i/s_i = -9.47 kPa, so the manifold empties below vacuum.
  BasicPowertrainBraked solves for one requested traction force, split into the engine's share
  (never below its torque at a manifold pressure of 2 kPa) and the friction brake's: no such stretch
  (see docs/brakes.md, also for its fuel).
- ConventionalCar: FASTSim's 2012 Ford Fusion (docs/conventional_car.md), its engine a power source
  of 130.5 kW: no limit reached on any cycle.
- FlexPowertrain and FlexPowertrainFlat have no braked version yet: their stretches are those of the
  thesis' basic models.
"""


def vehicles(root: Path = ROOT) -> list[str]:
    """The shipped vehicle models: those of models/ with an output v and an inverse annotation."""
    out = []
    for path in sorted((root / "models").glob("*.mdl")):
        text = path.read_text(encoding="utf-8")
        if SPEED_OUTPUT.search(text) and "inverse(" in text:
            out.append(path.stem)
    return out


def feasible_fraction(module, result) -> float:
    """The fraction of grid samples where the inverse has a solution and every limited input and
    state is within its limits (the run's mask: also the components' margins)."""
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


def one(module, cycle: str, driver: str = DRIVER) -> tuple[float | None, str]:
    """(feasible fraction, stretches and points without a solution) of one run, or (None, why
    the run stops)."""
    try:
        run = run_cycle(module, cycle, driver)
    except Exception as exc:  # the runtime's own located message is the finding
        return None, "stops: " + str(exc).splitlines()[0]
    st = run.summary.stretches
    kinds = sorted({f"{s.input} {s.kind}" for s in st})
    listed = f"{len(st)}" + (f" ({', '.join(kinds)})" if kinds else "")
    feasible = getattr(run.result, "feasible", None)
    if feasible is not None and not np.all(feasible):
        listed += f"; {int(np.sum(~np.asarray(feasible, dtype=bool)))} infeasible points"
        listed += _why(run.result.stats.get("infeasible") or [])
    return feasible_fraction(module, run.result), listed


def _why(stretches) -> str:
    """Where the inverse has no solution, in the runtime's words: the stretches' count, the first
    one's start, and each distinct effect and cause."""
    if not stretches:
        return ""
    causes = sorted({f"{s.effect}: {s.cause}" for s in stretches})
    return (f" in {len(stretches)} stretch{'es' if len(stretches) != 1 else ''} from t = {stretches[0].t_start:.1f} s"
            f" ({'; '.join(causes)})")


def measure(names, driver: str = DRIVER) -> dict:
    out: dict = {}
    for name in names:
        try:
            module = load(ROOT / "models" / f"{name}.mdl", "inverse")
        except Exception as exc:
            out[name] = {c: (None, "does not compile: " + str(exc).splitlines()[0]) for c in CYCLE_NAMES}
            continue
        out[name] = {}
        for cycle in CYCLE_NAMES:
            out[name][cycle] = one(module, cycle, driver)
            print(name, cycle, out[name][cycle], file=sys.stderr, flush=True)
    return out


def _pct(frac) -> str:
    return "stops" if frac is None else f"{100 * frac:.1f} %"


def markdown(res: dict, before: dict | None) -> str:
    head = "| vehicle | cycle | " + ("feasible before | " if before is not None else "") + \
        "feasible | infeasible stretches (or why the run stops) |"
    lines = [head, "|---|---|" + ("---:|" if before is not None else "") + "---:|---|"]
    for name, rows in res.items():
        for cycle, (frac, what) in rows.items():
            cells = [name, cycle]
            if before is not None:
                old = before.get(name, {}).get(cycle)
                cells.append("(not shipped)" if old is None else _pct(old[0]))
            cells += [_pct(frac), what]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--json", type=Path, default=None, help="write the fractions as JSON")
    ap.add_argument("--before", type=Path, default=None, help="JSON of an earlier state: the 'before' column")
    ap.add_argument("--vehicles", default="", help="comma-separated model names (default: every shipped vehicle)")
    ap.add_argument("--driver", default=DRIVER, help=f"the inverse runs' driver (default {DRIVER})")
    ap.add_argument("--merge", action="store_true",
                    help="measure --vehicles only and keep the other vehicles' rows of the --json file")
    args = ap.parse_args(argv)
    res = measure([v for v in args.vehicles.split(",") if v] or vehicles(), args.driver)
    if args.merge and args.json and args.json.exists():
        res = {**json.loads(args.json.read_text(encoding="utf-8")), **res}
        res = dict(sorted(res.items()))
    if args.json:
        args.json.write_text(json.dumps(res, indent=1) + "\n", encoding="utf-8")
    before = json.loads(args.before.read_text(encoding="utf-8")) if args.before else None
    text = markdown(res, before)
    print(text)
    if args.out:
        cmd = " ".join(["python bench/bench_feasibility.py", *(argv if argv is not None else sys.argv[1:])])
        args.out.write_text(f"# Feasibility of the shipped vehicles on the shipped cycles\n\n`{cmd}`\n\n{text}\n"
                            + NOTES, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
