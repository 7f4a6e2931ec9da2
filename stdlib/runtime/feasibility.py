"""Where an inverse run cannot produce the prescribed outputs, why, and what it gives there.

At a point of the grid the inverse is infeasible where ψ⁻¹ has no solution (x not finite; a torn
block of ψ⁻¹ whose Newton solve does not converge at a point gives NaN there, and the summary names
the block, see :class:`.newton.PointwiseGuess`), where
the decoupling matrix β is singular so that (3.9) has no solution (u not finite), or where an input
leaves its [min, max]. The run does not stop there: it carries a per-point mask and the reason,
and the states and inputs at the points without a solution are held at their values of the last
feasible point before (the first one after, for points at the start): a defined continuation that
the summary reports as infeasible stretches. Inputs beyond their limits keep their values (they
are what the vehicle would need).

With zero dynamics η′ = s(η, Y_d), solved causally by BDF2, the continuation is η held: where a
step has no solution (its Newton iteration does not converge, or ends where ψ⁻¹ or (3.9) has
none), η_n is η_{n-1}, x is ψ⁻¹(Y_n, η_n) (it still produces the prescribed outputs), u is held
as above, and the next step restarts with implicit Euler (the history is not smooth across the
stretch). The point's reason is taken at the step's last Newton iterate (:func:`held_reasons`):
PSI_UNSOLVABLE or BETA_SINGULAR where x or u is not finite there, else NO_STEP. Integrating η
with the input clipped to its limit is not taken: it is a forward run, whose states would no
longer produce the prescribed outputs, and it needs the forward model's states beside η.
"""
from __future__ import annotations

import re
from functools import lru_cache
from typing import NamedTuple

import numpy as np

#: the reason codes of :attr:`Feasibility.reason` (0: feasible) and what each means
FEASIBLE, PSI_UNSOLVABLE, BETA_SINGULAR, BEYOND_LIMITS, NO_STEP, BEYOND_COMPONENT = 0, 1, 2, 3, 4, 5
REASONS = {PSI_UNSOLVABLE: "psi^-1 has no solution (the prescribed outputs cannot be produced)",
           BETA_SINGULAR: "the decoupling matrix beta is singular (the inputs have no effect on the outputs)",
           BEYOND_LIMITS: "an input leaves its limits",
           NO_STEP: "the step of the zero dynamics has no solution (its Newton iteration does not converge)",
           BEYOND_COMPONENT: "a component's limit is exceeded (one of its margin variables is below 0)"}
#: how far beyond a limit is still rounding, relative to the larger of |limit| and the signal's size
LIMIT_RTOL = 1e-9


class Feasibility(NamedTuple):
    """Per point of the grid (the points' shape: (N,), or (n_batch, N)): ``mask`` True where the
    inverse is feasible, ``reason`` the code of :data:`REASONS` where it is not (0 elsewhere)."""

    mask: np.ndarray
    reason: np.ndarray

    @property
    def unsolved(self) -> np.ndarray:
        """The points where ψ⁻¹ or (3.9) has no solution (the inputs are held there)."""
        return (self.reason == PSI_UNSOLVABLE) | (self.reason == BETA_SINGULAR) | (self.reason == NO_STEP)


def signal_magnitude(u, axis=-1):
    """A signal's magnitude: the largest |u| (NaN ignored) along ``axis``."""
    a = np.abs(np.asarray(u, dtype=float))
    mag = a.max(axis=axis, initial=0.0)          # (NaN where u has one: then the NaN-ignoring pass)
    return np.nanmax(a, axis=axis, initial=0.0) if np.isnan(mag).any() else mag


def limit_tolerance(u, limit, axis=-1, magnitude=None):
    """How far beyond a limit is still rounding: ``LIMIT_RTOL`` × the larger of |limit| and the
    signal's magnitude (a throttle area of -1e-18 m² at standstill is 0, not infeasible);
    ``magnitude``: :func:`signal_magnitude` of ``u`` where the caller has it."""
    mag = signal_magnitude(u, axis) if magnitude is None else magnitude
    return LIMIT_RTOL * np.maximum(abs(float(limit)), mag)


def _beyond_limits(module, u: np.ndarray) -> np.ndarray:
    """Points where an input the inverse solves for is beyond its min or max (more than rounding)."""
    out = np.zeros(u.shape[1:], dtype=bool)
    limits = getattr(module, "INPUT_LIMITS", {})
    for k, name in enumerate(module.INPUTS):
        lo, hi = limits.get(name, (None, None))
        row = u[k]
        mag = signal_magnitude(row) if (lo, hi) != (None, None) else None
        with np.errstate(invalid="ignore"):
            if hi is not None:
                out |= row > hi + limit_tolerance(row, hi, magnitude=mag)[..., None]
            if lo is not None:
                out |= row < lo - limit_tolerance(row, lo, magnitude=mag)[..., None]
    return out


