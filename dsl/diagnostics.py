"""Diagnostics: ``file:line:col: error: message``, the source line and a caret (docs/language.md).

Every pass reports problems in a model as ``Diagnostic`` values and raises ``MdlError`` holding
one or more of them; the command line renders them with ``render`` and never shows a traceback.
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

from .ast import Span


@dataclass(frozen=True)
class Diagnostic:
    message: str
    span: Span | None = None
    file: str | None = None          # when there is no span (whole-model errors)
    severity: str = "error"          # 'error' | 'warning' | 'note'
    notes: tuple[str, ...] = ()      # further lines, printed indented under the message

    @property
    def location(self) -> str:
        if self.span is not None and self.span.line > 0:
            return f"{self.span.file}:{self.span.line}:{self.span.column}"
        if self.span is not None:
            return self.span.file
        return self.file or "<input>"


class MdlError(Exception):
    """An error in a model (or in what the user asked for), carrying its diagnostics; ``str(err)``
    is one ``file:line:col: error: message`` line per diagnostic, as the command line prints them
    (without the quoted source line)."""

    def __init__(self, diagnostics: Diagnostic | Iterable[Diagnostic]):
        if isinstance(diagnostics, Diagnostic):
            diagnostics = (diagnostics,)
        self.diagnostics: tuple[Diagnostic, ...] = tuple(diagnostics)
        super().__init__("\n".join(f"{d.location}: {d.severity}: {d.message}" for d in self.diagnostics))

    def render(self, sources: "SourceMap | None" = None) -> str:
        return render_all(self.diagnostics, sources)


def error(message: str, span: Span | None = None, *, file: str | None = None,
          notes: Sequence[str] = ()) -> MdlError:
    """Shorthand: ``raise error("undefined variable 'x'", span)``."""
    return MdlError(Diagnostic(message, span, file=file, notes=tuple(notes)))


class SourceMap:
    """File name → source text, so diagnostics can quote the offending line."""

    def __init__(self) -> None:
        self._texts: dict[str, str] = {}

    def add(self, file: str, text: str) -> None:
        self._texts[file] = text

    def line(self, file: str, line: int) -> str | None:
        text = self._texts.get(file)
        if text is None:
            try:
                text = Path(file).read_text(encoding="utf-8", errors="replace")
            except OSError:
                return None
            self._texts[file] = text
        lines = text.splitlines()
        if 1 <= line <= len(lines):
            return lines[line - 1]
        return None


#: the process-wide source map the parser fills
SOURCES = SourceMap()


#: the most characters of a source line a diagnostic quotes (a longer one is cut around the place)
MAX_QUOTED = 160
#: the most characters of a message (one quoting a megabyte-long token is cut in the middle)
MAX_MESSAGE = 1000
_BEFORE_PLACE = 60                       # characters quoted before the place in a cut line


def _window(text: str, column: int) -> tuple[str, int]:
    """At most MAX_QUOTED characters of ``text`` around ``column`` (from 1), with ``...`` where
    it was cut, and the column of the place in what is returned."""
    if len(text) <= MAX_QUOTED:
        return text, column
    start = max(0, min(column - 1 - _BEFORE_PLACE, len(text) - MAX_QUOTED))
    piece = text[start:start + MAX_QUOTED]
    head = "..." if start > 0 else ""
    tail = "..." if start + MAX_QUOTED < len(text) else ""
    return head + piece + tail, column - start + len(head)


def _cut(message: str) -> str:
    if len(message) <= MAX_MESSAGE:
        return message
    half = MAX_MESSAGE // 2
    return f"{message[:half]}... ({len(message) - 2 * half} characters left out) ...{message[-half:]}"


def render(diag: Diagnostic, sources: SourceMap | None = None) -> str:
    """Render one diagnostic: location, severity, message (cut to MAX_MESSAGE characters), then
    the source line (cut to MAX_QUOTED characters around the place) and a caret."""
    sources = sources or SOURCES
    out = [f"{diag.location}: {diag.severity}: {_cut(diag.message)}"]
    span = diag.span
    if span is not None and span.line > 0:
        text = sources.line(span.file, span.line)
        if text is not None:
            # one column per character, as the spans count them: tabs as one blank, control
            # characters (which the terminal would not show) as '?'
            width = 1
            if span.end_line == span.line and span.end_column >= span.column:
                width = span.end_column - span.column + 1
            text, column = _window(text, span.column)
            text = "".join(" " if c == "\t" else c if c.isprintable() else "?" for c in text)
            width = max(1, min(width, len(text) - column + 1))
            out.append(f"  {text}")
            out.append("  " + " " * (column - 1) + "^" + "~" * (width - 1))
    out.extend(f"  {note}" for note in diag.notes)
    return "\n".join(out)


def render_all(diags: Iterable[Diagnostic], sources: SourceMap | None = None) -> str:
    return "\n".join(render(d, sources) for d in diags)


def suggest(name: str, candidates: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest candidate, or an empty string."""
    pool = sorted(set(c for c in candidates if c != name))
    match = difflib.get_close_matches(name, pool, n=1, cutoff=0.6)
    if not match:
        low = {c.lower(): c for c in pool}
        if name.lower() in low:
            match = [low[name.lower()]]
    return f" (did you mean '{match[0]}'?)" if match else ""


@dataclass
class DiagnosticSink:
    """Collects several diagnostics so that a pass can report all of them, not just the first."""

    items: list[Diagnostic] = field(default_factory=list)

    def add(self, message: str, span: Span | None = None, **kw) -> None:
        self.items.append(Diagnostic(message, span, **kw))

    def extend(self, err: MdlError) -> None:
        self.items.extend(err.diagnostics)

    def raise_if_any(self) -> None:
        if self.items:
            raise MdlError(self.items)
