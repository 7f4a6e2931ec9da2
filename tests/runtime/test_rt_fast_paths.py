"""The fast computations of issue 20 against the implementations they replaced, kept here as the
references: the tolerance band (sliding-window minimum and maximum on a uniform grid, against the
sparse-table range queries of every sample's window), the smoothing driver on a uniform grid (the
stencils scattered in runs of kinks, against the scatter of the whole cycle at once: bit-identical),
and the cycle cache (a file read again only when it changed)."""
import os

import numpy as np
import pytest

from mdlsim.stdlib.cycles import Cycle, load_cycle, read_cycle_csv
from mdlsim.stdlib.drivers import SmoothDriver, _aligned_grid, _kinks, _scatter_kinks, _stencils
from mdlsim.stdlib.metrics import time_outside_band, tolerance_band

KMH = 1.0 / 3.6


# -- the references: the replaced implementations, unchanged --------------------------------------
def _old_sparse_table(values, op):
    table = [values]
    span = 1
    while 2 * span <= values.size:
        prev = table[-1]
        table.append(op(prev[:-span], prev[span:]))
        span *= 2
    return table


def _old_range_query(table, lo, hi, op, empty):
    length = hi - lo
    out = np.full(lo.shape, empty)
    ok = length > 0
    if not np.any(ok):
        return out
    lev = np.zeros(lo.shape, dtype=int)
    lev[ok] = np.floor(np.log2(length[ok])).astype(int)
    for j in np.unique(lev[ok]):
        sel = ok & (lev == j)
        row = table[j]
        out[sel] = op(row[lo[sel]], row[hi[sel] - (1 << j)])
    return out


def _old_tolerance_band(t, tk, vk, dv_kmh=2.0, dt=1.0):
    ends_lo, ends_hi = np.interp(t - dt, tk, vk), np.interp(t + dt, tk, vk)
    lo = np.searchsorted(tk, t - dt, side="left")
    hi = np.searchsorted(tk, t + dt, side="right")
    vmin = _old_range_query(_old_sparse_table(vk, np.minimum), lo, hi, np.minimum, np.inf)
    vmax = _old_range_query(_old_sparse_table(vk, np.maximum), lo, hi, np.maximum, -np.inf)
    low = np.minimum(np.minimum(ends_lo, ends_hi), vmin) - dv_kmh * KMH
    high = np.maximum(np.maximum(ends_lo, ends_hi), vmax) + dv_kmh * KMH
    return low, high


def _old_time_outside_band(t, v, tk, vk):
    low, high = _old_tolerance_band(t, tk, vk)
    out = (v < low) | (v > high)
    d = np.diff(t)
    w = np.concatenate([[d[0] / 2], (d[1:] + d[:-1]) / 2, [d[-1] / 2]])
    return float(np.sum(w * out) / np.sum(w))