def assess(module, x: np.ndarray, u: np.ndarray, held: np.ndarray | None = None) -> Feasibility:
    """The feasibility of an inverse run's states ``x`` and inputs ``u`` (rows first, points last);
    ``held``: the reason codes of the points where the zero dynamics' step has no solution (η
    held there, see :func:`held_reasons`), 0 elsewhere."""
    psi = ~np.all(np.isfinite(x), axis=0)
    beta = ~np.all(np.isfinite(u), axis=0) & ~psi
    limits = _beyond_limits(module, u)
    if psi.any() or beta.any():
        reason = np.where(limits, BEYOND_LIMITS, FEASIBLE).astype(np.int8)
        reason[beta] = BETA_SINGULAR
        reason[psi] = PSI_UNSOLVABLE
    else:                         # (solved everywhere, the common case: the limits alone)
        reason = limits.astype(np.int8) * np.int8(BEYOND_LIMITS)
    if held is not None:
        reason = np.where(held != FEASIBLE, held, reason).astype(np.int8)
    return Feasibility(mask=reason == FEASIBLE, reason=reason)


def is_margin(name: str) -> bool:
    """A component's limit: a variable named ``margin`` or ``margin_<x>`` (its last part), what is
    left before the limit, negative beyond it (the library's machines, engines and batteries)."""
    last = name.rsplit(".", 1)[-1]
    return last == "margin" or last.startswith("margin_")


def margin_names(module) -> tuple[str, ...]:
    """The model's margin variables (:func:`is_margin`; found once per VARIABLES tuple: every
    inverse run asks twice)."""
    return _margins_of(tuple(getattr(module, "VARIABLES", ())))


@lru_cache(maxsize=256)
def _margins_of(variables: tuple) -> tuple[str, ...]:
    return tuple(n for n in variables if is_margin(n))


def beyond_components(module, result) -> np.ndarray | None:
    """Per point, True where a margin variable of the run ``result`` is below 0 by more than
    rounding (None: the model has none)."""
    names = margin_names(module)
    if not names:
        return None
    out = np.zeros(np.shape(result.t) if result.x.ndim < 3 else result.x.shape[1:], dtype=bool)
    for name in names:
        m = np.asarray(result[name], dtype=float)
        with np.errstate(invalid="ignore"):
            out |= m < -limit_tolerance(m, 0.0)[..., None]
    return out


def with_components(feasible: Feasibility, beyond: np.ndarray | None) -> Feasibility:
    """``feasible`` with the points ``beyond`` a component's limit infeasible (where they were
    feasible; the states and inputs there are what the prescribed outputs need, as for an input
    beyond its limits)."""
    if beyond is None or not beyond.any():
        return feasible
    reason = np.where(beyond & (feasible.reason == FEASIBLE), BEYOND_COMPONENT, feasible.reason).astype(np.int8)
    return Feasibility(mask=reason == FEASIBLE, reason=reason)


def held_reasons(held: np.ndarray, x_tried: np.ndarray, u_tried: np.ndarray) -> np.ndarray:
    """The reason codes of the points ``held`` where the step of the zero dynamics has no
    solution, from the states and inputs at the step's last Newton iterate: ψ⁻¹ has none there,
    β is singular there, or the iteration does not converge (NO_STEP)."""
    reason = np.where(held, NO_STEP, FEASIBLE).astype(np.int8)
    psi = ~np.all(np.isfinite(x_tried), axis=0)
    beta = ~np.all(np.isfinite(u_tried), axis=0) & ~psi
    reason[held & psi] = PSI_UNSOLVABLE
    reason[held & beta] = BETA_SINGULAR
    return reason


def hold(a: np.ndarray, bad: np.ndarray) -> np.ndarray:
    """``a`` (rows, points...) with the points ``bad`` (points...) replaced by the last good point
    before them along the time axis (the first good one after, for bad points at the start); a
    run without a good point gets its first point's values throughout."""
    if a is None or not bad.any():
        return a
    if bad.ndim == 1:
        return _hold_points(a, bad)
    n = bad.shape[-1]
    index = np.where(bad, -1, np.arange(n))
    index = np.maximum.accumulate(index, axis=-1)
    first_good = np.argmax(~bad, axis=-1)
    index = np.where(index < 0, first_good[..., None], index)
    return np.take_along_axis(a, np.broadcast_to(index, a.shape), axis=-1)


def _hold_points(a: np.ndarray, bad: np.ndarray) -> np.ndarray:
    """:func:`hold` of one run (``bad`` (N,)): only the bad points are written, each from the
    good point before it (searched among the good points' indices), or the first good one (a
    run has few bad points: this costs a fraction of the whole-grid index of a batch)."""
    good = np.flatnonzero(~bad)
    if good.size == 0:
        return np.repeat(a[..., :1], bad.size, axis=-1)
    at = np.flatnonzero(bad)
    before = np.searchsorted(good, at) - 1            # the last good point before each bad one (-1: none)
    out = a.copy()
    out[..., at] = a[..., good[np.maximum(before, 0)]]
    return out


