"""Fixtures of the reliability tests (issue 17: bad input, faults, other users, limits)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tests.cli_fixtures import cli  # noqa: F401  (the command line, shared)

ROOT = Path(__file__).resolve().parents[2]


def default_sigint() -> None:
    """In a child before it runs: SIGINT as a terminal delivers it. A runner that starts the
    tests in the background without job control has SIGINT ignored, and a child inheriting that
    would never see the interrupt these tests send (Python installs its handler only where
    SIGINT has its default action)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)

MODEL = """
model Decay "x' = -a x + u, with an extra output"
  parameter Real a = 0.5;
  input Real u(start=0);
  output Real x(start=2, fixed=true);
equation
  der(x) = -a*x + u;
end Decay;
"""


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    """Each test its own empty module cache (never the user's), no MDLPATH."""
    monkeypatch.setenv("MDLSIM_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("MDLPATH", raising=False)




def write_model(folder: Path, name: str, text: str) -> Path:
    path = folder / f"{name}.mdl"
    path.write_text(text)
    return path


def mdlc(*argv, timeout: float = 120, **kw) -> subprocess.CompletedProcess:
    """``mdlc`` in a child process (its exit status, stdout and stderr as text)."""
    env = dict(os.environ, **kw.pop("env", {}))
    return subprocess.run([sys.executable, "-m", "mdlsim.compiler.cli", *map(str, argv)], cwd=kw.pop("cwd", ROOT),
                          env=env, capture_output=True, text=True, timeout=timeout, **kw)