class _OldSmoothDriver(SmoothDriver):
    """The smoothing driver with the replaced scatter of the stencil around every kink."""

    def _add_aligned(self, out, order, a, h, jk, ds):
        n = out.shape[1]
        m, stencils = _stencils(order, a, h)
        per = max(1, self.max_pairs // m.size)
        for start in range(0, jk.size, per):
            idx = jk[start:start + per, None] + m[None, :]
            ok = (idx >= 0) & (idx < n)
            inside = bool(ok.all())
            flat = idx.ravel() if inside else idx[ok]
            w = ds[start:start + per, None]
            for r, st in enumerate(stencils):
                wts = w * st[None, :]
                out[r] += np.bincount(flat, weights=wts.ravel() if inside else wts[ok], minlength=n)


def _random_cycle(rng, n=400, step=(1, 6)):
    """A random cycle with breakpoints on whole seconds: stops, ramps, plateaus and single peaks."""
    tk = np.concatenate([[0.0], np.cumsum(rng.integers(step[0], step[1], n - 1)).astype(float)])
    vk = np.where(rng.random(n) < 0.2, 0.0, rng.uniform(0.0, 35.0, n))
    return Cycle("random", t=tk, v=vk)


def _close(new, old, rtol=1e-12):
    """Equal to ``rtol`` relative to each row's largest magnitude (where terms of both signs cancel
    to near zero, the rounding of a sum is relative to its terms, not to the sum)."""
    return np.all(np.abs(new - old) <= rtol * np.max(np.abs(old), axis=-1, keepdims=True))


# -- the tolerance band ----------------------------------------------------------------------------
@pytest.mark.parametrize("h", [1.0, 0.5, 0.1, 0.05, 0.25])
@pytest.mark.parametrize("seed", range(4))
def test_band_by_sliding_window_equals_range_queries(seed, h):
    rng = np.random.default_rng(seed)
    c = _random_cycle(rng)
    tk, vk = np.asarray(c.t), np.asarray(c.v)
    start = float(rng.integers(0, 20))             # grids starting inside, and ending before the end
    end = tk[-1] - float(rng.integers(0, 20))
    t = start + h * np.arange(int(round((end - start) / h)) + 1)
    low, high = tolerance_band(t, c)
    ref_low, ref_high = _old_tolerance_band(t, tk, vk)
    assert _close(low, ref_low) and _close(high, ref_high)
    v = np.interp(t, tk, vk) + rng.normal(0.0, 0.5, t.size)       # a noisy run around the cycle
    assert time_outside_band(t, v, c) == pytest.approx(_old_time_outside_band(t, v, tk, vk), rel=1e-12)


def test_band_off_the_lattice_takes_the_general_path():
    rng = np.random.default_rng(7)
    tk = np.cumsum(rng.uniform(0.1, 1.5, 300))       # breakpoints anywhere
    c = Cycle("r", t=tk, v=rng.uniform(0, 30, 300))
    for t in (np.linspace(tk[0] - 2, tk[-1] + 2, 3001), np.sort(rng.uniform(tk[0], tk[-1], 500))):
        low, high = tolerance_band(t, c)
        ref_low, ref_high = _old_tolerance_band(t, tk, np.asarray(c.v))
        assert np.array_equal(low, ref_low) and np.array_equal(high, ref_high)


@pytest.mark.parametrize("name", ["NEDC", "FTP75", "UDDS", "HWFET"])
@pytest.mark.parametrize("h", [0.1, 1.0])
def test_band_on_the_shipped_cycles(name, h):
    c = load_cycle(name)
    t = c.t[0] + h * np.arange(int(round(c.duration / h)) + 1)
    low, high = tolerance_band(t, c)
    ref_low, ref_high = _old_tolerance_band(t, np.asarray(c.t), np.asarray(c.v))
    assert _close(low, ref_low) and _close(high, ref_high)


# -- the smoothing driver --------------------------------------------------------------------------
@pytest.mark.parametrize("a", [0.7, 2.0, 5.0])
@pytest.mark.parametrize("h", [1.0, 0.1, 0.05, 0.5])
@pytest.mark.parametrize("seed", range(3))
def test_smoothing_in_runs_of_kinks_equals_the_old_scatter(seed, h, a):
    rng = np.random.default_rng(100 + seed)
    c = _random_cycle(rng, n=300)
    start = float(rng.integers(-10, 10))             # grids reaching beyond the cycle's ends and inside them
    end = c.t[-1] + float(rng.integers(-10, 10))
    t = start + h * np.arange(int(round((end - start) / h)) + 1)
    assert np.array_equal(SmoothDriver(a).reference(c, t, 4), _OldSmoothDriver(a).reference(c, t, 4))


@pytest.mark.parametrize("pairs", [1, 50, 400, 10**9])
def test_scatter_in_runs_of_kinks_equals_the_old_scatter(pairs):
    """Whatever the runs of kinks, every sample sums its kinks' terms in the same order."""
    rng = np.random.default_rng(pairs % 1000)
    c = _random_cycle(rng, n=400, step=(1, 9))
    t = -3.0 + 0.1 * np.arange(int(round((c.t[-1] + 6.0) / 0.1)) + 1)
    kt, ds = _kinks(np.asarray(c.t), np.asarray(c.v))
    h, jk = _aligned_grid(t, kt)
    m, stencils = _stencils(3, 2.0, h)
    ref = np.zeros((4, t.size))
    _OldSmoothDriver(2.0)._add_aligned(ref, 3, 2.0, h, jk, ds)
    out = np.zeros((4, t.size))
    _scatter_kinks(out, m, stencils, jk, ds, pairs)
    assert np.array_equal(out, ref)


@pytest.mark.parametrize("name", ["NEDC", "FTP75", "UDDS", "HWFET"])
@pytest.mark.parametrize("h", [0.1, 1.0])
def test_smoothing_of_the_shipped_cycles(name, h):
    c = load_cycle(name)
    t = c.t[0] + h * np.arange(int(round(c.duration / h)) + 1)
    assert np.array_equal(SmoothDriver(2.0).reference(c, t, 2), _OldSmoothDriver(2.0).reference(c, t, 2))


# -- the cycle cache -------------------------------------------------------------------------------
def test_shipped_cycles_are_read_once():
    assert load_cycle("FTP75") is load_cycle("ftp-75")
    assert load_cycle("NEDC") is load_cycle("nedc")
    ref = read_cycle_csv(load_cycle.__globals__["_resolve_builtin"]("udds"))
    udds = load_cycle("UDDS")
    assert np.array_equal(udds.t, ref.t) and np.array_equal(udds.v, ref.v)
    assert not udds.t.flags.writeable


def test_user_file_is_read_again_when_it_changes(tmp_path):
    path = tmp_path / "mine.csv"
    path.write_text("time_s,speed_kmh\n0,0\n10,36\n20,0\n", encoding="utf-8")
    first = load_cycle(path)
    assert load_cycle(str(path)) is first
    assert first.v[1] == pytest.approx(10.0)
    path.write_text("time_s,speed_kmh\n0,0\n10,72\n20,0\n30,0\n", encoding="utf-8")
    stamp = path.stat().st_mtime_ns
    os.utime(path, ns=(stamp + 10**9, stamp + 10**9))            # a newer modification time
    second = load_cycle(path)
    assert second is not first and second.v[1] == pytest.approx(20.0) and second.t[-1] == 30.0
    assert load_cycle(path, speed_unit="mph") is not second        # other options: read with them


# -- the summary's per-call overhead (issue 20: the fixed cost of a whole call) -------------------
def _old_signal_magnitude(u, axis=-1):
    return np.nanmax(np.abs(np.asarray(u, dtype=float)), axis=axis, initial=0.0)


def _old_infeasible_stretches(t, u, name, lo=None, hi=None):
    from mdlsim.stdlib.metrics import Stretch
    from mdlsim.stdlib.runtime.feasibility import limit_tolerance
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    found = []
    mag = _old_signal_magnitude(u)
    above = None if hi is None else u > hi + limit_tolerance(u, hi, magnitude=mag)
    below = None if lo is None else u < lo - limit_tolerance(u, lo, magnitude=mag)
    for limit, kind, mask in ((hi, "above max", above), (lo, "below min", below)):
        if mask is None or not mask.any():
            continue
        edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
        starts = np.nonzero(edges == 1)[0]
        stops = np.nonzero(edges == -1)[0]
        if kind == "above max":
            seg_worst = np.maximum.reduceat(np.where(mask, u, -np.inf), starts)
        else:
            seg_worst = np.minimum.reduceat(np.where(mask, u, np.inf), starts)
        lim = float(limit)
        found.extend((a, Stretch(a, b, name, kind, wv, lim))
                     for a, b, wv in zip(t[starts].tolist(), t[stops - 1].tolist(), seg_worst.tolist()))
    found.sort(key=lambda p: p[0])
    return [s for _, s in found]


def _random_signal(rng, n):
    """A signal crossing the limits [-1, 1] in stretches of every length, with NaN now and then,
    values just beyond a limit by less than rounding, and stretches at both ends."""
    u = np.repeat(rng.uniform(-1.6, 1.6, n // 5 + 1), rng.integers(1, 9, n // 5 + 1))[:n]
    u = u + rng.normal(0.0, 0.05, u.size)
    u[rng.random(u.size) < 0.02] = 1.0 + 1e-13
    if rng.random() < 0.5:
        u[rng.random(u.size) < 0.01] = np.nan
    return u


@pytest.mark.parametrize("seed", range(12))
def test_infeasible_stretches_equal_the_old_implementation(seed):
    from mdlsim.stdlib.metrics import infeasible_stretches
    from mdlsim.stdlib.runtime.feasibility import signal_magnitude
    rng = np.random.default_rng(500 + seed)
    u = _random_signal(rng, int(rng.integers(50, 3000)))
    t = np.cumsum(rng.uniform(0.05, 1.0, u.size))
    mag, ref = signal_magnitude(u), _old_signal_magnitude(u)
    assert mag == ref or (np.isnan(mag) and np.isnan(ref))
    rows = np.stack([u, -u, np.where(np.isnan(u), 0.0, u)])
    assert np.array_equal(signal_magnitude(rows), _old_signal_magnitude(rows))
    for lo, hi in ((-1.0, 1.0), (None, 1.0), (-1.0, None), (None, None), (-5.0, 5.0)):
        new, old = infeasible_stretches(t, u, "u", lo, hi), _old_infeasible_stretches(t, u, "u", lo, hi)
        assert new == old
    assert any(s.kind == "below min" for s in new + _old_infeasible_stretches(t, u, "u", -1.0, 1.0))


@pytest.mark.parametrize("seed", range(6))
def test_tracking_metrics_equal_the_old_sums(seed):
    """The tracking error and the share outside the band from the summary against the formulas
    they replaced (np.sum of each product), to the bit."""
    from mdlsim.stdlib.metrics import Summary, _tracked, on_grid, trapezoid_rows
    from mdlsim.stdlib.runtime import Result
    rng = np.random.default_rng(900 + seed)
    c = _random_cycle(rng, n=200)
    t = np.arange(0.0, c.t[-1], [0.1, 1.0, 0.5][seed % 3])
    grid = on_grid(t, c)
    v = grid.vc + rng.normal(0.0, 0.6, t.size)
    res = Result(t=t, x=v[None], u=np.zeros((1, t.size)), y=v[None], states=("v",), inputs=("F",), outputs=("v",))
    s = Summary()
    _tracked(s, res, "v", grid)
    w, dev = grid.weights, v - grid.vc
    k = int(np.argmax(np.abs(dev)))
    assert s.tracking_rms == float(np.sqrt(np.sum(w * dev**2) / np.sum(w)))
    assert (s.tracking_max, s.tracking_t_max) == (float(abs(dev[k])), float(t[k]))
    low, high = grid.band
    assert s.outside_band == float(np.sum(w * ((v < low) | (v > high))) / np.sum(w))
    rows = np.stack([v, dev, v**2])
    assert np.array_equal(trapezoid_rows(rows, w), np.sum(rows * w, axis=-1))


# -- the inverse run's continuation through the points without a solution ------------------------
def _old_hold(a, bad):
    if a is None or not bad.any():
        return a
    n = bad.shape[-1]
    index = np.where(bad, -1, np.arange(n))
    index = np.maximum.accumulate(index, axis=-1)
    first_good = np.argmax(~bad, axis=-1)
    index = np.where(index < 0, first_good[..., None], index)
    return np.take_along_axis(a, np.broadcast_to(index, a.shape), axis=-1)


@pytest.mark.parametrize("seed", range(10))
def test_hold_of_one_run_equals_the_old_index(seed):
    """The held states and inputs of one run (bad points written from the good point before them)
    against the whole-grid index they replaced, to the bit: stretches of every length, at both
    ends, none, and all points bad; rows of NaN kept where they are good."""
    from mdlsim.stdlib.runtime.feasibility import hold
    rng = np.random.default_rng(1300 + seed)
    n = int(rng.integers(2, 400))
    a = rng.normal(size=(3, n))
    a[1, rng.random(n) < 0.1] = np.nan
    for share in (0.0, 0.02, 0.3, 0.9, 1.0):
        bad = rng.random(n) < share
        if seed % 2:
            bad[: int(rng.integers(1, n))] = share > 0     # a stretch from the start
        new, old = hold(a, bad), _old_hold(a, bad)
        assert new.shape == old.shape and np.array_equal(new, old, equal_nan=True)
        assert not bad.any() or new is not a                # the caller's array is not written
    batch = rng.normal(size=(2, 4, n))
    bad = rng.random((4, n)) < 0.2
    bad[2] = True
    assert np.array_equal(hold(batch, bad), _old_hold(batch, bad))


@pytest.mark.parametrize("seed", range(8))
def test_stretches_without_a_solution_leave_out_the_limits_as_before(seed):
    """The stretches feasibility.describe lists (those without a solution: the limits' points are
    left out before the stretches are found) equal the stretches of the whole reason array with
    the limits' stretches dropped after, as it did: a stretch without a solution next to one beyond
    a limit keeps its ends."""
    from mdlsim.stdlib.runtime.feasibility import BEYOND_LIMITS, FEASIBLE, stretches
    rng = np.random.default_rng(1700 + seed)
    n = int(rng.integers(8, 600))
    reason = np.repeat(rng.choice([0, 0, 1, 2, 3, 3, 4], n), rng.integers(1, 6, n))[:n].astype(np.int8)
    k = int(rng.integers(0, n - 6))
    reason[k:k + 6] = (0, 2, 3, 3, 2, 3)            # beside a limit's stretch, on both sides
    t = np.cumsum(rng.uniform(0.1, 1.0, n))
    old = [s for s in stretches(t, reason) if s[2] != BEYOND_LIMITS]
    assert stretches(t, np.where(reason == BEYOND_LIMITS, FEASIBLE, reason)) == old
    assert (k + 1, k + 1, 2) in old and (k + 4, k + 4, 2) in old


def test_result_lookup_equals_the_names_table():
    """result[name] finds a variable in its group without building the names table: every name
    gives the row the table names (a state that is also an output is the state; η after the
    states), then the known inputs, the algebraic variables and the aliases; an unknown name is
    a KeyError listing the names."""
    from mdlsim.stdlib.runtime import Result
    rng = np.random.default_rng(2100)
    t = np.linspace(0.0, 1.0, 7)
    res = Result(t=t, x=rng.normal(size=(2, 7)), u=rng.normal(size=(1, 7)), y=rng.normal(size=(3, 7)),
                 states=("v", "p"), inputs=("A",), outputs=("v", "W", "q"), eta=rng.normal(size=(2, 7)),
                 eta_names=("q", "z"), w={"gear": np.full(7, 2.0)}, algebraic={"F": t * 3.0},
                 aliases={"v2": ("v", 2.0), "c": (None, 5.0)})
    for name, (fld, row) in res.names.items():
        assert res[name] is not None and np.array_equal(res[name], getattr(res, fld)[row])
    assert np.array_equal(res["v"], res.x[0]) and np.array_equal(res["q"], res.eta[0])
    assert np.array_equal(res["gear"], np.full(7, 2.0)) and np.array_equal(res["F"], t * 3.0)
    assert np.array_equal(res["v2"], 2.0 * res.x[0]) and np.array_equal(res["c"], np.full(7, 5.0))
    listed = r"no variable 'nope' in this result \(it has: A, F, W, c, gear, p, q, v, v2, z\)"
    with pytest.raises(KeyError, match=listed):
        res["nope"]


def _old_assess(module, x, u, held=None):
    from mdlsim.stdlib.runtime.feasibility import (BETA_SINGULAR, BEYOND_LIMITS, FEASIBLE, PSI_UNSOLVABLE,
                                                   _beyond_limits)
    psi = ~np.all(np.isfinite(x), axis=0)
    beta = ~np.all(np.isfinite(u), axis=0) & ~psi
    limits = _beyond_limits(module, u) & ~psi & ~beta
    reason = np.zeros(psi.shape, dtype=np.int8)
    reason[psi] = PSI_UNSOLVABLE
    reason[beta] = BETA_SINGULAR
    reason[limits] = BEYOND_LIMITS
    if held is not None:
        reason = np.where(held != FEASIBLE, held, reason).astype(np.int8)
    return reason


@pytest.mark.parametrize("seed", range(8))
def test_feasibility_equals_the_old_assessment(seed):
    """The reason codes of an inverse run's points (ψ⁻¹ without a solution, β singular, an input
    beyond its limits, a held step) against the assessment they replaced: runs solved everywhere
    (the limits alone) and runs with NaN states or inputs, one run and a batch."""
    from types import SimpleNamespace

    from mdlsim.stdlib.runtime.feasibility import FEASIBLE, NO_STEP, assess
    limits = {"a": (-1.0, 1.0), "b": (None, 0.5), "c": (0.0, None)}
    module = SimpleNamespace(INPUTS=("a", "b", "c"), INPUT_LIMITS=limits)
    rng = np.random.default_rng(2500 + seed)
    shape = (int(rng.integers(2, 300)),) if seed % 2 else (3, int(rng.integers(2, 300)))
    for nan_share in (0.0, 0.0, 0.05):
        x, u = rng.normal(0.0, 1.0, (2,) + shape), rng.normal(0.0, 1.0, (3,) + shape)
        x[rng.random(x.shape) < nan_share] = np.nan
        u[rng.random(u.shape) < nan_share] = np.nan
        held = np.where(rng.random(shape) < 0.05, NO_STEP, FEASIBLE).astype(np.int8) if seed % 3 == 0 else None
        new, old = assess(module, x, u, held), _old_assess(module, x, u, held)
        assert new.reason.dtype == np.int8 and np.array_equal(new.reason, old)
        assert np.array_equal(new.mask, old == FEASIBLE)
        assert (old == 3).any() and ((old == 1).any() or nan_share == 0.0)
