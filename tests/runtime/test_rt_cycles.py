"""Drive cycles: NEDC from its regulation vs nominal values and an independent tabulation,
the vendored EPA cycles, and user CSVs (good and bad)."""
from pathlib import Path

import numpy as np
import pytest

from mdlsim.stdlib.cycles import Cycle, CycleError, load_cycle, read_cycle_csv

DATA = Path(__file__).resolve().parents[2] / "stdlib" / "cycles"


@pytest.fixture(scope="module")
def nedc():
    return load_cycle("NEDC")


@pytest.fixture(scope="module")
def reference():
    """nedc_reference.csv as plain columns (read with numpy, not with the code under test)."""
    d = np.genfromtxt(DATA / "nedc_reference.csv", delimiter=",", names=True)
    return d["time_s"], d["speed_kmh"], d["gear"].astype(int), d["clutch_disengaged"].astype(int)


def test_nedc_duration_and_distance_nominal(nedc):
    assert nedc.duration == 1180.0
    assert nedc.distance == pytest.approx(11007.0, rel=1e-3)
    assert nedc.phases["EUDC"] == (780.0, 1180.0)
    assert nedc.phase_distance("EUDC") == pytest.approx(6955.0, rel=1e-3)
    for k in range(4):
        assert nedc.phases[f"ECE{k + 1}"] == (195.0 * k, 195.0 * (k + 1))
        # The regulation's own constant-acceleration segments integrate to 1014.58 m per ECE-15
        # (sum of v_mean * duration over its 25 operations), 0.16 % above the 1.013 km printed in
        # the regulation and the thesis; the independent wltp tabulation below agrees with
        # 1014.58 m (its NEDC is 11.013 km), so the nominal figure is a rounding of the
        # regulation, not a different trace. Hence 0.2 % here, and the exact check below.
        assert nedc.phase_distance(f"ECE{k + 1}") == pytest.approx(1013.0, rel=2e-3)


def test_nedc_matches_reference_trace(nedc, reference):
    t, v_kmh, _, _ = reference
    assert t[-1] == nedc.duration
    # the table rounds speeds to 1e-3 km/h
    assert np.max(np.abs(nedc.speed(t) * 3.6 - v_kmh)) < 1e-3
    ref_dist = np.sum(0.5 * (v_kmh[1:] + v_kmh[:-1]) / 3.6)  # 1-s trapezoid of the table
    assert nedc.distance == pytest.approx(ref_dist, rel=1e-6)
    for name, (t0, t1) in nedc.phases.items():
        sel = (t >= t0) & (t <= t1)
        vv = v_kmh[sel] / 3.6
        assert nedc.phase_distance(name) == pytest.approx(np.sum(0.5 * (vv[1:] + vv[:-1])), rel=1e-6)


def test_nedc_gear_schedule_matches_reference(nedc, reference):
    t, _, gear, clutch = reference
    # The table lists t = 1..1180 (t = 0 prepended): its row k describes the second (k-1, k].
    # Ours holds on [t_k, t_k+1), so compare at the middle of each second. The table is for a
    # six-speed box: 6th maps to 5th. With that they agree at every one of the 1180 seconds.
    ours = nedc.gear_at(t[1:] - 0.5)
    assert np.array_equal(ours, np.minimum(gear[1:], 5))
    # Clutch: the table marks only the first two launches, (6, 13] and (44, 49]; the regulation's
    # K1 periods there are (6, 11] and (44, 49] (its (11, 13] are the first 2 s of the
    # acceleration, which the regulation drives with the clutch engaged). The table leaves every
    # other K period of the regulation unmarked (e.g. the 5 s before the third launch, (112, 117]).
    mid = t[1:] - 0.5
    k1 = ((mid > 6) & (mid < 11)) | ((mid > 44) & (mid < 49))
    assert np.all(nedc.clutch_at(mid[k1]) == 1) and np.all(clutch[1:][k1] == 1)
    assert np.all(nedc.clutch_at(np.arange(112.5, 117)) == 1)
    assert np.all(nedc.clutch_at([0.5, 11.5, 20.0, 70.0, 1000.0, 1170.0]) == 0)
    assert np.all(nedc.clutch_at(np.arange(1150.5, 1160)) == 1)  # K5 before the final stop
    assert np.all(nedc.gear_at(np.arange(1160.5, 1180)) == 0)


def test_nedc_gears_in_eudc(nedc):
    assert nedc.gear_at(860.0) == 5 and nedc.gear_at(930.0) == 4      # 70 km/h, 50 km/h
    assert nedc.gear_at(893.0) == 5 and nedc.gear_at(897.0) == 4      # 4 s.5 + 4 s.4
    assert nedc.gear_at(1110.0) == 5 and nedc.gear_at(1120.0) == 5    # 120 km/h in 5th


