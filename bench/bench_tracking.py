"""How well the default forward driver follows the cycles (issue 18): the forward run of every
shipped vehicle model on NEDC and FTP75 with the auto-tuned driver (``--driver auto``: a PI
driver whose gains come from the model by the SIMC rule), its tracking RMS and worst deviation in
km/h, the share of the time outside the ±2 km/h, ±1 s band, the distance against the cycle's, and
the wall time of the whole ``run_cycle`` call (the model's compile excluded; numba's first
compile, where there is one, included in the first run of each model). The integrator is the
command line's default, ``--solver auto``: the compiled one wherever it applies, else LSODA.

    python bench/bench_tracking.py [--models BasicPowertrain ...] [--cycles NEDC FTP75]
                                   [--out bench/results/tracking.md]

A vehicle without a brake (the thesis' basic and flexible powertrains) cannot slow down faster
than it coasts: its deviation in the decelerations is the vehicle's, not the driver's.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.simulation import run_cycle

ROOT = Path(__file__).resolve().parents[1]
VEHICLES = ("BasicPowertrain", "BasicPowertrainBraked", "BasicPowertrainFlat", "FlexPowertrain",
            "FlexPowertrainFlat", "ElectricCar")
CYCLES = ("NEDC", "FTP75")


def one(module, cycle: str) -> list[str]:
    """The table cells of one forward run, or the first line of the reason it stops."""
    started = time.perf_counter()
    try:
        run = run_cycle(module, cycle, "auto", method="auto")
    except Exception as exc:  # the runtime's own located message is the finding
        return ["stops: " + str(exc).splitlines()[0], "", "", "", "", ""]
    wall = time.perf_counter() - started
    s = run.summary
    return [f"{s.tracking_rms:.3f}", f"{s.tracking_max:.2f} (t = {s.tracking_t_max:g} s)",
            f"{100 * s.outside_band:.1f} %", f"{s.distance_m / 1000:.3f} / {s.cycle_distance_m / 1000:.3f}",
            f"{wall:.2f}", run.result.stats.get("method", "")]


def table(models: list[str], cycles: list[str]) -> list[str]:
    lines = ["| model | cycle | tracking RMS, km/h | worst, km/h | outside band | km driven / cycle | "
             "wall, s | integrator |", "|---|---|---|---|---|---|---|---|"]
    for name in models:
        module = load(str(ROOT / "models" / f"{name}.mdl"), "forward")
        for cycle in cycles:
            row = one(module, cycle)
            lines.append("| " + " | ".join([name, cycle, *row]) + " |")
            print(lines[-1], flush=True)
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--models", nargs="+", default=list(VEHICLES))
    ap.add_argument("--cycles", nargs="+", default=list(CYCLES))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "tracking.md"))
    args = ap.parse_args(argv)
    rows = table(args.models, args.cycles)
    load_avg = os.getloadavg()[0]
    text = ["# Forward runs with the auto-tuned driver", "",
            f"`python bench/bench_tracking.py` (load average {load_avg:.1f} at the end)", "", *rows, ""]
    Path(args.out).write_text("\n".join(text), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
