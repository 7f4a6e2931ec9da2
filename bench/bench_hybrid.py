"""Hybrid models (when-clauses) on the scipy path, and the shipped models' forward runs of this
checkout against another checkout's, in one run.

    python bench/bench_hybrid.py [--against-python OTHER_VENV/bin/python] [--repeat 5] [--rounds 2] [--ball-only]

Cases, each the best wall time of ``--repeat`` ``simulate`` calls (after a first call that
compiles the module), with LSODA at rtol 1e-6 (the default):

* the bouncing ball (``h <= 0`` then ``reinit(v, -e*pre(v))``) over its first 10 bounces, at the
  default tolerances and at rtol 1e-10, with the largest relative error of the bounce times
  against the analytic ones;
* every shipped model of ``models/`` forward from its initial state with its inputs varied
  around their start values (``_varied``), over ``SPAN`` s on a 0.1-s grid (the powertrains) or
  ``DIESEL_SPAN`` s (the Diesel engines): the event machinery must not slow a model without
  when-clauses (left out with ``--ball-only``).

``--against-python``: an interpreter whose ``mdlsim`` is the other checkout; both run this
script as a child (``--child``, each with a module cache of its own) in turns, ``--rounds``
times, and the table gives the ratio this/other per case. Writes bench/results/hybrid.md (``--out``).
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

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: the span of the shipped models' runs [s], the Diesel engines' (stiffer, slower)
SPAN, DIESEL_SPAN = 60.0, 50.0
#: the shipped models' inputs vary by this fraction of their start values, with this period [s]
VARIATION, PERIOD = 0.3, 20.0
BALL = """model BouncingBall
  parameter Real e = 0.8, g = 9.81, h0 = 1;
  Real h(start = h0, fixed = true), v(start = 0, fixed = true);
equation
  der(h) = v;
  der(v) = -g;
  when h <= 0 then
    reinit(v, -e*pre(v));
  end when;
end BouncingBall;
"""


def _bounce_times(n: int, e=0.8, g=9.81, h0=1.0) -> np.ndarray:
    t1 = math.sqrt(2 * h0 / g)
    times, v = [t1], g * t1
    for _ in range(n - 1):
        v *= e
        times.append(times[-1] + 2 * v / g)
    return np.array(times)


def _best(call, repeat: int) -> dict:
    """The best wall time and the best CPU time of this process (less disturbed by other
    processes on a shared machine) of ``repeat`` calls after a first one."""
    call()
    wall = cpu = math.inf
    for _ in range(repeat):
        started, started_cpu = time.perf_counter(), time.process_time()
        call()
        wall = min(wall, time.perf_counter() - started)
        cpu = min(cpu, time.process_time() - started_cpu)
    return {"time": wall, "cpu": cpu}


def _ball_cases(load, folder: Path, repeat: int) -> dict:
    path = folder / "BouncingBall.mdl"
    path.write_text(BALL)
    try:
        mod = load(path, "forward")
    except Exception as exc:                 # a checkout without when-clauses refuses the model
        return {f"bouncing ball, 10 bounces, rtol {r:g}": {"error": str(exc).splitlines()[0][:80]}
                for r in (1e-6, 1e-10)}
    expected = _bounce_times(10)
    t = np.linspace(0.0, expected[-1] + 0.01, 801)
    out = {}
    for rtol in (1e-6, 1e-10):
        res = mod.simulate(t, None, rtol=rtol, atol=rtol * 1e-2)
        fired = np.array([s for s, _ in res.stats["when_fired"]])
        error = float(np.max(np.abs(fired - expected) / expected)) if fired.size == 10 else math.nan
        out[f"bouncing ball, 10 bounces, rtol {rtol:g}"] = {
            **_best(lambda: mod.simulate(t, None, rtol=rtol, atol=rtol * 1e-2), repeat), "bounce_error": error}
    return out


def _varied(u0: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The inputs around their start values, +-VARIATION of them with a period of PERIOD s (each
    input a phase of its own), so that the solver has something to follow."""
    phase = np.arange(u0.size)[:, None]
    return u0[:, None] * (1 + VARIATION * np.sin(2 * np.pi * t[None, :] / PERIOD + phase))


