"""Reading the numbers of a user's CSV file (a drive cycle, the inputs or outputs of a run).

A cell is a decimal number as a CSV file writes one (``12``, ``-0.5``, ``3.2e-4``); what Python's
``float`` also takes but a table does not mean is refused: digit separators (``1_0`` is not 10),
words (``nan``, ``inf``, ``infinity``) and numbers too large for a float (``1e999999`` is not
infinity). Each refusal names the file, the line and the column. A file is UTF-8 (with or
without a byte-order mark), or UTF-16 or UTF-32 with a byte-order mark (as spreadsheets save
"Unicode text").
"""
from __future__ import annotations

import codecs
import math
import re
from pathlib import Path

#: a decimal number: optional sign, digits with an optional fraction, an optional exponent
NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_BOMS = ((codecs.BOM_UTF32_LE, "utf-32"), (codecs.BOM_UTF32_BE, "utf-32"), (codecs.BOM_UTF8, "utf-8-sig"),
         (codecs.BOM_UTF16_LE, "utf-16"), (codecs.BOM_UTF16_BE, "utf-16"))


class TableError(ValueError):
    """A cell or a file that is not what a numeric table holds; the message says where."""


def read_text(path) -> str:
    """The text of a table file: UTF-8, or UTF-16/32 with its byte-order mark."""
    data = Path(path).read_bytes()
    encoding = next((enc for bom, enc in _BOMS if data.startswith(bom)), "utf-8")
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise TableError(f"{path}, line {line}: not {encoding.upper()} text (byte 0x{data[exc.start]:02x}); "
                         "save the file as UTF-8") from None


def reason(cell: str) -> str | None:
    """Why ``cell`` (stripped) is not a finite decimal number, or None if it is one."""
    if not NUMBER.fullmatch(cell):
        return "is not a number" if cell else "is empty: a missing value (a gap)"
    if not math.isfinite(float(cell)):
        return "is too large for a number (its magnitude exceeds 1.8e308)"
    return None


def number(cell: str, where: str) -> float:
    """The value of ``cell``; ``where`` (``file, line L, column C``) prefixes the error's message."""
    text = cell.strip()
    why = reason(text)
    if why is not None:
        raise TableError(f"{where}: {text!r} {why}")
    return float(text)
