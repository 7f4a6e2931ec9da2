"""The layout of generated code: the names a piece of code uses."""
from __future__ import annotations

import io
import textwrap
import tokenize

_SKIPPED = (tokenize.NEWLINE, tokenize.NL, tokenize.ENDMARKER, tokenize.INDENT, tokenize.DEDENT)


def _tokens(code: str) -> list[tokenize.TokenInfo]:
    return [t for t in tokenize.generate_tokens(io.StringIO(code).readline) if t.type not in _SKIPPED]


def identifiers(lines) -> set[str]:
    """The names that ``lines`` of code (a function body) use, strings and comments left out."""
    code = textwrap.dedent("\n".join(lines))
    return {t.string for t in _tokens(code) if t.type == tokenize.NAME}
