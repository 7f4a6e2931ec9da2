"""Gear-shift strategy: hysteresis on hand-made traces, defaults on the shipped cycles."""
import numpy as np
import pytest

from mdlsim.stdlib.cycles import Cycle, load_cycle
from mdlsim.stdlib.shifting import DEFAULT_RATIOS, ShiftStrategy, engine_speed_rpm


def _kmh(t, v):
    return Cycle("hand", t=np.asarray(t, float), v=np.asarray(v, float) / 3.6)


# the thresholds these hand-made traces were worked out for (the defaults shift later now)
EARLY = dict(up_kmh=(23.0, 35.0, 46.0, 58.0), down_kmh=(19.0, 28.0, 38.0, 48.0))


def test_hysteresis_on_a_hand_made_trace():
    # km/h: up to 30 at 1 km/h/s, down to 20, up to 22, down to 18, up to 22, down to 0
    c = _kmh([0, 30, 40, 42, 46, 50, 72, 80], [0, 30, 20, 22, 18, 22, 0, 0])
    g = ShiftStrategy(**EARLY).schedule(c)
    # neutral below 0.5 km/h; 1→2 above 23 km/h (t = 23); down to 20 and back to 22 stays in 2nd
    # (19 < v < 23: the hysteresis band); 2→1 below 19 km/h (t = 45); back up to 22 stays in
    # 1st; neutral again below 0.5 km/h (t = 71.5)
    assert np.allclose(g.times, [0.0, 0.5, 23.0, 45.0, 71.5])
    assert np.array_equal(g.values, [0, 1, 2, 1, 0])
    assert np.array_equal(g([0.2, 10, 22.9, 23.1, 41, 44.9, 45.1, 49, 60, 75]),
                          [0, 1, 1, 2, 2, 2, 1, 1, 1, 0])


def test_full_range_up_and_down():
    c = _kmh([0, 100, 200], [0, 100, 0])
    g = ShiftStrategy(**EARLY).schedule(c)
    assert np.allclose(g.times, [0, 0.5, 23, 35, 46, 58, 200 - 48, 200 - 38, 200 - 28, 200 - 19, 199.5])
    assert np.array_equal(g.values, [0, 1, 2, 3, 4, 5, 4, 3, 2, 1, 0])
    r = ShiftStrategy(**EARLY).ratio_signal(c)
    assert r(100.0) == DEFAULT_RATIOS[4] and r(0.1) == 0.0
    withg = ShiftStrategy(**EARLY).apply(c)
    assert np.array_equal(withg.gear_at([10, 30, 40, 50, 100, 190, 199.9]), [1, 2, 3, 4, 5, 1, 0])


def test_default_thresholds_full_range():
    # 1 km/h per second up to 100 and down again: the defaults up-shift at 30, 50, 65, 80 km/h and
    # down-shift at 62, 50, 35, 20 km/h
    c = _kmh([0, 100, 200], [0, 100, 0])
    g = ShiftStrategy().schedule(c)
    assert np.allclose(g.times, [0, 0.5, 30, 50, 65, 80, 200 - 62, 200 - 50, 200 - 35, 200 - 20, 199.5])
    assert np.array_equal(g.values, [0, 1, 2, 3, 4, 5, 4, 3, 2, 1, 0])


def test_custom_thresholds_and_validation():
    s = ShiftStrategy(ratios=(3.0, 2.0), up_kmh=(30.0,), down_kmh=(20.0,), standstill_kmh=1.0)
    g = s.schedule(_kmh([0, 40, 80], [0, 40, 0]))
    assert np.allclose(g.times, [0, 1, 30, 60, 79])
    with pytest.raises(ValueError, match="below its up-shift"):
        ShiftStrategy(ratios=(3.0, 2.0), up_kmh=(20.0,), down_kmh=(25.0,))
    with pytest.raises(ValueError, match="need 1 up- and 1 down-shift"):
        ShiftStrategy(ratios=(3.0, 2.0), up_kmh=(20.0, 30.0), down_kmh=(10.0,))


def test_defaults_keep_the_engine_in_band_on_ftp75():
    ftp = load_cycle("FTP75")
    s = ShiftStrategy()
    t = ftp.grid(0.1)
    n = s.engine_speed(ftp, t)
    v_kmh = ftp.speed(t) * 3.6
    assert n.max() <= 3500
    assert n[v_kmh > 19.0].min() >= 1100   # above the 2→1 down-shift speed
    # hand check of the formula: 50 km/h in 3rd: 50/3.6/0.3·4.5902·60/(2π) = 2029.3 rpm
    assert engine_speed_rpm(50 / 3.6, 4.5902) == pytest.approx(2029.3, abs=0.05)
