"""Forward simulation next to rumoca (issue 7): rumoca, a Modelica compiler with a Rust simulator
(PyPI ``rumoca``, an optional ``bench`` dependency), runs *our own* model files with the same input
signals as our forward ``simulate`` on the same output grid, in the same process.

    python bench/bench_rumoca.py [--repeat 5] [--out bench/results/rumoca.md]

How the inputs are given to rumoca. rumoca 0.10 has no time-varying input signals
(``Model.simulate(inputs={...})`` takes constants; a callable raises "time-varying inputs= are a
fast-follower"), so each model is instantiated in a small wrapper whose modifiers bind the inputs
to expressions of ``time``::

    model BasicPowertrainIndex1Bench
      import Powertrain.Functions.throttleFlow;   // rumoca resolves the model's import in the wrapper's scope
      BasicPowertrainIndex1 plant(A_eff = 1e-4 + 5e-5*sin(0.1*time), gear = 2, ...);
    end BasicPowertrainIndex1Bench;

(``extends Model(A_eff = <expr of time>)`` loads but fails to simulate: "numeric evaluation
depends on a runtime coordinate"; equations for the inherited inputs make the model unbalanced.)
The same expression strings are evaluated with NumPy on our grid and passed to our ``simulate`` as
input arrays (linear between samples; the gear as a known input).

Which models rumoca can simulate. The library and the models are copied as ``.mo`` files (rumoca
reads Modelica file names); the one non-Modelica annotation (``inverse(...)``) is ignored by it.
The shipped basic powertrains (``BasicPowertrain.mdl``, ``BasicPowertrainFlat.mdl``) are index 2
(the engine inertia is geared rigidly to the vehicle mass, ``omega_e = max(i_g*omega_w,
omega_idle)``): rumoca has no index reduction and reports them structurally singular. So the basic
powertrain is compared on ``BasicPowertrainIndex1``: the flat file with its one index-2 equation
differentiated by hand (``J_e*der(omega_e) = ...`` becomes ``J_e*(if i_g*omega_w > omega_idle
then i_g*der(v)/r else 0) = ...``: what our compiler's index reduction does), written from
``models/BasicPowertrainFlat.mdl`` by a text substitution and fed to both tools; our run of the
shipped files shows it is the same computation. The flexible powertrain and the diesel engine
are index 1 and are run from the shipped files as they are.

Timings are wall times of the simulate call, best and median of ``--repeat`` after a first call
(compilation excluded, reported apart: rumoca's ``Session().load(...)``; ours the cold generation
``load(...)`` into an empty cache, and numba's compile of the model at the first compiled run,
which numba caches on disk). Tolerances: each tool's defaults (ours rtol 1e-6, atol 1e-8 of each
state's scale; rumoca's defaults, the same results as rtol = atol = 1e-6) for the timings, and
tight ones (rtol 1e-10 for both, atol 1e-12 for rumoca) to show the trajectories converge to the
same solution.
"""
from __future__ import annotations

import argparse
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mdlsim.compiler.pipeline import load  # noqa: E402

LIBRARY = ROOT / "stdlib" / "Powertrain"
MODELS = ROOT / "models"
INDEX2_LINE = "  J_e*der(omega_e) = T_cr - T_e;\n"
INDEX1_LINE = "  J_e*(if i_g*omega_w > omega_idle then i_g*der(v)/r else 0) = T_cr - T_e;\n"
BASIC_INPUTS = {"A_eff": "1e-4 + 5e-5*sin(0.1*time)"}
# iteration guesses for rumoca's initial algebraic solve (m_ac/m_f = AF_s*lambda divides by m_f,
# whose default guess 0 gives inf); they do not change the solution
BASIC_GUESSES = "m_f(start=1e-5), m_ac(start=1.5e-4), omega_e(start=83.78)"


@dataclass
class Case:
    name: str                         # the model class (and file stem)
    inputs: dict                      # input -> Modelica expression of time
    known: dict                       # known input -> constant
    t_end: float
    dt: float
    guesses: str = ""                 # extra modifiers for rumoca's wrapper
    source: Path | None = None        # None: models/<name>.mdl
    note: str = ""
    ours_only_methods: tuple = ()


