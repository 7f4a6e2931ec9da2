"""Compile time of the shipped models (models/*.mdl), this checkout against another revision of
the compiler, in one run (issue 14: the language work must not make them slower by more than
10 %). Run from the repository root:

    python bench/bench_compile_shipped.py --against REV [--this HEAD] [--rounds 3] [--out FILE.md]

Both compilers are taken from git (``git archive`` of REV and of ``--this``, HEAD by default, so
that edits made while the bench runs do not change what it measures) and read the same sources:
this checkout's models and .mdl library are copied into both trees. Each compile is
``pipeline.generate`` of one model in one mode (forward, inverse), cold (a fresh process, an
empty module cache), timed after the imports; the two compilers take turns, ``--rounds`` times
each, and the table shows the best of each and the ratio this / REV.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: the folders of the repository that are the packages mdlsim.<name> (pyproject's package-dir)
PACKAGES = ("dsl", "compiler", "stdlib", "models")
MODES = ("forward", "inverse")

TIMED = r"""
import json, sys, time
from mdlsim.compiler.pipeline import Options, generate
import mdlsim.compiler.flatten, mdlsim.compiler.symbolic, mdlsim.compiler.structure  # imports not timed
path, mode = sys.argv[1], sys.argv[2]
t0 = time.perf_counter()
try:
    generate(path, mode, Options())
    print(json.dumps({"s": time.perf_counter() - t0, "where": mdlsim.compiler.__file__}))
except Exception as exc:
    print(json.dumps({"error": f"{type(exc).__name__}: {str(exc).splitlines()[0][:120]}",
                      "where": mdlsim.compiler.__file__}))
"""


def revision_tree(rev: str, tmp: Path) -> Path:
    """A folder with ``mdlsim`` as revision ``rev``'s compiler over this checkout's models and
    library, importable by putting the folder on PYTHONPATH."""
    tmp.mkdir(parents=True)
    src = tmp / "src"
    src.mkdir()
    archive = subprocess.run(["git", "archive", rev, *PACKAGES], cwd=ROOT, capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    for sub in ("models", "stdlib/Powertrain"):
        shutil.rmtree(src / sub, ignore_errors=True)
        shutil.copytree(ROOT / sub, src / sub)
    package = tmp / "path" / "mdlsim"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    for name in PACKAGES:
        (package / name).symlink_to(src / name)
    return tmp / "path"


def compile_once(python_path: str, model: Path, mode: str, cache: Path) -> dict:
    env = dict(os.environ, MDLSIM_CACHE=str(cache), PYTHONPATH=python_path)
    env.pop("MDLPATH", None)
    shutil.rmtree(cache, ignore_errors=True)
    out = subprocess.run([sys.executable, "-c", TIMED, str(model), mode], capture_output=True, text=True,
                         env=env, cwd=ROOT, timeout=900)
    try:
        return json.loads(out.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        return {"error": (out.stderr.strip().splitlines() or ["no output"])[-1][:120]}


def measure(trees: dict[str, Path], models: list[Path], rounds: int, tmp: Path) -> dict:
    """Per (model, mode): the times of each compiler ("rev", "this") and their errors."""
    times: dict = {}
    for model in models:
        for mode in MODES:
            entry = times.setdefault((model.name, mode), {"rev": [], "this": [], "errors": {}})
            for _ in range(rounds):
                for who, tree in trees.items():
                    res = compile_once(str(tree), model, mode, tmp / "cache")
                    if "error" in res:
                        entry["errors"][who] = res["error"]
                        continue
                    assert str(tree) in res["where"], res["where"]        # the tree's compiler ran
                    entry[who].append(res["s"])
    return times


def table(times: dict, rev: str) -> list[str]:
    lines = [f"| model | mode | {rev} best (s) | this best (s) | ratio this / {rev} |", "|---|---|---|---|---|"]
    total = {"rev": 0.0, "this": 0.0}
    for (name, mode), entry in times.items():
        if entry["rev"] and entry["this"]:
            a, b = min(entry["rev"]), min(entry["this"])
            total["rev"] += a
            total["this"] += b
            lines.append(f"| {name} | {mode} | {a:.2f} | {b:.2f} | {b / a:.2f} |")
        else:
            why = "; ".join(f"{k}: {v}" for k, v in entry["errors"].items())
            lines.append(f"| {name} | {mode} | - | - | not compared ({why}) |")
    if total["rev"]:
        lines.append(f"| all compared | both | {total['rev']:.2f} | {total['this']:.2f} | "
                     f"{total['this'] / total['rev']:.2f} |")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", required=True, metavar="REV", help="the compiler revision to compare with")
    ap.add_argument("--this", default="HEAD", metavar="REV", help="the compiler measured (default HEAD)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--models", nargs="*", help="model files (default: models/*.mdl)")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "compile_shipped.md"),
                    help="the table (default bench/results/compile_shipped.md)")
    args = ap.parse_args(argv)
    models = [Path(m).resolve() for m in args.models] if args.models else sorted((ROOT / "models").glob("*.mdl"))
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"rev": revision_tree(args.against, Path(tmp) / "rev"),
                 "this": revision_tree(args.this, Path(tmp) / "this")}
        times = measure(trees, models, args.rounds, Path(tmp))
    head = subprocess.run(["git", "rev-parse", "--short", args.this], cwd=ROOT, capture_output=True, text=True).stdout
    machine = f"CPython {platform.python_version()}, {platform.machine()}, {os.cpu_count()} CPUs"
    load = os.getloadavg()[0]
    text = ["# Compile time of the shipped models", "",
            f"`python bench/bench_compile_shipped.py --against {args.against} --rounds {args.rounds}`, this = "
            f"{head.strip()}, on {machine}; load average {load:.1f} at the end.", ""] + table(times, args.against) + [
            "", "Each entry is `pipeline.generate` of the model in a fresh process with an empty module cache "
            "(imports not timed), the best of the rounds; the two compilers read the same model and library "
            "files and take turns. The machine is shared: compare the ratios of one run."]
    Path(args.out).write_text("\n".join(text) + "\n")
    print("\n".join(text))
    return 0


if __name__ == "__main__":
    sys.exit(main())
