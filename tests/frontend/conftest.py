"""Fixtures of the front-end tests."""
from __future__ import annotations

from pathlib import Path

import pytest

from mdlsim.compiler.checking import check_files

from .helpers import shipped, write


@pytest.fixture
def check(tmp_path, monkeypatch):
    """check(text, name='M.mdl', **other files) -> [(line, column, message)] of ``mdlc check``."""
    monkeypatch.delenv("MDLPATH", raising=False)

    def run(text: str, name: str = "M.mdl", **others: str) -> list[tuple[int, int, str]]:
        for other, body in others.items():
            write(tmp_path, other if other.endswith(".mdl") else other + ".mdl", body)
        path = write(tmp_path, name, text)
        diagnostics, _ = check_files([path])
        return [(d.span.line if d.span else 0, d.span.column if d.span else 0, d.message) for d in diagnostics]

    return run


@pytest.fixture
def shipped_files() -> list[Path]:
    files = shipped()
    assert files
    return files
