"""What ``mdlc`` prints, made safe for a terminal: the text of a model (names, descriptions,
file names) may hold control characters, and an escape sequence printed raw would drive the
user's terminal (move the cursor, rewrite what is shown, set its title). Every character of
the C0 and C1 control sets and the bidirectional overrides is printed as an escape (``\\x1b``);
line breaks, tabs and the carriage return of the progress bar stay."""
from __future__ import annotations

import re
import sys
from contextlib import contextmanager

_CONTROL = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f\u200e\u200f\u202a-\u202e\u2066-\u2069]")


def printable(text: str) -> str:
    """``text`` with its control characters written as escapes."""
    return _CONTROL.sub(lambda m: f"\\x{ord(m[0]):02x}" if ord(m[0]) < 0x100 else f"\\u{ord(m[0]):04x}", text)


class PrintableStream:
    """A text stream that passes what it is given through :func:`printable`."""

    def __init__(self, stream) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        self._stream.write(printable(text))
        return len(text)

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


@contextmanager
def printable_output():
    """Standard output and error through :class:`PrintableStream` for the ``with`` block."""
    saved = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = PrintableStream(saved[0]), PrintableStream(saved[1])
    try:
        yield
    finally:
        sys.stdout, sys.stderr = saved
