"""Where one whole FTP75 call goes (issue 20): cProfile of ``run_cycle`` of the basic powertrain's
inverse on FTP75's 0.1-s grid (smooth:a=2, the gears of bench_fastsim.py), on the NumPy passes and
on the compiled loop, after a warm-up; the top entries by own time and by cumulative time.

    python bench/bench_profile_ftp75.py [--calls 20] [--label after] [--out bench/results/profile_ftp75_after.md]
    python bench/bench_profile_ftp75.py --cycle HWFET --dt 1 --label after    # profile_hwfet_1s_after.md

Not a timed test: cProfile (on the process's CPU time, so that waits for the shared cores do not
count) slows the interpreter's calls, so its shares are what to read (the CPU time per call
without the profiler is printed beside them).
"""
from __future__ import annotations

import argparse
import cProfile
import io
import os
import platform
import pstats
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from bench_fastsim import DRIVER, MODEL, gear_schedule, our_cycle  # noqa: E402
from mdlsim.compiler.pipeline import load  # noqa: E402
from mdlsim.stdlib.simulation import run_cycle  # noqa: E402

CYCLE = "FTP75"
DT = 0.1
#: rows of each table
TOP = 20


def _profile(inv, calls: int, method: str, cycle: str = CYCLE, dt: float = DT) -> tuple[str, str, float]:
    """(own-time table, cumulative table, CPU ms per call without the profiler)."""
    gears, _ = gear_schedule(cycle, dt)

    def one():
        return run_cycle(inv, our_cycle(cycle), DRIVER, dt=dt, method=method, **gears)
    one()
    best = float("inf")
    for _ in range(calls):
        c0 = time.process_time()
        one()
        best = min(best, time.process_time() - c0)
    prof = cProfile.Profile(time.process_time)     # CPU time: the shared cores' waits left out
    prof.enable()
    for _ in range(calls):
        one()
    prof.disable()
    tables = []
    for key in ("tottime", "cumulative"):
        st = pstats.Stats(prof)
        total = st.total_tt
        rows = sorted(st.stats.items(), key=lambda kv: -(kv[1][2] if key == "tottime" else kv[1][3]))[:TOP]
        lines = [f"| function | calls | own [ms per call] | cumulative [ms per call] | share ({key}) |",
                 "|---|---:|---:|---:|---:|"]
        for (file, line, fn), (_, nc, tt, ct, _) in rows:
            where = _short(file)
            v = tt if key == "tottime" else ct
            lines.append(f"| `{where}:{line}({fn})` | {nc / calls:g} | {1e3 * tt / calls:.3f} | "
                         f"{1e3 * ct / calls:.3f} | {100 * v / total:.0f} % |")
        tables.append("\n".join(lines))
    return tables[0], tables[1], 1e3 * best


def _short(file: str) -> str:
    for root in (str(ROOT) + os.sep, "site-packages" + os.sep):
        if root in file:
            return file.split(root, 1)[1]
    return "generated module" if file.endswith(".py") and "cache" in file else file


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=20)
    ap.add_argument("--label", default="after")
    ap.add_argument("--out", default=None)
    ap.add_argument("--cycle", default=CYCLE)
    ap.add_argument("--dt", type=float, default=DT)
    args = ap.parse_args(argv)
    default = (CYCLE, DT) == (args.cycle, args.dt)
    stem = "ftp75" if default else f"{args.cycle.lower()}_{args.dt:g}s"
    out = Path(args.out or ROOT / "bench" / "results" / f"profile_{stem}_{args.label}.md")
    inv = load(MODEL, "inverse")
    buf = io.StringIO()
    where = "" if default else f" --cycle {args.cycle} --dt {args.dt:g}"
    buf.write(f"# One {args.cycle} call, profiled ({args.label})\n\n`python bench/bench_profile_ftp75.py --calls "
              f"{args.calls} --label {args.label}{where}` on {platform.machine()}, {os.cpu_count()} cores (shared: "
              f"load average {os.getloadavg()[0]:.1f} at the start), Python {platform.python_version()}.\n\n"
              f"`run_cycle(BasicPowertrain inverse, {args.cycle}, '{DRIVER}', dt={args.dt:g}, method=...)`, "
              f"{args.calls} calls after a warm-up, per call.\n")
    for method in ("numpy", "compiled"):
        own, cum, cpu = _profile(inv, args.calls, method, args.cycle, args.dt)
        buf.write(f"\n## method={method}: {cpu:.2f} ms CPU per call without the profiler (best of {args.calls})\n\n"
                  f"By own time:\n\n{own}\n\nBy cumulative time:\n\n{cum}\n")
    out.write_text(buf.getvalue())
    print(buf.getvalue())
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