def _shipped_cases(load, repeat: int) -> dict:
    out = {}
    for path in sorted((ROOT / "models").glob("*.mdl")):
        span = DIESEL_SPAN if path.stem.startswith("Diesel") else SPAN
        t = np.arange(0.0, span + 1e-9, 0.1)
        try:
            mod = load(path, "forward")
            u = _varied(np.asarray(mod.INPUT_START, dtype=float), t)
            # LSODA, as before the Python default became auto: the scipy path is the one with the
            # event code this bench watches, and its figures stay comparable with earlier runs
            out[f"{path.stem}, {span:g} s"] = _best(lambda: mod.simulate(t, u, method="LSODA"), repeat)
        except Exception as exc:
            out[f"{path.stem}, {span:g} s"] = {"error": str(exc).splitlines()[0][:80]}
    return out


def child(repeat: int, ball_only: bool) -> dict:
    from mdlsim.compiler.pipeline import load
    with tempfile.TemporaryDirectory() as folder:
        ball = _ball_cases(load, Path(folder), repeat)
    return ball if ball_only else {**ball, **_shipped_cases(load, repeat)}


def _merge(runs: list[dict]) -> dict:
    """Per case the best wall and the best CPU time over the rounds."""
    best: dict = {}
    for run in runs:
        for case, row in run.items():
            old = best.setdefault(case, dict(row))
            for key in ("time", "cpu"):
                if key in row:
                    old[key] = min(old.get(key, math.inf), row[key])
    return best


def _run_child(python: str, args, cache: Path) -> dict:
    """One child run; ``cache``: its own module cache (the two checkouts' modules differ)."""
    env = {**os.environ, "MDLSIM_CACHE": str(cache)}
    only = ["--ball-only"] if args.ball_only else []
    out = subprocess.run([python, __file__, "--child", "--repeat", str(args.repeat), *only], capture_output=True,
                         text=True, check=True, cwd=tempfile.gettempdir(), env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _cell(row: dict | None, key: str) -> str:
    if row is None:
        return "-"
    return f"{row[key] * 1e3:.2f}" if key in row else f"refused: {row['error'][:40]}"


def _ratio(row: dict, theirs: dict | None, key: str) -> str:
    return f"{row[key] / theirs[key]:.3f}" if theirs and key in theirs and key in row else "-"


def table(ours: dict, other: dict | None, command: str) -> str:
    lines = ["# Hybrid models (when-clauses) and the shipped models' forward runs", "",
             f"`{command}` ({platform.node()}, {platform.python_version()}, load average "
             f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores at the end); best of the repeats and rounds "
             "of the wall time and of the process's CPU time, in ms; LSODA at rtol 1e-6 unless named.", ""]
    lines += ["| case | this, wall | other, wall | this/other, wall | this, CPU | other, CPU | this/other, CPU "
              "| bounce times, largest relative error |", "|---|---|---|---|---|---|---|---|"]
    for case, row in ours.items():
        theirs = other.get(case) if other else None
        err = f"{row['bounce_error']:.2e}" if "bounce_error" in row else ""
        lines.append(f"| {case} | {_cell(row, 'time')} | {_cell(theirs, 'time')} | {_ratio(row, theirs, 'time')} "
                     f"| {_cell(row, 'cpu')} | {_cell(theirs, 'cpu')} | {_ratio(row, theirs, 'cpu')} | {err} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against-python", default=None)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--child", action="store_true")
    ap.add_argument("--ball-only", action="store_true", help="the bouncing ball's cases only")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "hybrid.md"))
    ap.add_argument("--note", default="", help="a line under the header: which checkouts were compared")
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.repeat, args.ball_only)))
        return 0
    ours, theirs = [], []
    with tempfile.TemporaryDirectory() as caches:
        for _ in range(args.rounds):
            ours.append(_run_child(sys.executable, args, Path(caches) / "this"))
            if args.against_python:
                theirs.append(_run_child(args.against_python, args, Path(caches) / "other"))
    command = "python bench/bench_hybrid.py" + (f" --against-python {args.against_python}" if args.against_python
                                                  else "") + f" --repeat {args.repeat} --rounds {args.rounds}" \
        + (" --ball-only" if args.ball_only else "")
    text = table(_merge(ours), _merge(theirs) if theirs else None, command)
    if args.note:
        head, _, rest = text.partition("\n\n")
        text = f"{head}\n\n{args.note}\n\n{rest}"
    Path(args.out).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
