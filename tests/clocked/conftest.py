"""Fixtures of the clocked-model tests: a private module cache, MDLPATH not searched."""
from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("MDLSIM_CACHE", str(tmp_path_factory.getbasetemp() / "mdlsim-cache"))
    monkeypatch.delenv("MDLPATH", raising=False)