CASES = [
    Case("BasicPowertrain", BASIC_INPUTS, {"gear": 2}, 1180.0, 0.1, note="shipped, composed (index 2)"),
    Case("BasicPowertrainFlat", BASIC_INPUTS, {"gear": 2}, 1180.0, 0.1, guesses=BASIC_GUESSES,
         note="shipped, flat (index 2)"),
    Case("BasicPowertrainIndex1", BASIC_INPUTS, {"gear": 2}, 1180.0, 0.1, guesses=BASIC_GUESSES,
         note="the flat file, index-2 equation differentiated by hand"),
    Case("FlexPowertrain", {"A_eff": "3.8e-5 + 1e-5*sin(0.1*time)"}, {"gear": 2}, 100.0, 0.1,
         note="shipped, composed"),
    Case("DieselEGRVGT", {"u_egr": "1.2e-4 + 2e-5*sin(0.5*time)", "A_vgt": "3.8e-5 + 5e-6*sin(0.3*time)"}, {},
         10.0, 0.01, note="shipped, composed"),
]
TIGHT = {"rtol": 1e-10, "atol": 1e-12}


def signal(expr: str, t: np.ndarray) -> np.ndarray:
    """A Modelica expression of ``time`` (sin, cos, exp, arithmetic) evaluated with NumPy."""
    env = {"sin": np.sin, "cos": np.cos, "exp": np.exp, "sqrt": np.sqrt, "time": t, "__builtins__": {}}
    return np.broadcast_to(np.asarray(eval(expr, env), dtype=float), t.shape).copy()


def index1_source() -> str:
    """models/BasicPowertrainFlat.mdl with the index-2 equation differentiated by hand."""
    src = (MODELS / "BasicPowertrainFlat.mdl").read_text(encoding="utf-8")
    if INDEX2_LINE not in src:
        raise RuntimeError("BasicPowertrainFlat.mdl changed: the engine inertia equation to differentiate is gone")
    return (src.replace(INDEX2_LINE, INDEX1_LINE)
               .replace("model BasicPowertrainFlat", "model BasicPowertrainIndex1", 1)
               .replace("end BasicPowertrainFlat;", "end BasicPowertrainIndex1;"))


def index1_file() -> Path:
    """BasicPowertrainIndex1.mdl at a stable path (rewritten only when its text changes), so that
    our cache and numba's cache of its compiled functions are reused from run to run."""
    text = index1_source()
    mdl = Path(tempfile.gettempdir()) / "mdlsim-bench" / "BasicPowertrainIndex1.mdl"
    mdl.parent.mkdir(parents=True, exist_ok=True)
    if not mdl.is_file() or mdl.read_text(encoding="utf-8") != text:
        mdl.write_text(text, encoding="utf-8")
    return mdl


def lsoda_run(t_end: float = 300.0):
    """The basic powertrain's forward LSODA run of the comparison (over ``t_end`` s), to profile."""
    case = next(c for c in CASES if c.name == "BasicPowertrainIndex1")
    fw = load(index1_file(), "forward")
    t = np.round(np.arange(0.0, t_end + case.dt / 2, case.dt), 10)
    u = np.array([signal(case.inputs[n], t) for n in fw.INPUTS])
    return lambda: fw.simulate(t, u, w=dict(case.known), method="LSODA")


def mo_tree(root: Path) -> dict[str, Path]:
    """The library and the models as .mo files under ``root`` (and the .mdl files we compile)."""
    for f in LIBRARY.rglob("*.mdl"):
        target = root / f.relative_to(LIBRARY.parent).with_suffix(".mo")
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(f, target)
    sources = {}
    for case in CASES:
        if case.name == "BasicPowertrainIndex1":
            mdl = index1_file()
            text = mdl.read_text(encoding="utf-8")
        else:
            mdl = MODELS / f"{case.name}.mdl"
            text = mdl.read_text(encoding="utf-8")
        (root / f"{case.name}.mo").write_text(text, encoding="utf-8")
        sources[case.name] = mdl
    return sources


def wrapper(case: Case) -> tuple[str, str]:
    name = f"{case.name}Bench"
    mods = [f"{k} = {v}" for k, v in case.inputs.items()] + [f"{k} = {v!r}" for k, v in case.known.items()]
    if case.guesses:
        mods.append(case.guesses)
    return name, (f"model {name}\n  import Powertrain.Functions.throttleFlow;\n"
                  f"  {case.name} plant({', '.join(mods)});\nend {name};\n")


