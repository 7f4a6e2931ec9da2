"""Every option value of ``mdlc`` is checked: a value a run cannot take is a usage error (exit
status 2) naming the option and what it takes, before any model is compiled; ``--csv -`` writes
to stdout; a model without inputs runs with ``--t-end`` alone; the summary of a run over given
outputs shows the ranges of the inputs computed, with units; help has examples and the
environment variables; ``str(MdlError)`` carries file:line:col."""
from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
import pytest

from mdlsim.compiler.cli import main
from mdlsim.dsl.diagnostics import MdlError
from mdlsim.dsl.parser import parse_file

ROOT = Path(__file__).resolve().parents[2]
BASIC = ROOT / "models" / "BasicPowertrain.mdl"
DECAY = ROOT / "tests" / "fastode" / "mdl" / "Decay.mdl"
TANK = ROOT / "tests" / "runtime" / "mdl" / "Tank.mdl"
TWO_TANKS = ROOT / "tests" / "runtime" / "mdl" / "TwoTanks.mdl"


def _usage(cli, *argv) -> str:
    """The message of a usage error (exit status 2) of ``mdlc argv``, from mdlc or argparse."""
    try:
        rc, out, err = cli(*argv)
    except SystemExit as exc:              # argparse's own errors
        assert exc.code == 2
        return ""
    assert rc == 2, (rc, out, err)
    return err


@pytest.mark.parametrize("argv, expected", [
    (("--mode", "inverse", "--solver", "FOO"), "--solver FOO: not a solver of inverse runs (they take: auto, bdf2,"),
    (("--mode", "forward", "--solver", "bdf2"), "--solver bdf2: not a solver of forward runs (they take: auto, LSODA,"),
    (("--mode", "both", "--solver", "picard"), "--solver picard: not a solver of forward runs"),
    (("--mode", "both", "--driver", "smooth:a=2", "--driver", "lowpass:tau=2"),
     "--driver lowpass:tau=2: a second smoothing driver (the first is smooth:a=2); give one driver per run"),
    (("--mode", "both", "--driver", "pid:kp=1,ki=0", "--driver", "pid:kp=2,ki=0"),
     "--driver pid:kp=2,ki=0: a second PID driver"),
    (("--mode", "inverse", "--driver", "pid:kp=1,ki=0"),
     "--driver pid:kp=1,ki=0: a PID driver is for forward runs, but --mode is inverse"),
    (("--driver", "smooth:b=2",), "--driver smooth:b=2:"),
    (("--mode", "both", "--csv", "-"), "--csv -: one run goes to stdout, but --mode both makes two"),
])
def test_bad_values_refused_before_compiling(cli, argv, expected):
    err = _usage(cli, "simulate", BASIC, "--cycle", "NEDC", *argv)
    assert f"mdlc: error: {expected}" in err


@pytest.mark.parametrize("option, value, expected", [
    ("--idle-flow", "-1", "argument --idle-flow: -1 is not a number >= 0"),
    ("--fuel-density", "0", "argument --fuel-density: 0 is not a positive number"),
    ("--rtol", "nan", "argument --rtol: nan is not a positive number"),
])
def test_bad_numbers_refused_by_argparse(capsys, option, value, expected):
    with pytest.raises(SystemExit) as exc:
        main(["simulate", str(BASIC), "--cycle", "NEDC", option, value])
    assert exc.value.code == 2
    assert expected in capsys.readouterr().err


def test_sweep_checks_its_numbers_too(capsys):
    with pytest.raises(SystemExit):
        main(["sweep", str(BASIC), "--param", "m=1000,1200", "--idle-flow", "-1"])
    assert "argument --idle-flow: -1 is not a number >= 0" in capsys.readouterr().err