def stretches(t: np.ndarray, reason: np.ndarray) -> list[tuple[int, int, int]]:
    """``(first index, last index, reason code)`` of each run of consecutive infeasible points of
    one run (``reason`` (N,)); a change of reason starts a new stretch."""
    r = np.asarray(reason)
    change = np.nonzero(np.diff(r) != 0)[0] + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [r.size]]) - 1
    return [(int(a), int(b), int(r[a])) for a, b in zip(starts, ends) if r[a] != FEASIBLE]


class InfeasibleStretch(NamedTuple):
    """A stretch of consecutive points of one run where the inverse has no solution: first and
    last sample time, the reason code, what fails (``effect``: which inputs have no effect on
    which outputs) and why, in the model's terms (``cause``: the model's conditions that hold
    there; may be empty)."""

    t_start: float
    t_end: float
    reason: int
    effect: str
    cause: str

    def describe(self) -> str:
        """``A_eff has no effect on v at t = 194.2-195.4 s: p_i/p_a >= 1 there (...)``."""
        return f"{self.effect} at t = {self.t_start:.1f}-{self.t_end:.1f} s" + (f": {self.cause}" if self.cause else "")


def _active_conditions(module, index: slice, trajectories) -> list[str]:
    """The conditions of SINGULAR_CONDITIONS (if-branches where β is zero) that hold on most of
    the points ``index`` of the run ``trajectories`` = (t, x, u, w, P)."""
    names = getattr(module, "SINGULAR_CONDITIONS", ())
    if not names:
        return []
    t, x, u, w, P = trajectories
    wk = tuple(v[index] if np.ndim(v) else v for v in w)
    with np.errstate(all="ignore"):
        held = np.asarray(module._singular(t[index], x[:, index], u[:, index], wk, P), dtype=float)
    return [c for c, row in zip(names, held) if np.mean(row) > 0.5]


def _described(variables, descriptions) -> str:
    """`` (name: its description; ...)`` for the variables that have one."""
    parts = [f"{n}: {descriptions[n]}" for n in variables if descriptions.get(n)]
    return f" ({'; '.join(parts)})" if parts else ""


def _mentioned(names, conditions) -> list[str]:
    """The ``names`` that occur in the texts ``conditions`` as whole names."""
    return [n for n in names if any(re.search(rf"(?<![\w.]){re.escape(n)}(?![\w.\[])", c) for c in conditions)]


def explain(module, code: int, conditions: list[str], blocks: tuple = ()) -> tuple[str, str]:
    """``(effect, cause)`` of the reason ``code`` for this model, in its own names: which inputs
    have no effect on which outputs, and the model's ``conditions`` that hold there; ``blocks``:
    the torn blocks whose Newton solve did not converge at some points of the run."""
    inputs, outputs = ", ".join(module.INPUTS), ", ".join(module.OUTPUTS)
    if code == PSI_UNSOLVABLE:
        cause = (f"the Newton solve of {' and of '.join(blocks)} does not converge there" if blocks
                 else "psi^-1 has no solution there")
        return f"no states produce the prescribed {outputs}", cause
    if code == NO_STEP:
        return (f"the zero dynamics ({', '.join(module.ETA)}) cannot follow the prescribed {outputs}",
                "the Newton iteration of their BDF2 step does not converge there")
    if code != BETA_SINGULAR:
        return f"{inputs} beyond {'its' if len(module.INPUTS) == 1 else 'their'} limits", ""
    effect = f"{inputs} {'has' if len(module.INPUTS) == 1 else 'have'} no effect on {outputs}"
    if conditions:
        used = _mentioned(module.STATES + module.KNOWN, conditions)
        return effect, f"{' and '.join(conditions)} there{_described(used, getattr(module, 'DESCRIPTIONS', {}))}"
    where = getattr(module, "SINGULAR_WHERE", ())
    return effect, (f"the decoupling matrix beta is singular (it vanishes where {'; '.join(where)})" if where
                    else "the decoupling matrix beta is singular there")


def describe(module, t: np.ndarray, feasible: Feasibility, trajectories, blocks: tuple = ()) -> list[InfeasibleStretch]:
    """The stretches of one run where ψ⁻¹ or (3.9) has no solution (the limits are reported by
    the summary, input by input), each with its cause; ``trajectories`` = (t, x, u, w, P) of the
    run, continued (:func:`hold`); ``blocks``: the torn blocks whose Newton solve failed at
    some points (:class:`.newton.PointwiseGuess`)."""
    out = []
    # (the limits' points as feasible here: a run has many stretches beyond a limit, few without a solution)
    for a, b, code in stretches(t, np.where(feasible.reason == BEYOND_LIMITS, FEASIBLE, feasible.reason)):
        active = _active_conditions(module, slice(a, b + 1), trajectories) if code == BETA_SINGULAR else []
        out.append(InfeasibleStretch(float(t[a]), float(t[b]), code, *explain(module, code, active, blocks)))
    return out
