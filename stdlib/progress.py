"""Progress of long runs on stderr, with an estimate of the time left.

On a terminal, a bar redrawn in place once the run has lasted over ``delay`` seconds; anywhere
else (a log file, a pipe, a notebook), a plain line every ``line_interval`` seconds or every
``line_step`` of the way, whichever comes first, once the run has lasted over ``line_delay``.
Runs shorter than the delays print nothing. A run of many items (a sweep's sets) can also say,
once, what the whole will take, as soon as the first items give an estimate and before it has
run for long (``announce``)::

    with Progress(t_end, label="forward NEDC") as bar:
        ...
        bar.update(t)            # any monotone measure of progress in [start, total]
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass

__all__ = ["Progress", "ProgressStyle", "format_duration"]

SECONDS_PER_MINUTE = 60.0
SECONDS_PER_HOUR = 3600.0


@dataclass(frozen=True)
class ProgressStyle:
    """How and when progress is shown.

    ``delay``/``min_interval``: a terminal's bar appears after ``delay`` s, redrawn at most every
    ``min_interval`` s; ``line_delay``/``line_interval``/``line_step``: elsewhere the first line
    after ``line_delay`` s, then one every ``line_interval`` s or ``line_step`` (a fraction) of the
    way; ``announce``: the unit of the items (``"sets"``) to say the whole run's estimated time
    once, after ``announce_after`` s, when it exceeds ``announce_over`` s (None: never)."""

    delay: float = 1.0
    min_interval: float = 0.1
    width: int = 30
    line_delay: float = 5.0
    line_interval: float = 10.0
    line_step: float = 0.1
    announce: str | None = None
    announce_after: float = 2.0
    announce_over: float = 60.0


def format_duration(seconds: float) -> str:
    """``seconds`` as a person would say it: ``"8 s"``, ``"4 min 10 s"``, ``"2 h 05 min"``."""
    if seconds < SECONDS_PER_MINUTE:
        return f"{seconds:.0f} s"
    if seconds < SECONDS_PER_HOUR:
        minutes, rest = divmod(round(seconds), 60)
        return f"{minutes} min {rest:02d} s"
    hours, rest = divmod(round(seconds / SECONDS_PER_MINUTE), 60)
    return f"{hours} h {rest:02d} min"


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


class Progress:
    """Progress from ``start`` to ``total`` on ``stream`` (stderr), shown as :class:`ProgressStyle` says."""

    def __init__(self, total: float, label: str = "", start: float = 0.0, stream=None,
                 style: ProgressStyle | None = None, **style_fields):
        self.total, self.start, self.label = float(total), float(start), label
        self.stream = sys.stderr if stream is None else stream
        self.style = style if style is not None else ProgressStyle(**style_fields)
        self.terminal = _is_terminal(self.stream)
        self.t0 = time.monotonic()
        self._last = 0.0
        self._last_fraction = 0.0
        self._shown = False
        self._announced = self.style.announce is None

    def fraction(self, value: float) -> float:
        """How much of the way ``value`` is, in [0, 1]."""
        span = self.total - self.start
        return 0.0 if span <= 0 else min(max((value - self.start) / span, 0.0), 1.0)

    def update(self, value: float) -> None:
        """Note that the run has come to ``value``; draw or write what is due."""
        now = time.monotonic()
        elapsed, frac = now - self.t0, self.fraction(value)
        if not self._announced and elapsed >= self.style.announce_after and frac > 0:
            self._announce(value, elapsed, frac)
        if self.terminal:
            self._draw(now, elapsed, frac)
        else:
            self._line(now, elapsed, frac)

    def _left(self, elapsed: float, frac: float) -> str:
        return "" if frac <= 0 or frac >= 1 else f", about {format_duration(elapsed * (1 - frac) / frac)} left"

    def _draw(self, now: float, elapsed: float, frac: float) -> None:
        style = self.style
        if elapsed < style.delay or now - self._last < style.min_interval:
            return
        self._last = now
        filled = int(round(frac * style.width))
        bar = "#" * filled + "-" * (style.width - filled)
        label = f"{self.label} " if self.label else ""
        left = self._left(elapsed, frac)
        self.stream.write(f"\r{label}[{bar}] {100 * frac:5.1f} %  {elapsed:6.1f} s{left}   ")
        self.stream.flush()
        self._shown = True

    def _line(self, now: float, elapsed: float, frac: float) -> None:
        style = self.style
        if elapsed < style.line_delay:
            return
        finished = frac >= 1 > self._last_fraction
        due = finished or now - self._last >= style.line_interval or frac - self._last_fraction >= style.line_step
        if not due and self._last > 0:
            return
        self._last, self._last_fraction = now, frac
        label = f"{self.label}: " if self.label else ""
        self.stream.write(f"{label}{100 * frac:.0f} % after {format_duration(elapsed)}{self._left(elapsed, frac)}\n")
        self.stream.flush()

    def _announce(self, value: float, elapsed: float, frac: float) -> None:
        """Say once what the whole run will take, when that is long."""
        self._announced = True
        whole = elapsed / frac
        if whole < self.style.announce_over:
            return
        done, unit = value - self.start, self.style.announce
        per_item = elapsed / done if done > 0 else float("nan")
        label = f"{self.label}: " if self.label else ""
        self.close()
        self.stream.write(f"{label}{self.total - self.start:,.0f} {unit} at {1e3 * per_item:.3g} ms each: "
                          f"about {format_duration(whole)} in all (estimated from the first {done:,.0f}); "
                          f"Ctrl-C stops it\n")
        self.stream.flush()

    def close(self) -> None:
        """Clear a terminal's bar (lines written elsewhere stay)."""
        if self._shown:
            self.stream.write("\r" + " " * (self.style.width + len(self.label) + 48) + "\r")
            self.stream.flush()
            self._shown = False

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