def _best(fn, repeat, first_out=None):
    first_t0 = time.perf_counter()
    out = fn()
    first = time.perf_counter() - first_t0
    if first_out is not None:
        first_out.append(out)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, first, times


@dataclass
class Run:
    tool: str
    compile_s: float | None = None
    first_s: float | None = None
    times: list = field(default_factory=list)
    steps: object = None
    error: str = ""
    agree: dict = field(default_factory=dict)       # state -> max |diff| / max |x| (default tolerances)
    agree_tight: dict = field(default_factory=dict)
    extra: str = ""

    @property
    def best(self):
        return min(self.times) if self.times else float("nan")

    @property
    def median(self):
        return statistics.median(self.times) if self.times else float("nan")


def _rumoca_states(data: dict, states) -> dict:
    return {s: np.asarray(data[f"plant.{s}"], dtype=float) for s in states if f"plant.{s}" in data}


def _agreement(t, x, states, t_r, xr: dict) -> dict:
    out = {}
    for i, s in enumerate(states):
        if s in xr:
            other = np.interp(t, t_r, xr[s])
            out[s] = float(np.max(np.abs(other - x[i])) / max(np.max(np.abs(x[i])), 1e-300))
    return out


def run_case(case: Case, tree: Path, source: Path, repeat: int, lsoda_repeat: int) -> dict:
    import rumoca
    t = np.round(np.arange(0.0, case.t_end + case.dt / 2, case.dt), 10)
    rows: list[Run] = []
    # ---- rumoca
    name, text = wrapper(case)
    (tree / f"{name}.mo").write_text(text, encoding="utf-8")
    rr = Run("rumoca " + rumoca.version())
    data = tight_data = None
    try:
        t0 = time.perf_counter()
        model = rumoca.Session(roots=[str(tree)]).load(str(tree / f"{name}.mo"), model=name)
        rr.compile_s = time.perf_counter() - t0
        rr.extra = f"states {', '.join(n.removeprefix('plant.') for n in model.states.names)}"
        res, rr.first_s, rr.times = _best(lambda: model.simulate(t=(0.0, case.t_end), dt=case.dt), repeat)
        d = res.to_dict()
        data = (np.asarray(d["time"], dtype=float), d["data"])
        rr.steps = f"{len(res)} output points"
        t0 = time.perf_counter()
        model.simulate(t=(0.0, 1.0), dt=case.dt)
        rr.extra += f"; a 1-s run costs {1e3 * (time.perf_counter() - t0):.1f} ms (per-call overhead)"
        dt_ = model.simulate(t=(0.0, case.t_end), dt=case.dt, config=rumoca.SimConfig(**TIGHT)).to_dict()
        tight_data = (np.asarray(dt_["time"], dtype=float), dt_["data"])
    except Exception as exc:                                    # report, do not hide
        stage = "simulate" if rr.compile_s is not None else "load"
        rr.error = f"{stage}: {type(exc).__name__}: {' '.join(str(exc).split())[:300]}"
    rows.append(rr)

    # ---- ours: cold compile into an empty cache (in this process), then the runs
    old = os.environ.get("MDLSIM_CACHE")
    with tempfile.TemporaryDirectory() as cache:
        os.environ["MDLSIM_CACHE"] = cache
        try:
            t0 = time.perf_counter()
            load(source, "forward")
            compile_s = time.perf_counter() - t0
        finally:
            if old is None:
                os.environ.pop("MDLSIM_CACHE", None)
            else:
                os.environ["MDLSIM_CACHE"] = old
    fw = load(source, "forward")                                # the user cache: numba's cache lives next to it
    u = np.array([signal(case.inputs[n], t) for n in fw.INPUTS])
    w = dict(case.known)
    from mdlsim.stdlib.runtime import numba_available
    methods = ["LSODA"] + (["compiled"] if numba_available() and getattr(fw, "NUMBA_READY", False) else [])
    ours_x = {}
    for method in methods:
        ro = Run(f"mdlsim {method}", compile_s=compile_s)
        try:
            n = lsoda_repeat if method == "LSODA" else repeat
            first = []
            res, ro.first_s, ro.times = _best(lambda: fw.simulate(t, u, w=w, method=method), n, first)
            ro.steps = res.stats.get("steps")
            ro.extra = str(res.stats.get("method") or "scipy LSODA")
            if method == "LSODA" and res.stats.get("rhs_evaluations"):
                ro.extra += (f"; {res.stats['rhs_evaluations']} rhs calls, "
                             f"{1e6 * ro.best / res.stats['rhs_evaluations']:.1f} µs of wall per call")
            if method.startswith("compiled"):
                ro.extra += (f"; numba compile (or load from its disk cache) in the first run "
                             f"{first[0].stats.get('compile_time', 0.0):.2f} s")
            x = np.asarray(res.x)
            ours_x[method] = x
            if data is not None:
                ro.agree = _agreement(t, x, fw.STATES, data[0], _rumoca_states(data[1], fw.STATES))
            if tight_data is not None and method == methods[-1]:
                tight = fw.simulate(t, u, w=w, method=method, rtol=TIGHT["rtol"])
                ro.agree_tight = _agreement(t, np.asarray(tight.x), fw.STATES, tight_data[0],
                                            _rumoca_states(tight_data[1], fw.STATES))
        except Exception as exc:
            ro.error = f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}"
        rows.append(ro)
    return {"case": case, "rows": rows, "t": t, "states": fw.STATES, "x": ours_x, "n_points": t.size}


