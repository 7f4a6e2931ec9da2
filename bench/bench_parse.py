"""Parse time of a generated 10,000-line .mdl model (issue 2: target under 1 s on this machine).

The generated model looks like the shipped ones (models/*.mdl), only much longer: parameters and
variables with modifiers and descriptions, comment lines, and acausal equations with products,
powers, der(), function calls and if-expressions. Run from the repository root:

    python bench/bench_parse.py [--lines 10000] [--repeat 5] [--against REV]

It prints a table and writes bench/results/parse.md.
"""
from __future__ import annotations

import argparse
import gc
import os
import platform
import random
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mdlsim.dsl.lr import driver_table  # noqa: E402
from mdlsim.dsl.parser import parse, scan  # noqa: E402

UNITS = ["kg", "m", "m/s", "Pa", "K", "N.m", "rad/s", "kg/s", "m3", "J/(kg.K)", "1"]
FUNCS = ["sqrt", "exp", "log", "sin", "cos", "tanh", "abs"]


def _declarations(rnd: random.Random, n_decl: int) -> tuple[list[str], list[str], list[str]]:
    """``n_decl`` declaration lines (parameters, variables, some comments) drawn from ``rnd``:
    (parameter names, variable names, lines)."""
    params, variables = [], []
    decl_lines = []
    k = 0
    while len(decl_lines) < n_decl:
        k += 1
        choice = rnd.random()
        if choice < 0.04:
            decl_lines.append(f"  // ---- group {k}: parameters and variables of subsystem {k % 17}")
        elif choice < 0.5:
            name = f"p_{k}"
            params.append(name)
            if rnd.random() < 0.8:
                value = f"{rnd.uniform(0.01, 2000):.5g}"
            else:
                value = f"{rnd.uniform(1, 9):.3f}e-{rnd.randint(1, 5)}"
            unit = rnd.choice(UNITS)
            mods = f'(unit="{unit}", min=0)' if rnd.random() < 0.6 else f'(unit="{unit}", min=0, max=1e4)'
            decl_lines.append(f'  parameter Real {name}{mods} = {value} "Parameter {k} of the {unit} kind";')
        else:
            name = f"x_{k}"
            variables.append(name)
            unit = rnd.choice(UNITS)
            decl_lines.append(f'  Real {name}(unit="{unit}", start={rnd.uniform(0, 1e5):.4g}, nominal=1e5) '
                              f'"Variable {k} ({unit})";')
    return params, variables, decl_lines


def _equations(rnd: random.Random, params: list[str], variables: list[str], n_eq: int) -> list[str]:
    """``n_eq`` equation lines (some continued on a second line, some comments) over the declared
    names, drawn from ``rnd``."""
    eq_lines = []

    def operand() -> str:
        r = rnd.random()
        if r < 0.45:
            return rnd.choice(params)
        if r < 0.9:
            return rnd.choice(variables)
        return f"{rnd.uniform(0.1, 100):.4g}"

    def term() -> str:
        r = rnd.random()
        if r < 0.5:
            return f"{operand()}*{operand()}"
        if r < 0.7:
            return f"{operand()}*{operand()}/{operand()}"
        if r < 0.8:
            return f"{operand()}^2"
        if r < 0.9:
            return f"{rnd.choice(FUNCS)}({operand()}/{operand()})"
        return f"({operand()} - {operand()})*{operand()}"

    j = 0
    while len(eq_lines) < n_eq:
        j += 1
        r = rnd.random()
        lhs = variables[j % len(variables)]
        if r < 0.04:
            eq_lines.append(f"  // ({j % 14 + 1}.{j % 9}) balance of subsystem {j}")
        elif r < 0.35:
            eq_lines.append(f"  {operand()}*der({lhs}) = {term()} - {term()} + {operand()};")
        elif r < 0.45:
            eq_lines.append(f"  {lhs} = if {operand()} > {operand()} then {term()} else {term()};")
        elif r < 0.55 and n_eq - len(eq_lines) > 2:
            eq_lines.append(f"  {lhs} = {term()} + {term()}")
            eq_lines.append(f"        - {term()};")
        else:
            eq_lines.append(f"  {lhs} = {term()} + {term()} - {operand()};")
    return eq_lines


def generate(n_lines: int, seed: int = 1) -> str:
    """A model of about ``n_lines`` lines: half declarations, half equations, some comments."""
    rnd = random.Random(seed)
    n_body = n_lines - 4
    n_decl = n_body // 2
    params, variables, decl_lines = _declarations(rnd, n_decl)
    eq_lines = _equations(rnd, params, variables, n_body - len(decl_lines))
    lines = ["model Bench \"Generated for bench/bench_parse.py\""] + decl_lines + ["equation"] + eq_lines
    lines += [f"  annotation(inverse(inputs={{{variables[0]}}}, outputs={{{variables[1]}}}));", "end Bench;"]
    return "\n".join(lines) + "\n"


