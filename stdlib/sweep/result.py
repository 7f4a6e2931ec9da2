"""The result of a sweep: one row per parameter set, in product order, the swept parameters and
then the metrics; tables, the best rows, CSV."""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from difflib import get_close_matches
from pathlib import Path
from typing import Sequence

import numpy as np

from ..runtime.files import open_atomic
from .measures import METRICS


@dataclass
class SweepResult:
    """One row per parameter set, in product order: the swept parameters, then the metrics."""

    names: tuple[str, ...]
    columns: dict[str, np.ndarray]
    errors: dict[int, str] = field(default_factory=dict)
    base: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            hint = get_close_matches(name, list(self.columns), n=1)
            more = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise KeyError(f"no column {name!r}{more}; columns: {', '.join(self.columns)}") from None

    @property
    def metric_names(self) -> tuple[str, ...]:
        return tuple(k for k in self.columns if k not in self.names)

    def row(self, k: int) -> dict:
        out = {name: self.columns[name][k].item() for name in self.columns}
        out["error"] = self.errors.get(k, "")
        return out

    def rows(self) -> list[dict]:
        return [self.row(k) for k in range(len(self))]

    def subset(self, index) -> "SweepResult":
        index = np.asarray(index, dtype=np.int64)
        errs = {j: self.errors[int(k)] for j, k in enumerate(index) if int(k) in self.errors}
        info = dict(self.info)
        info["rows"] = index
        return SweepResult(self.names, {k: v[index] for k, v in self.columns.items()}, errs, dict(self.base), info)

    def top(self, n: int = 10, key: str = "fuel_l_per_100km", descending: bool = False,
            feasible_only: bool = False) -> "SweepResult":
        """The ``n`` best rows by ``key`` (smallest first; failed rows and NaN last)."""
        if key not in self.columns:
            if key == "fuel_l_per_100km" and "tracking_rms_kmh" in self.columns:
                key = "tracking_rms_kmh"          # a model without a fuel flow output
            else:
                self[key]                        # raises with a did-you-mean
        values = np.asarray(self.columns[key], dtype=float)
        score = -values if descending else values.copy()
        score[~np.isfinite(score)] = np.inf
        candidates = np.arange(len(self))
        if feasible_only:
            candidates = candidates[np.asarray(self.columns["feasible"]) == 1]
        order = candidates[np.argsort(score[candidates], kind="stable")]
        return self.subset(order[:max(0, int(n))])

    def to_csv(self, path: str | Path) -> Path:
        """One row per parameter set; columns: the swept parameters, the metrics, ``error``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        names = list(self.columns)
        with open_atomic(path, newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(names + ["error"])
            cols = [self.columns[n] for n in names]
            for k in range(len(self)):
                writer.writerow([_csv_value(c[k]) for c in cols] + [self.errors.get(k, "")])
        return path

    def table(self, columns: Sequence[str] | None = None) -> str:
        """A fixed-width text table of the rows (parameters, then the main metrics)."""
        columns = list(columns) if columns is not None else list(self.names) + [
            m for m in ("fuel_l_per_100km", "tracking_rms_kmh", "tracking_max_kmh", "outside_band_pct",
                        "infeasible_pct", "infeasible_stretches", "infeasible_s") if m in self.columns]
        rank = self.info.get("rows")
        head = ["row"] + columns
        body = []
        for k in range(len(self)):
            r = [str(int(rank[k]) if rank is not None else k)]
            r += [_fmt(self.columns[c][k]) for c in columns]
            body.append(r)
        widths = [max(len(h), *(len(r[j]) for r in body)) if body else len(h) for j, h in enumerate(head)]
        lines = ["  ".join(h.rjust(w) for h, w in zip(head, widths))]
        lines += ["  ".join(v.rjust(w) for v, w in zip(r, widths)) for r in body]
        return "\n".join(lines)

    def summary(self) -> str:
        i = self.info
        n = len(self)
        lines = [f"sweep of {i.get('model', '?')} ({i.get('mode', '?')}) on {i.get('cycle', '?')}, "
                 f"driver {i.get('driver', '?')}: {n} parameter set{'s' if n != 1 else ''} "
                 f"({i.get('space', '')})"]
        if self.base:
            lines.append("fixed: " + ", ".join(f"{k}={v:g}" for k, v in self.base.items()))
        wall = i.get("wall_time")
        if wall is not None:
            nc, ch, w = i.get("n_chunks"), i.get("chunk"), i.get("workers")
            who = ("thread" if i.get("backend") == "local" else "worker") + ("s" if w != 1 else "")
            lines.append(f"backend {i.get('backend')}: {nc} chunk{'s' if nc != 1 else ''} of "
                         f"{'up to ' if nc != 1 and n % max(ch or 1, 1) else ''}{ch} set{'s' if ch != 1 else ''}"
                         f"{f', {w} {who}' if w else ''}; wall {wall:.3f} s ({1e3 * wall / max(n, 1):.3f} ms per set)")
        for name, label, unit in (("fuel_l_per_100km", "fuel", "l/100 km"),
                                  ("tracking_rms_kmh", "tracking RMS", "km/h")):
            if name in self.columns:
                v = np.asarray(self.columns[name], dtype=float)
                v = v[np.isfinite(v)]
                if v.size:
                    lines.append(f"{label}: {v.min():.4f} .. {v.max():.4f} {unit}")
        feas = int(np.sum(self.columns["feasible"])) if "feasible" in self.columns else 0
        lines.append(f"feasible (a solution everywhere, no input beyond its limits): {feas} of {n}")
        if "infeasible_pct" in self.columns:
            share = np.asarray(self.columns["infeasible_pct"], dtype=float)
            some = int(np.count_nonzero(share > 0))
            if some:
                lines.append(f"with points without a solution (inputs held there): {some} of {n}, up to "
                             f"{np.nanmax(share):.2f} % of the time")
        if self.errors:
            first = min(self.errors)
            lines.append(f"failed: {len(self.errors)} set(s), e.g. row {first}: {self.errors[first]}")
        return "\n".join(lines)


def _csv_value(v) -> str:
    if isinstance(v, (np.integer, int)):
        return str(int(v))
    return repr(float(v))


def _fmt(v) -> str:
    if isinstance(v, (np.integer, int)):
        return str(int(v))
    v = float(v)
    return "nan" if not math.isfinite(v) else f"{v:.6g}"


def assemble(plan: list, outcomes: list, n: int) -> tuple[dict[str, np.ndarray], dict[int, str]]:
    """The metric columns (METRICS' order, the wall time per row last) and the errors (row →
    message) of ``n`` rows from the outcomes of the chunks of ``plan``."""
    metrics: dict[str, np.ndarray] = {}
    errors: dict[int, str] = {}
    walls = np.zeros(n)
    for (rows, _), (m, e, wall) in zip(plan, outcomes):
        for name, arr in m.items():
            if name not in metrics:
                metrics[name] = np.zeros(n, dtype=arr.dtype)
            metrics[name][rows] = arr
        for k, msg in e.items():
            errors[int(rows[k])] = msg
        walls[rows] = wall / len(rows)
    columns = {name: metrics[name] for name in METRICS if name in metrics}
    columns["wall_time_s"] = walls
    return columns, errors
