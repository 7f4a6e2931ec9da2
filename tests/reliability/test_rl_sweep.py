"""Sweeps under faults: NaN sets marked infeasible with the reason, rows kept when the sweep is
interrupted, the output place checked before the work, workers that end with their parent
(issue 17, "Sweeps")."""
from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.sweep import sweep

from .conftest import ROOT, default_sigint, write_model

CAR = """
model Car "a vehicle on a cycle; its fuel flow is NaN for c < 0"
  parameter Real m = 1000;
  parameter Real c = 1;
  input Real F(start=0);
  output Real v(start=0, unit="m/s");
  output Real W_f(unit="kg/s");
equation
  m*der(v) = F - 0.5*v;
  W_f = 1e-4*sqrt(c)*(1 + abs(F)/1000);
  annotation(inverse(inputs={F}, outputs={v}));
end Car;
"""


@pytest.mark.parametrize("mode", ["inverse", "forward"])
def test_a_set_whose_run_turns_nan_is_infeasible_with_the_reason(tmp_path, mode):
    """Inverse and forward sweeps (issue 17: a forward sweep marked a NaN-fuel set feasible and
    --feasible-only ranked it best)."""
    mod = load(write_model(tmp_path, "Car", CAR), mode)
    options = {"driver": "smooth:a=2"} if mode == "inverse" else {"method": "LSODA"}
    res = sweep(mod, "NEDC", ["c=-1,1"], dt=1.0, t_end=100, progress=False, **options)
    assert list(res["feasible"]) == [0, 1]
    assert res.errors[0] == "output W_f is nan at t = 0 s" and 1 not in res.errors
    assert [r["c"] for r in res.top(2, feasible_only=True).rows()] == [1.0]


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(c) for c in text.split()]


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def _sweep_process(tmp_path, *extra) -> subprocess.Popen:
    path = write_model(tmp_path, "Car", CAR)
    subprocess.run([sys.executable, "-m", "mdlsim.compiler.cli", "compile", str(path), "--mode", "inverse"],
                   cwd=ROOT, check=True, capture_output=True, timeout=300)
    return subprocess.Popen([sys.executable, "-m", "mdlsim.compiler.cli", "sweep", str(path), "--cycle", "NEDC",
                             "--param", "m=900:1100:4000", "--chunk", "1", "--csv", str(tmp_path / "out.csv"),
                             *extra], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_sigint)


def _wait_for(condition, seconds: float = 120) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return False


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT])
def test_workers_end_with_their_parent(tmp_path, sig):
    proc = _sweep_process(tmp_path, "--processes", "--workers", "2")
    try:
        assert _wait_for(lambda: len(_children(proc.pid)) >= 2), proc.stderr.read() if proc.poll() else ""
        workers = _children(proc.pid)
        proc.send_signal(sig)
        proc.wait(timeout=60)
        assert _wait_for(lambda: not any(_alive(w) for w in workers), 30), [w for w in workers if _alive(w)]
    finally:
        if proc.poll() is None:
            proc.kill()


@pytest.mark.slow
def test_rows_done_before_an_interrupt_are_kept(tmp_path):
    proc = _sweep_process(tmp_path)
    partial = tmp_path / "out.partial.csv"
    try:
        assert _wait_for(lambda: partial.exists() and len(partial.read_text().splitlines()) > 3)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130
    rows = partial.read_text().splitlines()
    assert f"rows kept in {partial}" in err and rows[0].startswith("m,fuel_l_per_100km,")
    assert float(rows[1].split(",")[0]) == 900.0 and not (tmp_path / "out.csv").exists()


def test_the_output_place_is_checked_before_the_work(tmp_path, cli):
    path = write_model(tmp_path, "Car", CAR)
    started = time.monotonic()
    rc, _, err = cli("sweep", path, "--param", "m=900,1000", "--csv", tmp_path)
    assert rc == 2 and f"--csv {tmp_path}: is a folder, not a file" in err
    rc, _, err = cli("sweep", path, "--param", "m=900,1000", "--csv", "/proc/mdlc-sweep.csv")
    assert rc == 2 and "--csv /proc/mdlc-sweep.csv: cannot be written" in err
    assert time.monotonic() - started < 5 and not list((tmp_path / "cache").glob("*.py"))   # nothing compiled


def test_a_finished_sweep_leaves_no_partial_file(tmp_path, cli):
    path = write_model(tmp_path, "Car", CAR)
    rc, _, err = cli("sweep", path, "--param", "m=900,1000", "--t-end", "50", "--dt", "1", "--csv",
                     tmp_path / "out.csv")
    assert rc == 0, err
    assert sorted(f.name for f in tmp_path.iterdir() if f.suffix == ".csv") == ["out.csv"]
    assert len((tmp_path / "out.csv").read_text().splitlines()) == 3


@pytest.mark.slow
def test_dask_rows_are_handed_on_as_tasks_complete_and_kept_on_an_interrupt(tmp_path):
    """The dask backend calls on_chunk as each task completes (before: never, so `mdlc sweep
    --backend dask --csv` kept nothing of an interrupted sweep); an interrupt in on_chunk stops
    the sweep and cancels the tasks not done; the rows handed on equal the local backend's."""
    distributed = pytest.importorskip("dask.distributed")
    mod = load(write_model(tmp_path, "Car", CAR), "inverse")
    options = dict(driver="smooth:a=2", dt=1.0, t_end=200, progress=False, chunk=8)
    local = sweep(mod, "NEDC", ["m=900:1100:64"], **options)
    seen: list = []

    def keep_all(item, outcome):
        seen.append((item[0], outcome[0]))

    def interrupt_at_the_second(item, outcome):
        keep_all(item, outcome)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  host="127.0.0.1") as cluster, distributed.Client(cluster) as client:
        full = sweep(mod, "NEDC", ["m=900:1100:64"], backend="dask", scheduler=client, on_chunk=keep_all, **options)
        assert sorted(int(r) for rows, _ in seen for r in rows) == list(range(64))
        for rows, metrics in seen:
            for name in ("fuel_l_per_100km", "distance_km", "tracking_rms_kmh"):
                assert list(metrics[name]) == list(local[name][rows]) == list(full[name][rows])
        seen.clear()
        with pytest.raises(KeyboardInterrupt):
            sweep(mod, "NEDC", ["m=900:1100:64"], backend="dask", scheduler=client,
                  on_chunk=interrupt_at_the_second, **options)
        assert len(seen) == 2 and all(list(m["fuel_l_per_100km"]) == list(local["fuel_l_per_100km"][rows])
                                      for rows, m in seen)
        assert _wait_for(lambda: not any(client.processing().values()), 30)


@pytest.mark.slow
def test_dask_rows_done_before_an_interrupt_are_kept(tmp_path):
    pytest.importorskip("dask.distributed")
    proc = _sweep_process(tmp_path, "--backend", "dask", "--workers", "2")
    partial = tmp_path / "out.partial.csv"
    try:
        assert _wait_for(lambda: partial.exists() and len(partial.read_text().splitlines()) > 3, 240)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    rows = partial.read_text().splitlines()
    assert f"rows kept in {partial}" in err and rows[0].startswith("m,fuel_l_per_100km,")
    assert len(rows) > 3 and not (tmp_path / "out.csv").exists()
