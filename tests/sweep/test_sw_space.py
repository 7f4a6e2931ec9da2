"""Parameter-space descriptions: lists, ranges, array elements, the product order, and the errors."""
from __future__ import annotations

import itertools
from types import SimpleNamespace

import numpy as np
import pytest

from mdlsim.stdlib.sweep import ParamAxis, ParamSpace, SweepError, parse_param, parse_values

MODEL = SimpleNamespace(MODEL="Toy", PARAMETERS={"m": 1700.0, "r": 0.3, "c_d": 0.33, "i[1]": 13.1, "i[2]": 6.8,
                                                 "i[3]": 4.6, "i[4]": 3.5, "i[5]": 2.7, "V_d": 2.3e-3})


def test_list_values():
    assert parse_values("0.3,0.45") == (0.3, 0.45)
    assert parse_values(" 1 , 2.5e3 ,-4 ") == (1.0, 2500.0, -4.0)
    assert parse_values("7") == (7.0,)


def test_range_includes_both_ends():
    assert parse_values("1100:1700:7") == tuple(np.linspace(1100, 1700, 7))
    vals = parse_values("6.0:7.5:5")
    assert vals[0] == 6.0 and vals[-1] == 7.5 and len(vals) == 5
    assert parse_values("-2:-1:3") == (-2.0, -1.5, -1.0)
    assert parse_values("3:3:1") == (3.0,)
    assert parse_values("1e-3:3e-3:3") == tuple(np.linspace(1e-3, 3e-3, 3))


def test_lists_and_ranges_mix():
    assert parse_values("0,1:2:3,5") == (0.0, 1.0, 1.5, 2.0, 5.0)


def test_array_elements():
    ax = parse_param("i[2]=6.0:7.5:5")
    assert ax == ParamAxis("i[2]", tuple(np.linspace(6.0, 7.5, 5)), "6.0:7.5:5")
    assert parse_param(" i [ 3 ] = 1,2").name == "i[3]"
    assert len(ax) == 5


@pytest.mark.parametrize("spec, message", [
    ("", "no values"),
    ("1,,2", "empty item"),
    ("a", "'a' is not a number"),
    ("1:2", "start:stop:count"),
    ("1:2:3:4", "start:stop:count"),
    ("1:2:x", "whole number"),
    ("1:2:2.5", "whole number"),
    ("1:2:0", "at least 1"),
    ("1:2:1", "count of at least 2"),
    ("inf", "not a number"),
    ("nan", "not a number"),
    ("1:b:3", "'b' is not a number"),
])
def test_bad_values(spec, message):
    with pytest.raises(SweepError, match=message):
        parse_values(spec, "m")


@pytest.mark.parametrize("text", ["m", "=1,2", "m:1,2"])
def test_bad_param_syntax(text):
    with pytest.raises(SweepError, match="expected name=values"):
        parse_param(text)


def test_product_order_and_size():
    space = ParamSpace.parse(["r=0.3,0.45", "m=1100:1700:7", "i[2]=6:7.5:4"])
    assert space.names == ("r", "m", "i[2]") and space.shape == (2, 7, 4) and len(space) == 56
    cols = space.columns()
    expected = list(itertools.product((0.3, 0.45), np.linspace(1100, 1700, 7), np.linspace(6, 7.5, 4)))
    got = list(zip(cols["r"], cols["m"], cols["i[2]"]))
    assert got == expected
    part = space.columns(np.array([5, 40]))
    assert [tuple(part[n]) for n in space.names] == [tuple(c) for c in zip(expected[5], expected[40])]


def test_mapping_and_axes():
    space = ParamSpace.parse({"r": "0.3,0.45", "m": [1000, 1200], "c_d": 0.3})
    assert space.shape == (2, 2, 1)
    assert ParamSpace.parse([ParamAxis("m", (1.0, 2.0))]).shape == (2,)


def test_validate_did_you_mean():
    ParamSpace.parse(["m=1,2", "i[5]=2,3"], {"r": 0.31}).validate(MODEL)
    with pytest.raises(SweepError, match=r"no parameter 'mm' \(did you mean 'm'\?\)"):
        ParamSpace.parse(["mm=1,2"]).validate(MODEL)
    with pytest.raises(SweepError, match=r"--set V_e: .*did you mean 'V_d'"):
        ParamSpace.parse(["m=1,2"], {"V_e": 1.0}).validate(MODEL)
    with pytest.raises(SweepError, match=r"array parameter .* i\[1\] \.\. i\[5\]"):
        ParamSpace.parse(["i=1,2"]).validate(MODEL)
    with pytest.raises(SweepError, match=r"i has elements i\[1\] \.\. i\[5\]"):
        ParamSpace.parse(["i[6]=1,2"]).validate(MODEL)


def test_duplicates():
    with pytest.raises(SweepError, match="given twice"):
        ParamSpace.parse(["m=1,2", "m=3"])
    with pytest.raises(SweepError, match="also swept"):
        ParamSpace.parse(["m=1,2"], {"m": 3.0})