def tracked_objects(text: str) -> int:
    """How many objects the cyclic garbage collector tracks in the AST of ``text`` (the tracked
    objects a parse leaves, counted after a collection on each side)."""
    gc.collect()
    before = len(gc.get_objects())
    tree = parse(text, "bench.mdl")
    gc.collect()
    after = len(gc.get_objects())
    del tree
    return after - before


#: the parse-speed bar of issue 13: CPU time within this factor of the --against revision's
BAR = 1.3


def _time(fn, repeat: int, clock=time.perf_counter) -> list[float]:
    """Times of ``repeat`` calls of ``fn``; each result is kept until its time is read (a parsed
    model is kept by its user: freeing it is not part of parsing)."""
    out = []
    for _ in range(repeat):
        t0 = clock()
        result = fn()
        out.append(clock() - t0)
        del result
    return out


FRESH = r"""
import sys, time
t0 = time.perf_counter()
from mdlsim.dsl.lr import driver_table
from mdlsim.dsl.parser import parse
from mdlsim.dsl.tables import GRAMMAR_FILE, build_table
t1 = time.perf_counter()
driver_table()
t2 = time.perf_counter()
text = open(sys.argv[1], encoding="utf-8").read()
t3 = time.perf_counter()
tree = parse(text, sys.argv[1])
t4 = time.perf_counter()
build_table(GRAMMAR_FILE.read_text())
t5 = time.perf_counter()
print(t1 - t0, t2 - t1, t4 - t3, t5 - t4)
"""


AGAINST = r"""
import importlib.util, sys, time, types
from pathlib import Path
dsl = Path(sys.argv[1])            # a dsl/ folder, imported as mdlsim.dsl (the front end imports nothing else)
sys.modules["mdlsim"] = types.ModuleType("mdlsim")
sys.modules["mdlsim"].__path__ = []
spec = importlib.util.spec_from_file_location("mdlsim.dsl", dsl / "__init__.py", submodule_search_locations=[str(dsl)])
sys.modules["mdlsim.dsl"] = importlib.util.module_from_spec(spec)
spec.loader.exec_module(sys.modules["mdlsim.dsl"])
from mdlsim.dsl.parser import parse
assert Path(sys.modules["mdlsim.dsl.parser"].__file__).parent == dsl, sys.modules["mdlsim.dsl.parser"].__file__
text = open(sys.argv[2], encoding="utf-8").read()
parse(text, "bench.mdl")
times, cpu = [], []
for _ in range(int(sys.argv[3])):
    t0, c0 = time.perf_counter(), time.process_time()
    tree = parse(text, "bench.mdl")
    times.append(time.perf_counter() - t0)
    cpu.append(time.process_time() - c0)
    del tree
print(" ".join(map(str, times)))
print(" ".join(map(str, cpu)))
"""


