"""Shared helpers of the language tests: a model of tests/language/models (or a text written in a
temporary folder) compiled forward, simulated, and its trajectories compared with a reference."""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from mdlsim.compiler.pipeline import Options, generate, import_text
from mdlsim.dsl.diagnostics import MdlError

MODELS = Path(__file__).resolve().parent / "models"
#: the agreement asked of every model with its reference (relative to the variable's magnitude)
RTOL = 1e-6
#: the integrator's tolerances for the runs compared with references
SOLVER_TOL = 1e-11


def model_path(name: str) -> str:
    return str(MODELS / name)


@functools.lru_cache(maxsize=None)
def forward(path: str, model: str | None = None):
    """The generated forward module of the class ``model`` of ``path`` (compiled once a session)."""
    text, _ = generate(path, "forward", Options(model=model))
    tag = (Path(path).stem + "_" + (model or "")).replace(".", "_")
    return import_text(text, "mdlsim_language_" + tag)


def simulate(path: str, model: str | None = None, t_end: float = 1.0, n: int = 101, p=None):
    """The forward run of a model without inputs (or with its inputs at 0) over [0, t_end]."""
    mod = forward(path, model)
    t = np.linspace(0.0, t_end, n)
    u = np.zeros((len(mod.INPUTS), n))
    return mod.simulate(t, u, p=p, rtol=SOLVER_TOL, atol=SOLVER_TOL)


def relative_error(ours, reference) -> float:
    """max |ours - reference| / max |reference| (the reference's magnitude, at least 1e-12)."""
    ours, reference = np.asarray(ours, dtype=float), np.asarray(reference, dtype=float)
    return float(np.max(np.abs(ours - reference)) / max(np.max(np.abs(reference)), 1e-12))


def messages(path: str, model: str | None = None) -> list[tuple[int, int, str]]:
    """(line, column, message) of each error the compile of ``path`` reports ([] when it compiles)."""
    try:
        generate(path, "forward", Options(model=model))
    except MdlError as err:
        return [(d.span.line, d.span.column, d.message) if d.span else (0, 0, d.message)
                for d in err.diagnostics]
    return []


def rumoca_run(path: str, model: str, t_end: float, dt: float, tmp_dir: Path) -> dict[str, np.ndarray]:
    """rumoca's forward run of the class ``model`` of ``path`` (copied as a .mo file into
    ``tmp_dir``) with tight tolerances: name -> trajectory, ``time`` included."""
    import rumoca

    target = Path(tmp_dir) / (Path(path).stem + ".mo")
    target.write_text(Path(path).read_text(encoding="utf-8"), encoding="utf-8")
    compiled = rumoca.Session(roots=[str(tmp_dir)]).load(str(target), model=model)
    run = compiled.simulate(t=(0.0, t_end), dt=dt, config=rumoca.SimConfig(rtol=1e-10, atol=1e-12)).to_dict()
    return {"time": np.asarray(run["time"], dtype=float),
            **{k: np.asarray(v, dtype=float) for k, v in run["data"].items()}}
