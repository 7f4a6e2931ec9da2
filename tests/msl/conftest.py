"""Fixtures of the tests of the shipped Modelica subset."""
from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory, monkeypatch):
    """Generated modules go to a private cache, never the user's; MDLPATH is not searched."""
    monkeypatch.setenv("MDLSIM_CACHE", str(tmp_path_factory.getbasetemp() / "mdlsim-cache"))
    monkeypatch.delenv("MDLPATH", raising=False)