def against(rev: str, path: Path, repeat: int, tmp: Path) -> dict[str, list[float]]:
    """Parse times (wall and CPU) of the text in ``path`` by the ``dsl`` package of git revision
    ``rev`` and by this one, each in its own interpreter, taking turns (twice each), so that both
    see the machine alike."""
    old = tmp / "against"
    old.mkdir()
    archive = subprocess.run(["git", "archive", rev, "dsl"], cwd=ROOT, capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
    times: dict[str, list[float]] = {"rev": [], "this": [], "rev cpu": [], "this cpu": []}
    for _ in range(2):
        for key, root in (("rev", old), ("this", ROOT)):
            res = subprocess.run([sys.executable, "-c", AGAINST, str(root / "dsl"), str(path), str(repeat)],
                                 capture_output=True, text=True, check=True, cwd=tmp)
            wall, cpu = res.stdout.splitlines()
            times[key] += [float(x) for x in wall.split()]
            times[key + " cpu"] += [float(x) for x in cpu.split()]
    return times


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lines", type=int, default=10_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "parse.md"))
    ap.add_argument("--against", metavar="REV", help="also time the parser of git revision REV in the same run")
    args = ap.parse_args(argv)

    text = generate(args.lines)
    n_lines = text.count("\n")
    n_tokens = len(scan(text)) - 1
    driver_table()
    parse(text, "bench.mdl")                  # warm-up

    tok_times = _time(lambda: scan(text), args.repeat)
    parse_times = _time(lambda: parse(text, "bench.mdl"), args.repeat)
    cpu_times = _time(lambda: parse(text, "bench.mdl"), args.repeat, time.process_time)
    tracked = tracked_objects(text)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "Bench.mdl"
        path.write_text(text, encoding="utf-8")
        env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        fresh = []
        for _ in range(3):
            t0 = time.perf_counter()
            res = subprocess.run([sys.executable, "-c", FRESH, str(path)], capture_output=True, text=True,
                                 env=env, check=True)
            wall = time.perf_counter() - t0
            imp, tab, prs, build = (float(x) for x in res.stdout.split())
            fresh.append((wall - build, imp, tab, prs, build))
        if args.against:
            rev = against(args.against, path, args.repeat, Path(tmp))
    fresh.sort()
    f_wall, f_imp, f_tab, f_prs, f_build = fresh[len(fresh) // 2]

    rows = [
        ("file", f"{n_lines} lines, {n_tokens} tokens ({n_tokens / n_lines:.1f} per line), {len(text) / 1024:.0f} KiB"),
        ("tokenize (mdlsim.dsl.parser.scan), best / median",
         f"{min(tok_times):.3f} s / {statistics.median(tok_times):.3f} s"),
        (f"parse (tokens + AST), best of {args.repeat}", f"{min(parse_times):.3f} s"),
        (f"parse, median of {args.repeat}", f"{statistics.median(parse_times):.3f} s"),
        (f"parse, CPU time, best / median of {args.repeat}",
         f"{min(cpu_times):.3f} s / {statistics.median(cpu_times):.3f} s"),
        ("parse throughput", f"{n_lines / min(parse_times):,.0f} lines/s"),
        ("objects the garbage collector tracks in the AST",
         f"{tracked:,} ({1000 * tracked / n_lines:,.0f} per 1,000 lines)"),
        ("fresh process: parse", f"{f_prs:.3f} s"),
        ("fresh process: import mdlsim.dsl.parser", f"{f_imp:.3f} s"),
        ("fresh process: LALR table from cache / built by lark", f"{f_tab:.3f} s / {f_build:.3f} s"),
        ("fresh process: wall time, start to parsed", f"{f_wall:.3f} s"),
        ("load average (1 min) while measuring", f"{load:.2f} on {os.cpu_count()} CPUs"),
    ]
    if args.against:
        cpu_ratio = min(rev['this cpu']) / min(rev['rev cpu'])
        rows += [
            (f"parse by revision {args.against} / by this one, best of {2 * args.repeat}",
             f"{min(rev['rev']):.3f} s / {min(rev['this']):.3f} s (ratio {min(rev['this']) / min(rev['rev']):.2f}; "
             "each in its own interpreter, taking turns)"),
            (f"the same, CPU time, best of {2 * args.repeat}",
             f"{min(rev['rev cpu']):.3f} s / {min(rev['this cpu']):.3f} s (ratio {cpu_ratio:.2f})"),
            (f"bar: CPU time within {BAR}x of {args.against}'s", "met" if cpu_ratio <= BAR else "NOT met"),
        ]
    rows += [
        ("target", f"under 1 s, best of {args.repeat}: wall time "
         + ("met" if min(parse_times) < 1.0 else "NOT met") + ", CPU time "
         + ("met" if min(cpu_times) < 1.0 else "NOT met")),
    ]
    width = max(len(a) for a, _ in rows)
    table = "\n".join(f"{a:<{width}}  {b}" for a, b in rows)
    print(table)

    machine = f"{platform.python_implementation()} {platform.python_version()}, {platform.machine()}, " \
              f"{os.cpu_count()} CPUs"
    md = ["# Parse time of a generated 10,000-line model", "",
          f"`python bench/bench_parse.py --lines {args.lines} --repeat {args.repeat}"
          + (f" --against {args.against}" if args.against else "") + f"` on {machine}.", "",
          "| measure | value |", "|---|---|"]
    md += [f"| {a} | {b} |" for a, b in rows]
    md += ["", "The model mixes parameters and variables with modifiers and descriptions, comment lines and "
           "equations like the shipped models (der(), powers, calls, if-expressions). 'parse' is "
           "`mdlsim.dsl.parser.parse` on the text (tokenizer, LALR driver, AST with spans); the fresh-process "
           "rows run it once in a new interpreter (import, loading the LALR table from dsl/__pycache__ and "
           "building it with lark are timed apart; the wall time excludes the extra build). The machine "
           "is shared: wall times grow with the load average and with other machines on the same host "
           "(then the wall time exceeds the CPU time while nothing else runs here), CPU time much less.", ""]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(md), encoding="utf-8")
    print(f"written {out.relative_to(ROOT) if out.is_relative_to(ROOT) else out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