def measure(repeat: int = 5, lsoda_repeat: int = 2) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp)
        sources = mo_tree(tree)
        results = [run_case(c, tree, sources[c.name], repeat, lsoda_repeat) for c in CASES]
    # the hand-reduced basic powertrain against our runs of the shipped files (same computation?)
    by = {r["case"].name: r for r in results}
    same = {}
    ref = by["BasicPowertrainIndex1"]["x"]
    for shipped in ("BasicPowertrain", "BasicPowertrainFlat"):
        for method, x in by[shipped]["x"].items():
            if method in ref:
                same[(shipped, method)] = float(np.max(np.abs(x - ref[method]) / np.max(np.abs(ref[method]), axis=1,
                                                                                       keepdims=True)))
    return {"results": results, "same": same, "repeat": repeat, "lsoda_repeat": lsoda_repeat}


def ratios(res: dict) -> list[dict]:
    """ours / rumoca per case and method (best of the repeats)."""
    out = []
    for r in res["results"]:
        rum = r["rows"][0]
        for ro in r["rows"][1:]:
            out.append({"case": r["case"].name, "method": ro.tool, "ours_ms": 1e3 * ro.best,
                        "rumoca_ms": 1e3 * rum.best if not rum.error else float("nan"),
                        "ratio": ro.best / rum.best if not rum.error and not ro.error else float("nan")})
    return out


def basic_ratio(res: dict) -> dict:
    """The target's figure: forward basic powertrain (the index-1 file both tools run), ours / rumoca."""
    rs = [q for q in ratios(res) if q["case"] == "BasicPowertrainIndex1"]
    best = min(rs, key=lambda q: q["ratio"] if q["ratio"] == q["ratio"] else float("inf"))
    return {"rows": rs, "best": best}


def verdict_text(b: dict) -> str:
    """'met'/'missed' per method for the target 'within 3x of rumoca'."""
    parts = [f"{q['method']}: {q['ratio']:.2f}× rumoca's time ({q['ours_ms']:.1f} ms vs {q['rumoca_ms']:.1f} ms), "
             f"{'met' if q['ratio'] <= 3 else 'missed'}" for q in b["rows"]]
    best = b["best"]
    return (f"forward basic powertrain with given inputs within 3× of rumoca: "
            f"**{'met' if best['ratio'] <= 3 else 'missed'}** with {best['method']} ({'; '.join(parts)})")


def _f(x, spec=".3g"):
    return "" if x is None or (isinstance(x, float) and x != x) else format(x, spec)


def _agree(d: dict) -> str:
    return ", ".join(f"{k} {v:.1e}" for k, v in d.items()) if d else ""


