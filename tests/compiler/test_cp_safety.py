"""Generated code is safe to import (no model text reaches it unescaped), model names never collide
with the generated code's own names, and the module cache is written atomically (issue 3)."""
from __future__ import annotations

import ast
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from mdlsim.compiler.pipeline import generate, import_text, load

from .helpers import ROOT, module, write

HOSTILE = (Path(__file__).parent / "models" / "Hostile.mdl").read_text(encoding="utf-8")

QUOTED_CLASS = '''
model 'Q"""; import os; os.system("touch PWNED6"); """'
  parameter Real k = 0.5 "\\n#";
  input Real u(start=0);
  output Real x(start=1);
equation
  der(x) = -k*x + u;
end 'Q"""; import os; os.system("touch PWNED6"); """';
'''

ALLOWED_IMPORTS = {"numpy", "math", "sys", "mdlsim.stdlib"}   # and from mdlsim.stdlib only the runtime


def _static_check(text: str) -> None:
    """Only the expected imports, and no call of anything called system, exec, eval or __import__."""
    tree = ast.parse(text)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            assert {a.name for a in node.names} <= ALLOWED_IMPORTS, ast.dump(node)
        elif isinstance(node, ast.ImportFrom):
            assert node.module in ALLOWED_IMPORTS, ast.dump(node)
            assert node.module != "mdlsim.stdlib" or [a.name for a in node.names] == ["runtime"], ast.dump(node)
        elif isinstance(node, ast.Call):
            name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
            assert name not in {"system", "exec", "eval", "__import__", "popen", "open"}, ast.dump(node)


def _no_pwned(*folders) -> None:
    for folder in folders:
        assert not list(Path(folder).glob("PWNED*")), list(Path(folder).glob("PWNED*"))


