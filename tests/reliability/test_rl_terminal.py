"""Terminal escape sequences in a model's names and descriptions are printed as escapes by
info, check and simulate, never raw (issue 17)."""
from __future__ import annotations

from mdlsim.compiler.cli.terminal import printable

from .conftest import write_model

ESCAPES = ('model Esc "title \x1b]0;pwned\x07 and \x1b[31mred\u202e"\n'
           '  input Real u(start=0);\n'
           '  output Real x(start=1) "state \x1b[2J cleared";\n'
           'equation\n  der(x) = -x + u;\nend Esc;\n')


def test_printable_escapes_control_characters():
    assert printable("a\x1b[31mb\x07\u202ec\n\t\r") == "a\\x1b[31mb\\x07\\u202ec\n\t\r"


def test_info_check_simulate_print_no_escape_sequence(tmp_path, cli):
    path = write_model(tmp_path, "Esc", ESCAPES)
    bad = write_model(tmp_path, "Bad", "model Bad\n  Real x(start=1);\nequation\n"
                                       "  der(x) = -x + y\x1b[31m;\nend Bad;\n")
    runs = [("info", path), ("info", path, "--json"), ("check", path, bad),
            ("simulate", path, "--mode", "forward", "--input", "u=0", "--t-end", "1")]
    for argv in runs:
        rc, out, err = cli(*argv)
        assert "\x1b" not in out + err and "\x07" not in out + err and "\u202e" not in out + err, argv
    rc, out, _ = cli("info", path)
    assert "\\x1b]0;pwned\\x07" in out