def markdown(res: dict, heading: str = "#") -> str:
    h2 = heading + "#"
    out = [f"{heading} Forward simulation: mdlsim vs rumoca on our own model files", "",
           "The same `.mdl` file in both tools, the same input signals (rumoca: modifiers of a wrapper "
           "instance, expressions of `time`; ours: the expressions sampled on the grid), the same output grid. "
           f"Wall time of the simulate call: best / median of {res['repeat']} runs after a first one "
           f"(scipy LSODA: of {res['lsoda_repeat']}); compile times apart. Agreement: max over the grid "
           "of |ours − rumoca| / max |ours| per state, at each tool's default tolerances and at tight ones "
           "(rtol 1e-10; rumoca's default absolute tolerance, about 1e-6, is coarse for the shaft torsion "
           "theta_d of a few mrad, hence its larger default-tolerance difference).", ""]
    for r in res["results"]:
        c = r["case"]
        ins = ", ".join(f"{k} = {v}" for k, v in {**c.inputs, **c.known}.items())
        out += [f"{h2} {c.name} ({c.note}); 0 … {c.t_end:g} s, output every {c.dt:g} s ({r['n_points']} points)", "",
                f"Inputs: {ins}.", "",
                "| tool | compile [s] | first run [s] | best [ms] | median [ms] | steps | "
                "agreement with rumoca (default tol.) | (tight tol.) | note |",
                "|---|---:|---:|---:|---:|---:|---|---|---|"]
        for ro in r["rows"]:
            if ro.error and not ro.times:
                out.append(f"| {ro.tool} | {_f(ro.compile_s)} | | | | | | | **failed** ({ro.error}) |")
                continue
            out.append(f"| {ro.tool} | {_f(ro.compile_s)} | {_f(ro.first_s)} | {_f(1e3 * ro.best, '.1f')} | "
                       f"{_f(1e3 * ro.median, '.1f')} | {ro.steps if ro.steps is not None else ''} | "
                       f"{_agree(ro.agree)} | {_agree(ro.agree_tight)} | "
                       f"{ro.extra}{'; ' + ro.error if ro.error else ''} |")
        out.append("")
    out += [f"{h2} Ratios (best of the repeats)", "",
            "| model | ours | ours [ms] | rumoca [ms] | ours / rumoca |", "|---|---|---:|---:|---:|"]
    for q in ratios(res):
        out.append(f"| {q['case']} | {q['method']} | {_f(q['ours_ms'], '.1f')} | {_f(q['rumoca_ms'], '.1f')} | "
                   f"{_f(q['ratio'], '.2f')} |")
    out += ["", "Our shipped basic powertrain files against the hand-reduced one (max over states of "
            "max |Δx| / max |x|, same method): "
            + ", ".join(f"{k[0]} ({k[1]}) {v:.1e}" for k, v in res["same"].items()) + ".", ""]
    return "\n".join(out)


def limits_text(res: dict) -> str:
    """What limits us where we are slower than rumoca."""
    lines = []
    for r in res["results"]:
        for ro in r["rows"][1:]:
            if "LSODA" in ro.tool and ro.times and ro.extra:
                lines.append(f"{r['case'].name}: {ro.extra}")
    return ("with scipy's LSODA (our default method) the interpreter: every right-hand-side "
            "evaluation is a call into the generated Python/NumPy function on a handful of scalars "
            "(plus solve_ivp's own Python per step, the analytic Jacobian likewise), tens of µs each, "
            "where rumoca's residuals and integrator are compiled Rust; LSODA also takes about four times "
            "the steps of the Rosenbrock method on the basic powertrain (the manifold pressure makes it "
            "mildly stiff). The compiled integrator (`method='compiled'`: the model's functions and a "
            "Rosenbrock/Dormand–Prince kernel compiled by numba) removes the interpreter from the loop. "
            + ("Measured: " + "; ".join(lines) + "." if lines else ""))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--lsoda-repeat", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "rumoca.md"))
    args = ap.parse_args(argv)
    load_before = os.getloadavg()
    res = measure(args.repeat, args.lsoda_repeat)
    load_after = os.getloadavg()
    b = basic_ratio(res)
    verdict = verdict_text(b)
    text = markdown(res)
    machine = (f"{platform.machine()}, {os.cpu_count()} CPUs (shared), Python {platform.python_version()}, "
               f"NumPy {np.__version__}; load average (1 min) {load_before[0]:.2f} before, {load_after[0]:.2f} after")
    text = text.replace("\n\n", f"\n\n`python bench/bench_rumoca.py --repeat {args.repeat}` on {machine}.\n\n", 1)
    text += (f"\nTarget: {verdict}. (Measured on BasicPowertrainIndex1: "
             "rumoca cannot simulate the shipped index-2 files.)\n\n")
    text += "What limits us: " + limits_text(res) + "\n"
    print(text)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
