"""Inverse runs over cycles the vehicle cannot quite follow (issue 16): the README's FTP75 run with
0.45 m wheels completes, lists where the throttle has no authority and why, writes its CSV with
the feasibility mask, and exits with status 0 (4 with --strict); a sweep over wheel radii ranks
every set, the infeasible ones with the share of their time without a solution.

The independent facts checked: at 26 points (the count the run reported when it still failed
on them: t = 194.2, 194.3, 194.4 s and 23 more) the prescribed acceleration needs an intake
manifold pressure at or above the ambient one, where the throttle's flow, and so beta, is zero;
there the states still produce the prescribed speed (v = the smoothed cycle) and the held throttle
is the last feasible one.
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from mdlsim.compiler.cli import main
from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.cycles import load_cycle
from mdlsim.stdlib.drivers import SmoothDriver
from mdlsim.stdlib.simulation import run_cycle
from mdlsim.stdlib.sweep import sweep

ROOT = Path(__file__).resolve().parents[2]
BASIC = ROOT / "models" / "BasicPowertrain.mdl"
P_AMBIENT = 1e5          # Pa, the model's p_a
EXIT_INFEASIBLE = 4      # documented in mdlc simulate --help


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("MDLSIM_CACHE", str(tmp_path_factory.getbasetemp() / "mdlsim-cache"))


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    with path.open() as fh:
        rows = list(csv.reader(fh))
    # (each header carries the variable's unit, "A_eff [m2]": the name is what precedes it)
    return {name.split(" [")[0]: np.array([float(r[k]) for r in rows[1:]]) for k, name in enumerate(rows[0])}


@pytest.mark.slow
def test_readme_ftp75_with_large_wheels_completes(tmp_path, capsys):
    out = tmp_path / "out" / "ftp.csv"
    argv = ["simulate", str(BASIC), "--cycle", "FTP75", "--driver", "smooth:a=2", "--set", "r=0.45",
            "--csv", str(out)]
    assert main(argv) == 0
    stdout, stderr = capsys.readouterr()
    assert "A_eff has no effect on v at t = 194.2-195.4 s: p_i/engine.ambient.p >= 1 there" in stdout
    assert "A_eff has no effect on v at t = 1563.2-1564.4 s" in stdout
    assert "inverse infeasible     26 points" in stdout
    assert "completed with infeasible stretches" in stderr
    cols = _read_csv(out)
    bad = cols["feasible"] == 0
    assert len(cols["t"]) == 18741
    unsolved = bad & (cols["A_eff"] >= 0)          # (the rest: a brake needed, A_eff below its min)
    np.testing.assert_allclose(cols["t"][unsolved][:3], [194.2, 194.3, 194.4])
    assert np.count_nonzero(unsolved & (cols["p_i"] >= P_AMBIENT)) == 26
    assert np.all(cols["p_i"][~bad] < P_AMBIENT)
    # the held throttle is the last feasible one
    first = np.nonzero(unsolved)[0][0]
    assert cols["A_eff"][first] == cols["A_eff"][first - 1] and cols["feasible"][first - 1] == 1
    assert main(argv + ["--strict"]) == EXIT_INFEASIBLE
    assert "completed with infeasible stretches" in capsys.readouterr().err
    assert out.exists()


def test_infeasible_run_keeps_the_prescribed_speed_and_its_fuel():
    inv = load(BASIC, "inverse")
    run = run_cycle(inv, "FTP75", driver="smooth:a=2", p={"r": 0.45})
    res, summary = run.result, run.summary
    # the states produce the prescribed (smoothed) speed at every point, the infeasible ones too
    Yd = SmoothDriver(2).reference(load_cycle("FTP75"), res.t, inv.RELATIVE_DEGREE[0])
    np.testing.assert_allclose(res["v"], Yd[0], rtol=1e-12, atol=1e-12)
    unsolved = (res.infeasible_reason == 1) | (res.infeasible_reason == 2)
    assert np.count_nonzero(unsolved) == summary.infeasible_points == 26
    times = [t for s in summary.infeasible for t in (s.t_start, s.t_end)]
    assert times == pytest.approx([194.2, 195.4, 1563.2, 1564.4])
    assert summary.fuel_l_per_100km is not None and np.isfinite(summary.fuel_l_per_100km)
    assert np.all(np.isfinite(res.u)) and np.all(np.isfinite(res.x))


def test_sweep_over_wheel_radii_ranks_the_infeasible_sets():
    """r = 0.30 and 0.35 m follow FTP75 everywhere; 0.40, 0.45, 0.50 m have points without a
    solution: every set has a fuel figure and the ranking covers all five."""
    inv = load(BASIC, "inverse")
    radii = [0.30, 0.35, 0.40, 0.45, 0.50]
    res = sweep(inv, "FTP75", {"r": radii}, driver="smooth:a=2", progress=False)
    assert not res.errors
    share = np.asarray(res.columns["infeasible_pct"])
    assert np.all(share[:2] == 0) and np.all(share[2:] > 0)
    single = run_cycle(inv, "FTP75", driver="smooth:a=2", p={"r": 0.45}).summary
    assert share[3] == pytest.approx(100 * single.infeasible_fraction, rel=1e-12)
    assert res.columns["fuel_l_per_100km"][3] == pytest.approx(single.fuel_l_per_100km, rel=1e-12)
    ranked = res.top(5)
    assert sorted(ranked.info["rows"].tolist()) == [0, 1, 2, 3, 4]
    fuel = np.asarray(ranked.columns["fuel_l_per_100km"])
    assert np.all(np.diff(fuel) >= 0)
    assert np.all(np.asarray(res.top(5, feasible_only=True).columns["infeasible_pct"]) == 0)


@pytest.mark.slow
def test_readme_ftp75_with_large_wheels_completes_with_zero_dynamics(tmp_path, capsys):
    """The flexible powertrain (zero dynamics p_i) on the README's FTP75 run with 0.45 m wheels:
    the run completes (before: "the Newton matrix of the zero dynamics is singular"), with p_i
    held at its last feasible value where the BDF2 step has no solution. The held points are
    those where the rigid BasicPowertrain needs p_i >= p_a (its 26 points, computed algebraically,
    and their neighbours), and the cause is the one named there."""
    flex = ROOT / "models" / "FlexPowertrain.mdl"
    out = tmp_path / "flex.csv"
    argv = ["simulate", str(flex), "--cycle", "FTP75", "--driver", "smooth:a=2", "--set", "r=0.45",
            "--csv", str(out)]
    assert main(argv) == 0
    stdout, stderr = capsys.readouterr()
    cause = "the decoupling matrix beta is singular (it vanishes where p_i/engine.ambient.p >= 1)"
    assert f"A_eff has no effect on v at t = 194.2-195.4 s: {cause}" in stdout
    assert "A_eff has no effect on v at t = 1563.2-1564.4 s" in stdout
    assert "completed with infeasible stretches" in stderr
    cols = _read_csv(out)
    rigid = run_cycle(load(BASIC, "inverse"), "FTP75", driver="smooth:a=2", p={"r": 0.45}).result
    rigid_unsolved = (rigid.infeasible_reason == 1) | (rigid.infeasible_reason == 2)
    held = (cols["feasible"] == 0) & (cols["A_eff"] >= 0)
    assert np.count_nonzero(rigid_unsolved) == 26 and np.all(held[rigid_unsolved])
    assert np.count_nonzero(held) <= 26 + 4                  # (one neighbour at either end of each stretch)
    first = int(np.argmax(held))
    assert cols["p_i"][first] == cols["p_i"][first - 1] < P_AMBIENT
    assert np.all(cols["p_i"] < P_AMBIENT) and np.all(np.isfinite(cols["A_eff"]))
