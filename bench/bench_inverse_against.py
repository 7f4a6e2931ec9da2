"""The inverse drive-cycle run of this checkout against another checkout's, in one run: the whole
``run_cycle(inverse module, cycle, "smooth:a=2")`` call of the shipped powertrains, best of
``--repeat`` per round, the two taking turns ``--rounds`` times, and the fuel each computes.

    python bench/bench_inverse_against.py --against-python OTHER_VENV/bin/python --against-root OTHER_CHECKOUT
                                          [--models BasicPowertrain] [--cycles NEDC FTP75] [--repeat 20]
                                          [--rounds 2] [--out bench/results/inverse_against.md]

``--against-python``: an interpreter whose ``mdlsim`` is the other checkout (an editable install
of it), ``--against-root``: that checkout (its models are run). Used for issue 16's bar: the
per-point feasibility mask must not cost more than 10 % of the basic powertrain's NEDC run.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys, time
from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.simulation import run_cycle
root, model, cycle, repeat = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
inv = load(f"{root}/models/{model}.mdl", "inverse")
run_cycle(inv, cycle, "smooth:a=2")
walls, cpus = [], []
for _ in range(repeat):
    w, c = time.perf_counter(), time.process_time()
    run = run_cycle(inv, cycle, "smooth:a=2")
    walls.append(time.perf_counter() - w)
    cpus.append(time.process_time() - c)
print(json.dumps({"wall": min(walls), "cpu": min(cpus), "fuel": run.summary.fuel_l_per_100km}))
"""


def side(python: str, root: Path, case: tuple[str, str], repeat: int, cache: str) -> dict:
    """One child's best wall and CPU time and its fuel figure."""
    env = dict(os.environ, MDLSIM_CACHE=cache)
    out = subprocess.run([python, "-c", CHILD, str(root), *case, str(repeat)], capture_output=True, text=True,
                         check=True, env=env).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--against-python", required=True)
    ap.add_argument("--against-root", required=True)
    ap.add_argument("--models", nargs="+", default=["BasicPowertrain"])
    ap.add_argument("--cycles", nargs="+", default=["NEDC", "FTP75"])
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "inverse_against.md"))
    args = ap.parse_args(argv)
    sides = {"this": (sys.executable, ROOT), "other": (args.against_python, Path(args.against_root))}
    lines = ["| model | cycle | this: best wall / CPU (ms) | other: best wall / CPU (ms) | CPU this/other | "
             "fuel this / other (l/100 km) |", "|---|---|---|---|---|---|"]
    for case in [(m, c) for m in args.models for c in args.cycles]:
        best = {k: {"wall": float("inf"), "cpu": float("inf")} for k in sides}
        for _ in range(args.rounds):
            for key, (python, root) in sides.items():
                got = side(python, root, case, args.repeat, f"/tmp/mdlsim_inverse_against_{key}")
                best[key] = {"wall": min(best[key]["wall"], got["wall"]), "cpu": min(best[key]["cpu"], got["cpu"]),
                             "fuel": got["fuel"]}
        this, other = best["this"], best["other"]
        lines.append(f"| {case[0]} | {case[1]} | {1e3 * this['wall']:.3f} / {1e3 * this['cpu']:.3f} | "
                     f"{1e3 * other['wall']:.3f} / {1e3 * other['cpu']:.3f} | {this['cpu'] / other['cpu']:.3f} | "
                     f"{this['fuel']:.6f} / {other['fuel']:.6f} |")
        print(lines[-1], flush=True)
    revision = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True).stdout.strip()
    other_rev = subprocess.run(["git", "-C", args.against_root, "rev-parse", "--short", "HEAD"],
                               capture_output=True, text=True).stdout.strip()
    text = ["# The inverse drive-cycle run against another checkout", "",
            f"`python bench/bench_inverse_against.py --against-root <{other_rev}> --repeat {args.repeat} "
            f"--rounds {args.rounds}` at {revision} (load average {os.getloadavg()[0]:.1f} at the end). "
            "Best of the repeats over all rounds; the two sides take turns.", "", *lines, ""]
    Path(args.out).write_text("\n".join(text), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
