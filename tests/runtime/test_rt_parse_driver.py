"""Driver specs from the command line."""
import pytest

from mdlsim.stdlib.drivers import LowpassDriver, PIDDriver, SmoothDriver, parse_driver


def test_good_specs():
    assert parse_driver("smooth:a=5") == SmoothDriver(5.0)
    assert parse_driver(" Smooth : a = 2.5 ") == SmoothDriver(2.5)
    assert parse_driver("lowpass:tau=2") == LowpassDriver(2.0)
    assert parse_driver("lowpass:tau=2,order=4") == LowpassDriver(2.0, order=4)
    pid = parse_driver("pid:kp=8e-5,ki=1e-6,kd=0")
    assert isinstance(pid, PIDDriver)
    assert (pid.kp, pid.ki, pid.kd, pid.cycle) == (8e-5, 1e-6, 0.0, None)
    pid = parse_driver("pid:kp=1,ki=2,u_min=0,u_max=1e-3,output=lambda,input=u_egr")
    assert (pid.u_min, pid.u_max, pid.output, pid.input) == (0.0, 1e-3, "lambda", "u_egr")
    assert parse_driver(SmoothDriver(5).spec()) == SmoothDriver(5)


@pytest.mark.parametrize("spec, match", [
    ("", "empty driver spec"),
    ("fuzzy:a=5", "unknown driver 'fuzzy'"),
    ("smooth", "missing a"),
    ("smooth:b=5", "unknown key 'b' for smooth"),
    ("smooth:a=five", "a='five' is not a number"),
    ("smooth:a=-1", "a='-1' must be a positive number"),
    ("smooth:a=0", "must be a positive number"),
    ("smooth:a=nan", "must be a positive number"),
    ("smooth:a", "'a' is not key=value"),
    ("smooth:a=1,a=2", "key 'a' given twice"),
    ("lowpass:order=2", "missing tau"),
    ("lowpass:tau=2,order=2.5", "order='2.5' is not an integer"),
    ("lowpass:tau=2,order=0", "order=0 must be >= 1"),
    ("pid:kp=1", "missing ki"),
    ("pid:kp=1,ki=x", "ki='x' is not a number"),
    ("pid:kp=1,ki=1,gain=3", "unknown key 'gain' for pid"),
    ("pid:kp=1,ki=1,u_min=2,u_max=1", "u_min 2.0 > u_max 1.0"),
])
def test_bad_specs(spec, match):
    with pytest.raises(ValueError, match=match):
        parse_driver(spec)
