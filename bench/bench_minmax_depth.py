"""Compile time of an inverse model against the nesting depth of a min/max saturation chain.

The model (written out below): der(x) = chain(x) + v, der(v) = u - 0.5 v, y = x, inverted for u;
chain(x) = min(max(min(x, b0), b1), b2)... of the given depth, its bounds numbers ("const") or
parameters ("param"). y' = chain(x) + v is differentiated for the relative degree (2), so the
chain and its derivative reach the inverse's alpha and beta. Each compile runs in its own
process (``mdlc compile --mode inverse``, an empty cache) with a time limit.

    python bench/bench_minmax_depth.py [--depths 1,2,4,6,8,10,12,16,20] [--limit 120] [--out FILE]
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

OUT = Path(__file__).resolve().parent / "results" / "minmax_depth.md"
KINDS = ("const", "param")


def bound(kind: str, k: int) -> str:
    value = 2 + k if k % 2 == 0 else -2 - k
    return str(value) if kind == "const" else f"b{k}"


def chain(depth: int, kind: str, inner: str = "x") -> str:
    e = inner
    for k in range(depth):
        e = f"min({e}, {bound(kind, k)})" if k % 2 == 0 else f"max({e}, {bound(kind, k)})"
    return e


def model(depth: int, kind: str) -> str:
    params = "".join(f"  parameter Real b{k} = {2 + k if k % 2 == 0 else -2 - k};\n"
                     for k in range(depth)) if kind == "param" else ""
    return (f"model Sat\n  \"a position fed back through a chain of {depth} saturations\"\n{params}"
            "  input Real u(start = 0);\n  output Real y;\n  Real x(start = 0);\n  Real v(start = 0);\n"
            f"equation\n  der(x) = {chain(depth, kind)} + v;\n  der(v) = u - 0.5*v;\n  y = x;\n"
            "  annotation(inverse(inputs = {u}, outputs = {y}));\nend Sat;\n")


def compile_time(depth: int, kind: str, limit: float) -> tuple[float | None, str]:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "Sat.mdl"
        path.write_text(model(depth, kind))
        env_cache = {"MDLSIM_CACHE": str(Path(tmp) / "cache")}
        started = time.perf_counter()
        try:
            proc = subprocess.run([sys.executable, "-m", "mdlsim.compiler.cli", "compile", str(path), "--mode",
                                   "inverse", "-o", str(Path(tmp) / "Sat.py")], capture_output=True, text=True,
                                  timeout=limit, env={**_environ(), **env_cache})
        except subprocess.TimeoutExpired:
            return None, f"> {limit:g} s (stopped)"
        took = time.perf_counter() - started
        if proc.returncode != 0:
            return took, "exit %d: %s" % (proc.returncode, (proc.stderr or proc.stdout).strip().splitlines()[0][:90])
        return took, "ok"


def _environ() -> dict:
    import os
    return dict(os.environ)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--depths", default="1,2,4,6,8,10,12,16,20")
    ap.add_argument("--limit", type=float, default=120.0)
    ap.add_argument("--kinds", default=",".join(KINDS))
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args()
    rows = ["| bounds | depth | compile [s] | outcome |", "|---|---:|---:|---|"]
    for kind in args.kinds.split(","):
        stop = False
        for depth in (int(d) for d in args.depths.split(",")):
            if stop:
                rows.append(f"| {kind} | {depth} | - | not run (a smaller depth hit the limit) |")
                continue
            took, outcome = compile_time(depth, kind, args.limit)
            stop = took is None
            rows.append(f"| {kind} | {depth} | {'-' if took is None else f'{took:.2f}'} | {outcome} |")
            print(rows[-1], flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("# Compile time against min/max nesting depth\n\n"
                              "`python bench/bench_minmax_depth.py` (each compile a fresh process, empty cache)\n\n"
                              + "\n".join(rows) + "\n")
    print(f"table: {args.out}")


if __name__ == "__main__":
    main()
