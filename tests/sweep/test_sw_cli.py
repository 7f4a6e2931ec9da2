"""mdlc sweep: the CSV's rows and columns (product order), --top, the summary, usage errors."""
from __future__ import annotations

import csv
import itertools

import numpy as np
import pytest

from mdlsim.stdlib.sweep import METRICS

from .conftest import BASIC


def _read(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def test_csv_rows_and_columns(cli, tmp_path):
    out = tmp_path / "sweep.csv"
    rc, stdout, stderr = cli("sweep", BASIC, "--cycle", "NEDC", "--mode", "inverse", "--driver", "smooth:a=2",
                             "--param", "i[1]=12.0:14.0:3", "--param", "i[2]=6.0,7.5", "--param", "m=1500,1700",
                             "--set", "c_r=0.011", "--csv", out, "--top", "4", "--chunk", "5")
    assert rc == 0, stderr
    header, rows = _read(out)
    assert header == ["i[1]", "i[2]", "m"] + [m for m in METRICS] + ["error"]
    assert len(rows) == 3 * 2 * 2
    expected = list(itertools.product((12.0, 13.0, 14.0), (6.0, 7.5), (1500.0, 1700.0)))
    assert [tuple(float(v) for v in r[:3]) for r in rows] == expected
    fuel = np.array([float(r[header.index("fuel_l_per_100km")]) for r in rows])
    assert np.all(np.isfinite(fuel)) and np.all((fuel > 3) & (fuel < 20))
    assert all(r[-1] == "" for r in rows)
    assert {r[header.index("feasible")] for r in rows} <= {"0", "1"}
    # the summary and the --top table: the 4 lowest fuel figures, lowest first
    assert "12 parameter sets" in stdout and "c_r=0.011" in stdout and f"csv: {out} (12 rows)" in stdout
    table = stdout.split("== best 4 by fuel_l_per_100km\n")[1].splitlines()
    assert table[0].split()[:5] == ["row", "i[1]", "i[2]", "m", "fuel_l_per_100km"]
    shown = [int(line.split()[0]) for line in table[1:5]]
    assert shown == list(np.argsort(fuel, kind="stable")[:4])


def test_json_output(cli):
    import json
    rc, stdout, _ = cli("sweep", BASIC, "--driver", "smooth:a=2", "--param", "r=0.28,0.3", "--top", "1", "--json")
    assert rc == 0
    out = json.loads(stdout)
    assert out["n_sets"] == 2 and out["backend"] == "local" and len(out["top"]) == 1
    assert set(out["top"][0]) >= {"r", "fuel_l_per_100km", "error"}


@pytest.mark.parametrize("argv, message", [
    ([], "at least one --param"),
    (["--param", "mm=1,2"], "did you mean 'm'"),
    (["--param", "i=1,2"], "array parameter"),
    (["--param", "m=1:2:0"], "at least 1"),
    (["--param", "m=1,2", "--set", "m=3"], "also swept"),
    (["--param", "m=1,2", "--set", "rr=3"], "did you mean 'r'"),
    (["--param", "m=1,2", "--chunk", "0"], "--chunk 0"),
    (["--param", "m=1,2", "--sort", "fuel"], "did you mean 'fuel_l_per_100km'"),
    (["--param", "m=1,2", "--scheduler", "tcp://127.0.0.1:1"], "for --backend dask"),
    (["--param", "m=1,2", "--cycle", "NOPE"], "NOPE"),
])
def test_usage_errors(cli, argv, message):
    rc, stdout, stderr = cli("sweep", BASIC, *argv)
    assert rc == 2, (stdout, stderr)
    assert message in stderr and "Traceback" not in stderr


def test_missing_file(cli, tmp_path):
    rc, _, stderr = cli("sweep", tmp_path / "none.mdl", "--param", "m=1,2")
    assert rc == 2 and "no such file" in stderr
