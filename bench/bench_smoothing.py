"""Wall time of the smoothing drivers (issue 5's figure: NEDC, a = 5, derivatives up to order 4,
0.01-s grid; target well under 50 ms).

    python bench/bench_smoothing.py [--repeat 20]

Prints a table and writes it to bench/results/smoothing.md. "cold" is the first call in the
process (it includes the one-off sympy derivation of the kernel derivatives and the tables of its
antiderivatives); "best" and "median" are over the warm repeats.
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mdlsim.stdlib.cycles import load_cycle  # noqa: E402
from mdlsim.stdlib.drivers import LowpassDriver, SmoothDriver, _kinks  # noqa: E402

CASES = [
    ("NEDC", "smooth", 5.0, 4, 0.01),
    ("NEDC", "smooth", 2.0, 4, 0.01),
    ("NEDC", "smooth", 1.0, 4, 0.01),
    ("NEDC", "smooth", 5.0, 2, 0.01),
    ("NEDC", "smooth", 5.0, 4, 0.001),
    ("FTP75", "smooth", 5.0, 4, 0.01),
    ("FTP75", "smooth", 2.0, 4, 0.01),
    ("NEDC", "lowpass", 2.0, 4, 0.01),
    ("FTP75", "lowpass", 2.0, 4, 0.01),
]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "smoothing.md"))
    args = ap.parse_args(argv)
    rows = []
    for cyc_name, kind, par, order, dt in CASES:
        cyc = load_cycle(cyc_name)
        t = cyc.grid(dt)
        drv = SmoothDriver(par) if kind == "smooth" else LowpassDriver(par, order=order)
        t0 = time.perf_counter()
        drv.reference(cyc, t, order)
        cold = time.perf_counter() - t0
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            drv.reference(cyc, t, order)
            times.append(time.perf_counter() - t0)
        label = f"a = {par:g}" if kind == "smooth" else f"tau = {par:g}, n = {order}"
        rows.append((cyc_name, kind, label, order, dt, t.size, _kinks(cyc.t, cyc.v)[0].size,
                     cold * 1e3, min(times) * 1e3, statistics.median(times) * 1e3))
    head = ("cycle", "driver", "parameter", "order", "dt [s]", "samples", "kinks",
            "cold [ms]", "best [ms]", "median [ms]")
    fmt = [str, str, str, str, lambda x: f"{x:g}", str, str, lambda x: f"{x:.1f}",
           lambda x: f"{x:.1f}", lambda x: f"{x:.1f}"]
    cells = [[f(v) for f, v in zip(fmt, r)] for r in rows]
    widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(head)]

    def line(vals):
        return "| " + " | ".join(v.rjust(w) for v, w in zip(vals, widths)) + " |"

    table = "\n".join([line(head), "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
                      + [line(c) for c in cells])
    print(table)
    target = rows[0]
    verdict = (f"NEDC, a = 5, orders 0–4, 0.01-s grid ({target[5]} samples): best "
               f"{target[8]:.1f} ms, median {target[9]:.1f} ms (target: well under 50 ms).")
    print()
    print(verdict)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        "# Smoothing-driver wall time\n\n"
        f"`python bench/bench_smoothing.py --repeat {args.repeat}` on {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores (shared), Python {platform.python_version()}, numpy {np.__version__}.\n"
        "cold = first call in the process (includes the one-off sympy derivation of the kernel "
        "derivatives and the antiderivative tables); best/median over the warm repeats.\n\n"
        f"{table}\n\n{verdict}\n")
    print(f"\nwritten to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
