"""A small progress bar on stderr for long runs (long runs show progress on a terminal).

Shown only when stderr is a terminal and the run has lasted over a second; a no-op otherwise::

    with Progress(t_end, label="forward NEDC") as bar:
        ...
        bar.update(t)            # any monotone measure of progress in [start, total]
"""
from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """Progress bar from ``start`` to ``total``; silent unless stderr is a tty and > ``delay`` s."""

    def __init__(self, total: float, label: str = "", start: float = 0.0, stream=None,
                 delay: float = 1.0, width: int = 30, min_interval: float = 0.1):
        self.total, self.start, self.label = float(total), float(start), label
        self.stream = sys.stderr if stream is None else stream
        self.delay, self.width, self.min_interval = delay, width, min_interval
        try:
            self.enabled = bool(self.stream.isatty())
        except (AttributeError, ValueError):
            self.enabled = False
        self.t0 = time.monotonic()
        self._last = 0.0
        self._shown = False

    def update(self, value: float) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self.t0 < self.delay or now - self._last < self.min_interval:
            return
        self._last = now
        span = self.total - self.start
        frac = 0.0 if span <= 0 else min(max((value - self.start) / span, 0.0), 1.0)
        filled = int(round(frac * self.width))
        bar = "#" * filled + "-" * (self.width - filled)
        label = f"{self.label} " if self.label else ""
        self.stream.write(f"\r{label}[{bar}] {100 * frac:5.1f} %  {now - self.t0:6.1f} s")
        self.stream.flush()
        self._shown = True

    def close(self) -> None:
        if self._shown:
            self.stream.write("\r" + " " * (self.width + len(self.label) + 24) + "\r")
            self.stream.flush()
            self._shown = False

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
