"""Bad numbers in the user's files: cycle files and --input/--Y tables are checked on reading,
with the file, the line and the column (issue 17, "Silently wrong or lost")."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.stdlib.cycles import CycleError, read_cycle_csv
from mdlsim.stdlib.simulation import known_inputs

from .conftest import MODEL, write_model


@pytest.mark.parametrize("cell, why", [
    ("1_0", "'1_0' is not a number"),                                   # Python's float() reads 10
    ("1e999999", "'1e999999' is too large for a number"),              # float() reads inf
    ("nan", "'nan' is not a number"), ("inf", "'inf' is not a number"), ("-Infinity", "is not a number"),
    ("", "'' is empty: a missing value (a gap)"), ("0x10", "'0x10' is not a number"),
])
def test_cycle_file_cells(tmp_path, cell, why):
    path = tmp_path / "c.csv"
    path.write_text(f"time_s,speed_kmh\n0,0\n1,{cell}\n2,0\n")
    with pytest.raises(CycleError) as err:
        read_cycle_csv(path)
    assert str(err.value).startswith(f"{path}, line 3, column 2 ('speed_kmh'): ") and why in str(err.value)


def test_cycle_file_numbers_still_read(tmp_path):
    path = tmp_path / "c.csv"
    path.write_text("time_s,speed_kmh\n0,+0\n1.5,1.5e1\n2,.5\n3,7.\n")
    cyc = read_cycle_csv(path)
    np.testing.assert_array_equal(cyc.t, [0, 1.5, 2, 3])
    np.testing.assert_allclose(cyc.v * 3.6, [0, 15, 0.5, 7], rtol=1e-15)


@pytest.mark.parametrize("encoding", ["utf-16", "utf-8-sig", "utf-32"])
def test_cycle_file_in_unicode_encodings_with_a_mark(tmp_path, encoding):
    path = tmp_path / "c.csv"
    path.write_text("time_s,speed_kmh\n0,0\n1,36\n", encoding=encoding)
    assert read_cycle_csv(path).v[1] == pytest.approx(10.0, rel=1e-15)


def test_cycle_file_neither_utf8_nor_marked(tmp_path):
    path = tmp_path / "c.csv"
    path.write_bytes(b"time_s,speed_kmh\n0,0\n1,3\xe96\n")
    with pytest.raises(CycleError, match=r"c.csv, line 3: not UTF-8 text \(byte 0xe9\); save the file as UTF-8"):
        read_cycle_csv(path)


class _FiveSpeed:
    MODEL = "FiveSpeed"
    KNOWN = ("gear",)
    KNOWN_LIMITS = {"gear": (0.0, 5.0)}
    PARAMETERS: dict = {}


def test_gear_9_in_a_cycle_file_is_not_clamped(tmp_path):
    path = tmp_path / "c.csv"
    path.write_text("time_s,speed_kmh,gear\n0,0,1\n1,10,9\n2,0,1\n")
    cyc = read_cycle_csv(path)
    with pytest.raises(CycleError, match=r"gear 9 at t = 1 s, but FiveSpeed's gear has min 0 and max 5"):
        known_inputs(_FiveSpeed, cyc, np.array([0.0, 1.0, 2.0]))
    path.write_text("time_s,speed_kmh,gear\n0,0,1\n1,10,5\n2,0,1\n")
    np.testing.assert_array_equal(known_inputs(_FiveSpeed, read_cycle_csv(path), np.array([0.5, 1.5]))["gear"],
                                  [1, 5])


@pytest.mark.parametrize("cell, why", [("nan", "'nan' is not a number"), ("1e999999", "is too large"),
                                       ("inf", "'inf' is not a number"), ("1_0", "'1_0' is not a number")])
def test_input_table_non_finite_and_malformed(tmp_path, cli, cell, why):
    path = write_model(tmp_path, "Decay", MODEL)
    table = tmp_path / "u.csv"
    table.write_text(f"t,u\n0,0\n1,{cell}\n2,0\n")
    rc, _, err = cli("simulate", path, "--mode", "forward", "--input", table)
    assert rc == 2 and f"{table}, line 3, column 2 ('u'): " in err and why in err


def test_input_table_in_utf16(tmp_path, cli):
    """A spreadsheet's "Unicode text": read, not "utf-8"."""
    path = write_model(tmp_path, "Decay", MODEL)
    table = tmp_path / "u.csv"
    table.write_text("t,u\n0,1\n1,1\n2,1\n", encoding="utf-16")
    rc, out, err = cli("simulate", path, "--mode", "forward", "--input", table, "--csv", tmp_path / "o.csv")
    assert rc == 0, err
    rows = (tmp_path / "o.csv").read_text().splitlines()
    t, x = (float(v) for v in rows[-1].split(",")[:2])
    assert (t, x) == (2.0, pytest.approx(2.0, rel=1e-5))            # x' = -x/2 + 1 from x = 2: at rest
