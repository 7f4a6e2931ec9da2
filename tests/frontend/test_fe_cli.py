"""The command line: ``mdlc check`` on every shipped model, ``--version``, exit statuses, and
``--debug`` as the only way to see a traceback."""
from __future__ import annotations

import io
import os
import subprocess
import sys
from contextlib import redirect_stderr, redirect_stdout
from importlib import metadata

import pytest

import mdlsim.compiler.checking
from mdlsim.compiler.cli import main

from .helpers import REPO, shipped, write


def run(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as exc:
            code = exc.code
    return code, out.getvalue(), err.getvalue()


#: checking the electric car runs its whole analysis, 15-20 s, the hybrid car 1-2 minutes, the braked
#: basic powertrain about 27 s (its state space): slow tests
SLOW_TO_CHECK = ("ElectricCar.mdl", "HybridCar.mdl", "BasicPowertrainBraked.mdl")


@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow) if p.name in SLOW_TO_CHECK else p
                                  for p in shipped()], ids=lambda p: str(p.relative_to(REPO)))
def test_every_shipped_file_checks(path, monkeypatch):
    monkeypatch.delenv("MDLPATH", raising=False)
    code, out, err = run("check", str(path))
    assert code == 0 and ": error:" not in err        # warnings: states that start from their start value
    assert all(": warning: the initial value of" in line for line in err.splitlines() if ": warning:" in line)
    assert out.startswith(f"{path}: ok (")


def test_the_test_library_checks(monkeypatch):
    monkeypatch.delenv("MDLPATH", raising=False)
    path = REPO / "tests/frontend/data/Drive.mdl"
    assert run("check", str(path)) == (0, f"{path}: ok (package Drive)\n", "")


@pytest.mark.slow
def test_check_of_all_models_in_a_real_process():
    env = dict(os.environ)
    env.pop("MDLPATH", None)
    models = sorted(str(p.relative_to(REPO)) for p in REPO.glob("models/*.mdl"))
    proc = subprocess.run(["mdlc", "check", *models], capture_output=True, text=True, cwd=REPO, env=env,
                          timeout=120)
    assert proc.returncode == 0 and ": error:" not in proc.stderr      # warnings: start values used
    assert proc.stdout.splitlines() == [line for line in proc.stdout.splitlines() if ": ok (" in line]
    assert len(proc.stdout.splitlines()) == len(models)


def test_version():
    code, out, err = run("--version")
    assert code == 0 and out == f"mdlc (mdlsim) {metadata.version('mdlsim')}\n"


def test_errors_exit_1_with_diagnostics_and_a_count(tmp_path):
    bad = write(tmp_path, "Bad.mdl", "model Bad\n  Real x;\nequation\n  x = y;\nend Bad;\n")
    missing = tmp_path / "Missing.mdl"
    code, out, err = run("check", str(bad), str(missing))
    assert code == 1 and out == ""
    assert err == (f"{bad}:4:7: error: undefined variable 'y'\n"
                   "    x = y;\n"
                   "        ^\n"
                   f"{missing}: error: no such file\n"
                   "2 errors in 2 files\n")


def test_no_command_is_a_usage_error():
    code, out, err = run()
    assert code == 2 and "usage: mdlc" in out


def boom(*args, **kwargs):
    raise RuntimeError("boom")


def test_internal_error_without_debug_has_no_traceback(tmp_path, monkeypatch):
    monkeypatch.setattr(mdlsim.compiler.checking, "check_files", boom)
    code, out, err = run("check", str(write(tmp_path, "M.mdl", "model M\nend M;\n")))
    assert code == 3
    assert err == ("mdlc: internal error: RuntimeError: boom\n"
                   "  (this is a bug in mdlc; run again with --debug for the traceback and report it)\n")


def test_debug_shows_the_traceback(tmp_path):
    path = write(tmp_path, "M.mdl", "model M\nend M;\n")
    script = ("import sys, mdlsim.compiler.checking\n"
              "def boom(*a, **k):\n    raise RuntimeError('boom')\n"
              "mdlsim.compiler.checking.check_files = boom\n"
              "from mdlsim.compiler.cli import main\n"
              "sys.exit(main(sys.argv[1:]))\n")
    for args, shows in ((["--debug", "check", str(path)], True), (["check", str(path)], False)):
        proc = subprocess.run([sys.executable, "-c", script, *args], capture_output=True, text=True, cwd=REPO,
                              timeout=60)
        assert proc.returncode == (1 if shows else 3)
        assert ("Traceback (most recent call last)" in proc.stderr) == shows
        assert "RuntimeError: boom" in proc.stderr


def test_the_comparison_names_the_faster_run():
    # the braked model's NEDC: a stiff zero dynamics makes the inverse the slower run (9.2678 s
    # against 0.5732 s: 16.17x); the thesis model's inverse is the faster (0.0829 s against 0.2472 s)
    from mdlsim.compiler.cli.simulate import _faster
    assert _faster(9.2678, 0.5732) == ("", "16.2x")
    assert _faster(0.0829, 0.2472) == ("3.0x", "")
