"""Signals tabulated on the time grid, as the forward solvers read inputs and known inputs."""
from __future__ import annotations

import numpy as np

from .calls import known_values


class TabulatedSignal:
    """A tabulated signal on the grid ``t``: linear between samples, or held (zero-order)."""

    def __init__(self, t: np.ndarray, values, hold: bool):
        self.t = t
        arr = np.asarray(values, dtype=float)
        self.const = arr.ndim == 0
        self.values = arr
        self.hold = hold

    def __call__(self, s: float):
        if self.const:
            return float(self.values)
        if self.hold:
            k = int(np.searchsorted(self.t, s, side="right")) - 1
            return float(self.values[min(max(k, 0), len(self.values) - 1)])
        return float(np.interp(s, self.t, self.values))

    def on(self, grid: np.ndarray) -> np.ndarray:
        """The signal at every time of ``grid``."""
        if self.const:
            return np.full(grid.shape, float(self.values))
        if self.hold:
            k = np.clip(np.searchsorted(self.t, grid, side="right") - 1, 0, len(self.values) - 1)
            return self.values[k]
        return np.interp(grid, self.t, self.values)

    def breakpoints(self) -> np.ndarray:
        """The times where a held signal changes (none for a linear or constant one)."""
        if self.const or not self.hold:
            return np.empty(0)
        change = np.nonzero(np.diff(self.values) != 0)[0] + 1
        return self.t[change]


def known_signals(module, t: np.ndarray, w) -> list[TabulatedSignal]:
    """The known inputs as signals on ``t``: held where they are discrete (DISCRETE), else linear."""
    out = []
    for name, v in zip(module.KNOWN, known_values(module, w)):
        arr = np.asarray(v, dtype=float)
        if arr.ndim == 1 and arr.shape[0] != len(t):
            raise ValueError(f"known input {name!r}: {arr.shape[0]} values for {len(t)} time points")
        out.append(TabulatedSignal(t, arr, hold=name in module.DISCRETE))
    return out