def test_ftp75_duration_distance_phases():
    ftp = load_cycle("FTP75")
    assert ftp.duration == 1874.0
    assert ftp.distance == pytest.approx(17770.0, rel=1e-3)
    assert ftp.phases == {"cold start": (0.0, 505.0), "transient": (505.0, 1369.0),
                          "hot start": (1369.0, 1874.0)}
    udds = load_cycle("UDDS")
    assert udds.duration == 1369.0 and udds.distance == pytest.approx(11990.0, rel=1e-3)
    # FTP-75 is the UDDS followed by its first 505 s (the hot start repeats the cold start)
    s = np.arange(0.0, 505.5, 0.5)
    assert np.array_equal(ftp.speed(1369.0 + s), udds.speed(s))
    assert np.array_equal(ftp.speed(s[s <= 1369]), udds.speed(s[s <= 1369]))
    assert ftp.phase_distance("hot start") == pytest.approx(ftp.phase_distance("cold start"), rel=1e-12)
    # the three phases add up to the whole
    total = sum(ftp.phase_distance(p) for p in ftp.phases)
    assert total == pytest.approx(ftp.distance, rel=1e-12)
    hw = load_cycle("hwfet")
    assert hw.duration == 765.0 and hw.distance == pytest.approx(16507.0, rel=1e-3)


# UN GTR No. 15, Annex 1, class 3b (Low3, Medium3-2, High3-2, Extra High3): the duration (s), the
# distance (m) and the highest speed (km/h) of each phase, as the regulation prints them
WLTC_3B_PHASES = {"low": (589, 3095, 56.5), "medium": (433, 4756, 76.6),
                  "high": (455, 7162, 97.4), "extra high": (323, 8254, 131.3)}
MILE = 1609.344


def test_wltc_class_3b_against_gtr15():
    wltc = load_cycle("WLTC")
    assert load_cycle("wltc_3b").distance == wltc.distance and wltc.name == "WLTC"
    assert wltc.duration == 1800.0
    assert np.array_equal(np.diff(wltc.t), np.ones(1800))
    assert wltc.distance == pytest.approx(23266.0, abs=0.5)       # 23.266 km, to the metre
    assert list(wltc.phases) == list(WLTC_3B_PHASES)
    for name, (duration, distance, v_max) in WLTC_3B_PHASES.items():
        t0, t1 = wltc.phases[name]
        assert t1 - t0 == duration
        assert wltc.phase_distance(name) == pytest.approx(distance, abs=0.5)
        sel = (wltc.t >= t0) & (wltc.t <= t1)
        assert np.max(wltc.v[sel]) * 3.6 == pytest.approx(v_max, abs=1e-9)
    # the sum of the 1801 speeds (km/h) of the independent tabulation of the regulation's table in
    # the wltp package 0.1.2a0 (its "checksum" of class 3b)
    assert np.sum(wltc.v) * 3.6 == pytest.approx(83758.6, abs=1e-6)


def test_us06_against_epa():
    us06 = load_cycle("US06")
    assert us06.name == "US06" and us06.duration == 600.0
    # EPA: 8.01 mi, 596 s of driving at an average of 48.37 mph (the schedule's first 6 s and
    # last 7 s are at rest), 80.3 mph at most
    assert us06.distance == pytest.approx(8.01 * MILE, abs=0.005 * MILE)
    assert us06.distance / 596.0 / 0.44704 == pytest.approx(48.37, abs=0.005)
    assert np.max(us06.v) / 0.44704 == pytest.approx(80.3, abs=1e-9)
    assert np.all(us06.v[:6] == 0) and np.all(us06.v[-7:] == 0)


def test_cycle_api_on_a_hand_made_trace():
    c = Cycle("tri", t=[0.0, 10.0, 20.0, 30.0], v=[0.0, 10.0, 10.0, 0.0],
              gear=[1, 2, 3, 0], clutch=[0, 0, 1, 0], phases={"a": (0, 15), "b": (15, 30)})
    assert c.distance == 50.0 + 100.0 + 50.0
    assert c.phase_distance("a") == pytest.approx(50.0 + 50.0)
    assert c.distance_between(5.0, 25.0) == pytest.approx(0.5 * (5 + 10) * 5 + 100 + 0.5 * (10 + 5) * 5)
    assert np.allclose(c.speed([-5.0, 0.0, 5.0, 15.0, 25.0, 40.0]), [0, 0, 5, 10, 5, 0])
    assert np.array_equal(c.gear_at([0.0, 9.99, 10.0, 19.0, 20.0, 35.0]), [1, 1, 2, 2, 3, 0])
    assert np.array_equal(c.clutch_at([5.0, 25.0]), [0, 1])
    g = c.grid(0.01)
    assert g.size == 3001 and g[0] == 0.0 and g[-1] == pytest.approx(30.0)
    assert np.allclose(c.acceleration([5.0, 10.0, 15.0, 25.0, 31.0]), [1, 0, 0, -1, 0])
    with pytest.raises(CycleError, match="no gear schedule"):
        Cycle("x", t=[0, 1], v=[0, 1]).gear_at(0.5)
    with pytest.raises(CycleError, match="increase strictly"):
        Cycle("x", t=[0, 1, 1], v=[0, 1, 2])