def test_a_model_without_inputs_runs_with_t_end_alone_and_csv_to_stdout(cli):
    rc, out, err = cli("simulate", DECAY, "--t-end", "2", "--csv", "-")
    assert rc == 0, err
    rows = list(csv.reader(io.StringIO(out)))
    assert rows[0] == ["t [s]", "x"]            # t has its unit; x declares none
    data = np.array(rows[1:], dtype=float)
    assert data[0, 0] == 0.0 and data[-1, 0] == pytest.approx(2.0)
    assert np.allclose(data[:, 1], 2.0 * np.exp(-0.7 * data[:, 0]), rtol=1e-4)    # x0 e^(-k t)
    assert "Decay (forward): 21 points over 0..2 s" in err                         # the summary went to stderr


def test_t_end_alone_for_a_model_with_inputs_names_them(cli):
    rc, out, err = cli("simulate", TANK, "--t-end", "2")
    assert rc == 2 and "--input: no value for the input 'q_in'" in err


def test_summary_of_given_outputs_shows_the_inputs_computed_with_units(cli, tmp_path):
    t = np.linspace(0.0, 100.0, 101)
    table = np.column_stack([t, 0.5 + 0.001 * t, np.full_like(t, 0.001)])
    path = tmp_path / "level.csv"
    np.savetxt(path, table, delimiter=",", header="t,h [m],der(h)", comments="")
    rc, out, err = cli("simulate", TANK, "--Y", path, "--csv", tmp_path / "out.csv")
    assert rc == 0, err
    assert "  inputs:" in out
    # q_in = A h' + a sqrt(2 g h): from 5e-4 + 4e-4 sqrt(2 g 0.5) to 5e-4 + 4e-4 sqrt(2 g 0.6)
    lo, hi = 5e-4 + 4e-4 * np.sqrt(2 * 9.81 * 0.5), 5e-4 + 4e-4 * np.sqrt(2 * 9.81 * 0.6)
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("q_in:"))
    a, b = (float(s) for s in line.split(":")[1].replace("m3/s", "").split(".."))
    assert a == pytest.approx(lo, rel=1e-5) and b == pytest.approx(hi, rel=1e-5) and line.endswith("m3/s")
    header = (tmp_path / "out.csv").read_text().splitlines()[0]
    assert header == "t [s],h [m],q_in [m3/s],feasible"       # (feasible: 1 where the inverse has a solution)


def test_eta_must_name_states_and_match_the_zero_dynamics(cli):
    rc, out, err = cli("info", TANK, "--eta", "foo")
    assert rc == 1 and "eta (command line): 'foo' is not a state (nor an alias of one); states are h" in err
    rc, out, err = cli("info", TANK, "--eta", "h")           # a state, but the tank has no zero dynamics
    assert rc == 1
    assert "eta (command line) names 1 state(s), but the zero dynamics has dimension 0" in err
    rc, out, err = cli("info", TWO_TANKS, "--eta", "foo")
    assert rc == 1 and "eta (command line): 'foo' is not a state" in err and "states are h1, h2, T" in err


@pytest.mark.parametrize("command", ["check", "compile", "info", "simulate", "sweep"])
def test_help_has_a_description_examples_defaults_and_the_environment(capsys, command):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "examples:\n  mdlc " + command in text
    assert "MDLSIM_CACHE" in text and "MDLPATH" in text
    if command in ("simulate", "sweep"):
        assert "(default: 0.1)" in text or "(default 0.1)" in text
        assert "repeatable" in text


def test_top_level_help_lists_the_environment(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert "MDLSIM_CACHE" in text and "MDLPATH" in text and "examples:" in text


def test_str_of_an_mdl_error_has_file_line_column(tmp_path):
    path = tmp_path / "Broken.mdl"
    path.write_text("model Broken\n  Real x;\nequation\n  der(x) = -x +;\nend Broken;\n")
    with pytest.raises(MdlError) as err:
        parse_file(str(path))
    first = str(err.value).splitlines()[0]
    assert first.startswith(f"{path}:4:") and ": error: " in first
