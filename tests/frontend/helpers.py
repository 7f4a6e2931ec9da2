"""Helpers of the front-end tests: parse text, write files, list the shipped models."""
from __future__ import annotations

import textwrap
from pathlib import Path

from mdlsim.dsl.diagnostics import MdlError
from mdlsim.dsl.parser import parse

REPO = Path(__file__).resolve().parents[2]


def dedent(text: str) -> str:
    return textwrap.dedent(text).lstrip("\n")


def syntax_errors(text: str, file: str = "M.mdl") -> list[tuple[int, int, str]]:
    """(line, column, message) of every error ``parse`` reports for ``text`` (none: [])."""
    try:
        parse(dedent(text), file)
    except MdlError as err:
        return [(d.span.line, d.span.column, d.message) for d in err.diagnostics]
    return []


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(dedent(text), encoding="utf-8")
    return path


def shipped() -> list[Path]:
    """Every shipped .mdl file: models/*.mdl and stdlib/**/*.mdl."""
    return sorted(REPO.glob("models/*.mdl")) + sorted(REPO.glob("stdlib/**/*.mdl"))
