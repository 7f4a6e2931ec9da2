"""Fixtures shared by the compiler, event and initialization tests: a private module cache and the
command line."""
from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory, monkeypatch):
    """Generated modules go to a private cache, never the user's."""
    monkeypatch.setenv("MDLSIM_CACHE", str(tmp_path_factory.getbasetemp() / "mdlsim-cache"))
    monkeypatch.delenv("MDLPATH", raising=False)


@pytest.fixture
def cli(capsys):
    """cli(*argv) -> (exit status, stdout, stderr) of ``mdlc``."""
    from mdlsim.compiler.cli import main

    def run(*argv):
        rc = main([str(a) for a in argv])
        out, err = capsys.readouterr()
        return rc, out, err

    return run