@pytest.mark.parametrize("mode", ["forward", "inverse"])
def test_hostile_descriptions_and_quoted_identifiers(tmp_path, monkeypatch, mode):
    monkeypatch.chdir(tmp_path)
    path = write(tmp_path, "Hostile", HOSTILE)
    text, _ = generate(path, mode)
    _static_check(text)
    mod = import_text(text, f"mdlsim_test_hostile_{mode}")
    assert mod.STATES == ("'x; import os'", "z")
    assert mod.INPUTS == ("'u\\'; import os'",)
    assert mod.DESCRIPTION == "\"\"\"; import os; os.system('touch PWNED') #"
    assert mod.DESCRIPTIONS["'u\\'; import os'"] == "line one\nline two \"\"\" ''' \\"
    assert mod.UNITS["'x; import os'"] == "m\"; import os; os.system('touch PWNED4') #"
    t = np.linspace(0.0, 2.0, 21)
    if mode == "forward":
        res = mod.simulate(t, np.zeros((1, t.size)), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(res["'x; import os'"], np.exp(-0.5 * t), rtol=1e-8)
        t_switch = 2 * np.log(2)                            # x = 0.5 there
        np.testing.assert_allclose(res["z"], np.clip(t_switch - t, 0, None) * 0 + np.minimum(t, t_switch),
                                   atol=1e-8)
    else:
        x = np.exp(-0.5 * t)
        res = mod.simulate(t, {"'x; import os'": np.array([x, -0.5 * x])}, eta0=[0.0])
        np.testing.assert_allclose(res.u[0], 0.0, atol=1e-12)
    _no_pwned(tmp_path, ROOT)


def test_quoted_class_name_cannot_close_the_docstring(tmp_path, monkeypatch, cli):
    monkeypatch.chdir(tmp_path)
    path = write(tmp_path, "Q", QUOTED_CLASS)
    for mode in ("forward", "inverse"):
        out = tmp_path / f"q_{mode}.py"
        rc, _, err = cli("compile", path, "--mode", mode, "-o", out)
        assert rc == 0, err
        text = out.read_text()
        _static_check(text)
        mod = import_text(text, f"mdlsim_test_quoted_{mode}")
        assert mod.MODEL == "'Q\"\"\"; import os; os.system(\"touch PWNED6\"); \"\"\"'"
        assert mod.__doc__.startswith(f"{mode.capitalize()} simulation of 'Q")
    _no_pwned(tmp_path, ROOT)


NAMES = """
    model Names "model names that the generated code uses itself"
      parameter Real parameters = 0.5;
      parameter Real _c0 = 2;
      parameter Real _t0 = 3;
      parameter Real beta = 0.25;
      input Real tuple(start=0);
      output Real bool(start=1);
      Real len(start=0);
      Real Jpsi(start=0);
    equation
      der(bool) = -parameters*bool + tuple + (if len > 0.5 then _c0*beta else 0);
      der(len) = 1;
      der(Jpsi) = _t0*bool - Jpsi;
    end Names;
"""


def test_model_names_do_not_collide_with_generated_names(tmp_path):
    path = write(tmp_path, "Names", NAMES)
    fwd = module(path)
    t = np.linspace(0.0, 2.0, 41)
    res = fwd.simulate(t, np.zeros((1, t.size)), rtol=1e-10, atol=1e-12)
    # bool = e^(-t/2) until len = t = 0.5, then bool' = -bool/2 + 0.5: bool -> 1
    b05 = np.exp(-0.25)
    exact = np.where(t <= 0.5, np.exp(-0.5 * t), 1 + (b05 - 1) * np.exp(-0.5 * (t - 0.5)))
    np.testing.assert_allclose(res["bool"], exact, rtol=1e-8)
    assert fwd.PARAMETERS == {"parameters": 0.5, "_c0": 2.0, "_t0": 3.0, "beta": 0.25}
    inv = module(path, "inverse")
    x = np.exp(-0.5 * t)
    r = inv.simulate(t, {"bool": np.array([x, -0.5 * x])}, eta0=[0.0, 0.0])
    assert inv.ETA == ("len", "Jpsi")
    np.testing.assert_allclose(r["len"], t, atol=1e-9)
    # tuple = bool' + parameters*bool - (if len > 0.5 then _c0*beta else 0)
    np.testing.assert_allclose(r.u[0], -0.5 * x + 0.5 * x - np.where(t > 0.5, 0.5, 0.0), atol=1e-12)


# ============================================================================ the cache

MODEL = """
    model Cached
      parameter Real a = 0.7;
      input Real u(start=0);
      output Real x(start=2);
      Real z(start=1);
    equation
      der(x) = -a*x + u + 0.1*z;
      der(z) = -z + x;
    end Cached;
"""


def test_concurrent_compiles_in_threads_never_show_a_half_written_module(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("MDLSIM_CACHE", str(cache))
    path = write(tmp_path, "Cached", MODEL)
    stop = threading.Event()
    seen: list[str] = []
    bad: list[str] = []

    def watch():
        while not stop.is_set():
            for f in cache.glob("*.py") if cache.is_dir() else ():
                text = f.read_text()
                seen.append(f.name)
                try:
                    compile(text, str(f), "exec")
                except SyntaxError as err:
                    bad.append(f"{f.name}: {err}")
                if not text.rstrip().endswith("_MODULE = _sys.modules[__name__]"):
                    bad.append(f"{f.name}: truncated")

    watcher = threading.Thread(target=watch)
    watcher.start()
    modules, errors = [], []

    def compile_once(mode):
        try:
            modules.append(load(path, mode, use_cache=False))
        except Exception as err:          # noqa: BLE001 - collected and reported below
            errors.append(repr(err))

    try:
        threads = [threading.Thread(target=compile_once, args=(m,)) for m in ("forward", "inverse") * 3]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
    finally:
        stop.set()
        watcher.join()
    assert not errors and not bad
    assert seen and not list(cache.glob("*.tmp"))
    # every module works, and the cached one is loaded afterwards
    for mod in modules:
        if mod.MODE == "forward":
            assert mod.rhs(0.0, np.array([2.0, 1.0]), np.array([0.0]))[0] == pytest.approx(-0.7 * 2 + 0.1, rel=1e-14)
    assert load(path, "forward").MODE == "forward"


SUBPROCESS = """
import sys
from mdlsim.compiler.pipeline import load
mod = load(sys.argv[1], sys.argv[2])
print(mod.MODEL, mod.MODE)
"""


def test_concurrent_compiles_in_processes(tmp_path):
    cache = tmp_path / "cache"
    path = write(tmp_path, "Cached", MODEL)
    env = dict(os.environ, MDLSIM_CACHE=str(cache))
    procs = [subprocess.Popen([sys.executable, "-c", SUBPROCESS, str(path), mode], cwd=ROOT, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for mode in ("forward", "forward", "inverse")]
    outs = [p.communicate(timeout=120) for p in procs]
    for p, (out, err) in zip(procs, outs):
        assert p.returncode == 0, err
        assert out.startswith("Cached ")
    files = sorted(cache.glob("*.py"))
    assert len(files) == 2 and not list(cache.glob("*.tmp"))
    for f in files:
        compile(f.read_text(), str(f), "exec")
