"""Fuzzing ``mdlc check`` with random and mutated model text: only diagnostics and exit status 0
or 1, never a traceback (status 3 is an internal error) and never a hang."""
from __future__ import annotations

import io
import os
import re
import shutil
import signal
import subprocess
import sys
from contextlib import contextmanager, redirect_stderr, redirect_stdout
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mdlsim.compiler.cli import main
from mdlsim.dsl.parser import tokenize

from .helpers import REPO, shipped

#: shipped models whose check (the compile's analysis) takes longer than a fuzz example may: the
#: braked basic powertrain's state space, about 24 s (sympy's simplify_logic on its split's conditions)
SLOW_TO_CHECK = ("BasicPowertrainBraked.mdl",)
SEEDS = [p.read_text(encoding="utf-8") for p in shipped() if p.name not in SLOW_TO_CHECK] + \
    [(Path(__file__).parent / "data" / "Drive.mdl").read_text(encoding="utf-8")]
VOCABULARY = ["model", "end", "equation", "algorithm", "parameter", "Real", "input", "output", "connect",
              "extends", "import", "der", "if", "then", "else", "elseif", "(", ")", "{", "}", "[", "]", ";",
              ",", "=", ":=", "+", "-", "*", "/", "^", "<", "==", "and", "not", ".", "x", "y", "1", "2.5e-3",
              '"text"', "annotation", "inverse", "inputs", "within", "package", "function", "flow",
              "Powertrain", "Powertrain.Mechanics.Inertia", "//c\n", "/* c */", "\n", " "]
JUNK = ["@", '"', "'", "/*", "*/", "(", ")", ";", "=", "^", "-", "end", "\x00", "é", "{", "}", ".", ",",
        "model ", "Real ", "der(", "x", "1e", "..", "\t", "\r\n", "#", "$", "''", "'q", "\ufeff"]


class Hang(Exception):
    pass


@contextmanager
def time_limit(seconds: float):
    """Fail (instead of waiting forever) when the body runs longer than ``seconds``."""
    def alarm(signum, frame):
        raise Hang(f"mdlc check took longer than {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def check_in_process(path: Path) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    with time_limit(10), redirect_stdout(out), redirect_stderr(err):
        try:
            code = main(["check", str(path)])
        except SystemExit as exc:                # argparse: not expected here
            code = exc.code
    return code, err.getvalue()


RAW = ("SEMICOLON", "IDENT", "UNSIGNED_NUMBER", "LPAR", "RPAR", "LBRACE", "RBRACE", "LSQB", "EQUAL", "COMMA",
       "ADD_OP", "MUL_OP", "POW_OP", "REL_OP", "ASSIGN", "$END", "BADCHAR", "UNSUPPORTED", "something else")


def assert_clean(code: int, stderr: str) -> None:
    assert code in (0, 1), stderr
    assert "Traceback" not in stderr and "internal error" not in stderr, stderr
    if code == 1:
        assert ": error: " in stderr
    else:                                        # a clean check: at most warnings (as a compile's)
        assert ": error: " not in stderr and all(
            ": warning: " in line for line in stderr.splitlines() if ": " in line and line.startswith("/")), stderr
    for line in stderr.splitlines():             # messages in words, never the parser's token names
        if ": error: " in line:
            message = re.sub(r"'[^']*'|\"[^\"]*\"", "", line.split(": error: ", 1)[1])   # less quoted text
            assert not any(word in message for word in RAW), line


@st.composite
def mutated(draw) -> str:
    """A shipped model (or the test library) with a few tokens deleted, duplicated, swapped or
    replaced, random characters inserted, or cut short."""
    text = draw(st.sampled_from(SEEDS))
    for _ in range(draw(st.integers(1, 4))):
        tokens = tokenize(text)[:-1]
        kind = draw(st.sampled_from(["delete", "duplicate", "swap", "replace", "insert", "truncate", "rename"]))
        if not tokens or kind == "insert":
            pos = draw(st.integers(0, len(text)))
            text = text[:pos] + draw(st.sampled_from(JUNK)) + text[pos:]
            continue
        if kind == "truncate":
            text = text[:draw(st.integers(0, len(text)))]
            continue
        k = draw(st.integers(0, len(tokens) - 1))
        t = tokens[k]
        start, end = t.start_pos, t.start_pos + len(t)
        if kind == "delete":
            text = text[:start] + text[end:]
        elif kind == "duplicate":
            text = text[:start] + t + " " + text[start:]
        elif kind == "swap" and k + 1 < len(tokens):
            u = tokens[k + 1]
            text = text[:start] + u + text[end:u.start_pos] + t + text[u.start_pos + len(u):]
        elif kind == "replace":
            text = text[:start] + draw(st.sampled_from(tokens)) + text[end:]
        elif kind == "rename":                   # a name swapped for another name of the file
            names = [n for n in tokens if n.type == "IDENT"]
            if t.type == "IDENT" and names:
                text = text[:start] + draw(st.sampled_from(names)) + text[end:]
    return text


token_soup = st.lists(st.sampled_from(VOCABULARY), max_size=60).map(" ".join)


@pytest.mark.slow
# no per-example deadline: on a shared machine its wall clock measures the load, not the text (the time
# and memory bounds of a check are tests/reliability's, each in a subprocess)
@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutated_models_give_diagnostics_not_tracebacks(folder, text):
    path = folder / "Fuzz.mdl"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    assert_clean(*check_in_process(path))


@settings(max_examples=150, deadline=None)
@given(st.one_of(token_soup, st.text(max_size=200)))
def test_random_text_gives_diagnostics_not_tracebacks(folder, text):
    path = folder / "Random.mdl"
    path.write_bytes(text.encode("utf-8", errors="surrogatepass"))
    assert_clean(*check_in_process(path))


def test_bytes_that_are_not_utf8(folder):
    path = folder / "Latin.mdl"
    path.write_bytes('model Latin "caf\xe9"\nend Latin;\n'.encode("latin-1"))
    code, err = check_in_process(path)
    assert code == 1
    assert err.splitlines()[:3] == [
        f"{path}:1:17: error: the file is not valid UTF-8 text (invalid continuation byte); save it as UTF-8",
        '  model Latin "caf\ufffd"',
        "                  ^"]


@pytest.mark.slow
@settings(max_examples=5, deadline=None, database=None)
@given(mutated())
def test_mutated_models_through_the_real_command(folder, text):
    path = folder / "Proc.mdl"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    env = dict(os.environ)
    env.pop("MDLPATH", None)
    mdlc = shutil.which("mdlc")
    command = [mdlc] if mdlc else [sys.executable, "-m", "mdlsim.compiler.cli"]
    proc = subprocess.run(command + ["check", str(path)], capture_output=True, text=True, timeout=60, cwd=REPO,
                          env=env)
    assert_clean(proc.returncode, proc.stderr)