def _write(tmp_path, text, name="c.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("header, rows, factor_t, factor_v", [
    ("time_s,speed_kmh", "0,0\n1,36\n2,72", 1.0, 1 / 3.6),
    ("t [s],speed [mph]", "0,0\n1,10\n2,20", 1.0, 0.44704),
    ("time,v_mps", "0,0\n1,10\n2,20", 1.0, 1.0),
    ("Time (min), Speed (km/h)", "0,0\n1,36\n2,72", 60.0, 1 / 3.6),
    ("speed_m_s,time_s,gear,clutch_disengaged", "0,0,0,1\n10,1,1,0\n20,2,2,0", 1.0, 1.0),
])
def test_csv_units(tmp_path, header, rows, factor_t, factor_v):
    c = load_cycle(_write(tmp_path, f"{header}\n{rows}\n"))
    vals = np.array([[float(x) for x in r.split(",")] for r in rows.split("\n")])
    cols = [h.strip().lower() for h in header.split(",")]
    ti = next(i for i, h in enumerate(cols) if h.startswith("t"))
    vi = next(i for i, h in enumerate(cols) if h.startswith(("s", "v")))
    assert np.allclose(c.t, vals[:, ti] * factor_t)
    assert np.allclose(c.v, vals[:, vi] * factor_v)
    if "gear" in header:
        assert np.array_equal(c.gear, [0, 1, 2]) and np.array_equal(c.clutch, [1, 0, 0])


def test_csv_speed_unit_by_option(tmp_path):
    p = _write(tmp_path, "time,speed\n0,0\n10,36\n")
    assert np.allclose(load_cycle(p, speed_unit="km/h").v, [0, 10])
    assert np.allclose(load_cycle(p, speed_unit="mph").v, [0, 36 * 0.44704])
    with pytest.raises(CycleError, match=r"c\.csv, line 1: no unit for speed column 'speed'"):
        load_cycle(p)


@pytest.mark.parametrize("text, line, cause", [
    ("", 1, "empty file"),
    ("time_s,speed_kmh\n", 1, "no data rows"),
    ("time_s,velocityx_kmh\n0,1\n", 1, "missing speed column"),
    ("foo,speed_kmh\n0,1\n", 1, "missing time column"),
    ("time_s,speed_furlongs\n0,1\n", 1, "unknown speed unit 'furlongs'"),
    ("time [fortnights],speed_kmh\n0,1\n", 1, "unknown time unit 'fortnights'"),
    ("time_s,speed_kmh\n0,0\n1,5\n1,6\n", 4, "does not increase"),
    ("time_s,speed_kmh\n0,0\n2,5\n1,6\n", 4, "does not increase"),
    ("time_s,speed_kmh\n0,0\n1,\n2,6\n", 3, "column 2 ('speed_kmh'): '' is empty: a missing value (a gap)"),
    ("time_s,speed_kmh\n0,0\n1\n2,6\n", 3, "missing value"),
    ("time_s,speed_kmh\n0,0\n1,nan\n2,6\n", 3, "column 2 ('speed_kmh'): 'nan' is not a number"),
    ("time_s,speed_kmh\n0,0\n1,abc\n2,6\n", 3, "not a number"),
    ("time_s,speed_kmh\n0,0\n1,1\n2,2\n3,3\n40,3\n41,0\n", 6, "gap of 37 s after t = 3 s"),
    ("time_s,speed_kmh\n0,0\n1,-2\n", 3, "negative speed -2 kmh"),
    ("time_s,speed_kmh,gear\n0,0,1.5\n1,2,1\n", 2, "gear 1.5 is not an integer"),
])
def test_bad_csv(tmp_path, text, line, cause):
    p = _write(tmp_path, text, "bad.csv")
    with pytest.raises(CycleError) as err:
        read_cycle_csv(p)
    msg = str(err.value)
    assert f"bad.csv, line {line}:" in msg or f"bad.csv, line {line}, column " in msg, msg
    assert cause in msg, msg


def test_gap_rule_and_override(tmp_path):
    # a sparse breakpoint table: steps vary, none above 10 × the median: not a gap
    p = _write(tmp_path, "time_s,speed_kmh\n0,0\n11,0\n15,15\n23,15\n25,10\n28,0\n49,0\n")
    assert load_cycle(p).duration == 49.0
    p = _write(tmp_path, "time_s,speed_kmh\n0,0\n1,1\n2,2\n3,3\n40,3\n", "g.csv")
    assert load_cycle(p, max_gap=60).duration == 40.0
    with pytest.raises(CycleError, match="largest allowed step 1 s"):
        load_cycle(p, max_gap=1)


def test_comments_and_blank_lines_keep_line_numbers(tmp_path):
    p = _write(tmp_path, "# a comment\ntime_s,speed_kmh\n\n0,0\n1,-1\n", "cm.csv")
    with pytest.raises(CycleError, match=r"cm\.csv, line 5: negative speed"):
        load_cycle(p)


def test_unknown_cycle_name():
    with pytest.raises(CycleError, match="not a shipped cycle"):
        load_cycle("WLTC9")
